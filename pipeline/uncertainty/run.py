"""The whole uncertainty run: the cohort's draws through the full analysis on Dask, the
per-output summaries, seed 003's regressions re-fitted per draw, and the global sensitivity
of the reference subject-tasks (Morris screening, then Sobol).

:func:`run_uncertainty` returns every table (:class:`UncertaintyResult`); :func:`write_outputs`
writes them (``draws.parquet``, ``summary.csv``, ``coefficients.csv``, ``findings.csv``,
``refits.csv``, ``sobol.csv``, ``morris.csv``, ``uncertainty.json``).
"""

from __future__ import annotations

import json
import math
import time
from dataclasses import asdict, dataclass, field
from importlib.metadata import version
from pathlib import Path

import pandas as pd

from pipeline.io.atomic import atomic_path, write_json_atomic
from pipeline.uncertainty.execute import (
    BatchFailure,
    _jsonable,
    analysis_batch,
    dask_client,
    run_batches,
)
from pipeline.uncertainty.inputs import (
    InputSpace,
    Settings,
    UncertaintyError,
    load_inputs,
    settings_from_params,
)
from pipeline.uncertainty.model import (
    FLAGS,
    OUTPUTS,
    RECORDED,
    SubjectTask,
    subject_tasks_from_cohort,
)
from pipeline.uncertainty.sampling import DrawTable
from pipeline.uncertainty.sensitivity import screen_then_sobol
from pipeline.uncertainty.tables import (
    FINDINGS_COLUMNS,
    SUMMARY_COLUMNS,
    coefficient_stability,
    findings_survival,
    refit_draws,
    subject_task_summary,
)

__all__ = ["UncertaintyResult", "run_uncertainty", "write_outputs", "analysis_points",
           "cohort_draws", "OUTPUT_FILES", "empty_result"]

OUTPUT_FILES = ("draws.parquet", "summary.csv", "coefficients.csv", "findings.csv",
                "refits.csv", "sobol.csv", "morris.csv", "uncertainty.json")


@dataclass
class UncertaintyResult:
    draws: pd.DataFrame
    summary: pd.DataFrame
    refits: pd.DataFrame
    coefficients: pd.DataFrame
    findings: pd.DataFrame
    sobol: pd.DataFrame
    morris: pd.DataFrame
    meta: dict = field(default_factory=dict)


def analysis_points(payload: dict) -> list[list[float]]:
    """:func:`analysis_batch` reduced to the summarised outputs (the sensitivity's rows)."""
    return [[float(rec[o]) for o in OUTPUTS] for rec in analysis_batch(payload)]


def _payload(st: SubjectTask, names, rows, params, first: int = 0) -> dict:
    return {"subject_task": asdict(st), "names": list(names),
            "draws": [[first + j, [float(v) for v in row]] for j, row in enumerate(rows)],
            "params": params}


def cohort_draws(client, subject_tasks: list[SubjectTask], table: DrawTable, params: dict, *,
                 batch_size: int, checkpoint_dir=None, progress: bool = True) -> pd.DataFrame:
    """Every subject-task under every draw: one row per (subject-task, draw) with the input
    values, the outputs, the flags and ``error`` (empty when the draw ran)."""
    names = table.space.names
    payloads, owners = [], []
    for st in subject_tasks:
        values = table.values(st.participant_id, st.task)
        for start in range(0, table.draws, batch_size):
            payloads.append(_payload(st, names, values[start:start + batch_size], params,
                                     start))
            owners.append(st)
    results = run_batches(client, analysis_batch, payloads,
                          checkpoint_dir=None if checkpoint_dir is None
                          else Path(checkpoint_dir) / "draws",
                          label="uncertainty draws",
                          evaluations=len(subject_tasks) * table.draws, progress=progress)
    rows = []
    for st, payload, res in zip(owners, payloads, results, strict=True):
        for k, (index, vals) in enumerate(payload["draws"]):
            if isinstance(res, BatchFailure):
                rec = {**dict.fromkeys(RECORDED, math.nan), **dict.fromkeys(FLAGS, False),
                       **{f"nemg_{e}": math.nan for e, _ in st.nemg}, "error": res.error}
            else:
                rec = dict(res[k])
                rec.pop("draw", None)
            rows.append({"participant_id": st.participant_id, "task": st.task,
                         "draw": int(index), **{f"in:{n}": v for n, v in zip(names, vals,
                                                                              strict=True)},
                         **rec})
    return pd.DataFrame(rows)


def _sensitivity(client, st: SubjectTask, space: InputSpace, params: dict, s: Settings, *,
                 checkpoint_dir, progress: bool) -> tuple[pd.DataFrame, pd.DataFrame | None]:
    names = space.names
    groups = [space.groups()[n] for n in names]
    sobol, morris = screen_then_sobol(
        client, analysis_points, lambda rows: _payload(st, names, rows, params),
        names=names, groups=groups, ppf=space.transform_all, outputs=list(OUTPUTS),
        n=s.sobol_n, seed=s.seed, max_sobol_inputs=s.max_sobol_inputs,
        trajectories=s.morris_trajectories, levels=s.morris_levels, batch_size=s.batch_size,
        conf_level=s.conf_level, num_resamples=s.num_resamples,
        checkpoint_dir=None if checkpoint_dir is None else Path(checkpoint_dir) / "sensitivity",
        label=f"uncertainty {st.key} ", progress=progress)
    sobol.insert(0, "subject_task", st.key)
    if morris is not None:
        morris.insert(0, "subject_task", st.key)
    return sobol, morris


def run_uncertainty(cohort: pd.DataFrame, params: dict, *, client=None,
                    checkpoint_dir=None, participants: list[str] | None = None,
                    tasks: list[str] | None = None, sensitivity: bool = True,
                    progress: bool = True, in_process: bool = False) -> UncertaintyResult:
    """The run of params ``uncertainty`` over the cohort table's rows (optionally only some
    participants / tasks). ``client``: a ``distributed.Client`` (None: one is opened from
    ``uncertainty.scheduler`` / ``uncertainty.workers`` for the run); ``in_process``: no
    Dask, the same batches one after the other here (tests, debugging)."""
    s = settings_from_params(params)
    space = InputSpace(load_inputs(s.inputs_file))
    base = json.loads(json.dumps(_jsonable(dict(params)), allow_nan=True))
    rows = cohort
    if participants:
        unknown = sorted(set(participants) - set(cohort["participant_id"]))
        if unknown:
            raise UncertaintyError(f"participants: {', '.join(unknown)} not in the cohort "
                                   "table")
        rows = rows[rows["participant_id"].isin(participants)]
    if tasks:
        unknown = sorted(set(tasks) - set(cohort["task"]))
        if unknown:
            raise UncertaintyError(f"tasks: {', '.join(unknown)} not in the cohort table")
        rows = rows[rows["task"].isin(tasks)]
    if rows.empty:
        raise UncertaintyError("cohort: no subject-task to analyse")
    sts = subject_tasks_from_cohort(rows)
    table = DrawTable(space, seed=s.seed, draws=s.draws, sampler=s.sampler)
    if in_process:
        return _run(None, rows, sts, table, space, base, s, checkpoint_dir=checkpoint_dir,
                    sensitivity=sensitivity, progress=progress)
    if client is None:
        with dask_client(scheduler=s.scheduler, workers=s.workers) as c:
            return _run(c, rows, sts, table, space, base, s, checkpoint_dir=checkpoint_dir,
                        sensitivity=sensitivity, progress=progress)
    return _run(client, rows, sts, table, space, base, s, checkpoint_dir=checkpoint_dir,
                sensitivity=sensitivity, progress=progress)


def _run(client, rows, sts, table, space, base, s: Settings, *, checkpoint_dir, sensitivity,
         progress) -> UncertaintyResult:
    t0 = time.perf_counter()
    draws = cohort_draws(client, sts, table, base, batch_size=s.batch_size,
                         checkpoint_dir=checkpoint_dir, progress=progress)
    t_draws = time.perf_counter() - t0
    summary = subject_task_summary(draws, rows, interval=s.interval)
    refits = refit_draws(rows, draws)
    coefficients = coefficient_stability(refits, survive_fraction=s.survive_fraction,
                                         interval=s.interval)
    findings = findings_survival(refits, survive_fraction=s.survive_fraction)
    t1 = time.perf_counter()
    sobols, morrises, skipped = [], [], []
    if sensitivity:
        by_key = {st.key: st for st in sts}
        for key in s.sensitivity_subject_tasks:
            if key not in by_key:
                skipped.append(key)
                continue
            sob, mor = _sensitivity(client, by_key[key], space, base, s,
                                    checkpoint_dir=checkpoint_dir, progress=progress)
            sobols.append(sob)
            if mor is not None:
                morrises.append(mor)
    t_sens = time.perf_counter() - t1
    failed = int((draws["error"].astype(str) != "").sum())
    workers = client.nthreads() if client is not None else {}
    meta = {"seed": s.seed, "draws": s.draws, "sampler": s.sampler,
            "subject_tasks": len(sts), "analyses": int(len(draws)), "failed_draws": failed,
            "infeasible_draws": int((~draws["feasible"].astype(bool)).sum()) - failed,
            "workers": len(workers), "threads": int(sum(workers.values())),
            "wall_s_draws": round(t_draws, 3), "wall_s_sensitivity": round(t_sens, 3),
            "sensitivity_subject_tasks": [k for k in s.sensitivity_subject_tasks
                                          if k not in skipped],
            "sensitivity_skipped": skipped, "inputs": {
                name: {"dist": d.dist.kind, "args": list(d.dist.args), "level": d.level,
                       "per": d.per, "source": d.source}
                for name, d in space.decls.items()},
            "versions": {p: version(p) for p in ("dask", "distributed", "SALib", "scipy",
                                                  "numpy")}}
    return UncertaintyResult(
        draws=draws, summary=summary, refits=refits, coefficients=coefficients,
        findings=findings, sobol=pd.concat(sobols, ignore_index=True) if sobols
        else pd.DataFrame(), morris=pd.concat(morrises, ignore_index=True) if morrises
        else pd.DataFrame(), meta=meta)


def empty_result(params: dict, *, reason: str) -> UncertaintyResult:
    """The outputs of a run with nothing to analyse (every subject excluded upstream): empty
    tables with their columns, and ``reason`` in the record, so the stages after it go on."""
    s = settings_from_params(params)
    return UncertaintyResult(
        draws=pd.DataFrame(), summary=pd.DataFrame(columns=list(SUMMARY_COLUMNS)),
        refits=pd.DataFrame(), coefficients=pd.DataFrame(),
        findings=pd.DataFrame(columns=list(FINDINGS_COLUMNS)), sobol=pd.DataFrame(),
        morris=pd.DataFrame(),
        meta={"seed": s.seed, "draws": s.draws, "sampler": s.sampler, "subject_tasks": 0,
              "analyses": 0, "failed_draws": 0, "infeasible_draws": 0, "workers": 0,
              "threads": 0, "note": reason})


def _csv(df: pd.DataFrame, path: Path) -> None:
    with atomic_path(path) as tmp:
        df.to_csv(tmp, index=False, float_format="%.10g")


def write_outputs(result: UncertaintyResult, out_dir: str | Path) -> list[Path]:
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    with atomic_path(out / "draws.parquet") as tmp:
        result.draws.to_parquet(tmp, index=False)
    for name in ("summary", "coefficients", "findings", "refits", "sobol", "morris"):
        _csv(getattr(result, name), out / f"{name}.csv")
    write_json_atomic(out / "uncertainty.json", json.loads(json.dumps(
        _jsonable(result.meta), allow_nan=True, default=float)))
    return [out / f for f in OUTPUT_FILES]

