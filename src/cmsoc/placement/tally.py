"""The tally of scored sets: Pareto front, top-K, best κ, degenerate count and a plot sample,
kept in memory bounded by the chunk size whatever the number of sets.

A set S is a point (x, y) = (|ln λ|, ln κ), both minimised; its scalar score is
s = x + y (:class:`~cmsoc.placement.scoring.Scores`).

Pareto front.  x and y are logarithms, so they are compared on a grid of
ρ = ``PARETO_RTOL`` — a relative tolerance on λ and κ:

    x̂ = round(x / ρ),  ŷ = round(y / ρ),   S dominates T  ⇔  x̂_S ≤ x̂_T, ŷ_S ≤ ŷ_T, (x̂_S, ŷ_S) ≠ (x̂_T, ŷ_T).

Sets equal up to rounding (mirror images, whose minors agree to the last
bits) fall in the same cell and are kept or dropped together.  On the grid
dominance is exact, hence transitive: the front of the union of two chunks
is the front of the union of their fronts, so chunks are reduced on their
own and merged in any grouping (:func:`pareto_mask`).

Top-K.  A chunk contributes every finite score ≤ its K-th smallest, ties at
the boundary included; the merge keeps the first K by (score, then the set's
indices lexicographically), which is the first K of the whole enumeration in
that order whatever the chunking.

Best κ.  The least κ over the usable sets; among equal κ the lexicographically
smallest set (:meth:`Tally.merge_stats`; :meth:`Tally.merge`, for chunks in
enumeration order, keeps the first).

Plot sample.  The prefix enumeration draws each usable set independently with
probability τ0 and gives it a key u ~ U[0, τ0) — together, a key u ~ U[0, 1)
for every set, kept when u < τ0.  The ``sample_size`` smallest keys overall are
then a uniform sample without replacement of the usable sets (when at least
that many were drawn); the pending draws are cut to the smallest keys whenever
they exceed 4 × ``sample_size`` (:meth:`Tally.add_sample`, :meth:`Tally.flush_sample`),
so memory stays bounded.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..tolerances import PARETO_RTOL
from ..engine.subsets import lex_order
from .scoring import Scorer, Scores

__all__ = ["ChunkSummary", "Tally", "concat", "empty_scores", "log_axes", "pareto_mask", "ranked", "reduce_exact",
           "row_keys", "summarise", "take"]


def pareto_mask(x: np.ndarray, y: np.ndarray, rtol: float = PARETO_RTOL) -> np.ndarray:
    """Non-dominated points when minimising both x = |ln λ| and y = ln κ.

    x and y are logarithms, so they are compared on a grid of ``rtol`` — a
    relative tolerance on λ and κ: sets equal up to rounding (mirror images,
    whose minors agree to the last bits) are alike, kept or dropped together.
    On the grid dominance is exact, hence transitive, and the front of merged
    chunks does not depend on the chunking.
    """
    with np.errstate(invalid="ignore"):
        xq = np.nan_to_num(np.round(np.asarray(x, float) / rtol), nan=np.inf)
        yq = np.nan_to_num(np.round(np.asarray(y, float) / rtol), nan=np.inf)
    mask = np.zeros(len(xq), bool)
    if not len(xq):
        return mask
    order = np.lexsort((yq, xq))
    xs, ys = xq[order], yq[order]
    starts = np.flatnonzero(np.r_[True, xs[1:] != xs[:-1]])        # groups of equal x, y ascending within
    gid = np.cumsum(np.r_[True, xs[1:] != xs[:-1]]) - 1
    gmin = ys[starts]
    before = np.r_[np.inf, np.minimum.accumulate(gmin)[:-1]]       # least y of every smaller x
    keep = (ys == gmin[gid]) & (ys < before[gid])
    mask[order[keep]] = True
    return mask


@dataclass(frozen=True, eq=False)
class ChunkSummary:
    """What a chunk of scored sets contributes to the tally: small, so chunks can be
    summarised in parallel and merged cheaply."""

    n: int
    n_degenerate: int
    degenerate_examples: np.ndarray
    front: Scores
    top: Scores
    best_kappa: Scores | None
    sample: Scores


def summarise(s: Scores, top_k: int, sample: int, seed: int) -> ChunkSummary:
    """The :class:`ChunkSummary` of a chunk of scored sets (a seeded sample of ``sample`` usable sets)."""
    deg = s.degenerate
    score = s.score
    x, y = log_axes(s)
    x, y = np.where(deg, np.inf, x), np.where(deg, np.inf, y)
    cand = np.flatnonzero(_front_prefilter(x, y))
    front = take(s, cand[pareto_mask(x[cand], y[cand])])
    idx = _top_candidates(score, top_k)
    kap = np.where(np.isfinite(s.kappa) & ~deg, s.kappa, np.inf)       # best κ among usable sets
    j = int(np.argmin(kap)) if len(kap) else -1
    best = take(s, np.array([j])) if j >= 0 and np.isfinite(kap[j]) else None
    ok = np.flatnonzero(~deg)
    pick = ok[np.random.default_rng(seed).integers(0, len(ok), size=min(sample, len(ok)))] if len(ok) else ok
    return ChunkSummary(len(deg), int(deg.sum()), s.sets[deg][:20], front, take(s, idx), best, take(s, pick))


def _top_candidates(score: np.ndarray, top_k: int) -> np.ndarray:
    """Indices of the finite scores ≤ the top_k-th smallest, ties at the boundary included
    (argpartition alone would pick an arbitrary subset of them, and the merge's
    lexicographic tie-break would then depend on the chunking)."""
    if len(score) > top_k:
        kth = np.partition(score, top_k - 1)[top_k - 1]
        idx = np.flatnonzero(score <= kth)
    else:
        idx = np.arange(len(score))
    return idx[np.isfinite(score[idx])]


def _front_prefilter(x: np.ndarray, y: np.ndarray, bins: int = 2048) -> np.ndarray:
    """Points not dominated by the best point of any bin further left in x (cheap, exact superset)."""
    finite = np.isfinite(x) & np.isfinite(y)
    if not finite.any():
        return finite
    lo, hi = x[finite].min(), x[finite].max()
    slack = 2 * PARETO_RTOL                                   # the front's grid: one cell apart may be alike
    if hi <= lo:
        return finite & (y <= y[finite].min() + slack)
    pos = np.where(finite, (x - lo) / (hi - lo) * (bins - 1), 0.0)
    k = np.clip(pos.astype(np.int64), 0, bins - 1)
    best = np.full(bins, np.inf)
    np.minimum.at(best, k[finite], y[finite])
    left = np.concatenate([[np.inf], np.minimum.accumulate(best)[:-1]])     # best y strictly left of each bin
    return finite & (y <= left[k] + slack)


@dataclass
class Tally:
    """Streaming summary of scored sets: front, top-K, degenerate count and a plot sample.

    Whenever the front or the top-K changes it is replaced by a new object, never changed in
    place: a filter built from them (:mod:`.kernel`) tells a change by their identity."""

    top_k: int
    sample_size: int = 20000
    seed: int = 0
    n_evaluated: int = 0
    n_degenerate: int = 0
    n_mirrored: int = 0          # sets skipped as mirror images
    degenerate_examples: list = field(default_factory=list)
    front: Scores | None = None
    top: Scores | None = None
    sample: Scores | None = None
    best_kappa: Scores | None = None
    record: list | None = field(default=None, repr=False)    # a list: the sets given to add() go there too
    _pending: list = field(default_factory=list, repr=False)      # prefix enumeration's sample draws
    _n_pending: int = field(default=0, repr=False)

    def add(self, s: Scores) -> None:
        """Add scored sets (summarised as one chunk); with ``record`` a list, their sets are kept there
        (branch and bound counts the sets it scores besides them once, :func:`row_keys`)."""
        if self.record is not None:
            self.record.append(row_keys(s.sets))
        self.merge(summarise(s, self.top_k, self.sample_size, self.seed + self.n_evaluated))

    def include(self, s: Scores) -> None:
        """Sets scored and counted elsewhere (branch and bound's best): into the front, top-K and best
        κ, not into the counts or the plot sample."""
        c = summarise(s, self.top_k, 0, self.seed)
        self.merge(ChunkSummary(0, 0, c.degenerate_examples[:0], c.front, c.top, c.best_kappa, c.sample))

    def merge(self, c: ChunkSummary) -> None:
        """Merge a chunk's summary (chunks in enumeration order: the first of equal best κ stays)."""
        self.n_evaluated += c.n
        self.n_degenerate += c.n_degenerate
        room = 20 - len(self.degenerate_examples)
        self.degenerate_examples += [tuple(int(v) for v in r) for r in c.degenerate_examples[:max(room, 0)]]
        if len(c.front.sets):
            self.front = _front(_unique(concat(self.front, c.front)))
        if len(c.top.sets):
            self.top = self._merged_top(c.top)
        if c.best_kappa is not None and (self.best_kappa is None or c.best_kappa.kappa[0] < self.best_kappa.kappa[0]):
            self.best_kappa = c.best_kappa
        self.sample = concat(self.sample, c.sample)
        if len(self.sample.sets) > self.sample_size:
            keep = np.random.default_rng(self.seed).choice(len(self.sample.sets), self.sample_size, replace=False)
            self.sample = take(self.sample, np.sort(keep))

    def merge_stats(self, c) -> None:
        """Counts, degenerate examples, front, top-K and best κ of a block (or of a chunk's summary):
        independent of the order of the merges (ties go to the lexicographically smaller set)."""
        self.n_evaluated += c.n
        self.n_mirrored += c.n_mirrored
        self.n_degenerate += c.n_degenerate
        if len(c.degenerate_examples):
            ex = np.array(self.degenerate_examples + [tuple(int(v) for v in r) for r in c.degenerate_examples])
            ex = ex[lex_order(ex)]
            self.degenerate_examples = [tuple(int(v) for v in r) for r in ex[:20]]
        if len(c.front.sets):
            merged = _unique(concat(self.front, c.front))
            merged = take(merged, lex_order(merged.sets))
            front = _front(merged)
            if self.front is None or not np.array_equal(front.sets, self.front.sets):
                self.front = front                          # (unchanged: same object, the filter stays)
        if len(c.top.sets):
            top = self._merged_top(c.top)
            if self.top is None or not np.array_equal(top.sets, self.top.sets):
                self.top = top
        if c.best_kappa is not None:
            b = self.best_kappa
            if b is None or c.best_kappa.kappa[0] < b.kappa[0] or (
                    c.best_kappa.kappa[0] == b.kappa[0] and tuple(c.best_kappa.sets[0]) < tuple(b.sets[0])):
                self.best_kappa = c.best_kappa

    def merge_block(self, c) -> None:
        """Merge a block of the prefix enumeration (:class:`~.kernel.BlockSummary`; blocks are not in
        lexicographic order: ties go to the smaller set), its sample draws included."""
        self.merge_stats(c)
        self.add_sample(c.sample, c.sample_keys)

    def add_sample(self, sets: np.ndarray, keys: np.ndarray) -> None:
        """A block's sample draws (the final sample depends on the order: blocks in enumeration order)."""
        if len(sets):
            self._pending.append((sets, keys))
            self._n_pending += len(sets)
            if self._n_pending > 4 * self.sample_size:
                self.flush_sample()

    def flush_sample(self, scorer: Scorer | None = None) -> None:
        """Keep the sample_size smallest keys of the blocks' pending samples; with ``scorer``,
        score them and merge them with the sample (whose sets are kept first)."""
        if self._pending:
            sets = np.concatenate([s for s, _ in self._pending])
            keys = np.concatenate([k for _, k in self._pending])
            if len(keys) > self.sample_size:
                keep = np.argpartition(keys, self.sample_size - 1)[: self.sample_size]
                sets, keys = sets[keep], keys[keep]
            self._pending, self._n_pending = [(sets, keys)], len(keys)
        if scorer is None or not self._pending:
            return
        sets, keys = self._pending[0]
        self._pending, self._n_pending = [], 0
        order = np.argsort(keys, kind="stable")
        have = 0 if self.sample is None else len(self.sample.sets)
        keep = order[: max(self.sample_size - have, 0)]
        if len(keep):
            self.sample = concat(self.sample, scorer(sets[np.sort(keep)]))

    def _merged_top(self, top: Scores) -> Scores:
        """The first top_k of the tally's top-K and ``top`` together, each set once."""
        return ranked(_unique(concat(self.top, top)), self.top_k)


def row_keys(sets: np.ndarray) -> np.ndarray:
    """One comparable key per set (row of sorted candidate indices): its bytes, for np.unique,
    np.isin and np.searchsorted."""
    rows = np.ascontiguousarray(sets, dtype=np.int64)
    return rows.view(np.dtype((np.void, rows.shape[1] * 8))).ravel()


def ranked(s: Scores, k: int) -> Scores:
    """The first ``k`` sets by score, then by their indices (lexicographically)."""
    return take(s, np.lexsort(tuple(s.sets[:, ::-1].T) + (s.score,))[:k])


def reduce_exact(s: Scores, top_k: int):
    """Exact front (lexicographic first of tied points), top-K (ties included) and best κ of
    rescored sets (degenerate ones dropped)."""
    s = take(s, ~s.degenerate)
    s = take(s, lex_order(s.sets))
    front = take(s, pareto_mask(*log_axes(s))) if len(s.sets) else s
    top = take(s, _top_candidates(s.score, top_k))
    best = None
    if len(s.sets):
        kap = np.where(np.isfinite(s.kappa), s.kappa, np.inf)
        j = int(np.argmin(kap))                   # first minimum: lexicographically smallest set
        best = take(s, np.array([j])) if np.isfinite(kap[j]) else None
    return front, top, best


def _unique(s: Scores) -> Scores:
    """Drop repeated sets (an optimiser may score a set twice)."""
    _, idx = np.unique(np.sort(s.sets, axis=1), axis=0, return_index=True)
    return take(s, np.sort(idx))


def log_axes(s: Scores):
    """The front's axes (|ln λ|, ln κ) of scored sets."""
    with np.errstate(divide="ignore"):
        return np.abs(np.log(s.lam)), np.log(s.kappa)


def _front(s: Scores) -> Scores:
    return take(s, pareto_mask(*log_axes(s)))


def take(s: Scores, mask) -> Scores:
    """The scored sets at ``mask`` (a boolean mask or indices)."""
    return Scores(s.sets[mask], s.lam[mask], s.kappa[mask], s.degenerate[mask])


def concat(a: Scores | None, b: Scores) -> Scores:
    """``a`` (or nothing) followed by ``b``."""
    if a is None:
        return b
    return Scores(np.concatenate([a.sets, b.sets]), np.concatenate([a.lam, b.lam]),
                  np.concatenate([a.kappa, b.kappa]), np.concatenate([a.degenerate, b.degenerate]))


def empty_scores(n_a: int) -> Scores:
    """No scored set (of n_a members)."""
    return Scores(np.empty((0, n_a), np.int64), np.empty(0), np.empty(0), np.empty(0, bool))
