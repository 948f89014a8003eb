"""``trunkstab synth``: write the demo cohort (participants.tsv, each subject's recordings and
the truth they were simulated from) under ``--out``.

Exit codes: 0 done; 2 bad arguments (a negative count, an id not in the cohort) or a bad
params file.
"""

from __future__ import annotations

from pipeline.config import load_params
from pipeline.errors import UsageError

__all__ = ["add_parser"]


def _synth(args) -> int:
    from pipeline.synth import synthesize_cohort

    params = load_params(args.params)
    for key in ("seed", "n_female", "n_male"):
        value = getattr(args, key)
        if value is not None:
            if value < 0:
                raise UsageError(f"--{key.replace('_', '-')}: {value} must be >= 0")
            params["synth"][key] = value
    only = args.subjects.split(",") if args.subjects else None
    people = synthesize_cohort(args.out, params=params, only=only, redraw=args.redraw)
    made = [p.participant_id for p in people if only is None or p.participant_id in only]
    if only:
        unknown = sorted(set(only) - {p.participant_id for p in people})
        if unknown:
            raise UsageError(f"--subjects: {', '.join(unknown)} not in the cohort "
                             f"(sub-01 ... {people[-1].participant_id})")
    print(f"wrote participants.tsv and {len(made)} subject(s) under {args.out}")
    return 0



def add_parser(subparsers, parser_class=None) -> None:
    """Register ``synth`` on ``subparsers`` (``parser_class`` is only accepted: the
    subparsers' own class is used)."""
    s = subparsers.add_parser("synth", help="write the demo cohort (recordings + truth)")
    s.add_argument("--out", required=True, metavar="DIR", help="cohort root, e.g. subjects")
    s.add_argument("--seed", type=int, help="default: params synth.seed")
    s.add_argument("--n-female", type=int)
    s.add_argument("--n-male", type=int)
    s.add_argument("--subjects", metavar="IDS", help="comma-separated ids to (re)generate")
    s.add_argument("--redraw", action="store_true", help="draw the participants from the seed "
                   "even if DIR/participants.tsv exists (and overwrite it)")
    s.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults")
    s.set_defaults(run=_synth)
