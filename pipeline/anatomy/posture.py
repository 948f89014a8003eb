"""Task postures: where the arms and the hand load are (seed 003 section 2.1, Fig. 1).

A task is a :class:`TaskSpec`: a named preset or a grip position given by the user, and the
hand load. The presets (``trunk_model.yaml`` ``postures``):

- ``stand``: arms hanging vertically from the shoulders.
- ``l5s1``: grip at the height of the L5-S1 centre, a horizontal lever of 12 % of body height in
  front of it.
- ``shoulder``: grip at shoulder height, same lever in front of L5-S1.
- ``extended``: arms straight forward, horizontal, at shoulder height (lever = shoulder-to-grip
  length plus the shoulder's own offset from L5-S1).
- ``custom``: the grip at ``hand_lever_m`` in front of and ``hand_height_m`` above the L5-S1
  centre (negative: behind, below), in the global frame of the prescribed pose.

The grip is the hand's centre of mass. Two-link inverse kinematics (upper arm; forearm + hand to
the grip) places the elbow below the shoulder-grip line. Real hands reach further than a rigid
two-link arm from a fixed shoulder (the shoulder girdle moves): a grip beyond the arm's reach by
up to ``max_arm_overreach_m`` (trunk_model.yaml, with its source) is analysed with the load at
the grip and the arms stretched straight toward it, and the overreach is reported; beyond that
it is a :class:`TaskError`. Everything is in the global frame of the prescribed pose, so the
arms follow the trunk rotation. Both arms are lumped (sagittal symmetry); their weight acts on
the torso, the hand load at the grip.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.anatomy.data import trunk_model_data
from pipeline.errors import TrunkstabError
from pipeline.vocabulary import POSTURES

__all__ = ["TaskError", "TaskSpec", "ArmState", "arm_state"]



class TaskError(TrunkstabError, ValueError):
    """A task that cannot be built (unknown posture, unreachable hand position)."""


@dataclass(frozen=True)
class TaskSpec:
    """What the hands do: a preset posture, or ``custom`` with the grip relative to the L5-S1
    centre; ``hand_load_n`` is the load held (both hands)."""

    posture: str
    hand_load_n: float = 0.0
    hand_lever_m: float | None = None
    hand_height_m: float | None = None

    def __post_init__(self) -> None:
        if self.posture not in POSTURES + ("custom",):
            raise TaskError(f"posture '{self.posture}' is not one of "
                            f"{', '.join(POSTURES + ('custom',))}")
        grip_given = (self.hand_lever_m is not None, self.hand_height_m is not None)
        if self.posture == "custom" and not all(grip_given):
            raise TaskError("a custom task needs both hand_lever_m and hand_height_m")
        if self.posture != "custom" and any(grip_given):
            raise TaskError(f"posture '{self.posture}' fixes the grip; give hand_lever_m and "
                            "hand_height_m without a preset (posture 'custom')")
        for name in ("hand_load_n", "hand_lever_m", "hand_height_m"):
            value = getattr(self, name)
            if value is not None and not np.isfinite(value):
                raise TaskError(f"{name}: {value} is not a finite number")
        if self.hand_load_n < 0.0:
            raise TaskError(f"hand_load_n: {self.hand_load_n} is negative")


@dataclass(frozen=True)
class ArmState:
    shoulder_m: np.ndarray
    elbow_m: np.ndarray
    grip_m: np.ndarray  # where the hand load acts
    com_m: np.ndarray  # (3, 2): upper arm, forearm, hand
    mass_kg: np.ndarray  # (3,) both arms
    overreach_m: float = 0.0  # grip distance beyond the straight arm's reach (0: within reach)


def _grip(model, pose, spec: TaskSpec, shoulder: np.ndarray, table: dict) -> np.ndarray | None:
    """The grip of a task (None: hanging arms)."""
    l5s1 = pose.point(0, model.anatomy.joint_in_parent_m[0])
    if spec.posture == "custom":
        return l5s1 + np.array([spec.hand_lever_m, spec.hand_height_m])
    preset = table[spec.posture]
    if preset["hands"] == "hanging":
        return None
    arm = model.anatomy.arm
    if preset["hands"] == "extended":
        return shoulder + np.array([arm.upper_arm_length_m + arm.forearm_to_grip_m, 0.0])
    height = l5s1[1] if preset["height"] == "l5s1" else shoulder[1]
    return np.array([l5s1[0] + preset["lever_fraction_of_height"] * model.subject.height_m,
                     height])


def arm_state(model, pose, spec: TaskSpec, *, data: dict | None = None) -> ArmState:
    data = data or trunk_model_data()
    arm = model.anatomy.arm
    a, b = arm.upper_arm_length_m, arm.forearm_to_grip_m
    shoulder = pose.point(6, arm.shoulder_in_torso_m)
    grip = _grip(model, pose, spec, shoulder, data["postures"])
    overreach = 0.0
    if grip is None:
        down = np.array([0.0, -1.0])
        elbow = shoulder + a * down
        hand = grip = elbow + b * down
    else:
        span = grip - shoulder
        d = float(np.hypot(*span))
        if d < abs(a - b) + 1e-9:
            raise TaskError(f"the grip is {d:.3f} m from the shoulder, closer than the folded "
                            f"arm allows ({abs(a - b):.3f} m)")
        u = span / d
        limit = data["max_arm_overreach_m"]["value"] * model.subject.height_m \
            / data["reference_subject"]["height_m"]
        if d > a + b:
            overreach = d - (a + b)
            if overreach > limit + 1e-12:
                raise TaskError(f"the grip is {d:.3f} m from the shoulder, {overreach:.3f} m "
                                f"beyond the arms' reach ({a + b:.3f} m); at most {limit:.3f} m "
                                "is accepted (max_arm_overreach_m in trunk_model.yaml)")
            elbow = shoulder + a * u
            hand = shoulder + (a + b) * u
        else:
            cos_s = np.clip((a * a + d * d - b * b) / (2 * a * d), -1.0, 1.0)
            alpha = np.arccos(cos_s)
            c, s = np.cos(-alpha), np.sin(-alpha)  # clockwise: elbow below the shoulder-grip line
            elbow = shoulder + a * np.array([c * u[0] - s * u[1], s * u[0] + c * u[1]])
            hand = grip
    fore = hand - elbow
    fore_u = fore / np.linalg.norm(fore)
    upper_u = (elbow - shoulder) / a
    com = np.array([
        shoulder + arm.upper_arm_com_fraction * a * upper_u,
        elbow + arm.forearm_com_fraction * arm.elbow_to_wrist_m * fore_u,
        hand,
    ])
    masses = model.arm_segment_mass_kg
    return ArmState(shoulder_m=shoulder, elbow_m=elbow, grip_m=np.asarray(grip, dtype=float),
                    com_m=com,
                    mass_kg=np.array([masses["upper_arm"], masses["forearm"], masses["hand"]]),
                    overreach_m=float(overreach))
