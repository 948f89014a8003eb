"""The sagittal reference anatomy, read from an OpenSim trunk model.

The OpenSim bodies are grouped into the seven bodies of the sagittal model (``bodies`` in
``trunk_model.yaml``): pelvis (+ sacrum, + the Abdomen helper body), L5 ... L1 and the torso
(+ the humeri, for the latissimus insertion). Every point is expressed at the model's default
pose (all coordinates 0) in axes parallel to the pelvis frame (x anterior, y superior), then
projected on the sagittal plane (z dropped). Left and right muscles (``*_r``/``*_l`` with the
same path layout) are merged into one sagittal fascicle with the summed strength and the mean
projected points.

2-D treatment of the helper geometry (see docs/model.md):

- Abdomen: a massless body on the sacrum whose three rotational coordinates are free in the
  file (no coupler constraint). In the sagittal model its points ride on the pelvis at their
  default-pose position: the external-oblique fascicles that end on it act on the pelvis.
- Wrap cylinders whose axis is the z axis (the torso ``Cylinder``) become circles in the
  sagittal plane, wrapped by the shortest tangent-arc-tangent path when the straight segment
  would cut them (:mod:`pipeline.mechanics.muscle_paths`). Ellipsoid wraps (``Chest_r``/``Chest_l``
  of latissimus dorsi, quadrant z: lateral) and cylinders with other axes cannot be projected
  and are dropped, each listed in ``ReferenceAnatomy.notes``.

Required body names: those in ``bodies`` of ``trunk_model.yaml`` (pelvis, lumbar5, lumbar4,
lumbar3, lumbar2, lumbar1, torso; sacrum, Abdomen and the humeri are optional) and a joint from
each lumbar body to the next; the shoulder is the joint from ``torso`` to ``humerus_r``, the arm
lengths come from ``humerus_r`` -> ``ulna_r`` -> ``radius_r`` -> ``hand_r``. A missing one raises
:class:`~pipeline.io.osim.OsimError` naming it.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from pipeline.anatomy.data import LFB_OSIM, trunk_model_data
from pipeline.io.osim import OsimError, OsimModel, read_osim

__all__ = ["ReferenceAnatomy", "MuscleTable", "ArmGeometry", "FileMasses", "reference_anatomy"]

BODY_ORDER = ("pelvis", "L5", "L4", "L3", "L2", "L1", "torso")


@dataclass(frozen=True)
class MuscleTable:
    """Sagittal fascicles. ``points`` per muscle: list of (body index, local xy in metres)."""

    names: tuple[str, ...]
    groups: tuple[str, ...]
    electrodes: tuple[str, ...]
    roles: tuple[str, ...]
    max_isometric_force_n: np.ndarray  # summed over the merged sides
    optimal_fiber_length_m: np.ndarray
    tendon_slack_length_m: np.ndarray
    pennation_angle_rad: np.ndarray
    points: tuple[tuple[tuple[int, np.ndarray], ...], ...]
    # circle wraps: (muscle index, body index, centre local xy, radius)
    wraps: tuple[tuple[int, int, np.ndarray, float], ...]
    # per muscle, per path segment: the medio-lateral (z) extent of the segment, |z_b - z_a|
    # averaged over the merged sides. Sagittal rotations keep it, so a segment's line of
    # action has the in-plane fraction |d_xy| / sqrt(|d_xy|^2 + dz^2) in any posture.
    out_of_plane_m: tuple[np.ndarray, ...] = ()

    def __len__(self) -> int:
        return len(self.names)


@dataclass(frozen=True)
class ArmGeometry:
    shoulder_in_torso_m: np.ndarray  # (2,)
    upper_arm_length_m: float
    forearm_to_grip_m: float  # elbow to the hand's centre of mass (the grip)
    upper_arm_com_fraction: float  # from the shoulder
    forearm_com_fraction: float  # from the elbow, of the elbow-to-wrist length
    elbow_to_wrist_m: float


@dataclass(frozen=True)
class FileMasses:
    """The model file's own inertial data, at the default pose, in the sagittal model's bodies.

    ``body``, ``mass_kg``, ``local_m`` (centre of mass in the body's frame, pelvis axes),
    ``inertia_kg_m2`` (about the medio-lateral axis through the centre of mass) per OpenSim
    body lumped into L5 ... torso (arm bodies excluded); ``arm`` per arm segment (both sides):
    ``{name: (mass_kg, inertia_kg_m2)}``."""

    names: tuple[str, ...]
    body: np.ndarray
    mass_kg: np.ndarray
    local_m: np.ndarray
    inertia_kg_m2: np.ndarray
    arm: dict[str, tuple[float, float]]


@dataclass(frozen=True)
class ReferenceAnatomy:
    source: Path
    body_names: tuple[str, ...]
    level_names: tuple[str, ...]
    body_origin_m: np.ndarray  # (7, 2) default pose, pelvis axes
    joint_in_parent_m: np.ndarray  # (6, 2) level centre in the lower body's frame
    joint_in_child_m: np.ndarray  # (6, 2) level centre in the upper body's frame
    muscles: MuscleTable
    arm: ArmGeometry
    notes: tuple[str, ...] = field(default=())
    masses: FileMasses | None = None

    @property
    def joint_centre_m(self) -> np.ndarray:
        """(6, 2) level centres at the default pose."""
        return self.body_origin_m[:-1] + self.joint_in_parent_m

    @property
    def disc_angle_rad(self) -> np.ndarray:
        """(6,) orientation of each disc mid-plane at the default pose (counter-clockwise).

        The OpenSim joint frames are all parallel to the pelvis, so they carry no lordosis.
        The axis of each lumbar vertebra is taken as the line through its two joint centres;
        a disc's normal is the mean of the axes of its two vertebrae (L5-S1: L5's axis alone,
        T12-L1: L1's alone, the sacrum and the torso having no second centre)."""
        centres = self.joint_centre_m
        axis = np.diff(centres, axis=0)  # (5, 2): L5, L4, L3, L2, L1
        vert = -np.arctan2(axis[:, 0], axis[:, 1])
        disc = np.empty(6)
        disc[0] = vert[0]
        disc[1:5] = 0.5 * (vert[:-1] + vert[1:])
        disc[5] = vert[-1]
        return disc


def _rot3(xyz: np.ndarray) -> np.ndarray:
    """OpenSim body-fixed X-Y-Z rotation sequence."""
    cx, cy, cz = np.cos(xyz)
    sx, sy, sz = np.sin(xyz)
    rx = np.array([[1, 0, 0], [0, cx, -sx], [0, sx, cx]])
    ry = np.array([[cy, 0, sy], [0, 1, 0], [-sy, 0, cy]])
    rz = np.array([[cz, -sz, 0], [sz, cz, 0], [0, 0, 1]])
    return rx @ ry @ rz


def _body_frames(osim: OsimModel) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    """Origin and rotation of every body in the pelvis frame at the default pose."""
    frames: dict[str, tuple[np.ndarray, np.ndarray]] = {"pelvis": (np.zeros(3), np.eye(3))}
    pending = list(osim.joints.values())
    progress = True
    while pending and progress:
        progress = False
        for joint in list(pending):
            parent, child = joint.parent.body, joint.child.body
            if parent in frames and child not in frames:
                p_par, r_par = frames[parent]
                r_pf = r_par @ _rot3(joint.parent.orientation_rad)
                r_child = r_pf @ _rot3(joint.child.orientation_rad).T
                origin = (p_par + r_par @ joint.parent.translation_m
                          - r_child @ joint.child.translation_m)
                frames[child] = (origin, r_child)
                pending.remove(joint)
                progress = True
            elif child in frames or parent == "ground":
                pending.remove(joint)
                progress = True
    return frames


def _group_of(name: str, table: list[dict], *, source: Path) -> dict:
    for entry in table:
        if name.startswith(entry["prefix"]):
            return entry
    prefixes = ", ".join(e["prefix"] for e in table)
    raise OsimError(f"{source}: muscle '{name}' matches no muscle-group prefix ({prefixes}); "
                    "add it to muscle_groups in trunk_model.yaml")


def reference_anatomy(osim_path: str | Path | None = None, *, data: dict | None = None
                      ) -> ReferenceAnatomy:
    """Build the sagittal reference anatomy from an OpenSim model (default: the packaged LFB)."""
    source = Path(osim_path) if osim_path else LFB_OSIM
    data = data or trunk_model_data()
    osim = read_osim(source)
    frames = _body_frames(osim)
    groups: dict[str, list[str]] = data["bodies"]
    primary = {name: members[0] for name, members in groups.items()}
    for name in BODY_ORDER:
        if primary[name] not in osim.bodies:
            raise OsimError(f"{source}: required body '{primary[name]}' (sagittal body {name}) "
                            f"is missing; bodies present: {', '.join(osim.bodies)}")
        if primary[name] not in frames:
            raise OsimError(f"{source}: body '{primary[name]}' is not connected to the pelvis")
    body_of: dict[str, int] = {}
    for index, name in enumerate(BODY_ORDER):
        for member in groups[name]:
            if member in frames:
                body_of[member] = index
    origin3 = np.array([frames[primary[n]][0] for n in BODY_ORDER])
    body_origin = origin3[:, :2].copy()

    def to_sagittal(body: str, loc: np.ndarray) -> tuple[int, np.ndarray]:
        if body not in body_of:
            raise OsimError(f"{source}: body '{body}' is not part of the sagittal model "
                            f"(bodies in trunk_model.yaml: {groups})")
        p, r = frames[body]
        glob = p + r @ loc
        index = body_of[body]
        return index, glob[:2] - body_origin[index]

    def lateral(body: str, loc: np.ndarray) -> float:
        """Medio-lateral (z) coordinate of a point at the default pose."""
        p, r = frames[body]
        return float((p + r @ loc)[2])

    # Level centres: the joint from each lumbar body to the next.
    jp, jc = [], []
    for k in range(6):
        lower, upper = primary[BODY_ORDER[k]], primary[BODY_ORDER[k + 1]]
        joint = None
        for candidate_parent in groups[BODY_ORDER[k]]:
            try:
                joint = osim.joint_between(candidate_parent, upper)
                break
            except OsimError:
                continue
        if joint is None:
            raise OsimError(f"{source}: no joint from '{lower}' (or its group "
                            f"{groups[BODY_ORDER[k]]}) to '{upper}'")
        _, centre_p = to_sagittal(joint.parent.body, joint.parent.translation_m)
        _, centre_c = to_sagittal(joint.child.body, joint.child.translation_m)
        jp.append(centre_p)
        jc.append(centre_c)
    joint_in_parent = np.array(jp)
    joint_in_child = np.array(jc)

    notes: list[str] = list(osim.warnings)
    table = data["muscle_groups"]
    by_name = {m.name: m for m in osim.muscles}
    merged = []
    used: set[str] = set()
    for m in osim.muscles:
        if m.name in used:
            continue
        pair = None
        if m.name.endswith("_r") and m.name[:-2] + "_l" in by_name:
            pair = by_name[m.name[:-2] + "_l"]
        elif m.name.endswith("_l") and m.name[:-2] + "_r" in by_name:
            pair = by_name[m.name[:-2] + "_r"]
        sides = [m]
        if pair is not None and [body_of.get(p.body) for p in pair.points] == \
                [body_of.get(p.body) for p in m.points] and len(pair.wraps) == len(m.wraps):
            sides.append(pair)
        used.update(s.name for s in sides)
        base = m.name[:-2] if len(sides) == 2 else m.name
        pts = []
        for i in range(len(m.points)):
            projected = [to_sagittal(s.points[i].body, s.points[i].location_m) for s in sides]
            pts.append((projected[0][0], np.mean([q for _, q in projected], axis=0)))
        z = np.array([[lateral(p.body, p.location_m) for p in s.points] for s in sides])
        merged.append((base, sides, tuple(pts), np.mean(np.abs(np.diff(z, axis=1)), axis=0)))

    names, grp, elec, role, fmax, lopt, lts, penn, points, wraps, dz = ([] for _ in range(11))

    def project_wrap(wname: str, index: int, base: str, *, first_side: bool) -> None:
        wrap = osim.wrap_object(wname)
        axis = frames[wrap.body][1] @ _rot3(wrap.xyz_body_rotation) @ np.array([0.0, 0.0, 1.0])
        if wrap.kind == "cylinder" and abs(abs(axis[2]) - 1.0) < 1e-6 and wrap.radius:
            if first_side:  # the sides are mirror images: the merged fascicle wraps once
                body_index, centre = to_sagittal(wrap.body, wrap.translation)
                wraps.append((index, body_index, centre, float(wrap.radius)))
        else:
            notes.append(f"wrap '{wname}' ({wrap.kind}) of {base} cannot be projected on the "
                         "sagittal plane and is not used")

    for index, (base, sides, pts, seg_dz) in enumerate(merged):
        entry = _group_of(base, table, source=source)
        names.append(base)
        grp.append(entry["group"])
        elec.append(entry["electrode"])
        role.append(entry["role"])
        fmax.append(sum(s.max_isometric_force_n for s in sides))
        lopt.append(sides[0].optimal_fiber_length_m)
        lts.append(sides[0].tendon_slack_length_m)
        penn.append(sides[0].pennation_angle_rad)
        points.append(pts)
        dz.append(seg_dz)
        for side_index, side in enumerate(sides):
            for wname in side.wraps:
                project_wrap(wname, index, base, first_side=side_index == 0)
    muscles = MuscleTable(
        names=tuple(names), groups=tuple(grp), electrodes=tuple(elec), roles=tuple(role),
        max_isometric_force_n=np.array(fmax), optimal_fiber_length_m=np.array(lopt),
        tendon_slack_length_m=np.array(lts), pennation_angle_rad=np.array(penn),
        points=tuple(points), wraps=tuple(wraps), out_of_plane_m=tuple(dz),
    )
    arm = _arm_geometry(osim, frames, body_origin, source=source)
    masses = _file_masses(osim, frames, body_of, body_origin, data, source=source)
    return ReferenceAnatomy(
        source=source, body_names=BODY_ORDER, level_names=tuple(data["levels"]),
        body_origin_m=body_origin, joint_in_parent_m=joint_in_parent,
        joint_in_child_m=joint_in_child, muscles=muscles, arm=arm, notes=tuple(notes),
        masses=masses,
    )


def _inertia_about_z(body, rotation: np.ndarray) -> float:
    """Moment of inertia about the global z axis through the centre of mass (OpenSim order
    Ixx Iyy Izz Ixy Ixz Iyz, in the body frame)."""
    ixx, iyy, izz, ixy, ixz, iyz = body.inertia
    tensor = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    return float((rotation @ tensor @ rotation.T)[2, 2])


def _file_masses(osim: OsimModel, frames, body_of, body_origin, data: dict, *,
                 source: Path) -> FileMasses:
    """Masses of the file's bodies lumped into the sagittal bodies L5 ... torso; the arm bodies
    (``arm_mass_bodies`` in trunk_model.yaml) are kept apart (the task posture places them)."""
    arm_bodies = data["arm_mass_bodies"]
    arm_members = {b for members in arm_bodies.values() for b in members}
    names, bodies, kg, local, inertia = [], [], [], [], []
    for name, body in osim.bodies.items():
        index = body_of.get(name)
        if index is None or index == 0 or name in arm_members or body.mass_kg <= 0.0:
            continue
        p, r = frames[name]
        glob = p + r @ body.mass_center_m
        names.append(name)
        bodies.append(index)
        kg.append(body.mass_kg)
        local.append(glob[:2] - body_origin[index])
        inertia.append(_inertia_about_z(body, r))
    arm = {}
    for segment, members in arm_bodies.items():
        missing = [b for b in members if b not in osim.bodies or b not in frames]
        if missing:
            raise OsimError(f"{source}: arm body(ies) {', '.join(missing)} (arm segment "
                            f"{segment}, arm_mass_bodies in trunk_model.yaml) missing")
        arm[segment] = (sum(osim.bodies[b].mass_kg for b in members),
                        sum(_inertia_about_z(osim.bodies[b], frames[b][1]) for b in members))
    if not kg:
        raise OsimError(f"{source}: no body of L5 ... torso carries mass")
    return FileMasses(names=tuple(names), body=np.array(bodies), mass_kg=np.array(kg),
                      local_m=np.array(local), inertia_kg_m2=np.array(inertia), arm=arm)


def _arm_geometry(osim: OsimModel, frames, body_origin, *, source: Path) -> ArmGeometry:
    try:
        for parent, child in (("torso", "humerus_r"), ("humerus_r", "ulna_r"),
                              ("ulna_r", "radius_r"), ("radius_r", "hand_r")):
            osim.joint_between(parent, child)
    except OsimError as exc:
        raise OsimError(f"{exc}; the arm chain torso -> humerus_r -> ulna_r -> radius_r -> hand_r "
                        "gives the shoulder position and the arm lengths") from None
    shoulder_glob = frames["humerus_r"][0]
    elbow_glob = frames["ulna_r"][0]
    wrist_glob = frames["hand_r"][0]
    hand = osim.bodies["hand_r"]
    grip_glob = wrist_glob + frames["hand_r"][1] @ hand.mass_center_m
    humerus = osim.bodies["humerus_r"]
    ulna = osim.bodies["ulna_r"]
    upper = float(np.linalg.norm((elbow_glob - shoulder_glob)[:2]))
    e2w = float(np.linalg.norm((wrist_glob - elbow_glob)[:2]))
    e2g = float(np.linalg.norm((grip_glob - elbow_glob)[:2]))
    return ArmGeometry(
        shoulder_in_torso_m=shoulder_glob[:2] - body_origin[-1],
        upper_arm_length_m=upper,
        forearm_to_grip_m=e2g,
        upper_arm_com_fraction=float(np.linalg.norm(humerus.mass_center_m[:2])) / upper,
        forearm_com_fraction=float(np.linalg.norm(ulna.mass_center_m[:2])) / e2w,
        elbow_to_wrist_m=e2w,
    )
