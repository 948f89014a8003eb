"""The demo truth's forward model (pipeline/synth/forward.py, drivers.py, recovery.py): each
difference does what its documentation says and nothing else, the draws follow their stated
distributions, the driver study's gains and the recovery statistics are what they claim."""

import json

import numpy as np
import pandas as pd
import pytest

from pipeline.analysis import subject_model
from pipeline.anatomy.posture import TaskSpec
from pipeline.anatomy.subject import Subject
from pipeline.config import merge_params
from pipeline.mechanics.equilibrium import build_task
from pipeline.paths import truth_file, truth_sidecar
from pipeline.synth import draw_participants, synth_data, synthesize_subject
from pipeline.synth.drivers import perfect_nemg
from pipeline.synth.forward import (
    ABDOMINAL_GROUPS,
    DIFFERENCES,
    activation_of_excitation,
    draw_forward,
    excitation_of_activation,
    solve_forward_task,
    truth_model,
)
from pipeline.synth.raw_signals import draw_setup
from pipeline.synth.recovery import drivers_summary, quantity_recovery

PARAMS = merge_params(None)
DATA = synth_data()
SUBJECT = Subject(sex="F", age_yr=24.0, height_m=1.64, mass_kg=58.0)


@pytest.fixture(scope="module")
def pipeline_model():
    return subject_model(SUBJECT, PARAMS)[0]


@pytest.fixture(scope="module")
def draws(pipeline_model):
    return draw_forward(np.random.default_rng(7), subject=SUBJECT, model=pipeline_model,
                        data=DATA)


def test_the_nonlinearity_has_its_closed_form_and_inverse():
    # A = -1, a = 0.05: u = ln(1 + 0.05 (e^-1 - 1)) / -1 = -ln(0.9683940) = 0.0321163 (by hand)
    assert float(excitation_of_activation(0.05, -1.0)) == pytest.approx(0.0321163, abs=1e-6)
    assert float(excitation_of_activation(0.05, 0.0)) == 0.05  # A = 0: linear
    a = np.linspace(0.0, 1.0, 11)
    for shape in (-1.5, -0.7, 0.0):
        u = excitation_of_activation(a, shape)
        assert np.allclose(activation_of_excitation(u, shape), a, atol=1e-12)
        assert u[0] == 0.0 and u[-1] == pytest.approx(1.0)  # MVC stays MVC
        if shape < 0:  # EMG below force at low activation (force rising faster than EMG)
            assert np.all(u[1:-1] < a[1:-1])


def test_with_no_difference_the_truth_model_is_the_pipelines(pipeline_model, draws):
    model, _, params = truth_model(SUBJECT, draws, (), base_params=PARAMS)
    assert np.array_equal(model.max_active_force_n, pipeline_model.max_active_force_n)
    assert np.array_equal(model.rhythm, pipeline_model.rhythm)
    assert np.array_equal(model.anatomy.muscles.optimal_fiber_length_m,
                          pipeline_model.anatomy.muscles.optimal_fiber_length_m)
    assert params["model"]["passive_muscle_force"] is False


def test_each_switch_changes_only_its_own_part(pipeline_model, draws):
    m, _, _ = truth_model(SUBJECT, draws, ("sigma_max",), base_params=PARAMS)
    sigma = m.max_active_force_n / m.pcsa_m2
    want = np.array([draws.sigma_max_pa[g] for g in m.anatomy.muscles.groups])
    assert np.allclose(sigma, want, rtol=1e-12)
    assert np.array_equal(m.pcsa_m2, pipeline_model.pcsa_m2)  # sizes are the pipeline's
    assert np.array_equal(m.rhythm, pipeline_model.rhythm)
    m, _, _ = truth_model(SUBJECT, draws, ("rhythm",), base_params=PARAMS)
    assert np.array_equal(m.rhythm, draws.rhythm)
    assert np.array_equal(m.max_active_force_n, pipeline_model.max_active_force_n)


def test_passive_fibres_are_capped_at_the_standing_stretch(draws):
    model, layout, params = truth_model(SUBJECT, draws, ("passive_fibre",), base_params=PARAMS)
    assert params["model"]["passive_muscle_force"] is True
    stand = build_task(model, layout, spec=TaskSpec(posture="stand", hand_load_n=0.0),
                       pelvis_angle_rad=0.0, segment_angle_rad=np.zeros(6), params=params)
    m = model.anatomy.muscles
    stretch = (stand.paths.length_m - m.tendon_slack_length_m) / np.cos(m.pennation_angle_rad) \
        / m.optimal_fiber_length_m
    cap = draws.standing_stretch_max
    assert np.all(stretch <= cap * (1 + 1e-12))
    # Thelen 2003 at the cap, closed form: (exp(4 (s - 1) / 0.6) - 1) / (exp(4) - 1) of Fmax
    at_cap = np.isclose(stretch, cap, rtol=1e-9) & (stretch > 1.0)
    frac = (np.exp(4.0 * (cap - 1.0) / 0.6) - 1.0) / (np.exp(4.0) - 1.0)
    assert at_cap.any()
    assert np.allclose(stand.passive_muscle_force_n[at_cap],
                       frac * model.max_active_force_n[at_cap], rtol=1e-9)


def test_the_abdominals_sit_at_or_above_their_floor_rising_with_the_moment(draws):
    model, layout, params = truth_model(SUBJECT, draws, ("coactivation",), base_params=PARAMS)
    groups = {"EO": "external_oblique", "IO": "internal_oblique", "RA": "rectus_abdominis"}
    for task in ("l5s100", "extended10"):
        ft = solve_forward_task(model, layout, params, draws, ("coactivation",), task=task,
                                t11_deg=0.0, s1_deg=0.0, electrode_groups=DATA["electrode_groups"],
                                q=70.0, q_stiffness=5.0)
        assert ft.converged
        for g in ABDOMINAL_GROUPS:
            floor = draws.coactivation_floor[g] + draws.coactivation_per_nm * ft.hand_moment_nm
            # linear EMG with this switch alone: the excitation is the activation
            assert ft.excitation[groups[g]] == ft.activation[groups[g]]
            assert ft.activation[groups[g]] >= floor * (1 - 1e-9)
    # extended 10 %: load 10 % body weight at the stretched arm's length in front of L5-S1
    assert ft.hand_moment_nm == pytest.approx(0.1 * model.weight_n * 0.55, rel=0.25)


def test_coactivation_draws_follow_lariviere_and_the_sexes_differ(pipeline_model):
    """The EO floor: females 1.9 % MVA above males with a between-subject SD of 1.9 % (the
    Lariviere et al. 2019 effect, d ~ 1): over 4000 draws per sex the means are within
    4 standard errors (4 x 0.019 / sqrt(4000) = 0.0012) of the configured values."""
    men = Subject(sex="M", age_yr=24.0, height_m=1.78, mass_kg=75.0)
    out = {}
    for who in (SUBJECT, men):
        rng = np.random.default_rng(11)
        eo = [draw_forward(rng, subject=who, model=pipeline_model, data=DATA)
              .coactivation_floor["EO"] for _ in range(4000)]
        out[who.sex] = np.array(eo)
    spec = DATA["forward_model"]["coactivation"]["floor"]["EO"]
    for sex in ("F", "M"):
        assert out[sex].mean() == pytest.approx(spec[sex]["mean"], abs=0.0012)
        # the SD is that of the clipped log-normal: within 15 % of the configured 0.019
        assert out[sex].std() == pytest.approx(spec[sex]["sd"], rel=0.15)
    assert out["F"].mean() - out["M"].mean() == pytest.approx(0.019, abs=0.0025)


def test_rhythm_draws_spread_like_the_published_segmental_shares(pipeline_model):
    """Shares log-normal with the published CV (trunk_model.yaml rom_cv), renormalised to sum
    to 1: the renormalisation divides by a sum that co-varies with each share, which lowers
    the spread; the CV of the drawn shares lies within 0.6-1.05 of the published CV and their
    means within 15 % of the published rhythm."""
    rng = np.random.default_rng(5)
    shares = np.array([draw_forward(rng, subject=SUBJECT, model=pipeline_model, data=DATA)
                       .rhythm for _ in range(3000)])
    assert np.allclose(shares.sum(axis=1), 1.0)
    cv = shares.std(axis=0) / shares.mean(axis=0)
    ratio = cv / pipeline_model.rhythm_rom_cv
    assert np.all((ratio > 0.6) & (ratio < 1.05)), ratio
    assert np.allclose(shares.mean(axis=0), pipeline_model.rhythm, rtol=0.15)


def test_perfect_nemg_adds_crosstalk_in_power(draws):
    setup = draw_setup(np.random.default_rng(3), electrodes=list(DATA["electrode_groups"]),
                       data=DATA)
    exc = {e: 0.02 * (k + 1) for k, e in enumerate(DATA["electrode_groups"])}
    assert perfect_nemg(setup=setup, excitation=exc, crosstalk=()) == pytest.approx(exc)
    cross = (("internal_oblique", "external_oblique", 0.1),)
    got = perfect_nemg(setup=setup, excitation=exc, crosstalk=cross)
    gain = {c.label: c.gain_v for c in setup.channels}
    want = np.mean([np.sqrt(exc["internal_oblique"] ** 2 + (0.1 * gain[f"external_oblique_{s}"]
                    / gain[f"internal_oblique_{s}"] * exc["external_oblique"]) ** 2)
                    for s in ("l", "r")])
    assert got["internal_oblique"] == pytest.approx(want, rel=1e-12)
    assert got["external_oblique"] == exc["external_oblique"]


@pytest.fixture(scope="module")
def one_subject(tmp_path_factory):
    root = tmp_path_factory.mktemp("synth")
    participant = draw_participants(seed=20030, n_female=1, n_male=0, data=DATA)[0]
    data = dict(DATA, driver_study={"subjects": [participant.participant_id]})
    synthesize_subject(root, participant, 1, params=PARAMS, data=data)
    return root, participant.participant_id, data


def test_the_truth_file_lists_every_difference_with_its_value(one_subject):
    root, pid, _ = one_subject
    fm = json.loads(truth_sidecar(root, pid).read_text())["forward_model"]
    assert set(DIFFERENCES) | {"recruitment"} == set(fm)
    assert all(entry["source"] for entry in fm.values())
    assert sum(fm["rhythm"]["truth"].values()) == pytest.approx(1.0)
    assert fm["rhythm"]["truth"] != fm["rhythm"]["pipeline"]
    assert set(fm["coactivation"]["excitation_floor"]) == set(ABDOMINAL_GROUPS)
    assert fm["passive_fibre"]["passive_force_relaxed_standing_n"] > 0.0
    truth = pd.read_csv(truth_file(root, pid), sep="\t")
    assert truth["converged"].all() and truth["sm_t1_n"].notna().all()


def test_the_same_seed_gives_the_same_bytes(one_subject, tmp_path):
    root, pid, data = one_subject
    participant = draw_participants(seed=20030, n_female=1, n_male=0, data=DATA)[0]
    synthesize_subject(tmp_path, participant, 1, params=PARAMS, data=data)
    for path in sorted((root / pid).iterdir()):
        assert (tmp_path / pid / path.name).read_bytes() == path.read_bytes(), path.name


def test_driver_study_gains_are_one_where_nothing_differs(one_subject):
    """Variant 'none': the truth model is the pipeline's and the perfect nEMG is the
    activation, so an electrode whose fascicles are exactly the truth's group under it
    (longissimus T11: LTpT, multifidus: MF, external oblique: EO, rectus: RA) has truth gain
    force / (fmax x activation) = 1; the others drive deep muscles too (QL, LD, Ps)."""
    root, pid, _ = one_subject
    table = pd.read_csv(root / pid / f"{pid}_truth_drivers.tsv", sep="\t")
    assert set(table["variant"]) == {"none", "all", *DIFFERENCES}
    assert (table["quantity"] != "error").all()
    none = table[(table["variant"] == "none")]
    for e in ("longissimus_t11", "multifidus", "external_oblique", "rectus_abdominis"):
        g = none[none["quantity"] == f"gain_{e}"]["truth"].dropna()
        assert np.allclose(g, 1.0, rtol=1e-4), e  # the truth file rounds to 6 digits
    # the 'all' variant is the truth file's own truth
    truth = pd.read_csv(truth_file(root, pid), sep="\t").set_index("task")
    allv = table[(table["variant"] == "all") & (table["quantity"] == "l5s1_compression_n")]
    for task, value in zip(allv["task"], allv["truth"], strict=True):
        assert value == pytest.approx(truth.loc[task, "l5s1_compression_n"], rel=1e-5)


def test_quantity_recovery_and_driver_summary_on_constructed_errors():
    rng = np.random.default_rng(0)
    n = 50
    true = rng.uniform(500, 1500, n)
    truth = pd.DataFrame({"participant_id": [f"s{i}" for i in range(n)], "task": "t",
                          "l5s1_compression_n": true, "sm_hand_n": true / 2})
    err = np.linspace(-0.2, 0.2, n)  # |error| uniform over 0-0.2: median 0.1, p90 0.18
    cohort = truth.copy()
    cohort["l5s1_compression_n"] = true * (1 + err)
    cohort["sm_hand_n"] = true / 2 * 1.3
    rec = quantity_recovery(cohort, truth)["relative"]
    c = rec["l5s1_compression_n"]
    assert c["median"] == pytest.approx(0.0, abs=1e-12)
    assert c["median_abs"] == pytest.approx(np.median(np.abs(err)), rel=1e-12)
    assert c["p90_abs"] == pytest.approx(np.percentile(np.abs(err), 90), rel=1e-12)
    assert rec["sm_hand_n"]["median"] == pytest.approx(0.3)
    rows = []
    for variant, factor in (("none", 1.1), ("rhythm", 1.1), ("sigma_max", 1.5), ("all", 1.5)):
        for i in range(5):
            rows.append({"participant_id": "s", "variant": variant, "task": f"t{i}",
                         "quantity": "l5s1_compression_n", "truth": 100.0 + i,
                         "pipeline": (100.0 + i) * factor})
    d = drivers_summary(pd.DataFrame(rows))["drivers"]["l5s1_compression_n"]
    assert d["baseline_median_abs"] == pytest.approx(0.1)
    assert d["change_median_abs"] == pytest.approx({"rhythm": 0.0, "sigma_max": 0.4})
    assert d["largest"] == "sigma_max"



def test_the_cohorts_truth_emg_varies_like_published_emg():
    """The issue's requirements on the demo cohort, at the truth's excitations (what a
    perfect ingestion would see, before recording noise and MVC normalisation): per task the
    between-subject CV of the back sum >= 0.2 (published MVC-normalised erector spinae EMG:
    0.27-0.39, docs/signals.md) and the abdominal sum rising with the hand-load moment (OLS,
    p < 0.05). The 40 subjects of the committed participants table, forward model only."""
    from pathlib import Path

    import scipy.stats as sps

    from pipeline.participants import read_participants
    from pipeline.paths import participants_file
    from pipeline.synth import _stream
    from pipeline.synth.truth import draw_rotations, subject_truth
    from pipeline.vocabulary import POSTURE_LOADS, task_name

    people = read_participants(participants_file(Path(__file__).parents[1] / "subjects"))
    tasks = [task_name(p, load) for p, load in POSTURE_LOADS]
    back = ("longissimus_t11", "longissimus_l1", "iliocostalis", "multifidus")
    abd = ("external_oblique", "internal_oblique", "rectus_abdominis")
    rows = []
    for k, p in enumerate(people, start=1):
        rng = _stream(PARAMS["synth"]["seed"], k, 1)  # the stream synthesize_subject uses
        rotations = draw_rotations(rng, data=DATA, runs=DATA["timing"]["runs"])
        d = draw_forward(rng, subject=p.subject, model=subject_model(p.subject, PARAMS)[0],
                         data=DATA)
        truth = subject_truth(subject=p.subject, params=PARAMS, data=DATA, draws=d,
                              rotations=rotations, tasks=tasks)
        for task, tt in truth.tasks.items():
            rows.append({"task": task, "moment": tt.hand_moment_nm,
                         "back": sum(tt.excitation[e] for e in back),
                         "abd": sum(tt.excitation[e] for e in abd)})
    df = pd.DataFrame(rows)
    assert len(df) == 9 * len(people) == 360
    cv = df.groupby("task")["back"].agg(lambda x: x.std() / x.mean())
    assert (cv >= 0.2).all(), cv.to_dict()
    fit = sps.linregress(df["moment"], df["abd"])
    assert fit.slope > 0 and fit.pvalue < 0.05
