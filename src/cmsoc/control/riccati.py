r"""Route (b) of the control stage: the algebraic Riccati equation in w = R_b F_a.

With U = B̂F_a (2.9b) the problem (3.7) is an LQR in x = (η, η̇) and F_a.  With
B̂ = Q_b R_b (QR) and w = R_b F_a it reads ẋ = Ax + B_w w, B_w = [0; Q_b], with the
weight R_w = Q_bᵀRQ_b (:func:`~cmsoc.control.problem._orthonormal_input`), and

.. math:: AᵀP + PA − P B_w R_w^{-1} B_wᵀ P + Q = 0,   w = −K_w x,   K_w = R_w^{-1} B_wᵀ P.

The gains g = R_b⁻¹K_w (back-substitution) give F_a = −g x (A.2): an
ill-conditioned actuator set (huge κ) enters only through the triangular R_b, at
the end.  The relative residual of the Riccati equation is the law's ``accuracy``.
"""

from __future__ import annotations

import numpy as np
import scipy.linalg as la

from .problem import ControlLaw, ModalProblem, _orthonormal_input, check_size, check_solvable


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
    InputError
        The dense solution is estimated above ``RICCATI_TIME_LIMIT`` (:func:`check_size`): refused
        before any of it is computed.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.9b); §3.3.1, eq. (3.7); Appendix B, eq. (A.2)
    """
    check_size(problem)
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
