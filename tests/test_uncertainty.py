"""The uncertainty analysis without a cluster: declared distributions and their one-line
errors, the draws' block structure, how a draw enters the model, failed draws and
checkpoints, the tables, Sobol indices of the Ishigami function, the command line."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
import yaml

from pipeline.cli import main as cli_main
from pipeline.config import default_params, merge_params
from pipeline.uncertainty import execute
from pipeline.uncertainty.execute import BatchFailure, run_batches
from pipeline.uncertainty.inputs import (
    LEVELS,
    Distribution,
    InputSpace,
    UncertaintyError,
    default_inputs_file,
    load_inputs,
    settings_from_params,
)
from pipeline.uncertainty.model import (
    OUTPUTS,
    SubjectTask,
    draw_nemg,
    evaluate,
    evaluate_safe,
    nominal_values,
    perturbed_model,
)
from pipeline.uncertainty.sampling import DrawTable
from pipeline.uncertainty.sensitivity import (
    ishigami_batch,
    ishigami_indices,
    morris_screening,
    screen_then_sobol,
    sobol_indices,
)
from pipeline.uncertainty.tables import findings_survival, sensitivity_table, task_table
from pipeline.vocabulary import ELECTRODES

ROOT = Path(__file__).resolve().parents[1]
NEMG = json.loads((ROOT / "pipeline/data/examples/nemg_shoulder10.json").read_text())
ST = SubjectTask(participant_id="sub-01", task="shoulder10", sex="F", age_yr=27.5,
                 height_m=1.712, mass_kg=70.2, posture="shoulder", load_pct=10.0,
                 t11_deg=5.0, s1_deg=2.0, nemg=tuple((e, float(NEMG[e])) for e in ELECTRODES))


def _cohort_row(st: SubjectTask) -> dict:
    """The cohort table's row of ``st`` as the pipeline writes it (the nominal analysis)."""
    from pipeline.analysis import analyze_task, equilibrium_record
    from pipeline.cohort import task_row
    from pipeline.records import ParticipantRecord, SolvedTask, StabilityTask
    analysis = analyze_task(subject=st.subject, posture=st.posture, load_pct=st.load_pct,
                            nemg=dict(st.nemg), t11_flexion_deg=st.t11_deg,
                            s1_flexion_deg=st.s1_deg, params=merge_params(None))
    res = analysis.to_dict()
    return task_row(participant=ParticipantRecord(st.participant_id, st.sex, st.age_yr,
                                                  st.height_m, st.mass_kg), task=st.task,
                    solved=SolvedTask(result=res, record=equilibrium_record(analysis),
                                      t11_deg=st.t11_deg, s1_deg=st.s1_deg),
                    stability=StabilityTask.from_analysis(res))

# ----------------------------------------------------------------------- declared inputs


def test_every_declared_input_has_a_source_and_contains_its_nominal_value():
    decls = load_inputs()
    data = yaml.safe_load(default_inputs_file().read_text())["inputs"]
    p = default_params()
    nominal = {"sigma_max_pa": p["model"]["sigma_max_pa"], "q": p["stability"]["q"],
               "q_stiffness": p["stability"]["q_stiffness"], "rhythm_sd_scale": 1.0}
    for name, d in decls.items():
        assert d.source and ("assumption" in d.source or any(ch.isdigit() for ch in d.source))
        assert data[name]["enters"]
        lo, hi = d.dist.bounds()
        assert lo <= nominal.get(name, 1.0) <= hi, name


@pytest.mark.parametrize("patch, message", [
    ({"q": {"dist": "gamma"}}, "inputs.q.dist: 'gamma', expected one of"),
    ({"q": {"low": 200.0}}, "inputs.q: low 200.0 must be below high 170.0"),
    ({"q": {"low": "x"}}, "inputs.q.low: 'x' is not a finite number"),
    ({"q": {"level": "subject"}}, "inputs.q.level: 'subject', expected lab"),
    ({"emg_noise": {"per": None}}, "inputs.emg_noise.per: None, expected electrode"),
    ({"disc_area_factor": {"source": ""}}, "inputs.disc_area_factor.source: every "),
    ({"disc_area_factor": {"sigma": -1.0}}, "inputs.disc_area_factor.sigma: -1.0 must be > 0"),
    ({"disc_area_factor": {"sd": 1.0}}, "inputs.disc_area_factor: unknown key(s) sd"),
    ({"nonsense": {"dist": "uniform"}}, "inputs.nonsense: unknown input"),
])
def test_a_bad_distribution_is_one_line_naming_the_key(tmp_path, patch, message):
    data = yaml.safe_load(default_inputs_file().read_text())
    for name, change in patch.items():
        data["inputs"].setdefault(name, {}).update(change)
    path = tmp_path / "u.yaml"
    path.write_text(yaml.safe_dump(data))
    with pytest.raises(UncertaintyError) as exc:
        load_inputs(path)
    assert message in str(exc.value) and "\n" not in str(exc.value)


@pytest.mark.parametrize("override, message", [
    ({"draws": 1}, "uncertainty.draws: 1, expected an integer >= 2"),
    ({"sampler": "mc"}, "uncertainty.sampler: 'mc', expected lhs or sobol"),
    ({"sampler": "sobol", "draws": 48}, "expected a power of 2 for the sobol sampler"),
    ({"scheduler": "host:8786"}, "uncertainty.scheduler: 'host:8786', expected null or an"),
    ({"sensitivity": {"sobol_n": 100}}, "uncertainty.sensitivity.sobol_n: 100, expected a "
                                        "power of 2"),
    ({"sensitivity": {"subject_tasks": ["sub-01"]}}, "expected a list of 'sub-XX/task'"),
    ({"interval": 1.5}, "uncertainty.interval: 1.5, expected a fraction in (0, 1)"),
])
def test_bad_settings_are_one_line_naming_the_key(override, message):
    with pytest.raises(UncertaintyError) as exc:
        settings_from_params(merge_params({"uncertainty": override}))
    assert message in str(exc.value)


def test_a_misspelt_settings_key_is_the_params_error_with_a_suggestion():
    from pipeline.config import ConfigError
    with pytest.raises(ConfigError, match="uncertainty.draw'; did you mean 'uncertainty.draws'"):
        merge_params({"uncertainty": {"draw": 3}})


def test_inverse_cdfs():
    assert Distribution("uniform", (2.0, 4.0)).ppf([0, 0.5, 1]).tolist() == [2.0, 3.0, 4.0]
    lu = Distribution("loguniform", (0.5, 170.0)).ppf([0, 0.5, 1])
    assert lu[0] == pytest.approx(0.5) and lu[2] == pytest.approx(170.0)
    assert lu[1] == pytest.approx(math.sqrt(0.5 * 170.0))
    ln = Distribution("lognormal", (0.2,))
    assert ln.ppf(0.5) == pytest.approx(1.0)
    lo, hi = ln.bounds()  # truncated to the central 99 %
    assert lo == pytest.approx(math.exp(-0.2 * 2.5758), rel=1e-4) and hi == pytest.approx(
        1 / lo, rel=1e-9)


# ------------------------------------------------------------------------------- draws


def test_draws_share_the_lab_block_cohort_wide_and_the_subject_block_over_its_tasks():
    space = InputSpace(load_inputs())
    table = DrawTable(space, seed=7, draws=16)
    a = table.values("sub-01", "shoulder10")
    b = table.values("sub-01", "l5s100")
    c = table.values("sub-02", "shoulder10")
    nl, ns = len(space.blocks["lab"]), len(space.blocks["subject"])
    assert np.array_equal(a[:, :nl], c[:, :nl])                      # lab: shared
    assert np.array_equal(a[:, nl:nl + ns], b[:, nl:nl + ns])        # subject: shared
    assert not np.array_equal(a[:, nl:nl + ns], c[:, nl:nl + ns])
    assert not np.array_equal(a[:, nl + ns:], b[:, nl + ns:])        # subject-task: own
    # a fresh table (another cohort, another order) gives the same values: keyed by block
    assert np.array_equal(DrawTable(space, seed=7, draws=16).values("sub-02", "shoulder10"), c)
    assert not np.array_equal(DrawTable(space, seed=8, draws=16).values("sub-02",
                                                                        "shoulder10"), c)


def test_every_coordinate_is_latin_hypercube_stratified():
    space = InputSpace(load_inputs())
    table = DrawTable(space, seed=3, draws=20)
    for level in LEVELS:
        key = {"lab": "lab", "subject": "sub-05", "subject_task": "sub-05/l5s105"}[level]
        from pipeline.uncertainty.sampling import unit_block
        u = unit_block(3, f"{level}:{key}", len(space.blocks[level]), 20)
        for j in range(u.shape[1]):
            assert sorted(np.floor(u[:, j] * 20).astype(int)) == list(range(20))
        assert np.allclose(table.block(level, key), space.transform(level, u))


# ------------------------------------------------------------------------- the model


def test_the_nominal_draw_is_the_analysis_itself():
    from pipeline.analysis import analyze_task
    params = merge_params(None)
    res = analyze_task(subject=ST.subject, posture="shoulder", load_pct=10.0,
                       nemg=dict(ST.nemg), t11_flexion_deg=5.0, s1_flexion_deg=2.0,
                       params=params).to_dict()
    out = evaluate(ST, nominal_values(InputSpace(load_inputs()).names), params)
    assert out["l5s1_compression_n"] == res["l5s1_compression_n"]
    assert out["sm_hand_n"] == res["sm_hand_n"] and out["critical_q"] == res["critical_q"]
    assert out["trunk_stiffness_total"] == res["trunk_stiffness_nm_per_rad"]["total"]


def test_scaling_factors_enter_the_subject_model():
    params = merge_params(None)
    base, _ = perturbed_model(ST.subject, params, {})
    m, layout = perturbed_model(ST.subject, params, {"muscle_area_factor": 1.3,
                                                     "disc_area_factor": 1.2,
                                                     "passive_stiffness_factor": 0.5,
                                                     "moment_arm_factor": 1.1})
    assert np.allclose(m.max_active_force_n, 1.3 * base.max_active_force_n, rtol=1e-12)
    assert np.allclose(m.passive.disc_area_m2, 1.2 * base.passive.disc_area_m2, rtol=1e-12)
    assert np.allclose(m.passive.shear_stiffness_n_per_m,
                       1.2 * base.passive.shear_stiffness_n_per_m, rtol=1e-12)
    # bending: s_A^2 by the beam rule, then the passive factor
    assert np.allclose(m.passive.flexion_coefficients_nm,
                       0.5 * 1.44 * base.passive.flexion_coefficients_nm, rtol=1e-12)
    anat = base.anatomy
    for (b, p), (b2, p2) in zip(anat.muscles.points[0], m.anatomy.muscles.points[0],
                                strict=True):
        ref = anat.joint_in_parent_m[0] if b == 0 else anat.joint_in_child_m[b - 1]
        assert b == b2 and p2[1] == p[1]
        assert p2[0] - ref[0] == pytest.approx(1.1 * (p[0] - ref[0]))
    assert layout is not None


def test_params_inputs_and_the_emg_factors():
    from pipeline.uncertainty.model import draw_params
    base = merge_params(None)
    p = draw_params(base, {"sigma_max_pa": 4e5, "q": 20.0, "q_stiffness": 9.0,
                           "rhythm_sd_scale": 2.0, "sigma_max_pa.RA": 7e5})
    assert p["model"]["sigma_max_pa"] == 4e5 and p["stability"]["q"] == 20.0
    assert p["stability"]["q_stiffness"] == 9.0
    assert p["equilibrium"]["rhythm_prior"]["sd_scale"] == 2.0
    assert p["model"]["sigma_max_by_group_pa"]["RA"] == 7e5
    assert p["model"]["sigma_max_by_group_pa"]["EO"] is None  # the others: sigma_max_pa
    assert base["stability"]["q"] == 70.0  # the base is not modified
    n = draw_nemg({"multifidus": 0.4, "iliocostalis": 1.4},
                  {"mvc_effort.multifidus": 0.5, "emg_noise.multifidus": 1.1,
                   "emg_noise.iliocostalis": 1.2})
    assert n["multifidus"] == pytest.approx(0.22) and n["iliocostalis"] == 1.5  # clipped


def test_sigma_max_per_group(tmp_path):
    data = yaml.safe_load(default_inputs_file().read_text())
    data["inputs"]["sigma_max_pa"]["per"] = "group"
    path = tmp_path / "u.yaml"
    path.write_text(yaml.safe_dump(data))
    space = InputSpace(load_inputs(path))
    groups = [n for n in space.names if n.startswith("sigma_max_pa.")]
    assert len(groups) == 10 and "sigma_max_pa" not in space.names
    values = {n: 3e5 for n in groups} | {"sigma_max_pa.RA": 9e5}
    from pipeline.uncertainty.model import draw_params
    params = draw_params(merge_params(None), values)
    m, _ = perturbed_model(ST.subject, params, values)
    ra = np.array([g == "RA" for g in m.anatomy.muscles.groups])
    assert np.allclose(m.max_active_force_n[ra] / m.pcsa_m2[ra], 9e5)
    assert np.allclose(m.max_active_force_n[~ra] / m.pcsa_m2[~ra], 3e5)
    assert evaluate_safe(ST, values, merge_params(None))["error"] == ""


def test_a_failed_draw_is_recorded_not_raised():
    bad = SubjectTask(**{**ST.__dict__, "posture": "nowhere"})
    out = evaluate_safe(bad, {}, merge_params(None))
    assert out["error"].startswith("AnalysisError: task: 'nowhere'")
    assert all(math.isnan(out[o]) for o in OUTPUTS) and out["feasible"] is False


# --------------------------------------------------------------- batches, checkpoints

CALLS: list = []


def _counting(payload):
    CALLS.append(payload["x"])
    if payload["x"] == 3:
        raise RuntimeError("boom")
    return [payload["x"] * 0.1, math.nan if payload["x"] == 4 else float(payload["x"])]


def test_checkpoints_resume_and_a_failed_batch_is_not_fatal(tmp_path, monkeypatch):
    monkeypatch.setattr(execute, "code_fingerprint", lambda: "test")
    CALLS.clear()
    payloads = [{"x": i} for i in range(5)]
    first = run_batches(None, _counting, payloads[:2], checkpoint_dir=tmp_path,
                        progress=False)  # "interrupted" after two batches
    assert CALLS == [0, 1] and len(list(tmp_path.glob("*.json"))) == 2
    CALLS.clear()
    res = run_batches(None, _counting, payloads, checkpoint_dir=tmp_path, progress=False)
    assert CALLS == [2, 3, 4]  # the finished ones were loaded
    assert res[:2] == first == [[0.0, 0.0], [0.1, 1.0]] and res[2] == [0.2, 2.0]
    assert res[3] == BatchFailure("RuntimeError: boom")
    assert res[4][0] == 0.4 and math.isnan(res[4][1])  # NaN survives the JSON round trip
    assert len(list(tmp_path.glob("*.json"))) == 4  # the failure is not checkpointed
    CALLS.clear()
    torn = sorted(tmp_path.glob("*.json"))[0]
    torn.write_text("{torn")
    again = run_batches(None, _counting, payloads, checkpoint_dir=tmp_path, progress=False)
    assert len(CALLS) == 2 and 3 in CALLS  # the torn checkpoint and the failed batch
    assert again[:3] == res[:3] and again[3] == res[3]


def test_a_changed_payload_never_reuses_a_checkpoint(tmp_path, monkeypatch):
    monkeypatch.setattr(execute, "code_fingerprint", lambda: "test")
    CALLS.clear()
    run_batches(None, _counting, [{"x": 1}], checkpoint_dir=tmp_path, progress=False)
    run_batches(None, _counting, [{"x": 2}], checkpoint_dir=tmp_path, progress=False)
    monkeypatch.setattr(execute, "code_fingerprint", lambda: "changed code")
    run_batches(None, _counting, [{"x": 1}], checkpoint_dir=tmp_path, progress=False)
    assert CALLS == [1, 2, 1]


# ---------------------------------------------------------------------- sensitivity


def _ishigami_payload(rows):
    return {"points": rows.tolist()}


def test_ishigami_sobol_indices_within_their_intervals_of_the_analytic_values():
    exact = ishigami_indices()
    df = sobol_indices(None, ishigami_batch, _ishigami_payload, names=["x1", "x2", "x3"],
                       ppf=lambda u: -math.pi + 2 * math.pi * u, outputs=["y"], n=1024,
                       seed=3, batch_size=512, progress=False)
    assert (abs(df["S1"] - exact["S1"]) <= df["S1_conf"]).all()
    assert (abs(df["ST"] - exact["ST"]) <= df["ST_conf"]).all()
    assert (df["S1_conf"] < 0.1).all() and (df["ST_conf"] < 0.1).all()
    assert df["evaluations"].iloc[0] == 1024 * 5
    t = sensitivity_table(df.assign(subject_task="ishigami"))
    assert t.set_index("input").loc["x2", "y"] == f"{df['ST'][1]:.2f} ± {df['ST_conf'][1]:.2f}"


def test_morris_screening_pools_the_weak_inputs():
    # y = 10 x1 + x2 + 0.01 x3 + 0.01 x4: with room for two Sobol groups, x1 stays alone and
    # x2, x3, x4 are pooled
    sobol, morris = screen_then_sobol(
        None, _linear_batch, _ishigami_payload, names=["x1", "x2", "x3", "x4"],
        groups=["x1", "x2", "x3", "x4"], ppf=lambda u: u, outputs=["y"], n=256, seed=1,
        max_sobol_inputs=2, trajectories=8, levels=4, progress=False)
    assert morris.set_index("input")["kept_for_sobol"].to_dict() == {
        "x1": True, "x2": False, "x3": False, "x4": False}
    s = sobol.set_index("input")
    assert list(s.index) == ["x1", "(screened out)"]
    assert s.loc["x1", "S1"] == pytest.approx(100 / 101.0002, abs=0.05)


def _gappy_batch(payload):
    x = np.asarray(payload["points"])
    y = 10 * x[:, 0] + x[:, 1]
    return [[float(v) if a < 0.97 else math.nan] for v, a in zip(y, x[:, 2], strict=True)]


def test_blocks_with_a_failed_evaluation_are_left_out_and_counted():
    kw = dict(names=["x1", "x2", "x3"], ppf=lambda u: u, outputs=["y"], seed=2,
              progress=False)
    s = sobol_indices(None, _gappy_batch, _ishigami_payload, n=256, **kw)
    assert s["note"].iloc[0].startswith(f"{int(s['note'].iloc[0].split()[0])} of 256 base "
                                        "samples left out")
    assert s.set_index("input").loc["x1", "S1"] == pytest.approx(100 / 101, abs=0.1)
    m = morris_screening(None, _gappy_batch, _ishigami_payload, trajectories=20, levels=4,
                         **kw)
    assert (m["trajectories_left_out"] > 0).all() and m["mu_star"].notna().all()


def _linear_batch(payload):
    x = np.asarray(payload["points"])
    return [[float(v)] for v in 10 * x[:, 0] + x[:, 1] + 0.01 * x[:, 2] + 0.01 * x[:, 3]]


# --------------------------------------------------------------------------- tables


def test_a_finding_survives_only_with_the_seeds_sign_in_enough_draws():
    rows = [{"draw": -1, "table": "table4", "outcome": "sm_hand_n",
             "predictor": "load_height_m", "coef": -5.0, "p_value": 0.001, "n": 9}]
    signs = [-1.0] * 19 + [1.0]  # 95 %: survives
    rows += [{"draw": d, "table": "table4", "outcome": "sm_hand_n",
              "predictor": "load_height_m", "coef": s, "p_value": 0.01, "n": 9}
             for d, s in enumerate(signs)]
    f = findings_survival(pd.DataFrame(rows)).set_index("key")
    row = f.loc["coef_sm_hand_load_height"]
    assert row["survives"] and row["share_seed_sign"] == 0.95 and row["nominal"] == -5.0
    assert row["nominal_has_seed_sign"]
    rows[-2]["coef"] = 1.0  # 90 %
    f = findings_survival(pd.DataFrame(rows)).set_index("key")
    assert not f.loc["coef_sm_hand_load_height", "survives"]


def test_the_run_in_process_summarises_and_refits(tmp_path):
    from pipeline.uncertainty.run import run_uncertainty, write_outputs
    cohort = pd.DataFrame([_cohort_row(ST)])
    params = merge_params({"uncertainty": {"draws": 3, "batch_size": 2}})
    res = run_uncertainty(cohort, params, sensitivity=False, progress=False, in_process=True)
    assert len(res.draws) == 3 and list(res.draws["draw"]) == [0, 1, 2]
    assert (res.draws["error"] == "").all()
    s = res.summary.set_index("output")
    assert s.loc["l5s1_compression_n", "n_used"] == 3
    assert s.loc["l5s1_compression_n", "nominal"] == cohort["l5s1_compression_n"].iloc[0]
    assert s.loc["l5s1_compression_n", "lo"] <= s.loc["l5s1_compression_n", "median"] <= \
        s.loc["l5s1_compression_n", "hi"]
    t = task_table(res.summary).set_index("output")
    assert t.loc["critical_q", "subjects"] == 1
    assert t.loc["l5s1_compression_n", "nominal_median"] == s.loc["l5s1_compression_n",
                                                                  "nominal"]
    files = write_outputs(res, tmp_path)
    assert all(f.exists() for f in files)
    assert json.loads((tmp_path / "uncertainty.json").read_text())["analyses"] == 3


# ------------------------------------------------------------------------- command line


def test_cli_bad_setting_is_one_line_exit_2(capsys, tmp_path):
    code = cli_main(["uncertainty", "--draws", "1", "--cohort", str(tmp_path / "x.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "\n" not in err
    assert err.startswith("trunkstab uncertainty: error: uncertainty.draws: 1")


def test_cli_missing_cohort_is_one_line_exit_2(capsys, tmp_path):
    code = cli_main(["uncertainty", "--cohort", str(tmp_path / "none.csv")])
    err = capsys.readouterr().err.strip()
    assert code == 2 and "--cohort: cannot read" in err and "\n" not in err


def test_cli_in_process_run_writes_the_tables(capsys, tmp_path):
    cohort = tmp_path / "cohort.csv"
    pd.DataFrame([_cohort_row(ST)]).to_csv(cohort, index=False)
    code = cli_main(["uncertainty", "--cohort", str(cohort), "--out", str(tmp_path / "u"),
                     "--draws", "2", "--no-sensitivity", "--in-process", "--quiet",
                     "--checkpoint", str(tmp_path / "ck")])
    out = capsys.readouterr().out
    assert code == 0 and "1 subject-tasks x 2 draws = 2 analyses (0 failed" in out
    assert (tmp_path / "u" / "summary.csv").exists()
    assert len(list((tmp_path / "ck" / "draws").glob("*.json"))) == 1


# ------------------------------------------------------------------------------ the stage


def test_the_stage_declares_what_it_reads(tmp_path):
    from pipeline.uncertainty.run import run_uncertainty
    from stages import uncertainty as stage
    from stages.common import COHORT, Target, stage_params
    assert stage.SCOPE == COHORT
    assert stage.PARAMS == ("model", "scaling", "equilibrium", "stability", "uncertainty")
    assert [str(p) for p in stage.inputs(Target(()))] == ["reports/cohort_results.csv"]
    assert [str(p) for p in stage.outputs(Target(()))] == ["reports/uncertainty"]
    from pipeline.uncertainty import inputs as inputs_module
    assert inputs_module.DATA_FILES == ("uncertainty.yaml",)
    (tmp_path / "params.yaml").write_text("uncertainty: {draws: 2}\n")
    params = stage_params("uncertainty", stage.PARAMS, path=tmp_path / "params.yaml")
    res = run_uncertainty(pd.DataFrame([_cohort_row(ST)]), dict(params), sensitivity=False,
                          progress=False, in_process=True)  # the declared keys suffice
    assert (res.draws["error"] == "").all() and len(res.draws) == 2
    assert stage.summary(Target(()), res.meta).startswith(
        "uncertainty: 1 subject-tasks x 2 draws, 0 failed draw(s)")
