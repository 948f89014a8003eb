"""One subject-task analysis: the public API behind ``trunkstab analyze``."""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from pipeline.anatomy.data import trunk_model_data
from pipeline.anatomy.posture import TaskError, TaskSpec
from pipeline.anatomy.reference import ReferenceAnatomy, reference_anatomy
from pipeline.anatomy.subject import Subject, SubjectModel, build_subject_model
from pipeline.config import merge_params
from pipeline.errors import TrunkstabError
from pipeline.mechanics.equilibrium import (
    EquilibriumResult,
    TaskState,
    restore_equilibrium,
    solve_equilibrium,
)
from pipeline.mechanics.kinematics import rhythm_angles
from pipeline.mechanics.muscle_paths import PathLayout
from pipeline.stability.trunk import StabilityResult, trunk_stability
from pipeline.vocabulary import ELECTRODES, POSTURES

__all__ = ["ELECTRODES", "RECRUITMENTS", "AnalysisError", "TaskAnalysis", "analyze_task",
           "task_spec",
           "subject_model", "muscle_nemg", "equilibrium_record", "restore_analysis",
           "add_stability"]

RECRUITMENTS = ("emg-assisted", "min-cubed-stress")
NEMG_MAX = 1.5
# Admissible sagittal rotations from relaxed standing (deg, flexion positive): trunk (T11)
# flexion to 100 deg, pelvis (S1) to 70 deg; extension to 60 deg (docs/model.md section 5).
T11_RANGE_DEG = (-60.0, 100.0)
S1_RANGE_DEG = (-60.0, 70.0)
LOAD_MAX_KG = 200.0


class AnalysisError(TrunkstabError, ValueError):
    """Invalid analysis input; the message names the argument."""


@lru_cache(maxsize=8)
def _reference(osim_path: str | None) -> ReferenceAnatomy:
    return reference_anatomy(osim_path)


def subject_model(subject: Subject, params: dict) -> tuple[SubjectModel, PathLayout]:
    """Scaled model and its path layout (the reference anatomy is read once per process)."""
    ref = _reference(params["model"]["osim_path"])
    model = build_subject_model(ref, subject, params=params)
    return model, PathLayout.from_muscles(model.anatomy.muscles)


def muscle_nemg(model: SubjectModel, nemg: dict[str, float]) -> np.ndarray:
    """Per-muscle nEMG from the seven electrode values (fraction of MVC)."""
    missing = [e for e in ELECTRODES if e not in nemg]
    if missing:
        raise AnalysisError(f"nemg: missing electrode(s) {', '.join(missing)}; expected "
                            f"{', '.join(ELECTRODES)}")
    unknown = [k for k in nemg if k not in ELECTRODES]
    if unknown:
        raise AnalysisError(f"nemg: unknown electrode(s) {', '.join(unknown)}; expected "
                            f"{', '.join(ELECTRODES)}")
    for key, value in nemg.items():
        if not isinstance(value, (int, float)) or isinstance(value, bool) or not \
                np.isfinite(value) or not 0.0 <= value <= NEMG_MAX:
            raise AnalysisError(f"nemg: {key} = {value!r} is not a number in [0, {NEMG_MAX}]")
    return np.array([float(nemg[e]) for e in model.anatomy.muscles.electrodes])


@dataclass
class TaskAnalysis:
    subject: Subject
    spec: TaskSpec
    model: SubjectModel
    task: TaskState
    equilibrium: EquilibriumResult
    nemg: dict[str, float] | None
    stability: StabilityResult | None = None
    params_max_sigmas: float = float("inf")  # the rhythm prior's bound the analysis used

    @property
    def posture(self) -> str:
        return self.spec.posture

    @property
    def load_pct(self) -> float:
        """The hand load as a percentage of body weight."""
        return 100.0 * self.spec.hand_load_n / self.model.weight_n

    @property
    def load_height_m(self) -> float:
        return float(self.task.arms.grip_m[1] - self.task.frames.centre_m[0, 1])

    @property
    def load_lever_m(self) -> float:
        return float(self.task.arms.grip_m[0] - self.task.frames.centre_m[0, 0])

    @property
    def force_coactivity(self) -> float:
        """Seed 003: force of the global abdominal muscles over that of all global muscles
        (fascicles attached to the thorax, i.e. with a path point on the torso body)."""
        m = self.model.anatomy.muscles
        torso = self.model.anatomy.body_names.index("torso")
        force = self.equilibrium.force_n + self.task.passive_muscle_force_n
        glob = np.array([any(b == torso for b, _ in pts) for pts in m.points])
        abd = glob & np.array([r == "abdominal" for r in m.roles])
        total = float(force[glob].sum())
        return float(force[abd].sum() / total) if total > 0.0 else float("nan")

    def to_dict(self) -> dict:
        eq = self.equilibrium
        names = self.model.anatomy.muscles.names
        fraction = self.in_plane_fraction
        electrodes = self.model.anatomy.muscles.electrodes
        muscles = []
        for i, name in enumerate(names):
            row = {"name": name, "electrode": electrodes[i], "force_n": float(eq.force_n[i]),
                   "max_force_n": float(self.model.max_active_force_n[i]),
                   "in_plane_fraction": float(fraction[i]),
                   "out_of_plane_force_n": float(eq.force_n[i]
                                                 * np.sqrt(max(0.0, 1.0 - fraction[i]**2)))}
            if eq.gain is not None:
                row["nemg"] = float(eq.emg_force_n[i] / self.model.max_active_force_n[i])
                row["gain"] = float(eq.gain[i])
            muscles.append(row)
        pressure = self.disc_pressure_mpa
        sigma = eq.rhythm_prior_sd_rad
        levels = []
        for k, name in enumerate(self.model.anatomy.level_names):
            levels.append({
                "name": name,
                "compression_n": float(eq.compression_n[k]),
                "disc_pressure_mpa": float(pressure[k]),
                "shear_n": float(eq.shear_n[k]),
                "passive_moment_nm": float(eq.passive_moment_nm[k]),
                "muscle_moment_nm": float(eq.muscle_moment_nm[k]),
                "external_moment_nm": float(eq.external_moment_nm[k]),
                "residual_nm": float(eq.residual_nm[k]),
                "rotation_deg": float(np.degrees(self.task.pose.segment_angle_rad[k])),
                "rhythm_correction_deg": float(np.degrees(eq.rhythm_correction_rad[k])),
                "rhythm_prior_sd_deg": float(np.degrees(sigma[k])),
            })
        return {
            "subject": {"sex": self.subject.sex, "age_yr": self.subject.age_yr,
                        "height_m": self.subject.height_m, "mass_kg": self.subject.mass_kg},
            "task": self.posture,
            "load_pct": self.load_pct,
            "recruitment": eq.recruitment,
            "converged": eq.converged,
            "feasible": eq.feasible,
            "iterations": eq.iterations,
            "solver_status": eq.solver_status,
            "max_residual_nm": float(np.max(np.abs(eq.residual_nm))),
            "moment_sign": "extension positive (counter-clockwise about +z), on the body above",
            "hand_load_n": self.task.hand_load_n,
            "load_kg": self.task.hand_load_n / self.model.gravity_m_s2,
            "load_lever_m": self.load_lever_m,
            "load_height_m": self.load_height_m,
            "arm_overreach_m": self.task.arms.overreach_m,
            "hand_load_moment_l5s1_nm": self.task.hand_load_n * self.load_lever_m,
            "l5s1_compression_n": float(eq.compression_n[0]),
            "l5s1_shear_n": float(eq.shear_n[0]),
            "force_coactivity": self.force_coactivity,
            "electrode_gains": self.electrode_gains(),
            "rhythm_prior_cost": float(0.5 * np.sum((eq.rhythm_correction_rad / sigma) ** 2)),
            "rhythm_prior_at_bound": self.prior_at_bound(),
            "out_of_plane_force_n": float(sum(m["out_of_plane_force_n"] for m in muscles)),
            **self._stability_dict(),
            "levels": levels,
            "muscles": muscles,
        }

    def prior_at_bound(self, *, rel_tol: float = 1e-6) -> list[str]:
        """Levels whose rhythm departure sits at its bound (``max_sigmas`` prior SDs): the
        recruitment needed all the posture freedom it was given there, a sign that the EMG
        pattern, the kinematics and the model disagree."""
        eq = self.equilibrium
        bound = self.params_max_sigmas * eq.rhythm_prior_sd_rad
        at = np.abs(eq.rhythm_correction_rad) >= bound * (1.0 - rel_tol)
        return [name for name, hit in zip(self.model.anatomy.level_names, at, strict=True)
                if hit]

    @property
    def in_plane_fraction(self) -> np.ndarray:
        """(n,) each fascicle's in-plane share of its line of action, tension-weighted over its
        segments (the force it exerts in the sagittal plane per newton of tension)."""
        g = self.task.paths
        n = self.model.max_active_force_n.size
        seg = np.hypot(*(g.b_m - g.a_m).T)
        total = np.bincount(g.muscle, weights=np.hypot(seg, g.dz_m), minlength=n)
        return np.bincount(g.muscle, weights=seg, minlength=n) / total

    @property
    def disc_pressure_mpa(self) -> np.ndarray:
        """(6,) intradiscal-pressure estimate: correction factor x compression / disc area
        (trunk_model.yaml ``disc_pressure_factor``); negative where the level is in tension."""
        factor = trunk_model_data()["disc_pressure_factor"]["value"]
        return factor * self.equilibrium.compression_n / self.model.passive.disc_area_m2 / 1e6

    def electrode_gains(self) -> dict | None:
        """EMG-assisted mode: per electrode its nEMG and the gains of its fascicles (median
        weighted by the EMG-estimated force, min, max); None in the other mode."""
        eq = self.equilibrium
        if eq.gain is None:
            return None
        electrodes = np.asarray(self.model.anatomy.muscles.electrodes)
        out = {}
        for e in ELECTRODES:
            sel = (electrodes == e) & (eq.emg_force_n > 0.0)
            nemg = None if self.nemg is None else float(self.nemg[e])
            if not sel.any():
                out[e] = {"nemg": nemg, "gain_median": None, "gain_min": None, "gain_max": None}
                continue
            g, w = eq.gain[sel], eq.emg_force_n[sel]
            order = np.argsort(g, kind="stable")
            cum = np.cumsum(w[order])
            median = float(g[order][np.searchsorted(cum, 0.5 * cum[-1])])
            out[e] = {"nemg": nemg, "gain_median": median, "gain_min": float(g.min()),
                      "gain_max": float(g.max())}
        return out

    def _stability_dict(self) -> dict:
        st = self.stability
        if st is None:
            return {"stable": None, "q": None, "sm_hand_n": None, "sm_t1_n": None,
                    "critical_q": None, "natural_frequencies_hz": None,
                    "buckling_modes": None, "vibration_modes": None,
                    "trunk_stiffness_nm_per_rad": None}

        def finite(x):
            return None if x is None or not np.isfinite(x) else float(x)

        ts = st.trunk_stiffness_nm_per_rad
        bodies = self.model.anatomy.body_names[1:]

        def mode(vec):
            if vec is None:
                return None
            v = np.asarray(vec).reshape(-1, 3)
            return [{"body": b, "dx": float(x), "dy": float(y), "dphi": float(p)}
                    for b, (x, y, p) in zip(bodies, v, strict=True)]

        return {
            "stable": st.stable,
            "q": st.q,
            "sm_hand_n": finite(st.sm_hand_n),
            "sm_t1_n": finite(st.sm_t1_n),
            "critical_q": finite(st.critical_q),
            "natural_frequencies_hz": [float(f) for f in st.natural_frequencies_hz],
            "buckling_modes": {"hand": mode(st.hand_mode), "t1": mode(st.t1_mode)},
            "vibration_modes": [mode(st.mode_shapes[:, i] / np.max(np.abs(st.mode_shapes[:, i])))
                                for i in range(3)],
            "trunk_stiffness_nm_per_rad": {"first": ts["first"], "second": ts["second"],
                                           "total": ts["total"],
                                           "q": st.q_stiffness},
            "equilibrium_gradient_max": st.gradient_norm,
        }


def task_spec(*, model: SubjectModel, posture: str | None, load_pct: float | None = None,
              load_kg: float | None = None, hand_lever_m: float | None = None,
              hand_height_m: float | None = None) -> TaskSpec:
    """The task of the arguments: a preset posture, or the grip given relative to the L5-S1
    centre (``posture`` None or 'custom'); the load as % of body weight or in kg (not both)."""
    grip = hand_lever_m is not None or hand_height_m is not None
    if grip and posture not in (None, "custom"):
        raise AnalysisError(f"task: '{posture}' fixes the grip; give hand_lever_m and "
                            "hand_height_m without a task preset")
    if grip and (hand_lever_m is None or hand_height_m is None):
        raise AnalysisError("hand_lever_m, hand_height_m: give both (the grip relative to the "
                            "L5-S1 centre, forward and up)")
    name = "custom" if grip else posture
    if name not in POSTURES + ("custom",):
        raise AnalysisError(f"task: '{posture}' is not one of {', '.join(POSTURES)}")
    for key, value in (("hand_lever_m", hand_lever_m), ("hand_height_m", hand_height_m)):
        if value is not None and (not np.isfinite(value) or abs(value) > 2.0):
            raise AnalysisError(f"{key}: {value} is not a distance within 2 m of L5-S1")
    if load_pct is not None and load_kg is not None:
        raise AnalysisError("load_pct, load_kg: give one of them")
    if load_kg is not None:
        if not np.isfinite(load_kg) or not 0.0 <= load_kg <= LOAD_MAX_KG:
            raise AnalysisError(f"load_kg: {load_kg} is not a mass in [0, {LOAD_MAX_KG:g}] kg")
        load_n = float(load_kg) * model.gravity_m_s2
    else:
        pct = 0.0 if load_pct is None else load_pct
        if not np.isfinite(pct) or not 0.0 <= pct <= 100.0:
            raise AnalysisError(f"load_pct: {pct} is not a percentage of body weight in "
                                "[0, 100]")
        load_n = float(pct) / 100.0 * model.weight_n
    try:
        return TaskSpec(posture=name, hand_load_n=load_n, hand_lever_m=hand_lever_m,
                        hand_height_m=hand_height_m)
    except TaskError as exc:
        raise AnalysisError(f"task: {exc}") from None


def analyze_task(*, subject: Subject, posture: str | None = None, load_pct: float | None = None,
                 load_kg: float | None = None, hand_lever_m: float | None = None,
                 hand_height_m: float | None = None,
                 recruitment: str = "emg-assisted", nemg: dict[str, float] | None = None,
                 t11_flexion_deg: float = 0.0, s1_flexion_deg: float = 0.0,
                 params: dict | None = None, q: float | None = None,
                 q_stiffness: float | None = None, stability: bool = True,
                 inertial_loads=None,
                 scaled_model: tuple[SubjectModel, PathLayout] | None = None) -> TaskAnalysis:
    """Scale the model to ``subject``, build the task and solve the six-level equilibrium.

    The task is a preset ``posture`` (stand, l5s1, shoulder, extended) or a grip at
    ``hand_lever_m`` in front of and ``hand_height_m`` above the L5-S1 centre (global frame of
    the prescribed pose); the hand load is ``load_pct`` of body weight or ``load_kg``.
    ``t11_flexion_deg`` and ``s1_flexion_deg`` are the sagittal rotations relative to the
    subject's relaxed standing trial, flexion positive. ``nemg`` is required for the
    EMG-assisted mode (the seven electrode names, left/right averaged, fraction of MVC).
    ``q`` (margins, critical q, frequencies) and ``q_stiffness`` (trunk stiffness) default to
    ``params["stability"]``; the stability part is skipped for an infeasible equilibrium.
    ``inertial_loads`` (:class:`pipeline.mechanics.inertia.InertialLoads`, optional): the
    segments' d'Alembert forces and couples of a dynamic frame (:mod:`pipeline.frames`).
    ``scaled_model`` (optional): the ``(SubjectModel, PathLayout)`` of ``subject`` to use
    instead of :func:`subject_model` (``subject``, ``params``), e.g. a model whose scaled
    quantities were perturbed (:mod:`pipeline.uncertainty.model`); None: scaled here."""
    params = params if params is not None else merge_params(None)
    if posture is None and hand_lever_m is None and hand_height_m is None:
        raise AnalysisError("task: give a task preset or the grip (hand_lever_m, "
                            "hand_height_m)")
    if recruitment not in RECRUITMENTS:
        raise AnalysisError(f"recruitment: '{recruitment}' is not one of "
                            f"{', '.join(RECRUITMENTS)}")
    for name, value, (lo, hi) in (("t11_deg", t11_flexion_deg, T11_RANGE_DEG),
                                  ("s1_deg", s1_flexion_deg, S1_RANGE_DEG)):
        if not np.isfinite(value) or not lo <= value <= hi:
            raise AnalysisError(f"{name}: {value} is outside {lo:g}..{hi:g} degrees "
                                "(flexion positive)")
    if stability:
        q = float(params["stability"]["q"] if q is None else q)
        q_stiffness = float(params["stability"]["q_stiffness"] if q_stiffness is None
                            else q_stiffness)
        for name, value in (("q", q), ("q_stiffness", q_stiffness)):
            if not np.isfinite(value) or value <= 0.0:
                raise AnalysisError(f"{name}: {value} is not a positive number")
    model, layout = subject_model(subject, params) if scaled_model is None else scaled_model
    spec = task_spec(model=model, posture=posture, load_pct=load_pct, load_kg=load_kg,
                     hand_lever_m=hand_lever_m, hand_height_m=hand_height_m)
    per_muscle = None
    if recruitment == "emg-assisted":
        if nemg is None:
            raise AnalysisError("nemg: the EMG-assisted mode needs the seven electrode values")
        per_muscle = muscle_nemg(model, nemg)
    pelvis, segments = rhythm_angles(model.rhythm, s1_flexion_rad=np.radians(s1_flexion_deg),
                                     t11_flexion_rad=np.radians(t11_flexion_deg))
    try:
        eq = solve_equilibrium(model, layout, spec=spec, pelvis_angle_rad=pelvis,
                               segment_angle_rad=segments, recruitment=recruitment,
                               nemg_per_muscle=per_muscle, params=params,
                               inertial_loads=inertial_loads)
    except TaskError as exc:
        where = "hand_lever_m, hand_height_m" if spec.posture == "custom" else "task"
        raise AnalysisError(f"{where}: {exc}") from None
    result = TaskAnalysis(subject=subject, spec=spec, model=model, task=eq.task, equilibrium=eq,
                          nemg=dict(nemg) if nemg else None,
                          params_max_sigmas=params["equilibrium"]["rhythm_prior"]["max_sigmas"])
    if stability and eq.feasible:
        result.stability = trunk_stability(model, eq, q=q, q_stiffness=q_stiffness)
    return result


def equilibrium_record(analysis: TaskAnalysis) -> dict:
    """What :func:`restore_analysis` needs to rebuild an analysis exactly (JSON-safe floats:
    Python's float repr round-trips)."""
    eq = analysis.equilibrium
    spec = analysis.spec
    return {"posture": spec.posture, "load_pct": analysis.load_pct,
            "hand_load_n": spec.hand_load_n, "hand_lever_m": spec.hand_lever_m,
            "hand_height_m": spec.hand_height_m,
            "recruitment": eq.recruitment, "nemg": analysis.nemg,
            "pelvis_angle_rad": float(analysis.task.pose.angle_rad[0]),
            "segment_angle_rad": [float(x) for x in eq.segment_angle_rad],
            "rhythm_angle_rad": [float(x) for x in eq.rhythm_angle_rad],
            "force_n": [float(x) for x in eq.force_n], "iterations": eq.iterations,
            "converged": eq.converged, "feasible": eq.feasible,
            "solver_status": eq.solver_status}


def restore_analysis(*, subject: Subject, record: dict, params: dict,
                     scaled_model: tuple[SubjectModel, PathLayout] | None = None
                     ) -> TaskAnalysis:
    """The analysis of :func:`equilibrium_record`, without re-solving (no stability yet);
    ``scaled_model`` as in :func:`analyze_task` (None: scaled here)."""
    model, layout = subject_model(subject, params) if scaled_model is None else scaled_model
    per_muscle = muscle_nemg(model, record["nemg"]) if record["nemg"] is not None else None
    spec = TaskSpec(posture=record["posture"], hand_load_n=record["hand_load_n"],
                    hand_lever_m=record["hand_lever_m"], hand_height_m=record["hand_height_m"])
    eq = restore_equilibrium(
        model, layout, spec=spec,
        pelvis_angle_rad=record["pelvis_angle_rad"],
        segment_angle_rad=np.array(record["segment_angle_rad"]),
        rhythm_angle_rad=np.array(record["rhythm_angle_rad"]),
        force_n=np.array(record["force_n"]), recruitment=record["recruitment"],
        nemg_per_muscle=per_muscle, params=params, iterations=record["iterations"],
        converged=record["converged"], feasible=record["feasible"],
        status=record["solver_status"])
    return TaskAnalysis(subject=subject, spec=spec, model=model, task=eq.task, equilibrium=eq,
                        nemg=record["nemg"],
                        params_max_sigmas=params["equilibrium"]["rhythm_prior"]["max_sigmas"])


def add_stability(analysis: TaskAnalysis, *, q: float, q_stiffness: float) -> TaskAnalysis:
    """Margins, critical q, frequencies and trunk stiffness of a feasible analysis."""
    if analysis.equilibrium.feasible:
        analysis.stability = trunk_stability(analysis.model, analysis.equilibrium, q=q,
                                             q_stiffness=q_stiffness)
    return analysis
