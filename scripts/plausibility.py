"""The numbers quoted in docs/model.md: relaxed standing and the nine seed 003 holds of the
reference subject with the default parameters, their sensitivity to the rhythm prior's SD and
to the two scales that make the recruitment terms dimensionless, the example EMG pattern's
gains, and a convergence survey. Run: .venv/bin/python scripts/plausibility.py"""

from __future__ import annotations

import json

import numpy as np

from pipeline.analysis import analyze_task
from pipeline.anatomy.data import DATA_DIR
from pipeline.anatomy.subject import Subject, reference_subject
from pipeline.config import merge_params
from pipeline.validation import WILKE_SUBJECT
from pipeline.vocabulary import ELECTRODES

NEMG = json.loads((DATA_DIR / "examples" / "nemg_shoulder10.json").read_text())
TASKS = [(p, load) for p in ("l5s1", "shoulder", "extended") for load in (0.0, 5.0, 10.0)]
SETTINGS = [
    ("default", {}),
    ("prior SD x 0.5", {"equilibrium": {"rhythm_prior": {"sd_scale": 0.5}}}),
    ("prior SD x 2", {"equilibrium": {"rhythm_prior": {"sd_scale": 2.0}}}),
    ("EMG gain SD 0.15", {"equilibrium": {"emg_gain_sd": 0.15}}),
    ("EMG gain SD 0.6", {"equilibrium": {"emg_gain_sd": 0.6}}),
    ("stress scale 0.3 MPa", {"equilibrium": {"cubed_stress_scale_pa": 3.0e5}}),
    ("stress scale 1.2 MPa", {"equilibrium": {"cubed_stress_scale_pa": 1.2e6}}),
]


def standing(subject, params, mode, nemg=None):
    res = analyze_task(subject=subject, posture="stand", recruitment=mode, nemg=nemg,
                       params=params, stability=False)
    d = res.to_dict()
    return (d["l5s1_compression_n"], d["levels"][1]["disc_pressure_mpa"],
            float(np.degrees(np.abs(res.equilibrium.rhythm_correction_rad)).max()))


def gains(params):
    d = analyze_task(subject=reference_subject(), posture="shoulder", load_pct=10.0,
                     nemg=NEMG, params=params, stability=False).to_dict()
    return {e: g["gain_median"] for e, g in d["electrode_gains"].items()}


def nine_tasks(params, mode):
    out = {}
    for posture, load in TASKS:
        d = analyze_task(subject=reference_subject(), posture=posture, load_pct=load,
                         recruitment=mode, nemg=NEMG if mode == "emg-assisted" else None,
                         params=params).to_dict()
        out[posture, load] = d
    return out


def main() -> None:
    ref = reference_subject()
    print("relaxed standing (Wilke et al. 1999: 0.5 MPa at L4-L5): L5-S1 compression, L4-L5 "
          "pressure, largest rhythm departure")
    for subject, label in ((ref, "reference M 1.73 m 75.1 kg"), (WILKE_SUBJECT,
                                                                 "Wilke's M 1.68 m 70 kg")):
        c, p, d = standing(subject, merge_params(None), "min-cubed-stress")
        print(f"  {label:26s} min-cubed-stress        {c:5.0f} N  {p:.2f} MPa  {d:4.1f} deg")
        for level in (0.01, 0.02, 0.03, 0.05):
            c, p, d = standing(subject, merge_params(None), "emg-assisted",
                               {e: level for e in ELECTRODES})
            print(f"  {label:26s} EMG, every electrode {level:.2f} {c:5.0f} N  {p:.2f} MPa  "
                  f"{d:4.1f} deg")

    print("\nsensitivity (reference subject): standing L5-S1 (N) and L4-L5 pressure (MPa), "
          "cubed / EMG at 0.03; shoulder 10 % L5-S1 cubed / EMG (example pattern); critical q "
          "range over the nine holds (cubed); total trunk stiffness shoulder 0 -> 10 % "
          "(cubed); example-pattern gains at shoulder 10 %")
    uniform = {e: 0.03 for e in ELECTRODES}
    for label, override in SETTINGS:
        params = merge_params(override)
        sc, sp, _ = standing(ref, params, "min-cubed-stress")
        ec, ep, _ = standing(ref, params, "emg-assisted", uniform)
        cubed = nine_tasks(params, "min-cubed-stress")
        emg10 = analyze_task(subject=ref, posture="shoulder", load_pct=10.0, nemg=NEMG,
                             params=params, stability=False).to_dict()["l5s1_compression_n"]
        crit = [d["critical_q"] for d in cubed.values()]
        ts = [cubed["shoulder", load]["trunk_stiffness_nm_per_rad"]["total"]
              for load in (0.0, 10.0)]
        g = gains(params)
        print(f"  {label:22s} stand {sc:4.0f}/{ec:4.0f} N {sp:.2f}/{ep:.2f} MPa | shoulder10 "
              f"{cubed['shoulder', 10.0]['l5s1_compression_n']:4.0f}/{emg10:4.0f} N | q_cr "
              f"{min(crit):4.1f}-{max(crit):4.1f} | TS {ts[0]:5.1f}->{ts[1]:5.1f} | gains "
              + " ".join(f"{g[e]:.2f}" for e in ELECTRODES))

    print("\nnine holds, default parameters, reference subject: L5-S1 compression, shear | hand, "
          "T1 margins (N), critical q | total trunk stiffness (N m/rad)")
    results = {mode: nine_tasks(merge_params(None), mode)
               for mode in ("min-cubed-stress", "emg-assisted")}
    for posture, load in TASKS:
        cells = []
        for mode in ("min-cubed-stress", "emg-assisted"):
            d = results[mode][posture, load]
            cells.append(f"{d['l5s1_compression_n']:5.0f} {d['l5s1_shear_n']:4.0f} | "
                         f"{d['sm_hand_n']:5.0f} {d['sm_t1_n']:5.0f} {d['critical_q']:5.1f} | "
                         f"{d['trunk_stiffness_nm_per_rad']['total']:5.1f}"
                         + (" *" if d["rhythm_prior_at_bound"] else ""))
        print(f"  {posture:9s}{load:3.0f} %  moment {d['hand_load_moment_l5s1_nm']:5.1f} N m   "
              f"cubed: {cells[0]}   emg: {cells[1]}")
    print("  (* a rhythm departure at its bound)")


def convergence_survey(n: int = 600, seed: int = 7) -> None:
    """Random admissible upright subject-tasks (both modes, BMI 16-38): how many converge, in
    how many iterations."""
    rng = np.random.default_rng(seed)
    iterations, failed = [], []
    for _ in range(n):
        height, bmi = float(rng.uniform(1.5, 1.95)), float(rng.uniform(16.0, 38.0))
        subject = Subject(sex=str(rng.choice(["F", "M"])), age_yr=30.0, height_m=height,
                          mass_kg=min(bmi * height**2, 150.0))
        posture = str(rng.choice(["stand", "l5s1", "shoulder", "extended"]))
        load, t11, s1 = rng.uniform(0, 10), rng.uniform(-5, 5), rng.uniform(-5, 5)
        mode = str(rng.choice(["emg-assisted", "min-cubed-stress"]))
        eq = analyze_task(subject=subject, posture=posture, load_pct=float(load),
                          recruitment=mode, nemg=NEMG if mode == "emg-assisted" else None,
                          t11_flexion_deg=float(t11), s1_flexion_deg=float(s1),
                          stability=False).equilibrium
        iterations.append(eq.iterations)
        if not eq.converged:
            failed.append((subject, posture, round(float(load), 2), mode, eq.solver_status))
    print(f"\nconvergence survey: {n - len(failed)}/{n} random subject-tasks converged, "
          f"median {np.median(iterations):.0f} iterations (max {max(iterations)})")
    for row in failed:
        print("  not converged:", row)


if __name__ == "__main__":
    main()
    convergence_survey()
