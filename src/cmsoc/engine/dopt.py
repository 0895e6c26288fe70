"""Certified D-optimal selection: the k rows of a basis with the largest log det(B_Sᵀ B_S), k ≥ n.

Problem.  B is m × n (rows b_i: candidates, e.g. sensor DOFs of a mode-shape basis; columns:
modes).  Over the sets S of k ≥ n rows holding the required rows R and none of the excluded E,

    maximise  f(S) = log det(B_Sᵀ B_S) = log det Σ_{i∈S} b_i b_iᵀ        (0/1 D-optimal design).

Whitening.  Let B_D = U Σ Vᵀ (thin SVD) over the rows D that may be chosen (rank n, else every
set is singular) and w_i = Σ⁻¹ Vᵀ b_i.  Then Σ_{i∈S} b_i b_iᵀ = V Σ (Σ_S w_i w_iᵀ) Σ Vᵀ, so

    f(S) = log det(W_Sᵀ W_S) + 2 Σ_j ln σ_j    for every S:

one constant apart, the same order.  The search runs on w (Σ_D w wᵀ = I, leverages ≤ 1, every
set's log det ≤ 0), and reports f on the scale of B.

Node bound.  A node fixes the rows F in (|F| ≤ k) and some out, and leaves the rows A free, of
which r = k − |F| are still to choose.  Relax the choice to 0 ≤ z ≤ 1 on A, Σ z = r:
Y(z) = M_F + Σ_A z_i w_i w_iᵀ, M_F = Σ_F w_i w_iᵀ, covers every leaf (z ∈ {0, 1}).  log det is
concave, so its tangent at *any* X ≻ 0 lies above it: for every Y ≻ 0

    log det Y ≤ log det X + tr(X⁻¹ Y) − n,

and tr(X⁻¹ Y(z)) = Σ_F ℓ_i + Σ_A z_i ℓ_i with the leverages ℓ_i = w_iᵀ X⁻¹ w_i ≥ 0.  The linear
term is largest, over 0 ≤ z ≤ 1 with Σ z = r, when z = 1 on the r largest ℓ_i of A:

    max_{leaves S} f_W(S) ≤ U(X) = log det X − n + Σ_F ℓ_i + Σ_{r largest in A} ℓ_i.

The bound holds for any X (no solver tolerance enters); X = Y(z) at the relaxation's optimum
makes it tight (U(X(z)) − log det X(z) is the Frank–Wolfe gap Σ_top ℓ − Σ z ℓ, zero at the
optimum).  The weights come from the vertex-exchange method (:func:`_relax`): mass t moves
from the free row of smallest leverage with z > 0 to the one of largest with z < 1, the step
maximising the exact rank-two change log[(1 + tℓ_a)(1 − tℓ_b) + t² ℓ_ab²] (ℓ_ab = w_aᵀX⁻¹w_b),
with two rank-one (Sherman–Morrison) updates of W_A X⁻¹; U is then evaluated afresh from a
Cholesky factor of X.

Variable fixing and children.  With the node's X, forcing a free row i in or out changes only
the sorted leverage sum: with ℓ_(r), ℓ_(r+1) the r-th and (r+1)-th largest in A,

    i outside the top r:  U_in(i) = U − ℓ_(r) + ℓ_i,   U_out(i) = U;
    i in the top r:       U_in(i) = U,                 U_out(i) = U − ℓ_i + ℓ_(r+1).

Each is a valid bound on the leaves with i in (out) at the same X; so is, for one leaf F ∪ R,
base + Σ_R ℓ_i with base = log det X − n + Σ_F ℓ_i: a node passes (base, ℓ_A) of its X to its
children, which bound their leaves with them before any relaxation of their own.  A row with
U_in below the pruning threshold is fixed out, one with U_out below it fixed in (the leaves
that hold it, or lack it, are pruned); the relaxation is re-solved on what remains while that
fixes anything.  Then the node branches on the free row of largest weight z (ties: leverage;
on the shipped mode-shape bases 1.3–2× fewer nodes than the most fractional or the
largest-leverage row): child "in" first (depth first, where good sets are), each child
starting from its bound U_in / U_out and the parent's weights.

A relaxation stops early once its running estimate of U is below the threshold (the node is
then bounded afresh, which decides), or once log det X(z) — a lower bound on the relaxation's
optimum — exceeds the threshold by ``EARLY`` times the remaining gap (no bound of this
relaxation can prune the node: it branches).  The root's runs to convergence (``ROOT_STEPS``:
from uniform weights each step empties at most one row).

Pruning threshold and rounding.  Computed log dets carry rounding errors (≲ n·cond(W_SᵀW_S)·ε)
and so does U.  A subtree is pruned only when U < f* − ``ROUND_MARGIN``·max(1, |f*|), f* the
incumbent's computed whitened value: every set whose computed value could reach the
incumbent's is scored, ties (kept: the lexicographically smallest set) included, so the set
found is the one enumeration finds.

Counting.  Every leaf is either scored or pruned once: a pruned node removes C(|A|, r) leaves,
fixing f_out rows out and f_in in removes C(|A|, r) − C(|A| − f_out − f_in, r − f_in), a branch
splits C(|A|, r) = C(|A| − 1, r − 1) + C(|A| − 1, r).  Nodes with at most ``ENUM_LEAVES`` leaves
are scored whole, but for the leaves their inherited bound base + Σ_R ℓ_i prunes.  When the
search completes, ``pruned + scored == total`` = C(|D ∖ R|, k − |R|).

Time limit.  The stack's unexplored nodes keep the bound their parent gave them; at the deadline
the largest of those (and the incumbent's value) bounds every set: status ``time_limit`` with
``gap`` = bound − value (nats of log det).

Warm start.  Greedy: the required rows, QR pivots (:func:`~.incumbent.qr_greedy`, the rows
projected off the required ones) up to n rows, then the row of largest leverage (det grows by
1 + ℓ_i) up to k; and the rounding of the root relaxation.  Each is improved by a swap local
search (one out, one in: the determinant ratio (1 − ℓ_j)(1 + ℓ_i) + ℓ_ij² for all pairs at once).

Small spaces (C(|D ∖ R|, k − |R|) ≤ ``EXHAUSTIVE_LIMIT``) are enumerated instead (status
``exhaustive``), the sets in lexicographic order (:func:`~.subsets.combination_chunks`).

Count-interval branching.  The relaxation is weak where many candidates are nearly equal and k
is a little above n: on the beam's 8 modes at 300 points its root bound lies 0.30 nats above the
optimum (k = 10; up to 0.39 at k = 12) and 272 of the 300 rows survive fixing; branching on
one row changes nothing there (a neighbour takes its weight).  :class:`_ClusterBranching` branches on
how many members each interval of neighbouring rows holds instead (its docstring), best first.
``branching="auto"`` runs the row tree alone for ``PROBE`` seconds and then, unfinished, both
trees in turns of ``SLICE`` seconds on one incumbent: the first to finish proves the optimum,
and either's open bound bounds every set (the smaller is reported).
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from math import comb
from typing import Iterable

import numpy as np

from ..errors import InputError
from ..tolerances import RANK_RTOL
from .tree import Children, Tree
from .subsets import combination_chunks, subsets
from .volume import qr_greedy

__all__ = ["DOptResult", "d_optimal", "exhaustive_logdet", "logdet_sets", "EXHAUSTIVE_LIMIT"]

EXHAUSTIVE_LIMIT = 200_000   # sets up to which "auto" enumerates (≈ 0.5 s for k = 12, n = 8)
ENUM_LEAVES = 2_000          # a node with at most this many leaves is scored whole (one batch)
ROUND_MARGIN = 1e-8          # prune only below the incumbent's log det less this × max(1, |value|)
                             # [nats]: covers the rounding of the computed log dets and of U
RELAX_STEPS = 400            # vertex-exchange steps per relaxation at most (any weights are valid)
ROOT_STEPS = 50_000          # ... at the root, from uniform weights: one step empties at most one row,
                             # so it needs more than m (mast, 543 rows: 400 steps left a gap of 0.35 nats)
RELAX_TOL = 1e-9             # a relaxation is solved when max ℓ (z < 1) − min ℓ (z > 0) ≤ this
EARLY = 10                   # a relaxation stops once log det X exceeds the threshold by EARLY × its gap
EARLY_PRUNE = 1e-3           # ... or once its running U is this far below it [nats] (then U is recomputed)
SPREAD = 1e-3                # share of the weight spread uniformly when warm weights leave X singular
SWAP_STEPS = 200             # swaps of the local search at most
SWAP_RTOL = 1e-12            # a swap is taken when it raises det by more than this (relative)
CHUNK = 1 << 14              # sets per batch of the enumeration
PROBE = 2.0                  # [s] the row tree alone before "auto" adds count-interval branching ...
SLICE = 1.0                  # [s] ... then both trees in turns of this, until one finishes


@dataclass(frozen=True, eq=False)
class DOptResult:
    """Outcome of :func:`d_optimal` (values on the scale of B, in nats of log det).

    ``value`` = log det(B_Sᵀ B_S) of ``best_set``; ``bound`` ≥ the log det of every set of the
    space (= ``value`` when ``status`` is ``exhaustive`` or ``proven_optimal``), ``gap`` = bound −
    value.  ``pruned + scored == total`` once the search is complete; ``start_value``: the warm
    start's log det."""

    best_set: tuple[int, ...] | None
    value: float
    bound: float
    status: str                  # "exhaustive", "proven_optimal" or "time_limit"
    gap: float
    nodes: int
    pruned: int
    scored: int
    total: int
    elapsed: float
    start_value: float = -np.inf


def logdet_sets(W: np.ndarray, sets: np.ndarray) -> np.ndarray:
    """log det(W_Sᵀ W_S) of every row of ``sets`` (−∞ where singular), vectorised over the sets.

    Parameters
    ----------
    W : ndarray, (m, n)
    sets : ndarray of int, (n_sets, k), k ≥ n

    Returns
    -------
    ndarray, (n_sets,)
    """
    rows = W[np.asarray(sets, dtype=np.int64)]                        # (n_sets, k, n)
    sign, ld = np.linalg.slogdet(np.matmul(rows.transpose(0, 2, 1), rows))
    return np.where(sign > 0, ld, -np.inf)


class _Best:
    """The incumbent: the largest computed value, ties to the lexicographically smallest set."""

    def __init__(self, W: np.ndarray):
        self.W = W
        self.value = -np.inf
        self.set: tuple[int, ...] | None = None
        self.need = -np.inf

    def admits(self, bounds):
        """Subtrees of these bounds may hold a better set (the tree driver's test)."""
        return bounds >= self.need

    def offer(self, sets: np.ndarray) -> None:
        if not len(sets):
            return
        sets = np.sort(np.asarray(sets, dtype=np.int64), axis=1)
        v = logdet_sets(self.W, sets)
        top = v.max()
        if not np.isfinite(top) or top < self.value:
            return
        ties = sets[v == top]
        cand = tuple(int(x) for x in ties[np.lexsort(ties.T[::-1])[0]])
        if top > self.value or self.set is None or cand < self.set:
            self.value, self.set = float(top), cand
            self.need = top - ROUND_MARGIN * max(1.0, abs(top))


def _whiten(B: np.ndarray, rows: np.ndarray, field: str) -> tuple[np.ndarray, float]:
    """w_i = Σ⁻¹Vᵀ b_i from the SVD of B[rows] and the offset 2 Σ ln σ (module docstring)."""
    _, s, Vt = np.linalg.svd(B[rows], full_matrices=False)
    if len(s) < B.shape[1] or not s[-1] > RANK_RTOL * s[0]:
        raise InputError(field, f"the rows that may be chosen span fewer than the {B.shape[1]} columns: "
                                "every set is singular")
    return (B @ Vt.T) / s, float(2 * np.log(s).sum())


def _feasible(z: np.ndarray, r: int, spread: float = 0.0) -> np.ndarray:
    """z ≥ 0 scaled to min(1, c·z) with Σ = r (the largest capped at 1); a share ``spread`` of the
    weight moved to the uniform r/|A| first (and whenever fewer than r rows have weight)."""
    z = np.maximum(np.asarray(z, float), 0.0)
    if spread or np.count_nonzero(z) < r:
        share = max(spread, SPREAD)
        z = (1.0 - share) * z / max(z.sum() / r, 1e-300) + share * r / len(z)
    zs = np.sort(z)[::-1]
    tail = np.cumsum(zs[::-1])[::-1]                  # tail[j] = Σ_{i ≥ j} z_(i)
    j = np.arange(min(r, len(z) - 1) + 1)
    with np.errstate(divide="ignore", invalid="ignore"):
        c = (r - j) / tail[j]                         # j rows capped, the rest scaled by c
        ok = c * zs[j] <= 1.0
    jj = int(j[ok][0]) if ok.any() else r
    c = (r - jj) / tail[jj] if jj < len(z) else 0.0
    return np.minimum(1.0, c * z) if jj < len(z) else np.ones(len(z))


@dataclass(frozen=True, eq=False)
class _Counts:
    """Contiguous intervals of the free rows A (``starts`` ascending from 0) with a member count
    each: the leaves hold exactly ``counts[I]`` rows of interval I (the cluster tree's nodes)."""

    starts: np.ndarray
    counts: np.ndarray

    @property
    def ends(self) -> np.ndarray:
        return np.append(self.starts[1:], -1)

    def top_sum(self, x: np.ndarray) -> float:
        """Σ_I (the counts[I] largest x in I)."""
        return float(sum(np.sort(x[a:b if b >= 0 else len(x)])[::-1][:c].sum()
                         for a, b, c in zip(self.starts, self.ends, self.counts)))

    def feasible(self, z: np.ndarray, spread: float = 0.0) -> np.ndarray:
        """:func:`_feasible` interval by interval."""
        out = np.empty(len(z))
        for a, b, c in zip(self.starts, self.ends, self.counts):
            b = len(z) if b < 0 else b
            out[a:b] = _feasible(z[a:b], int(c), spread) if c < b - a else 1.0
        return out

    def pair(self, z: np.ndarray, lev: np.ndarray) -> tuple[int, int]:
        """The vertex-exchange pair of the interval where max ℓ (z < 1) − min ℓ (z > 0) is largest."""
        up = np.where(z < 1.0, lev, -np.inf)
        dn = np.where(z > 0.0, lev, np.inf)
        d = np.maximum.reduceat(up, self.starts) - np.minimum.reduceat(dn, self.starts)
        i = int(np.argmax(d))
        a0, b0 = int(self.starts[i]), int(self.ends[i])
        b0 = len(z) if b0 < 0 else b0
        return a0 + int(np.argmax(up[a0:b0])), a0 + int(np.argmin(dn[a0:b0]))


def _top_sum(x: np.ndarray, r) -> float:
    """The r largest x summed; r a :class:`_Counts`: per interval."""
    if isinstance(r, _Counts):
        return r.top_sum(x)
    return float(np.partition(x, len(x) - r)[len(x) - r:].sum()) if r < len(x) else float(x.sum())


def _total(r) -> int:
    return int(r.counts.sum()) if isinstance(r, _Counts) else r


def _relax(WF: np.ndarray, WA: np.ndarray, r, z: np.ndarray, need: float | None, steps: int = RELAX_STEPS):
    """Weights of the node relaxation (vertex exchange, module docstring) and the bound U at them.

    Returns (z, U, base, lev_A): U = base + (the r largest of lev_A), lev_A the leverages of A at
    X = M_F + Σ z w wᵀ and base = log det X − n + Σ_F ℓ_i, evaluated afresh (a leaf R ⊆ A is
    bounded by base + Σ_R ℓ_i); base and lev_A None when X is singular (U: −∞ when the rows F ∪ A
    span fewer than n directions, else the bound at X plus a ridge)."""
    counts = r if isinstance(r, _Counts) else None
    MF = WF.T @ WF
    z = z.copy()
    X = MF + (WA.T * z) @ WA
    try:
        Xi = np.linalg.inv(np.linalg.cholesky(X))
    except np.linalg.LinAlgError:                    # the warm weights miss a direction: spread some
        z = _feasible(z, r, SPREAD) if counts is None else counts.feasible(z, SPREAD)
        X = MF + (WA.T * z) @ WA
        try:
            Xi = np.linalg.inv(np.linalg.cholesky(X))
        except np.linalg.LinAlgError:
            return z, _singular_bound(WF, WA, r), None, None
    G = WA @ (Xi.T @ Xi)                             # rows X⁻¹ w_i
    lev = np.einsum("ij,ij->i", G, WA)
    inf = np.inf
    for it in range(steps):
        if counts is None:
            a = int(np.where(z < 1.0, lev, -inf).argmax())
            b = int(np.where(z > 0.0, lev, inf).argmin())
        else:
            a, b = counts.pair(z, lev)
        la, lb = float(lev[a]), float(lev[b])
        d = la - lb
        if not d > RELAX_TOL:
            break
        ga, wb = G[a].copy(), WA[b]
        lab = float(ga @ wb)
        c = lab * lab - la * lb                      # ≤ 0 (Cauchy–Schwarz): the rank-two change is concave in t
        za, zb = float(z[a]), float(z[b])
        tmax = min(1.0 - za, zb)
        t = tmax if c >= 0 else min(tmax, d / (-2.0 * c))
        ka = G @ WA[a]                               # column a of W_A X⁻¹ W_Aᵀ
        sa = t / (1.0 + t * la)
        G -= (sa * ka)[:, None] * ga                 # X + t w_a w_aᵀ (Sherman–Morrison)
        lev -= sa * ka * ka
        gb = G[b].copy()
        kb = G @ wb
        sb = t / (1.0 - t * float(lev[b]))
        G += (sb * kb)[:, None] * gb                 # − t w_b w_bᵀ
        lev += sb * kb * kb
        z[a] = 1.0 if t == 1.0 - za else za + t
        z[b] = 0.0 if t == zb else zb - t
        if it % 16 == 15 and need is not None:
            f = np.linalg.slogdet(MF + (WA.T * z) @ WA)[1]
            gap = _top_sum(lev, r) - float(z @ lev)
            if f + gap < need - EARLY_PRUNE or f > need + EARLY * gap:   # surely pruned / surely not: stop
                break
    return (z, *_bound(WF, WA, r, z))


def _bound(WF: np.ndarray, WA: np.ndarray, r: int, z: np.ndarray):
    """U(X) at X = M_F + Σ z w wᵀ from a fresh Cholesky factor, base and the leverages of A."""
    n = WA.shape[1]
    X = WF.T @ WF + (WA.T * z) @ WA
    try:
        L = np.linalg.cholesky(X)
    except np.linalg.LinAlgError:
        return _singular_bound(WF, WA, r), None, None
    T = np.linalg.solve(L, np.vstack([WF, WA]).T)
    lev = np.einsum("ij,ij->j", T, T)
    levA = lev[len(WF):]
    base = float(2.0 * np.log(np.diag(L)).sum() - n + lev[:len(WF)].sum())
    return base + _top_sum(levA, r), base, levA


def _singular_bound(WF: np.ndarray, WA: np.ndarray, r: int) -> float:
    """−∞ when F ∪ A span fewer than n directions (every leaf singular); else U at X + ridge."""
    n = WA.shape[1]
    allw = np.vstack([WF, WA])
    s = np.linalg.svd(allw, compute_uv=False)
    if len(s) < n or not s[-1] > RANK_RTOL * max(s[0], 1e-300):
        return -np.inf
    z = np.full(len(WA), _total(r) / len(WA))
    X = WF.T @ WF + (WA.T * z) @ WA
    X = X + RANK_RTOL * np.trace(X) / n * np.eye(n)  # any X ≻ 0 gives a valid bound
    L = np.linalg.cholesky(X)
    T = np.linalg.solve(L, allw.T)
    lev = np.einsum("ij,ij->j", T, T)
    return float(2.0 * np.log(np.diag(L)).sum() - n + lev[:len(WF)].sum() + _top_sum(lev[len(WF):], r))


def _swap_search(W: np.ndarray, S: np.ndarray, fixed: Iterable[int], allowed: np.ndarray) -> np.ndarray:
    """Steepest swap ascent of log det W_SᵀW_S: the best (out, in) pair by the rank-two ratio."""
    S = np.array(sorted(int(i) for i in S), dtype=np.int64)
    fixed = set(int(i) for i in fixed)
    for _ in range(SWAP_STEPS):
        try:
            Mi = np.linalg.inv(W[S].T @ W[S])
        except np.linalg.LinAlgError:
            break
        out = np.array([i for i in S if int(i) not in fixed], dtype=np.int64)
        inn = np.setdiff1d(allowed, S)
        if not len(out) or not len(inn):
            break
        K = W[out] @ Mi @ W[inn].T                         # ℓ_ji
        lo = np.einsum("ij,jk,ik->i", W[out], Mi, W[out])
        li = np.einsum("ij,jk,ik->i", W[inn], Mi, W[inn])
        ratio = (1.0 - lo)[:, None] * (1.0 + li)[None, :] + K * K
        j, i = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if not ratio[j, i] > 1.0 + SWAP_RTOL:
            break
        S = np.sort(np.concatenate([S[S != out[j]], [inn[i]]]))
    return S


def _greedy(W: np.ndarray, k: int, require: tuple, allowed: np.ndarray) -> np.ndarray:
    """Required rows, QR pivots (projected off them) up to n rows, then largest leverage up to k."""
    n = W.shape[1]
    S = list(require)
    if len(S) < n:
        Wa = W[allowed]
        if S:
            q, _ = np.linalg.qr(W[S].T)
            Wa = Wa - (Wa @ q) @ q.T
        S += [int(allowed[i]) for i in qr_greedy(Wa, min(n, k) - len(S))]
    while len(S) < k:
        rest = np.setdiff1d(allowed, S)
        M = W[S].T @ W[S]
        try:
            lev = np.einsum("ij,ij->i", W[rest] @ np.linalg.pinv(M), W[rest])
        except np.linalg.LinAlgError:
            lev = np.linalg.norm(W[rest], axis=1)
        S.append(int(rest[int(np.argmax(lev))]))
    return np.array(sorted(S), dtype=np.int64)


def exhaustive_logdet(B: np.ndarray, k: int, require: Iterable[int] = (), exclude: Iterable[int] = ()):
    """Every set scored: (best set, its log det(B_SᵀB_S), number of sets) on the whitened basis,
    ties to the lexicographically smallest set; the same values as :func:`d_optimal`'s."""
    W, off, req, free = _space(B, k, require, exclude)
    best = _Best(W)
    r = k - len(req)
    for chunk in combination_chunks(len(free), r, CHUNK):
        best.offer(np.hstack([np.broadcast_to(np.array(req, np.int64), (len(chunk), len(req))), free[chunk]]))
    return best.set, best.value + off, comb(len(free), r)


def _earlier(deadline: float | None, t: float) -> float:
    return t if deadline is None else min(deadline, t)


def _past(deadline: float | None) -> bool:
    return deadline is not None and time.perf_counter() > deadline


def _space(B, k, require, exclude):
    """Whitened rows, offset, required rows and the free rows (allowed, not required)."""
    m = len(B)
    req = tuple(sorted({int(i) for i in require}))
    exc = {int(i) for i in exclude}
    rows = np.array([i for i in range(m) if i not in exc], dtype=np.int64)
    W, off = _whiten(B, rows, "exclude" if exc else "basis")
    free = np.array([i for i in rows if i not in set(req)], dtype=np.int64)
    # the allowed rows span R^n, so k − |R| more rows raise the rank of the required ones by as much
    # (augmentation) up to n: every set is singular exactly when rank W_R + k − |R| < n
    if req and _rank(W[list(req)]) + k - len(req) < B.shape[1]:
        raise InputError("require", f"the {len(req)} required rows span {_rank(W[list(req)])} directions: with "
                                    f"{k - len(req)} more, every set of {k} is singular")
    return W, off, req, free


def _rank(X: np.ndarray) -> int:
    s = np.linalg.svd(X, compute_uv=False)
    return int(np.count_nonzero(s > RANK_RTOL * s[0])) if len(s) and s[0] > 0 else 0


def d_optimal(B: np.ndarray, k: int, *, require: Iterable[int] = (), exclude: Iterable[int] = (),
              time_limit: float | None = None, method: str = "auto", enum_leaves: int = ENUM_LEAVES,
              branching: str = "auto") -> DOptResult:
    """The k rows of B with the largest log det(B_SᵀB_S), proven by branch and bound (or enumeration).

    Parameters
    ----------
    B : ndarray, (m, n)
        The basis, one row per candidate; finite, of rank n over the rows that may be chosen.
    k : int
        Rows to choose, n ≤ k ≤ m − |exclude|.
    require, exclude : iterable of int
        Rows in, or out of, every set (checked by the caller: disjoint, in range, |require| ≤ k).
    time_limit : float, optional
        Seconds for the tree search (the warm start not counted).
    method : {"auto", "exhaustive", "branch_and_bound"}
        ``auto`` enumerates spaces of at most ``EXHAUSTIVE_LIMIT`` sets.
    enum_leaves : int
        Nodes with at most this many leaves are scored whole (1: the tree goes down to single sets).
    branching : {"auto", "rows", "cluster"}
        Branch on single rows (in / out), on member counts of intervals of neighbouring rows
        (:class:`_ClusterTree`), or (auto) on rows for ``PROBE`` seconds and then, unfinished, on
        counts from the start (the incumbent kept).

    Returns
    -------
    DOptResult
    """
    t0 = time.perf_counter()
    B = np.asarray(B, float)
    W, off, req, free = _space(B, k, require, exclude)
    r = k - len(req)
    total = comb(len(free), r)
    if method == "exhaustive" or (method == "auto" and total <= EXHAUSTIVE_LIMIT):
        S, v, _ = exhaustive_logdet(B, k, require, exclude)
        return DOptResult(S, v, v, "exhaustive", 0.0, 0, 0, total, total, time.perf_counter() - t0, v)
    best = _Best(W)
    root = _warm_start(W, req, free, r, best)
    start = best.value
    t1 = time.perf_counter()
    deadline = None if time_limit is None else t1 + time_limit
    rows = Tree(_RowBranching(W, req, free, r, root, enum_leaves), best)
    if branching == "cluster" and root is not None:
        tree = Tree(_ClusterBranching(W, req, free, r, root, enum_leaves), best, best_first=True)
        open_bound = tree.search(deadline, at_least=1)
    else:
        tree = rows
        open_bound = rows.search(deadline if branching == "rows" else _earlier(deadline, t1 + PROBE), at_least=1)
    if branching == "auto" and open_bound > -np.inf and not _past(deadline):
        tree, open_bound = _alternate(rows, Tree(_ClusterBranching(W, req, free, r, root, enum_leaves), best,
                                                 best_first=True), deadline, open_bound)
    nodes = rows.nodes + (tree.nodes if tree is not rows else 0)
    status = "proven_optimal" if open_bound == -np.inf else "time_limit"
    bound = best.value if status == "proven_optimal" else max(best.value, open_bound)
    return DOptResult(best.set, best.value + off, bound + off, status, float(bound - best.value), nodes,
                      tree.pruned, tree.scored, total, time.perf_counter() - t0, start + off)


def _alternate(rows: Tree, cluster: Tree, deadline: float | None, open_bound: float) -> tuple[Tree, float]:
    """The row tree did not finish: count-interval branching, in turns of ``SLICE`` s with the row
    tree, on one incumbent; the tree whose counts stand (the cluster tree's unless the row tree
    finished) and the least open bound (each bounds the whole space)."""
    bounds = {"rows": open_bound}
    while True:
        bounds["cluster"] = cluster.search(_earlier(deadline, time.perf_counter() + SLICE), at_least=1)
        if bounds["cluster"] == -np.inf or _past(deadline):
            break
        bounds["rows"] = rows.search(_earlier(deadline, time.perf_counter() + SLICE), at_least=1)
        if bounds["rows"] == -np.inf or _past(deadline):
            break
    return (cluster if bounds["rows"] != -np.inf else rows), min(bounds.values())


def _warm_start(W: np.ndarray, req: tuple, free: np.ndarray, r: int, best: _Best):
    """Offer the greedy set and the root relaxation's rounding, each improved by swaps; the root
    relaxation (z, U, base, lev) — (weights, ∞, None, None) when there is nothing to relax, None
    when no row is free."""
    k = len(req) + r
    allowed = np.concatenate([np.array(req, np.int64), free])
    starts = [_greedy(W, k, req, allowed)]
    root = (_feasible(np.ones(len(free)), r), np.inf, None, None) if len(free) else None
    if len(free) > r > 0:
        root = _relax(W[list(req)], W[free], r, _feasible(np.ones(len(free)), r), None, ROOT_STEPS)
        z = root[0]
        starts.append(np.sort(np.concatenate([req, free[np.argsort(-z, kind="stable")[:r]]])).astype(np.int64))
    for s0 in starts:
        best.offer(s0[None])
        best.offer(_swap_search(W, s0, req, allowed)[None])
    return root


class _RowBranching:
    """Row branching (in / out) over (F, A, r) nodes of one whitened problem for the tree driver,
    depth first, the "in" child first (module docstring): a node's relaxation, the dual fixing of
    rows, the rounding offered, then the row of the largest weight branched on."""

    def __init__(self, W: np.ndarray, req: tuple, free: np.ndarray, r: int, root, enum_leaves: int = ENUM_LEAVES):
        self.W, self.req, self.free, self.r, self.enum_leaves = W, req, free, r, enum_leaves
        self.root_relaxation = root

    def root(self, tree) -> Children | None:
        F = np.array(self.req, np.int64)
        if self.root_relaxation is None:             # nothing free: the one set of the required rows
            self._leaves(tree, F, self.free, 0, None, None)
            return None
        z, U, base, lev = self.root_relaxation
        tree.nodes += 1
        return self._node(tree, F, self.free, self.r, z, U, base, lev)

    def expand(self, tree, child) -> Children | None:
        ch, i = child
        F, A, r, z, base, lev = ch.data[i]
        return self._node(tree, F, A, r, z, float(ch.bounds[i]), base, lev)

    def _leaves(self, tree, F: np.ndarray, A: np.ndarray, r: int, base: float | None, lev: np.ndarray | None) -> None:
        """Score the leaves F ∪ R, R ⊆ A, |R| = r, that the bound base + Σ_R ℓ_i cannot prune."""
        pos = subsets(len(A), r)
        best = tree.incumbent
        if lev is not None and r:
            keep = base + lev[pos].sum(axis=1) >= best.need
            tree.count(pruned=int(len(pos) - keep.sum()))
            pos = pos[keep]
        sets = A[pos]
        tree.count(scored=len(sets))
        best.offer(np.hstack([np.broadcast_to(F, (len(sets), len(F))), sets]))

    def _node(self, tree, F: np.ndarray, A: np.ndarray, r: int, z: np.ndarray, ub: float,
              base: float | None, lev: np.ndarray | None) -> Children | None:
        best = tree.incumbent
        while True:
            leaves = comb(len(A), r)
            if not ub >= best.need:
                tree.count(pruned=leaves)
                return None
            if r == 0 or len(A) == r or leaves <= self.enum_leaves:
                self._leaves(tree, F, A, r, base, lev)
                return None
            fixed = self._fix(tree, F, A, r, z, ub)
            if fixed is None:
                return None
            F, A, r, z, ub, base, lev, u_in, u_out, done = fixed
            if done:
                break
        j = int(np.lexsort((-lev, -z))[0])          # the largest weight (ties: leverage)
        rest = np.arange(len(A)) != j
        kids = [(np.concatenate([F, A[j:j + 1]]), A[rest], r - 1, z[rest], base + float(lev[j]), lev[rest]),
                (F, A[rest], r, z[rest], base, lev[rest])]
        return Children(np.array([u_in[j], u_out[j]], dtype=float),
                        np.array([comb(len(A) - 1, r - 1), comb(len(A) - 1, r)], dtype=object), kids)

    def _fix(self, tree, F, A, r, z, ub):
        """One round of a node's relaxation and dual fixing: None when every leaf is pruned, else the
        node after fixing, its children's bounds per row (in, out) and whether nothing was fixed."""
        best, W = tree.incumbent, self.W
        leaves = comb(len(A), r)
        z, U, base, lev = _relax(W[F], W[A], r, _feasible(z, r), best.need)
        ub = min(ub, U)
        if lev is None or not ub >= best.need:
            tree.count(pruned=leaves)
            return None
        order = np.argsort(-lev, kind="stable")
        best.offer(np.concatenate([F, A[order[:r]]])[None])       # the rounded relaxation
        top = np.zeros(len(A), bool)
        top[order[:r]] = True
        lr, lr1 = lev[order[r - 1]], lev[order[r]]
        u_in = np.minimum(ub, np.where(top, U, U - lr + lev))
        u_out = np.minimum(ub, np.where(top, U - lev + lr1, U))
        out = u_in < best.need
        inn = u_out < best.need
        if inn.sum() > r:                        # more rows needed than places: every leaf pruned
            tree.count(pruned=leaves)
            return None
        if not (out.any() or inn.any()):
            return F, A, r, z, ub, base, lev, u_in, u_out, True
        keep = ~(out | inn)
        F = np.concatenate([F, A[inn]])
        base += float(lev[inn].sum())
        r2 = r - int(inn.sum())
        tree.count(pruned=leaves - comb(int(keep.sum()), r2))
        if int(keep.sum()) < r2:
            return None
        return F, A[keep], r2, z[keep], ub, base, lev[keep], None, None, False


class _ClusterBranching:
    """Branching on member counts of intervals of neighbouring free rows.

    A node is a list of intervals (lo, hi, c) of the free rows in index order (neighbouring DOFs
    of a line of nodes are neighbouring rows) with counts c; its leaves are the sets R ∪ S with
    exactly c rows of S in each interval — Π C(hi − lo, c) of them.  Branching halves the longest
    interval with 0 < c < its length into I₁, I₂ and makes the children c₁ = max(0, c − |I₂|) …
    min(c, |I₁|), c₂ = c − c₁: every leaf lies in exactly one.  Intervals with c = 0 are out,
    those taken whole are in (fixed).  The bound is the node bound of the module docstring with
    the counts kept: Σ_A z = r becomes Σ_I z = c_I, so the linear term's maximum is the sum over
    the intervals of their c_I largest leverages, and the vertex exchange moves weight within an
    interval.  A child's bound at its parent's X replaces the parent interval's top-c sum by
    its halves' top-c₁ and top-c₂ sums.  Where neighbouring rows are nearly equal, 0/1 branching
    leaves the relaxation's value unchanged (a neighbour takes the weight) while counts confine
    it: on the beam's 8 modes at 300 points (k = 10) the relaxation with a good set's counts over
    intervals of 25, 12 and 6 rows lies 0.095, 0.039 and 0.010 nats above that set's log det, the
    plain relaxation 0.32.
    """

    def __init__(self, W: np.ndarray, req: tuple, free: np.ndarray, r: int, root, enum_leaves: int = ENUM_LEAVES):
        self.W, self.req, self.free, self.r = W, np.array(req, np.int64), free, r
        self.enum_leaves = enum_leaves
        self.z0, self.ub0 = root[0], root[1]          # the root relaxation's weights and bound

    def root(self, tree) -> Children:
        """The root as the one open child, with the row tree's root bound."""
        return Children(np.array([self.ub0], dtype=float), np.array([comb(len(self.free), self.r)], dtype=object),
                        [(((0, len(self.free), self.r),), self.z0)])

    def expand(self, tree, child) -> Children | None:
        ch, i = child
        intervals, z = ch.data[i]
        return self._node(tree, intervals, z, float(ch.bounds[i]))

    def _node(self, tree, intervals: tuple, z: np.ndarray, ub: float) -> Children | None:
        best = tree.incumbent
        leaves = 1
        for lo, hi, c in intervals:
            leaves *= comb(hi - lo, c)
        whole = [np.arange(lo, hi) for lo, hi, c in intervals if c == hi - lo]
        part = [(lo, hi, c) for lo, hi, c in intervals if 0 < c < hi - lo]
        F = np.concatenate([self.req, *(self.free[w] for w in whole)]).astype(np.int64)
        if not part or leaves <= self.enum_leaves:
            self._leaves(tree, F, part, leaves)
            return None
        idx = np.concatenate([np.arange(lo, hi) for lo, hi, c in part])
        starts = np.cumsum([0] + [hi - lo for lo, hi, c in part[:-1]])
        counts = _Counts(starts, np.array([c for lo, hi, c in part]))
        zA, U, base, lev = _relax(self.W[F], self.W[self.free[idx]], counts, counts.feasible(z[idx]), best.need)
        ub = min(ub, U)
        if lev is None or not ub >= best.need:
            tree.count(pruned=leaves)
            return None
        z = z.copy()
        z[idx] = zA
        tops = [np.sort(lev[a:a + hi - lo])[::-1][:c].sum() for (lo, hi, c), a in zip(part, starts)]
        rounded = [self.free[lo + np.argsort(-lev[a:a + hi - lo], kind="stable")[:c]]
                   for (lo, hi, c), a in zip(part, starts)]
        best.offer(np.concatenate([F, *rounded])[None])
        return self._split(intervals, part, starts, lev, tops, z, U, ub, leaves)

    def _split(self, intervals, part, starts, lev, tops, z, U, ub, leaves) -> Children:
        """The children of the longest split interval halved, their bounds at the parent's X."""
        j = max(range(len(part)), key=lambda i: part[i][1] - part[i][0])
        lo, hi, c = part[j]
        seg = lev[starts[j]:starts[j] + hi - lo]
        mid = (lo + hi) // 2
        s1, s2 = np.sort(seg[:mid - lo])[::-1], np.sort(seg[mid - lo:])[::-1]
        rest = [iv for iv in intervals if iv != part[j]]
        bounds, counts, data = [], [], []
        for c1 in range(max(0, c - (hi - mid)), min(c, mid - lo) + 1):
            bounds.append(min(float(U - tops[j] + s1[:c1].sum() + s2[:c - c1].sum()), ub))
            counts.append(comb(mid - lo, c1) * comb(hi - mid, c - c1) * (leaves // comb(hi - lo, c)))
            data.append((tuple(sorted((*rest, (lo, mid, c1), (mid, hi, c - c1)))), z))
        return Children(np.array(bounds), np.array(counts, dtype=object), data)

    def _leaves(self, tree, F: np.ndarray, part: list, leaves: int) -> None:
        """Score every leaf: the product of each interval's c-subsets."""
        sets = np.empty((1, 0), np.int64)
        for lo, hi, c in part:
            sub = self.free[lo + subsets(hi - lo, c)]
            sets = np.hstack([np.repeat(sets, len(sub), axis=0), np.tile(sub, (len(sets), 1))])
        tree.count(scored=leaves)
        tree.incumbent.offer(np.hstack([np.broadcast_to(F, (len(sets), len(F))), sets]))
