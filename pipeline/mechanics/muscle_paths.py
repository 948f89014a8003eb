"""Sagittal muscle paths: lengths, lines of action, and their action on the levels.

A path is a chain of points fixed on bodies. A segment from point a (body i) to point b
(body j) pulls a towards b and b towards a with the muscle tension. A circle wrap on a body
(the projection of a z-axis wrap cylinder) replaces a segment that would cut the circle by the
shortest tangent-arc-tangent path; the two tangent points are treated as via points on the wrap's
body joined by their chord, which gives exactly the force and moment of the frictionless contact
(the contact pressure acts through the centre; see docs/model.md). Its length includes the arc.

The action on level k is the force and moment (about that level's beam point) of the muscle on
the group of bodies above the level, per newton of tension: only segments that straddle the cut
contribute, whatever the number of via points.

Out of plane: each segment keeps the medio-lateral extent ``dz`` it has in the 3-D model (a
sagittal rotation does not change it). Its line of action has the in-plane fraction
``f = s / sqrt(s^2 + dz^2)`` (``s`` its sagittal length), so a tension T pulls in the plane with
``f T``; the rest, ``T sqrt(1 - f^2)``, is medio-lateral and cancels between the left and right
fascicles that the sagittal fascicle stands for. The muscle length is the 3-D length. A wrap
over a z-axis cylinder is a helix of constant slope, so its three pieces share one fraction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.mechanics.kinematics import Pose
from pipeline.mechanics.kinematics import cross2 as _cross

__all__ = ["PathLayout", "PathGeometry", "path_geometry", "level_actions"]


@dataclass(frozen=True)
class PathLayout:
    """Segment arrays of every muscle path, built once per model."""

    n_muscles: int
    a_body: np.ndarray
    a_local: np.ndarray
    b_body: np.ndarray
    b_local: np.ndarray
    muscle: np.ndarray  # muscle index of each straight segment
    wrapped: tuple[tuple[int, int, np.ndarray, int, np.ndarray, int, np.ndarray, float], ...]
    # (muscle, a_body, a_local, b_body, b_local, wrap_body, centre_local, radius)
    dz_m: np.ndarray | None = None  # (S,) medio-lateral extent of each straight segment
    wrapped_dz_m: np.ndarray | None = None  # (w,) of each wrapped segment

    def __post_init__(self) -> None:
        w = self.wrapped
        object.__setattr__(self, "_wrap_bodies", np.array(
            [[ba, bb, wb] for _, ba, _, bb, _, wb, _, _ in w], dtype=int).reshape(-1, 3))
        object.__setattr__(self, "_wrap_locals", np.array(
            [[pa, pb, c] for _, _, pa, _, pb, _, c, _ in w]).reshape(-1, 3, 2))

    @classmethod
    def from_muscles(cls, muscles) -> PathLayout:
        wraps_by_muscle: dict[int, list] = {}
        for m, body, centre, radius in muscles.wraps:
            wraps_by_muscle.setdefault(m, []).append((body, centre, radius))
        a_b, a_l, b_b, b_l, mus, wrapped, dz, wrapped_dz = [], [], [], [], [], [], [], []
        out_of_plane = muscles.out_of_plane_m or tuple(np.zeros(len(p) - 1)
                                                       for p in muscles.points)
        for i, pts in enumerate(muscles.points):
            for k, ((ba, pa), (bb, pb)) in enumerate(zip(pts[:-1], pts[1:], strict=True)):
                if i in wraps_by_muscle:
                    body, centre, radius = wraps_by_muscle[i][0]
                    wrapped.append((i, ba, pa, bb, pb, body, centre, radius))
                    wrapped_dz.append(out_of_plane[i][k])
                    continue
                a_b.append(ba)
                a_l.append(pa)
                b_b.append(bb)
                b_l.append(pb)
                mus.append(i)
                dz.append(out_of_plane[i][k])
        return cls(n_muscles=len(muscles.points), a_body=np.array(a_b, dtype=int),
                   a_local=np.array(a_l), b_body=np.array(b_b, dtype=int), b_local=np.array(b_l),
                   muscle=np.array(mus, dtype=int), wrapped=tuple(wrapped),
                   dz_m=np.array(dz, dtype=float), wrapped_dz_m=np.array(wrapped_dz, dtype=float))


@dataclass(frozen=True)
class PathGeometry:
    length_m: np.ndarray  # (n,) 3-D path length
    a_m: np.ndarray  # (S, 2) segment start, global
    b_m: np.ndarray  # (S, 2) segment end, global
    a_body: np.ndarray
    b_body: np.ndarray
    unit: np.ndarray  # (S, 2) from a to b, in the plane
    muscle: np.ndarray  # (S,)
    wrap_engaged: np.ndarray  # (n,) bool
    dz_m: np.ndarray  # (S,) medio-lateral extent of each segment
    plane_fraction: np.ndarray  # (S,) in-plane share of the segment's line of action


def _circle_wrap(p, q, c, r):
    """Tangent points and arc length of the shortest wrap of segment p-q over circle (c, r),
    or None when the straight segment does not cut the circle (or an end lies inside it)."""
    d = q - p
    t = np.clip(np.dot(c - p, d) / np.dot(d, d), 0.0, 1.0)
    dist = np.linalg.norm(p + t * d - c)
    dp, dq = np.linalg.norm(p - c), np.linalg.norm(q - c)
    if dist >= r or dp <= r or dq <= r:
        return None
    side = np.sign(_cross(d, c - p))  # < 0: centre on the right of p->q, path goes over the left
    beta_p = np.arctan2(*(p - c)[::-1])
    beta_q = np.arctan2(*(q - c)[::-1])
    alpha_p = np.arccos(r / dp)
    alpha_q = np.arccos(r / dq)
    if side < 0:
        th1, th2 = beta_p - alpha_p, beta_q + alpha_q
        arc = (th1 - th2) % (2 * np.pi)
    else:
        th1, th2 = beta_p + alpha_p, beta_q - alpha_q
        arc = (th2 - th1) % (2 * np.pi)
    t1 = c + r * np.array([np.cos(th1), np.sin(th1)])
    t2 = c + r * np.array([np.cos(th2), np.sin(th2)])
    return t1, t2, r * arc


def path_geometry(layout: PathLayout, pose: Pose) -> PathGeometry:
    a = pose.point(layout.a_body, layout.a_local)
    b = pose.point(layout.b_body, layout.b_local)
    a_body, b_body, muscle = layout.a_body, layout.b_body, layout.muscle
    n_seg = layout.a_body.size
    dz = layout.dz_m if layout.dz_m is not None else np.zeros(n_seg)
    extra_len = np.zeros(layout.n_muscles)
    engaged = np.zeros(layout.n_muscles, dtype=bool)
    if layout.wrapped:
        wdz = layout.wrapped_dz_m if layout.wrapped_dz_m is not None else \
            np.zeros(len(layout.wrapped))
        ea, eb, eab, ebb, em, edz = [a], [b], [a_body], [b_body], [muscle], [dz]
        ends = pose.point(layout._wrap_bodies, layout._wrap_locals)  # (w, 3, 2): p, q, centre
        for w, ((i, ba, _, bb, _, wb, _, radius), (p, q, c)) in enumerate(
                zip(layout.wrapped, ends, strict=True)):
            wrap = _circle_wrap(p, q, c, radius)
            if wrap is None:
                starts, stops, sb, eb_ = [p], [q], [ba], [bb]
                pieces = np.array([np.linalg.norm(q - p)])
                arc_len = pieces
            else:
                t1, t2, arc = wrap
                engaged[i] = True
                starts, stops, sb, eb_ = [p, t1, t2], [t1, t2, q], [ba, wb, wb], [wb, wb, bb]
                pieces = np.array([np.linalg.norm(t1 - p), np.linalg.norm(t2 - t1),
                                   np.linalg.norm(q - t2)])
                arc_len = np.array([pieces[0], arc, pieces[2]])
            # one slope dz/ds along the helix: each piece takes dz in proportion to its
            # sagittal length (the chord stands for the arc, at the arc's slope)
            slope = wdz[w] / arc_len.sum()
            extra_len[i] += float(np.hypot(arc_len.sum(), wdz[w]) - np.hypot(pieces, slope
                                                                              * pieces).sum())
            ea.append(np.array(starts))
            eb.append(np.array(stops))
            eab.append(np.array(sb, dtype=int))
            ebb.append(np.array(eb_, dtype=int))
            em.append(np.full(len(starts), i, dtype=int))
            edz.append(slope * pieces)
        a, b = np.concatenate(ea), np.concatenate(eb)
        a_body, b_body, muscle = np.concatenate(eab), np.concatenate(ebb), np.concatenate(em)
        dz = np.concatenate(edz)
    vec = b - a
    seg_len = np.hypot(vec[:, 0], vec[:, 1])
    seg_len3 = np.hypot(seg_len, dz)
    length = np.bincount(muscle, weights=seg_len3, minlength=layout.n_muscles) + extra_len
    return PathGeometry(length_m=length, a_m=a, b_m=b, a_body=a_body, b_body=b_body,
                        unit=vec / seg_len[:, None], muscle=muscle, wrap_engaged=engaged,
                        dz_m=dz, plane_fraction=seg_len / seg_len3)


def level_actions(geom: PathGeometry, ref_points_m: np.ndarray, n_muscles: int
                  ) -> tuple[np.ndarray, np.ndarray]:
    """Moment (6, n) about each level's reference point and force (6, n, 2) of each muscle on the
    bodies above that level, per newton of tension (the in-plane part: each segment's unit
    vector times its in-plane fraction). Level k separates body k from body k+1."""
    levels = np.arange(ref_points_m.shape[0])[:, None]
    above_a = (geom.a_body[None, :] > levels).astype(float)
    above_b = (geom.b_body[None, :] > levels).astype(float)
    u = geom.unit * geom.plane_fraction[:, None]
    cross_ku = ref_points_m[:, None, 0] * u[None, :, 1] - ref_points_m[:, None, 1] * u[None, :, 0]
    m_seg = above_a * (_cross(geom.a_m, u)[None] - cross_ku) \
        - above_b * (_cross(geom.b_m, u)[None] - cross_ku)
    net = above_a - above_b
    f_seg = net[:, :, None] * u[None]
    n_levels = ref_points_m.shape[0]
    # Sum segments into muscles: offset each level's muscle indices so one bincount does all.
    idx = (geom.muscle[None, :] + n_muscles * np.arange(n_levels)[:, None]).ravel()
    size = n_levels * n_muscles
    moment = np.bincount(idx, weights=m_seg.ravel(), minlength=size).reshape(n_levels, n_muscles)
    force = np.stack([np.bincount(idx, weights=f_seg[..., d].ravel(), minlength=size)
                      for d in (0, 1)], -1).reshape(n_levels, n_muscles, 2)
    return moment, force
