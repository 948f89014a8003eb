"""The seated model linearised at rest: its modes, stability and frequency response.

:func:`linearised` (``M_c x'' + C_c x' + K_c x = f a_s`` in the seat frame), its
:func:`linear_growth_rate`, the coupled inertia's :func:`effective_mass_eigenvalues`, the
coupled modes' projection :func:`_coupled_projection` (the builder's ``coupling``,
pipeline/wbv/build.py), the undamped modes (:func:`natural_frequencies`) and the apparent mass
and transmissibility (:func:`linear_response`). Discussion: docs/wbv.md sections 1 and 3.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from pipeline.wbv.seated import SeatedModel

__all__ = ["ModalResult", "LinearResponse", "linear_response", "linearised", "linear_growth_rate",
           "effective_mass_eigenvalues", "natural_frequencies"]


def effective_mass_eigenvalues(sm: SeatedModel, inertia: np.ndarray) -> np.ndarray:
    """Eigenvalues (real parts, ascending) of ``M^-1 (M + B R' D_c)`` at rest: the coupled
    model's inertia relative to the bodies' own when the muscles balance the d'Alembert moments
    ``D_c a`` (``R'`` the recruitment's response to the demand at the static equilibrium,
    :meth:`pipeline.wbv.recruitment.CubedStressDual.jacobian`). A value <= 0 is a direction
    of non-positive inertia: there the coupled equations of motion have no bounded
    solution."""
    zero = np.zeros(sm.n_dof)
    demand = sm.level_moment_demand(seat_accel_ms2=0.0, accel=zero,
                                    compression_n=sm.disc_forces(zero)[0])
    rec = sm.recruit(demand, multipliers=sm.static_multipliers)
    rj = sm.solver.jacobian(rec)
    # f = R(-demand): df = -R' D_c da, generalised force B df
    added = np.linalg.solve(sm.mass_matrix, sm.muscle_gen @ rj @ inertia)
    return np.sort(np.linalg.eigvals(np.eye(sm.n_dof) + added).real)


def _coupled_projection(sm: SeatedModel, coupling: str) -> tuple[np.ndarray, int]:
    """``P`` (n, n) and its number of modes: ``none``: 0; ``modal``: the lowest undamped
    modes about the static equilibrium (mass-normalised ``phi``, ``P = Phi Phi^T M``), added in
    order while the coupled model linearised at rest stays well posed and stable: positive
    :func:`effective_mass_eigenvalues` and every eigenvalue of :func:`linearised` with a
    negative real part."""
    n = sm.n_dof
    if coupling == "none":
        return np.zeros((n, n)), 0
    modes = natural_frequencies(sm).modes
    count = 0
    for k in range(1, n + 1):
        p = modes[:, :k] @ modes[:, :k].T @ sm.mass_matrix
        inertia = sm.inertia_moment @ p
        if effective_mass_eigenvalues(sm, inertia)[0] <= 0.0 \
                or linear_growth_rate(replace(sm, coupled_inertia=inertia)) >= 0.0:
            break
        count = k
    return modes[:, :count] @ modes[:, :count].T @ sm.mass_matrix, count


def linearised(sm: SeatedModel, *, buttocks_damping_n_s_per_m: float | None = None,
               segment_damping_n_s_per_m: float | None = None,
               muscle_damping_scale: float = 1.0) -> tuple[np.ndarray, ...]:
    """``(M_c, C_c, K_c, f)``: the model linearised at rest in the seat frame,
    ``M_c x'' + C_c x' + K_c x = f a_s``. Active: ``M_c = M + B R' D P``, ``C_c = C +
    B diag(c) B^T`` (Hill damping), ``K_c = K + B R' E``, ``f = -(w + B R' G / g)``, with ``R'``
    the recruitment's response at rest, ``E`` the compression-stiffened bending's dependence on
    the dofs, ``w`` the weight vector; passive: ``M, C, K, -w``. The damping arguments replace
    the buttocks' and the segments' coefficients (diagnostics only)."""
    n = sm.n_dof
    zero = np.zeros(n)
    k, c = sm.tangent(zero, zero)
    c = c.copy()
    if segment_damping_n_s_per_m is not None:
        idx = np.arange(sm._offset(), n)
        c[idx, idx] = segment_damping_n_s_per_m
    if buttocks_damping_n_s_per_m is not None and sm.has_pelvis_dof:
        c[0, 0] = buttocks_damping_n_s_per_m
    m = sm.mass_matrix.copy()
    rhs = -sm.weight_gen.copy()
    if sm.active:
        demand = sm.level_moment_demand(seat_accel_ms2=0.0, accel=zero,
                                        compression_n=sm.disc_forces(zero)[0])
        rec = sm.recruit(demand, multipliers=sm.static_multipliers)
        brj = sm.muscle_gen @ sm.solver.jacobian(rec)  # (n, 6): generalised force per N m of b
        e = sm.coupled_demand_sensitivity(x=zero, dx_da=1.0) - sm.coupled_inertia  # dd/dx
        k = k + brj @ e
        m = m + brj @ sm.coupled_inertia
        rhs = rhs - brj @ sm.gravity_moment_nm / sm.gravity_m_s2
        damping = sm.muscle_damping_n_s_per_m(sm.static_force_n) * muscle_damping_scale
        c = c + sm.muscle_damping_matrix(damping)
    return m, c, k, rhs


def linear_growth_rate(sm: SeatedModel) -> float:
    """The largest real part (1/s) of the eigenvalues of the model linearised at rest
    (:func:`linearised`): negative when every small motion decays."""
    m, c, k, _ = linearised(sm)
    n = sm.n_dof
    mi = np.linalg.inv(m)
    system = np.block([[np.zeros((n, n)), np.eye(n)], [-mi @ k, -mi @ c]])
    return float(np.max(np.linalg.eigvals(system).real))


@dataclass(frozen=True)
class ModalResult:
    """Undamped modes of the seated model linearised about its static equilibrium."""

    frequencies_hz: np.ndarray  # ascending
    modes: np.ndarray  # (n, n) columns, mass-normalised
    body_vertical: np.ndarray  # (7, n) vertical displacement of each body per mode (max 1)
    dof_names: tuple[str, ...]


def natural_frequencies(sm: SeatedModel) -> ModalResult:
    """``K phi = omega^2 M phi`` with the tangent stiffness at rest (muscle forces held at
    their static values: with the rotations prescribed they load the spine, their static
    compression sets the discs' tangent axial stiffness)."""
    import scipy.linalg as sla

    zero = np.zeros(sm.n_dof)
    k, _ = sm.tangent(zero, zero)
    w2, modes = sla.eigh(k, sm.mass_matrix)
    freqs = np.sqrt(np.maximum(w2, 0.0)) / (2.0 * np.pi)
    vert = np.einsum("bn,nm->bm", sm.body_jac[:, 1, :], modes)
    scale = np.max(np.abs(vert), axis=0)
    sign = np.sign(vert[-1] + (vert[-1] == 0))
    return ModalResult(frequencies_hz=freqs, modes=modes,
                       body_vertical=vert / np.where(scale > 0, scale, 1.0) * sign,
                       dof_names=sm.dof_names)


@dataclass(frozen=True)
class LinearResponse:
    """Frequency response of the seated model linearised about its static equilibrium."""

    freq_hz: np.ndarray
    apparent_mass_kg: np.ndarray  # complex, seat force / seat acceleration
    transmissibility: np.ndarray  # complex, head (torso) / seat acceleration

    @property
    def apparent_mass_normalised(self) -> np.ndarray:
        """|apparent mass| / static seated mass (the limit at 0 Hz)."""
        return np.abs(self.apparent_mass_kg) / float(np.abs(self.apparent_mass_kg[0]))


def linear_response(sm: SeatedModel, freq_hz, *, buttocks_damping_n_s_per_m: float | None = None,
                    segment_damping_n_s_per_m: float | None = None,
                    muscle_damping_scale: float = 1.0) -> LinearResponse:
    """Apparent mass and seat-to-head transmissibility of the model linearised at rest
    (:func:`linearised`; ``freq_hz`` should start at 0 for the normalisation): ``x = X a_s``,
    ``[K_c - w^2 M_c + i w C_c] X = f``; seat force ``a_s (m_t + m_seated - w^2 sum_b m_b J_b
    X)`` (``m_t`` the thighs moving with the seat, :mod:`pipeline.wbv.thighs`), head (torso)
    ``a_s (1 - w^2 J_torso X)``."""
    f = np.asarray(freq_hz, dtype=float)
    m, c, k, rhs = linearised(sm, buttocks_damping_n_s_per_m=buttocks_damping_n_s_per_m,
                              segment_damping_n_s_per_m=segment_damping_n_s_per_m,
                              muscle_damping_scale=muscle_damping_scale)
    w = 2.0 * np.pi * f
    xs = np.array([np.linalg.solve(k - wi**2 * m + 1j * wi * c, rhs) for wi in w])
    acc = -(w**2)[:, None] * xs  # relative accelerations per unit seat acceleration
    apms = sm.static_seat_mass_kg + acc @ (sm.body_jac[:, 1, :].T @ sm.body_mass_kg)
    stht = 1.0 + acc @ sm.body_jac[6, 1, :]
    return LinearResponse(freq_hz=f, apparent_mass_kg=apms, transmissibility=stht)
