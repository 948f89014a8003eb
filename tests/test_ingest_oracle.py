"""Ingestion against an expectation coded in this file: a subject whose recordings are built here.

The C3D files are written with known signals and read back by ``ingest_subject`` (the real
reader, chain, normalisation and combination rules). What the pipeline should report follows
from closed forms coded below, with none of the pipeline's filters, envelope or MVC code:

- |H(f)|^2 of one pass of a digital Butterworth (bilinear transform, pre-warped edges) of the
  orders seed 003 states: an 8th-order band-pass 30-450 Hz (N = 4 poles per edge) and
  fourth-order low-passes; the envelope's 2.5 Hz is the project's (docs/signals.md), the IMU's
  3 Hz is seed 003's. Run forward and backward, the amplitude gain is |H|^2, the power gain |H|^4.
- MVC trials: a 151.3 Hz sine in a smooth burst (rest 0.5 s, ramp 1 s, plateau 2 s), its
  amplitude modulated at 3.5 Hz with depth 1. The rectified mean of a sine is 2/pi of its
  amplitude (151.3 Hz: no harmonic of the rectified, sampled sine aliases to within 2.5 Hz of
  DC below the 76th, whose share is 9e-5), so the envelope is (2/pi) A |H_bp(151.3)|^2 times
  the known amplitude course low-passed (here in the frequency domain with |H_lp|^2); mid-
  plateau its peak is the closed form (2/pi) A |H_bp|^2 (1 + G_lp(3.5 Hz)), tested below.
- Holds: Gaussian noise of known, time-varying rms s(t) (flat 60-400 Hz) plus a movement
  artefact of 10x that rms at 12-22 Hz (flat). Band-passed, it is Gaussian with variance
  v(t) = s(t)^2 G_emg + b^2 G_art, each G the record's power through |H_bp|^4 (Parseval on
  the spectrum drawn here); the rectified mean of zero-mean Gaussian noise of sd sigma is
  sigma sqrt(2/pi); the hold value is the mean over 1.5-4.5 s of that, over the MVC peak.
- Left and right differ (MVC amplitude x1.3 on the right, hold level x1.8): the documented
  rule averages them; a max would be 29 % higher. Runs differ (x1.25); each channel's MVC
  peak lies in a different task and run.
- Inclinations: mounting offset + the run's rotation + a 0.4 Hz sway; each stand run stands
  differently, so the reference is the mean of the two stand runs.

Tolerances: the hold values carry the sampling error of a 3 s window mean of noise, bounded
from the spectrum (see :func:`_window_mean_rel_se`); every other tolerance is stated where used.
"""

from __future__ import annotations

import numpy as np
import pytest

from pipeline.config import merge_params
from pipeline.ingest import ingest_subject
from pipeline.io.c3d import write_c3d
from pipeline.paths import trial_file
from pipeline.vocabulary import ELECTRODES, HOLD_TASKS, MVC_TASKS

PARAMS = merge_params(None)
PID = "sub-01"
EMG_RATE_HZ, IMU_RATE_HZ = 1000.0, 100.0
COUNT_V = 1e-6                      # one ADC count (V)
POINT_SCALE_DEG = 0.002             # one stored point unit (deg)
TRIAL_S = 5.0
N_EMG, N_IMU = int(TRIAL_S * EMG_RATE_HZ), int(TRIAL_S * IMU_RATE_HZ)

# seed 003 section 2.1 (orders as docs/signals.md reads them) and the project's envelope cut-off
BAND_HZ, BAND_N = (30.0, 450.0), 4
ENVELOPE_HZ, ENVELOPE_N = 2.5, 4
WINDOW_S = (1.5, 4.5)               # docs/signals.md: the steady window of a hold
MVC_EDGE_S = 0.25                   # docs/signals.md: not MVC candidates near a trial's ends

CARRIER_HZ, MOD_HZ, MOD_DEPTH = 151.3, 3.5, 1.0
EMG_BAND_HZ, ARTEFACT_BAND_HZ, ARTEFACT_X = (60.0, 400.0), (12.0, 22.0), 10.0
RIGHT_MVC_X, RIGHT_LEVEL_X = 1.3, 1.8
RUN_X = {1: 1.0, 2: 1.25}
TASK_X = {"stand": 0.5, "l5s105": 1.0, "shoulder10": 1.4, "extended00": 0.8}
NOT_BEST_MVC_X = 0.8
SE_K = 4.0                          # tolerance of a hold value: 4 standard errors

NEUTRAL_DEG = {"imu_c7": 25.0, "imu_t11": 12.0, "imu_s1": -8.0}
# (t11, s1) inclination change of each run from the neutral posture; C7 moves 1.2 x T11
ROTATION_DEG = {"stand": ((0.6, -0.4), (-0.3, 0.2)), "l5s105": ((10.0, 5.0), (11.0, 4.2)),
                "shoulder10": ((-3.0, 1.5), (-2.4, 2.1)),
                "extended00": ((-6.0, -2.5), (-5.0, -3.5))}
SWAY_DEG, SWAY_HZ = 0.3, 0.4

CHANNELS = tuple(f"{e}_{s}" for e in ELECTRODES for s in ("l", "r"))


# ----------------------------------------------------------------- analytic responses


def _warp(f_hz, rate_hz: float = EMG_RATE_HZ):
    return np.tan(np.pi * np.asarray(f_hz, dtype=float) / rate_hz)


def bandpass_power_gain(f_hz, *, order: int = BAND_N) -> np.ndarray:
    """|H|^2 of one pass of the digital Butterworth band-pass (f > 0)."""
    w, (w1, w2) = _warp(f_hz), _warp(BAND_HZ)
    eps = (w * w - w1 * w2) / (w * (w2 - w1))
    return 1.0 / (1.0 + eps ** (2 * order))


def lowpass_power_gain(f_hz, *, cutoff_hz: float, order: int,
                       rate_hz: float = EMG_RATE_HZ) -> np.ndarray:
    return 1.0 / (1.0 + (_warp(f_hz, rate_hz) / _warp(cutoff_hz, rate_hz)) ** (2 * order))


# ----------------------------------------------------------------- signals


def _t_s(n: int, rate_hz: float) -> np.ndarray:
    return np.arange(n) / rate_hz


def _smoothstep(x):
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3.0 - 2.0 * x)


def _burst(t_s):
    """MVC amplitude course: 0 until 0.5 s, up over 1 s, 2 s plateau, down over 1 s."""
    return _smoothstep(t_s - 0.5) * (1.0 - _smoothstep(t_s - 3.5))


def _flat_noise(rng, *, band_hz) -> tuple[np.ndarray, dict[int, float]]:
    """Gaussian noise with a flat spectrum over ``band_hz``, unit rms over the record, and the
    share of its power a forward-backward band-pass of order N passes ({N: share}; Parseval
    on the drawn spectrum, power gain |H|^4)."""
    f = np.fft.rfftfreq(N_EMG, d=1.0 / EMG_RATE_HZ)
    inside = (f >= band_hz[0]) & (f <= band_hz[1])
    spec = np.zeros(f.size, dtype=complex)
    spec[inside] = rng.normal(size=inside.sum()) + 1j * rng.normal(size=inside.sum())
    x = np.fft.irfft(spec, N_EMG)
    power = np.abs(spec[inside]) ** 2
    share = {n: float(np.sum(power * bandpass_power_gain(f[inside], order=n) ** 2)
                      / np.sum(power)) for n in (BAND_N, BAND_N // 2)}
    return x / np.sqrt(np.mean(x * x)), share


def _rms_course(t_s):
    """Time course of a hold's EMG rms (rising 0.6 -> 1.4 over the 5 s; 1.08 mid-window)."""
    return 0.6 + 0.16 * t_s


def _window_mean_rel_se(*, emg_var: float, art_var: float) -> float:
    """Bound on the relative standard error of the window mean of |y|, y Gaussian.

    cov(|y(0)|, |y(tau)|) = (2 sigma^2/pi) (sqrt(1 - rho^2) + rho asin(rho) - 1) <=
    (2 sigma^2/pi)(pi/2 - 1) rho^2, so var(mean)/mean^2 <= (pi/2 - 1) int rho^2 dtau / T, and
    int rho^2 dtau = int P^2 df / 2 (P: one-sided spectrum normalised to unit area)."""
    f = np.linspace(0.05, EMG_RATE_HZ / 2 - 0.05, 20000)
    df = f[1] - f[0]
    h4 = bandpass_power_gain(f) ** 2

    def density(band, var):
        inside = (f >= band[0]) & (f <= band[1])
        return np.where(inside, var / (band[1] - band[0]), 0.0) * h4
    p = density(EMG_BAND_HZ, emg_var) + density(ARTEFACT_BAND_HZ, art_var)
    p /= p.sum() * df
    window = WINDOW_S[1] - WINDOW_S[0]
    return float(np.sqrt((np.pi / 2 - 1) * np.sum(p * p) * df / 2 / window))


def _mvc_amplitude_v(c: int) -> float:
    e, right = divmod(c, 2)
    return (0.5e-3 + 0.05e-3 * e) * (RIGHT_MVC_X if right else 1.0)


def _level(c: int) -> float:
    """Hold rms mid-window over the MVC amplitude, before the task and run factors."""
    e, right = divmod(c, 2)
    return (0.10 + 0.01 * e) * (RIGHT_LEVEL_X if right else 1.0)


def _best_mvc(c: int) -> tuple[str, int]:
    return MVC_TASKS[c % 4], (c // 4) % 2 + 1


def _inclinations(rng, task: str | None, run: int) -> np.ndarray:
    """(3, frames, 3) points: the inclination (deg) in the first component."""
    t = _t_s(N_IMU, IMU_RATE_HZ)
    t11, s1 = ROTATION_DEG[task][run - 1] if task else (0.0, 0.0)
    rot = {"imu_c7": 1.2 * t11, "imu_t11": t11, "imu_s1": s1}
    pts = np.zeros((3, N_IMU, 3))
    for k, name in enumerate(NEUTRAL_DEG):
        sway = SWAY_DEG * np.sin(2 * np.pi * SWAY_HZ * t + rng.uniform(0, 2 * np.pi))
        pts[k, :, 0] = NEUTRAL_DEG[name] + rot[name] + sway
    return pts


def _write(root, task: str, run: int, volts: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Write one recording (right channels in mV, left in V); returns the inclinations as
    stored (rounded to POINT_SCALE_DEG)."""
    counts = np.round(volts / COUNT_V)
    assert np.abs(counts).max() < 32000, "the test signal would clip at 16 bits"
    units = ["mV" if lab.endswith("_r") else "V" for lab in CHANNELS]
    scale = [COUNT_V * (1e3 if u == "mV" else 1.0) for u in units]
    offset = [5 + 3 * c for c in range(len(CHANNELS))]
    write_c3d(trial_file(root, PID, task, run), point_labels=list(NEUTRAL_DEG), points=points,
              point_rate_hz=IMU_RATE_HZ, point_units="deg", point_scale=POINT_SCALE_DEG,
              analog_labels=list(CHANNELS),
              analog_counts=(counts + np.array(offset)[:, None]).astype(np.int16),
              analog_rate_hz=EMG_RATE_HZ, analog_scale=np.array(scale),
              analog_offset=np.array(offset), analog_units=units)
    return np.round(points[:, :, 0] / POINT_SCALE_DEG) * POINT_SCALE_DEG


def _lowpass_fft(x: np.ndarray, *, cutoff_hz: float, order: int) -> np.ndarray:
    """Zero-phase low-pass in the frequency domain: the rfft times the forward-backward
    amplitude gain |H|^2 (for a course that is zero at both ends, so the wrap does not matter)."""
    f = np.fft.rfftfreq(x.size, d=1.0 / EMG_RATE_HZ)
    gain = np.ones_like(f)
    gain[1:] = lowpass_power_gain(f[1:], cutoff_hz=cutoff_hz, order=order)
    return np.fft.irfft(np.fft.rfft(x) * gain, x.size)


def build_subject(root, *, seed: int = 13) -> dict:
    """Write the subject's recordings under ``root / PID``; return what ingestion should give
    and, for the tests of the oracle itself, what chains with one part wrong would give."""
    rng = np.random.default_rng(seed)
    (root / PID).mkdir(parents=True)
    t = _t_s(N_EMG, EMG_RATE_HZ)
    edge = int(MVC_EDGE_S * EMG_RATE_HZ)
    # the 1-count quantisation adds white noise of variance 1/12 count^2
    f = np.fft.rfftfreq(N_EMG, d=1.0 / EMG_RATE_HZ)[1:]
    quant_var = {n: COUNT_V ** 2 / 12 * float(np.mean(bandpass_power_gain(f, order=n) ** 2))
                 for n in (BAND_N, BAND_N // 2)}
    out = {"mvc": {}, "mvc_trial": {}, "mvc_envelope_half_order": {}, "mvc_band_half_order": {},
           "env": {}, "env_band_half_order": {}, "inclination": {}}
    for task in MVC_TASKS:
        for run in (1, 2):
            volts = np.zeros((len(CHANNELS), N_EMG))
            for c, lab in enumerate(CHANNELS):
                best = _best_mvc(c) == (task, run)
                amp = _mvc_amplitude_v(c) * (1.0 if best else NOT_BEST_MVC_X)
                course = _burst(t) * (1.0 + MOD_DEPTH * np.sin(2 * np.pi * MOD_HZ * t
                                                              + rng.uniform(0, 2 * np.pi)))
                volts[c] = amp * course * np.sin(2 * np.pi * CARRIER_HZ * t
                                                  + rng.uniform(0, 2 * np.pi))
                if not best:
                    continue

                def peak(env_n, band_n, amp=amp, course=course):
                    low = _lowpass_fft(course, cutoff_hz=ENVELOPE_HZ, order=env_n)
                    return (2 / np.pi * amp * float(bandpass_power_gain(CARRIER_HZ, order=band_n))
                            * low[edge:-edge].max())
                out["mvc"][lab] = peak(ENVELOPE_N, BAND_N)
                out["mvc_envelope_half_order"][lab] = peak(ENVELOPE_N // 2, BAND_N)
                out["mvc_band_half_order"][lab] = peak(ENVELOPE_N, BAND_N // 2)
                out["mvc_trial"][lab] = f"{task}_run-{run}"
            _write(root, task, run, volts, _inclinations(rng, None, run))
    window = slice(int(WINDOW_S[0] * EMG_RATE_HZ), int(WINDOW_S[1] * EMG_RATE_HZ))
    iwin = slice(int(WINDOW_S[0] * IMU_RATE_HZ), int(WINDOW_S[1] * IMU_RATE_HZ))
    for task, task_x in TASK_X.items():
        for run in (1, 2):
            volts = np.zeros((len(CHANNELS), N_EMG))
            for c, lab in enumerate(CHANNELS):
                s_v = _level(c) * task_x * RUN_X[run] * _mvc_amplitude_v(c)
                b_v = ARTEFACT_X * s_v
                emg, emg_share = _flat_noise(rng, band_hz=EMG_BAND_HZ)
                art, art_share = _flat_noise(rng, band_hz=ARTEFACT_BAND_HZ)
                volts[c] = s_v * _rms_course(t) * emg + b_v * art

                def rectified_mean(n, s_v=s_v, b_v=b_v, emg_share=emg_share,
                                   art_share=art_share):
                    var = ((s_v * _rms_course(t[window])) ** 2 * emg_share[n]
                           + b_v ** 2 * art_share[n] + quant_var[n])
                    return np.sqrt(2 / np.pi) * float(np.mean(np.sqrt(var)))
                mid_rms_v = s_v * float(np.mean(_rms_course(t[window])))
                out["env"][task, run, lab] = (
                    rectified_mean(BAND_N),
                    _window_mean_rel_se(emg_var=mid_rms_v ** 2, art_var=b_v ** 2))
                out["env_band_half_order"][task, run, lab] = rectified_mean(BAND_N // 2)
            stored = _write(root, task, run, volts, _inclinations(rng, task, run))
            out["inclination"][task, run] = dict(zip(NEUTRAL_DEG, stored[:, iwin].mean(axis=1),
                                                     strict=True))
    return out


# ----------------------------------------------------------------- expectations


def expected_channel_nemg(ex: dict, task: str, lab: str, *, env_key: str = "env",
                          mvc_key: str = "mvc") -> tuple[float, float]:
    """Runs averaged: (nEMG, its standard error) of one channel in one hold task."""
    per_run = []
    for run in (1, 2):
        value = ex[env_key][task, run, lab]
        env, se = value if isinstance(value, tuple) else (value, 0.0)
        per_run.append((env / ex[mvc_key][lab], se))
    nemg = float(np.mean([n for n, _ in per_run]))
    return nemg, float(np.sqrt(sum((n * se) ** 2 for n, se in per_run)) / len(per_run))


def expected_electrode_nemg(ex: dict, task: str, electrode: str, *, rule=np.mean,
                            **keys) -> tuple[float, float]:
    """Left and right combined by ``rule`` (seed 003: the mean), with the standard error."""
    sides = [expected_channel_nemg(ex, task, f"{electrode}_{s}", **keys) for s in ("l", "r")]
    se = float(np.sqrt(sum(s ** 2 for _, s in sides)) / 2)
    return float(rule([n for n, _ in sides])), se


def expected_rotation_deg(ex: dict, task: str, sensor: str) -> float:
    """The task's window-mean inclination minus that of the stand trial, runs averaged."""
    incl = ex["inclination"]
    return float(np.mean([incl[task, r][sensor] for r in (1, 2)])
                 - np.mean([incl["stand", r][sensor] for r in (1, 2)]))


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    root = tmp_path_factory.mktemp("oracle")
    ex = build_subject(root)
    return ex, ingest_subject(root / PID, params=PARAMS)


# ----------------------------------------------------------------- the tests


def test_the_defaults_are_the_chain_the_oracle_codes():
    """The oracle hard-codes seed 003's chain; the defaults must be that chain."""
    sig = PARAMS["signals"]
    assert (tuple(sig["emg"]["bandpass_hz"]), sig["emg"]["bandpass_order"]) == (BAND_HZ, BAND_N)
    assert (sig["emg"]["envelope_cutoff_hz"], sig["emg"]["envelope_order"]) == (ENVELOPE_HZ,
                                                                                ENVELOPE_N)
    assert sig["emg"]["mvc_edge_s"] == MVC_EDGE_S
    hold = sig["hold"]
    assert (hold["window_start_s"], hold["window_start_s"] + hold["window_duration_s"]) == WINDOW_S


def test_mvc_reference_is_the_analytic_envelope_peak(built):
    ex, res = built
    for lab in CHANNELS:
        assert res.mvc[lab]["trial"] == ex["mvc_trial"][lab], lab
        # quantisation (1 count on >= 400 counts of amplitude, averaged by the low-pass over
        # ~200 samples) and the aliased carrier harmonics (< 1e-4) stay well below 1e-3
        assert res.mvc[lab]["value"] == pytest.approx(ex["mvc"][lab], rel=1e-3), lab
        assert res.mvc[lab]["units"] == "V"


def test_the_oracles_mvc_envelope_is_the_closed_form_mid_plateau():
    """Mid-plateau, the oracle's MVC envelope (frequency-domain low-pass of the burst) peaks
    at the closed form 1 + depth G_lp(3.5 Hz). Near the ramps it can peak up to ~1 % higher
    (the ramp's transient), which is why the oracle low-passes the known course instead of
    using the closed form."""
    t = _t_s(N_EMG, EMG_RATE_HZ)
    g = float(lowpass_power_gain(MOD_HZ, cutoff_hz=ENVELOPE_HZ, order=ENVELOPE_N))
    mid = (t >= 1.9) & (t <= 3.1)
    for phase in np.linspace(0, 2 * np.pi, 7):
        course = _burst(t) * (1.0 + MOD_DEPTH * np.sin(2 * np.pi * MOD_HZ * t + phase))
        peak = _lowpass_fft(course, cutoff_hz=ENVELOPE_HZ, order=ENVELOPE_N)[mid].max()
        # 0.4 s into the plateau the slowest pole (decay 2 pi 2.5 Hz sin 22.5 deg = 6.0 /s)
        # has shrunk the ~1 % ramp transient by exp(-2.4) = 0.09
        assert peak == pytest.approx(1.0 + MOD_DEPTH * g, rel=2e-3)


def test_nemg_of_every_channel_is_the_gaussian_envelope_over_the_mvc_peak(built):
    ex, res = built
    for task in TASK_X:
        for lab in CHANNELS:
            want, se = expected_channel_nemg(ex, task, lab)
            assert res.tasks[task]["nemg_channels"][lab] == pytest.approx(want, abs=SE_K * se), \
                (task, lab)


def test_nemg_of_every_electrode_is_the_mean_of_its_sides(built):
    ex, res = built
    for task in TASK_X:
        for e in ELECTRODES:
            want, se = expected_electrode_nemg(ex, task, e)
            assert res.tasks[task]["nemg"][e] == pytest.approx(want, abs=SE_K * se), (task, e)


def test_rotations_are_the_change_from_the_mean_of_the_stand_runs(built):
    ex, res = built
    for task in TASK_X:
        for key, sensor in (("t11_deg", "imu_t11"), ("s1_deg", "imu_s1")):
            # the 3 Hz low-pass passes a constant exactly and the 0.4 Hz sway with a gain
            # 1 - 1e-7; the rounding to 0.002 deg steps (rms 6e-4 deg) is filtered differently
            # only near the window's ends (~0.1 s of 3 s): < 1e-5 deg; tolerance 1e-4 deg
            want = expected_rotation_deg(ex, task, sensor)
            assert res.tasks[task][key] == pytest.approx(want, abs=1e-4), (task, key)


def test_tasks_flags_and_missing_tasks(built):
    _, res = built
    assert list(res.tasks) == [t for t in HOLD_TASKS if t in TASK_X]
    assert res.missing_tasks == [t for t in HOLD_TASKS if t not in TASK_X]
    for task, d in res.tasks.items():
        assert d["runs"] == [1, 2] and d["flags"] == [], task


def test_the_processing_record_is_seed_003s_chain(built):
    """Measured from the applied filters: seed 003's 8th-order band-pass 30-450 Hz, fourth-order
    low-passes (envelope 2.5 Hz, IMU 3 Hz); forward-backward doubles the orders."""
    _, res = built
    rec = res.params
    assert (rec["emg_bandpass_design_order"], rec["emg_bandpass_effective_order"]) == (8, 16)
    assert (rec["emg_envelope_design_order"], rec["emg_envelope_effective_order"]) == (4, 8)
    assert (rec["imu_design_order"], rec["imu_effective_order"]) == (4, 8)
    # the half-power points are found to 1e-9 Hz and recorded to 1e-6 Hz
    assert rec["emg_bandpass_hz"] == pytest.approx(list(BAND_HZ), abs=1e-6)
    assert rec["emg_envelope_cutoff_hz"] == pytest.approx(ENVELOPE_HZ, abs=1e-6)
    assert rec["imu_lowpass_hz"] == pytest.approx(3.0, abs=1e-6)
    assert [(f["filter"], f["rate_hz"]) for f in rec["filters"]] == [
        ("emg_bandpass", EMG_RATE_HZ), ("emg_envelope", EMG_RATE_HZ),
        ("imu_lowpass", IMU_RATE_HZ)]


# ------------------------------------------------- the oracle can tell the wrong chains apart


def _margin(ex: dict, wrong) -> float:
    """Smallest |wrong - right| over all electrode-task values, in units of the tolerance."""
    out = []
    for task in TASK_X:
        for e in ELECTRODES:
            right, se = expected_electrode_nemg(ex, task, e)
            out.append(abs(wrong(task, e) - right) / (SE_K * se))
    return min(out)


def test_left_right_max_instead_of_mean_is_outside_the_tolerance(built):
    ex = built[0]
    margin = _margin(ex, lambda task, e: expected_electrode_nemg(ex, task, e, rule=np.max)[0])
    assert margin > 3.0  # 28.6 % higher (1.8 / 1.4) against a tolerance of about 4 %


def test_half_order_band_pass_is_outside_the_tolerance(built):
    ex = built[0]
    margin = _margin(ex, lambda task, e: expected_electrode_nemg(
        ex, task, e, env_key="env_band_half_order", mvc_key="mvc_band_half_order")[0])
    assert margin > 3.0  # the artefact leaks through: N = 2 passes it 19x more


def test_half_order_envelope_low_pass_is_outside_the_tolerance(built):
    ex = built[0]
    margin = _margin(ex, lambda task, e: expected_electrode_nemg(
        ex, task, e, mvc_key="mvc_envelope_half_order")[0])
    assert margin > 2.0  # the MVC peak is 13 % higher through a 2nd-order low-pass
