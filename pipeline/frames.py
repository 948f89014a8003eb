"""A recorded trial, frame by frame: the public API behind ``trunkstab frames`` (docs/frames.md).

One subject, a :class:`pipeline.io.frames.FrameTable` in, one result row per frame out. Each
frame is a static task with the grip and hand load of its row (``analyze_task``'s custom
task) at the frame's T11/S1 rotations, solved by the six-level equilibrium of
:mod:`pipeline.mechanics.equilibrium`:

- **Electrodes**: the recorded ``nemg_<electrode>`` columns drive their fascicles
  (EMG-assisted). A missing electrode takes the nEMG of the electrode that
  ``frames.electrode_proxies`` names for it; otherwise its fascicles are recruited by the same
  QP with no EMG term (their squared stress priced on ``equilibrium.cubed_stress_scale_pa``,
  ``unmeasured_muscles`` of :func:`~pipeline.mechanics.equilibrium.solve_equilibrium`).
- **Warm start** (``frames.warm_start``): each frame starts from the previous one's forces,
  rhythm departures, multipliers, OSQP solver (its active set) and posture Jacobian; forces and
  departures are extrapolated linearly in time from the two previous frames when both were
  solved. A frame that fails to solve is reported unsolved with its residuals (never dropped)
  and the next frame starts cold.
- **Dynamic** (``dynamic=True``): the segments' d'Alembert forces and couples
  (:mod:`pipeline.mechanics.inertia`, accelerations by the smoothed finite differences of
  ``frames.acceleration_half_window_s`` / ``acceleration_min_points``) enter every level's
  equilibrium; the hand load is taken as given.
- **Stability** every ``stability_every`` frames (feasible ones): margins and critical q.

The reported ``l5s1_extension_moment_nm`` is the moment the trunk's tissues (muscles and the
passive motion segment) produce at L5-S1 on the body above, extension positive; with the
residual ~0 it equals minus the external (and inertial) moment there.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from pipeline.analysis import (
    RECRUITMENTS,
    S1_RANGE_DEG,
    T11_RANGE_DEG,
    AnalysisError,
    subject_model,
)
from pipeline.anatomy.posture import TaskError, TaskSpec, arm_state
from pipeline.anatomy.subject import Subject
from pipeline.io.frames import FramesError, FrameTable
from pipeline.mechanics.equilibrium import (
    EquilibriumResult,
    rhythm_prior_sd_rad,
    solve_equilibrium,
)
from pipeline.mechanics.inertia import InertialLoads, frame_kinematics, inertial_loads
from pipeline.mechanics.kinematics import prescribed_pose, rhythm_angles
from pipeline.stability.trunk import StabilityResult, trunk_stability
from pipeline.vocabulary import ELECTRODES

__all__ = ["FrameAnalysis", "TrialAnalysis", "analyze_frames", "electrode_setup",
           "result_columns"]


@dataclass
class FrameAnalysis:
    """One frame: its equilibrium, its inertial loads (dynamic mode) and stability if run."""

    index: int
    time_s: float
    equilibrium: EquilibriumResult | None  # None: the task could not be built (status says)
    inertial: InertialLoads | None
    stability: StabilityResult | None = None
    status: str = ""

    @property
    def solved(self) -> bool:
        eq = self.equilibrium
        return eq is not None and bool(eq.converged and eq.feasible)


@dataclass
class TrialAnalysis:
    subject: Subject
    frames: FrameTable
    recruitment: str
    dynamic: bool
    model: object  # SubjectModel
    results: list[FrameAnalysis]
    measured: tuple[str, ...]  # electrodes with their own nEMG
    proxied: dict[str, str]  # missing electrode -> the recorded one it takes
    optimised: tuple[str, ...]  # missing electrodes recruited without EMG
    wall_s: float
    warm_start: bool
    q: float | None = None
    notes: list[str] = field(default_factory=list)

    @property
    def n_solved(self) -> int:
        return sum(r.solved for r in self.results)

    def columns(self) -> dict[str, list]:
        return result_columns(self)

    def summary(self) -> dict:
        cols = self.columns()
        n = len(self.results)
        comp = np.array(cols["l5s1_compression_n"], dtype=float)
        moment = np.array(cols["l5s1_extension_moment_nm"], dtype=float)
        solved = np.array(cols["solved"], dtype=bool)

        def peak(values):
            v = np.where(solved, values, np.nan)
            if not np.any(np.isfinite(v)):
                return None, None
            i = int(np.nanargmax(v))
            return float(v[i]), float(self.frames.time_s[i])

        c_peak, c_time = peak(comp)
        m_peak, m_time = peak(moment)
        eqs = [r.equilibrium for r in self.results]
        return {
            "source": self.frames.source, "frames": n, "solved": self.n_solved,
            "unsolved": n - self.n_solved,
            "infeasible": sum(e is not None and not e.feasible for e in eqs),
            "not_converged": sum(e is not None and e.feasible and not e.converged
                                 for e in eqs),
            "task_errors": sum(e is None for e in eqs),
            "unsolved_times_s": [float(r.time_s) for r in self.results if not r.solved][:50],
            "recruitment": self.recruitment, "dynamic": self.dynamic,
            "warm_start": self.warm_start,
            "electrodes_measured": list(self.measured),
            "electrodes_proxied": dict(self.proxied),
            "electrodes_optimised": list(self.optimised),
            "ignored_columns": list(self.frames.ignored_columns),
            "duration_s": float(self.frames.time_s[-1] - self.frames.time_s[0]),
            "wall_s": self.wall_s, "ms_per_frame": 1e3 * self.wall_s / max(n, 1),
            "iterations_median": float(np.median([e.iterations for e in eqs if e is not None]))
            if any(e is not None for e in eqs) else None,
            "peak_l5s1_compression_n": c_peak, "peak_l5s1_compression_time_s": c_time,
            "peak_l5s1_extension_moment_nm": m_peak, "peak_l5s1_extension_moment_time_s": m_time,
            "stability_frames": sum(r.stability is not None for r in self.results),
            "notes": list(self.notes),
        }


def electrode_setup(frames: FrameTable, *, recruitment: str, proxies: dict | None
                    ) -> tuple[dict[str, np.ndarray], dict[str, str], tuple[str, ...]]:
    """(nEMG per electrode used, proxies applied, electrodes optimised without EMG)."""
    proxies = dict(proxies or {})
    nemg = dict(frames.nemg)
    if recruitment != "emg-assisted":
        return {}, {}, ()
    if not nemg:
        raise AnalysisError("recruitment: emg-assisted needs nemg_<electrode> columns "
                            f"({', '.join(ELECTRODES)}); or use min-cubed-stress")
    applied = {}
    for missing, source in proxies.items():
        if missing in nemg:
            continue  # recorded: the proxy is not needed
        if source not in nemg:
            raise AnalysisError(f"frames.electrode_proxies: '{missing}' takes '{source}', "
                                f"which this trial does not record (it has "
                                f"{', '.join(sorted(frames.nemg))})")
        applied[missing] = source
    for missing, source in applied.items():
        nemg[missing] = frames.nemg[source]
    optimised = tuple(e for e in ELECTRODES if e not in nemg)
    return nemg, applied, optimised


def _check_ranges(frames: FrameTable) -> None:
    for name, values, (lo, hi) in (("t11_deg", frames.t11_deg, T11_RANGE_DEG),
                                   ("s1_deg", frames.s1_deg, S1_RANGE_DEG)):
        bad = np.flatnonzero((values < lo) | (values > hi))
        if bad.size:
            i = int(bad[0])
            raise FramesError(f"{frames.where(i)}, column '{name}': {values[i]:g}, expected "
                              f"{lo:g}..{hi:g} degrees (flexion positive)")
    for name, values in (("hand_lever_m", frames.hand_lever_m),
                         ("hand_height_m", frames.hand_height_m)):
        bad = np.flatnonzero(np.abs(values) > 2.0)
        if bad.size:
            i = int(bad[0])
            raise FramesError(f"{frames.where(i)}, column '{name}': {values[i]:g}, expected a "
                              "distance within 2 m of L5-S1")


def _extrapolate(history: list[tuple[float, np.ndarray, np.ndarray]], t_next: float,
                 bound_rad: np.ndarray) -> tuple[np.ndarray, np.ndarray] | None:
    """Forces and departures extrapolated linearly from the two previous solved frames (the
    departures only when they stay within this frame's bounds; else the last ones)."""
    if len(history) < 2:
        return None
    (t0, f0, d0), (t1, f1, d1) = history[-2:]
    ratio = (t_next - t1) / (t1 - t0)
    force = np.maximum(f1 + ratio * (f1 - f0), 0.0)
    corr = d1 + ratio * (d1 - d0)
    if not np.all(np.abs(corr) <= bound_rad):
        corr = d1 if np.all(np.abs(d1) <= bound_rad) else None
    return force, corr


def analyze_frames(*, subject: Subject, frames: FrameTable, recruitment: str = "emg-assisted",
                   params: dict, dynamic: bool = False, stability_every: int | None = None,
                   q: float | None = None, q_stiffness: float | None = None,
                   warm_start: bool | None = None,
                   progress: Callable[[int, int], None] | None = None,
                   scaled_model: tuple | None = None) -> TrialAnalysis:
    """Analyse every frame of ``frames`` for ``subject`` (module docstring); ``scaled_model``:
    the subject's ``(SubjectModel, PathLayout)`` when already built (None: built here)."""
    t_start = time.perf_counter()
    if recruitment not in RECRUITMENTS:
        raise AnalysisError(f"recruitment: '{recruitment}' is not one of "
                            f"{', '.join(RECRUITMENTS)}")
    if stability_every is not None and (isinstance(stability_every, bool)
                                        or stability_every < 1):
        raise AnalysisError(f"stability_every: {stability_every} is not a frame count >= 1")
    fp = params["frames"]
    warm_on = fp["warm_start"] if warm_start is None else bool(warm_start)
    _check_ranges(frames)
    model, layout = subject_model(subject, params) if scaled_model is None else scaled_model
    nemg, proxied, optimised = electrode_setup(frames, recruitment=recruitment,
                                               proxies=fp["electrode_proxies"])
    electrodes = np.asarray(model.anatomy.muscles.electrodes)
    unmeasured = np.isin(electrodes, optimised) if optimised else None
    n = frames.n_frames
    specs, pelvis, segments = [], np.empty(n), np.empty((n, 6))
    for i in range(n):
        try:
            spec = TaskSpec(posture="custom", hand_load_n=float(frames.load_n[i]),
                            hand_lever_m=float(frames.hand_lever_m[i]),
                            hand_height_m=float(frames.hand_height_m[i]))
        except TaskError as exc:
            raise FramesError(f"{frames.where(i)}: {exc}") from None
        pelvis[i], segments[i] = rhythm_angles(
            model.rhythm, s1_flexion_rad=np.radians(frames.s1_deg[i]),
            t11_flexion_rad=np.radians(frames.t11_deg[i]))
        try:  # the grip must be reachable at the frame's prescribed posture
            arm_state(model, prescribed_pose(model.anatomy, pelvis_angle_rad=pelvis[i],
                                             segment_angle_rad=segments[i]), spec)
        except TaskError as exc:
            raise FramesError(f"{frames.where(i)}, columns 'hand_lever_m', 'hand_height_m': "
                              f"{exc}") from None
        specs.append(spec)
    inertia: list[InertialLoads | None] = [None] * n
    if dynamic:
        kin = frame_kinematics(model, pelvis_angle_rad=pelvis, segment_angle_rad=segments,
                               specs=specs, l5s1_position_m=frames.l5s1_position_m)
        try:
            inertia = inertial_loads(model, kin, time_s=frames.time_s,
                                     half_window_s=fp["acceleration_half_window_s"],
                                     min_points=fp["acceleration_min_points"])
        except ValueError as exc:
            raise FramesError(f"{frames.source}: --dynamic: {exc}") from None
    per_muscle = None
    if recruitment == "emg-assisted":
        per_muscle = np.zeros((n, electrodes.size))
        for e, values in nemg.items():
            per_muscle[:, electrodes == e] = np.asarray(values)[:, None]
    if stability_every is not None:
        q = float(params["stability"]["q"] if q is None else q)
        q_stiffness = float(params["stability"]["q_stiffness"] if q_stiffness is None
                            else q_stiffness)
    prior = params["equilibrium"]["rhythm_prior"]
    warm: dict | None = {} if warm_on else None
    history: list[tuple[float, np.ndarray, np.ndarray]] = []
    results = []
    for i in range(n):
        if warm is not None and warm:
            bound = prior["max_sigmas"] * prior["sd_scale"] * rhythm_prior_sd_rad(
                model, segments[i])
            guess = _extrapolate(history, float(frames.time_s[i]), bound)
            if guess is not None:
                warm["force_n"] = guess[0]
                if guess[1] is not None:
                    warm["correction_rad"] = guess[1]
        def solve(start, i=i):
            return solve_equilibrium(
                model, layout, spec=specs[i], pelvis_angle_rad=float(pelvis[i]),
                segment_angle_rad=segments[i], recruitment=recruitment,
                nemg_per_muscle=None if per_muscle is None else per_muscle[i], params=params,
                inertial_loads=inertia[i], unmeasured_muscles=unmeasured, warm_start=start)

        try:
            started_warm = bool(warm)
            eq = solve(warm)
            if started_warm and not (eq.converged and eq.feasible):
                # a warm start that did not converge is retried cold (the cold solve is
                # the reference; a frame is reported unsolved only if that fails too)
                warm.clear()
                eq = solve(warm)
            status = eq.solver_status
        except TaskError as exc:  # the corrected posture moved the grip out of reach
            eq, status = None, f"task: {exc}"
            if warm is not None:
                warm.clear()
        result = FrameAnalysis(index=i, time_s=float(frames.time_s[i]), equilibrium=eq,
                               inertial=inertia[i], status=status)
        if result.solved:
            history = (history + [(result.time_s, eq.force_n.copy(),
                                   eq.rhythm_correction_rad.copy())])[-2:]
        else:
            history = []
        if stability_every is not None and i % stability_every == 0 and eq is not None \
                and eq.feasible:
            result.stability = trunk_stability(model, eq, q=q, q_stiffness=q_stiffness)
        results.append(result)
        if progress is not None:
            progress(i + 1, n)
    notes = []
    if recruitment != "emg-assisted" and frames.nemg:
        notes.append(f"nemg columns ({', '.join(frames.nemg)}) not used by {recruitment}")
    return TrialAnalysis(subject=subject, frames=frames, recruitment=recruitment,
                         dynamic=dynamic, model=model, results=results,
                         measured=tuple(e for e in ELECTRODES if e in frames.nemg),
                         proxied=proxied, optimised=optimised,
                         wall_s=time.perf_counter() - t_start, warm_start=warm_on, q=q,
                         notes=notes)


def _gain_median(eq: EquilibriumResult, electrodes: np.ndarray, e: str) -> float:
    """The EMG-force-weighted median gain of an electrode's fascicles (as ``analyze``)."""
    sel = (electrodes == e) & (eq.emg_force_n > 0.0)
    if not sel.any():
        return float("nan")
    g, w = eq.gain[sel], eq.emg_force_n[sel]
    order = np.argsort(g, kind="stable")
    cum = np.cumsum(w[order])
    return float(g[order][np.searchsorted(cum, 0.5 * cum[-1])])


def result_columns(trial: TrialAnalysis) -> dict[str, list]:
    """The result table: one row per input frame (docs/frames.md lists the columns)."""
    levels = list(trial.model.anatomy.level_names)
    electrodes = np.asarray(trial.model.anatomy.muscles.electrodes)
    fmax = trial.model.max_active_force_n
    cols: dict[str, list] = {"time_s": [], "solved": [], "converged": [], "feasible": [],
                             "iterations": [], "status": [], "l5s1_compression_n": [],
                             "l5s1_shear_n": [], "l5s1_extension_moment_nm": [],
                             "l5s1_inertial_moment_nm": [], "max_residual_nm": []}
    for lv in levels:
        for key in ("compression_n", "shear_n", "extension_moment_nm", "residual_nm"):
            cols[f"{lv}_{key}"] = []
    gains = [e for e in ELECTRODES if e in trial.measured or e in trial.proxied]
    for e in gains:
        cols[f"gain_{e}"] = []
    for e in trial.optimised:
        cols[f"activation_{e}"] = []
    stab = trial.q is not None
    if stab:
        for key in ("stable", "sm_hand_n", "sm_t1_n", "critical_q"):
            cols[key] = []
    nan = float("nan")
    for r in trial.results:
        eq = r.equilibrium
        cols["time_s"].append(r.time_s)
        cols["solved"].append(r.solved)
        cols["converged"].append(bool(eq is not None and eq.converged))
        cols["feasible"].append(bool(eq is not None and eq.feasible))
        cols["iterations"].append(eq.iterations if eq is not None else 0)
        cols["status"].append(r.status)
        if eq is None:
            tissue = comp = shear = resid = np.full(6, nan)
            inertial = nan
        else:
            tissue = eq.muscle_moment_nm + eq.passive_moment_nm
            comp, shear, resid = eq.compression_n, eq.shear_n, eq.residual_nm
            inertial = _inertial_moment_l5s1(trial, r) if r.inertial is not None else 0.0
        cols["l5s1_compression_n"].append(float(comp[0]))
        cols["l5s1_shear_n"].append(float(shear[0]))
        cols["l5s1_extension_moment_nm"].append(float(tissue[0]))
        cols["l5s1_inertial_moment_nm"].append(float(inertial))
        cols["max_residual_nm"].append(float(np.max(np.abs(resid))))
        for k, lv in enumerate(levels):
            cols[f"{lv}_compression_n"].append(float(comp[k]))
            cols[f"{lv}_shear_n"].append(float(shear[k]))
            cols[f"{lv}_extension_moment_nm"].append(float(tissue[k]))
            cols[f"{lv}_residual_nm"].append(float(resid[k]))
        for e in gains:
            cols[f"gain_{e}"].append(nan if eq is None else _gain_median(eq, electrodes, e))
        for e in trial.optimised:
            sel = electrodes == e
            cols[f"activation_{e}"].append(nan if eq is None else
                                           float(eq.force_n[sel].sum() / fmax[sel].sum()))
        if stab:
            st = r.stability
            cols["stable"].append(None if st is None else bool(st.stable))
            for key in ("sm_hand_n", "sm_t1_n", "critical_q"):
                v = None if st is None else getattr(st, key)
                cols[key].append(nan if v is None or not np.isfinite(v) else float(v))
    return cols


def _inertial_moment_l5s1(trial: TrialAnalysis, r: FrameAnalysis) -> float:
    """The d'Alembert loads' moment about the L5-S1 beam point at the solved posture (the
    part of the external moment the dynamic mode adds)."""
    task = r.equilibrium.task
    n_mass = trial.model.mass_kg.size
    il = r.inertial
    forces = np.concatenate([il.mass_force_n, il.arm_force_n])
    points = task.load_points_m[:n_mass + 3]
    rel = points - task.frames.beam_point_m[0]
    above = task.load_bodies[:n_mass + 3] > 0
    moment = np.sum(above * (rel[:, 0] * forces[:, 1] - rel[:, 1] * forces[:, 0]))
    return float(moment + il.body_couple_nm[1:].sum())
