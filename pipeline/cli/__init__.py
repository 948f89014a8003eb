"""``trunkstab`` command line (also ``python -m pipeline``).

Exit codes: 0 done; 2 bad arguments or input files (one line on stderr naming the argument or
the file); 3 infeasible task (the recruitment cannot balance every level within the bounds; the
JSON still reports the residuals); 4 not converged within the iteration limit; 5 recordings that
cannot be ingested (one line naming the file and the channel). ``trunkstab frames`` exits 3 or
4 when some frame is infeasible or not converged (every frame is still written).

One module per subcommand, each with its handler, its print helpers and
``add_parser(subparsers, parser_class)``: ``analyze``, ``frames``, ``ingest``, ``c3d_info``
(``c3d-info``), ``synth``, ``report``, ``uncertainty``, ``view``, ``wbv`` (``wbv`` and
``iso2631``); ``parser`` holds the one-line-error parser, the shared exit codes and the
stand-alone entry of ``report``, ``view`` and ``wbv`` (``python -m pipeline.cli.report ...``).
Bad usage is :class:`pipeline.errors.UsageError` everywhere. The modules import the domain
packages; no domain module imports this package.
"""

from __future__ import annotations

import argparse
import sys

from pipeline.cli.parser import OneLineParser

__all__ = ["build_parser", "main"]

_FIELD_TO_ARG = {
    "sex": "--sex", "age_yr": "--age-yr", "height_m": "--height-m", "mass_kg": "--mass-kg",
    "task": "--task", "load_pct": "--load-pct", "load_kg": "--load-kg",
    "hand_lever_m": "--hand-lever-m", "hand_height_m": "--hand-height-m",
    "hand_lever_m, hand_height_m": "--hand-lever-m, --hand-height-m",
    "load_pct, load_kg": "--load-pct, --load-kg",
    "t11_deg": "--t11-deg", "s1_deg": "--s1-deg",
    "nemg": "--nemg", "recruitment": "--recruitment", "q": "--q",
    "q_stiffness": "--q-stiffness",
}


def _argument_message(exc: Exception) -> str:
    text = str(exc)
    field, _, rest = text.partition(":")
    if field in _FIELD_TO_ARG:
        return f"{_FIELD_TO_ARG[field]}:{rest}"
    return text


def build_parser() -> argparse.ArgumentParser:
    # the subcommand modules load here, not with the package, so that the stand-alone entries
    # (python -m pipeline.cli.report ...) load only their own command
    from pipeline.cli import (
        analyze,
        c3d_info,
        frames,
        ingest,
        report,  # report (stats load on use)
        synth,
        uncertainty,  # dask loads on use
        view,  # view (rerun loads on use)
        wbv,  # wbv, iso2631
    )

    parser = OneLineParser(prog="trunkstab", description=__doc__.splitlines()[0])
    sub = parser.add_subparsers(dest="command", required=True, parser_class=OneLineParser)
    for command in (analyze, frames, ingest, c3d_info, synth, report, uncertainty, view, wbv):
        command.add_parser(sub, OneLineParser)
    return parser


def main(argv: list[str] | None = None) -> int:
    from pipeline.analysis import AnalysisError
    from pipeline.anatomy.subject import SubjectError
    from pipeline.config import ConfigError
    from pipeline.errors import UsageError
    from pipeline.io.frames import FramesError
    from pipeline.io.osim import OsimError

    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.run(args)
    except (UsageError, AnalysisError, SubjectError, ConfigError, OsimError,
            FramesError) as exc:
        print(f"trunkstab {args.command}: error: {_argument_message(exc)}", file=sys.stderr)
        return 2
