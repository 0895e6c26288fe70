"""The bounds of branch and bound (:mod:`cmsoc.placement.bnb`): upper bounds on the window
volumes of every leaf below a node, for all children of a node at once.

Notation as in :mod:`cmsoc.placement.bnb`: w_c = b_c[:n_a] (top window),
v_c = b_c[n_c:] (bottom window); a node (F, A) has leaves F ∪ R, R ⊆ A,
|R| = r.  Bounds are in "val" units, ln volume (κ: −ln κ; score: −s).

The volume bound.  Let Π_F project onto the orthogonal complement of
span{w_f : f ∈ F}.  Gram–Schmidt gives, for any R,

    |det W_{F∪R}| = vol(F) · vol(Π_F R)  ≤  vol(F) · Π_{j∈R} ‖Π_F w_j‖      (Hadamard)

and the right side is at most vol(F) times the product of the r largest
projected norms over A: an upper bound on the volume of every leaf of the
node.  Since projections only shorten vectors (Π_{F∪{c}} = Π_c' Π_F), the
bound is monotone down the tree.  It is evaluated for *all children of a
node at once*: with p_j = Π_F w_j, G = P Pᵀ, the norms of p_j projected off
p_i are Q_ij = ‖p_j‖² − G_ij²/‖p_i‖², so child i's bound is

    U_i = vol(F) · ‖p_i‖ · Π (the r − 1 largest √Q_ij, j > i)

— one matrix product and one partial sort per node (:func:`projected_squares`,
:func:`child_bounds`); with the candidates sorted by ‖p_j‖ the r − 1 largest
unprojected norms after i are the next r − 1, a cheaper first screen
(:func:`hadamard_screen`).  At r = 2 the same matrix gives every leaf's volume
exactly (vol(F)·‖p_i‖·√Q_ij), so the leaves of a node are screened in one
operation (:func:`pair_screen`) and only those that can beat the incumbent go
to :class:`~cmsoc.placement.scoring.Scorer`, whose λ, κ, score and degeneracy
rule (relative minors, idle candidates) decide.  Degenerate sets are never
optimal and the bound never needs to know about them: it bounds the volume of
all sets, degenerate or not.

The metric bound.  Hadamard's inequality holds in any metric: for M ≻ 0 on
the r-dimensional complement and ℓ_j = p_jᵀ M⁻¹ p_j,

    vol(Π_F R)² = det M · det(Gram of M^{-1/2} p_j, j ∈ R)  ≤  det M · Π_{j∈R} ℓ_j,

so vol(F)² det M times the r largest ℓ_j bounds every leaf — M = I is the
bound above, and M = X* = Σ z*_j p_j p_jᵀ, the optimum of the log-det
relaxation (0 ≤ z ≤ 1, Σ z = r; see :mod:`cmsoc.engine.relaxation`), makes it
as tight as that relaxation (by its optimality conditions) — on the mast a
factor ≈ 1.3 above the optimum volume where Hadamard's is ≈ 270.  The bound
is valid for *every* M, so M needs no exact solver: the weights come from a
Frank–Wolfe run at the root (:func:`~cmsoc.engine.relaxation.relaxation_weights`),
refined by a few steps at each node on its projected candidates, with a small
ridge c·I (det M then counts only the complement: det(Y + cI)/c^{|F|}).  For all
children at once, with H = P M⁻¹ Pᵀ the compression of M to p_i⊥ has
det M · H_ii/‖p_i‖² and leverages H_jj − H_ij²/H_ii (Schur complement), so
child i's bound is vol(F)² · det M · H_ii · Π (the r − 1 largest
H_jj − H_ij²/H_ii, j > i) — the same one-product form (:func:`metric_child_bounds`,
:func:`root_bound`); the smaller of the two bounds is used.

The score bound.  With the same bound on both windows, a ≤ ln U^t and
b ≤ ln U^b over the subtree; moreover |D_t D_b| ≤ vol_t(F) vol_b(F) ·
Π_{j∈R} ‖Π^t_F w_j‖ ‖Π^b_F v_j‖ (Hadamard in each window, the *same* j), so
a + b ≤ ln U^j with U^j built from the r largest per-candidate products.
Then min(a, b) ≤ min(ln U^t, ln U^b, ½ ln U^j) and

    s ≥ −min(ln U^t, ln U^b, ½ ln U^j).

Both the plain and the metric bound serve, per window and jointly.  At
r = 2 both windows' leaf volumes are exact, so s itself is screened.

The cluster bound (:func:`cluster_bound`, cluster branching in :mod:`.volume`).  A node
fixes F and how many members c_I fall in each interval I of neighbouring candidates.  In any
metric M ≻ 0 (d × d, unprojected), Hadamard gives for every leaf S

    vol(S)² = det M · det(W_S M⁻¹ W_Sᵀ)  ≤  det M · Π_{f∈F} ℓ_f · Π_I (the c_I largest ℓ_j, j ∈ I),

ℓ_j = w_jᵀ M⁻¹ w_j.  M = I is Hadamard per interval; M = Y(z) = Σ z_j w_j w_jᵀ + Σ_F w_f w_fᵀ
with the weights of the relaxation that keeps the counts (Σ_I z = c_I, 0 ≤ z ≤ 1) makes it as
tight as that relaxation.  The weights come from Frank–Wolfe — its linear step sets z = 1 on the
c_I largest leverages of each interval, the step length the best of a grid on
Σ ln(1 + γ μ) (μ the eigenvalues of M^{-1/2}(S − Y)M^{-1/2}) — and every iterate's M gives a
valid bound, so the least is kept.  M carries a ridge δ tr(Y)/d I (``CLUSTER_RIDGE``), so
cond(M) ≤ 1 + d/δ; Cholesky and the solves are backward stable, each logarithm then off by at
most a few d ε cond(M), and the bound is widened by 8 ε (1 + d/δ) d (d + n) in ln vol²
(:func:`cluster_margin`, n leverages summed).  The score combines both windows as above
(the joint term from the per-candidate sums ln ℓ^t + ln ℓ^b, the c_I largest per interval).

The worst case of several models (:mod:`cmsoc.placement.robust`).  The windows
are those of every model (g = 1 or 2 per model, the nominal's first); each
model's bound is built as above and the node's bound is the least of them:
val_wc(S) = min_m val_m(S) ≤ min_m U_m.  The cluster bound adds the average
over the K models, val_wc(S) ≤ (1/K) Σ_m val_m(S) ≤ ½ (mean_m ln det M_m +
Σ_{j∈S} mean_m ln ℓ_{m,j}) (for the score the joint form of each model), the
members' sum bounded by the c_I largest per interval: one set S for all
models, where the least of the per-model bounds lets each model pick its own.  At r = 2 a leaf passes the screen
only if it reaches the threshold in every model.  The cheap screen
(:func:`hadamard_screen`) and the sort order use the nominal model alone, a
bound on the worst case as well.

Floating point.  Projected norms are computed by repeated one-vector
projection (modified Gram–Schmidt); each carries an absolute error of a few
n_a·ε·‖w_j‖ (:func:`inflation`), and the cancellation in Q_ij one of a few
ε‖p_j‖².  Every factor of a bound is inflated by these amounts, so the
computed bound stays above the exact one.  The metric bound carries a
relative margin of 10⁻⁷ (its Cholesky and solves); a badly conditioned M only
weakens it, and the plain bound remains.
"""

from __future__ import annotations

import numpy as np

from .relaxation import relaxation_weights

__all__ = ["child_bounds", "hadamard_screen", "inflation", "metric_child_bounds", "pair_screen", "pair_values",
           "projected_squares", "root_bound", "single_bounds", "topk", "cluster_bound", "cluster_margin", "segment_top"]

_EPS = np.finfo(float).eps
_METRIC_MARGIN = 1e-7       # relative margin of the metric bound (its Cholesky and solves)
CLUSTER_RIDGE = 1e-7        # the cluster bound's metric M = Y + δ tr(Y)/d I: cond(M) ≤ 1 + d/δ (its margin)
_GRID = np.linspace(0.0, 1.0, 65)[1:]      # Frank–Wolfe step lengths tried (any metric is valid)


def inflation(n_a: int) -> float:
    """Absolute error of a projected norm, per ‖w_j‖ (modified Gram–Schmidt over n_a steps)."""
    return 16 * n_a * _EPS


def topk(Q: np.ndarray, k: int) -> np.ndarray:
    """The k largest entries of each row, (rows, k)."""
    m = Q.shape[1]
    if k == 1:
        return Q.max(axis=1, keepdims=True)
    return np.partition(Q, m - k, axis=1)[:, m - k:]


def _combined(per_window: list, joint, g: int):
    """The bound of each model — its one window's (g = 1), or the least of its two windows' and the
    joint one ``joint(w)`` (g = 2, the score; w its first window) — and the least over the models
    (the worst case's bound, :mod:`cmsoc.placement.robust`)."""
    out = None
    for w in range(0, len(per_window), g):
        v = per_window[w] if g == 1 else np.minimum(np.minimum(per_window[w], per_window[w + 1]), joint(w))
        out = v if out is None else np.minimum(out, v)
    return out


def single_bounds(lv: np.ndarray, Ps: list, wn: list, infl: float, g: int = 1) -> np.ndarray:
    """r = 1: the exact (inflated) val of every leaf F ∪ {j} (the least over the models)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        vals = [lv[w] + np.log(np.linalg.norm(Ps[w], axis=1) + infl * wn[w]) for w in range(len(Ps))]
        if g == 2:                                  # −s = min(b, 2a − b) = a − |a − b|
            vals = [vals[w] - np.abs(vals[w] - vals[w + 1]) for w in range(0, len(vals), 2)]
        return _combined(vals, None, 1)


def hadamard_screen(lv: np.ndarray, s_up: list, key: np.ndarray, k: int, g: int = 1):
    """Heads ln vol(F) + ln ‖p_i‖ (inflated) per window and the cheap bound of every child i: the
    k = r − 1 members after i taken as the next k by ``key`` (candidates sorted by it: the nominal
    model's g windows, so the cheap bound is the nominal's — a bound on the worst case too)."""
    m = len(key)
    with np.errstate(divide="ignore", invalid="ignore"):
        heads = [lv[w] + np.log(s_up[w]) for w in range(len(s_up))]
        lk = np.log(key)
        cs = np.concatenate([[0.0], np.cumsum(lk)])
        nxt = np.full(m, -np.inf)
        nxt[: m - k] = cs[k + 1: m + 1] - cs[1: m - k + 1]       # Σ of log key_j, j = i+1 .. i+k
        nxt = np.nan_to_num(nxt, nan=-np.inf)
        cheap = heads[0] + nxt if g == 1 else 0.5 * (heads[0] + heads[1] + nxt)
    return heads, cheap


def projected_squares(Ps: list, n2s: list, nrms: list, infl: list, live: np.ndarray) -> list:
    """Per window, the squared norms Q_ij of the candidates j > i projected off child i's member,
    inflated (rows: the children ``live``; 0 for j ≤ i)."""
    m = len(n2s[0])
    later = np.arange(m)[None, :] > live[:, None]
    Qs = []
    for w in range(len(Ps)):
        Pm, n2 = Ps[w], n2s[w]
        G = Pm[live] @ Pm.T
        with np.errstate(divide="ignore", invalid="ignore"):
            Q = n2[None, :] - G * G / n2[live][:, None]
        Q[n2[live] <= 0] = n2                         # p_i = 0 to rounding: no projection (still a bound)
        Q = np.maximum(Q, 0.0) + (8 * _EPS * n2 + 2 * infl[w] * nrms[w] + infl[w] ** 2)[None, :]
        Qs.append(np.where(later, Q, 0.0))
    return Qs


def child_bounds(heads: list, Qs: list, live: np.ndarray, k: int, g: int = 1) -> np.ndarray:
    """The projected-norm bound of the children ``live`` (k = r − 1 members still to choose)."""
    with np.errstate(divide="ignore"):
        fine = [heads[w][live] + 0.5 * np.log(topk(Qs[w], k)).sum(axis=1) for w in range(len(Qs))]
        return _combined(fine, lambda w: 0.5 * (heads[w][live] + heads[w + 1][live] +
                                                0.5 * np.log(topk(Qs[w] * Qs[w + 1], k)).sum(axis=1)), g)


def pair_screen(need: float, heads: list, Qs: list, live: np.ndarray, g: int = 1) -> np.ndarray:
    """r = 2: the leaves {a_i, a_j} (rows: i in ``live``, columns: j) whose exact (inflated) val
    reaches ``need`` in every model (the worst case's val is the least of the models')."""
    sel = None
    with np.errstate(over="ignore", under="ignore"):
        for w in range(0, len(Qs), g):
            if g == 1:            # a = head_i + ½ ln Q_ij ≥ need
                ok = Qs[w] >= np.exp(2 * (need - heads[w][live]))[:, None]
            else:                 # −s = min(b, 2a − b) ≥ need
                ht, hb = heads[w][live][:, None], heads[w + 1][live][:, None]
                Qt, Qb = Qs[w], Qs[w + 1]
                ok = (Qb >= np.exp(2 * (need - hb))) & (Qt * Qt >= Qb * np.exp(2 * (need - 2 * ht + hb)))
            ok &= (Qs[w] > 0) & (Qs[w + g - 1] > 0)
            sel = ok if sel is None else sel & ok
    return sel


def pair_values(heads: list, Qs: list, live: np.ndarray, g: int = 1) -> np.ndarray:
    """r = 2: an upper bound on the val of every leaf {a_i, a_j} (rows: i in ``live``, columns: j;
    −∞ where j ≤ i or a volume vanishes), the least over the models: the inflated volume for κ,
    and for the score min(a, b) ≥ min(b, 2a − b) = −s with a, b inflated (2a − b itself is not
    monotone in b, so it would not stay a bound)."""
    vals = []
    with np.errstate(divide="ignore", invalid="ignore"):
        for w in range(0, len(Qs), g):
            a = heads[w][live][:, None] + 0.5 * np.log(Qs[w])
            if g == 2:
                a = np.minimum(a, heads[w + 1][live][:, None] + 0.5 * np.log(Qs[w + 1]))
            vals.append(np.where((Qs[w] > 0) & (Qs[w + g - 1] > 0), a, -np.inf))
    return _combined(vals, None, 1)


def _ridged_cholesky(Pm: np.ndarray, z: np.ndarray, r: int):
    """Cholesky factor of M = Y + cI, Y = Σ z_j p_j p_jᵀ, c = 10⁻³ tr(Y)/r, and c (None: Y = 0 or
    M not numerically definite)."""
    Y = (Pm.T * z) @ Pm
    tr = float(np.trace(Y))
    if not tr > 0:
        return None, 0.0
    c = 1e-3 * tr / r
    try:
        return np.linalg.cholesky(Y + c * np.eye(len(Y))), c
    except np.linalg.LinAlgError:
        return None, c


def root_bound(lv: np.ndarray, Ps: list, wn: list, infl: float, r: int, zs: list | None = None,
               n_fixed: int = 0, g: int = 1, top=None) -> float:
    """The root's own bound (val): plain Hadamard and, with the weights ``zs`` (per window, of the
    root's candidates), the metric one; ``n_fixed`` members fixed (projected out).  Each bound is
    ln vol(F) plus a sum over the leaf's members: ``top(x)`` bounds that sum over the leaves (default
    the r largest x; bundles and regions: :meth:`cmsoc.engine.rules.Rules.top`)."""
    if top is None:
        top = lambda x: np.sort(x)[::-1][:r].sum()      # noqa: E731
    nw = len(Ps)
    with np.errstate(divide="ignore"):
        logs = [np.log(np.linalg.norm(p, axis=1) + infl * x) for p, x in zip(Ps, wn)]
        had = [lv[w] + top(logs[w]) for w in range(nw)]
        v = float(_combined(had, lambda w: 0.5 * (lv[w] + lv[w + 1] +
                                                  top(logs[w] + logs[w + 1])), g))
    if zs is None:
        return float(v)
    mets = []
    for w in range(nw):
        Lc, c = _ridged_cholesky(Ps[w], zs[w], r)
        if Lc is None:
            return float(v)
        logdet = 2 * np.log(np.diag(Lc)).sum() - n_fixed * np.log(c)
        T = np.linalg.solve(Lc, Ps[w].T)
        with np.errstate(divide="ignore"):
            mets.append((lv[w] + 0.5 * logdet, 0.5 * np.log(np.einsum("ij,ij->j", T, T))))
    m_v = [hd + top(lv_) for hd, lv_ in mets]
    mv = float(_combined(m_v, lambda w: 0.5 * (mets[w][0] + mets[w + 1][0] +
                                               top(mets[w][1] + mets[w + 1][1])), g))
    return float(min(v, mv + _METRIC_MARGIN * (1 + abs(mv)) if np.isfinite(mv) else mv))   # −∞: no volume below


def metric_child_bounds(lv: np.ndarray, Ps: list, zs: list, rows: np.ndarray, k: int, n_fixed: int,
                        iters: int, g: int = 1) -> np.ndarray:
    """Children bounds in the metric of M = Y + cI, Y = Σ_j z_j p_j p_jᵀ (the relaxation's
    weights ``zs`` of the node's candidates, refined by ``iters`` Frank–Wolfe steps):
    vol² ≤ vol(F)² det_c(M) H_ii Π top (H_jj − H_ij²/H_ii), H = P M⁻¹ Pᵀ."""
    from scipy.linalg import solve_triangular

    fine = []
    m = len(Ps[0])
    later = np.arange(m)[None, :] > rows[:, None]
    for w in range(len(Ps)):
        Pm = Ps[w]
        z = zs[w]
        if iters:
            z = relaxation_weights(Pm, k + 1, iters, z)
        Lc, c = _ridged_cholesky(Pm, z, k + 1)
        if Lc is None:
            return np.full(len(rows), np.inf)
        logdet = 2 * np.log(np.diag(Lc)).sum() - n_fixed * np.log(c)
        Pt = solve_triangular(Lc, Pm.T, lower=True).T
        h = np.einsum("ij,ij->i", Pt, Pt)
        H = Pt[rows] @ Pt.T
        with np.errstate(divide="ignore", invalid="ignore"):
            Q = h[None, :] - H * H / h[rows][:, None]
            Q = np.where(later, np.maximum(Q, 0.0) + 8 * _EPS * h[None, :], 0.0)
            head = lv[w] + 0.5 * logdet + 0.5 * np.log(h[rows])
            fine.append((head, Q))
    with np.errstate(divide="ignore"):
        vals = [hd + 0.5 * np.log(topk(Q, k)).sum(axis=1) for hd, Q in fine]
        v = _combined(vals, lambda w: 0.5 * (fine[w][0] + fine[w + 1][0] +
                                             0.5 * np.log(topk(fine[w][1] * fine[w + 1][1], k)).sum(axis=1)), g)
    return np.nan_to_num(v, nan=np.inf) + _METRIC_MARGIN * (1 + np.abs(v))


def segment_top(v: np.ndarray, starts: np.ndarray, seg: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Indices of the ``counts[s]`` largest entries of ``v`` in each contiguous segment s
    (``seg``: each entry's segment, ``starts``: each segment's first index)."""
    order = np.lexsort((-v, seg))
    rank = np.arange(len(v)) - starts[seg[order]]
    return order[rank < counts[seg[order]]]


def cluster_margin(d: int, n_lev: int) -> float:
    """Rounding allowance (in ln vol²) of the metric bound ln det M + Σ ln ℓ_j over ``n_lev``
    leverages: Cholesky and triangular solves are backward stable, each logarithm off by a few
    d ε cond(M), and the ridge keeps cond(M) ≤ 1 + d/δ."""
    return 8 * _EPS * (1 + d / CLUSTER_RIDGE) * d * (d + n_lev) + 1e-12


def cluster_bound(Ws: list, Fs: list, starts: np.ndarray, seg: np.ndarray, counts: np.ndarray, zs: list | None,
                  iters: int, g: int = 1) -> tuple[float, list]:
    """The bound (val) of a cluster node — the sets holding the fixed members and exactly
    ``counts[s]`` of segment s's candidates — and the relaxation's weights reached.

    Parameters
    ----------
    Ws, Fs : list of ndarray
        Per window, the rows of the node's candidates (segments concatenated) and of the fixed
        members.
    starts, seg, counts : ndarray of int
        Each segment's first row, each row's segment, each segment's member count.
    zs : list of ndarray, optional
        Per window, the weights to start from (feasible: Σ over a segment = its count, 0 ≤ z ≤ 1).
    iters : int
        Frank–Wolfe steps per window; the bound is the least over every metric visited.
    g : int
        Windows per model (1, or 2 for the score).

    Returns
    -------
    val : float
        Upper bound on ln vol (the score: on −s; the worst case over the models).
    zs : list of ndarray
        The final weights per window.
    """
    nw, d = len(Ws), Ws[0].shape[1]
    uniform = (counts / np.diff(np.append(starts, len(seg))))[seg]
    z_out, best, logs = [], [], []
    for w in range(nw):
        z, bw, lw = _cluster_window(Ws[w], Fs[w], uniform.copy() if zs is None else zs[w].astype(float),
                                    starts, seg, counts, iters)
        z_out.append(z)
        best.append(min(bw))
        logs.append(lw)
    mg = cluster_margin(d, int(counts.sum()) + len(Fs[0]))
    vals = [0.5 * (b + mg) for b in best]

    def joint(w: int) -> float:                          # |D_t D_b| ≤ … the same members in both windows
        out = np.inf
        for (dt, lt, ft), (db, lb, fb) in zip(logs[w], logs[w + 1]):
            s_ = lt + lb
            out = min(out, dt + db + float(s_[segment_top(s_, starts, seg, counts)].sum()) + ft + fb)
        return 0.25 * (out + 2 * mg)

    v = float(_combined(vals, joint, g))
    if nw > g:                       # several models: the same members in all of them, averaged
        v = min(v, _models_averaged(logs, starts, seg, counts, g, mg))
    return (np.inf if np.isnan(v) else v), z_out


def _cluster_window(W: np.ndarray, F: np.ndarray, z: np.ndarray, starts, seg, counts, iters: int):
    """Frank–Wolfe on one window from weights ``z``: the final weights, the bound 2 ln vol of every
    metric visited (M = I first: Hadamard) and each metric's (log det M, ln ℓ of the candidates,
    Σ ln ℓ of the fixed members)."""
    from scipy.linalg.lapack import dtrtri

    d = W.shape[1]
    with np.errstate(divide="ignore"):          # M = I: Hadamard, Π of the largest squared norms
        l0 = np.log(np.einsum("ij,ij->i", W, W))
        lf0 = float(np.log(np.einsum("ij,ij->i", F, F)).sum())
    top = segment_top(l0, starts, seg, counts)
    bw, lw = [float(l0[top].sum()) + lf0], [(0.0, l0, lf0)]
    FF = F.T @ F
    for _ in range(iters):
        Y = (W.T * z) @ W + FF
        tr = float(np.trace(Y))
        if not tr > 0:
            break
        M = Y + (CLUSTER_RIDGE * tr / d) * np.eye(d)
        try:
            L = np.linalg.cholesky(M)
        except np.linalg.LinAlgError:
            break
        Li = dtrtri(L, lower=1)[0]                   # L⁻¹ (its error is within the margin's d ε cond(M))
        T = W @ Li.T
        with np.errstate(divide="ignore"):
            lev = np.einsum("ij,ij->i", T, T)
            ll = np.log(lev)
            Tf = F @ Li.T
            lf = float(np.log(np.einsum("ij,ij->i", Tf, Tf)).sum())
        logdet = 2 * float(np.log(np.diag(L)).sum())
        top = segment_top(lev, starts, seg, counts)
        bw.append(logdet + float(ll[top].sum()) + lf)
        lw.append((logdet, ll, lf))
        s = np.zeros(len(z))
        s[top] = 1.0                                 # the linear step: the largest leverages per segment
        A = Li @ ((W.T * (s - z)) @ W) @ Li.T
        mu = np.linalg.eigvalsh((A + A.T) / 2)
        gam = _GRID[np.argmax(np.log1p(np.outer(_GRID, mu)).sum(axis=1))] if mu.sum() > 0 else 0.0
        if gam <= 0:
            break
        z = (1 - gam) * z + gam * s
    return z, bw, lw


def _models_averaged(logs: list, starts, seg, counts, g: int, mg: float) -> float:
    """The worst case over models bounded by the models' last metrics averaged (the same members in
    all of them): (mean of the constant terms + the top of the mean ln ℓ + g·margin) / 2g."""
    hs, ts = [], []
    for w in range(0, len(logs), g):
        terms = [logs[w + t][-1] for t in range(g)]
        hs.append(sum(dt + ft for dt, _, ft in terms))
        ts.append(sum(lt for _, lt, _ in terms))
    tm = np.mean(ts, axis=0)
    with np.errstate(invalid="ignore"):
        return float((np.mean(hs) + tm[segment_top(tm, starts, seg, counts)].sum() + g * mg) / (2 * g))
