"""Implicit HHT-alpha integration of ``M(x) x'' + f_int(x, x') = f_ext(t)``, Newton at each step.

Scheme (Hilber, Hughes & Taylor 1977, Earthquake Eng. Struct. Dyn. 5, 283-292), ``alpha`` in
``[-1/3, 0]``, ``gamma = (1 - 2 alpha) / 2``, ``beta = (1 - alpha)^2 / 4``. With ``a`` the
algorithmic acceleration and ``A`` the acceleration in balance with the forces::

    x_{n+1} = x_n + dt v_n + dt^2 [(1/2 - beta) a_n + beta a_{n+1}]
    v_{n+1} = v_n + dt [(1 - gamma) a_n + gamma a_{n+1}]
    a_{n+1} = (1 + alpha) A_{n+1} - alpha A_n
    M(x_{n+1}) A_{n+1} + f_int(x_{n+1}, v_{n+1}) = f_ext(t_{n+1})

For a constant ``M`` this is exactly the HHT alpha-weighted balance of forces between ``t_n`` and
``t_{n+1}``, ``M a_{n+1} + (1 + alpha) [f_int - f_ext]_{n+1} - alpha [f_int - f_ext]_n = 0``
(with ``f_ext`` weighted like ``f_int``; the original paper evaluates it at
``t_n + (1 + alpha) dt``, also second order). Filtering the acceleration instead of the forces
(Arnold & Bruls 2007, Multibody Syst. Dyn. 18, 185-202, generalized-alpha with
``alpha_m = 0``, ``alpha_f = -alpha``) keeps second order when ``M`` depends on ``x``, where
``M(x_{n+1}) a_{n+1}`` with weighted forces drops to first order (measured in the tests), and
makes the reported ``A_n`` a second-order acceleration at ``t_n``.

``alpha = 0`` is the trapezoidal rule (average-acceleration Newmark): no algorithmic dissipation,
energy of a linear undamped system conserved. ``alpha < 0`` keeps second order and unconditional
stability for linear systems and damps the highest frequencies, spectral radius
``(1 + alpha) / (1 - alpha)`` as ``omega dt -> inf``. Each step solves for ``A_{n+1}`` by Newton
with the Jacobian ``M + (1 + alpha) [beta dt^2 (K + d(M A)/dx) + gamma dt C]``, ``K = df_int/dx``,
``C = df_int/dv``; the ``d(M A)/dx`` term only when the system supplies it (without it the
iterations converge linearly).

Convergence: the residual's largest component is below ``newton_atol + newton_tol * scale``,
``scale`` the largest component of ``M A``, ``f_int`` and ``f_ext``, or a Newton increment of
``A`` is below ``newton_tol`` times ``|A|`` (the round-off floor of stiff systems, where
``f_int`` is a small difference of large terms). A step that does not converge in
``max_newton`` solves, a singular Newton matrix or a non-finite residual raises
:class:`NewtonConvergenceError`; nothing is returned past a failed step.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
import scipy.linalg

from pipeline.errors import TrunkstabError

__all__ = ["System", "HHTResult", "NewtonConvergenceError", "hht_parameters", "linear_system",
           "integrate", "HHTStepper"]

ALPHA_MIN = -1.0 / 3.0


class NewtonConvergenceError(TrunkstabError, RuntimeError):
    """Newton iterations of one HHT step failed; names the step and its end time."""

    def __init__(self, *, step: int, time_s: float, reason: str, iterations: int,
                 residual: float, tolerance: float):
        self.step, self.time_s, self.iterations = step, time_s, iterations
        self.residual, self.tolerance = residual, tolerance
        super().__init__(
            f"HHT Newton failed at step {step} (t = {time_s:.6g} s): {reason}; residual "
            f"{residual:.3e} vs tolerance {tolerance:.3e} after {iterations} iteration(s)")


@dataclass(frozen=True)
class System:
    """A mechanical system ``M(x) x'' + f_int(x, x') = f_ext(t)``.

    Attributes
    ----------
    mass : callable ``x -> (n, n)``.
    internal_force : callable ``(x, v) -> (n,)``; may read a state the caller updates between
        steps (e.g. muscle forces re-solved in ``on_step``).
    tangent : callable ``(x, v) -> (K, C)``, the Jacobians ``df_int/dx`` and ``df_int/dv``.
    external_force : callable ``t_s -> (n,)``.
    linear : ``M``, ``K`` and ``C`` are constant (``f_int`` affine): the Newton matrix is
        factorised once.
    constant_mass : ``M`` is constant (evaluated once); implied by ``linear``.
    inertia_tangent : optional callable ``(x, a) -> (n, n)``, ``d(M(x) a)/dx`` at fixed ``a``.
    """

    mass: Callable[[np.ndarray], np.ndarray]
    internal_force: Callable[[np.ndarray, np.ndarray], np.ndarray]
    tangent: Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]
    external_force: Callable[[float], np.ndarray]
    linear: bool = False
    constant_mass: bool = False
    inertia_tangent: Callable[[np.ndarray, np.ndarray], np.ndarray] | None = None


@dataclass(frozen=True)
class HHTResult:
    """Trajectory at the ``n_steps + 1`` instants ``time_s``: ``x``, ``v``, ``a`` (n_steps + 1, n).

    ``x``: the generalised coordinates (one per dof), ``v`` their velocities; ``a`` is the
    acceleration in balance with the forces (``A`` in the module docstring), ``a_alg`` the
    algorithmic one (``a_alg[-1]`` continues a run as ``a_alg0``).
    ``newton_iterations[k]`` counts the linear solves from ``t_k`` to ``t_{k+1}`` (step ``k + 1``
    in error messages); ``residual_history[k]`` (when recorded) the residual norm before each
    solve, in the force units of the system, ending with the converged one unless the step
    ended on the increment test.
    """

    time_s: np.ndarray
    x: np.ndarray
    v: np.ndarray
    a: np.ndarray
    a_alg: np.ndarray
    newton_iterations: np.ndarray
    residual_history: tuple[np.ndarray, ...] | None = None


def hht_parameters(alpha: float) -> tuple[float, float]:
    """Newmark ``(gamma, beta)`` of HHT-alpha for ``alpha`` in ``[-1/3, 0]``."""
    alpha = float(alpha)
    if not ALPHA_MIN - 1e-12 <= alpha <= 0.0:
        raise ValueError(f"alpha must be in [-1/3, 0], got {alpha}")
    return (1.0 - 2.0 * alpha) / 2.0, (1.0 - alpha) ** 2 / 4.0


def linear_system(*, mass: np.ndarray, stiffness: np.ndarray, damping: np.ndarray,
                  external_force: Callable[[float], np.ndarray]) -> System:
    """The linear system ``M x'' + C x' + K x = f_ext(t)`` (constant matrices)."""
    m, k, c = (np.atleast_2d(np.asarray(x, dtype=float)) for x in (mass, stiffness, damping))
    return System(mass=lambda x: m, internal_force=lambda x, v: k @ x + c @ v,
                  tangent=lambda x, v: (k, c), external_force=external_force,
                  linear=True, constant_mass=True)


def _vector(name: str, x, n: int) -> np.ndarray:
    out = np.asarray(x, dtype=float).reshape(-1)
    if out.shape != (n,):
        raise ValueError(f"{name} must have shape ({n},), got {np.shape(x)}")
    return out


def _matrix(name: str, x, n: int) -> np.ndarray:
    out = np.asarray(x, dtype=float)
    if out.shape != (n, n):
        raise ValueError(f"{name} must have shape ({n}, {n}), got {out.shape}")
    return out


_amax = np.maximum.reduce  # ndarray.max without its Python wrapper


def _norm(x: np.ndarray) -> float:
    return float(_amax(np.abs(x))) if x.size else 0.0


try:  # np.linalg.solve's own kernel and error handling, without its argument checks
    from numpy.linalg import _umath_linalg
    from numpy.linalg._linalg import _raise_linalgerror_singular
    _solve1 = _umath_linalg.solve1
except (ImportError, AttributeError):  # pragma: no cover - another numpy layout
    _solve1 = None


def _lin_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``np.linalg.solve(a, b)`` (the same numbers and ``LinAlgError``) for a float64 square
    ``a`` and vector ``b``, minus the wrapper's per-call overhead."""
    if _solve1 is None or a.dtype != np.float64 or b.dtype != np.float64 or b.ndim != 1 \
            or a.ndim != 2:
        return np.linalg.solve(a, b)
    with np.errstate(call=_raise_linalgerror_singular, invalid="call", over="ignore",
                     divide="ignore", under="ignore"):
        return _solve1(a, b, signature="dd->d")


class _Stepper:
    """The constants and cached matrices of one integration."""

    def __init__(self, *, system: System, n: int, dt_s: float, alpha: float,
                 newton_tol: float, newton_atol: float, max_newton: int):
        self.sys, self.n, self.dt, self.alpha = system, n, dt_s, alpha
        self.gamma, self.beta = hht_parameters(alpha)
        self.tol, self.atol, self.max_newton = newton_tol, newton_atol, max_newton
        self.w = 1.0 + alpha
        self.k_dt2 = self.beta * dt_s**2  # the scalars of the Newton matrix
        self.c_dt = self.gamma * dt_s
        self.dx, self.dv = self.w * self.beta * dt_s**2, self.w * self.gamma * dt_s
        # the predictors' scalars, grouped as in ``step``'s formulas
        self.dt2 = dt_s**2
        self.x_a0, self.x_acc0 = 0.5 - self.beta, self.beta * alpha
        self.v_a0, self.v_acc0 = 1.0 - self.gamma, self.gamma * alpha
        self.m_const: np.ndarray | None = None
        self.lu = None

    def mass(self, x: np.ndarray) -> np.ndarray:
        if self.m_const is not None:
            return self.m_const
        m = _matrix("mass(x)", self.sys.mass(x), self.n)
        if self.sys.constant_mass or self.sys.linear:
            self.m_const = m
        return m

    def jacobian(self, x: np.ndarray, v: np.ndarray, acc: np.ndarray,
                 m: np.ndarray) -> np.ndarray:
        """d(residual)/d(equilibrium acceleration)."""
        k, c = self.sys.tangent(x, v)
        k, c = _matrix("tangent K", k, self.n), _matrix("tangent C", c, self.n)
        if self.sys.inertia_tangent is not None and not (self.sys.constant_mass
                                                         or self.sys.linear):
            k = k + _matrix("inertia_tangent", self.sys.inertia_tangent(x, acc), self.n)
        return m + self.w * (self.k_dt2 * k + self.c_dt * c)

    def correction(self, x, v, acc, m, r, fail) -> np.ndarray:
        """Newton increment of the equilibrium acceleration; ``fail(reason)`` raises."""
        if self.sys.linear:
            if self.lu is None:
                with warnings.catch_warnings():
                    warnings.simplefilter("error", scipy.linalg.LinAlgWarning)
                    try:
                        self.lu = scipy.linalg.lu_factor(self.jacobian(x, v, acc, m))
                    except (ValueError, scipy.linalg.LinAlgWarning):
                        fail("singular or ill-conditioned Newton matrix")
            return scipy.linalg.lu_solve(self.lu, r)
        try:
            return _lin_solve(self.jacobian(x, v, acc, m), r)
        except np.linalg.LinAlgError:
            fail("singular Newton matrix")
            raise  # unreachable: fail raises

    def step(self, *, step: int, t1: float, x0, v0, a0, acc0, fe1, acc_start=None):
        """Advance one step from ``(x0, v0)``, algorithmic ``a0`` and equilibrium ``acc0``;
        Newton starts from ``acc_start`` (default ``acc0``).

        Returns ``(x1, v1, a1, acc1, n_solves, residual norms)``.
        """
        dt, al, w = self.dt, self.alpha, self.w
        # a1 = w acc1 - alpha acc0: predictors collect everything but the acc1 terms
        x_pred = x0 + dt * v0 + self.dt2 * (self.x_a0 * a0 - self.x_acc0 * acc0)
        v_pred = v0 + dt * (self.v_a0 * a0 - self.v_acc0 * acc0)
        dx, dv = self.dx, self.dv
        acc1 = (acc0 if acc_start is None else acc_start).copy()
        history: list[float] = []
        internal_force, n = self.sys.internal_force, self.n
        fe_norm = _norm(fe1)
        for it in range(self.max_newton + 1):
            x1, v1 = x_pred + dx * acc1, v_pred + dv * acc1
            m = self.mass(x1)
            inertia = m @ acc1
            f1 = internal_force(x1, v1)
            if not (type(f1) is np.ndarray and f1.shape == (n,) and f1.dtype == np.float64):
                f1 = _vector("internal_force(x, v)", f1, n)
            r = inertia + f1 - fe1
            rn = _norm(r)
            tol = self.atol + self.tol * max(_norm(inertia), _norm(f1), fe_norm)
            history.append(rn)

            def fail(reason, it=it, rn=rn, tol=tol):
                raise NewtonConvergenceError(step=step, time_s=t1, reason=reason, iterations=it,
                                             residual=rn, tolerance=tol)

            if not (math.isfinite(rn) and math.isfinite(tol)):
                fail("non-finite residual")
            if rn <= tol:
                return x1, v1, w * acc1 - al * acc0, acc1, it, history
            if it == self.max_newton:
                fail(f"no convergence in max_newton = {self.max_newton} solves")
            delta = self.correction(x1, v1, acc1, m, r, fail)
            acc1 = acc1 - delta
            if _norm(delta) <= self.tol * _norm(acc1):  # at the round-off floor of r
                x1, v1 = x_pred + dx * acc1, v_pred + dv * acc1
                return x1, v1, w * acc1 - al * acc0, acc1, it + 1, history
        raise AssertionError("unreachable")


def _initial_acceleration(stepper: _Stepper, system: System, x, v, t_s: float, n: int):
    f = _vector("internal_force(x, v)", system.internal_force(x, v), n)
    fe = _vector("external_force(t)", system.external_force(t_s), n)
    try:
        return np.linalg.solve(stepper.mass(x), fe - f)
    except np.linalg.LinAlgError:
        raise ValueError("the mass matrix at x0 is singular") from None


def integrate(*, system: System, x0, v0, dt_s: float, n_steps: int, alpha: float = -0.05,
              t0_s: float = 0.0, a0=None, a_alg0=None, newton_tol: float = 1e-10,
              newton_atol: float = 0.0, max_newton: int = 20,
              on_step: Callable[[float, np.ndarray, np.ndarray, np.ndarray], None] | None = None,
              record_residuals: bool = False) -> HHTResult:
    """Integrate ``system`` from ``(x0, v0)`` over ``n_steps`` steps of ``dt_s`` (HHT-alpha).

    Parameters
    ----------
    system : the :class:`System`.
    x0, v0 : (n,) initial coordinates and velocities.
    dt_s, n_steps : step and number of steps; instants ``t0_s + k dt_s``.
    alpha : HHT parameter in ``[-1/3, 0]`` (module docstring).
    a0 : (n,) initial acceleration; default from the balance at ``t0_s``.
    a_alg0 : (n,) initial algorithmic acceleration (to continue a run: ``result.a_alg[-1]``);
        default ``a0``.
    newton_tol, newton_atol : relative and absolute residual tolerances (force units).
    max_newton : most linear solves per step.
    on_step : called as ``on_step(t_s, x, v, a)`` (copies) after each converged step; state it
        changes (read by ``internal_force``, e.g. re-solved muscle forces) acts from the next
        step on.
    record_residuals : keep every step's residual norms in the result.

    Returns
    -------
    HHTResult

    Raises
    ------
    NewtonConvergenceError
        When a step's Newton iterations fail (step number and time in the message).
    """
    x = np.asarray(x0, dtype=float).reshape(-1).copy()
    n = x.size
    v = _vector("v0", v0, n).copy()
    if not (np.isfinite(dt_s) and dt_s > 0.0):
        raise ValueError(f"dt_s must be positive and finite, got {dt_s}")
    if int(n_steps) != n_steps or n_steps < 1:
        raise ValueError(f"n_steps must be a positive integer, got {n_steps}")
    if not newton_tol > 0.0 or newton_atol < 0.0 or max_newton < 1:
        raise ValueError("need newton_tol > 0, newton_atol >= 0 and max_newton >= 1")
    n_steps = int(n_steps)
    stepper = _Stepper(system=system, n=n, dt_s=float(dt_s), alpha=alpha,
                       newton_tol=newton_tol, newton_atol=newton_atol, max_newton=max_newton)
    time_s = t0_s + dt_s * np.arange(n_steps + 1)
    if a0 is None:
        acc = _initial_acceleration(stepper, system, x, v, float(time_s[0]), n)
    else:
        acc = _vector("a0", a0, n).copy()
    a = acc.copy() if a_alg0 is None else _vector("a_alg0", a_alg0, n).copy()
    out = {key: np.empty((n_steps + 1, n)) for key in ("x", "v", "a", "a_alg")}
    out["x"][0], out["v"][0], out["a"][0], out["a_alg"][0] = x, v, acc, a
    iterations = np.empty(n_steps, dtype=int)
    histories = []
    for k in range(n_steps):
        t1 = float(time_s[k + 1])
        fe1 = _vector("external_force(t)", system.external_force(t1), n)
        x, v, a, acc, iterations[k], hist = stepper.step(step=k + 1, t1=t1, x0=x, v0=v, a0=a,
                                                         acc0=acc, fe1=fe1)
        out["x"][k + 1], out["v"][k + 1], out["a"][k + 1], out["a_alg"][k + 1] = x, v, acc, a
        if record_residuals:
            histories.append(np.asarray(hist))
        if on_step is not None:
            on_step(t1, x.copy(), v.copy(), acc.copy())
    return HHTResult(time_s=time_s, x=out["x"], v=out["v"], a=out["a"], a_alg=out["a_alg"],
                     newton_iterations=iterations,
                     residual_history=tuple(histories) if record_residuals else None)


class HHTStepper:
    """One HHT-alpha step at a time, the scheme and tolerances of :func:`integrate`.

    For callers that repeat or adjust steps between calls (e.g. loads re-solved after each
    pass, read by ``internal_force``): ``step`` from ``t_n`` to ``t1_s = t_n + dt_s`` gives the
    numbers of ``integrate(..., n_steps=1, t0_s=t_n, a0=acc0, a_alg0=a_alg0)`` without its
    per-call set-up (the constants and a constant mass matrix are kept across steps).
    """

    def __init__(self, *, system: System, n: int, dt_s: float, alpha: float = -0.05,
                 newton_tol: float = 1e-10, newton_atol: float = 0.0, max_newton: int = 20):
        if not (np.isfinite(dt_s) and dt_s > 0.0):
            raise ValueError(f"dt_s must be positive and finite, got {dt_s}")
        if not newton_tol > 0.0 or newton_atol < 0.0 or max_newton < 1:
            raise ValueError("need newton_tol > 0, newton_atol >= 0 and max_newton >= 1")
        self.system, self.n, self.dt_s = system, int(n), float(dt_s)
        self._stepper = _Stepper(system=system, n=self.n, dt_s=self.dt_s, alpha=alpha,
                                 newton_tol=newton_tol, newton_atol=newton_atol,
                                 max_newton=max_newton)

    def step(self, *, t1_s: float, x0: np.ndarray, v0: np.ndarray, a_alg0: np.ndarray,
             acc0: np.ndarray, fe1: np.ndarray | None = None, step: int = 1,
             acc_start: np.ndarray | None = None):
        """Advance ``(x0, v0)``, algorithmic ``a_alg0`` and equilibrium ``acc0`` (float (n,)
        arrays) to ``t1_s``; ``fe1`` is ``external_force(t1_s)`` when given; Newton starts from
        ``acc_start`` (default ``acc0``; the converged step does not depend on it beyond the
        tolerance). Returns ``(x1, v1, a_alg1, acc1, n_solves)``; raises
        :class:`NewtonConvergenceError` (with ``step`` as its step number)."""
        if fe1 is None:
            fe1 = self.system.external_force(t1_s)
        fe1 = _vector("external_force(t)", fe1, self.n)
        x1, v1, a1, acc1, solves, _ = self._stepper.step(step=step, t1=float(t1_s), x0=x0,
                                                          v0=v0, a0=a_alg0, acc0=acc0, fe1=fe1,
                                                          acc_start=acc_start)
        return x1, v1, a1, acc1, solves

    def end_state(self, *, x0, v0, a_alg0, acc0, acc1, fe1):
        """The step's end state for a trial ``acc1`` and its force residual:
        ``(x1, v1, M acc1 + f_int(x1, v1) - fe1)`` (the quantity Newton drives to zero)."""
        st = self._stepper
        dt = st.dt
        x_pred = x0 + dt * v0 + st.dt2 * (st.x_a0 * a_alg0 - st.x_acc0 * acc0)
        v_pred = v0 + dt * (st.v_a0 * a_alg0 - st.v_acc0 * acc0)
        x1, v1 = x_pred + st.dx * acc1, v_pred + st.dv * acc1
        return x1, v1, st.mass(x1) @ acc1 + self.system.internal_force(x1, v1) - fe1

    @property
    def dx_da(self) -> float:
        """``dx1 / dacc1`` within a step, ``(1 + alpha) beta dt^2``."""
        return self._stepper.dx

    @property
    def dv_da(self) -> float:
        """``dv1 / dacc1`` within a step, ``(1 + alpha) gamma dt``."""
        return self._stepper.dv

    def newton_matrix(self, x1: np.ndarray, v1: np.ndarray, acc1: np.ndarray) -> np.ndarray:
        """``d(residual)/d(acc1)`` at the step's end state, the matrix of the Newton
        iterations: ``M + (1 + alpha) [beta dt^2 K + gamma dt C]``; with it, the step's
        response to a change ``dF`` of loads held over the step (``f_int - B F``) is
        ``dacc1 = J^-1 B dF`` to first order."""
        st = self._stepper
        return st.jacobian(x1, v1, acc1, st.mass(x1))
