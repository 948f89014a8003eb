"""Seated WBV benchmark: simulated seconds per wall-clock second (aim: >= 10, active model).

Run from the project root (about 30 s)::

    .venv/bin/python benchmarks/bench_wbv.py [--duration-s 10] [--repeat 3]

Everything is measured in the run that prints it (``time.perf_counter``, best of
``--repeat``; nothing asserted), on seed 001's excitation (0.5-15 Hz white noise, 1 m/s^2 rms):

1. baseline: the HHT integrator alone on a linear system of the seated model's size (13 dofs,
   its mass matrix and static tangent stiffness and damping), one ``integrate`` call;
2. passive model (nonlinear discs and buttocks, no muscles), one ``integrate`` call;
3. active model: the coupled step (pipeline/wbv/coupled.py: a predictor, then the
   cubed-stress recruitment and one HHT step per pass, Newton on the coupled level-moment
   residual until it is below 1e-4 of the demand);
4. the critical-q series (one stability Hessian and eigen-solve per 50 ms) on top of 3,
at the default step (2 ms) and at 5 ms.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from pipeline.wbv.build import build_seated_model
from pipeline.wbv.excitation import band_limited_white_noise
from pipeline.wbv.hht import integrate, linear_system
from pipeline.wbv.simulate import critical_q_series, simulate


def _best(fn, repeat: int) -> float:
    best = np.inf
    for _ in range(repeat):
        start = time.perf_counter()
        fn()
        best = min(best, time.perf_counter() - start)
    return best


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--duration-s", type=float, default=10.0)
    ap.add_argument("--repeat", type=int, default=3)
    args = ap.parse_args()
    t_sim = args.duration_s
    active = build_seated_model(muscles="active")
    passive = build_seated_model(muscles="passive")
    print(f"seated WBV benchmark: {t_sim:g} s of 0.5-15 Hz white noise, 1 m/s^2 rms; "
          f"best of {args.repeat}; aim >= 10 simulated s per wall s (active)")
    print(f"{'case':44s} {'dt ms':>6s} {'wall s':>8s} {'sim s / wall s':>15s}")
    for dt in (0.002, 0.005):
        exc = band_limited_white_noise(duration_s=t_sim + dt, rate_hz=1.0 / dt, seed=1)
        zero = np.zeros(passive.n_dof)
        k, c = passive.tangent(zero, zero)
        lin = linear_system(mass=passive.mass_matrix, stiffness=k, damping=c,
                            external_force=lambda t: passive.external_force(0.0))
        n = int(round(t_sim / dt))
        rows = [
            ("baseline: HHT on a linear 13-dof system",
             lambda lin=lin, zero=zero, dt=dt, n=n: integrate(
                 system=lin, x0=zero, v0=zero, dt_s=dt, n_steps=n, alpha=-0.05)),
            ("passive model", lambda exc=exc, dt=dt: simulate(
                passive, exc, duration_s=t_sim, dt_s=dt, stability_every_s=0.0)),
            ("active model (coupled recruitment)", lambda exc=exc, dt=dt: simulate(
                active, exc, duration_s=t_sim, dt_s=dt, stability_every_s=0.0)),
        ]
        for name, fn in rows:
            wall = _best(fn, args.repeat)
            print(f"{name:44s} {dt * 1e3:6.1f} {wall:8.3f} {t_sim / wall:15.1f}")
        run = simulate(active, exc, duration_s=t_sim, dt_s=dt, stability_every_s=0.0)
        wall_q = _best(lambda run=run: critical_q_series(run, every_s=0.05), 1)
        print(f"{'  + critical q every 50 ms (post-processing)':44s} {dt * 1e3:6.1f} "
              f"{run.wall_s + wall_q:8.3f} {t_sim / (run.wall_s + wall_q):15.1f}")
        print(f"{'    (coupled passes per step, mean)':44s} {'':6s} {'':8s} "
              f"{np.mean(run.muscle_iterations):15.2f}")
        resid = float(np.max(np.abs(run.coupled_residual_nm[1:])))
        print(f"{'    (coupled residual, largest, N m)':44s} {'':6s} {'':8s} {resid:15.1e}")


if __name__ == "__main__":
    main()
