"""Convex-relaxation certificate for the best achievable κ.

|det B̂_top(S)|² = det(Σ_{i∈S} b_i b_iᵀ), b_i ∈ R^{n_a} the first n_a modal
rows of candidate i (Cauchy–Binet for a square B̂_top).  Relaxing the set to
weights 0 ≤ z ≤ 1, Σz = n_a gives the concave problem
t* = max log det(Σ z_i b_i b_iᵀ) ≥ max_S log|det B̂_top(S)|², hence
κ(S) = 1/|det B̂_top(S)| ≥ exp(−t*/2) for every set S: a lower bound on κ.
Solved with cvxpy and Clarabel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class KappaBound:
    kappa_bound: float | None
    status: str
    weights: np.ndarray | None = None


def kappa_lower_bound(b: np.ndarray, n_a: int) -> KappaBound:
    """Lower bound on κ = 1/|det B̂_top(S)| (3.5b) over every set S of n_a candidates.

    Solves t* = max log det(Σ z_i b_i b_iᵀ), 0 ≤ z ≤ 1, Σz = n_a (b_i the first
    n_a entries of row i) and returns exp(−t*/2) (t* widened by 1e-6 relative
    so the solver tolerance cannot break the bound).

    Parameters
    ----------
    b : (n_cand, n_m) array
        Modal participation rows of the candidates (column of B̂ = ΦᵀB per candidate).
    n_a : int
        Number of actuators in a set.

    Returns
    -------
    KappaBound
        ``kappa_bound`` None (with the reason in ``status``) when the candidates
        see none of the first modes or the solver fails; ``weights`` the relaxed z.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.2, eq. (3.5b)
    """
    import cvxpy as cp

    top = np.asarray(b[:, :n_a], float)                     # (n_cand, n_a)
    scale = np.abs(top).max()
    if not scale > 0:
        return KappaBound(None, "the candidates see none of the first modes")
    T = top / scale                                          # conditioning; det scales by scale^(2 n_a)
    z = cp.Variable(len(T))
    gram = T.T @ cp.diag(z) @ T
    prob = cp.Problem(cp.Maximize(cp.log_det((gram + gram.T) / 2)), [cp.sum(z) == n_a, z >= 0, z <= 1])
    try:
        prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as err:                      # pragma: no cover - solver failure is reported
        return KappaBound(None, f"solver error: {err}")
    if prob.status not in ("optimal", "optimal_inaccurate") or prob.value is None or not np.isfinite(prob.value):
        return KappaBound(None, prob.status)
    # the solver's optimum is accurate to its tolerance (~1e-8); widen t by 1e-6 so the bound stays a bound
    t = prob.value + 1e-6 * max(1.0, abs(prob.value)) + 2 * n_a * np.log(scale)
    return KappaBound(float(np.exp(-t / 2)), prob.status, np.asarray(z.value))
