"""``trunkstab report``: the cohort statistics and the HTML report from the cohort table alone.

Hook into the main parser with ``add_parser(subparsers, parser_class)`` (the shape of every
module of pipeline/cli/; ``report`` has no sub-commands of its own, so ``parser_class`` is
only accepted); the command sets ``run`` (``args.run(args) -> exit code``) and catches its
own errors. Exit codes: 0 done; 2 bad arguments or an unreadable input (one line on stderr
naming the argument and the file). ``main(argv)`` runs it stand-alone
(``python -m pipeline.cli.report report --cohort ...``). The report itself is built by
pipeline/report/ (``pipeline.report.build``).

``--cohort`` is the only input needed; ``--exclusions`` (exclusions.csv), ``--validation``
(validation.json), ``--uncertainty`` (the directory of ``trunkstab uncertainty --out``) and
``--params`` (the run's params.yaml, for the methods) add their sections, and a file that does
not exist just leaves its section out (with a note on stderr). Outputs under ``--out`` (default
``reports``): report.html, metrics.json, tables/, figures/, plots/ (what the pipeline's report
stage writes).
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from pipeline.cli.parser import EXIT_BAD_ARGUMENTS, run_subcommands
from pipeline.errors import UsageError

__all__ = ["add_parser", "run_report", "main"]


def add_parser(subparsers, parser_class=None) -> None:
    """Register ``report`` on ``subparsers``."""
    r = subparsers.add_parser("report", help="seed 003's cohort statistics and the "
                              "self-contained HTML report from cohort_results.csv")
    r.add_argument("--cohort", required=True, metavar="CSV",
                   help="the cohort table (reports/cohort_results.csv)")
    r.add_argument("--exclusions", metavar="CSV", help="exclusions.csv (optional)")
    r.add_argument("--validation", metavar="JSON", help="validation.json (optional)")
    r.add_argument("--uncertainty", metavar="DIR", help="an uncertainty run's directory "
                   "(reports/uncertainty; optional)")
    r.add_argument("--out", default="reports", metavar="DIR",
                   help="output directory (default: reports)")
    r.add_argument("--params", metavar="FILE",
                   help="the run's params (YAML/JSON over the defaults), stated in the methods")
    r.set_defaults(run=run_report)


def _optional(path: str | None, arg: str) -> Path | None:
    if path is None:
        return None
    p = Path(path)
    if not p.exists():
        print(f"trunkstab report: note: {arg} {p} does not exist; its section is left out",
              file=sys.stderr)
        return None
    return p


def _inputs(args):
    import pandas as pd

    from pipeline.config import ConfigError, load_params

    cohort = Path(args.cohort)
    try:
        df = pd.read_csv(cohort)
    except FileNotFoundError:
        raise UsageError(f"--cohort: {cohort} does not exist") from None
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError, UnicodeDecodeError) \
            as exc:
        raise UsageError(f"--cohort: cannot read {cohort} ({exc})") from None
    exclusions = validation = params = uncertainty = None
    if (p := _optional(args.exclusions, "--exclusions")) is not None:
        try:
            exclusions = pd.read_csv(p, dtype=str).fillna("")
        except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
            raise UsageError(f"--exclusions: cannot read {p} ({exc})") from None
        missing = {"participant_id", "task", "stage", "reason"} - set(exclusions.columns)
        if missing:
            raise UsageError(f"--exclusions: {p} lacks column(s) {', '.join(sorted(missing))}")
    if (p := _optional(args.validation, "--validation")) is not None:
        try:
            validation = json.loads(p.read_text(encoding="utf-8"))
        except (OSError, json.JSONDecodeError) as exc:
            raise UsageError(f"--validation: cannot read {p} ({exc})") from None
        if not isinstance(validation, dict):
            raise UsageError(f"--validation: {p} is not a JSON object")
    if (p := _optional(args.uncertainty, "--uncertainty")) is not None:
        from pipeline.report.uncertainty import UncertaintyReadError, read_uncertainty

        try:
            uncertainty = read_uncertainty(p)
        except UncertaintyReadError as exc:
            raise UsageError(f"--uncertainty: {exc}") from None
    source = "the packaged defaults (no --params given)"
    if args.params:
        try:
            params = load_params(args.params)
        except ConfigError as exc:
            raise UsageError(f"--params: {exc}") from None
        source = str(args.params)
    else:
        params = load_params(None)
    return cohort, df, exclusions, validation, params, source, uncertainty


def run_report(args) -> int:
    try:
        cohort, df, exclusions, validation, params, source, uncertainty = _inputs(args)
        from pipeline.report.build import build_report, file_digest

        try:
            metrics = build_report(
                df, out_dir=args.out, exclusions=exclusions, validation=validation,
                params=params, params_source=source, uncertainty=uncertainty,
                cohort_source=f"{cohort.as_posix()} (sha256 {file_digest(cohort)}, "
                              f"{len(df)} rows)")
        except ValueError as exc:
            raise UsageError(f"--cohort: {cohort}: {exc}") from None
    except UsageError as exc:
        print(f"trunkstab report: error: {exc}", file=sys.stderr)
        return EXIT_BAD_ARGUMENTS
    s = metrics["seed003"]
    print(f"report: {Path(args.out) / 'report.html'} ({metrics['subjects_included']} subjects, "
          f"{metrics['subject_tasks']} subject-tasks; seed 003 findings: "
          f"{s.get('findings_agrees', 0)} agree, {s.get('findings_partly', 0)} partly, "
          f"{s.get('findings_disagrees', 0)} disagree)")
    return 0


def main(argv: list[str] | None = None) -> int:
    """Stand-alone entry: ``python -m pipeline.cli.report report ...``."""
    return run_subcommands(add_parser, argv)


if __name__ == "__main__":
    raise SystemExit(main())
