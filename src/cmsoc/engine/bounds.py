"""Upper bounds for maximum-entropy sampling, each with a certificate valid at *any* iterate.

Problem on an n × n covariance C (PSD) and 0 < s < n:

    z(C, s) = max { ldet C[S, S] : S ⊆ N, |S| = s }.

Every bound below is a concave function φ of x ∈ P = {x ∈ [0, 1]ⁿ : Σ x = s} with φ(1_S) ≥ ldet C[S, S]
for every |S| = s, *and* a certificate that bounds max_P φ from any x (not only the optimum of the
relaxation).  So the bound reported for a node is valid however roughly the relaxation was solved;
the ascent only makes it tighter.

Concavity certificate (used for linx): for concave φ with supergradient g at x,

    φ(y) ≤ φ(x) + gᵀ(y − x)  ⇒  max_P φ ≤ φ(x) − gᵀx + T(g),   T(g) = max_{y∈P} gᵀy = Σ of the s largest g_i.

Forcing y_i = 0 (y_i = 1) in that max gives a bound on every set without (with) i — the dual-based
variable fixing: if the bound with y_i = 0 is below the incumbent, every better set contains i.

Factorization bound (DDFact; Nikolov 2015, Li & Xie 2024).  C = F Fᵀ, F n × d (rows f_i), and for a PSD
d × d matrix X with eigenvalues λ_1 ≥ … ≥ λ_d, Nikolov's

    Γ_s(X) = Σ_{i≤k} log λ_i + (s − k) log( (1/(s − k)) Σ_{i>k} λ_i ),

k ∈ {0, …, s−1} the unique index with λ_k > (1/(s−k)) Σ_{i>k} λ_i ≥ λ_{k+1} (λ_0 = +∞).  The relaxation
is max_P Γ_s(Fᵀ Diag(x) F); at x = 1_S, Fᵀ Diag(x) F = F_Sᵀ F_S has the nonzero eigenvalues of C[S, S], so
Γ_s = ldet C[S, S].

Dual certificate.  For any d × d Θ ≻ 0 and |S| = s, with G = F_S Θ^{1/2}:

    det C[S,S] = det(G Θ⁻¹ Gᵀ) ≤ det(G Gᵀ) · Π_{s largest} λ(Θ⁻¹)        (G Gᵀ)^{-1/2} G has orthonormal
                                                                          rows; Cauchy interlacing
    log det(G Gᵀ) ≤ s log( tr(G Gᵀ)/s )                                   (AM–GM on its eigenvalues)
    tr(G Gᵀ) = Σ_{i∈S} f_iᵀ Θ f_i ≤ T(g),    g_i = f_iᵀ Θ f_i,

so   z(C, s) ≤ D(Θ) = − Σ_{s smallest} log λ(Θ) + s log( T(g)/s ),   for every Θ ≻ 0.

From an iterate x take X = Fᵀ Diag(x) F = U Diag(λ) Uᵀ and Θ = U Diag(θ) Uᵀ with θ_i = 1/λ_i (i ≤ k),
θ_i = 1/δ (i > k), δ = (1/(s−k)) Σ_{i>k} λ_i (> 0: x has ≥ s positive entries and F has full column rank).
Since 1/λ_i < 1/δ for i ≤ k, the s smallest eigenvalues of Θ are 1/λ_1..1/λ_k and s − k copies of 1/δ, so
−Σ_{s smallest} log λ(Θ) = Γ_s(X), and g is a supergradient of Γ_s(Fᵀ Diag(·) F) at x with gᵀx = s.  Hence

    D(Θ) = Γ_s(X) + s log(T(g)/s)  ≤  Γ_s(X) − s + T(g)  (the concavity certificate),

equal to Γ_s(X) exactly when the s largest g_i sum to s (the KKT condition).  Fixing: T with y_i forced to 0
or 1 in the maximum bounds every set without / with i.

Complementary form: for C ≻ 0, ldet C[S, S] = ldet C + ldet C⁻¹[N∖S, N∖S] (Jacobi), so z(C, s) =
ldet C + z(C⁻¹, n − s) and DDFact on (C⁻¹, n − s) plus ldet C bounds z(C, s); its fixings swap (a forced
member of N∖S is an excluded index).

linx (Anstreicher 2020): for γ > 0,  φ_γ(x) = ½ [ ldet(γ C Diag(x) C + Diag(1 − x)) − s log γ ], concave,
and at x = 1_S, det(γ C_{·S} C_{S·} + I_{N∖S}) = γ^s det(C[S,S])², so φ_γ(1_S) = ldet C[S,S].  Its bound is
the concavity certificate above (supergradient g_i = ½ [γ c_iᵀ M⁻¹ c_i − (M⁻¹)_ii], M the matrix inside).

All bounds are computed on C + δI (δ a few ulps of λ_max), which dominates C, so they bound C's sets too
and F has full rank even when C is singular.
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["gamma_s", "topsum_fix", "DDFact", "Linx", "project_capped_simplex"]


def project_capped_simplex(v: np.ndarray, s: float) -> np.ndarray:
    """Euclidean projection of v onto {y ∈ [0, 1]ⁿ : Σ y = s}: y = clip(v − τ, 0, 1), τ found exactly on the
    piecewise-linear h(τ) = Σ clip(v − τ, 0, 1) between its sorted breakpoints v_i and v_i − 1."""
    v = np.asarray(v, float)
    bp = np.sort(np.concatenate((v, v - 1.0)))
    h = np.clip(v[None, :] - bp[:, None], 0.0, 1.0).sum(axis=1)      # decreasing in τ
    j = int(np.searchsorted(-h, -s, side="left"))                    # first breakpoint with h ≤ s
    if j <= 0:
        tau = bp[0]
    elif j >= bp.size:
        tau = bp[-1]
    else:
        h0, h1 = h[j - 1], h[j]
        tau = bp[j] if h0 == h1 else bp[j - 1] + (h0 - s) * (bp[j] - bp[j - 1]) / (h0 - h1)
    y = np.clip(v - tau, 0.0, 1.0)
    r = s - y.sum()
    free = (y > 0) & (y < 1)
    if free.any() and abs(r) > 0:
        y[free] += r / free.sum()
        np.clip(y, 0.0, 1.0, out=y)
    return y


def gamma_s(lam: np.ndarray, s: int) -> tuple[float, int, float]:
    """Nikolov's Γ_s on descending eigenvalues ``lam``: (value, k, δ)."""
    lam = np.maximum(lam, 0.0)
    suf = np.cumsum(lam[::-1])[::-1]           # suf[k] = Σ_{i ≥ k} lam[i] (0-based)
    ks = np.arange(s)
    deltas = suf[:s] / (s - ks)
    upper = np.concatenate(([np.inf], lam[: s - 1]))
    ok = (upper > deltas) & (deltas >= lam[:s])
    k = int(np.argmax(ok)) if ok.any() else s - 1
    delta = float(deltas[k])
    if delta <= 0.0:
        return -math.inf, k, delta
    val = float(np.sum(np.log(lam[:k]))) + (s - k) * math.log(delta)
    return val, k, delta


def topsum_fix(g: np.ndarray, s: int) -> tuple[float, np.ndarray, np.ndarray]:
    """T = Σ of the s largest g; and per i, T with y_i forced to 0 and to 1."""
    n = g.size
    order = np.argsort(-g)
    T = float(g[order[:s]].sum())
    g_s = g[order[s - 1]]                      # smallest in the top s
    g_next = g[order[s]] if s < n else -np.inf
    intop = np.zeros(n, bool)
    intop[order[:s]] = True
    T0 = np.where(intop, T - g + g_next, T)   # forced out
    T1 = np.where(intop, T, T - g_s + g)      # forced in
    return T, T0, T1


class DDFact:
    """The factorization bound on one (sub)problem: C̃ = C + δI = F Fᵀ, size n, cardinality s.

    F is never formed: the nonzero eigenvalues of X = Fᵀ Diag(x) F are those of the |supp x|-square
    M = Diag(√x) C̃ Diag(√x) restricted to supp x (eigenvectors w_j), with u_j = Fᵀ Diag(√x) w_j / √λ_j, so
    f_iᵀ u_j = (C̃ Diag(√x) w_j)_i / √λ_j and, as Σ_j (f_iᵀ u_j)² = ‖f_i‖² = C̃_ii over a full eigenbasis,
    g_i = f_iᵀ Θ f_i = C̃_ii/δ + Σ_{j≤k} (1/λ_j − 1/δ) (f_iᵀ u_j)².
    """

    name = "ddfact"

    def __init__(self, C: np.ndarray, s: int, shift: float):
        self.C = C + shift * np.eye(C.shape[0])
        self.diag = np.diag(self.C).copy()
        self.n = C.shape[0]
        self.s = s

    def evaluate(self, x: np.ndarray):
        """(Γ_s at x, supergradient g, certificate bound D(Θ), and its fixing bounds ub0, ub1)."""
        C, s = self.C, self.s
        sup = np.nonzero(x > 1e-14)[0]
        sx = np.sqrt(x[sup])
        Cs = C[:, sup]
        M = Cs[sup] * sx[:, None] * sx[None, :]
        lam, W = np.linalg.eigh(M)
        lam = lam[::-1]
        W = W[:, ::-1]
        val, k, delta = gamma_s(lam, s)
        g = self.diag / delta
        if k:
            V = (Cs @ (sx[:, None] * W[:, :k])) / np.sqrt(lam[:k])
            g = g + (V * V) @ (1.0 / lam[:k] - 1.0 / delta)
        T, T0, T1 = topsum_fix(g, s)
        ub = val + s * math.log(T / s)
        ub0 = val + s * np.log(np.maximum(T0, 1e-300) / s)
        ub1 = val + s * np.log(np.maximum(T1, 1e-300) / s)
        return val, g, ub, ub0, ub1


class Linx:
    """Anstreicher's linx bound with a fixed γ on one (sub)problem (C + δI)."""

    name = "linx"

    def __init__(self, C: np.ndarray, s: int, shift: float, gamma: float):
        self.C = C + shift * np.eye(C.shape[0])
        self.n = C.shape[0]
        self.s = s
        self.gamma = gamma

    def evaluate(self, x: np.ndarray):
        C, s, gm = self.C, self.s, self.gamma
        M = gm * (C * x[None, :]) @ C
        M[np.diag_indices_from(M)] += 1.0 - x
        L = np.linalg.cholesky(M)
        val = 0.5 * (2.0 * float(np.sum(np.log(np.diag(L)))) - s * math.log(gm))
        Minv = np.linalg.inv(M)
        Minv = 0.5 * (Minv + Minv.T)
        g = 0.5 * (gm * np.einsum("ij,ji->i", C, Minv @ C) - np.diag(Minv))
        T, T0, T1 = topsum_fix(g, s)
        base = val - float(g @ x)
        return val, g, base + T, base + T0, base + T1


def ascend(bound, x0: np.ndarray, *, target: float = -math.inf, iters: int = 60, tol: float = 1e-7,
           stall: int = 8, stall_tol: float = 2e-5, hopeless_after: int | None = None):
    """Projected supergradient ascent on the relaxation, keeping the smallest certificate seen.

    ``hopeless_after``: stop after that many iterations once the relaxation value itself exceeds ``target``.
    Returns (ub, x_best, ub0, ub1, g, iterations): ``ub`` the smallest valid bound over the iterates,
    ``ub0``/``ub1`` the per-index fixing bounds of that same certificate.  Stops early once ``ub < target``
    (the node is pruned) or the certificate meets the relaxation value within ``tol``.
    """
    s = bound.s
    x = project_capped_simplex(np.asarray(x0, float), s)
    val, g, ub, ub0, ub1 = bound.evaluate(x)
    best = (ub, x, ub0, ub1, g)
    step = None
    it = 0
    hist = [ub]
    for it in range(1, iters + 1):
        if best[0] < target or best[0] - val < tol:
            break
        if len(hist) > stall and hist[-stall - 1] - best[0] < stall_tol:
            break
        if hopeless_after is not None and it > hopeless_after and val > target:
            break                    # max_P φ ≥ φ(x) > target: this bound cannot prune the node
        gc = g - g.mean()
        nrm = float(np.max(np.abs(gc)))
        if nrm <= 0:
            break
        if step is None:
            step = 0.3 / nrm
        y = project_capped_simplex(x + step * g, s)
        try:
            v2, g2, ub2, ub02, ub12 = bound.evaluate(y)
        except np.linalg.LinAlgError:
            step *= 0.3
            continue
        if ub2 < best[0]:
            best = (ub2, y, ub02, ub12, g2)
        hist.append(best[0])
        if v2 >= val - 1e-12:
            x, val, g = y, v2, g2
            step *= 1.4
        else:
            step *= 0.4
    return best[0], best[1], best[2], best[3], best[4], it
