r"""Route (a) of the control stage, the thesis' route: the operator E_p(D) of (3.15)–(3.16).

The stationarity conditions of (3.7) under ĀU = 0 (3.2) are E_p(D)Y = 0 for
Y = (η, ν), ν the n_c multipliers of the constraints, with the matrix polynomial

.. math:: E_p(r) = \sum_{j=0}^{4} C_j r^j =
          \begin{bmatrix} (r² − Δr + Ω) R (r² + Δr + Ω) + Q_d − Q_v r² & (r² − Δr + Ω)Āᵀ \\
                          Ā(r² + Δr + Ω) & 0 \end{bmatrix}

(:func:`operator_coefficients`), whose 4n_m finite characteristic roots (3.17)
come in pairs ±r (3.18).  E_p(r) is linearised as a block-companion pencil
L₀z = ρL₁z, z = (y, ρy, ρ²y, ρ³y), in the scaled variable ρ = r/s,
s = √(ω_min ω_max) (:func:`characteristic_roots`), and its stable deflating
subspace is computed by an ordered QZ decomposition, which covers repeated and
real roots where the form (3.19) does not apply.  The roots are never taken from
an expanded scalar polynomial.  The stable subspace spans every decaying
solution; the 2n_m initial conditions fix it, and F_a = B̄a U_a (3.4) is then
linear in the state, which gives the gains of (A.5) (:func:`operator_route`).

Derivation note (the sign of Δ in (3.16b)/(3.16c)).  The Euler–Lagrange
equations of L = ½(ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) + νᵀĀU with U = (D² + ΔD + Ω)η give
(D² − ΔD + Ω)(RU + Āᵀν) + (Qd − QvD²)η = 0: the multiplier term carries
(D² − ΔD + Ω)Āᵀ and the constraint ĀU = Ā(D² + ΔD + Ω)η = 0 carries +Δ, so
the Δ-signs printed in (3.16b) and (3.16c) are swapped with respect to
(3.13)–(3.14).  It does not matter in the thesis' examples, which have Δ = 0.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as la

from ..errors import ControlError
from .problem import ControlLaw, ModalProblem, check_solvable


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
