"""The buttocks contact law under the pelvis (seed 000 Table 2; docs/wbv.md section 1).

:class:`ButtocksLaw`: the compression-only piecewise-linear spring (data:
``pipeline/data/seated_model.yaml`` ``buttocks``), its corners rounded (:func:`_smooth_ramp`,
:func:`_ramp1`), with the damping it has while in contact. The seated model
(``SeatedModel.buttocks_force``, pipeline/wbv/seated.py) switches that damping on with the
contact and rounds the total force's clamp at zero over ``_CONTACT_FORCE_ROUNDING_N``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.wbv.errors import SeatedError

__all__ = ["ButtocksLaw"]

_CONTACT_FORCE_ROUNDING_N = 1.0  # numerical: rounding of the buttocks force's clamp at zero


def _smooth_ramp(x: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray]:
    """``max(x, 0)`` with its corner rounded by a quadratic on ``|x| < eps``; value, slope."""
    inside = np.abs(x) < eps
    value = np.where(x >= eps, x, np.where(inside, (x + eps) ** 2 / (4.0 * eps), 0.0))
    slope = np.where(x >= eps, 1.0, np.where(inside, (x + eps) / (2.0 * eps), 0.0))
    return value, slope


def _ramp1(x: float, eps: float) -> tuple[float, float]:
    """Scalar :func:`_smooth_ramp` (value, slope)."""
    if x >= eps:
        return x, 1.0
    if x <= -eps:
        return 0.0, 0.0
    return (x + eps) ** 2 / (4.0 * eps), (x + eps) / (2.0 * eps)


@dataclass(frozen=True)
class ButtocksLaw:
    """Compression-only piecewise-linear spring (seed 000 Table 2) times ``scale``.

    ``force(w)`` for the deflection ``w`` (m, compression positive) returns the force on the
    pelvis (N, upward, >= 0) and its tangent (N/m).
    """

    corners_m: np.ndarray  # (c,) deflections where the slope changes
    slope_jumps_n_per_m: np.ndarray  # (c,) change of slope at each corner
    scale: float
    corner_m: float
    damping_n_s_per_m: float

    @classmethod
    def from_table(cls, table: dict, *, scale: float = 1.0) -> ButtocksLaw:
        d = np.asarray(table["deflection_m"], dtype=float)
        f = np.asarray(table["force_n"], dtype=float)
        if d[0] != 0.0 or f[0] != 0.0 or np.any(np.diff(d) <= 0.0):
            raise SeatedError("buttocks: the table must start at (0 m, 0 N) and increase")
        slopes = np.diff(f) / np.diff(d)
        jumps = np.diff(np.concatenate([[0.0], slopes]))
        return cls(corners_m=d[:-1], slope_jumps_n_per_m=jumps, scale=float(scale),
                   corner_m=float(table["corner_m"]),
                   damping_n_s_per_m=float(table["damping_n_s_per_m"]))

    def force(self, w: float) -> tuple[float, float]:
        if isinstance(w, float):  # the per-step path: a loop over the few corners
            return self._force1(w)
        value, slope = _smooth_ramp(w - self.corners_m, self.corner_m)
        return (self.scale * float(self.slope_jumps_n_per_m @ value),
                self.scale * float(self.slope_jumps_n_per_m @ slope))

    def _force1(self, w: float) -> tuple[float, float]:
        """:func:`_smooth_ramp` per corner in Python floats (the same numbers), then the
        same dot products as the array path."""
        corners = self.__dict__.get("_corners")
        if corners is None:
            corners = tuple(self.corners_m.tolist())
            object.__setattr__(self, "_corners", corners)
        eps = self.corner_m
        value, slope = [], []
        for corner in corners:
            x = w - corner
            if x >= eps:
                value.append(x)
                slope.append(1.0)
            elif abs(x) < eps:
                value.append((x + eps) * (x + eps) / (4.0 * eps))
                slope.append((x + eps) / (2.0 * eps))
            else:
                value.append(0.0)
                slope.append(0.0)
        jumps = self.slope_jumps_n_per_m
        return (self.scale * float(jumps @ np.array(value)),
                self.scale * float(jumps @ np.array(slope)))

    def deflection_at(self, force_n: float) -> float:
        """Deflection carrying ``force_n`` (> 0), by bisection on the monotone law."""
        if not force_n > 0.0:
            raise SeatedError(f"buttocks: the seated weight must be positive, got {force_n}")
        lo, hi = 0.0, 1.0
        for _ in range(200):
            mid = 0.5 * (lo + hi)
            if self.force(mid)[0] < force_n:
                lo = mid
            else:
                hi = mid
            if hi - lo < 1e-13:
                break
        return 0.5 * (lo + hi)
