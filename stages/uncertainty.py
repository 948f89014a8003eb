"""Uncertainty: the cohort's results under the declared parameter uncertainty, on Dask.

Inputs: ``reports/cohort_results.csv`` (the subject-tasks: anthropometrics, task, rotations and
nEMG per electrode; the nominal results), ``pipeline/data/uncertainty.yaml`` (the declared
distributions, ``DATA_FILES`` of ``pipeline/uncertainty/inputs.py``; params
``uncertainty.inputs`` may name another file), params ``model``, ``scaling``, ``equilibrium``,
``stability``, ``uncertainty``. Outputs: ``reports/uncertainty/``
(``pipeline.uncertainty.run.OUTPUT_FILES``: the draws, per subject-task and output the median
and interval, seed 003's regressions re-fitted per draw with the coefficients' sign stability
and the findings that survive, the reference subject-tasks' Morris and Sobol indices, the
run's record, without its wall times: those are printed, so the same inputs give the same
bytes). Finished batches are checkpointed under ``build/uncertainty/checkpoints`` (an
interrupted run resumes; removed after a complete run). The cluster: params
``uncertainty.scheduler`` (an existing one) or a local one of ``uncertainty.workers``
processes (default: the cores). The results do not depend on the cluster.
"""

from __future__ import annotations

import shutil

import pandas as pd

from pipeline.paths import BUILD, report_file
from pipeline.uncertainty.inputs import UncertaintyError
from pipeline.uncertainty.run import empty_result, run_uncertainty, write_outputs
from stages.common import COHORT, StageError, Target, main_of

SCOPE = COHORT
PARAMS = ("model", "scaling", "equilibrium", "stability", "uncertainty")
CHECKPOINTS = BUILD / "uncertainty" / "checkpoints"
WALL_TIME_KEYS = ("wall_s_draws", "wall_s_sensitivity")


def inputs(target: Target) -> list:
    return [report_file("cohort_results.csv")]


def outputs(target: Target) -> list:
    return [report_file("uncertainty")]


def run(target: Target, params) -> dict:
    cohort_file = report_file("cohort_results.csv")
    try:
        cohort = pd.read_csv(cohort_file)
    except (OSError, pd.errors.ParserError, pd.errors.EmptyDataError) as exc:
        raise StageError(f"uncertainty: cannot read {cohort_file} ({exc})") from None
    try:
        if cohort.empty:  # every subject excluded: nothing to analyse, the report says why
            result = empty_result(dict(params), reason="no subject-task in the cohort table")
        else:
            result = run_uncertainty(cohort, dict(params), checkpoint_dir=CHECKPOINTS)
    except UncertaintyError as exc:
        raise StageError(f"uncertainty: {exc}") from None
    # the wall times are not outputs (the same inputs give the same bytes): printed only
    timing = {k: result.meta.pop(k) for k in WALL_TIME_KEYS if k in result.meta}
    write_outputs(result, report_file("uncertainty"))
    shutil.rmtree(CHECKPOINTS, ignore_errors=True)
    return {**result.meta, **timing}


def summary(target: Target, meta: dict) -> str:
    wall = "".join(f", {k.removeprefix('wall_s_')} {meta[k]:.0f} s" for k in WALL_TIME_KEYS
                   if k in meta)
    return (f"uncertainty: {meta['subject_tasks']} subject-tasks x {meta['draws']} draws, "
            f"{meta['failed_draws']} failed draw(s), {meta['infeasible_draws']} infeasible, "
            f"{meta['workers']} worker(s){wall}")


main = main_of(__name__)
