"""Convex-relaxation certificate for the best achievable κ.

|det B̂_top(S)|² = det(Σ_{i∈S} b_i b_iᵀ), b_i ∈ R^{n_a} the first n_a modal
rows of candidate i (Cauchy–Binet for a square B̂_top).  Relaxing the set to
weights 0 ≤ z ≤ 1, Σz = n_a gives the concave problem

    t* = max f(z),  f(z) = log det X(z),  X(z) = Σ z_i b_i b_iᵀ,

with t* ≥ max_S log|det B̂_top(S)|², hence κ(S) = 1/|det B̂_top(S)| ≥ exp(−t*/2)
for every set S: a lower bound on κ.

**Dual certificate.**  log det is concave, so for *any* X ≻ 0 (d × d, d = n_a)
and every Y ≻ 0, log det Y ≤ log det X + tr(X⁻¹Y) − d.  With Y = X(z) and
tr(X⁻¹X(z)) = Σ z_i ℓ_i, ℓ_i = b_iᵀX⁻¹b_i (the leverages), the maximum over the
feasible z is the sum of the n_a largest ℓ_i, so

    t* ≤ U(X) = log det X − d + Σ_{n_a largest} ℓ_i.

U(X) − f(z) is the Frank–Wolfe duality gap at X = X(z): the bound holds for any
weights, and the barrier method (:func:`_barrier_weights`) only makes it tight.  No
solver tolerance enters; a relative margin of ``DUAL_MARGIN`` covers rounding.
The same problem solved by cvxpy + Clarabel (``method="cvxpy"``) is the
reference route the tests compare with.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..tolerances import TINY

__all__ = ["KappaBound", "kappa_lower_bound", "relaxation_weights", "dual_bound"]

DUAL_MARGIN = 1e-9       # relative widening of U(X) for rounding in log det and the leverages
GAP_RTOL = 1e-6          # the relaxation is solved when U − f ≤ GAP_RTOL·max(1, |f|)
AT_BOUND = 1e-10         # a relaxed weight this close to 0 or 1 is fixed there
MAX_ITER = 300          # Newton steps of the barrier method
DECREMENT_TOL = 1e-12    # a Newton decrement below this: centred for μ (μ is lowered).  The gap left by a decrement δ
                         # is ~√δ (δ ~ spread² of the leverages): 1e-9 left 7e-6 on a 12 × 6 case (GAP_RTOL 1e-6);
                         # 1e-16 is below rounding and stalls


@dataclass(frozen=True)
class KappaBound:
    kappa_bound: float | None
    status: str                      # optimal | optimal_inaccurate (a valid bound, gap above GAP_RTOL) | why none
    weights: np.ndarray | None = None
    gap: float | None = None         # duality gap U − f of the relaxation (the certificate's slack)


def dual_bound(W: np.ndarray, r: int, X: np.ndarray) -> float:
    """U(X) = log det X − d + (sum of the r largest w_iᵀX⁻¹w_i) ≥ max log det(Σ z_i w_i w_iᵀ),
    0 ≤ z ≤ 1, Σz = r, for any positive definite X (d × d).  See the module docstring."""
    L = np.linalg.cholesky(X)
    T = np.linalg.solve(L, W.T)
    lev = np.einsum("ij,ij->j", T, T)
    top = np.partition(lev, len(lev) - r)[len(lev) - r:] if len(lev) > r else lev
    return float(2 * np.log(np.diag(L)).sum() - X.shape[0] + top.sum())


def relaxation_weights(W: np.ndarray, r: int, iters: int = 60, z0: np.ndarray | None = None) -> np.ndarray:
    """Approximate weights z of the relaxation max log det(Σ z_j w_j w_jᵀ), 0 ≤ z ≤ 1, Σ z = r
    (Frank–Wolfe: the linear step takes the r largest leverages w_jᵀ X⁻¹ w_j, exact line search).

    Branch and bound uses only the matrix Σ z_j w_j w_jᵀ, as the metric of a bound valid for
    *any* positive definite matrix, so there the weights need not be optimal.

    Parameters
    ----------
    W : ndarray, (m, d)
        Candidate vectors (rows), in a space where the sets of r of them have volume.
    r : int
        Set size.
    iters : int
        Frank–Wolfe steps at most.
    z0 : ndarray, optional
        Starting weights (scaled and capped to the feasible set).

    Returns
    -------
    ndarray, (m,)
    """
    m, d = W.shape
    if m <= r:
        return np.ones(m)
    z = np.full(m, r / m) if z0 is None else _feasible(z0, r)
    ridge = 1e-9 * float(np.einsum("ij,ij->", W, W)) / max(d, 1)
    for _ in range(iters):
        X = (W.T * z) @ W + ridge * np.eye(d)
        try:
            Lc = np.linalg.cholesky(X)
        except np.linalg.LinAlgError:
            break
        T = np.linalg.solve(Lc, W.T)
        lev = np.einsum("ij,ij->j", T, T)
        top = np.argpartition(-lev, r - 1)[:r]
        s = np.zeros(m)
        s[top] = 1.0
        # f(γ) = Σ log(1 + γ μ), μ the eigenvalues of X^{-1/2} (S − X) X^{-1/2}
        S = (W.T * s) @ W
        A = np.linalg.solve(Lc, np.linalg.solve(Lc, S - X + ridge * np.eye(d)).T)
        mu = np.linalg.eigvalsh((A + A.T) / 2)
        lo, hi = 0.0, 1.0
        if np.sum(mu) <= 0:                      # f'(0) ≤ 0: no ascent along the vertex
            break
        for _ in range(40):                      # f is concave: bisect f'(γ) = Σ μ/(1+γμ) = 0
            g = 0.5 * (lo + hi)
            if np.sum(mu / (1 + g * mu)) > 0:
                lo = g
            else:
                hi = g
        z = (1 - lo) * z + lo * s
        if lo < 1e-6:                            # stalled steps
            break
    return z


def _feasible(z: np.ndarray, r: int) -> np.ndarray:
    """Scale z ≥ 0 to Σ z = r with z ≤ 1 (water-filling by a few rescalings)."""
    z = np.maximum(np.asarray(z, float), 0.0) + 1e-12
    for _ in range(20):
        z = np.minimum(z * (r / z.sum()), 1.0)
        if z.sum() >= r * (1 - 1e-9):
            break
    return z


def kappa_lower_bound(b: np.ndarray, n_a: int, method: str = "barrier") -> KappaBound:
    """Lower bound on κ = 1/|det B̂_top(S)| (3.5b) over every set S of n_a candidates.

    Relaxes the set to weights 0 ≤ z ≤ 1, Σz = n_a and bounds t* = max log det(Σ z_i b_i b_iᵀ)
    (b_i the first n_a entries of row i) from above; returns exp(−U/2) for the upper bound U ≥ t*.

    Parameters
    ----------
    b : (n_cand, n_m) array
        Modal participation rows of the candidates (column of B̂ = ΦᵀB per candidate).
    n_a : int
        Number of actuators in a set.
    method : {"barrier", "cvxpy"}
        ``"barrier"`` (default, numpy only): U is the dual certificate of the module
        docstring at the weights of :func:`_barrier_weights`, valid at any weights.  ``"cvxpy"``: the
        relaxation solved by cvxpy + Clarabel, U = t* widened by 1e-6 relative for the
        solver tolerance (the reference route).

    Returns
    -------
    KappaBound
        ``kappa_bound`` None (with the reason in ``status``) when the candidates
        see none of the first modes or the solver fails; ``weights`` the relaxed z.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.2, eq. (3.5b)
    """
    top = np.asarray(b[:, :n_a], float)                     # (n_cand, n_a)
    scale = np.abs(top).max() if top.size else 0.0
    if not scale > 0:
        return KappaBound(None, "the candidates see none of the first modes")
    T = top / scale                                          # conditioning; det scales by scale^(2 n_a)
    if method == "cvxpy":
        return _cvxpy_bound(T, n_a, scale)
    if method != "barrier":
        raise InputError("method", f"unknown κ bound method {method!r} (barrier, cvxpy)")
    m = len(T)
    if m < n_a:
        return KappaBound(None, "infeasible: fewer candidates than actuators")
    if np.linalg.matrix_rank(T) < n_a:
        return KappaBound(None, "the candidates span fewer than n_a directions: every set is degenerate")
    try:
        z = np.ones(m) if m == n_a else _barrier_weights(T, n_a)
        X = (T.T * z) @ T
        U = dual_bound(T, n_a, X)
    except np.linalg.LinAlgError:
        # nearly dependent candidates: X(z) is singular to working precision.  U(X) bounds t* for
        # any X ≻ 0, so the uniform weights plus a ridge still certify (a weak but valid bound)
        z = np.full(m, n_a / m)
        X = (T.T * z) @ T
        U = dual_bound(T, n_a, X + 1e-9 * max(float(np.trace(X)), TINY) / n_a * np.eye(n_a))
    f = float(np.linalg.slogdet(X)[1])
    gap = max(U - f, 0.0)
    U += DUAL_MARGIN * max(1.0, abs(U))
    status = "optimal" if gap <= GAP_RTOL * max(1.0, abs(f)) else "optimal_inaccurate"
    return KappaBound(float(np.exp(-(U + 2 * n_a * np.log(scale)) / 2)), status, z, float(gap))


def _barrier_weights(W: np.ndarray, r: int) -> np.ndarray:
    """z maximising log det X(z) + μ Σ log z_i(1 − z_i), Σz = r, for μ → 0 (a primal barrier method).

    The Hessian of log det X(z) is −(K∘K), K = W X⁻¹ Wᵀ, of rank p = d(d+1)/2:
    K∘K = V Vᵀ with V_i the symmetric outer product u_i u_iᵀ (u_i = L⁻¹w_i) as a
    vector.  A Newton step with the constraint Σ Δ = 0 then costs O(m p²) by the
    Woodbury identity.  A weight within AT_BOUND of 0 or 1 is fixed there (floating
    point cannot follow it further).  Stops when the dual certificate's gap
    Σ_top ℓ − d is below GAP_RTOL (relative), or at MAX_ITER Newton steps; any z
    gives a valid bound.
    """
    m, d = W.shape
    iu = np.triu_indices(d)
    sym = np.where(iu[0] == iu[1], 1.0, np.sqrt(2.0))
    z, mu = np.full(m, r / m), 1.0
    free = np.ones(m, bool)

    def phi(zz, mu):
        sign, logdet = np.linalg.slogdet((W.T * zz) @ W)
        zf = zz[free]
        return logdet + mu * np.sum(np.log(zf) + np.log1p(-zf)) if sign > 0 else -np.inf

    for _ in range(MAX_ITER):
        L = np.linalg.cholesky((W.T * z) @ W)
        Uw = np.linalg.solve(L, W.T).T                          # rows u_i = L⁻¹ w_i
        lev = np.einsum("ij,ij->i", Uw, Uw)
        f = 2 * np.log(np.diag(L)).sum()
        if np.partition(lev, m - r)[m - r:].sum() - d <= GAP_RTOL * max(1.0, abs(f)) or not free.any():
            break
        zf = np.where(free, z, 0.5)
        g = np.where(free, lev + mu * (1 / zf - 1 / (1 - zf)), 0.0)
        # barrier curvature, floored (a proximal term) where the log-det curvature is only rank p
        Dinv = np.where(free, 1 / np.maximum(mu * (1 / zf**2 + 1 / (1 - zf) ** 2), 1e-12 * lev.max() ** 2), 0.0)
        V = (Uw[:, iu[0]] * Uw[:, iu[1]]) * sym                 # K∘K = V Vᵀ
        S = np.eye(len(sym)) + V.T @ (Dinv[:, None] * V)

        def solve(y):                                           # (D + V Vᵀ)⁻¹ y by Woodbury, free weights
            Dy = Dinv[:, None] * y
            return Dy - Dinv[:, None] * (V @ np.linalg.solve(S, V.T @ Dy))

        Mg, M1 = solve(np.column_stack([g, free.astype(float)])).T
        step = Mg - (Mg.sum() / M1.sum()) * M1                  # Newton direction with Σ step = 0
        decrement = float(step @ g)
        if decrement <= DECREMENT_TOL:                          # centred for this μ: follow the path
            mu *= 0.1
            continue
        with np.errstate(divide="ignore", invalid="ignore"):   # the largest step inside 0 < z < 1
            room = np.where(step < 0, -z / step, np.where(step > 0, (1 - z) / step, np.inf))
        alpha = min(1.0, 0.99 * float(room[free].min()))
        base = phi(z, mu)
        while alpha > 1e-12 and phi(z + alpha * step, mu) < base + 0.25 * alpha * decrement:
            alpha *= 0.5
        if alpha <= 1e-12:
            break
        z = z + alpha * step
        low, high = free & (z < AT_BOUND), free & (z > 1 - AT_BOUND)
        z[low], z[high] = 0.0, 1.0
        free &= ~(low | high)
    return z


def _cvxpy_bound(T: np.ndarray, n_a: int, scale: float) -> KappaBound:
    import cvxpy as cp

    z = cp.Variable(len(T))
    gram = T.T @ cp.diag(z) @ T
    prob = cp.Problem(cp.Maximize(cp.log_det((gram + gram.T) / 2)), [cp.sum(z) == n_a, z >= 0, z <= 1])
    try:
        with warnings.catch_warnings():      # "may be inaccurate" is reported through the status instead
            warnings.simplefilter("ignore", UserWarning)
            prob.solve(solver=cp.CLARABEL)
    except cp.error.SolverError as err:                      # pragma: no cover - solver failure is reported
        return KappaBound(None, f"solver error: {err}")
    if prob.status not in ("optimal", "optimal_inaccurate") or prob.value is None or not np.isfinite(prob.value):
        return KappaBound(None, prob.status)
    # the solver's optimum is accurate to its tolerance (~1e-8); widen t by 1e-6 so the bound stays a bound
    t = prob.value + 1e-6 * max(1.0, abs(prob.value)) + 2 * n_a * np.log(scale)
    return KappaBound(float(np.exp(-t / 2)), prob.status, np.asarray(z.value))
