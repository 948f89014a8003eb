"""``trunkstab uncertainty``: the cohort's parameter uncertainty and global sensitivity on
Dask (docs/uncertainty.md); the run itself is pipeline/uncertainty/ (``pipeline.uncertainty.run``).

Exit codes: 0 done; 2 bad arguments, parameters, input distributions or cohort table, or a
run they do not allow (one line on stderr).
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

__all__ = ["add_parser"]


def _run(args) -> int:
    import pandas as pd

    from pipeline.config import ConfigError, load_params, merge_params
    from pipeline.uncertainty.inputs import UncertaintyError, load_inputs, settings_from_params
    from pipeline.uncertainty.run import run_uncertainty, write_outputs

    def fail(msg: str) -> int:
        print(f"trunkstab uncertainty: error: {msg}", file=sys.stderr)
        return 2

    try:
        params = load_params(args.params)
        override: dict = {}
        for key in ("draws", "seed", "workers", "scheduler", "batch_size"):
            value = getattr(args, key)
            if value is not None:
                override[key] = value
        if args.inputs is not None:
            override["inputs"] = args.inputs
        if args.sobol_n is not None:
            override["sensitivity"] = {"sobol_n": args.sobol_n}
        if args.reference is not None:
            override.setdefault("sensitivity", {})["subject_tasks"] = \
                [t for t in args.reference.split(",") if t]
        if override:
            params = merge_params({**params, "uncertainty": {**params["uncertainty"],
                                                            **override,
                                                            "sensitivity": {
                                                                **params["uncertainty"][
                                                                    "sensitivity"],
                                                                **override.get(
                                                                    "sensitivity", {})}}},
                                  where="--arguments")
        settings_from_params(params)
        load_inputs(params["uncertainty"]["inputs"])
    except (ConfigError, UncertaintyError) as exc:
        return fail(str(exc))
    path = Path(args.cohort)
    try:
        cohort = pd.read_csv(path)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        return fail(f"--cohort: cannot read {path} ({exc})")
    start = time.perf_counter()
    try:
        result = run_uncertainty(
            cohort, params, checkpoint_dir=None if args.no_checkpoint else args.checkpoint,
            participants=args.subjects.split(",") if args.subjects else None,
            tasks=args.tasks.split(",") if args.tasks else None,
            sensitivity=not args.no_sensitivity, progress=not args.quiet,
            in_process=args.in_process)
    except (UncertaintyError, ValueError) as exc:
        return fail(str(exc))
    files = write_outputs(result, args.out)
    m = result.meta
    print(f"uncertainty: {m['subject_tasks']} subject-tasks x {m['draws']} draws = "
          f"{m['analyses']} analyses ({m['failed_draws']} failed, {m['infeasible_draws']} "
          f"infeasible) on {m['workers']} worker(s); {time.perf_counter() - start:.0f} s; "
          f"wrote {len(files)} files under {args.out}")
    surv = result.findings
    if not surv.empty:
        print(f"seed 003 findings surviving the uncertainty: {int(surv['survives'].sum())} of "
              f"{len(surv)}")
    return 0


def add_parser(subparsers, parser_class=None) -> None:
    """Register ``uncertainty`` on ``subparsers`` (``parser_class`` is only accepted: the
    subparsers' own class is used)."""
    u = subparsers.add_parser("uncertainty", help="parameter uncertainty and global "
                              "sensitivity of the cohort's results, on Dask (docs/uncertainty.md)")
    u.add_argument("--cohort", default="reports/cohort_results.csv",
                   help="the cohort table (default: reports/cohort_results.csv)")
    u.add_argument("--out", default="reports/uncertainty", metavar="DIR",
                   help="output directory (default: reports/uncertainty)")
    u.add_argument("--params", metavar="FILE", help="YAML/JSON parameters over the defaults")
    u.add_argument("--inputs", metavar="FILE", help="input distributions (default: params "
                   "uncertainty.inputs, the packaged pipeline/data/uncertainty.yaml)")
    u.add_argument("--draws", type=int, help="draws per subject-task (uncertainty.draws)")
    u.add_argument("--seed", type=int, help="uncertainty.seed")
    u.add_argument("--workers", type=int, help="local cluster workers (default: cores)")
    u.add_argument("--scheduler", metavar="ADDRESS", help="an existing Dask cluster, e.g. "
                   "tcp://host:8786 (uncertainty.scheduler)")
    u.add_argument("--batch-size", type=int, help="analyses per Dask task")
    u.add_argument("--sobol-n", type=int, help="Saltelli base sample (a power of 2)")
    u.add_argument("--reference", metavar="KEYS", help="comma-separated sub-XX/task for the "
                   "sensitivity indices (uncertainty.sensitivity.subject_tasks)")
    u.add_argument("--subjects", metavar="IDS", help="comma-separated participants only")
    u.add_argument("--tasks", metavar="TASKS", help="comma-separated tasks only")
    u.add_argument("--no-sensitivity", action="store_true", help="draws and regressions "
                   "only")
    u.add_argument("--checkpoint", default="build/uncertainty/checkpoints", metavar="DIR",
                   help="finished batches (resume after an interruption); default "
                   "build/uncertainty/checkpoints")
    u.add_argument("--no-checkpoint", action="store_true")
    u.add_argument("--in-process", action="store_true", help="no Dask: every batch here, "
                   "one after the other")
    u.add_argument("--quiet", action="store_true", help="no progress lines")
    u.set_defaults(run=_run)
