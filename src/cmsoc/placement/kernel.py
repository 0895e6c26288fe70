"""The prefix-scoring kernel of the exhaustive enumeration: one block of (n_a−1)-prefixes ×
all later candidates, its minors from prefix cofactors, filtered against the running tally.

Notation (as in :mod:`cmsoc.placement.scoring`): a set S has window minors m_k,
k = 0 … n_c; write a = |m_0|, c = |m_{n_c}| and Π = Π_{c∈S} ‖b_c‖.  Then

    ln κ = −ln a,   |ln λ| = |ln a − ln c|,   s = |ln λ| + ln κ = ln max(1/c, c/a²).

A block's minors come from :meth:`Scorer.prefix_minors` (one matrix product per
window), which agree with the scorer's to |Δm| ≤ ε Π, ε = :func:`rounding_bound`.
They only *filter*; every set the block reports is rescored by
:meth:`Scorer.__call__`, so the values in the tally are the scorer's, bit for bit.

Degeneracy.  With the relative minor ρ = min_k |m_k| / Π and the fast minors'
error band β = 2ε, a set is surely usable when ρ > rtol + β, surely
degenerate when ρ ≤ rtol − β, and rescored exactly in between (and wherever ρ
is nan).

Margins.  The fast value of ln|m_k| is off by at most ε/ρ_k ≤ ε/ρ to first
order, the score (two ln a and one ln c) by 3ε/ρ, and a comparison of two such
values by twice that: d = min(δ, 6ε/ρ) per set, with the block-wide
δ = 6ε / (rtol − β) valid for every usable set (ρ > rtol − β); δ ≥ ½ (or
rtol ≤ β) disables the bucket stage.  Front comparisons add the grid's 2ρ_P
(``PARETO_RTOL``: values one cell apart may be alike): δ_g = δ + 2ρ_P, d_g = d + 2ρ_P.

Stage 1: buckets of |m_0|.  The float64 bits of a shifted right by 49 keep
the exponent and 3 mantissa bits: 8 buckets per octave, each a range
[a_lo, a_hi) (:func:`_bucket_edges`).  For a bucket:

* front — every front point (x_i, y_i) with y_i ≤ −ln a_hi − δ_g is below every
  set of the bucket in ln κ, so such a set can only survive if
  |ln a − ln c| < X* + δ_g, X* the least x_i among those points:
  c ∈ [a_lo e^{−X*−δ_g}, a_hi e^{X*+δ_g}];
* top-K — with τ the K-th best score, s ≤ τ + δ  ⇔  e^{−τ−δ} ≤ c ≤ e^{τ+δ} a²,
  so c ∈ [e^{−τ−δ}, e^{τ+δ} a_hi²].

A set is kept when c lies in the hull of the two intervals — one gather and
two comparisons per set (:class:`Filter`, :func:`build_filter`).  For n_c = 0
(λ ≡ 1) |ln λ| = 0 exactly and a set under a front point is dominated outright.

Stage 2: the survivors' fast values with their own margin d: kept if
s ≤ τ + d, or if no front point has y_i ≤ y − d_g and x_i ≤ x − d_g
(x exact when n_c = 0) — then rescored exactly and reduced to their front,
top-K and best κ (:func:`~cmsoc.placement.tally.reduce_exact`).  The least κ
is never dominated in stage 2 (no point lies 2 cells below it), so best κ
survives as well.

Plot sample: each usable set is drawn with probability τ0 and a key
u ~ U[0, τ0) (see :mod:`cmsoc.placement.tally`), seeded by the block's position.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from math import comb

import numpy as np

from ..tolerances import PARETO_RTOL
from ..engine.subsets import block_sets, lex_order
from .scoring import Scorer, Scores, rounding_bound
from .tally import Tally, empty_scores, log_axes, reduce_exact

__all__ = ["BLOCK", "Block", "BlockSummary", "Filter", "RunningFilter", "build_filter", "prefix_setup",
           "score_block"]

BLOCK = 1 << 18              # sets per block: 2 MiB per float array, ~40 MiB peak with 2 threads (2^16–2^19 measured)
_SHIFT = 49                  # float64 bits >> 49: 8 buckets per octave of |m_0|
_NKEY = 1 << (63 - _SHIFT)


@lru_cache(maxsize=1)
def _bucket_edges():
    """|m_0| range [a_lo, a_hi) of each float64-bits bucket, and −ln a_hi, a_hi²."""
    keys = np.arange(_NKEY + 1, dtype=np.int64)
    edges = (np.minimum(keys, _NKEY - 1) << _SHIFT).view(np.float64).copy()
    edges[-1] = np.inf
    edges[~np.isfinite(edges)] = np.inf
    a_lo, a_hi = edges[:-1], edges[1:]
    with np.errstate(divide="ignore", over="ignore"):
        return a_lo, a_hi, -np.log(a_hi), a_hi * a_hi, ~np.isfinite(a_lo)


def prefix_setup(scorer: Scorer, sample_size: int, fraction: float | None):
    """(β, δ) margins of the fast minors and the sample probability τ0 of the prefix enumeration."""
    scorer._plan                                            # build the cofactor plan once, before the threads
    rb = rounding_bound(scorer.n_a)
    band = 2.0 * rb
    slack = scorer.rtol - band
    delta = 6.0 * rb / slack if slack > 0 else np.inf
    if not delta < 0.5:
        delta = np.inf
    total = comb(scorer.n_cand, scorer.n_a)
    sure = total if fraction is None else max(1, int(total * fraction))
    return (band, delta), min(1.0, 3.0 * sample_size / sure)


@dataclass(frozen=True, eq=False)
class Filter:
    """What a block needs of the running tally: bucket bounds on |m_K| given |m_0| (stage 1), the
    front staircase and the top-K threshold (stage 2), with margins covering the rounding of the
    fast minors.  ``None`` tables: nothing known yet, rescore the block exactly."""

    lo: np.ndarray | None
    hi: np.ndarray | None
    log_tau: float                  # K-th best score (inf while the top is not full)
    front_y: np.ndarray             # front ln κ ascending
    front_x: np.ndarray             # running min of |ln λ| along front_y


def build_filter(tally: Tally, delta: float, exact_x: bool = False) -> Filter:
    """The :class:`Filter` of the tally's front and top-K; ``exact_x``: n_m = n_a, λ ≡ 1 exactly,
    so |ln λ| = 0 needs no margin."""
    tau = np.inf
    if tally.top is not None and len(tally.top.sets) >= tally.top_k:
        tau = float(tally.top.score[tally.top_k - 1])
    if tally.front is None or not len(tally.front.sets):
        return Filter(None, None, tau, np.empty(0), np.empty(0))
    x, y = log_axes(tally.front)
    o = np.argsort(y, kind="stable")
    fy, fx = y[o], np.minimum.accumulate(x[o])
    if not np.isfinite(tau) or not np.isfinite(delta):
        return Filter(None, None, tau, fy, fx)
    a_lo, a_hi, nlog_hi, a_hi2, bad = _bucket_edges()
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        # front: sets in the bucket are dominated by every front point with ln κ_i ≤ −ln a_hi − δ, so
        # they survive only if |ln λ| < X* + δ, X* = the least |ln λ| among those points
        dg = delta + 2 * PARETO_RTOL                         # the front's grid: one cell apart may be alike
        cnt = np.searchsorted(fy, nlog_hi - dg, side="right")
        xs = np.where(cnt > 0, fx[np.maximum(cnt - 1, 0)], np.inf) + (0.0 if exact_x else dg)
        fin = np.isfinite(xs)
        lo = np.where(fin, a_lo * np.exp(-xs), 0.0)
        hi = np.where(fin, a_hi * np.exp(xs), np.inf)
        if exact_x:                                          # |ln λ| = 0 ≥ X* = 0: dominated
            lo[fin], hi[fin] = np.inf, -np.inf
        # top-K: score = ln max(1/|m_K|, |m_K|/|m_0|²) ≤ τ + δ  ⇔  e^{−τ−δ} ≤ |m_K| ≤ e^{τ+δ} |m_0|²
        t_lo, t_hi = np.exp(-(tau + delta)), np.exp(tau + delta) * a_hi2
        some = t_lo <= t_hi
        lo = np.where(some, np.minimum(lo, t_lo), lo)
        hi = np.where(some, np.maximum(hi, t_hi), hi)
        out = bad | np.isnan(lo) | np.isnan(hi)                # inf/nan |m_0|: let through
        lo[out], hi[out] = 0.0, np.inf
    return Filter(lo, hi, tau, fy, fx)


class RunningFilter:
    """The :class:`Filter` of a tally that is being merged into: rebuilt when its front or top-K
    has been replaced (a tally replaces them, never changes them in place)."""

    def __init__(self, tally: Tally, delta: float, exact_x: bool):
        self.tally, self.delta, self.exact_x = tally, delta, exact_x
        self._seen = None
        self._filter = None

    def current(self) -> Filter:
        state = (id(self.tally.front), id(self.tally.top))
        if state != self._seen:
            self._filter, self._seen = build_filter(self.tally, self.delta, self.exact_x), state
        return self._filter


@dataclass(frozen=True, eq=False)
class BlockSummary:
    """What a block contributes to the tally (:meth:`~cmsoc.placement.tally.Tally.merge_block`)."""

    n: int
    n_mirrored: int
    n_degenerate: int
    degenerate_examples: np.ndarray      # ≤ 20 lexicographically smallest degenerate sets
    front: Scores
    top: Scores
    best_kappa: Scores | None
    sample: np.ndarray               # sets, with uniform keys: the smallest keys form the plot sample
    sample_keys: np.ndarray


@dataclass(frozen=True)
class Block:
    """One block of the prefix enumeration: prefixes ``P`` × candidates ``start …``, ``masked`` when
    only the candidates after each prefix's last member count; ``seed`` of its sample draws."""

    P: np.ndarray
    start: int
    masked: bool
    seed: tuple


def score_block(scorer: Scorer, block: Block, flt: Filter, mirror, top_k, tau0, margin) -> BlockSummary:
    """Score a block: counts, degenerate examples, the exact front, top-K and best κ of the sets
    that pass ``flt`` and the block's sample draws (``margin`` = (β, δ) of :func:`prefix_setup`)."""
    band, delta = margin
    P, start = block.P, block.start
    L = scorer.n_cand - start
    M = scorer.prefix_minors(P, start)                       # (W, R, L)
    np.abs(M, out=M)
    a, c = M[0], M[-1]
    mn = M.min(axis=0) if len(M) > 1 else a
    with np.errstate(divide="ignore", over="ignore", invalid="ignore"):
        inv = np.where(scorer.idle | (scorer.norm <= 0), 0.0, 1.0 / scorer.norm)
        rinv = np.prod(inv[P], axis=1) if scorer.n_a > 1 else np.ones(1)
        rel = mn * rinv[:, None]
        rel *= inv[start:][None, :]
    valid, n_mirrored = _counted(block, L, mirror)
    ok, n_eval, n_ok, deg_examples = _usable(scorer, block, rel, valid, band)
    idx = _survivors(scorer, flt, ok, a, c, rel, delta)
    sample, keys = _sample_draws(block, ok, n_ok, tau0, L)
    if len(idx):
        front, top, best = reduce_exact(scorer(block_sets(P, start, L, idx)), top_k)
    else:
        front = top = empty_scores(scorer.n_a)
        best = None
    return BlockSummary(n_eval, n_mirrored, n_eval - n_ok, deg_examples, front, top, best, sample, keys)


def _counted(block: Block, L: int, mirror):
    """The (R, L) mask of the block's sets that count (later last member, canonical under ``mirror``;
    None: all) and the number skipped as mirror images."""
    from .candidates import canonical

    P, start = block.P, block.start
    R = len(P)
    valid = None
    if block.masked:
        valid = np.arange(start, start + L)[None, :] > P[:, -1][:, None]
    n_mirrored = 0
    if mirror is not None:
        canon = canonical(block_sets(P, start, L), mirror).reshape(R, L)
        if valid is not None:
            n_mirrored = int(np.count_nonzero(valid & ~canon))
            valid &= canon
        else:
            n_mirrored = int(R * L - np.count_nonzero(canon))
            valid = canon
    return valid, n_mirrored


def _usable(scorer: Scorer, block: Block, rel, valid, band):
    """The usable sets (surely, or rescored where ρ is within β of rtol), their counts and the ≤ 20
    lexicographically smallest degenerate sets."""
    P, start = block.P, block.start
    L = scorer.n_cand - start
    ok = rel > scorer.rtol + band                            # surely non-degenerate (nan: not)
    if valid is not None:
        ok &= valid
    n_eval = int(np.count_nonzero(valid)) if valid is not None else len(P) * L
    n_ok = int(np.count_nonzero(ok))
    deg_examples = np.empty((0, scorer.n_a), np.int64)
    if n_ok < n_eval:                                        # degenerate, or too close to rtol to tell
        with np.errstate(invalid="ignore"):
            amb = ~ok & ~(rel <= scorer.rtol - band)
        if valid is not None:
            amb &= valid
        ai = np.flatnonzero(amb)
        if len(ai):
            ex = scorer(block_sets(P, start, L, ai))
            ok.ravel()[ai[~ex.degenerate]] = True
            n_ok = int(np.count_nonzero(ok))
        if n_ok < n_eval:
            deg = ~ok if valid is None else valid & ~ok
            rows = np.flatnonzero(deg.any(axis=1))
            rows = rows[lex_order(P[rows])[:20]]
            r, l = np.nonzero(deg[rows])
            ds = np.hstack([P[rows][r], (l + start)[:, None]])
            deg_examples = ds[lex_order(ds)[:20]]
    return ok, n_eval, n_ok, deg_examples


def _survivors(scorer: Scorer, flt: Filter, ok, a, c, rel, delta) -> np.ndarray:
    """Flat positions of the usable sets that may enter the front, the top-K or best κ (stages 1, 2)."""
    if flt.lo is None:
        return np.flatnonzero(ok)
    key = a.view(np.int64) >> _SHIFT
    cand = ok & (c >= flt.lo[key]) & (c <= flt.hi[key])
    idx = np.flatnonzero(cand)
    if len(idx):                                         # stage 2: fast values, per-set margins
        av, cv = a.ravel()[idx], c.ravel()[idx]
        d = np.minimum(delta, 6.0 * rounding_bound(scorer.n_a) / rel.ravel()[idx])
        la, lc = np.log(av), np.log(cv)
        keep = np.maximum(-lc, lc - 2 * la) <= flt.log_tau + d
        x, y = np.abs(la - lc), -la
        dg = d + 2 * PARETO_RTOL                            # values one grid cell apart may be alike
        cnt = np.searchsorted(flt.front_y, y - dg, side="right")
        xd = x if scorer.n_c == 0 else x - dg               # n_c = 0: λ ≡ 1, |ln λ| = 0 exactly
        dominated = (cnt > 0) & (flt.front_x[np.maximum(cnt - 1, 0)] <= xd)
        idx = idx[keep | ~dominated]
    return idx


def _sample_draws(block: Block, ok, n_ok: int, tau0: float, L: int):
    """Plot sample: each usable set independently with probability tau0, with a uniform key below tau0
    (the sets are scored once, when the sample is final)."""
    rng = np.random.default_rng(block.seed)
    k = int(rng.binomial(n_ok, tau0)) if n_ok else 0
    pick = np.sort(rng.choice(n_ok, size=k, replace=False)) if k else np.empty(0, np.int64)
    if k and n_ok < len(block.P) * L:
        pick = np.flatnonzero(ok)[pick]
    keys = rng.random(k) * tau0
    return block_sets(block.P, block.start, L, pick), keys
