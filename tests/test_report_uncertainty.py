"""The report's uncertainty section from a small, hand-written uncertainty directory (the files
``trunkstab uncertainty --out`` writes): the numbers the page shows are those of the tables,
the figures are embedded and written, a rebuild is byte-identical, and a broken directory is
one error naming the file."""

import base64
import json
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import pandas as pd
import pytest

from pipeline.cli.report import main as report_cli
from pipeline.config import merge_params
from pipeline.report.build import build_report
from pipeline.report.uncertainty import (
    INTERVAL_OUTPUTS,
    UncertaintyReadError,
    read_uncertainty,
)
from pipeline.uncertainty.model import OUTPUTS
from pipeline.vocabulary import SEED_TASKS
from tests.test_report import _Tables, synthetic_cohort

TASKS = SEED_TASKS[:3]


def write_uncertainty_dir(d: Path, *, sobol: bool = True) -> Path:
    """A small uncertainty run's outputs: two subjects, three tasks; per task the nominal value
    of output k is 100 (k + 1) x (task index + 1) for sub-01 and 3x that for sub-02, the
    draws' median 0.9x, the interval 0.5x-1.5x."""
    d.mkdir(parents=True, exist_ok=True)
    rows = []
    for t, task in enumerate(TASKS):
        for s, pid in enumerate(("sub-01", "sub-02")):
            for k, out in enumerate(OUTPUTS):
                nom = 100.0 * (k + 1) * (t + 1) * (1 + 2 * s)
                rows.append({"participant_id": pid, "task": task, "output": out,
                             "nominal": nom, "median": 0.9 * nom, "lo": 0.5 * nom,
                             "hi": 1.5 * nom, "n_draws": 8, "n_used": 7, "n_failed": 0,
                             "n_infeasible": 1, "n_unstable": 2})
    pd.DataFrame(rows).to_csv(d / "summary.csv", index=False)
    pd.DataFrame([
        {"key": "a", "claim": "claim A holds", "nominal": 0.5, "share_seed_sign": 1.0,
         "share_significant": 0.9, "survives": True, "rule": "seed's sign in >= 95% of draws"},
        {"key": "b", "claim": "claim B holds", "nominal": -0.2, "share_seed_sign": 0.96,
         "share_significant": None, "survives": True, "rule": "seed's sign in >= 95% of draws"},
        {"key": "c", "claim": "claim C holds", "nominal": 0.1, "share_seed_sign": 0.6,
         "share_significant": 0.1, "survives": False, "rule": "seed's sign in >= 95% of draws"},
    ]).to_csv(d / "findings.csv", index=False)
    pd.DataFrame([{"table": "table2", "outcome": "emg_abd_sum", "predictor": "load_height_m",
                   "nominal": 0.02, "median": 0.02, "lo": 0.01, "hi": 0.03, "draws": 8,
                   "share_nominal_sign": 1.0, "share_significant": 0.5,
                   "sign_stable": True}]).to_csv(d / "coefficients.csv", index=False)
    if sobol:
        pd.DataFrame([{"subject_task": "sub-01/shoulder10", "output": out, "input": inp,
                       "S1": s1, "S1_conf": 0.03, "ST": st, "ST_conf": 0.05,
                       "evaluations": 80, "note": ""}
                      for out in ("sm_hand_n", "sm_t1_n")
                      for inp, s1, st in (("q", 0.61, 0.83), ("sigma_max_pa", 0.10, 0.42),
                                          ("(screened out)", 0.0, 0.01))]
                     ).to_csv(d / "sobol.csv", index=False)
        pd.DataFrame([{"subject_task": "sub-01/shoulder10", "output": "sm_hand_n",
                       "input": inp, "mu_star": 1.0, "mu_star_conf": 0.1, "sigma": 1.0,
                       "mu_star_rel": 1.0, "evaluations": 20, "trajectories_left_out": 0,
                       "kept_for_sobol": kept}
                      for inp, kept in (("q", True), ("sigma_max_pa", True),
                                        ("emg_noise", False))]
                     ).to_csv(d / "morris.csv", index=False)
    else:  # as write_outputs writes an empty table
        pd.DataFrame().to_csv(d / "sobol.csv", index=False)
        (d / "morris.csv").write_text("")
    meta = {"seed": 7, "draws": 8, "sampler": "lhs", "subject_tasks": 6, "analyses": 48,
            "failed_draws": 0, "infeasible_draws": 6, "workers": 2,
            "inputs": {"q": {"dist": "loguniform", "args": [0.5, 170.0], "level": "lab",
                             "per": None, "source": "seed 003 in-vitro range"}}}
    (d / "uncertainty.json").write_text(json.dumps(meta))
    return d


def _build(out: Path, udir: Path) -> tuple[dict, str]:
    metrics = build_report(synthetic_cohort(), out_dir=out, params=merge_params(None),
                           uncertainty=read_uncertainty(udir), cohort_source="synthetic")
    return metrics, (out / "report.html").read_text(encoding="utf-8")


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    base = tmp_path_factory.mktemp("unc")
    udir = write_uncertainty_dir(base / "uncertainty")
    metrics, html = _build(base / "out", udir)
    return base, udir, metrics, html


def test_the_section_shows_the_tables_numbers(built):
    base, _, metrics, html = built
    assert '<section id="uncertainty">' in html and 'href="#uncertainty"' in html
    tables = _Tables(html, "uncertainty").tables
    inputs, intervals, sensitivity, findings = tables
    assert inputs[1] == [["q", "loguniform (0.5, 170)", "lab", "seed 003 in-vitro range"]]
    # per task and output the median over the two subjects (1x and 3x: 2x) of the draws'
    # median (0.9), of lo (0.5) and of hi (1.5); the second task shown
    head, rows = intervals
    assert head[0] == "task" and len(rows) == len(TASKS)
    t = 1
    for j, out in enumerate(INTERVAL_OUTPUTS):
        base_value = 100.0 * (OUTPUTS.index(out) + 1) * (t + 1) * 2   # median of 1x and 3x
        want = f"{0.9 * base_value:.3g} [{0.5 * base_value:.3g}, {1.5 * base_value:.3g}]"
        assert rows[t][1 + j] == want, (out, rows[t])
    assert rows[t][-2:] == ["25", "12.5"]            # 2 and 1 of 8 draws
    head, rows = sensitivity
    assert rows[0][:2] == ["sub-01/shoulder10", "q"] and rows[0][2] == "0.83 ± 0.05"
    head, rows = findings
    assert [r[4] for r in rows] == ["yes", "yes", "no"] and rows[1][3] == "–"
    assert "2 of 3 findings survive" in html and "emg_noise" in html   # screened out
    assert metrics["uncertainty"] == {"draws": 8, "failed_draws": 0, "infeasible_draws": 6,
                                      "findings": 3, "findings_surviving": 2}


def test_figures_and_tables_are_written_and_a_rebuild_is_byte_identical(built, tmp_path):
    base, udir, _, html = built
    out = base / "out"
    for name in ("uncertainty_intervals", "uncertainty_sensitivity"):
        svg = (out / "figures" / f"{name}.svg").read_text(encoding="utf-8")
        assert ET.fromstring(svg).tag == "{http://www.w3.org/2000/svg}svg"
        assert base64.b64encode(svg.encode()).decode() in html
    by_task = pd.read_csv(out / "tables" / "uncertainty_by_task.csv")
    assert len(by_task) == len(TASKS) * len(OUTPUTS)
    assert (out / "tables" / "uncertainty_sobol.csv").exists()
    _build(tmp_path, udir)
    for rel in ("report.html", "figures/uncertainty_intervals.svg",
                "tables/uncertainty_findings.csv"):
        assert (tmp_path / rel).read_bytes() == (out / rel).read_bytes(), rel


def test_no_reference_subject_task_says_so(tmp_path):
    udir = write_uncertainty_dir(tmp_path / "u", sobol=False)
    _, html = _build(tmp_path / "out", udir)
    assert "no Sobol indices" in html
    assert not (tmp_path / "out" / "figures" / "uncertainty_sensitivity.svg").exists()


def test_a_broken_directory_is_one_error_naming_the_file(tmp_path, capsys):
    udir = write_uncertainty_dir(tmp_path / "u")
    (udir / "summary.csv").unlink()
    with pytest.raises(UncertaintyReadError, match=r"summary\.csv: missing"):
        read_uncertainty(udir)
    udir = write_uncertainty_dir(tmp_path / "v")
    pd.read_csv(udir / "findings.csv").drop(columns=["survives"]).to_csv(
        udir / "findings.csv", index=False)
    with pytest.raises(UncertaintyReadError, match=r"findings\.csv: lacks column\(s\) "
                       r"survives"):
        read_uncertainty(udir)
    write_uncertainty_dir(udir)
    (udir / "uncertainty.json").write_text("[1, 2]")
    with pytest.raises(UncertaintyReadError, match=r"uncertainty\.json: expected a JSON "
                       "object"):
        read_uncertainty(udir)
    csv = tmp_path / "cohort.csv"
    synthetic_cohort(3).to_csv(csv, index=False)
    write_uncertainty_dir(udir)
    (udir / "uncertainty.json").write_text("{not json")
    assert report_cli(["report", "--cohort", str(csv), "--out", str(tmp_path / "o"),
                       "--uncertainty", str(udir)]) == 2
    err = capsys.readouterr().err
    assert "--uncertainty" in err and "uncertainty.json: cannot read" in err


def test_a_cohort_with_every_subject_excluded_gives_empty_outputs(tmp_path, monkeypatch):
    """The stage does not fail when there is nothing to analyse: the report reads its empty
    tables (the pipeline goes on to say why every subject was excluded)."""
    import shutil

    from pipeline.cohort import COLUMNS
    from stages import uncertainty

    reports = tmp_path / "reports"
    reports.mkdir()
    pd.DataFrame(columns=list(COLUMNS)).to_csv(reports / "cohort_results.csv", index=False)
    shutil.copy(Path(__file__).resolve().parents[1] / "params.yaml", tmp_path / "params.yaml")
    monkeypatch.chdir(tmp_path)
    assert uncertainty.main([]) == 0
    u = read_uncertainty(reports / "uncertainty")
    assert u.summary.empty and "participant_id" in u.summary.columns and u.findings.empty
    assert u.meta["subject_tasks"] == 0 and "no subject-task" in u.meta["note"]


def test_the_stage_writes_no_wall_time(tmp_path, monkeypatch):
    """reports/uncertainty/ is an output: the same inputs must give the same bytes, so the
    run's wall times are printed, not written."""
    import shutil

    from stages import uncertainty

    reports = tmp_path / "reports"
    reports.mkdir()
    synthetic_cohort(2).to_csv(reports / "cohort_results.csv", index=False)
    params = (Path(__file__).resolve().parents[1] / "params.yaml").read_text()
    for key, value in (("draws", "2"), ("workers", "1"), ("subject_tasks", "[]")):
        params = re.sub(rf"(?m)^(\s+{key}:).*$", rf"\g<1> {value}", params, count=1)
    (tmp_path / "params.yaml").write_text(params)
    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(uncertainty, "run_uncertainty",
                        lambda cohort, params, **kw: _fake_result(cohort, params))
    assert uncertainty.main([]) == 0
    meta = json.loads((reports / "uncertainty" / "uncertainty.json").read_text())
    assert not [k for k in meta if k.startswith("wall_s")] and meta["draws"] == 2
    shutil.rmtree(reports / "uncertainty")


def _fake_result(cohort, params):
    from pipeline.uncertainty.run import empty_result

    result = empty_result(params, reason="a fake run")
    result.meta.update(wall_s_draws=12.5, wall_s_sensitivity=3.0)
    return result
