"""Numerics of the whole-body-vibration tools: HHT-alpha integrator, H1 spectra, excitations.

Reference solutions are closed forms (damped oscillator), ``scipy.integrate.solve_ivp`` at tight
tolerance (nonlinear systems), ``scipy.signal.freqz`` (digital filters) or small formulas written
out here; none is computed with the code under test.
"""

from __future__ import annotations

import math

import numpy as np
import pytest
import scipy.signal
from scipy.integrate import solve_ivp

from pipeline.wbv.excitation import (
    AccelerationCSVError,
    amplitude_from_displacement,
    band_limited_white_noise,
    read_acceleration_csv,
    sine,
)
from pipeline.wbv.hht import (
    NewtonConvergenceError,
    System,
    hht_parameters,
    integrate,
    linear_system,
)
from pipeline.wbv.spectra import apparent_mass, h1_estimate, peak_frequency, transmissibility

# ----------------------------------------------------------------------------- oscillators

M_KG, FN_HZ, ZETA = 2.0, 1.5, 0.05
K_NM = M_KG * (2 * math.pi * FN_HZ) ** 2
C_NSM = 2 * ZETA * math.sqrt(K_NM * M_KG)
F0_N = 3.0
W_FORCE = 2 * math.pi * 0.8  # harmonic forcing (rad/s), off resonance


def _sdof(force):
    return linear_system(mass=[[M_KG]], stiffness=[[K_NM]], damping=[[C_NSM]],
                         external_force=lambda t: np.array([force(t)]))


def _step_exact(t):
    """Displacement and velocity of the oscillator under a step force ``F0`` from rest."""
    wn = math.sqrt(K_NM / M_KG)
    wd = wn * math.sqrt(1 - ZETA**2)
    decay = np.exp(-ZETA * wn * t)
    x = F0_N / K_NM * (1 - decay * (np.cos(wd * t) + ZETA * wn / wd * np.sin(wd * t)))
    v = F0_N / K_NM * decay * (wn**2 / wd) * np.sin(wd * t)
    return x, v


def _harmonic_exact(t):
    """Response to ``F0 sin(W t)`` from rest: steady state plus the free vibration fixing it."""
    wn = math.sqrt(K_NM / M_KG)
    wd = wn * math.sqrt(1 - ZETA**2)
    amp = F0_N / (K_NM - M_KG * W_FORCE**2 + 1j * C_NSM * W_FORCE)  # x_p = Im(amp e^{iWt})
    xp, vp = np.imag(amp * np.exp(1j * W_FORCE * t)), np.imag(1j * W_FORCE * amp
                                                              * np.exp(1j * W_FORCE * t))
    c1 = -np.imag(amp)  # x(0) = 0
    c2 = (-np.imag(1j * W_FORCE * amp) + ZETA * wn * c1) / wd  # v(0) = 0
    decay = np.exp(-ZETA * wn * t)
    xh = decay * (c1 * np.cos(wd * t) + c2 * np.sin(wd * t))
    vh = decay * ((-ZETA * wn * c1 + wd * c2) * np.cos(wd * t)
                  + (-ZETA * wn * c2 - wd * c1) * np.sin(wd * t))
    return xp + xh, vp + vh


def _observed_rates(errors):
    e = np.asarray(errors)
    return np.log2(e[:-1] / e[1:])


# ----------------------------------------------------------------------------- HHT: linear


def test_hht_parameters_follow_hilber_hughes_taylor():
    assert hht_parameters(0.0) == (0.5, 0.25)
    gamma, beta = hht_parameters(-1.0 / 3.0)
    assert gamma == pytest.approx(5.0 / 6.0) and beta == pytest.approx(4.0 / 9.0)
    for bad in (0.01, -0.34):
        with pytest.raises(ValueError, match="alpha"):
            hht_parameters(bad)


def test_linear_sdof_equals_textbook_weighted_force_recursion():
    """Constant mass: identical to M a1 + (1+alpha)(f_int - f_ext)_1 - alpha(...)_0 = 0."""
    alpha, dt, n = -0.2, 0.01, 300
    gamma, beta = (1 - 2 * alpha) / 2, (1 - alpha) ** 2 / 4
    force = lambda t: F0_N * math.sin(W_FORCE * t)  # noqa: E731
    res = integrate(system=_sdof(force), x0=[0.1], v0=[-0.2], dt_s=dt, n_steps=n, alpha=alpha)
    x, v = 0.1, -0.2
    a = (force(0.0) - K_NM * x - C_NSM * v) / M_KG
    for k in range(n):
        t0, t1 = k * dt, (k + 1) * dt
        xp, vp = x + dt * v + dt**2 * (0.5 - beta) * a, v + dt * (1 - gamma) * a
        old = alpha * (K_NM * x + C_NSM * v - force(t0))
        lhs = M_KG + (1 + alpha) * (K_NM * beta * dt**2 + C_NSM * gamma * dt)
        a = (old - (1 + alpha) * (K_NM * xp + C_NSM * vp - force(t1))) / lhs
        x, v = xp + beta * dt**2 * a, vp + gamma * dt * a
        assert res.x[k + 1, 0] == pytest.approx(x, rel=1e-11, abs=1e-14)
        assert res.v[k + 1, 0] == pytest.approx(v, rel=1e-11, abs=1e-13)
        assert res.a_alg[k + 1, 0] == pytest.approx(a, rel=1e-10, abs=1e-11)


@pytest.mark.parametrize("case", ["step", "harmonic"])
def test_second_order_convergence_on_damped_oscillator(case):
    force, exact = {
        "step": (lambda t: F0_N, _step_exact),
        "harmonic": (lambda t: F0_N * math.sin(W_FORCE * t), _harmonic_exact),
    }[case]
    duration_s, errors_x, errors_v = 2.0, [], []
    for dt in (0.01, 0.005, 0.0025, 0.00125):
        res = integrate(system=_sdof(force), x0=[0.0], v0=[0.0], dt_s=dt,
                        n_steps=round(duration_s / dt), alpha=-0.05)
        x_ex, v_ex = exact(res.time_s)
        errors_x.append(np.max(np.abs(res.x[:, 0] - x_ex)))
        errors_v.append(np.max(np.abs(res.v[:, 0] - v_ex)))
        assert np.all(res.newton_iterations == 1)  # linear: one solve per step
    rates_x, rates_v = _observed_rates(errors_x), _observed_rates(errors_v)
    # measured: step x 1.999-2.000, v ~2.00; harmonic similar
    assert np.all((rates_x >= 1.8) & (rates_x <= 2.2)), rates_x
    assert np.all((rates_v >= 1.8) & (rates_v <= 2.2)), rates_v
    assert errors_x[-1] < 1e-3 * F0_N / K_NM  # of the static deflection


def test_linear_system_factorises_once():
    calls = {"tangent": 0, "mass": 0}
    k, c, m = np.diag([4.0, 9.0]), np.diag([0.1, 0.2]), np.eye(2)

    def tangent(x, v):
        calls["tangent"] += 1
        return k, c

    def mass(x):
        calls["mass"] += 1
        return m

    system = System(mass=mass, internal_force=lambda x, v: k @ x + c @ v, tangent=tangent,
                    external_force=lambda t: np.array([1.0, 0.0]), linear=True)
    res = integrate(system=system, x0=[0.0, 1.0], v0=[0.0, 0.0], dt_s=0.01, n_steps=200)
    assert calls == {"tangent": 1, "mass": 1}
    assert np.all(res.newton_iterations == 1)


def test_trapezoidal_rule_conserves_energy_of_undamped_oscillator():
    system = linear_system(mass=[[M_KG]], stiffness=[[K_NM]], damping=[[0.0]],
                           external_force=lambda t: np.zeros(1))
    res = integrate(system=system, x0=[0.02], v0=[0.3], dt_s=0.01, n_steps=10_000, alpha=0.0)
    energy = 0.5 * K_NM * res.x[:, 0] ** 2 + 0.5 * M_KG * res.v[:, 0] ** 2
    # exact conservation in exact arithmetic; round-off measured ~1e-14 over 1e4 steps
    assert np.max(np.abs(energy / energy[0] - 1)) < 1e-12


def _two_modes(alpha, n_steps, dt=1e-3, w_low=2 * math.pi, w_stiff=1e6):
    system = linear_system(mass=np.eye(2), stiffness=np.diag([w_low**2, w_stiff**2]),
                           damping=np.zeros((2, 2)), external_force=lambda t: np.zeros(2))
    res = integrate(system=system, x0=[1.0, 1.0e-6], v0=[0.0, 0.0], dt_s=dt, n_steps=n_steps,
                    alpha=alpha)
    energy_low = 0.5 * (w_low**2 * res.x[:, 0] ** 2 + res.v[:, 0] ** 2)
    energy_stiff = 0.5 * (w_stiff**2 * res.x[:, 1] ** 2 + res.v[:, 1] ** 2)
    return energy_low, energy_stiff


def _amplification_matrix(alpha, omega_dt):
    """One-step map of (x, v, a_alg) for x'' + omega^2 x = 0, built from integrate itself."""
    system = linear_system(mass=[[1.0]], stiffness=[[omega_dt**2]], damping=[[0.0]],
                           external_force=lambda t: np.zeros(1))
    cols = []
    for x0, v0, a_alg0 in np.eye(3):
        res = integrate(system=system, x0=[x0], v0=[v0], a0=[-omega_dt**2 * x0],
                        a_alg0=[a_alg0], dt_s=1.0, n_steps=1, alpha=alpha)
        cols.append([res.x[1, 0], res.v[1, 0], res.a_alg[1, 0]])
    return np.array(cols).T


@pytest.mark.parametrize("alpha", [0.0, -0.05, -0.1, -1.0 / 3.0])
def test_spectral_radius_matches_hht_formula(alpha):
    rho_inf = (1 + alpha) / (1 - alpha)  # HHT spectral radius as omega dt -> infinity
    rho_stiff = np.max(np.abs(np.linalg.eigvals(_amplification_matrix(alpha, 1e6))))
    # measured: within 1e-11 for alpha > -1/3, 7.8e-5 at -1/3 (three roots near 1/2)
    assert rho_stiff == pytest.approx(rho_inf, abs=1e-3)
    rho_slow = np.max(np.abs(np.linalg.eigvals(_amplification_matrix(alpha, 1e-2))))
    assert 1.0 - 1e-9 < rho_slow <= 1.0 + 1e-12  # measured 1 - rho <= 1.9e-10


@pytest.mark.parametrize("alpha", [-0.05, -0.1, -1.0 / 3.0])
def test_alpha_damps_the_stiff_mode_and_spares_the_low_one(alpha):
    n = 400
    e_low, e_stiff = _two_modes(alpha, n)
    assert np.all(np.diff(e_stiff[20:]) < 0)  # monotone decay past the start-up overshoot
    assert e_stiff[-1] < 1e-6 * e_stiff.max()
    # omega dt = 0.0063 for the low mode: measured loss 2e-7 to 6e-7 of the energy in 400 steps
    assert abs(e_low[-1] / e_low[0] - 1) < 1e-5
    e_low0, e_stiff0 = _two_modes(0.0, n)
    assert abs(e_stiff0[-1] / e_stiff0[0] - 1) < 1e-9  # alpha = 0 keeps it


# ----------------------------------------------------------------------------- HHT: nonlinear

CHAIN_M = np.array([1.0, 0.5])
CHAIN_K1, CHAIN_K2, CHAIN_K3, CHAIN_C1, CHAIN_C2 = 40.0, 25.0, 4000.0, 0.4, 0.2


def _chain_force(x, v):
    e1, e2, d1, d2 = x[0], x[1] - x[0], v[0], v[1] - v[0]
    s1 = CHAIN_K1 * e1 + CHAIN_K3 * e1**3 + CHAIN_C1 * d1
    s2 = CHAIN_K2 * e2 + CHAIN_K3 * e2**3 + CHAIN_C2 * d2
    return np.array([s1 - s2, s2])


def _chain_tangent(x, v):
    e1, e2 = x[0], x[1] - x[0]
    k1, k2 = CHAIN_K1 + 3 * CHAIN_K3 * e1**2, CHAIN_K2 + 3 * CHAIN_K3 * e2**2
    return (np.array([[k1 + k2, -k2], [-k2, k2]]),
            np.array([[CHAIN_C1 + CHAIN_C2, -CHAIN_C2], [-CHAIN_C2, CHAIN_C2]]))


def _chain_ext(t):
    return np.array([0.0, 3.0 * math.sin(2 * math.pi * 1.3 * t)])


CHAIN = System(mass=lambda x: np.diag(CHAIN_M), internal_force=_chain_force,
               tangent=_chain_tangent, external_force=_chain_ext, constant_mass=True)


def _chain_reference(x0, v0, time_s):
    def rhs(t, y):
        return np.concatenate([y[2:], (_chain_ext(t) - _chain_force(y[:2], y[2:])) / CHAIN_M])

    sol = solve_ivp(rhs, (time_s[0], time_s[-1]), np.concatenate([x0, v0]), method="DOP853",
                    rtol=1e-12, atol=1e-14, t_eval=time_s)
    return sol.y[:2].T


def test_cubic_spring_chain_matches_solve_ivp_at_second_order():
    x0, v0, duration_s = np.array([0.05, -0.05]), np.zeros(2), 2.0
    runs = [integrate(system=CHAIN, x0=x0, v0=v0, dt_s=dt, n_steps=round(duration_s / dt),
                      newton_tol=1e-12) for dt in (2e-3, 1e-3, 5e-4)]
    ref = _chain_reference(x0, v0, runs[0].time_s)
    scale = np.max(np.abs(ref))
    errors = [np.max(np.abs(r.x[:: 2**i] - ref)) / scale for i, r in enumerate(runs)]
    rates = _observed_rates(errors)  # measured 1.999, 2.000
    assert np.all((rates >= 1.8) & (rates <= 2.2)), rates
    # Richardson extrapolation of the two finest runs: measured 8e-8 of the amplitude
    extrapolated = (4 * runs[2].x[::4] - runs[1].x[::2]) / 3
    assert np.max(np.abs(extrapolated - ref)) / scale < 1e-6
    assert runs[1].newton_iterations.max() <= 2


def test_newton_converges_quadratically_with_the_exact_tangent():
    res = integrate(system=CHAIN, x0=[0.3, -0.3], v0=[0.0, 0.0], dt_s=0.02, n_steps=100,
                    newton_tol=1e-14, record_residuals=True)
    orders = []
    for hist in res.residual_history:
        above = hist[hist > 1e-9]  # well above the round-off floor (~1e-13 N)
        for r0, r1, r2 in zip(above[:-2], above[1:-1], above[2:], strict=True):
            orders.append(math.log(r2 / r1) / math.log(r1 / r0))
    assert len(orders) > 50
    assert np.median(orders) > 1.8  # measured ~2.0
    assert res.newton_iterations.max() <= 6


# Double pendulum: configuration-dependent mass matrix, Coriolis terms in f_int(x, v).
PM1, PM2, PL1, PL2, G = 1.0, 0.7, 0.5, 0.4, 9.81
PA, PB1, PB2 = PM2 * PL1 * PL2, (PM1 + PM2) * G * PL1, PM2 * G * PL2
PI1, PI2 = (PM1 + PM2) * PL1**2, PM2 * PL2**2


def _pend_mass(x):
    c = math.cos(x[0] - x[1])
    return np.array([[PI1, PA * c], [PA * c, PI2]])


def _pend_force(x, v):
    s = math.sin(x[0] - x[1])
    return np.array([PA * s * v[1] ** 2 + PB1 * math.sin(x[0]),
                     -PA * s * v[0] ** 2 + PB2 * math.sin(x[1])])


def _pend_tangent(x, v):
    s, c = math.sin(x[0] - x[1]), math.cos(x[0] - x[1])
    k = np.array([[PA * c * v[1] ** 2 + PB1 * math.cos(x[0]), -PA * c * v[1] ** 2],
                  [-PA * c * v[0] ** 2, PA * c * v[0] ** 2 + PB2 * math.cos(x[1])]])
    return k, np.array([[0.0, 2 * PA * s * v[1]], [-2 * PA * s * v[0], 0.0]])


def _pend_inertia_tangent(x, a):
    s = math.sin(x[0] - x[1])
    return np.array([[-PA * s * a[1], PA * s * a[1]], [-PA * s * a[0], PA * s * a[0]]])


def _pendulum(inertia_tangent):
    return System(mass=_pend_mass, internal_force=_pend_force, tangent=_pend_tangent,
                  external_force=lambda t: np.zeros(2), inertia_tangent=inertia_tangent)


def test_double_pendulum_with_configuration_dependent_mass():
    y0 = np.array([1.2, -0.6, 0.0, 0.0])

    def rhs(t, y):
        return np.concatenate([y[2:], np.linalg.solve(_pend_mass(y[:2]),
                                                      -_pend_force(y[:2], y[2:]))])

    runs = [integrate(system=_pendulum(_pend_inertia_tangent), x0=y0[:2], v0=y0[2:], dt_s=dt,
                      n_steps=round(2.0 / dt), alpha=-0.1, newton_tol=1e-13)
            for dt in (2e-3, 1e-3, 5e-4)]
    sol = solve_ivp(rhs, (0.0, 2.0), y0, method="DOP853", rtol=1e-12, atol=1e-14,
                    t_eval=runs[0].time_s)
    errors = [np.max(np.abs(r.x[:: 2**i] - sol.y[:2].T)) for i, r in enumerate(runs)]
    rates = _observed_rates(errors)  # measured ~1.998; M(x_{n+1}) a_{n+1} + weighted forces: 1.0
    assert np.all((rates >= 1.8) & (rates <= 2.2)), rates
    acc_ref = np.array([rhs(0, y)[2:] for y in sol.y.T])
    errors_a = [np.max(np.abs(r.a[:: 2**i] - acc_ref)) for i, r in enumerate(runs)]
    rates_a = _observed_rates(errors_a)  # the balance acceleration at t_n: measured ~1.999
    assert np.all((rates_a >= 1.8) & (rates_a <= 2.2)), rates_a
    # d(M a)/dx in the Newton matrix: fewer iterations at a large step
    kw = dict(x0=y0[:2], v0=[3.0, -4.0], dt_s=0.03, n_steps=30, newton_tol=1e-13)
    exact = integrate(system=_pendulum(_pend_inertia_tangent), **kw)
    approx = integrate(system=_pendulum(None), **kw)
    assert exact.newton_iterations.sum() < approx.newton_iterations.sum()
    assert np.allclose(exact.x, approx.x, atol=1e-10)


def test_newton_failure_raises_with_step_and_time():
    with pytest.raises(NewtonConvergenceError, match=r"step 1 \(t = 0\.02 s\).*max_newton = 1"):
        integrate(system=CHAIN, x0=[0.3, -0.3], v0=[0.0, 0.0], dt_s=0.02, n_steps=10,
                  max_newton=1)

    def broken(x, v):  # force law that breaks down once the motion is large
        if abs(x[0]) > 0.5:
            return np.full(1, np.nan)
        return np.array([K_NM * x[0]])

    system = System(mass=lambda x: np.array([[M_KG]]), internal_force=broken,
                    tangent=lambda x, v: (np.array([[K_NM]]), np.zeros((1, 1))),
                    external_force=lambda t: np.array([10 * K_NM * t]), constant_mass=True)
    with pytest.raises(NewtonConvergenceError, match="non-finite residual") as info:
        integrate(system=system, x0=[0.0], v0=[0.0], dt_s=0.01, n_steps=1000)
    assert info.value.step > 1 and info.value.time_s == pytest.approx(info.value.step * 0.01)

    wrong = System(mass=CHAIN.mass, internal_force=_chain_force, external_force=_chain_ext,
                   tangent=lambda x, v: tuple(-j for j in _chain_tangent(x, v)),
                   constant_mass=True)
    with pytest.raises(NewtonConvergenceError, match="step 1 "):
        integrate(system=wrong, x0=[0.3, -0.3], v0=[0.0, 0.0], dt_s=0.02, n_steps=10)


def test_singular_matrices_raise():
    zero = linear_system(mass=[[0.0]], stiffness=[[0.0]], damping=[[0.0]],
                         external_force=lambda t: np.ones(1))
    with pytest.raises(ValueError, match="mass matrix at x0 is singular"):
        integrate(system=zero, x0=[0.0], v0=[0.0], dt_s=0.01, n_steps=3)
    with pytest.raises(NewtonConvergenceError, match="singular"):
        integrate(system=zero, x0=[0.0], v0=[0.0], dt_s=0.01, n_steps=3, a0=[1.0])


def test_on_step_state_acts_from_the_next_step():
    """An offset switched on in on_step after step 5 equals a force switched on after t_5."""
    dt, switch = 0.01, 5
    state = {"offset_n": 0.0}

    def on_step(t_s, x, v, a):
        calls.append(t_s)
        if len(calls) == switch:
            state["offset_n"] = -F0_N

    hooked = System(mass=lambda x: np.array([[M_KG]]),
                    internal_force=lambda x, v: np.array([K_NM * x[0] + C_NSM * v[0]
                                                          + state["offset_n"]]),
                    tangent=lambda x, v: (np.array([[K_NM]]), np.array([[C_NSM]])),
                    external_force=lambda t: np.zeros(1), linear=True)
    calls: list[float] = []
    res = integrate(system=hooked, x0=[0.0], v0=[0.0], dt_s=dt, n_steps=100, on_step=on_step)
    ref = integrate(system=_sdof(lambda t: F0_N if t > (switch + 0.5) * dt else 0.0),
                    x0=[0.0], v0=[0.0], dt_s=dt, n_steps=100)
    assert calls == pytest.approx(list(res.time_s[1:]))
    assert np.allclose(res.x, ref.x, rtol=0, atol=1e-14)


# ----------------------------------------------------------------------------- spectra

RATE_HZ = 100.0


def _resonance_filter(fn_hz=4.5, zeta=0.2, rate_hz=RATE_HZ):
    wn = 2 * math.pi * fn_hz
    return scipy.signal.bilinear([wn**2], [1.0, 2 * zeta * wn, wn**2], fs=rate_hz)


def test_h1_recovers_a_known_transfer_function_with_output_noise():
    b, a = _resonance_filter()
    rng = np.random.default_rng(20100506)
    x = rng.standard_normal(int(600 * RATE_HZ))
    y = scipy.signal.lfilter(b, a, x)
    y = y + 0.1 * np.std(y) * rng.standard_normal(y.size)
    est = h1_estimate(input_=x, output=y, rate_hz=RATE_HZ, segment_s=10.0)
    _, truth = scipy.signal.freqz(b, a, worN=est.freq_hz, fs=RATE_HZ)
    good = est.coherence > 0.9
    assert good.sum() > 80
    rel = np.abs(np.abs(est.h1[good]) / np.abs(truth[good]) - 1)
    assert rel.max() < 0.05  # measured 3.0 %
    assert np.abs(np.angle(est.h1[good] / truth[good])).max() < 0.05  # rad
    fine_hz = np.linspace(0.5, 15.0, 50_001)
    _, fine = scipy.signal.freqz(b, a, worN=fine_hz, fs=RATE_HZ)
    resolution_hz = est.freq_hz[1] - est.freq_hz[0]
    peak_hz = peak_frequency(freq_hz=est.freq_hz, response=est.h1, band_hz=(0.5, 15.0))
    assert abs(peak_hz - fine_hz[np.argmax(np.abs(fine))]) <= resolution_hz


def test_peak_frequency_stays_in_its_band():
    freq_hz = np.arange(0.0, 20.0, 0.5)
    response = np.where(freq_hz == 2.0, 10.0, 1.0) + np.where(freq_hz == 9.0, 5.0, 0.0)
    assert peak_frequency(freq_hz=freq_hz, response=response, band_hz=(0.5, 15.0)) == 2.0
    assert peak_frequency(freq_hz=freq_hz, response=response, band_hz=(4.0, 15.0)) == 9.0
    with pytest.raises(ValueError, match="no frequency bin"):
        peak_frequency(freq_hz=freq_hz, response=response, band_hz=(30.0, 40.0))


def test_transmissibility_is_normalised_at_the_reference_frequency():
    b, a = _resonance_filter()
    x = np.random.default_rng(7).standard_normal(int(300 * RATE_HZ))
    y = 0.8 * scipy.signal.lfilter(b, a, x)
    res = transmissibility(input_accel_ms2=x, output_accel_ms2=y, rate_hz=RATE_HZ,
                           segment_s=10.0)
    mod = np.abs(res.h1)
    i05 = int(np.flatnonzero(np.isclose(res.freq_hz, 0.5))[0])
    assert res.ref_freq_hz == 0.5 and res.ref_modulus == pytest.approx(mod[i05], rel=1e-12)
    assert res.normalised[i05] == pytest.approx(1.0, abs=1e-12)
    assert res.ref_modulus == pytest.approx(0.8, rel=0.02)  # |H(0.5 Hz)| = 0.8 * 1.0025
    between = transmissibility(input_accel_ms2=x, output_accel_ms2=y, rate_hz=RATE_HZ,
                               segment_s=10.0, ref_freq_hz=0.55)
    assert between.ref_modulus == pytest.approx(0.5 * (mod[i05] + mod[i05 + 1]), rel=1e-12)
    with pytest.raises(ValueError, match="outside the resolved band"):
        transmissibility(input_accel_ms2=x, output_accel_ms2=y, rate_hz=RATE_HZ,
                         segment_s=10.0, ref_freq_hz=60.0)


def test_apparent_mass_of_a_seated_oscillator_integrated_with_hht():
    """Body mass on a spring-damper over the seat: M(w) = m (k + i w c) / (k - m w^2 + i w c)."""
    m, fn_hz, zeta, rate_hz = 60.0, 4.5, 0.3, 200.0
    k = m * (2 * math.pi * fn_hz) ** 2
    c = 2 * zeta * math.sqrt(k * m)
    seat = band_limited_white_noise(duration_s=40.0, rate_hz=rate_hz, seed=1)
    relative = linear_system(mass=[[m]], stiffness=[[k]], damping=[[c]],
                             external_force=lambda t: np.array(
                                 [-m * np.interp(t, seat.time_s, seat.accel_ms2)]))
    res = integrate(system=relative, x0=[0.0], v0=[0.0], dt_s=1.0 / rate_hz,
                    n_steps=seat.time_s.size - 1)
    force_n = m * (res.a[:, 0] + seat.accel_ms2)  # seat force on the body (dynamic part)
    est = apparent_mass(accel_ms2=seat.accel_ms2, force_n=force_n, rate_hz=rate_hz,
                        segment_s=4.0)
    w = 2 * math.pi * est.freq_hz
    truth = m * (k + 1j * w * c) / (k - m * w**2 + 1j * w * c)
    band = (est.freq_hz >= 1.0) & (est.freq_hz <= 12.0)
    assert np.max(np.abs(np.abs(est.h1[band]) / np.abs(truth[band]) - 1)) < 0.03
    assert est.ref_modulus == pytest.approx(abs(truth[np.isclose(est.freq_hz, 0.5)][0]),
                                            rel=0.03)
    resolution_hz = est.freq_hz[1]
    peak_true = est.freq_hz[band][np.argmax(np.abs(truth[band]))]
    assert abs(peak_frequency(freq_hz=est.freq_hz, response=est.h1, band_hz=(1.0, 12.0))
               - peak_true) <= resolution_hz


def test_h1_rejects_bad_records():
    x = np.zeros(1000)
    with pytest.raises(ValueError, match="differ in length"):
        h1_estimate(input_=x, output=x[:-1], rate_hz=100.0, segment_s=1.0)
    with pytest.raises(ValueError, match="samples per segment"):
        h1_estimate(input_=x, output=x, rate_hz=100.0, segment_s=20.0)
    with pytest.raises(ValueError, match="non-finite"):
        h1_estimate(input_=np.full(1000, np.nan), output=x, rate_hz=100.0, segment_s=1.0)


# ----------------------------------------------------------------------------- excitation


def test_white_noise_has_exact_rms_band_content_and_is_deterministic():
    rate_hz, band = 200.0, (0.5, 15.0)  # seed 001 band, 1 m/s^2 rms
    sig = band_limited_white_noise(duration_s=56.0, rate_hz=rate_hz, seed=1)
    assert sig.rate_hz == rate_hz and sig.accel_ms2.size == 56 * 200
    assert np.sqrt(np.mean(sig.accel_ms2**2)) == pytest.approx(1.0, rel=1e-12)
    assert abs(sig.accel_ms2.mean()) < 1e-12
    freq_hz, psd = scipy.signal.welch(sig.accel_ms2, fs=rate_hz, nperseg=1600)
    inside = (freq_hz >= band[0]) & (freq_hz <= band[1])
    assert psd[inside].sum() / psd.sum() >= 0.99
    flat = (freq_hz >= 1.0) & (freq_hz <= 14.0)
    assert psd[flat].std() / psd[flat].mean() < 0.35  # white in the band (~25 averages)
    again = band_limited_white_noise(duration_s=56.0, rate_hz=rate_hz, seed=1)
    other = band_limited_white_noise(duration_s=56.0, rate_hz=rate_hz, seed=2)
    assert np.array_equal(sig.accel_ms2, again.accel_ms2)
    assert not np.allclose(sig.accel_ms2, other.accel_ms2)
    quarter = band_limited_white_noise(duration_s=10.0, rate_hz=rate_hz, rms_ms2=0.25, seed=3)
    assert np.sqrt(np.mean(quarter.accel_ms2**2)) == pytest.approx(0.25, rel=1e-12)


def test_white_noise_rejects_bad_bands():
    with pytest.raises(ValueError, match="band_hz"):
        band_limited_white_noise(duration_s=10.0, rate_hz=20.0, band_hz=(0.5, 15.0), seed=0)
    with pytest.raises(ValueError, match="band_hz"):
        band_limited_white_noise(duration_s=10.0, rate_hz=200.0, band_hz=(5.0, 2.0), seed=0)
    with pytest.raises(ValueError, match="no FFT bin"):
        band_limited_white_noise(duration_s=1.0, rate_hz=200.0, band_hz=(0.2, 0.4), seed=0)


def test_sine_amplitude_rms_and_ramp():
    sig = sine(freq_hz=5.0, amplitude_ms2=2.0, duration_s=2.0, rate_hz=1000.0, ramp_s=0.5)
    assert sig.accel_ms2[0] == 0.0 and sig.time_s[-1] == pytest.approx(1.999)
    steady = sig.time_s >= 0.5
    assert np.max(np.abs(sig.accel_ms2[steady])) == pytest.approx(2.0, rel=1e-6)
    assert np.max(np.abs(sig.accel_ms2[sig.time_s < 0.1])) < 0.05  # smooth start
    assert np.all(np.abs(np.diff(sig.accel_ms2, 2))[:50] < 1e-3)
    by_rms = sine(freq_hz=5.0, rms_ms2=1.0, duration_s=2.0, rate_hz=1000.0)
    assert np.sqrt(np.mean(by_rms.accel_ms2**2)) == pytest.approx(1.0, rel=1e-9)
    with pytest.raises(ValueError, match="exactly one"):
        sine(freq_hz=5.0, duration_s=1.0, rate_hz=100.0)
    with pytest.raises(ValueError, match="exactly one"):
        sine(freq_hz=5.0, amplitude_ms2=1.0, rms_ms2=1.0, duration_s=1.0, rate_hz=100.0)
    # seed 002 base case: 5 mm displacement amplitude at 5 Hz
    assert amplitude_from_displacement(displacement_m=0.005, freq_hz=5.0) == pytest.approx(
        (10 * math.pi) ** 2 * 0.005)


def _write(tmp_path, text, name="seat.csv"):
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return path


def _rows(n=20, dt=0.005):
    return "".join(f"{k * dt:.6f},{math.sin(k):.6f}\n" for k in range(n))


def test_read_acceleration_csv_good_file(tmp_path):
    path = _write(tmp_path, "time_s,accel_ms2\n" + _rows() + "\n\n")
    rec = read_acceleration_csv(path)
    assert rec.rate_hz == pytest.approx(200.0)
    assert rec.time_s.size == 20 and rec.accel_ms2[1] == pytest.approx(math.sin(1), abs=1e-6)
    t, a, rate = rec  # unpacks as (times, acceleration, rate)
    assert rate == rec.rate_hz


def _replace_line(text, line_no, new):
    lines = text.splitlines()
    lines[line_no - 1] = new
    return "\n".join(lines) + "\n"


GOOD = "time_s,accel_ms2\n" + _rows()


@pytest.mark.parametrize(("text", "fragment"), [
    ("", "line 1: empty file; expected the header 'time_s,accel_ms2'"),
    (_rows(), "line 1: missing column 'time_s'"),
    ("time_s\n" + _rows(), "line 1: missing column 'accel_ms2'"),
    ("time_s,accel_ms2,force_n\n" + _rows(), "line 1: unexpected columns"),
    ("accel_ms2,time_s\n" + _rows(), "line 1: unexpected columns"),
    (_replace_line(GOOD, 4, "0.010000,abc"), "line 4, column accel_ms2: 'abc' is not a number"),
    (_replace_line(GOOD, 5, "x,1.0"), "line 5, column time_s: 'x' is not a number"),
    (_replace_line(GOOD, 6, "0.020000,nan"), "line 6, column accel_ms2: non-finite value"),
    (_replace_line(GOOD, 6, "0.020000,1.0,2.0"), "line 6: expected 2 comma-separated values"),
    (_replace_line(GOOD, 7, ""), "line 7: empty line"),
    (_replace_line(GOOD, 7, "0.010000,0.5"), "line 7, column time_s: time 0.01 s is not greater"),
    (_replace_line(GOOD, 3, "0.000000,0.5"), "line 3, column time_s: time 0 s is not greater"),
    ("time_s,accel_ms2\n" + "".join(f"{t:.6f},0\n" for t in
                                    np.r_[np.arange(10) * 0.005, 0.055 + np.arange(10) * 0.005]),
     "column time_s: non-uniform sampling"),
    ("time_s,accel_ms2\n" + _rows(5), "5 data rows, expected at least 16"),
])
def test_read_acceleration_csv_bad_inputs(tmp_path, text, fragment):
    path = _write(tmp_path, text)
    with pytest.raises(AccelerationCSVError) as info:
        read_acceleration_csv(path)
    message = str(info.value)
    assert message.startswith(f"{path}: ") and "\n" not in message
    assert fragment in message


def test_read_acceleration_csv_missing_file(tmp_path):
    with pytest.raises(AccelerationCSVError, match="cannot read the file"):
        read_acceleration_csv(tmp_path / "absent.csv")


def test_read_acceleration_csv_min_samples_and_grid_tolerance(tmp_path):
    path = _write(tmp_path, "time_s,accel_ms2\n" + _rows(5))
    assert read_acceleration_csv(path, min_samples=5).time_s.size == 5
    jitter = "".join(f"{k * 0.001 + (2e-5 if k == 3 else 0.0):.6f},0\n" for k in range(20))
    path = _write(tmp_path, "time_s,accel_ms2\n" + jitter, name="jitter.csv")
    # one stamp 0.02 intervals off: accepted at grid_tol = 0.05, not at the default 0.01
    assert read_acceleration_csv(path, grid_tol=0.05).rate_hz == pytest.approx(1000.0)
    with pytest.raises(AccelerationCSVError, match="line 5, column time_s: non-uniform"):
        read_acceleration_csv(path)
