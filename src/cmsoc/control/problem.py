r"""The control stage's problem in modal space (§3.3.1) and the Hamiltonian of its LQR (§3.3.3).

With mass-normalised modes (Φᵀ M Φ = I, Φᵀ K Φ = Ω = diag ω², (2.10)) the
structure obeys η̈ + Δη̇ + Ωη = U (2.12) with U = B̂F_a (2.9b), so the
under-actuation constraints ĀU = 0 (3.2) hold by construction.  The cost is

.. math:: J = ½\int_0^∞ (ηᵀQ_dη + η̇ᵀQ_vη̇ + UᵀRU)\,dt     (3.7)

on the state x = (η, η̇), ẋ = Ax + [0; B̂]F_a with A = [[0, I], [−Ω, −Δ]]
(:class:`ModalProblem`).  Both routes work in an orthonormal basis of range(B̂):
with B̂ = Q_b R_b (QR) and w = R_b F_a the input matrix is B_w = [0; Q_b] and the
weight R_w = Q_bᵀRQ_b (:func:`_orthonormal_input`), so an ill-conditioned
actuator set (huge κ) stays in the triangular R_b.  The Hamiltonian of the LQR,

.. math:: H = \begin{bmatrix} A & −S \\ −Q & −Aᵀ \end{bmatrix},
          S = B_w R_w^{-1} B_wᵀ = [0; I] B̂(B̂ᵀRB̂)^{-1}B̂ᵀ [0\ I],  Q = diag(Q_d, Q_v),

has the roots (3.17) of the operator E_p as its eigenvalues, in pairs ±r (3.18)
(:func:`hamiltonian`); a root on the imaginary axis means that no decaying
solution (3.20) exists (:func:`check_solvable`).  Both routes return a
:class:`ControlLaw`, the closed loop ẋ = A_cl x with F_a = −[g_d g_v] x (A.2).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from ..errors import ControlError, InputError, SolverError
from ..tolerances import IMAG_AXIS_RTOL, RICCATI_SECONDS_PER_ORDER3, RICCATI_TIME_LIMIT, SPREAD_LIMIT


# -- the modal problem ----------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModalProblem:
    """The CMSOC problem in modal space for n_m modes and n_a actuators."""

    omega: np.ndarray           # (n_m,) rad/s
    B_hat: np.ndarray           # (n_m, n_a)
    Qd: np.ndarray              # (n_m,) diagonal weights
    Qv: np.ndarray
    R: np.ndarray
    Delta: np.ndarray           # (n_m, n_m) modal damping (2.12), usually diagonal

    @property
    def n_modes(self) -> int:
        return len(self.omega)

    @property
    def n_actuators(self) -> int:
        return self.B_hat.shape[1]

    @property
    def state_matrix(self) -> np.ndarray:
        n = self.n_modes
        return np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(self.omega**2), -self.Delta]])

    @property
    def state_weight(self) -> np.ndarray:
        return np.diag(np.concatenate([self.Qd, self.Qv]))


def normalised_weights(problem: "ModalProblem") -> tuple["ModalProblem", float]:
    """The same problem with Qd, Qv and R divided by c = max R, and c.

    (Q, R) and (Q/c, R/c) have the same optimal control and trajectory, their costs differ by the
    factor c: solving with R of order 1 keeps S = B R⁻¹Bᵀ and the Hamiltonian in range (R = 1e-20 put
    1e20 into H, and R = 1e-150 overflowed its balancing to inf).
    """
    import dataclasses

    c = float(np.max(problem.R)) if np.size(problem.R) else 1.0
    if not np.isfinite(c) or c <= 0 or c == 1.0:
        return problem, 1.0
    return dataclasses.replace(problem, Qd=problem.Qd / c, Qv=problem.Qv / c, R=problem.R / c), c


def energy_weights(omega: np.ndarray, potential: float, kinetic: float, effort: float):
    """Diagonal weights Qd = aΩ, Qv = bI, R = cΩ⁻¹ that make (3.7) equal to (2.8).

    J = ½∫(a qᵀKq + b q̇ᵀMq̇ + c FᵀK⁻¹F) dt (2.8) weighs potential energy,
    kinetic energy and actuator work; with mass-normalised modes (Φᵀ M Φ = I,
    Φᵀ K Φ = Ω = diag ω², (2.10)) it becomes (3.7) with these diagonals.
    Appendix A's program computes R_ii = 1/(c ω_i²): the same for c = 1
    (Chapter 5); its c = 0.1 of Chapter 6 is c = 10 here.

    Parameters
    ----------
    omega : (n_m,) array
        Natural frequencies ω_i [rad/s], all > 0.
    potential, kinetic, effort : float
        The coefficients a, b, c of (2.8).

    Returns
    -------
    Qd, Qv, R : (n_m,) arrays
        The diagonals a ω_i², b and c / ω_i².

    Raises
    ------
    InputError
        A frequency is zero (rigid-body mode): Ω⁻¹ does not exist.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.8); §3.3.1, eq. (3.7)
    """
    if np.any(omega <= 0):
        raise InputError("control.weights", "the energy form (2.8) is undefined for rigid-body (zero-frequency) "
                                            "modes: give Qd, Qv and R explicitly, one value per mode")
    w2 = omega**2
    return potential * w2, kinetic * np.ones_like(w2), effort / w2


def modal_damping(omega: np.ndarray, damping_ratio=None, rayleigh: tuple[float, float] | None = None) -> np.ndarray:
    """Δ of (2.12): diag(2ζ_i ω_i), or diag(α + βω_i²) for Rayleigh damping C = αM + βK.

    Parameters
    ----------
    omega : (n,) array
    damping_ratio : float or sequence of float, optional
        ζ for every mode, or one per mode (at least n values).
    rayleigh : (alpha, beta), optional
        Takes precedence over ``damping_ratio``.
    """
    n = len(omega)
    if rayleigh is not None:
        alpha, beta = rayleigh
        return np.diag(alpha + beta * omega**2)
    zeta = np.zeros(n) if damping_ratio is None else np.broadcast_to(np.asarray(damping_ratio, float)[:n]
                                                                      if np.ndim(damping_ratio) else damping_ratio, (n,))
    return np.diag(2.0 * zeta * omega)


# -- the control law shared by both routes -------------------------------------------
@dataclass(frozen=True, eq=False)
class ControlLaw:
    """Closed loop ẋ = A_cl x, x = (η, η̇), with F_a = −gains·x (A.2)."""

    route: str
    closed_loop: np.ndarray     # (2n_m, 2n_m)
    gains: np.ndarray           # (n_a, 2n_m): [g_d g_v], F_a = −gains·x
    modal_gains: np.ndarray     # (n_m, 2n_m): U = B̂F_a = −modal_gains·x, formed without B̂·gains
    poles: np.ndarray           # (2n_m,) closed-loop eigenvalues (stable half of the roots)
    accuracy: float             # route (b): relative Riccati residual; route (a): relative residual of E_p(r)y
    riccati: np.ndarray | None = None   # P (route b)

    @property
    def gd(self) -> np.ndarray:
        return self.gains[:, : self.closed_loop.shape[0] // 2]

    @property
    def gv(self) -> np.ndarray:
        return self.gains[:, self.closed_loop.shape[0] // 2:]


def _orthonormal_input(problem: ModalProblem):
    """B̂ = Q_b R_b; input matrix [0; Q_b] and weight R_w = Q_bᵀ R Q_b of the problem in w = R_b F_a."""
    Qb, Rb = la.qr(problem.B_hat, mode="economic")
    Bw = np.vstack([np.zeros_like(Qb), Qb])
    Rw = Qb.T @ (problem.R[:, None] * Qb)
    return Qb, Rb, Bw, Rw


def hamiltonian(problem: ModalProblem) -> np.ndarray:
    """Hamiltonian matrix of the LQR; its eigenvalues are the roots of (3.17).

    H = [[A, −S], [−Q, −Aᵀ]] with the state matrix A of (2.12) for x = (η, η̇),
    Q = diag(Qd, Qv) and S = [0; I] B̂(B̂ᵀRB̂)⁻¹B̂ᵀ [0 I].  S is built in the
    orthonormal basis of range(B̂): B̂(B̂ᵀRB̂)⁻¹B̂ᵀ = Q_b R_w⁻¹ Q_bᵀ, so a badly
    conditioned actuator set (huge κ) does not enter.

    Parameters
    ----------
    problem : ModalProblem

    Returns
    -------
    (4n_m, 4n_m) array
        Its 4n_m eigenvalues come in pairs ±r, like the roots (3.18).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eqs. (3.17), (3.18)
    """
    A = problem.state_matrix
    _, _, Bw, Rw = _orthonormal_input(problem)
    S = Bw @ la.solve(Rw, Bw.T, assume_a="pos")
    return np.block([[A, -S], [-problem.state_weight, -A.T]])


def _slow_scale(problem: ModalProblem, ev: np.ndarray) -> tuple[float, str]:
    """The rate the maneuver must still resolve, and what it is: the structure's fastest (the spectral
    radius of the state matrix A: ω_max, or the damping of an overdamped mode), or H's slowest root when
    that is faster."""
    rates = np.abs(la.eigvals(problem.state_matrix)) if problem.n_modes else np.zeros(1)
    structure, slowest = float(rates.max()), float(np.abs(ev).min()) if ev.size else 0.0
    return (structure, "the structure's fastest rate") if structure >= slowest else (slowest, "its slowest root")


def check_spread(problem: ModalProblem, error: type = SolverError) -> np.ndarray:
    """The Hamiltonian's eigenvalues (of the weights normalised); SolverError when they span more than
    SPREAD_LIMIT (or overflow).

    A tiny effort weight against the state weights: the slow roots, every split of the Hamiltonian and
    every method's answer would be rounding.  The control stage asks it in :func:`check_solvable` (a
    ControlError); :func:`~cmsoc.maneuver.planning.plan` asks it before any
    method (and hands the eigenvalues to :func:`~cmsoc.maneuver.exact.exact_maneuver`), which with
    :func:`~cmsoc.maneuver.exact.horizon_sweep` checks through its split otherwise.
    """
    problem, _ = normalised_weights(problem)
    return _spread_checked(problem, hamiltonian(problem), error)


def _spread_checked(problem: ModalProblem, H: np.ndarray, error: type = SolverError) -> np.ndarray:
    """The eigenvalues of H (of the problem with normalised weights), its spread checked."""
    if not np.all(np.isfinite(H)):
        raise error(_spread_message(None))
    ev = la.eigvals(H)
    top = float(np.abs(ev).max()) if ev.size else 0.0
    slow, what = _slow_scale(problem, ev)
    if not np.isfinite(top) or (slow > 0 and top > SPREAD_LIMIT * slow):
        raise error(_spread_message((top, slow, what)))
    return ev


def _spread_message(roots) -> str:
    """Why the weights are refused, in the user's terms: the effort weight against the state weights."""
    what = "the effort weight is too small against the state weights"
    fix = "raise the effort weight (weights.effort, or R) or lower the state weights"
    if roots is None or not np.isfinite(roots[0]):
        return f"{what}: the maneuver's Hamiltonian overflows float64; {fix}"
    top, slow, scale = roots
    ratio = top / slow
    return (f"{what}: the optimal control's fastest root (|λ| ≈ {top:.2g} 1/s) is {ratio:.2g} times "
            f"{scale} ({slow:.3g} 1/s), and float64 resolves the slower roots only to ε·ratio² ≈ "
            f"{np.finfo(float).eps * ratio ** 2:.0e} (relative; a ratio of {SPREAD_LIMIT:.0e} at most): {fix}, "
            f"the ratio falls as 1/√R (R ≳ {(ratio / SPREAD_LIMIT) ** 2:.1g} times larger)")


def check_solvable(problem: ModalProblem) -> None:
    """Raise ControlError if a root of (3.17) lies on the imaginary axis.

    That happens when an undamped mode is invisible to the actuators or to
    the weights (e.g. Q = 0 on a rigid-body mode): no control attenuates it,
    so no decaying solution (3.20) exists.  Checked directly (a zero row of B̂
    with Δ_ii = 0; a rigid mode with Qd_i = 0) and on the eigenvalues of
    :func:`hamiltonian` (|Re r| ≤ IMAG_AXIS_RTOL·max(max|r|, 1)).

    Parameters
    ----------
    problem : ModalProblem

    Raises
    ------
    ControlError
        No stabilising optimal control exists.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eqs. (3.17), (3.20)
    """
    n = problem.n_modes
    blind = [i + 1 for i in range(n) if not np.any(problem.B_hat[i]) and problem.Delta[i, i] == 0.0]
    unweighted_rigid = [i + 1 for i in range(n) if problem.omega[i] == 0 and problem.Qd[i] == 0]
    if blind:
        raise ControlError(f"mode(s) {', '.join(map(str, blind))} are undamped and not seen by the actuators: "
                           "their poles stay on the imaginary axis and cannot be attenuated")
    if unweighted_rigid:
        raise ControlError(f"rigid-body mode(s) {', '.join(map(str, unweighted_rigid))} have Qd = 0: the optimal "
                           "time-invariant control leaves them at a pole r = 0 (give Qd > 0)")
    ev = check_spread(problem, ControlError)        # a tiny effort weight: the roots are rounding
    scale = max(np.abs(ev).max(), 1.0)
    close = np.abs(ev.real) <= IMAG_AXIS_RTOL * scale
    if np.any(close):
        raise ControlError(f"{int(close.sum())} root(s) of (3.17) on the imaginary axis (e.g. {ev[close][0]:.4g}): "
                           "an undamped mode is uncontrollable or unweighted, no stabilising optimal control exists")


# -- the size of the dense solution -------------------------------------------------------------------
def solution_seconds(n_modes: int, n_actuators: int) -> float:
    """The estimated seconds of the control stage's dense solution of ``n_modes`` modes and
    ``n_actuators`` actuators (either route), before it starts.

    Both routes order a dense pencil by QZ/Schur: route (b)'s extended Hamiltonian pencil has the order
    N = 4·n_m + n_a (scipy's ``solve_continuous_are``, after the Hamiltonian's eigenvalues of
    :func:`check_solvable`), route (a)'s the order 4·n_m.  Their cost grows as N³:
    ``RICCATI_SECONDS_PER_ORDER3`` × N³, the constant measured on one BLAS thread (tolerances.py).
    """
    order = 4 * int(n_modes) + int(n_actuators)
    return RICCATI_SECONDS_PER_ORDER3 * float(order) ** 3


def check_size(problem: ModalProblem, field: str = "modes") -> float:
    """Refuse, before it starts, a control-stage solution estimated above ``RICCATI_TIME_LIMIT``.

    Returns
    -------
    float
        The estimate [s] (:func:`solution_seconds`).

    Raises
    ------
    InputError
        Naming ``field`` (the case's ``modes``), with the order of the pencil, the estimate and the limit.
    """
    n, m = problem.n_modes, problem.n_actuators
    seconds = solution_seconds(n, m)
    if seconds > RICCATI_TIME_LIMIT:
        raise InputError(field, f"the control stage of n_m = {n:,} modes and {m:,} actuator(s) orders a dense "
                                f"Hamiltonian pencil of order {4 * n + m:,}: about {_duration(seconds)} on one "
                                f"core (~{RICCATI_SECONDS_PER_ORDER3:.2g} s × order³), more than the limit of "
                                f"{RICCATI_TIME_LIMIT:g} s; control fewer modes")
    return seconds


def _duration(seconds: float) -> str:
    """'45 s', '4.0 min', '2.5 h', '3.1e+04 h': an estimate in the unit that reads."""
    if seconds < 120:
        return f"{seconds:.0f} s"
    if seconds < 7200:
        return f"{seconds / 60:.1f} min"
    hours = seconds / 3600
    return f"{hours:.1f} h" if hours < 1e4 else f"{hours:.2g} h"
