"""One draw through the full analysis: the drawn values enter as a different lab's params or a
different subject's scaled model would, then :func:`pipeline.analysis.analyze_task` runs as
the solve and stability stages run it (EMG-assisted, the subject-task's rotations, then the
stability analysis).

- ``sigma_max_pa``, ``q``, ``q_stiffness``, ``rhythm_sd_scale``: the params keys
  ``model.sigma_max_pa`` (or, per group, ``model.sigma_max_by_group_pa``), ``stability.q``,
  ``stability.q_stiffness``, ``equilibrium.rhythm_prior.sd_scale``.
- ``muscle_area_factor``: the scaled PCSA (and so every maximal force) times the factor.
- ``disc_area_factor``: the disc-area scale times the factor; the motion segments are rebuilt
  with it by the scaling's own beam rules (axial, shear and bending stiffness follow).
- ``passive_stiffness_factor``: the motion segments' bending-moment curves times the factor.
- ``moment_arm_factor``: the antero-posterior coordinate of every muscle path point and wrap
  centre, measured from its body's lower joint centre, times the factor (body frames are
  parallel in the default pose, x anterior).
- ``mvc_effort`` and ``emg_noise`` (per electrode): the nEMG times both, clipped to the
  analysis's admissible 0-1.5.
"""

from __future__ import annotations

import copy
import math
from dataclasses import dataclass, replace

import numpy as np
import pandas as pd

from pipeline.analysis import NEMG_MAX, analyze_task, subject_model
from pipeline.anatomy.data import trunk_model_data
from pipeline.anatomy.subject import Subject, _passive, reference_subject
from pipeline.mechanics.muscle_paths import PathLayout
from pipeline.vocabulary import ELECTRODES, parse_task

__all__ = ["OUTPUTS", "RECORDED", "SubjectTask", "subject_tasks_from_cohort", "draw_params",
           "perturbed_model", "draw_nemg", "evaluate", "evaluate_safe", "nominal_values"]

# the outputs summarised per subject-task (median, interval) and analysed for sensitivity
OUTPUTS = ("l5s1_compression_n", "sm_hand_n", "sm_t1_n", "critical_q", "trunk_stiffness_total")
# everything recorded per draw (the cohort regressions need the other outcomes too)
RECORDED = (*OUTPUTS, "l5s1_shear_n", "force_coactivity", "trunk_stiffness_first",
            "trunk_stiffness_second", "l4l5_disc_pressure_mpa")
FLAGS = ("feasible", "converged", "stable")


@dataclass(frozen=True)
class SubjectTask:
    """One row of the cohort table: what the solve stage analysed."""

    participant_id: str
    task: str
    sex: str
    age_yr: float
    height_m: float
    mass_kg: float
    posture: str
    load_pct: float
    t11_deg: float
    s1_deg: float
    nemg: tuple[tuple[str, float], ...]

    @property
    def key(self) -> str:
        return f"{self.participant_id}/{self.task}"

    @property
    def subject(self) -> Subject:
        return Subject(sex=self.sex, age_yr=self.age_yr, height_m=self.height_m,
                       mass_kg=self.mass_kg)


def subject_tasks_from_cohort(df: pd.DataFrame) -> list[SubjectTask]:
    """The cohort table's rows (``reports/cohort_results.csv``) as subject-tasks, in order.
    The load is the task's nominal % body weight (as the solve stage gives it)."""
    need = ["participant_id", "task", "sex", "age_yr", "height_m", "mass_kg", "t11_deg",
            "s1_deg", *(f"nemg_{e}" for e in ELECTRODES)]
    missing = [c for c in need if c not in df.columns]
    if missing:
        raise ValueError(f"cohort table lacks column(s) {', '.join(missing)}")
    out = []
    for r in df.to_dict("records"):
        posture, load = parse_task(str(r["task"]))
        out.append(SubjectTask(
            participant_id=str(r["participant_id"]), task=str(r["task"]), sex=str(r["sex"]),
            age_yr=float(r["age_yr"]), height_m=float(r["height_m"]),
            mass_kg=float(r["mass_kg"]), posture=posture, load_pct=float(load),
            t11_deg=float(r["t11_deg"]), s1_deg=float(r["s1_deg"]),
            nemg=tuple((e, float(r[f"nemg_{e}"])) for e in ELECTRODES)))
    return out


def nominal_values(names) -> dict[str, float]:
    """The nominal draw: every factor 1, the params inputs absent (defaults kept)."""
    return {n: 1.0 for n in names if n.split(".")[0].endswith(("_factor", "mvc_effort",
                                                                 "emg_noise"))}


def draw_params(base: dict, values: dict[str, float]) -> dict:
    """A copy of ``base`` with the drawn params inputs set."""
    p = copy.deepcopy(base)
    if "sigma_max_pa" in values:
        p["model"]["sigma_max_pa"] = float(values["sigma_max_pa"])
    groups = {k.split(".", 1)[1]: v for k, v in values.items()
              if k.startswith("sigma_max_pa.")}
    if groups:
        p["model"]["sigma_max_by_group_pa"] = {**p["model"]["sigma_max_by_group_pa"],
                                               **{g: float(v) for g, v in groups.items()}}
    if "q" in values:
        p["stability"]["q"] = float(values["q"])
    if "q_stiffness" in values:
        p["stability"]["q_stiffness"] = float(values["q_stiffness"])
    if "rhythm_sd_scale" in values:
        p["equilibrium"]["rhythm_prior"]["sd_scale"] = (
            p["equilibrium"]["rhythm_prior"]["sd_scale"] * float(values["rhythm_sd_scale"]))
    return p


def _lower_joint(anat, body: int) -> np.ndarray:
    return anat.joint_in_parent_m[0] if body == 0 else anat.joint_in_child_m[body - 1]


def perturbed_model(subject: Subject, params: dict, values: dict[str, float]):
    """``(SubjectModel, PathLayout)`` of ``subject`` under ``params``, with the drawn scaling
    factors applied (absent factors: 1, the model unchanged)."""
    model, layout = subject_model(subject, params)
    f_pcsa = float(values.get("muscle_area_factor", 1.0))
    f_disc = float(values.get("disc_area_factor", 1.0))
    f_arm = float(values.get("moment_arm_factor", 1.0))
    f_pass = float(values.get("passive_stiffness_factor", 1.0))
    changes: dict = {}
    if f_pcsa != 1.0:
        changes.update(pcsa_m2=model.pcsa_m2 * f_pcsa,
                       max_active_force_n=model.max_active_force_n * f_pcsa,
                       muscle_area_scale=model.muscle_area_scale * f_pcsa)
    passive = model.passive
    if f_disc != 1.0:
        data = trunk_model_data()
        s_l = subject.height_m / reference_subject(data).height_m
        passive = _passive(data, model.anatomy.level_names, s_l,
                           model.disc_area_scale * f_disc)
        changes["disc_area_scale"] = model.disc_area_scale * f_disc
    if f_pass != 1.0:
        passive = replace(passive,
                          flexion_coefficients_nm=passive.flexion_coefficients_nm * f_pass)
    if passive is not model.passive:
        changes["passive"] = passive
    if f_arm != 1.0:
        anat = model.anatomy
        m = anat.muscles

        def scaled(body: int, p: np.ndarray) -> np.ndarray:
            ref = _lower_joint(anat, body)
            return np.array([ref[0] + f_arm * (p[0] - ref[0]), p[1]])

        muscles = replace(
            m, points=tuple(tuple((b, scaled(b, p)) for b, p in pts) for pts in m.points),
            wraps=tuple((i, b, scaled(b, c), r) for i, b, c, r in m.wraps))
        changes["anatomy"] = replace(anat, muscles=muscles)
        layout = PathLayout.from_muscles(muscles)
    if changes:
        model = replace(model, **changes)
    return model, layout


def draw_nemg(nemg: dict[str, float], values: dict[str, float]) -> dict[str, float]:
    """The subject-task's nEMG under the draw's MVC effort and amplitude noise."""
    out = {}
    for e, v in nemg.items():
        f = values.get(f"mvc_effort.{e}", 1.0) * values.get(f"emg_noise.{e}", 1.0)
        out[e] = float(min(max(v * f, 0.0), NEMG_MAX))
    return out


def _finite(x) -> float:
    return float(x) if x is not None and math.isfinite(x) else math.nan


def evaluate(st: SubjectTask, values: dict[str, float], base_params: dict) -> dict:
    """The recorded outputs of one draw (raises what the analysis raises)."""
    params = draw_params(base_params, values)
    subject = st.subject
    scaled = perturbed_model(subject, params, values)
    nemg = draw_nemg(dict(st.nemg), values)
    res = analyze_task(subject=subject, posture=st.posture, load_pct=st.load_pct,
                       recruitment="emg-assisted", nemg=nemg, t11_flexion_deg=st.t11_deg,
                       s1_flexion_deg=st.s1_deg, params=params, scaled_model=scaled)
    d = res.to_dict()
    ts = d["trunk_stiffness_nm_per_rad"] or {}
    out = {"l5s1_compression_n": d["l5s1_compression_n"], "sm_hand_n": _finite(d["sm_hand_n"]),
           "sm_t1_n": _finite(d["sm_t1_n"]), "critical_q": _finite(d["critical_q"]),
           "trunk_stiffness_total": _finite(ts.get("total")),
           "l5s1_shear_n": d["l5s1_shear_n"], "force_coactivity": d["force_coactivity"],
           "trunk_stiffness_first": _finite(ts.get("first")),
           "trunk_stiffness_second": _finite(ts.get("second")),
           "l4l5_disc_pressure_mpa": d["levels"][1]["disc_pressure_mpa"],
           "feasible": bool(d["feasible"]), "converged": bool(d["converged"]),
           "stable": bool(d["stable"]) if d["stable"] is not None else False}
    out.update({f"nemg_{e}": nemg[e] for e in ELECTRODES})
    return out


def evaluate_safe(st: SubjectTask, values: dict[str, float], base_params: dict) -> dict:
    """:func:`evaluate`, a failure recorded (``error``) instead of raised."""
    try:
        out = evaluate(st, values, base_params)
        out["error"] = ""
    except Exception as exc:  # a failed draw is recorded, not fatal
        out = dict.fromkeys(RECORDED, math.nan)
        out.update(dict.fromkeys(FLAGS, False))
        out.update({f"nemg_{e}": math.nan for e in ELECTRODES})
        out["error"] = f"{type(exc).__name__}: {exc}"
    return out
