"""pipeline/mechanics: the cases the mutation run found untested (scripts/mutation.py).

Expected values: the .osim oracle's level balance (tests/osim_oracle.py) for a whole analysis;
an analysis rebuilt from its JSON record; separable QPs and cubed-stress problems whose optimum
is known in closed form (a water-filling solution, the stationarity conditions solved for the
one multiplier with brentq), so the refined optimum can be asked to 1e-12; KKT residuals
computed by hand; Thelen's passive curve at stretches where it is a closed form; the gain
weights, rhythm angles and status text by hand.
"""

from __future__ import annotations

import json
from types import SimpleNamespace

import numpy as np
import pytest
from scipy.optimize import brentq

from pipeline.analysis import analyze_task, equilibrium_record, restore_analysis
from pipeline.config import merge_params
from pipeline.mechanics.equilibrium import emg_gain_weights
from pipeline.mechanics.inertia import InertialLoads, smoothed_derivatives
from pipeline.mechanics.kinematics import rhythm_angles
from pipeline.mechanics.passive import passive_fibre_force_n
from pipeline.mechanics.recruitment import (
    SeparableQP,
    _status,
    min_cubed_stress,
    separable_qp_kkt,
)

from .osim_oracle import load_oracle, oracle_balance

REACH = dict(hand_lever_m=0.45, hand_height_m=0.1, load_kg=8.0, t11_flexion_deg=20.0,
             s1_flexion_deg=6.0)


@pytest.fixture(scope="module")
def osim():
    return load_oracle()


@pytest.mark.parametrize("mode", ["min-cubed-stress", "emg-assisted"])
def test_one_analysis_balances_with_the_files_own_geometry(osim, ref_subject, nemg_example,
                                                           mode):
    """tests/test_oracle_osim.py's check on one task, first in a mutation run (fast)."""
    res = analyze_task(subject=ref_subject, recruitment=mode, stability=False,
                       nemg=nemg_example if mode == "emg-assisted" else None, **REACH)
    eq = res.equilibrium
    assert eq.converged and eq.feasible and eq.solver_status == "solved"
    o = oracle_balance(osim, res)
    scale = max(1.0, float(np.max(np.abs(o["external"]))))
    # two independent geometry paths agree to round-off (1e-9 of the largest moment); the
    # solver's acceptance threshold is residual_tol_rel = 1e-6
    np.testing.assert_allclose(o["external"], eq.external_moment_nm, atol=1e-9 * scale)
    np.testing.assert_allclose(o["muscle"], eq.muscle_moment_nm, atol=1e-9 * scale)
    np.testing.assert_allclose(o["passive"], eq.passive_moment_nm, atol=1e-9 * scale)
    np.testing.assert_allclose(o["compression"], eq.compression_n, rtol=1e-9, atol=1e-6)
    np.testing.assert_allclose(o["shear"], eq.shear_n, rtol=1e-9, atol=1e-6)
    assert np.max(np.abs(o["residual"])) < 1e-6 * scale
    np.testing.assert_allclose(eq.residual_nm, o["residual"], atol=1e-9 * scale)


def test_an_analysis_rebuilt_from_its_record_is_the_same(ref_subject, nemg_example):
    """restore_analysis (what the stability stage runs) from the JSON record: every load,
    moment and the geometry as solved (floats round-trip through JSON exactly). The rectus
    abdominis is silent, so its fascicles have no EMG force and keep a gain of 1."""
    params = merge_params(None)
    nemg = dict(nemg_example, rectus_abdominis=0.0)
    res = analyze_task(subject=ref_subject, recruitment="emg-assisted", nemg=nemg,
                       stability=False, params=params, **REACH)
    silent = res.equilibrium.emg_force_n == 0.0
    assert silent.any() and np.all(res.equilibrium.gain[silent] == 1.0)
    record = json.loads(json.dumps(equilibrium_record(res)))
    back = restore_analysis(subject=ref_subject, record=record, params=params).equilibrium
    eq = res.equilibrium
    for name in ("force_n", "gain", "emg_force_n", "compression_n", "shear_n",
                 "passive_moment_nm", "muscle_moment_nm", "external_moment_nm", "residual_nm",
                 "rhythm_correction_rad", "segment_angle_rad", "rhythm_angle_rad",
                 "rhythm_prior_sd_rad"):
        np.testing.assert_allclose(getattr(back, name), getattr(eq, name), rtol=1e-12,
                                   atol=1e-12, err_msg=name)
    np.testing.assert_allclose(back.task.muscle_moment_arm_m, eq.task.muscle_moment_arm_m,
                               rtol=1e-12, atol=1e-15)
    np.testing.assert_allclose(back.task.pose.origin_m, eq.task.pose.origin_m, atol=1e-15)
    assert (back.recruitment, back.iterations, back.converged, back.feasible,
            back.solver_status) == (eq.recruitment, eq.iterations, eq.converged, eq.feasible,
                                    eq.solver_status)
    assert back.force_change == 0.0
    cubed = analyze_task(subject=ref_subject, recruitment="min-cubed-stress", stability=False,
                         params=params, **REACH)
    record = json.loads(json.dumps(equilibrium_record(cubed)))
    back = restore_analysis(subject=ref_subject, record=record, params=params).equilibrium
    assert back.gain is None and back.emg_force_n is None
    np.testing.assert_allclose(back.compression_n, cubed.equilibrium.compression_n,
                               rtol=1e-12)


# ------------------------------------------------------------------ separable QP


def _water_filling():
    """min sum a (z - t)^2, sum z = b, lo <= z <= hi with the multiplier mu = -1 chosen first:
    z = clip(t + 1 / (2 a), lo, hi) = (0.7 free, 0 at its lower bound, 1.5 at its upper
    bound, 0.625 free), b their sum."""
    a = np.array([1.0, 2.0, 1.0, 4.0])
    t = np.array([0.2, -1.0, 3.0, 0.5])
    lo = np.array([0.0, 0.0, 0.0, -1.0])
    hi = np.array([1.0, 1.0, 1.5, 2.0])
    z = np.array([0.7, 0.0, 1.5, 0.625])
    return np.ones((1, 4)), a, t, lo, hi, np.array([z.sum()]), z


def test_the_refined_optimum_is_exact_and_the_solver_is_set_as_asked():
    m, a, t, lo, hi, b, z = _water_filling()
    qp = SeparableQP(m, a, t, lo, hi, eps=1e-8, max_iter=5000)
    res = qp.solve(b)
    assert res.solved and res.feasible and res.refined and res.status == "solved"
    assert res.x == pytest.approx(z, abs=1e-12)  # the active-set refinement is exact
    assert res.iterations == res.info["osqp_iterations"] > 0
    assert res.info["status_polish"] == 1  # polished
    s = qp._solver.settings
    assert (s.eps_abs, s.eps_rel, s.max_iter, bool(s.polishing)) == (1e-8, 1e-8, 5000, True)
    # new values, same shapes: a scaled by 10 (the same optimum), another target and bounds
    t2 = np.array([0.0, 0.0, 0.0, 0.0])
    hi2 = np.array([1.0, 0.2, 1.0, 1.0])
    qp.set_problem(2.0 * m, 10 * a, t2, lo, hi2)
    # 2 sum z = 2.4 -> sum z = 1.2: equal weights a give z = c / a; with z1 capped at 0.2,
    # 1 / a over the others (1, 1, 0.25) share 1.0: c = 1 / 2.25, z = (0.444, 0.2, 0.444, 0.111)
    res = qp.solve(np.array([2.4]))
    c = 1.0 / 2.25
    assert res.refined and res.x == pytest.approx([c, 0.2, c, c / 4], abs=1e-12)


def test_an_unclear_active_set_is_retried_at_a_tighter_tolerance():
    """sum z = 0.9002 over three equal variables, the third bounded below at 0.3: the optimum
    b / 3 = 0.3000667 is inside its bound by 6.7e-5, which OSQP at eps = 1e-2 does not see: the
    first refinement fails, the retry at 1e-10 finds the exact optimum, then the configured
    tolerance is restored."""
    qp = SeparableQP(np.ones((1, 3)), np.ones(3), np.zeros(3), np.array([0.0, 0.0, 0.3]),
                     np.ones(3), eps=1e-2)
    res = qp.solve(np.array([0.9002]))
    assert res.refined and res.solved
    assert res.x == pytest.approx(np.full(3, 0.9002 / 3), abs=1e-12)
    assert res.iterations > res.info["osqp_iterations"]  # both solves counted
    s = qp._solver.settings
    assert (s.eps_abs, s.eps_rel) == (1e-2, 1e-2)


def test_a_weakly_active_bound_is_refined_exactly():
    """z0's target sits on its lower bound and the optimum leaves it there with a zero
    multiplier (degenerate): min (z0)^2 + (z1 - 1)^2 + (z2 - 1)^2, z1 + z2 = 2, z0 >= 0:
    z = (0, 1, 1), every reduced gradient 0."""
    m = np.array([[0.0, 1.0, 1.0]])
    qp = SeparableQP(m, np.ones(3), np.array([0.0, 1.0, 1.0]), np.zeros(3), np.full(3, 5.0))
    res = qp.solve(np.array([2.0]))
    assert res.refined and res.x == pytest.approx([0.0, 1.0, 1.0], abs=1e-12)


def test_an_iteration_limit_is_flagged_not_solved():
    """Two OSQP iterations cannot solve the water-filling problem: the iterate is returned
    clipped to the box, flagged unsolved, feasible only if it meets M z = b to 1e-6 of b."""
    m, a, t, lo, hi, b, z = _water_filling()
    res = SeparableQP(m, a, t, lo, hi, max_iter=2).solve(b)
    assert res.solved is False and res.refined is False
    assert res.status == "maximum_iterations_reached" and res.iterations == 2
    assert np.all(res.x >= lo) and np.all(res.x <= hi)
    residual = float(np.max(np.abs(m @ res.x - b)))
    assert res.feasible == (residual <= 1e-6 * max(1.0, float(np.abs(b).max())))
    assert residual > 1e-3 and res.feasible is False  # two iterations are far from it


def test_infeasible_returns_the_closest_attainable_point():
    """Rows z0 + z2 = 0.8 and z1 + z2 = 5 with z2 fixed at 0.5 (equal bounds) and z0, z1 in
    [0, 1]: the second row cannot be met; the least-squares point is z0 = 0.3, z1 = 1."""
    m = np.array([[1.0, 0.0, 1.0], [0.0, 1.0, 1.0]])
    qp = SeparableQP(m, np.ones(3), np.zeros(3), np.array([0.0, 0.0, 0.5]),
                     np.array([1.0, 1.0, 0.5]))
    res = qp.solve(np.array([0.8, 5.0]))
    assert res.feasible is False and res.solved is False and res.status == "primal_infeasible"
    assert res.x == pytest.approx([0.3, 1.0, 0.5], abs=1e-12)
    assert res.iterations == res.info["osqp_iterations"] > 0


def test_kkt_residuals_by_hand():
    m, a, t, lo, hi, b, z = _water_filling()
    k = separable_qp_kkt(m, a, t, lo, hi, b, z)
    assert k["primal_residual"] == pytest.approx(0.0, abs=1e-15)
    assert k["bound_violation"] == 0.0
    assert k["stationarity"] == pytest.approx(0.0, abs=1e-12)
    assert k["dual_sign_violation"] == pytest.approx(0.0, abs=1e-12)
    # grad = 2 a (z - t) = (1, 2, -3, 1); on the free set (0, 3) mu = -1 exactly
    assert k["multipliers"] == pytest.approx([-1.0], abs=1e-12)
    # another point: z = (0.5, 0.2, 1.5, 1.2) (sum 3.4: residual 0.575), z3 inside its bounds
    w = np.array([0.5, 0.2, 1.5, 1.2])
    k = separable_qp_kkt(m, a, t, lo, hi, b, w)
    grad = 2 * a * (w - t)                      # (0.6, 4.8, -3.0, 5.6)
    free = [0, 1, 3]                            # z2 sits at its upper bound
    mu = -np.mean(grad[free])                   # least squares on the free set: -3.6667
    assert k["multipliers"] == pytest.approx([mu], rel=1e-12)
    assert k["primal_residual"] == pytest.approx(0.575, rel=1e-12)
    assert k["stationarity"] == pytest.approx(np.max(np.abs(grad[free] + mu)), rel=1e-12)
    # at the upper bound the reduced gradient must be <= 0: -3 + mu = -6.67, no violation
    assert k["dual_sign_violation"] == 0.0 and k["bound_violation"] == 0.0
    # out of the box by 0.25 below (z0) and 0.1 above (z2): the violation is the larger one;
    # z0 and z2 count as at their bounds, so mu comes from z1 and z3, and the sign condition
    # (reduced gradient >= 0 at a lower bound, <= 0 at an upper one) is checked on z0 and z2
    v = np.array([-0.25, 0.2, 1.6, 0.5])
    k = separable_qp_kkt(m, a, t, lo, hi, b, v)
    assert k["bound_violation"] == pytest.approx(0.25, rel=1e-12)
    g = 2 * a * (v - t)
    mu = -g[[1, 3]].mean()  # z0 at (below) its lower bound, z2 above its upper: not free
    red = g + mu
    assert k["dual_sign_violation"] == pytest.approx(max(0.0, -red[0], red[2]), rel=1e-12)
    # z2 above its upper bound by 0.4 (the larger violation), z1 at its upper bound with a
    # positive reduced gradient: a sign violation there
    v = np.array([0.5, 1.0, 1.9, 0.5])
    k = separable_qp_kkt(m, a, t, lo, hi, b, v)
    assert k["bound_violation"] == pytest.approx(0.4, rel=1e-12)
    g = 2 * a * (v - t)
    mu = -g[[0, 3]].mean()
    red = g + mu
    assert red[1] > 0 and k["dual_sign_violation"] == pytest.approx(max(red[1], red[2]),
                                                                    rel=1e-12)
    # "at a bound" within 1e-7 of max(1, hi - lo): here hi - lo = 10 with lo = -4, so a
    # point 5e-7 above lo counts as at it (and is not free); with hi - lo = 0.5 the band is
    # 1e-7 wide, and 1.5e-7 above lo is free
    m1 = np.ones((1, 2))
    k = separable_qp_kkt(m1, np.ones(2), np.zeros(2), np.array([-4.0, -4.0]),
                         np.array([6.0, 6.0]), np.array([0.0]), np.array([-4.0 + 5e-7, 3.0]))
    assert k["stationarity"] == pytest.approx(0.0, abs=1e-15)  # one free variable: exact
    k = separable_qp_kkt(m1, np.ones(2), np.zeros(2), np.zeros(2), np.full(2, 0.5),
                         np.array([0.0]), np.array([1.5e-7, 0.3]))
    # both free: mu = -(2 1.5e-7 + 0.6) / 2, stationarity |2 z - ...| = 0.3 - 1.5e-7
    assert k["stationarity"] == pytest.approx(0.3 - 1.5e-7, rel=1e-9)
    # everything at a bound: no free variable, the multipliers are zero
    k = separable_qp_kkt(m, a, t, lo, hi, b, np.array([0.0, 0.0, 1.5, -1.0]))
    assert k["multipliers"] == pytest.approx([0.0]) and k["stationarity"] == 0.0


def test_status_text_in_snake_case():
    assert _status(" primal infeasible ") == "primal_infeasible"
    assert _status("solved") == "solved"


# ------------------------------------------------------------------ minimum cubed stress


def _cubed_closed_form(g, e, h, ty, ylo, yhi, b):
    """One row: 3 s^2 = lam g, 2 h (y - t) = lam e (y clipped to its bounds); lam from the
    constraint sum g s + sum e y = b, monotone in lam."""
    def parts(lam):
        s = np.sqrt(lam * g / 3.0)
        y = np.clip(ty + lam * e / (2.0 * h), ylo, yhi)
        return s, y
    lam = brentq(lambda lam: g @ parts(lam)[0] + e @ parts(lam)[1] - b, 1e-12, 1e6,
                 xtol=1e-16, rtol=1e-15)
    return parts(lam)


CUBED = dict(arms=np.array([[0.04, 0.06, 0.05]]), pcsa=np.array([4e-4, 6e-4, 10e-4]),
             e=np.array([[20.0, -15.0]]), h=np.array([300.0, 500.0]),
             ty=np.array([0.01, -0.02]), ylo=np.array([-0.05, -0.01]),
             yhi=np.array([0.05, 0.05]), b=30.0)


@pytest.mark.parametrize("max_iter", [300, 1], ids=["dual", "sqp-fallback"])
def test_cubed_stress_with_extra_variables_against_its_closed_form(max_iter):
    c = CUBED
    u = c["pcsa"] * 1e6
    g = c["arms"][0] * u
    s, y = _cubed_closed_form(g, c["e"][0], c["h"], c["ty"], c["ylo"], c["yhi"], c["b"])
    assert y[1] == c["ylo"][1]  # the second extra variable sits at its lower bound
    res = min_cubed_stress(c["arms"], np.array([c["b"]]), pcsa_m2=c["pcsa"],
                           fmax_n=1e6 * c["pcsa"], extra=c["e"], extra_weight=c["h"],
                           extra_target=c["ty"], extra_lo=c["ylo"], extra_hi=c["yhi"],
                           max_iter=max_iter)
    assert res.solved and res.feasible and res.status == "solved"
    # the dual Newton iteration converges to 1e-10 of b; the SQP stops when the stresses
    # change by less than 1e-8 MPa
    rel = 1e-9 if max_iter == 300 else 1e-6
    assert res.x[:3] == pytest.approx(s * u, rel=rel)
    assert res.x[3:] == pytest.approx(y, rel=rel, abs=1e-12)
    assert ("sqp" in res.info) == (max_iter == 1)
    if max_iter == 1:
        # the one dual iteration and at least one QP; a converged SQP stops before its cap
        # of 100 sub-problems
        assert 2 <= res.iterations < 1 + 100


def test_cubed_stress_beyond_the_muscles_capacity():
    """Twice what the muscles can hold at Fmax: the closest attainable point is every muscle
    at Fmax; the dual runs its 300 iterations, the first QP of the fallback is infeasible."""
    arms = np.array([[0.05, 0.04]])
    pcsa = np.array([5e-4, 8e-4])
    fmax = 6e5 * pcsa
    res = min_cubed_stress(arms, np.array([2.0 * float(arms[0] @ fmax)]), pcsa_m2=pcsa,
                           fmax_n=fmax)
    assert res.feasible is False and res.solved is False
    assert res.status == "primal_infeasible"
    assert res.x == pytest.approx(fmax, rel=1e-12)
    assert res.iterations == 301


# ------------------------------------------------------------------ small functions


def test_gain_weights_share_each_electrodes_moment():
    model = SimpleNamespace(anatomy=SimpleNamespace(muscles=SimpleNamespace(
        electrodes=("a", "a", "b", "c", "d"))))
    # electrode a: moments 1 and 3 (shares 1/4, 3/4); b: 0.5 alone (share 1); c: 0 (share 0);
    # d: 2 alone; divided by 2 sd^2 = 0.5
    w = emg_gain_weights(model, [1, 3, 0.5, 0, 2], gain_sd=0.5)
    assert w == pytest.approx([0.5, 1.5, 2.0, 0.0, 2.0], rel=1e-15)


def test_thelen_passive_curve():
    """F = Fmax (exp(4 (l - 1) / 0.6) - 1) / (e^4 - 1) above the optimal fibre length: Fmax at
    a stretch of 1.6, Fmax / (e^2 + 1) at 1.3, zero at or below 1; the fibre length is the
    muscle-tendon length minus the slack length over cos(pennation)."""
    pen = np.array([0.0, 0.3, 0.3, 0.0, 0.2])
    l_opt = np.full(5, 0.1)
    slack = np.full(5, 0.05)
    stretch = np.array([1.6, 1.3, 1.0, 0.8, 1.45])
    length = slack + stretch * l_opt * np.cos(pen)
    f = passive_fibre_force_n(length_m=length, optimal_fiber_length_m=l_opt,
                              tendon_slack_length_m=slack, pennation_angle_rad=pen,
                              max_isometric_force_n=np.full(5, 500.0))
    e = np.e
    expected = [500.0, 500.0 / (e ** 2 + 1.0), 0.0, 0.0,
                500.0 * (np.exp(3.0) - 1.0) / (e ** 4 - 1.0)]
    assert f == pytest.approx(expected, rel=1e-12, abs=1e-12)


def test_rhythm_angles_distribute_the_rotation():
    # T11 flexed 0.3 rad, S1 0.1 rad: the pelvis at -0.1 (extension positive), -0.2 spread
    pelvis, seg = rhythm_angles([0.5, 0.3, 0.2], s1_flexion_rad=0.1, t11_flexion_rad=0.3)
    assert pelvis == -0.1 and seg == pytest.approx([-0.1, -0.06, -0.04], rel=1e-15)


# ------------------------------------------------------------------ circle wraps


def _shortest_around(p, q, c, r):
    """Length of the shortest path from p to q around the disc (c, r) when the segment cuts
    it: the two tangent lengths plus the arc, r (gamma - alpha_p - alpha_q), gamma the angle
    between p - c and q - c, alpha = arccos(r / distance) (the classic belt formula)."""
    dp, dq = np.linalg.norm(p - c), np.linalg.norm(q - c)
    gamma = np.arccos(np.dot(p - c, q - c) / (dp * dq))
    return (np.sqrt(dp ** 2 - r ** 2) + np.sqrt(dq ** 2 - r ** 2)
            + r * (gamma - np.arccos(r / dp) - np.arccos(r / dq)))


@pytest.mark.parametrize("side", [1.0, -1.0], ids=["below", "above"])
def test_a_wrap_is_the_shortest_path_around_the_circle(side):
    from pipeline.mechanics.muscle_paths import _circle_wrap
    c, r = np.array([0.3, 0.1]), 0.05
    p = c + np.array([-0.12, -0.02 * side])
    q = c + np.array([0.09, -0.01 * side])
    t1, t2, arc = _circle_wrap(p, q, c, r)
    for t, end in ((t1, p), (t2, q)):
        assert np.linalg.norm(t - c) == pytest.approx(r, rel=1e-12)      # on the circle
        assert np.dot(t - c, end - t) == pytest.approx(0.0, abs=1e-15)    # tangent
        assert side * (t - c)[1] < 0.0  # on the side the segment passes
    total = np.linalg.norm(t1 - p) + arc + np.linalg.norm(q - t2)
    assert total == pytest.approx(_shortest_around(p, q, c, r), rel=1e-12)
    # the arc is r times the angle between the tangent points
    cos = np.dot(t1 - c, t2 - c) / r ** 2
    assert arc == pytest.approx(r * np.arccos(np.clip(cos, -1.0, 1.0)), rel=1e-9)


def test_no_wrap_when_the_segment_misses_or_an_end_is_inside():
    from pipeline.mechanics.muscle_paths import _circle_wrap
    c, r = np.zeros(2), 0.05
    # passes 0.06 below the centre; its closest point is inside the segment
    assert _circle_wrap(np.array([-0.1, -0.06]), np.array([0.1, -0.06]), c, r) is None
    # points past the circle along the line: the closest point of the segment is an end
    assert _circle_wrap(np.array([0.06, 0.0]), np.array([0.2, 0.0]), c, r) is None
    # one end inside the circle
    assert _circle_wrap(np.array([-0.02, 0.0]), np.array([0.2, 0.01]), c, r) is None


def test_a_wrapped_path_is_a_helix_over_the_circle():
    """One muscle from body 0 to body 3 over a circle on body 1 (identity pose: local =
    global), with a medio-lateral extent dz: its in-plane path is the shortest path around the
    circle, its 3-D length sqrt(L^2 + dz^2) (a helix of constant slope), its three pieces
    (tangent, chord for the arc, tangent) each with the in-plane fraction L / sqrt(L^2 + dz^2);
    the unwrapped straight muscle next to it keeps its own length."""
    from pipeline.mechanics.kinematics import Pose
    from pipeline.mechanics.muscle_paths import PathLayout, path_geometry
    c, r = np.array([0.3, 0.1]), 0.05
    p, q = c + np.array([-0.12, -0.02]), c + np.array([0.09, -0.01])
    dz = 0.04
    layout = PathLayout(
        n_muscles=2, a_body=np.array([0]), a_local=np.array([[0.0, 0.0]]),
        b_body=np.array([2]), b_local=np.array([[0.03, 0.04]]), muscle=np.array([1]),
        wrapped=((0, 0, p, 3, q, 1, c, r),), dz_m=np.array([0.0]),
        wrapped_dz_m=np.array([dz]))
    pose = Pose(angle_rad=np.zeros(7), origin_m=np.zeros((7, 2)))
    g = path_geometry(layout, pose)
    plane = _shortest_around(p, q, c, r)
    assert g.length_m == pytest.approx([np.hypot(plane, dz), 0.05], rel=1e-12)
    assert list(g.wrap_engaged) == [True, False]
    wrapped = g.muscle == 0
    assert wrapped.sum() == 3
    assert list(g.a_body[wrapped]) == [0, 1, 1] and list(g.b_body[wrapped]) == [1, 1, 3]
    assert g.a_m[wrapped][0] == pytest.approx(p) and g.b_m[wrapped][-1] == pytest.approx(q)
    assert g.plane_fraction[wrapped] == pytest.approx(plane / np.hypot(plane, dz), rel=1e-12)
    assert g.plane_fraction[~wrapped] == pytest.approx([1.0])
    chord = np.linalg.norm(g.b_m[wrapped] - g.a_m[wrapped], axis=1)
    assert g.dz_m[wrapped] == pytest.approx(dz / plane * chord, rel=1e-12)
    # moved away from the circle, the same muscle is one straight segment
    layout_far = PathLayout(
        n_muscles=1, a_body=np.zeros(0, int), a_local=np.zeros((0, 2)),
        b_body=np.zeros(0, int), b_local=np.zeros((0, 2)), muscle=np.zeros(0, int),
        wrapped=((0, 0, p + [0.0, -0.2], 3, q + [0.0, -0.2], 1, c, r),), dz_m=np.zeros(0),
        wrapped_dz_m=np.array([dz]))
    g = path_geometry(layout_far, pose)
    assert not g.wrap_engaged[0] and g.a_m.shape == (1, 2)
    assert g.length_m == pytest.approx([np.hypot(np.linalg.norm(q - p), dz)], rel=1e-12)


# ------------------------------------------------------------------ inertia


def test_three_frames_are_enough_for_the_derivatives():
    # y = 2 + 3 t - 4 t^2 through exactly three frames: the quadratic itself
    t = np.array([0.0, 0.1, 0.25])
    y = 2.0 + 3.0 * t - 4.0 * t * t
    vel, acc = smoothed_derivatives(t, y, half_window_s=0.01, min_points=3)
    assert vel == pytest.approx(3.0 - 8.0 * t, abs=1e-9)
    assert acc == pytest.approx(np.full(3, -8.0), abs=1e-9)
    with pytest.raises(ValueError, match="at least 3 frames"):
        smoothed_derivatives(t[:2], y[:2], half_window_s=0.01, min_points=3)


def test_zero_inertial_loads_have_the_documented_shapes():
    z = InertialLoads.zero(5)
    assert z.mass_force_n.shape == (5, 2) and z.arm_force_n.shape == (3, 2)
    assert z.body_couple_nm.shape == (7,)
    assert not (z.mass_force_n.any() or z.arm_force_n.any() or z.body_couple_nm.any())
