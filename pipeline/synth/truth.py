"""Ground truth of one demo subject: rotations, muscle forces, activations, excitations, spinal
loads and stability, from the forward model of :mod:`pipeline.synth.forward` (a model that
differs from the pipeline's inverse model in the documented ways listed there).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.anatomy.subject import Subject
from pipeline.synth.forward import (
    DIFFERENCES,
    ForwardDraws,
    solve_forward_task,
    truth_model,
)
from pipeline.vocabulary import HOLD_TASKS, parse_task

__all__ = ["TaskTruth", "SubjectTruth", "draw_rotations", "subject_truth", "QUANTITIES"]

# the stability quantities of a truth task (None where the equilibrium was infeasible)
QUANTITIES = ("sm_hand_n", "sm_t1_n", "critical_q", "trunk_stiffness_first",
              "trunk_stiffness_second", "trunk_stiffness_total")


@dataclass
class TaskTruth:
    task: str
    posture: str
    load_pct: float
    t11_deg_runs: np.ndarray      # (runs,) true rotation of each run relative to stand
    s1_deg_runs: np.ndarray
    force_n: np.ndarray           # (muscles,) active + passive tension
    active_force_n: np.ndarray    # (muscles,)
    activation: dict[str, float]  # electrode -> truth activation (fraction of maximal force)
    excitation: dict[str, float]  # electrode -> excitation (the EMG level, fraction of MVC)
    hand_moment_nm: float
    l5s1_compression_n: float
    l5s1_shear_n: float
    converged: bool
    stability: dict

    @property
    def t11_deg(self) -> float:
        return float(self.t11_deg_runs.mean())

    @property
    def s1_deg(self) -> float:
        return float(self.s1_deg_runs.mean())


@dataclass
class SubjectTruth:
    subject: Subject
    draws: ForwardDraws
    switches: tuple[str, ...]
    model: object                 # the truth's model (pipeline.anatomy.subject.SubjectModel)
    muscle_names: tuple[str, ...]
    muscle_groups: tuple[str, ...]
    max_force_n: np.ndarray
    tasks: dict[str, TaskTruth]


def draw_rotations(rng: np.random.Generator, *, data: dict, runs: int) -> dict[str, tuple]:
    """True T11 and S1 rotations per hold task and run (degrees, relative to stand)."""
    rot = data["rotations_deg"]
    offsets = {(seg, p): rng.normal(0.0, rot[seg]["subject_sd"])
               for seg in ("t11", "s1") for p in ("l5s1", "shoulder", "extended")}
    out = {}
    for task in HOLD_TASKS:
        posture, load = parse_task(task)
        vals = []
        for seg in ("t11", "s1"):
            if posture == "stand":
                vals.append(np.zeros(runs))
                continue
            mean = rot[seg][posture] + rot[seg]["per_load_pct"] * load + offsets[(seg, posture)]
            vals.append(mean + rng.normal(0.0, rot["trial_sd"], size=runs))
        out[task] = tuple(vals)
    return out


def subject_truth(*, subject: Subject, params: dict, data: dict, draws: ForwardDraws,
                  rotations: dict[str, tuple], switches=DIFFERENCES,
                  tasks=HOLD_TASKS) -> SubjectTruth:
    """Solve every hold task of the truth with the differences in ``switches`` on (all of
    them for the demo cohort's truth; one at a time in the driver study). ``params``: the
    packaged defaults (the truth's physiology does not follow params.yaml)."""
    switches = tuple(s for s in DIFFERENCES if s in switches)
    model, layout, tparams = truth_model(subject, draws, switches, base_params=params)
    q, q_st = params["stability"]["q"], params["stability"]["q_stiffness"]
    out = {}
    for task in tasks:
        posture, load = parse_task(task)
        t11_runs, s1_runs = rotations[task]
        ft = solve_forward_task(model, layout, tparams, draws, switches, task=task,
                                t11_deg=float(t11_runs.mean()), s1_deg=float(s1_runs.mean()),
                                electrode_groups=data["electrode_groups"], q=q,
                                q_stiffness=q_st)
        out[task] = TaskTruth(
            task=task, posture=posture, load_pct=load, t11_deg_runs=t11_runs,
            s1_deg_runs=s1_runs, force_n=ft.force_n, active_force_n=ft.active_force_n,
            activation=ft.activation, excitation=ft.excitation,
            hand_moment_nm=ft.hand_moment_nm, l5s1_compression_n=ft.l5s1_compression_n,
            l5s1_shear_n=ft.l5s1_shear_n, converged=ft.converged, stability=ft.stability)
    muscles = model.anatomy.muscles
    return SubjectTruth(subject=subject, draws=draws, switches=switches, model=model,
                        muscle_names=muscles.names, muscle_groups=muscles.groups,
                        max_force_n=model.max_active_force_n.copy(), tasks=out)
