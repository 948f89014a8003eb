"""The report from a small synthetic cohort table: every section, the figures embedded as data
URIs, nothing external, the CSV tables and DVC files, byte-identical rebuilds, exclusions and
flags, ``trunkstab report`` from the cohort table alone, the stage, and (when Chromium is
installed) the page rendered in a real browser."""

import base64
import json
import os
import re
import shutil
import subprocess
import xml.etree.ElementTree as ET
from html.parser import HTMLParser
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import statsmodels.formula.api as smf

from pipeline.cli.report import main as report_cli
from pipeline.cohort import COLUMNS, LIFT_SUMMARY_COLUMNS, emg_measures
from pipeline.config import merge_params
from pipeline.report.build import FIGURES, PLOTS, build_report
from pipeline.vocabulary import ELECTRODES, SEED_TASKS, parse_task

ROOT = Path(__file__).resolve().parents[1]
SECTIONS = ("summary", "cohort", "methods", "parameters", "regressions", "margins",
            "correlations", "figures", "validation", "exclusions")
VALIDATION = {
    "available": True,
    "loads": {"n": 54, **{c: {"error_n": {"mean": 10.0, "sd": 20.0, "rms": 22.4},
                              "relative": {"mean": 0.01}, "pearson_r": 0.95}
                          for c in ("l5s1_compression_n", "l5s1_shear_n")}},
    "signals": {"electrodes": {"multifidus": {
        "relative_to_expected": {"n": 54, "mean": -0.1},
        "relative_to_activation": {"n": 54, "mean": -0.05}}}},
}


def synthetic_cohort(n_subjects: int = 6, seed: int = 1) -> pd.DataFrame:
    """A cohort table (pipeline.cohort.COLUMNS) with a subject effect and task effects."""
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n_subjects):
        sex = "FM"[i % 2]
        height, mass = (1.65, 60.0) if sex == "F" else (1.78, 78.0)
        u = rng.normal()
        for task in SEED_TASKS:
            posture, load = parse_task(task)
            lh = 0.0 if posture == "l5s1" else 0.41
            moment = load / 100 * mass * 9.81 * (0.55 if posture == "extended" else 0.12 * height)
            nemg = {e: float(np.clip(0.1 + 0.01 * moment + 0.05 * u + 0.03 * rng.normal(),
                                     0.01, 1.0)) for e in ELECTRODES}
            ts1 = 70 + 10 * u - 0.3 * moment + 5 * rng.normal()
            ts2 = 2.5 + 0.5 * rng.normal()
            row = {"participant_id": f"sub-{i + 1:02d}", "sex": sex, "age_yr": 25.0 + i,
                   "height_m": height, "mass_kg": mass, "task": task, "posture": posture,
                   "load_pct": load, "load_height_m": lh, "external_moment_nm": moment,
                   **emg_measures(nemg),
                   "force_coactivity": 0.5 - 0.008 * moment - 0.2 * lh + 0.03 * rng.normal(),
                   "trunk_stiffness_first": ts1, "trunk_stiffness_second": ts2,
                   "trunk_stiffness_total": ts1 + ts2,
                   "sm_hand_n": 350 - 3 * moment - 200 * lh + 20 * u + 20 * rng.normal(),
                   "sm_t1_n": 20 * (ts1 + ts2) + 100 * rng.normal(),
                   "critical_q": 3 + 0.05 * moment + 0.5 * rng.normal(),
                   "l5s1_compression_n": 1500 + 20 * moment, "l5s1_shear_n": 400 + 7 * moment,
                   "converged": True, "feasible": True, "max_residual_nm": 1e-6, "stable": True,
                   "q": 70.0, "t11_deg": 0.0, "s1_deg": 0.0, "iterations": 8,
                   **{f"nemg_{e}": v for e, v in nemg.items()}, "ingest_flags": ""}
            rows.append({k: row.get(k) for k in COLUMNS})
    df = pd.DataFrame(rows, columns=list(COLUMNS))
    df.loc[4, ["converged", "iterations", "max_residual_nm"]] = [False, 50, 2e-3]
    df.loc[5, "ingest_flags"] = "hum:multifidus_l:run-1"
    return df


EXCLUSIONS = pd.DataFrame([{"participant_id": "sub-99", "task": "", "stage": "ingest",
                            "reason": "ingest: sub-99_task-mvcext_run-2.c3d: not a C3D file"}])


def _build(out: Path, cohort=None, **kw) -> dict:
    return build_report(synthetic_cohort() if cohort is None else cohort, out_dir=out,
                        exclusions=kw.pop("exclusions", EXCLUSIONS),
                        validation=kw.pop("validation", VALIDATION),
                        params=kw.pop("params", merge_params(None)), params_source="defaults",
                        cohort_source="synthetic", **kw)


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    metrics = _build(out)
    return out, metrics, (out / "report.html").read_text(encoding="utf-8")


def _images(html: str) -> list[str]:
    return re.findall(r'<img src="([^"]*)"', html)


def test_every_section_and_figure_is_in_the_page(built):
    out, _, html = built
    for anchor in SECTIONS:
        assert f'<section id="{anchor}">' in html, anchor
        assert f'href="#{anchor}"' in html, anchor
    figures = re.findall(r'<figure id="([^"]+)"><img src="data:image/svg\+xml;base64,', html)
    assert figures == list(FIGURES)
    for src, name in zip(_images(html), FIGURES, strict=True):
        svg = base64.b64decode(src.split(",", 1)[1]).decode("utf-8")
        root = ET.fromstring(svg)                       # well-formed SVG
        assert root.tag == "{http://www.w3.org/2000/svg}svg"
        assert svg == (out / "figures" / f"{name}.svg").read_text(encoding="utf-8")
    for text in ("Table 2: EMG-based parameters", "Table 3: model-based parameters",
                 "Table 4: stability measures",
                 "sub-99_task-mvcext_run-2.c3d: not a C3D file", "hum:multifidus_l:run-1",
                 "Kept but not converged", "band-pass", "effective order 16", "30-450 Hz"):
        assert text.lower() in html.lower(), text


class _Tables(HTMLParser):
    """The tables of one section of the page: [(header cells, [row cells])], cell text
    unescaped, markup dropped."""

    def __init__(self, html: str, anchor: str):
        super().__init__()
        self.tables, self._cell, self._row = [], None, None
        start = html.index(f'<section id="{anchor}">')
        self.feed(html[start:html.index("</section>", start)])

    def handle_starttag(self, tag, attrs):
        if tag == "table":
            self.tables.append(([], []))
        elif tag == "tr":
            self._row = []
        elif tag in ("td", "th"):
            self._cell = ""

    def handle_endtag(self, tag):
        if tag in ("td", "th") and self._row is not None:
            self._row.append(self._cell.strip())
            self._cell = None
        elif tag == "tr":
            head, rows = self.tables[-1]
            (head.extend if not head else rows.append)(self._row)
            self._row = None

    def handle_data(self, data):
        if self._cell is not None:
            self._cell += data


def _analysis_rows(cohort: pd.DataFrame) -> pd.DataFrame:
    """The rows the report analyses (docs/stats.md): the nine tasks, feasible equilibria."""
    return cohort[cohort["task"].isin(SEED_TASKS) & cohort["feasible"].astype(bool)]


def test_the_page_shows_this_cohorts_numbers_and_labels_the_seeds(built):
    """The headline findings: the cohort's r and R^2 (computed here with numpy) under "this
    cohort", seed 003's (typed from its Abstract and section 4.2) under "seed 003"; Fig. 4's
    R^2 are the cohort's; the regression summaries show the cohort's OLS R^2."""
    out, _, html = built
    data = _analysis_rows(synthetic_cohort())

    def r(x, y):
        return float(np.corrcoef(data[x], data[y])[0, 1])

    # seed 003 Abstract: "R^2 = 0.54" (force coactivity, hand-load margin), "Pearson's
    # r=0.96" (total trunk stiffness, T1 margin), "weakly correlated (r~0.35)" (the margins)
    headline = {
        "force coactivity alone explains the hand-load margin (positive association)":
            ("R² = 0.54", f"R² = {r('force_coactivity', 'sm_hand_n') ** 2:.2f} "
                          f"(r = {r('force_coactivity', 'sm_hand_n'):+.2f})"),
        "total trunk stiffness correlates with the T1 margin":
            ("r = 0.96", f"r = {r('trunk_stiffness_total', 'sm_t1_n'):.2f}"),
        "the two margins are only weakly correlated":
            ("r = 0.35", f"r = {r('sm_hand_n', 'sm_t1_n'):.2f}"),
    }
    head, rows = _Tables(html, "summary").tables[0]
    seed_col, cohort_col = head.index("seed 003"), head.index("this cohort")
    found = {}
    for row in rows:
        for claim, (seed, cohort) in headline.items():
            if row[0].startswith(claim):
                found[claim] = (row[seed_col], row[cohort_col])
                assert f"seed 003 {seed}; this cohort {cohort} (" in html, claim
    assert found == headline
    # decisive only if this cohort's values differ from the seed's at 2 decimals (else a page
    # printing the seed's number under "this cohort" would pass)
    assert all(seed.split("= ")[1] not in cohort for seed, cohort in headline.values())

    svg = (out / "figures" / "fig4_margins_vs_parameters.svg").read_text(encoding="utf-8")
    fig4 = [f"R² = {r(x, m) ** 2:.2f}" for m in ("sm_hand_n", "sm_t1_n")
            for x in ("force_coactivity", "trunk_stiffness_second", "trunk_stiffness_total",
                      "emg_back_sum")]
    assert re.findall(r"<!-- (R² = [^ ]+) -->", svg) == fig4   # matplotlib's text comments
    assert "(seed 003: 0.54 for (a) top" in html                # the seed's, in the caption

    summaries = {row[0]: row for _, table_rows in _Tables(html, "regressions").tables
                 for row in table_rows if len(row) == 10}      # outcome, OLS R², n, ...
    for label, outcome in (("hand-load stability margin", "sm_hand_n"),
                           ("T1 stability margin", "sm_t1_n"),
                           ("force coactivity", "force_coactivity")):
        fit = smf.ols(f"{outcome} ~ sex_code + load_height_m + external_moment_nm",
                     data=data.assign(sex_code=data["sex"].map({"F": 1, "M": 2}))).fit()
        assert summaries[label][1:3] == [f"{fit.rsquared:.3g}", str(int(fit.nobs))], label


def test_nothing_is_fetched(built):
    _, _, html = built
    for pattern in (r"<script", r"<link", r"@import", r"url\(", r"<iframe", r"<object"):
        assert not re.search(pattern, html, re.I), pattern
    for attr in re.findall(r'(?:src|href)="([^"]*)"', html):
        assert attr.startswith(("data:image/svg+xml;base64,", "#")), attr[:40]
    for src in _images(html):
        svg = base64.b64decode(src.split(",", 1)[1]).decode("utf-8")
        assert "<!DOCTYPE" not in svg and "<image" not in svg
        assert not re.search(r'href="(?!#)', svg)        # only in-document references
    text = re.sub(r'data:[^"]*', "", html) + "".join(
        base64.b64decode(s.split(",", 1)[1]).decode() for s in _images(html))
    assert "http" not in re.sub(r'xmlns(:\w+)?="[^"]*"', "", text)   # namespaces only


def test_tables_metrics_and_plots(built):
    out, metrics, _ = built
    t2 = pd.read_csv(out / "tables" / "table2_emg_parameters_ols.csv")
    assert list(t2.columns) == ["outcome", "predictor", "coef", "std_err", "p_value", "r2", "n"]
    assert set(t2["outcome"]) == {"emg_abd_sum", "emg_back_sum", "emg_coactivity"}
    assert set(t2["predictor"]) == {"intercept", "sex_code", "load_height_m",
                                    "external_moment_nm"}
    mixed = pd.read_csv(out / "tables" / "table4_stability_measures_mixed.csv")
    assert {"group_var", "resid_var", "icc", "r2_conditional"} <= set(mixed.columns)
    side = pd.read_csv(out / "tables" / "table3_model_parameters_ols_vs_mixed.csv")
    assert {"ols_coef", "lmm_coef", "ols_p_value", "lmm_p_value"} <= set(side.columns)
    corr = pd.read_csv(out / "tables" / "table5_correlations.csv")
    assert len(corr) == 15 * 14 // 2
    sel = pd.read_csv(out / "tables" / "table4b_predictor_selection.csv")
    # 1st + 2nd = total trunk stiffness: the rule keeps one of 1st and total
    for _, g in sel.groupby("outcome"):
        kept = set(g.loc[g["kept"], "predictor"])
        assert len(kept & {"trunk_stiffness_first", "trunk_stiffness_total"}) == 1
    bel = pd.read_csv(out / "tables" / "belsley_collinearity.csv")
    assert {"model", "dimension", "condition_index", "intercept"} <= set(bel.columns)
    comp = pd.read_csv(out / "tables" / "seed003_comparison.csv")
    assert comp["headline"].sum() == 7
    assert set(comp["verdict"]) <= {"agrees", "partly", "disagrees", "not estimable"}
    saved = json.loads((out / "metrics.json").read_text())
    assert saved == metrics and saved["subjects_included"] == 6
    assert saved["subject_tasks"] == 54 and saved["subjects_excluded"] == 1
    s = saved["seed003"]
    for verdict in ("agrees", "partly", "disagrees"):
        assert s[f"findings_{verdict}"] == int((comp["verdict"] == verdict).sum()), verdict
    assert s["findings"] == len(comp) == 26     # docs/stats.md: 26 findings of the paper
    for name, spec in PLOTS.items():
        frame = pd.read_csv(out / "plots" / name)
        assert list(frame.columns) == spec["columns"]
        assert {spec["props"]["x"], spec["props"]["y"]} <= set(frame.columns)


def test_a_rebuild_is_byte_identical(built, tmp_path):
    out, _, _ = built
    _build(tmp_path)
    first = sorted(p.relative_to(out) for p in out.rglob("*") if p.is_file())
    assert first == sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if p.is_file())
    for rel in first:
        assert (out / rel).read_bytes() == (tmp_path / rel).read_bytes(), rel


def test_cli_from_the_cohort_table_alone(tmp_path, capsys):
    csv = tmp_path / "cohort_results.csv"
    synthetic_cohort(4).to_csv(csv, index=False)
    out = tmp_path / "out"
    assert report_cli(["report", "--cohort", str(csv), "--out", str(out),
                       "--validation", str(tmp_path / "missing.json")]) == 0
    io = capsys.readouterr()
    assert "missing.json does not exist" in io.err and "4 subjects" in io.out
    html = (out / "report.html").read_text()
    assert 'id="validation"' not in html and "No exclusions file was given" in html
    assert "the packaged defaults (no --params given)" in html
    assert len(_images(html)) == 3
    assert report_cli(["report", "--cohort", str(tmp_path / "nope.csv")]) == 2
    assert "--cohort" in capsys.readouterr().err
    synthetic_cohort(1).drop(columns=["sex"]).to_csv(csv, index=False)
    assert report_cli(["report", "--cohort", str(csv), "--out", str(out)]) == 2
    assert "lacks column(s) sex" in capsys.readouterr().err


def test_an_empty_cohort_still_gives_a_report(tmp_path):
    empty = synthetic_cohort(1).iloc[0:0]
    metrics = _build(tmp_path, cohort=empty)
    html = (tmp_path / "report.html").read_text()
    assert metrics["subjects_included"] == 0 and "No subject-task" in html
    assert 'id="exclusions"' in html and "sub-99" in html
    for name in PLOTS:   # DVC needs every declared output
        assert (tmp_path / "plots" / name).exists()


def test_the_stage_reads_only_its_declared_params(tmp_path, monkeypatch):
    from stages import report

    reports = tmp_path / "reports"
    reports.mkdir()
    synthetic_cohort(3).to_csv(reports / "cohort_results.csv", index=False)
    pd.DataFrame(columns=["participant_id", "task", "stage", "reason"]).to_csv(
        reports / "exclusions.csv", index=False)
    (reports / "validation.json").write_text(json.dumps({"available": False,
                                                         "reason": "no truth files"}))
    pd.DataFrame(columns=list(LIFT_SUMMARY_COLUMNS)).to_csv(reports / "lift_summary.csv",
                                                            index=False)
    from tests.test_report_uncertainty import write_uncertainty_dir

    write_uncertainty_dir(reports / "uncertainty")
    shutil.copy(ROOT / "params.yaml", tmp_path / "params.yaml")
    monkeypatch.chdir(tmp_path)
    assert report.main([]) == 0   # a StageParams mapping raises on any undeclared key
    from stages.common import Target

    target = Target(("sub-01",))
    for p in [*report.outputs(target), *report.metrics(target), *report.plots(target)]:
        assert (tmp_path / p).exists(), p
    html = (reports / "report.html").read_text()
    assert "no truth files" in html and '<section id="uncertainty">' in html


@pytest.mark.slow
@pytest.mark.skipif(shutil.which("chromium") is None, reason="chromium is not installed "
                    "(scripts/check_report_browser.sh installs it)")
def test_the_page_renders_in_headless_chromium(built):
    out, _, _ = built
    proc = subprocess.run(["bash", str(ROOT / "scripts" / "check_report_browser.sh"),
                           str(out / "report.html")], capture_output=True, text=True,
                          timeout=180, env=dict(os.environ, CHECK_NO_INSTALL="1"))
    assert proc.returncode == 0, proc.stdout + proc.stderr
    assert "3 of 3 figures rendered" in proc.stdout
