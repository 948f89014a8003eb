"""The seated model's dynamic muscle recruitment at its fixed posture (docs/wbv.md section 1).

Minimum cubed stress with priced residual moments, ``A F + r = b``, for the seated posture's
fixed lever arms ``A``: :class:`CubedStressDual` (Newton steps on the concave dual, warm-started;
the general :func:`pipeline.mechanics.recruitment.min_cubed_stress` as its fallback) and its
solution :class:`Recruitment`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from pipeline.mechanics.recruitment import min_cubed_stress
from pipeline.wbv.hht import _lin_solve

__all__ = ["Recruitment", "CubedStressDual"]

_RESIDUAL_BOUND_NM = 1.0e6  # the residual moment is unbounded in practice
_amax = np.maximum.reduce  # ndarray.max without its Python wrapper


@dataclass
class Recruitment:
    """One dynamic recruitment: muscle forces, residual (kinematic) moments, dual state."""

    force_n: np.ndarray
    residual_moment_nm: np.ndarray
    multipliers: np.ndarray | None
    status: str


class CubedStressDual:
    """``min sum (F_i / PCSA_i)^3 [MPa^3] + price sum r_k^2``  s.t.  ``A F + r = b``,
    ``0 <= F <= Fmax`` for a fixed ``A`` (the seated posture's lever arms).

    The same problem as :func:`pipeline.mechanics.recruitment.min_cubed_stress` with
    ``extra = I`` (the residual moments ``r``), solved by Newton steps on its concave
    dual from the previous step's multipliers (the per-variable minimisers are closed-form:
    ``s_i = min(sqrt(max(c_i, 0) / 3), s_max_i)``, ``r = lambda / (2 price)``), with step
    halving when the constraint residual does not fall. It exists for speed (a few 6 x 6
    solves per time step instead of the general routine's damped iteration); a problem it does
    not solve within ``max_iter`` steps goes to ``min_cubed_stress``, and the tests check that
    both give the same forces.
    """

    def __init__(self, moment_arm_m: np.ndarray, *, pcsa_m2: np.ndarray, fmax_n: np.ndarray,
                 residual_price: float, tol_nm: float = 1e-7, max_iter: int = 40) -> None:
        self.a = np.asarray(moment_arm_m, dtype=float)
        self.u = np.asarray(pcsa_m2, dtype=float) * 1e6  # N per MPa
        self.s_max = np.asarray(fmax_n, dtype=float) / self.u
        self.g = self.a * self.u[None, :]
        self.gt = np.ascontiguousarray(self.g.T)
        self.price = float(residual_price)
        self.fmax = np.asarray(fmax_n, dtype=float)
        self.tol, self.max_iter = float(tol_nm), int(max_iter)
        self.fallbacks = 0
        self.n_levels = self.a.shape[0]
        self._ridge = np.eye(self.n_levels) / (2.0 * self.price)

    def _primal(self, lam):
        c = self.gt @ lam
        s = np.minimum(np.sqrt(np.maximum(c, 0.0) / 3.0), self.s_max)
        return s, lam / (2.0 * self.price)

    def solve(self, b: np.ndarray, *, multipliers=None) -> Recruitment:
        """Forces and residual moments for ``A F + r = b`` (warm start: ``multipliers``)."""
        return self._solve(b, multipliers)

    def jacobian(self, rec: Recruitment) -> np.ndarray:
        """``dF/db`` (muscles, 6) of the optimum ``rec`` of ``A F + r = b``, its active set
        held: with ``s = F / PCSA`` and the multipliers ``lambda`` solving
        ``G s(G^T lambda) + lambda / (2 price) = b`` (``G = A PCSA``), ``ds/dc = 1 / (6 s)``
        for the muscles strictly between their bounds and 0 otherwise, so
        ``dF/db = PCSA ds/dc G^T H^-1`` with ``H = G diag(ds/dc) G^T + I / (2 price)`` (the
        dual Newton matrix at the optimum; ``dr/db = H^-1 / (2 price)``)."""
        s = np.asarray(rec.force_n, dtype=float) / self.u
        interior = (s > 0.0) & (s < self.s_max)
        dsdc = np.where(interior, 1.0 / (6.0 * np.maximum(s, 1e-300)), 0.0)
        hess = (self.g * dsdc) @ self.gt + self._ridge
        return (self.u * dsdc)[:, None] * (self.gt @ np.linalg.inv(hess))

    def _solve(self, b: np.ndarray, multipliers) -> Recruitment:
        b = np.asarray(b, dtype=float)
        tol = self.tol * max(1.0, float(_amax(np.abs(b))))
        lam = None if multipliers is None else np.array(multipliers, dtype=float)
        nl = self.n_levels
        if lam is not None and lam.shape == (nl,):
            inv_2h = 1.0 / (2.0 * self.price)
            g, gt, s_max, price = self.g, self.gt, self.s_max, self.price
            ridge = self._ridge  # inv_2h on the diagonal (adding zeros elsewhere is exact)

            def primal(lam_):
                c = gt @ lam_
                s_ = np.minimum(np.sqrt(np.maximum(c, 0.0) / 3.0), s_max)
                r_ = lam_ * inv_2h
                resid_ = b - g @ s_ - r_
                return c, s_, r_, resid_, float(_amax(np.abs(resid_)))

            def dual_value(lam_, c, s_, r_):
                return float(np.sum(s_**3 - c * s_) - price * (r_ @ r_) + lam_ @ b)

            c, s, r, resid, norm = primal(lam)
            value = None  # the dual value at lam, computed when a line search needs it
            for _ in range(self.max_iter):
                if norm <= tol:
                    return Recruitment(force_n=s * self.u, residual_moment_nm=r,
                                       multipliers=lam, status="solved")
                interior = (s > 0.0) & (s < s_max)
                dsdc = np.where(interior, 1.0 / (6.0 * np.maximum(s, 1e-6)), 0.0)
                hess = (g * dsdc) @ gt + ridge
                step = _lin_solve(hess, resid)
                slope = float(resid @ step)  # > 0: ascent direction of the concave dual
                t = 1.0
                value_t = None
                for _ in range(30):  # a falling residual, or Armijo on the dual value
                    lam_t = lam + t * step
                    trial = primal(lam_t)
                    if trial[4] < 0.5 * norm:
                        value_t = None
                        break
                    if value is None:
                        value = dual_value(lam, c, s, r)
                    value_t = dual_value(lam_t, *trial[:3])
                    if value_t >= value + 1e-4 * t * slope:
                        break
                    t *= 0.5
                else:  # no acceptable step: t was halved once more than the last trial
                    lam_t = lam + t * step
                lam = lam_t
                c, s, r, resid, norm = trial
                value = value_t  # None: not needed yet
            if norm <= tol:
                return Recruitment(force_n=s * self.u, residual_moment_nm=r, multipliers=lam,
                                   status="solved")
        self.fallbacks += 1
        big = np.full(6, _RESIDUAL_BOUND_NM)
        res = min_cubed_stress(self.a, b, pcsa_m2=self.u * 1e-6, fmax_n=self.fmax,
                               extra=np.eye(6), extra_weight=np.full(6, self.price),
                               extra_target=np.zeros(6), extra_lo=-big, extra_hi=big,
                               lam0=lam)
        n = self.a.shape[1]
        return Recruitment(force_n=res.x[:n], residual_moment_nm=res.x[n:],
                           multipliers=res.info.get("multipliers"), status=res.status)
