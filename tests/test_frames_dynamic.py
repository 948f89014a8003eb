"""The dynamic mode's inertial loads: the finite-difference scheme, a rigid trunk swinging at a
known angular acceleration, a static sequence, and a simulated lift with inertia.

Oracles: polynomials (the scheme is exact on quadratics), the continuous least-squares
quadratic's closed form for a sine, the rigid-body equation about a fixed axis (``-I_c alpha``
plus the transfer of the d'Alembert force to the beam point) with the moment of inertia summed
by hand from the model's masses, the static analysis itself (``analyze_task``), and the
lift simulator's truth, whose inertial moment is checked against the rate of change of the
momentum (another route).
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.analysis import analyze_task, subject_model
from pipeline.anatomy.posture import TaskSpec
from pipeline.frames import analyze_frames
from pipeline.io.frames import FrameTable
from pipeline.mechanics.equilibrium import build_task
from pipeline.mechanics.inertia import (
    frame_kinematics,
    inertial_loads,
    smoothed_derivatives,
)
from pipeline.mechanics.kinematics import rhythm_angles
from pipeline.synth.lift import (
    FOUR_ELECTRODES,
    LiftSpec,
    lift_columns,
    momentum_moment_nm,
    simulate_lift,
)
from pipeline.vocabulary import ELECTRODES


def _table(cols: dict, *, source="test") -> FrameTable:
    n = len(cols["time_s"])
    nemg = {k[5:]: np.asarray(v, dtype=float) for k, v in cols.items()
            if k.startswith("nemg_")}
    pos = None
    if "l5s1_x_m" in cols:
        pos = np.stack([cols["l5s1_x_m"], cols["l5s1_y_m"]], axis=1)
    return FrameTable(source=source, time_s=np.asarray(cols["time_s"], dtype=float),
                      t11_deg=np.asarray(cols["t11_deg"], dtype=float),
                      s1_deg=np.asarray(cols["s1_deg"], dtype=float),
                      hand_lever_m=np.asarray(cols["hand_lever_m"], dtype=float),
                      hand_height_m=np.asarray(cols["hand_height_m"], dtype=float),
                      load_n=np.asarray(cols["load_n"], dtype=float), nemg=nemg,
                      l5s1_position_m=pos, lines=np.arange(2, n + 2))


def test_the_scheme_is_exact_on_quadratics_on_an_uneven_grid():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.02, 0.09, 40))
    y = np.stack([1.5 - 2.0 * t + 0.75 * t**2, -0.3 * t**2], axis=1)
    vel, acc = smoothed_derivatives(t, y, half_window_s=0.1, min_points=5)
    np.testing.assert_allclose(vel[:, 0], -2.0 + 1.5 * t, atol=1e-9)  # ends included
    np.testing.assert_allclose(acc[:, 0], 1.5, atol=1e-8)
    np.testing.assert_allclose(acc[:, 1], -0.6, atol=1e-8)
    _, acc_const = smoothed_derivatives(t, np.full(t.size, 2.0), half_window_s=0.1,
                                        min_points=5)
    assert np.max(np.abs(acc_const)) < 1e-10


@pytest.mark.parametrize("freq_hz", [1.0, 2.0])
def test_a_sines_acceleration_is_attenuated_as_the_continuous_fit_predicts(freq_hz):
    """Gain of the least-squares quadratic over [-h, h] (continuous, closed form, with basis 1
    and tau^2: the odd part of the signal does not reach the second derivative) against the
    scheme at 200 Hz (61 points in the window: the discrete fit is within 0.5 % of the
    continuous one)."""
    h = 0.1
    w = 2.0 * np.pi * freq_hz
    s, c = np.sin(w * h), np.cos(w * h)
    normal = np.array([[2 * h, 2 * h**3 / 3], [2 * h**3 / 3, 2 * h**5 / 5]])
    rhs = np.array([2 * s / w, 2 * (h * h * s / w + 2 * h * c / w**2 - 2 * s / w**3)])
    gain = -2.0 * np.linalg.solve(normal, rhs)[1] / w**2
    t = np.arange(0.0, 3.0, 1 / 200)
    y = np.sin(w * t + 0.3)
    _, acc = smoothed_derivatives(t, y, half_window_s=h, min_points=5)
    mid = slice(100, 500)  # away from the one-sided ends
    measured = np.sum(acc[mid] * y[mid]) / np.sum(y[mid] ** 2) / -w**2
    assert measured == pytest.approx(gain, abs=5e-3)
    assert gain < 1.0  # the scheme smooths: the documented attenuation is real


def test_a_rigid_trunk_swinging_at_a_known_angular_acceleration(ref_model, params):
    """T11 = S1 = phi(t) = alpha t^2 / 2 (flexion): no segmental rotation, the pelvis and
    everything above it turn rigidly about the fixed L5-S1 centre c, with the grip turning
    with them (so the arms stay rigid too). At every level k the d'Alembert moment about the
    beam point b_k is, summed by hand over the masses above k (m_i at r_i, own inertia I_i),
    sum (r_i - b_k) x (-m_i a_i) - I_i alpha_m with a_i = alpha_m perp(r_i - c) - omega^2
    (r_i - c) (alpha_m = -alpha: extension-positive angles); at L5-S1 this is the rigid-body
    form -I_c alpha_m + (c - b) x F. Accelerations by the scheme on 1 kHz frames with a
    +-10 ms window: its error is O(h^2 r''''), below 1e-4 of the acceleration here."""
    model = ref_model
    layout = subject_model(model.subject, params)[1]
    alpha = 3.0  # rad/s^2 of flexion
    t = np.arange(0.0, 0.4001, 0.001)
    phi = 0.5 * alpha * t**2
    grip0 = np.array([0.35, 0.05])
    rot = np.stack([np.cos(-phi), -np.sin(-phi), np.sin(-phi), np.cos(-phi)], 1).reshape(-1, 2, 2)
    grip = np.einsum("fij,j->fi", rot, grip0)
    specs = [TaskSpec(posture="custom", hand_load_n=0.0, hand_lever_m=float(g[0]),
                      hand_height_m=float(g[1])) for g in grip]
    pelvis = np.empty(t.size)
    segments = np.empty((t.size, 6))
    for i, p in enumerate(phi):
        pelvis[i], segments[i] = rhythm_angles(model.rhythm, s1_flexion_rad=p,
                                               t11_flexion_rad=p)
    assert np.max(np.abs(segments)) == 0.0  # a rigid rotation
    kin = frame_kinematics(model, pelvis_angle_rad=pelvis, segment_angle_rad=segments,
                           specs=specs)
    loads = inertial_loads(model, kin, time_s=t, half_window_s=0.01, min_points=5)
    arm_kg = [model.arm_segment_mass_kg[s] for s in ("upper_arm", "forearm", "hand")]
    arm_i = [model.arm_segment_inertia_kg_m2[s] for s in ("upper_arm", "forearm", "hand")]
    for i in (50, 200, 350):
        task0 = build_task(model, layout, spec=specs[i], pelvis_angle_rad=pelvis[i],
                           segment_angle_rad=segments[i], params=params)
        task1 = build_task(model, layout, spec=specs[i], pelvis_angle_rad=pelvis[i],
                           segment_angle_rad=segments[i], params=params,
                           inertial_loads=loads[i])
        got = task1.external_moment_nm - task0.external_moment_nm
        c = task0.frames.centre_m[0]
        omega, alpha_m = -alpha * t[i], -alpha
        points = np.concatenate([task0.load_points_m[:-1]])  # masses and arm segments
        kg = np.concatenate([model.mass_kg, arm_kg])
        own = np.concatenate([model.mass_inertia_kg_m2, arm_i])
        bodies = np.concatenate([model.mass_body, [6, 6, 6]])
        expected = np.zeros(6)
        for k in range(6):
            b = task0.frames.beam_point_m[k]
            for r, m, inertia, body in zip(points, kg, own, bodies, strict=True):
                if body <= k:
                    continue
                d = r - c
                acc = alpha_m * np.array([-d[1], d[0]]) - omega**2 * d
                force = -m * acc
                arm = r - b
                expected[k] += arm[0] * force[1] - arm[1] * force[0] - inertia * alpha_m
        np.testing.assert_allclose(got, expected, rtol=2e-4, atol=1e-4)
        # the same at L5-S1 by the rigid-body form about the fixed axis
        above = bodies > 0
        d = points[above] - c
        i_c = float(np.sum(kg[above] * np.sum(d * d, axis=1)) + np.sum(own[above]))
        g_c = np.sum(kg[above, None] * d, axis=0)  # total mass times the centre's offset
        f_da = -(alpha_m * np.array([-g_c[1], g_c[0]]) - omega**2 * g_c)
        cb = c - task0.frames.beam_point_m[0]
        rigid = -i_c * alpha_m + cb[0] * f_da[1] - cb[1] * f_da[0]
        assert got[0] == pytest.approx(rigid, rel=2e-4)
        assert abs(got[0]) > 5.0  # a real inertial moment (alpha = 3 rad/s^2, I_c ~ 5 kg m^2)


def test_a_static_sequence_gives_the_static_result(ref_subject, params, nemg_example):
    """Eight identical frames: the accelerations vanish, so the dynamic mode equals the
    quasi-static one, and both equal analyze_task of the same custom task (frame 1 solved
    cold exactly as analyze_task; the warm-started frames start at that solution)."""
    n = 8
    cols = {"time_s": np.arange(n) / 30.0, "t11_deg": np.full(n, 20.0),
            "s1_deg": np.full(n, 8.0), "hand_lever_m": np.full(n, 0.4),
            "hand_height_m": np.full(n, 0.05), "load_n": np.full(n, 60.0)}
    for e in ELECTRODES:
        cols[f"nemg_{e}"] = np.full(n, nemg_example[e])
    frames = _table(cols)
    static = analyze_task(subject=ref_subject, hand_lever_m=0.4, hand_height_m=0.05,
                          load_kg=60.0 / 9.81, t11_flexion_deg=20.0, s1_flexion_deg=8.0,
                          recruitment="emg-assisted", nemg=nemg_example, params=params,
                          stability=False)
    expected = static.equilibrium.muscle_moment_nm + static.equilibrium.passive_moment_nm
    moments = {}
    for dynamic in (False, True):
        trial = analyze_frames(subject=ref_subject, frames=frames, params=params,
                               dynamic=dynamic)
        out = trial.columns()
        assert all(out["solved"])
        assert np.max(np.abs(out["l5s1_inertial_moment_nm"])) < 1e-9
        moments[dynamic] = np.array(out["l5s1_extension_moment_nm"])
        comp = np.array(out["l5s1_compression_n"])
        # the warm-started frames converge to the first frame's solution (force change and
        # residual tolerances of equilibrium: 1 %, 1e-6; measured ~1e-8)
        np.testing.assert_allclose(comp, comp[0], rtol=1e-6)
        # against analyze_task: the load there is 60 N / 9.81 kg times the model's 9.80665
        # (0.035 % less), which moves the compression by less than 0.2 %
        assert comp[0] == pytest.approx(static.equilibrium.compression_n[0], rel=2e-3)
        assert moments[dynamic][0] == pytest.approx(expected[0], rel=2e-3)
    np.testing.assert_allclose(moments[True], moments[False], atol=1e-6)


def test_the_same_task_as_analyze_task_is_bit_identical_in_its_first_frame(ref_subject, params,
                                                                          nemg_example):
    model, _ = subject_model(ref_subject, params)
    load_n = 5.0 * model.gravity_m_s2  # the model's gravity: exactly analyze_task's 5 kg
    cols = {"time_s": [0.0, 0.1, 0.2], "t11_deg": [30.0] * 3, "s1_deg": [10.0] * 3,
            "hand_lever_m": [0.45] * 3, "hand_height_m": [-0.2] * 3, "load_n": [load_n] * 3}
    for e in ELECTRODES:
        cols[f"nemg_{e}"] = [nemg_example[e]] * 3
    trial = analyze_frames(subject=ref_subject, frames=_table(cols), params=params)
    ref = analyze_task(subject=ref_subject, hand_lever_m=0.45, hand_height_m=-0.2, load_kg=5.0,
                       t11_flexion_deg=30.0, s1_flexion_deg=10.0, recruitment="emg-assisted",
                       nemg=nemg_example, params=params, stability=False).equilibrium
    first = trial.results[0].equilibrium
    np.testing.assert_array_equal(first.force_n, ref.force_n)
    np.testing.assert_array_equal(first.compression_n, ref.compression_n)


@pytest.fixture(scope="module")
def stoop_lift():
    """A 15 kg stoop lift at 15 Hz (the rate of a lab's inverse kinematics) for the
    reference subject, and its truth."""
    from pipeline.anatomy.subject import Subject
    from pipeline.config import merge_params

    params = merge_params(None)
    subject = Subject(sex="M", age_yr=41.8, height_m=1.73, mass_kg=75.1)
    model, layout = subject_model(subject, params)
    spec = LiftSpec(rate_hz=15.0, t11_peak_deg=70.0, s1_peak_deg=25.0, box_kg=15.0)
    truth = simulate_lift(model, layout, spec, params=params)
    return subject, params, model, spec, truth


def test_the_simulators_inertia_agrees_with_the_momentum_route(stoop_lift):
    """The truth's d'Alembert moment at L5-S1 (at its solved posture) against
    -dH_O/dt + b x dP/dt at the rhythm posture: the two differ by the rhythm departures'
    effect on the lever arms (mm) and the 1 ms differences (1e-6): within 1 % of the peak."""
    subject, params, model, spec, truth = stoop_lift
    peak = np.max(np.abs(truth.l5s1_inertial_moment_nm))
    assert peak > 15.0
    for i in range(0, truth.time_s.size, 4):
        other = momentum_moment_nm(model, spec, float(truth.time_s[i]))[0]
        assert truth.l5s1_inertial_moment_nm[i] == pytest.approx(other, abs=0.01 * peak)


def test_dynamic_mode_recovers_a_simulated_lift_and_quasi_static_shows_the_inertia(stoop_lift):
    """Four electrodes (the rest recruited without EMG), 15 Hz frames: the dynamic mode's
    L5-S1 moment within 5 % rms of the truth's peak (the issue's bar); the quasi-static
    mode's rms error is the truth's inertial moment (within 20 %: the two modes also differ in
    their rhythm departures), well above the dynamic mode's."""
    subject, params, model, spec, truth = stoop_lift
    frames = _table(lift_columns(truth, electrodes=FOUR_ELECTRODES, positions=False))
    peak = np.max(np.abs(truth.l5s1_moment_nm))
    inertial_rms = np.sqrt(np.mean(truth.l5s1_inertial_moment_nm**2))
    errors = {}
    for dynamic in (False, True):
        trial = analyze_frames(subject=subject, frames=frames, params=params, dynamic=dynamic)
        cols = trial.columns()
        assert all(cols["solved"]), [t for t, s in zip(cols["time_s"], cols["solved"],
                                                        strict=True) if not s]
        got = np.array(cols["l5s1_extension_moment_nm"])
        errors[dynamic] = float(np.sqrt(np.mean((got - truth.l5s1_moment_nm) ** 2)))
        assert sorted(trial.optimised) == sorted(set(ELECTRODES) - set(FOUR_ELECTRODES))
    assert errors[True] <= 0.05 * peak
    assert errors[False] == pytest.approx(inertial_rms, rel=0.2)
    assert errors[False] > 3.0 * errors[True]
