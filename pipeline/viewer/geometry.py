"""The subject viewer's anatomy: the subject-scaled reference model placed with a task's poses.

The planar model lies in the x-y plane (x anterior, y superior, metres), z lateral. Everything the
MCAP holds is drawn from the MCAP (body origins, muscle paths, loads, modes, signals). The level
centres, disc frames, T1, shoulder, arms and outlines are body-fixed points of the subject-scaled
reference anatomy (:func:`pipeline.analysis.subject_model` with the subject's anthropometrics
from ``/model/summary``) placed with the logged body poses (:func:`place`); every task checks
that these points reproduce the logged chain (level centres seen from both bodies, muscle
attachment points) and the about panel reports the largest discrepancy (a warning above
:data:`GEOMETRY_TOL_M`). The pelvis and torso outlines are convex hulls (:func:`hull`) of body
points. docs/viewer.md describes the drawing.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.viewer.read import TaskState, ViewerError

__all__ = ["BODIES", "GEOMETRY_TOL_M", "Geometry", "subject_geometry", "hull", "logged_pose",
           "Placed", "place"]

GEOMETRY_TOL_M = 1.0e-6  # anatomy vs logged chain: above this the about panel warns
BODIES = ("pelvis", "L5", "L4", "L3", "L2", "L1", "torso")
_OUTLINE_EXCLUDED_GROUPS = ("EO", "IO")  # abdominal wall riding on the pelvis (Abdomen body)


@dataclass(frozen=True)
class Geometry:
    """Body-fixed points of the subject-scaled reference anatomy (see the module docstring)."""

    model: object  # pipeline.anatomy.subject.SubjectModel
    outline_local_m: dict[int, np.ndarray]  # body index -> (n, 2) points, pelvis and torso

    @property
    def anatomy(self):
        return self.model.anatomy


def subject_geometry(subject: dict, *, params: dict) -> Geometry:
    """The geometry of the subject of ``/model/summary`` (keys sex, age_yr, height_m, mass_kg)."""
    from pipeline.analysis import subject_model
    from pipeline.anatomy.subject import Subject

    model, _ = subject_model(Subject(sex=subject["sex"], age_yr=float(subject["age_yr"]),
                                     height_m=float(subject["height_m"]),
                                     mass_kg=float(subject["mass_kg"])), params)
    anat = model.anatomy
    if tuple(anat.body_names) != BODIES:
        raise ViewerError(f"the anatomy's bodies {anat.body_names} are not {BODIES}")
    m = anat.muscles
    outline: dict[int, list[np.ndarray]] = {0: [np.zeros(2), anat.joint_in_parent_m[0]],
                                            6: [anat.joint_in_child_m[5], model.t1_in_torso_m,
                                                anat.arm.shoulder_in_torso_m]}
    for i, pts in enumerate(m.points):
        if m.groups[i] in _OUTLINE_EXCLUDED_GROUPS:
            continue
        for body, local in pts:
            if body in outline:
                outline[body].append(np.asarray(local, dtype=float))
    return Geometry(model=model, outline_local_m={b: np.array(p) for b, p in outline.items()})


def hull(points: np.ndarray) -> np.ndarray:
    """Convex hull of planar points, counter-clockwise, closed (first point repeated)."""
    pts = sorted({(float(x), float(y)) for x, y in points})
    if len(pts) < 3:
        return np.array(pts + pts[:1])

    def half(seq):
        out: list[tuple[float, float]] = []
        for p in seq:
            while len(out) >= 2 and ((out[-1][0] - out[-2][0]) * (p[1] - out[-2][1])
                                     - (out[-1][1] - out[-2][1]) * (p[0] - out[-2][0])) <= 0:
                out.pop()
            out.append(p)
        return out

    lower, upper = half(pts), half(reversed(pts))
    ring = lower[:-1] + upper[:-1]
    return np.array(ring + ring[:1])


def logged_pose(state: TaskState):
    from pipeline.mechanics.kinematics import Pose

    by_name = {b["name"]: b for b in state.segments}
    missing = [b for b in BODIES if b not in by_name]
    if missing:
        raise ViewerError(f"task {state.name}: /model/segments lacks {', '.join(missing)}")
    return Pose(angle_rad=np.array([by_name[b]["angle_rad"] for b in BODIES], dtype=float),
                origin_m=np.array([[by_name[b]["x_m"], by_name[b]["y_m"]] for b in BODIES],
                                  dtype=float))


@dataclass(frozen=True)
class Placed:
    """Anatomy points of one task in the global frame."""

    centre_m: np.ndarray  # (6, 2) level centres (from the body below)
    anterior: np.ndarray  # (6, 2)
    superior: np.ndarray  # (6, 2)
    t1_m: np.ndarray
    shoulder_m: np.ndarray
    elbow_m: np.ndarray | None
    grip_m: np.ndarray | None
    error_m: float  # largest discrepancy with the logged chain


def place(geo: Geometry, state: TaskState, pose) -> Placed:
    from pipeline.anatomy.posture import TaskError, TaskSpec, arm_state
    from pipeline.mechanics.kinematics import level_frames
    from pipeline.vocabulary import parse_task

    anat = geo.anatomy
    frames = level_frames(anat, pose, beam_offset_m=geo.model.beam_offset_m)
    from_upper = pose.point(np.arange(1, 7), anat.joint_in_child_m)
    errors = [float(np.max(np.linalg.norm(frames.centre_m - from_upper, axis=1)))]
    names = {n: i for i, n in enumerate(anat.muscles.names)}
    for mus in state.muscles:
        i = names.get(mus["name"])
        path = np.asarray(mus["path_m"], dtype=float)
        if i is None or path.shape[0] < 2:
            continue
        pts = anat.muscles.points[i]
        first = pose.point(pts[0][0], np.asarray(pts[0][1]))
        last = pose.point(pts[-1][0], np.asarray(pts[-1][1]))
        errors.append(float(max(np.linalg.norm(path[0] - first), np.linalg.norm(path[-1] - last))))
    elbow = grip = None
    try:
        posture, _ = parse_task(state.name)
        arms = arm_state(geo.model, pose, TaskSpec(posture=posture))
        elbow, grip = arms.elbow_m, arms.grip_m
    except (ValueError, TaskError):
        pass
    return Placed(centre_m=frames.centre_m, anterior=frames.anterior, superior=frames.superior,
                   t1_m=pose.point(6, geo.model.t1_in_torso_m),
                   shoulder_m=pose.point(6, anat.arm.shoulder_in_torso_m), elbow_m=elbow,
                   grip_m=grip, error_m=max(errors))
