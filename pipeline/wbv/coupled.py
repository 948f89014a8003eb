"""One time step of a kinematics-driven model whose recruitment is coupled to the accelerations.

The problem of a step (docs/wbv.md section 1): bodies ``M a + f_int(x, v) - B F = f_ext(t)``
(HHT-alpha, :class:`pipeline.wbv.hht.HHTStepper`, with the forces ``F`` held over the step)
and muscles whose forces balance a level-moment demand that depends on the step's own end
state and accelerations, ``A F + r = -d(a, x)``, ``(F, r)`` from a recruitment ``R(b)`` of the
right-hand side ``b`` (minimum cubed stress in the seated model). The unknown of the step is
``b`` (one moment per level): given ``b``, ``F = R(b)``, the HHT step gives ``(x1, v1, a1)``
and the coupled residual is

    e(b) = A F + r + d(a1, x1)     (= b + d, the recruitment solving A F + r = b)

Newton on ``b``: ``de/db = I + W R'`` with ``W = (dd/da) J^-1 G`` (``J`` the HHT step's Newton
matrix, so ``J^-1 G`` is the step's response of ``a1`` to its held forces; ``G = dF_gen/dF``,
the muscles' generalised force per newton) and ``R' = dF/db`` (the recruitment's Jacobian at
its active set), so ``b <- b - (I + W R')^-1 e``: exact in one update for a linear system and
a linear recruitment, quadratic where the active set holds. A plain fixed point ``F <- R(-d(F))``
(seed 000's iteration) converges only where the loop gain ``-R' W`` has spectral radius below
1; Newton does not need it. Before the first pass a predictor solves the step's linearised
problem with the previous linearisation (the step's force residual at the starting
accelerations, one evaluation), so most steps take one pass. The step stops at
``|e| <= tol max(1, |d|)`` (N m) or after ``max_passes``; the last residual is returned either
way, never hidden.

Everything model-specific comes in as callables, so the same code runs the seated model
(:mod:`pipeline.wbv.simulate`) and the linear test cases with a known coupled solution
(``tests/test_wbv_coupling.py``).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from pipeline.errors import TrunkstabError
from pipeline.wbv.hht import HHTStepper

__all__ = ["CoupledStep", "CoupledStepper", "CoupledConvergenceError"]

_amax = np.maximum.reduce


class CoupledConvergenceError(TrunkstabError, RuntimeError):
    """A step whose coupled residual stayed above ``fail_fraction`` of its demand after the
    last pass (the coupled problem has no usable solution there); names the step's time."""

    def __init__(self, *, time_s: float, residual_nm: float, demand_nm: float, passes: int):
        self.time_s, self.residual_nm, self.demand_nm = time_s, residual_nm, demand_nm
        super().__init__(f"coupled step at t = {time_s:.6g} s: level-moment residual "
                         f"{residual_nm:.3g} N m against a demand of {demand_nm:.3g} N m after "
                         f"{passes} passes")


@dataclass
class CoupledStep:
    """The converged (or last) pass of one coupled step."""

    x: np.ndarray  # the generalised coordinates (one per dof)
    v: np.ndarray
    a_alg: np.ndarray
    acc: np.ndarray
    force: np.ndarray  # recruited forces F = R(b)
    residual_moment: np.ndarray  # the recruitment's r
    b: np.ndarray  # the recruitment's right-hand side
    coupled_residual: np.ndarray  # e = A F + r + d (6,)
    demand: np.ndarray  # d at the end state
    passes: int
    solves: int  # HHT linear solves over the passes


class CoupledStepper:
    """Steps of the coupled problem (module docstring).

    Parameters
    ----------
    stepper : the HHT stepper of the bodies; its system reads the forces that ``set_forces``
        stores (held over the step).
    moment_arm : (levels, muscles) ``A``.
    recruit : ``b -> (F, r)``, the recruitment of ``A F + r = b`` (it may keep its own warm
        start).
    recruit_jacobian : ``(F, r) -> dF/db`` (muscles, levels) at that optimum's active set.
    demand : ``(a1, x1, seat_accel) -> d`` (levels,).
    demand_sensitivity : ``x1 -> dd/da1`` (levels, n) within the step (``x1`` depends on
        ``a1`` through ``stepper.dx_da``).
    generalised_force : ``(F, v1) -> dF_gen/dF`` (n, muscles) (``B`` without velocity-
        dependent muscle forces).
    set_forces : ``F -> None``, stores ``F`` for the stepper's system.
    tol, max_passes : stopping rule of the passes.
    fail_fraction : a step that ends with ``|e| > fail_fraction max(1, |d|)`` raises
        :class:`CoupledConvergenceError` (below it, a step that reached ``max_passes`` is
        returned with its residual).
    """

    def __init__(self, *, stepper: HHTStepper, moment_arm: np.ndarray,
                 recruit: Callable, recruit_jacobian: Callable, demand: Callable,
                 demand_sensitivity: Callable, generalised_force: Callable,
                 set_forces: Callable, tol: float, max_passes: int,
                 fail_fraction: float = 1e-2) -> None:
        self.stepper = stepper
        self.arms = np.asarray(moment_arm, dtype=float)
        self.recruit, self.recruit_jacobian = recruit, recruit_jacobian
        self.demand, self.demand_sensitivity = demand, demand_sensitivity
        self.generalised_force, self.set_forces = generalised_force, set_forces
        self.tol, self.max_passes = float(tol), int(max_passes)
        self.fail_fraction = float(fail_fraction)
        self.levels = self.arms.shape[0]
        self._eye = np.eye(self.levels)
        self.linearisation = None  # (da1/db, dd/db, (I + W R')^-1, J^-1, dd/da1)

    def linearise(self, *, force, residual_moment, x1, v1, acc1) -> None:
        """Refresh the step's linearisation at an end state (used by Newton and by the next
        steps' predictor)."""
        jac = self.stepper.newton_matrix(x1, v1, acc1)
        sens = np.linalg.solve(jac, self.generalised_force(force, v1))  # (n, muscles)
        rj = self.recruit_jacobian(force, residual_moment)  # (muscles, levels)
        sens_b = sens @ rj  # (n, levels): da1 per unit of b
        dd = self.demand_sensitivity(x1)
        w_b = dd @ sens_b  # (levels, levels): dd per unit of b
        self.linearisation = (sens_b, w_b, np.linalg.inv(self._eye + w_b), np.linalg.inv(jac),
                              dd)

    def step(self, *, t1_s: float, seat_accel: float, fe1: np.ndarray, x0, v0, a_alg0, acc0,
             acc_start, b_guess, b_now, f_now) -> CoupledStep:
        """One step from ``(x0, v0, a_alg0, acc0)``. ``b_now`` is the previous step's
        right-hand side and ``f_now`` its forces (the predictor's point); ``b_guess`` and
        ``acc_start`` start the passes when there is no linearisation yet."""
        b = np.asarray(b_guess, dtype=float).copy()
        acc_start = np.asarray(acc_start, dtype=float)
        if self.linearisation is not None:
            sens_b, w_b, loop_inv, jac_inv, dd = self.linearisation
            self.set_forces(f_now)
            x_s, _, r0 = self.stepper.end_state(x0=x0, v0=v0, a_alg0=a_alg0, acc0=acc0,
                                                acc1=acc_start, fe1=fe1)
            da0 = -(jac_inv @ r0)  # one Newton step of the bodies at the held forces
            d_s = self.demand(acc_start, x_s, seat_accel)
            # e(b) ~ b + d_s + dd da0 + w_b (b - b_now) = 0
            b = loop_inv @ (w_b @ b_now - d_s - dd @ da0)
            acc_start = acc_start + da0 + sens_b @ (b - b_now)
        solves = 0
        for passes in range(1, self.max_passes + 1):
            force, resid_moment = self.recruit(b)
            self.set_forces(force)
            x1, v1, a_alg1, acc1, n_solves = self.stepper.step(
                t1_s=t1_s, x0=x0, v0=v0, a_alg0=a_alg0, acc0=acc0, fe1=fe1,
                acc_start=acc_start)
            solves += n_solves
            d = self.demand(acc1, x1, seat_accel)
            e = self.arms @ force + resid_moment + d
            e_norm, scale = float(_amax(np.abs(e))), max(1.0, float(_amax(np.abs(d))))
            if e_norm <= self.tol * scale:
                break
            if passes == self.max_passes:
                if not e_norm <= self.fail_fraction * scale:  # NaN fails too
                    raise CoupledConvergenceError(time_s=t1_s, residual_nm=e_norm,
                                                  demand_nm=scale, passes=passes)
                break
            self.linearise(force=force, residual_moment=resid_moment, x1=x1, v1=v1, acc1=acc1)
            sens_b, _, loop_inv, _, _ = self.linearisation
            delta = loop_inv @ e
            b = b - delta
            acc_start = acc1 - sens_b @ delta  # the linear prediction of the next pass
        return CoupledStep(x=x1, v=v1, a_alg=a_alg1, acc=acc1, force=force,
                           residual_moment=resid_moment, b=b, coupled_residual=e, demand=d,
                           passes=passes, solves=solves)
