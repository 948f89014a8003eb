"""Report: seed 003's cohort statistics, figures, methods, exclusions and validation.

Inputs: ``reports/cohort_results.csv``, ``reports/exclusions.csv``,
``reports/validation.json``, ``reports/lift_summary.csv``, ``reports/uncertainty/`` (the
uncertainty stage's tables), params ``signals``, ``equilibrium``, ``stability``,
``ingest.mvc_tasks`` (stated in the methods) and ``uncertainty`` (its interval and survival
rule, stated in its section). Outputs: ``reports/report.html`` (self-contained: figures
embedded, nothing fetched), ``reports/metrics.json`` (DVC metrics), ``reports/tables/`` (every
table as CSV), ``reports/figures/`` (the figures as SVG) and ``reports/plots/`` (DVC plots
data, ``PLOTS``). The statistics are ``pipeline/stats``; the page is ``pipeline/report``
(``trunkstab report`` builds the same from the cohort table alone).
"""

from __future__ import annotations

import json

import pandas as pd

from pipeline.paths import report_file
from pipeline.report.build import PLOTS, build_report, file_digest
from pipeline.report.uncertainty import UncertaintyReadError, read_uncertainty
from stages.common import COHORT, StageError, Target, main_of

SCOPE = COHORT
PARAMS = ("signals", "equilibrium", "stability", "ingest.mvc_tasks", "uncertainty")


def inputs(target: Target) -> list:
    return [report_file("cohort_results.csv"), report_file("exclusions.csv"),
            report_file("validation.json"), report_file("lift_summary.csv"),
            report_file("uncertainty")]


def outputs(target: Target) -> list:
    """The page, the tables (CSV) and the figures (SVG); metrics and plots besides."""
    return [report_file("report.html"), report_file("tables"), report_file("figures")]


def metrics(target: Target) -> list:
    return [report_file("metrics.json")]


def plots(target: Target) -> dict:
    """DVC plots: path -> props."""
    return {report_file("plots") / name: spec["props"] for name, spec in PLOTS.items()}


def run(target: Target, params) -> dict:
    cohort_csv = report_file("cohort_results.csv")
    df = pd.read_csv(cohort_csv)
    exc = pd.read_csv(report_file("exclusions.csv"), dtype=str).fillna("")
    val = json.loads(report_file("validation.json").read_text())
    lifts = pd.read_csv(report_file("lift_summary.csv"), dtype={"error": str,
                                                                "electrodes": str})
    try:
        uncertainty = read_uncertainty(report_file("uncertainty"))
    except UncertaintyReadError as err:
        raise StageError(f"report: {err}") from None
    return build_report(df, out_dir=report_file(""), exclusions=exc, validation=val,
                        lifts=lifts, uncertainty=uncertainty,
                        params=params, params_source="params.yaml (over the packaged "
                        "defaults)", cohort_source=f"{cohort_csv.as_posix()} (sha256 "
                        f"{file_digest(cohort_csv)}, {len(df)} rows)")


def summary(target: Target, m: dict) -> str:
    s = m["seed003"]
    return (f"report: {report_file('report.html')} ({m['subjects_included']} subjects; seed "
            f"003 findings: {s['findings_agrees']} agree, {s['findings_partly']} partly, "
            f"{s['findings_disagrees']} disagree)")


main = main_of(__name__)
