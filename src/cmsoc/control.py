"""Control stage (§3.3): the exact time-invariant CMSOC solution.

The problem: minimise J = ½∫₀^∞ (ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt (3.7) subject to
η̈ + Δη̇ + Ωη = U (2.12) and the under-actuation constraints ĀU = 0 (3.2),
i.e. U = B̂F_a.  Two independent routes solve it:

(a) :func:`operator_route`, the thesis' route: the matrix differential
    operator E_p(D) of (3.15)–(3.16), its characteristic roots (3.17) and the
    integration constants fixed by the initial conditions.  Here E_p(r) is
    linearised as a block-companion pencil and its stable deflating subspace
    is computed by an ordered QZ decomposition, which covers repeated and real
    roots where the form (3.19) does not apply.  The roots are never taken
    from an expanded scalar polynomial.
(b) :func:`riccati_route`: with U = B̂F_a the problem is an LQR with state
    x = (η, η̇) and input F_a.  It is solved for w = R_b F_a with B̂ = Q_b R_b
    (QR), so the Riccati equation only sees the orthonormal basis Q_b of
    range(B̂) and the weight Q_bᵀRQ_b; an ill-conditioned actuator set (huge κ)
    stays in the triangular R_b, applied at the end by back-substitution.

Both give a :class:`ControlLaw`, the closed loop ẋ = A_cl x with
F_a = −[g_d g_v] x (A.2); :func:`solve_case` evaluates trajectories, forces,
settling times, peaks and the cost from it in closed form.

Derivation note (the sign of Δ in (3.16b)/(3.16c)).  The Euler–Lagrange
equations of L = ½(ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) + νᵀĀU with U = (D² + ΔD + Ω)η give
(D² − ΔD + Ω)(RU + Āᵀν) + (Qd − QvD²)η = 0: the multiplier term carries
(D² − ΔD + Ω)Āᵀ and the constraint ĀU = Ā(D² + ΔD + Ω)η = 0 carries +Δ, so
the Δ-signs printed in (3.16b) and (3.16c) are swapped with respect to
(3.13)–(3.14).  It does not matter in the thesis' examples, which have Δ = 0.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as la

from .errors import ControlError, InputError  # noqa: F401  (ControlError re-exported)
from .tolerances import (IMAG_AXIS_RTOL, PEAK_SEARCH_SAMPLES, RANK_RTOL, RESIDUAL_WARN, ROUTE_AGREEMENT,
                         relative_rank)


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
    ev = la.eigvals(hamiltonian(problem))
    scale = max(np.abs(ev).max(), 1.0)
    close = np.abs(ev.real) <= IMAG_AXIS_RTOL * scale
    if np.any(close):
        raise ControlError(f"{int(close.sum())} root(s) of (3.17) on the imaginary axis (e.g. {ev[close][0]:.4g}): "
                           "an undamped mode is uncontrollable or unweighted, no stabilising optimal control exists")


# -- route (b): Riccati in an orthonormal basis of range(B̂) ------------------------
from .choices import CONTROL_ROUTES as ROUTES  # noqa: E402  (the one list of the routes)


def solve(problem: ModalProblem, route: str = "riccati", A_bar: np.ndarray | None = None,
          B_a_bar: np.ndarray | None = None) -> ControlLaw:
    """The time-invariant optimal control law by route (b) ``"riccati"`` or (a) ``"operator"``.

    Minimises J of (3.7) subject to (2.12) and ĀU = 0 (3.2) for t_f → ∞; the
    result is the feedback F_a = −[g_d g_v] x, x = (η, η̇) (A.2), checked to be
    stable (:func:`check_stable`).

    Parameters
    ----------
    problem : ModalProblem
    route : {"riccati", "operator"}
        Route (b) (:func:`riccati_route`) or the thesis' route (a) (:func:`operator_route`).
    A_bar : (n_c, n_m) array, optional
        Route (a) only: the structural stage's normalised constraints Ā (3.3);
        default (and for n_m = n_a) empty.
    B_a_bar : (n_a, n_a) array, optional
        Route (a) only: the pseudo-transfer matrix B̄a (3.4).

    Returns
    -------
    ControlLaw

    Raises
    ------
    ControlError
        The problem has no stabilising optimal control (see :func:`check_solvable`).
    InputError
        Unknown ``route``.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3, eqs. (3.7), (3.15)–(3.20); Appendix B, eq. (A.2)
    """
    if route == "riccati":
        return check_stable(riccati_route(problem))
    if route == "operator":
        return check_stable(operator_route(problem, A_bar if A_bar is not None else np.zeros((0, problem.n_modes)),
                                          B_a_bar))
    raise InputError("route", f"unknown route {route!r} ({', '.join(ROUTES)})")


def solve_checked(problem: ModalProblem, route: str = "riccati", A_bar: np.ndarray | None = None,
                  B_a_bar: np.ndarray | None = None, cross_check: bool = True) -> tuple[ControlLaw, float | None, list[str]]:
    """:func:`solve` by ``route``, its poles cross-checked by the other route.

    Route (a) needs the structural stage's B̄a, and Ā unless n_m = n_a; without
    them it is skipped (and refused as the main route).  A failing cross-check
    never takes the main result down: it becomes a note.

    Parameters
    ----------
    problem : ModalProblem
    route : {"riccati", "operator"}
    A_bar, B_a_bar : arrays, optional
        Ā (3.3) and B̄a (3.4) of the structural stage (None where undefined).
    cross_check : bool
        Solve by the other route too and compare the closed-loop poles.

    Returns
    -------
    law : ControlLaw
    agreement : float or None
        Largest relative pole mismatch of the two routes (None without a cross-check).
    notes : list of str
        Disagreement beyond ``ROUTE_AGREEMENT``, a skipped or failed cross-check,
        a residual beyond ``RESIDUAL_WARN``.

    Raises
    ------
    ControlError
        No stabilising optimal control, or route (a) asked for without Ā, B̄a.
    """
    operator_ok = B_a_bar is not None and (problem.n_modes == problem.n_actuators or A_bar is not None)
    if route == "operator" and not operator_ok:
        raise ControlError("route (a) needs a normalisable Ā and B̄a (see the structural diagnostics); "
                           "route riccati does not")
    law = solve(problem, route, A_bar, B_a_bar)
    agreement, notes = None, []
    if cross_check and operator_ok:
        try:
            other = solve(problem, "operator" if route == "riccati" else "riccati", A_bar, B_a_bar)
            agreement = pole_mismatch(law.poles, other.poles)
            if agreement > ROUTE_AGREEMENT:
                notes.append(f"routes (a) and (b) disagree on the poles by {agreement:.1e} (relative): "
                             "the problem is badly conditioned, trust route (b)")
        except (ControlError, np.linalg.LinAlgError) as err:
            notes.append(f"cross-check by the other route failed: {err}")
    elif cross_check:
        notes.append("route (a) skipped (Ā or B̄a undefined): poles from route (b) only")
    if law.accuracy > RESIDUAL_WARN:
        notes.append(f"route {law.route}: relative residual {law.accuracy:.1e}, results may be inaccurate")
    return law, agreement, notes


def check_stable(law: ControlLaw) -> ControlLaw:
    """Raise ControlError unless every closed-loop pole decays (Re λ < −IMAG_AXIS_RTOL·|λ|max).

    A mode the actuators cannot reach (e.g. one of two equal-frequency modes seen
    by a single actuator in one combination only) keeps an undamped pole even
    when the Hamiltonian test of :func:`check_solvable` is blurred by rounding.
    """
    lam = np.asarray(law.poles)
    scale = max(float(np.abs(lam).max()), 1e-300) if lam.size else 1.0
    slow = lam.real >= -IMAG_AXIS_RTOL * scale
    if np.any(slow):
        worst = lam[slow][np.argmax(lam[slow].real)]
        raise ControlError(f"the closed loop keeps {int(slow.sum())} pole(s) that do not decay (e.g. "
                           f"{worst:.4g}): a mode is not reachable by the actuators, no stabilising optimal "
                           "control exists")
    return law


def riccati_route(problem: ModalProblem) -> ControlLaw:
    """Route (b): the optimal law from the algebraic Riccati equation in w = R_b F_a.

    With U = B̂F_a (2.9b), (3.7) is an LQR in x = (η, η̇) and F_a.  With
    B̂ = Q_b R_b (QR) and w = R_b F_a it reads ẋ = Ax + [0; Q_b] w with weight
    R_w = Q_bᵀRQ_b; P solves AᵀP + PA − P B_w R_w⁻¹ B_wᵀ P + Q = 0, w = −K_w x with
    K_w = R_w⁻¹ B_wᵀ P, and the gains g = R_b⁻¹ K_w (back-substitution) give
    F_a = −g x.  The constraint ĀU = 0 (3.2) holds by construction (U ∈ range B̂).

    Parameters
    ----------
    problem : ModalProblem

    Returns
    -------
    ControlLaw
        ``route="riccati"``, with ``riccati`` = P and ``accuracy`` the relative
        Riccati residual.

    Raises
    ------
    ControlError
        A root of (3.17) lies on the imaginary axis (:func:`check_solvable`).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.9b); §3.3.1, eq. (3.7); Appendix B, eq. (A.2)
    """
    check_solvable(problem)
    Qb, Rb, Bw, Rw = _orthonormal_input(problem)
    A = problem.state_matrix
    Q = problem.state_weight
    P = la.solve_continuous_are(A, Bw, Q, Rw)
    P = 0.5 * (P + P.T)
    Kw = la.solve(Rw, Bw.T @ P, assume_a="pos")           # w = −Kw x
    gains = la.solve_triangular(Rb, Kw)                   # F_a = R_b⁻¹ w
    A_cl = A - Bw @ Kw
    PB = P @ Bw
    terms = [A.T @ P, P @ A, PB @ la.solve(Rw, PB.T, assume_a="pos"), Q]
    res = terms[0] + terms[1] - terms[2] + terms[3]
    rel = float(np.linalg.norm(res) / max(sum(np.linalg.norm(t) for t in terms), 1e-300))
    return ControlLaw("riccati", A_cl, gains, Qb @ Kw, la.eigvals(A_cl), rel, P)


# -- route (a): the operator E_p(D) of (3.15)–(3.16) --------------------------------
def operator_coefficients(problem: ModalProblem, A_bar: np.ndarray) -> list[np.ndarray]:
    """C_0..C_4 with E_p(r) = Σ C_j r^j, unknowns Y = (η, ν) (3.15), n_t = n_m + n_c.

    E  = (D² − ΔD + Ω) R (D² + ΔD + Ω) + Qd − Qv D²    ((3.16a) without the misprinted D)
    upper right (D² − ΔD + Ω) Āᵀ,  lower left Ā (D² + ΔD + Ω)   (see the module note).
    """
    n, n_c = problem.n_modes, A_bar.shape[0]
    R, D, W = np.diag(problem.R), problem.Delta, np.diag(problem.omega**2)
    nt = n + n_c
    C = [np.zeros((nt, nt)) for _ in range(5)]
    C[4][:n, :n] = R
    C[3][:n, :n] = R @ D - D @ R
    C[2][:n, :n] = R @ W + W @ R - D @ R @ D - np.diag(problem.Qv)
    C[1][:n, :n] = W @ R @ D - D @ R @ W
    C[0][:n, :n] = W @ R @ W + np.diag(problem.Qd)
    At = A_bar.T
    C[2][:n, n:], C[1][:n, n:], C[0][:n, n:] = At, -D @ At, W @ At
    C[2][n:, :n], C[1][n:, :n], C[0][n:, :n] = A_bar, A_bar @ D, A_bar @ W
    return C


def _companion(C: list[np.ndarray], s: float):
    """Pencil (L0, L1) of the scaled polynomial Σ C_j s^j ρ^j: L0 z = ρ L1 z, z = (y, ρy, ρ²y, ρ³y)."""
    nt = C[0].shape[0]
    Cs = [c * s**j for j, c in enumerate(C)]
    norm = max(np.abs(c).max() for c in Cs)
    Cs = [c / norm for c in Cs]
    I, Z = np.eye(nt), np.zeros((nt, nt))
    L0 = np.block([[Z, I, Z, Z], [Z, Z, I, Z], [Z, Z, Z, I], [-Cs[0], -Cs[1], -Cs[2], -Cs[3]]])
    L1 = np.block([[I, Z, Z, Z], [Z, I, Z, Z], [Z, Z, I, Z], [Z, Z, Z, Cs[4]]])
    return L0, L1, Cs


def _scale(problem: ModalProblem) -> float:
    w = problem.omega[problem.omega > 0]
    return float(np.sqrt(w.min() * w.max())) if w.size else 1.0


def characteristic_roots(problem: ModalProblem, A_bar: np.ndarray) -> np.ndarray:
    """The 4n_m finite roots of det E_p(r) = 0 (3.17), from the companion pencil.

    E_p(r) of (3.15)–(3.16) (see :func:`operator_coefficients`) is linearised as
    a block-companion pencil in the scaled variable r/s, s = √(ω_min ω_max);
    its 4n_c infinite eigenvalues are discarded.

    Parameters
    ----------
    problem : ModalProblem
    A_bar : (n_c, n_m) array
        Normalised constraints Ā (3.3); empty (0, n_m) for n_m = n_a.

    Returns
    -------
    (4n_m,) complex array
        The roots r_l = ±α_k ± iβ_k of (3.18), in no particular order.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eqs. (3.15)–(3.18)
    """
    C = operator_coefficients(problem, A_bar)
    s = _scale(problem)
    L0, L1, _ = _companion(C, s)
    alpha, beta = la.eig(L0, L1, right=False, homogeneous_eigvals=True)
    finite = np.argsort(-np.abs(beta) / np.hypot(np.abs(alpha), np.abs(beta)))[: 4 * problem.n_modes]
    return s * alpha[finite] / beta[finite]


def operator_route(problem: ModalProblem, A_bar: np.ndarray, B_a_bar: np.ndarray) -> ControlLaw:
    """Route (a): the stable solutions of E_p(D)Y = 0 for every initial state.

    The stable deflating subspace Z_s of the companion pencil (ordered QZ,
    left half-plane first) spans all decaying solutions: Y⁽ᵏ⁾(t) = s^k Z_k w(t),
    ẇ = S w with S = T_ss⁻¹ A_ss.  The 2n_m initial conditions fix w(0); the
    control F_a = B̄a U_a, U = η̈ + Δη̇ + Ωη (3.4), is then linear in the state,
    which gives the gains of (A.5) independently of the initial conditions.

    Parameters
    ----------
    problem : ModalProblem
    A_bar : (n_c, n_m) array
        Normalised constraints Ā (3.3); empty (0, n_m) for n_m = n_a.
    B_a_bar : (n_a, n_a) array
        Pseudo-transfer matrix B̄a (3.4).

    Returns
    -------
    ControlLaw
        ``route="operator"``; ``accuracy`` is the largest relative residual
        ‖E_p(r)y‖ over the stable roots.

    Raises
    ------
    ControlError
        A root lies on the imaginary axis (:func:`check_solvable`), or the
        pencil does not have exactly 2n_m stable roots.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eqs. (3.15)–(3.20); §3.2.1, eq. (3.4); Appendix B, eqs. (A.2), (A.5a), (A.5b)
    """
    check_solvable(problem)
    n, n_a = problem.n_modes, problem.n_actuators
    nt = n + A_bar.shape[0]
    C = operator_coefficients(problem, A_bar)
    s = _scale(problem)
    L0, L1, Cs = _companion(C, s)
    select = _stable_finite(4 * n)
    AA, BB, alpha, beta, Qz, Zz = la.ordqz(L0, L1, sort=select, output="complex")
    k = 2 * n
    n_stable = int(np.sum(select(alpha, beta)))
    if n_stable != k:
        raise ControlError(f"the operator E_p has {n_stable} stable roots, expected 2n_m = {k}")
    Zs = Zz[:, :k]
    S = la.solve_triangular(BB[:k, :k], AA[:k, :k]) * s       # ẇ = S w in unscaled time
    blocks = [Zs[j * nt:j * nt + n] * s**j for j in range(3)]  # η, η̇, η̈ in terms of w
    Vx = np.vstack([blocks[0], blocks[1]])                    # x = Vx w
    U = blocks[2] + problem.Delta @ blocks[1] + np.diag(problem.omega**2) @ blocks[0]
    Fw = B_a_bar @ U[:n_a]                                    # F_a = Fw w
    gains = -np.real(la.solve(Vx.T, Fw.T).T)                  # F_a = −gains x
    modal_gains = -np.real(la.solve(Vx.T, U.T).T)             # U = −modal_gains x
    A_cl = np.real(la.solve(Vx.T, (Vx @ S).T).T)             # Vx S Vx⁻¹
    poles = np.diag(AA[:k, :k]) / np.diag(BB[:k, :k]) * s
    # accuracy: relative residual of E_p(r_k) y_k over the stable eigenvectors
    res = []
    for r, y in zip(poles, _eigvecs(Zs, AA[:k, :k], BB[:k, :k], nt)):
        E = sum(c * (r / s) ** j for j, c in enumerate(Cs))
        res.append(np.linalg.norm(E @ y) / (sum(np.linalg.norm(c) * abs(r / s) ** j for j, c in enumerate(Cs))
                                           * np.linalg.norm(y)))
    return ControlLaw("operator", A_cl, gains, modal_gains, poles, float(max(res)))


def _stable_finite(n_finite: int):
    """Selector for ordqz: the stable ones among the ``n_finite`` most finite eigenvalues.

    The pencil has exactly 4n_m finite eigenvalues and 4n_c infinite ones; in
    floating point the infinite ones can surface as huge finite numbers, so they
    are told apart by rank of |β|/|(α, β)|, not by a threshold.
    """
    def select(alpha, beta):
        alpha, beta = np.asarray(alpha), np.asarray(beta)
        finiteness = np.abs(beta) / np.maximum(np.hypot(np.abs(alpha), np.abs(beta)), 1e-300)
        finite = np.zeros(len(alpha), bool)
        finite[np.argsort(-finiteness, kind="stable")[:n_finite]] = True
        with np.errstate(divide="ignore", invalid="ignore"):
            lam = alpha / beta
        return finite & (lam.real < 0)
    return select


def _eigvecs(Zs, AA, BB, nt):
    """First blocks (y) of the eigenvectors of the triangular pencil's stable part."""
    k = AA.shape[0]
    vecs = []
    for i in range(k):
        lam_a, lam_b = AA[i, i], BB[i, i]
        M = lam_b * AA[: i + 1, : i + 1] - lam_a * BB[: i + 1, : i + 1]
        v = np.zeros(i + 1, complex)
        v[i] = 1.0
        if i:
            v[:i] = la.solve_triangular(M[:i, :i], -M[:i, i]) if np.all(np.abs(np.diag(M[:i, :i])) > 0) else 0.0
        full = np.zeros(k, complex)
        full[: i + 1] = v
        vecs.append((Zs @ full)[:nt])
    return vecs


# -- evaluating a solution ------------------------------------------------------------
@dataclass(frozen=True)
class Pole:
    mode: int          # 1-based index of the mode it belongs to (eigenvector participation)
    alpha: float       # −Re > 0
    beta: float        # |Im|

    @property
    def settling_time(self) -> float:
        """3 %-settling time 3.5/α (e^−3.5 ≈ 0.03, §3.3.3); inf for a pole that does not decay."""
        return 3.5 / self.alpha if self.alpha > 0 else float("inf")


def assign_poles(A_cl: np.ndarray) -> list[Pole]:
    """One entry per conjugate pair or real pole, assigned to modes, in mode order.

    Each closed-loop pole λ = −α ± iβ is the root (3.18) of the k-th controlled
    mode: β its frequency, α its active damping, 3.5/α its 3 %-settling time.
    Participation of mode i in an eigenvector v: |η_i| (η̇_i = λη_i carries the
    same information).  With exactly one entry per mode the assignment is
    one-to-one (Hungarian method), otherwise each entry takes its largest.

    Parameters
    ----------
    A_cl : (2n_m, 2n_m) array
        Closed-loop matrix for x = (η, η̇).

    Returns
    -------
    list of Pole
        Sorted by (mode, α).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eqs. (3.18), (3.20)
    """
    from scipy.optimize import linear_sum_assignment

    n = A_cl.shape[0] // 2
    lam, V = la.eig(A_cl)
    tol = 1e-9 * max(np.abs(lam).max(), 1.0)
    keep = [k for k in range(2 * n) if lam[k].imag > tol or abs(lam[k].imag) <= tol]
    lam, V = lam[keep], V[:n, keep]
    part = np.abs(V) / np.maximum(np.abs(V).sum(axis=0), 1e-300)       # (n, entries)
    if len(keep) == n:
        rows, cols = linear_sum_assignment(-part.T)
        mode = np.empty(n, int)
        mode[rows] = cols
    else:
        mode = np.argmax(part, axis=0)
    poles = [Pole(int(m) + 1, float(-l.real), float(abs(l.imag))) for m, l in zip(mode, lam)]
    return sorted(poles, key=lambda p: (p.mode, p.alpha))


@dataclass(frozen=True, eq=False)
class Flow:
    """x(t) = exp(A_cl t) x0 in closed form: Σ_k V_k c_k e^{λ_k t}, or expm if A_cl is defective.

    For a diagonalisable closed loop this is the decaying solution (3.20) of
    the control stage, with V the eigenvectors of A_cl and c = V⁻¹x0 fixed by
    the initial conditions (3.6a); ``diagonal`` is False (and ``states`` uses
    expm) when cond(V) ≥ 1e8.

    Parameters
    ----------
    A : (2n_m, 2n_m) array
        Closed-loop matrix A_cl for x = (η, η̇).
    x0 : (2n_m,) array
        Initial state (η(0), η̇(0)).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.1, eq. (3.6a); §3.3.3, eq. (3.20)
    """

    A: np.ndarray
    x0: np.ndarray
    lam: np.ndarray = field(init=False)
    V: np.ndarray = field(init=False)
    c: np.ndarray = field(init=False)
    diagonal: bool = field(init=False)

    def __post_init__(self):
        lam, V = la.eig(self.A)
        ok = np.linalg.cond(V) < 1e8
        object.__setattr__(self, "lam", lam)
        object.__setattr__(self, "V", V)
        object.__setattr__(self, "c", la.solve(V, self.x0.astype(complex)) if ok else None)
        object.__setattr__(self, "diagonal", bool(ok))

    def states(self, t) -> np.ndarray:
        """(len(t), 2n_m)"""
        t = np.atleast_1d(np.asarray(t, float))
        if self.diagonal:
            return np.real(np.exp(np.outer(t, self.lam)) * self.c @ self.V.T)
        return np.einsum("tij,j->ti", la.expm(t[:, None, None] * self.A[None]), self.x0)

    def linear(self, C: np.ndarray):
        """Coefficients a (rows of C·x) and rates: (C x)(t) = Re Σ_k a_k e^{λ_k t}; None if defective."""
        if not self.diagonal:
            return None
        return (C @ self.V) * self.c, self.lam


def output_settling_time(flow: Flow, row: np.ndarray, level: float = 0.03) -> float | None:
    """The last time the output y(t) = row · x(t) leaves the band |y| ≤ level · max|y|.

    This is how a settling time is read off a trajectory plot ("x reaches 3 %"), as the
    thesis does for the gantry's trolley (§4.4: 3.5 s printed, 3.51 s here) — the other
    convention is the slowest pole's 3.5/α (:attr:`Pole.settling_time`).  Both are
    reported where they differ.  y(t) = Re Σ_k a_k e^{λ_k t} in closed form, sampled over
    ten slowest time constants at 20 points per period of the fastest pole; the last
    crossing is refined by bisection.

    Returns
    -------
    float or None
        None for an output that does not move.
    """
    lam = flow.lam
    alpha_min = max(-float(lam.real.max()), 1e-12)
    t_max = min(10.0 * 3.5 / alpha_min, 1e6)
    lin = flow.linear(np.atleast_2d(row))
    if lin is None:                                           # defective: sample the states
        y_of = lambda t: flow.states(t) @ row
    else:
        a, rates = lin[0][0], lin[1]
        y_of = lambda t: np.real(np.exp(np.outer(np.atleast_1d(t), rates)) @ a)
    n = int(min(200_001, max(2001, 20 * float(np.abs(lam.imag).max(initial=0.0)) * t_max / (2 * np.pi))))
    t = np.linspace(0.0, t_max, n)
    y = y_of(t)
    peak = float(np.abs(y).max())
    if not peak > 0:
        return None
    band = level * peak
    out = np.flatnonzero(np.abs(y) > band)
    if not len(out) or out[-1] == len(t) - 1:
        return 0.0 if not len(out) else float(t_max)
    lo, hi = t[out[-1]], t[out[-1] + 1]
    for _ in range(50):                          # bisection to the last crossing
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(float(y_of(mid)[0])) > band else (lo, mid)
    return 0.5 * (lo + hi)


def damped_sinusoids(flow: Flow, C: np.ndarray, poles: list[Pole]):
    """Coefficients of the form (3.20): row j of C·x(t) = Σ_k e^{−α_k t}(c¹_kj sin β_k t + c²_kj cos β_k t).

    Returns an array (rows, len(poles), 2) of (c¹, c²), in the order of ``poles``
    (real poles have c¹ = 0).  Only for a diagonalisable closed loop.
    """
    lin = flow.linear(C)
    if lin is None:
        raise ControlError("the closed loop has repeated (defective) roots: the form (3.20) does not apply")
    a, lam = lin
    out = np.zeros((C.shape[0], len(poles), 2))
    for k, p in enumerate(poles):
        target = complex(-p.alpha, p.beta)
        j = int(np.argmin(np.abs(lam - target)))
        if p.beta > 0:
            out[:, k] = np.stack([-2 * a[:, j].imag, 2 * a[:, j].real], axis=-1)
        else:
            out[:, k, 1] = a[:, j].real
    return out


def peak_abs(flow: Flow, C: np.ndarray, t_min_span: float = 0.0):
    """max_t≥0 |(C x)(t)| per row of C, and where: sampled until the decay envelope
    falls below the peak found, then refined by a bounded scalar search.

    Used for the peak actuator forces (C = −gains, F_a = −gains·x) and peak
    responses of the closed-loop solution (3.20).

    Parameters
    ----------
    flow : Flow
        The closed-loop trajectory x(t).
    C : (n_rows, 2n_m) array
        Output rows on x = (η, η̇).
    t_min_span : float
        Sample at least up to this time [s] (still capped at PEAK_SEARCH_SAMPLES steps).

    Returns
    -------
    peaks, times : (n_rows,) arrays
        max |(C x)(t)| and the time [s] where it occurs.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eq. (3.20)
    """
    from scipy.optimize import minimize_scalar

    lam = flow.lam
    rate = max(np.abs(lam).max(), 1e-12)
    dt = 0.1 / rate
    alpha_min = max(-lam.real.max(), 1e-12)
    t_cap = min(max(50.0 / alpha_min, t_min_span), dt * PEAK_SEARCH_SAMPLES)
    lin = flow.linear(C)
    best = np.zeros(C.shape[0])
    when = np.zeros(C.shape[0])
    t0, chunk = 0.0, 8192
    while t0 <= t_cap:
        t = t0 + dt * np.arange(chunk)
        y = np.abs(flow.states(t) @ C.T)                          # (chunk, rows)
        i = np.argmax(y, axis=0)
        better = y[i, np.arange(C.shape[0])] > best
        best = np.where(better, y[i, np.arange(C.shape[0])], best)
        when = np.where(better, t[i], when)
        t0 = t[-1] + dt
        if lin is not None:
            a, _ = lin
            envelope = (np.abs(a) * np.exp(lam.real * t0)).sum(axis=1)
            if np.all(envelope < best):
                break
    for j in range(C.shape[0]):
        lo, hi = max(when[j] - dt, 0.0), when[j] + dt
        f = lambda tt: -abs(float(flow.states([tt])[0] @ C[j]))
        r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * max(hi, 1.0)})
        if -r.fun > best[j]:
            best[j], when[j] = -r.fun, r.x
    return best, when


def pole_mismatch(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative distance between two pole sets, matched one-to-one."""
    from scipy.optimize import linear_sum_assignment

    d = np.abs(a[:, None] - b[None, :]) / np.maximum(np.abs(b)[None, :], 1e-300)
    rows, cols = linear_sum_assignment(d)
    return float(d[rows, cols].max())


def cost(problem: ModalProblem, law: ControlLaw, x0: np.ndarray) -> float:
    """J of (3.7) = ½ x0ᵀ P x0 with the Riccati solution P (route b), or with the solution X of
    the closed-loop Lyapunov equation A_clᵀX + XA_cl + Q + U_gᵀ R U_g = 0 (route a), where
    U = −U_g x is formed without the (possibly huge) actuator gains.

    Parameters
    ----------
    problem : ModalProblem
    law : ControlLaw
    x0 : (2n_m,) array
        Initial state (η(0), η̇(0)) of (3.6a).

    Returns
    -------
    float
        J = ½∫₀^∞ (ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.1, eqs. (3.6a), (3.7)
    """
    if law.riccati is not None:
        return float(0.5 * x0 @ law.riccati @ x0)
    return float(0.5 * x0 @ lyapunov_cost_matrix(problem, law) @ x0)


def lyapunov_cost_matrix(problem: ModalProblem, law: ControlLaw) -> np.ndarray:
    Ug = law.modal_gains
    Qcl = problem.state_weight + Ug.T @ (problem.R[:, None] * Ug)
    X = la.solve_continuous_lyapunov(law.closed_loop.T, -Qcl)
    return 0.5 * (X + X.T)


def modal_sensor_matrix(Cd: np.ndarray, Cv: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """C̃ = [C_dΦ 0; 0 C_vΦ] of (A.1) on x = (η, η̇): position sensors y = C_d q, then velocity sensors y = C_v q̇.

    Parameters
    ----------
    Cd, Cv : (n_sd, n_dof) and (n_sv, n_dof) arrays
        Sensor rows over the DOFs.
    phi : (n_dof, n) array
        Mode shapes Φ of the modal state.

    Returns
    -------
    (n_sd + n_sv, 2n) array

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), Appendix B, eq. (A.1)
    """
    return la.block_diag(Cd @ phi, Cv @ phi)


def observability(C_tilde: np.ndarray, gains: np.ndarray, rtol: float = RANK_RTOL):
    """Sensor gains G of (A.7), G = [g_d g_v] C̃⁺, when C̃ (n_s × 2n_m) has full column rank.

    With y = C̃ N, N = (η, η̇) (A.1), the state is N = (C̃ᵀC̃)⁻¹C̃ᵀy (A.6) and
    F_a = −Gy (3.22) reproduces F_a = −[g_d g_v] N (A.2) with
    G = [g_d g_v](C̃ᵀC̃)⁻¹C̃ᵀ (A.7).  (A.6) exists only if C̃ has rank 2n_m.

    Parameters
    ----------
    C_tilde : (n_s, 2n_m) array
        Modal observability matrix C̃ = [C_dΦ C_vΦ] (A.1).
    gains : (n_a, 2n_m) array
        [g_d g_v] of the control law.
    rtol : float
        Relative tolerance of the rank test.

    Returns
    -------
    G : (n_a, n_s) array or None
        None when the sensors do not observe every modal state.
    rank : int
        Rank of C̃.
    cond : float or None
        Condition number σ_max/σ_min of C̃ (None when rank-deficient).
    diagnostic : str or None
        Why G is undefined.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.4, eq. (3.22); Appendix B, eqs. (A.1), (A.2), (A.6), (A.7)
    """
    s = la.svdvals(C_tilde)
    k = C_tilde.shape[1]
    rank = relative_rank(C_tilde, rtol, normalise_columns=False)
    if rank < k:
        return None, rank, None, (f"sensors observe rank {rank} of the {k} modal states: (C̃ᵀC̃)⁻¹ of (A.6) does not "
                                  "exist, constant output-feedback gains G are undefined (add sensors)")
    G = la.lstsq(C_tilde.T, gains.T)[0].T if C_tilde.shape[0] == k else gains @ la.pinv(C_tilde)
    return G, rank, float(s[0] / s[k - 1]), None
