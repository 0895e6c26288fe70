"""The exhaustive route: every n_a-subset scored, in blocks or chunks, into a :class:`Tally`;
and its chunk API for parallel and distributed runs (:mod:`cmsoc.placement.exhaustive_dask`).

Memory stays bounded by a few blocks whatever C(n_cand, n_a): blocks are scored on
worker threads at most ``workers`` ahead and merged in enumeration order, and the
tally keeps only what the report needs (:mod:`.tally`).  The pieces:

* :mod:`cmsoc.engine.subsets` — which sets a block or a chunk covers (lexicographic chunks,
  colexicographic prefix blocks);
* :mod:`.kernel` — scoring one block by prefix cofactors, filtered against the tally;
* :mod:`.tally` — the front, top-K, best κ, counts and plot sample, merged exactly.

Both routes give the same counts, degenerate examples, front, top-K and best κ
(ties broken lexicographically), whatever the number of threads, chunks or
workers: the tally's merges are exact and independent of the grouping, and the
sample's draws are seeded by the block's position in the enumeration.  A chunk
(:class:`PrefixChunk`) is a contiguous range of the blocks of :func:`exhaustive`;
the summaries of a whole :func:`chunk_plan`, merged by :func:`merge_chunks` in any
order, give exactly :func:`exhaustive`'s tally.
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass
from itertools import islice
from math import comb
from typing import Callable

import numpy as np

from ..engine.subsets import combination_chunks, materialise, plan_sets, prefix_blocks, prefix_plan
from .kernel import BLOCK, Block, RunningFilter, prefix_setup, score_block
from .scoring import Scorer, Scores
from .tally import ChunkSummary, Tally, empty_scores, pareto_mask, ranked, reduce_exact, summarise

WARM_FROM = 1 << 20          # enumerations of this many sets or more start from a sample's filters (16,384 sets)

__all__ = ["BLOCK", "ChunkSummary", "EnumerationOptions", "PrefixChunk", "PrefixSummary", "chunk_plan", "exhaustive",
           "exhaustive_chunk", "merge_chunks", "pareto_mask", "sample_hint", "summarise"]


@dataclass(frozen=True, kw_only=True)
class EnumerationOptions:
    """Tuning knobs of :func:`exhaustive`: ``chunk`` (block/chunk size in sets), ``workers``
    (threads; default min(2, cores)), ``method`` (``"prefix"`` or ``"sets"``) and ``fraction``
    (prefix method, benchmarks: score only a slice of the enumeration)."""

    chunk: int = 1 << 20
    workers: int | None = None
    method: str = "prefix"
    fraction: float | None = None


def exhaustive(scorer: Scorer, tally: Tally, options: EnumerationOptions | None = None, *,
               progress: Callable[[int, int], None] | None = None, mirror: np.ndarray | None = None) -> Tally:
    """Score every n_a-subset (mirror images of a smaller set skipped when ``mirror`` is given).

    ``method="prefix"`` (default): blocks of (n_a−1)-prefixes × all later candidates,
    scored by prefix cofactors and filtered against the running tally (see
    :func:`~cmsoc.placement.kernel.score_block`); ``method="sets"``: the reference path — chunks of explicit
    sets scored by :meth:`Scorer.__call__` and summarised whole.  Both give the same
    counts, front, top-K and best κ (ties broken lexicographically); the plot sample
    is a seeded uniform sample of the usable sets in both, drawn differently.

    Blocks/chunks are scored on ``workers`` threads (numpy releases the GIL in the
    heavy loops), at most ``workers`` ahead, so memory stays bounded by a few
    blocks; they are merged in order, so the result does not depend on the number
    of threads.  ``fraction`` (prefix method, for benchmarks) scores only the first
    ⌈fraction · C(j, n_a−2)⌉ prefixes ending in each j: a slice of the enumeration
    with the same shape.  ``chunk``, ``workers``, ``method`` and ``fraction`` are the fields
    of ``options`` (:class:`EnumerationOptions`).
    """
    opts = EnumerationOptions() if options is None else options
    chunk, workers, method, fraction = opts.chunk, opts.workers, opts.method, opts.fraction
    if not hasattr(scorer, "prefix_minors"):         # the worst case over models: no prefix cofactors
        method = "sets"
    if method == "sets":
        return _exhaustive_sets(scorer, tally, chunk, progress, mirror, workers)
    if method != "prefix":
        raise ValueError(f"method must be 'prefix' or 'sets', got {method!r}")
    return _exhaustive_prefix(scorer, tally, chunk, progress, mirror, workers, fraction)


def _in_order(pool: ThreadPoolExecutor, work, jobs, ahead: int, merge) -> None:
    """``work(*job)`` for every job on ``pool``, at most ``ahead`` jobs ahead of the merges, the
    results merged in the order of the jobs (a job is drawn only after the merges before it)."""
    pending = []
    for job in jobs:
        pending.append(pool.submit(work, *job))
        if len(pending) > ahead:
            merge(pending.pop(0).result())
    for f in pending:
        merge(f.result())


def _exhaustive_sets(scorer, tally, chunk, progress, mirror, workers) -> Tally:
    from .candidates import canonical

    total = comb(scorer.n_cand, scorer.n_a)
    workers = workers or min(2, os.cpu_count() or 1)

    def work(i, sets):
        skipped = 0
        if mirror is not None:
            keep = canonical(sets, mirror)
            skipped = int(len(sets) - keep.sum())
            sets = sets[keep]
        return skipped, summarise(scorer(sets), tally.top_k, tally.sample_size, tally.seed + i)

    def merge(result):
        skipped, summary = result
        tally.n_mirrored += skipped
        tally.merge(summary)
        if progress:
            progress(tally.n_evaluated + tally.n_mirrored, total)

    with ThreadPoolExecutor(max_workers=workers) as pool:
        _in_order(pool, work, enumerate(combination_chunks(scorer.n_cand, scorer.n_a, chunk)), workers, merge)
    return tally


def _single_threaded_blas(on: bool):
    """The block products have inner dimension n_a: BLAS threads only oversubscribe the cores the
    enumeration threads already use (2 BLAS threads × 2 workers measured 2–6× slower)."""
    from contextlib import nullcontext

    from ..threads import blas_threads
    return blas_threads(1) if on else nullcontext()


def _exhaustive_prefix(scorer: Scorer, tally: Tally, chunk, progress, mirror, workers, fraction) -> Tally:
    n, n_a = scorer.n_cand, scorer.n_a
    total = comb(n, n_a)
    if n_a < 1 or n_a > n:
        return tally
    if scorer.n_c < 0:                                      # n_a > n_m: every set is degenerate
        return _exhaustive_sets(scorer, tally, chunk, progress, mirror, workers)
    workers = workers or min(2, os.cpu_count() or 1)
    target = max(1, min(chunk, BLOCK))
    margin, tau0 = prefix_setup(scorer, tally.sample_size, fraction)
    sure = total if fraction is None else max(1, int(total * fraction))
    warm = _warm(scorer, tally, mirror) if fraction is None and total >= WARM_FROM else None
    running = RunningFilter(warm if warm is not None else tally, margin[1], scorer.n_c == 0)

    def work(i, P, start, masked, flt):
        return score_block(scorer, Block(P, start, masked, (tally.seed, i)), flt, mirror, tally.top_k, tau0, margin)

    def merge(block):
        tally.merge_block(block)
        if warm is not None:
            warm.merge_stats(block)
        if progress:
            progress(tally.n_evaluated + tally.n_mirrored, total)

    jobs = ((i, P, start, masked, running.current())
            for i, (P, start, masked) in enumerate(prefix_blocks(n, n_a, target, fraction)))
    with _single_threaded_blas(workers > 1 and sure >= 1_000_000), ThreadPoolExecutor(max_workers=workers) as pool:
        _in_order(pool, work, jobs, workers, merge)
    tally.flush_sample(scorer)
    return tally


def _warm(scorer: Scorer, tally: Tally, mirror: np.ndarray | None) -> Tally | None:
    """The filters' tally of a long enumeration: the front, top-K and best κ of :func:`sample_hint`'s
    random sets (exact, and sets the enumeration scores too), into which the blocks are merged as
    well.  The first blocks are then filtered as tightly as the later ones: the same tally (filters
    drop only sets that cannot reach it), a steady rate (the frame's and the beam's first blocks ran
    2–3× slower than the rest on a cold filter, which made an extrapolated estimate 2.5× off)."""
    hint = sample_hint(scorer, tally.top_k, mirror, seed=tally.seed)
    if hint.front is None and hint.top is None:
        return None
    return Tally(top_k=tally.top_k, front=hint.front, top=hint.top, best_kappa=hint.best_kappa)


# -- chunks of the prefix enumeration (parallel and distributed runs) ---------------------
@dataclass(frozen=True)
class PrefixChunk:
    """A contiguous range of the prefix enumeration of ``n_a``-subsets of ``n_cand`` candidates:
    its blocks ``first … stop−1`` (blocks of ``target`` sets at most, ``fraction`` as in
    :func:`exhaustive`).  The chunks of one :func:`chunk_plan` cover every set exactly once."""

    index: int                   # position in the plan
    first: int                   # first block
    stop: int                    # one past the last block
    n_sets: int                  # sets covered (mirror images included)
    n_cand: int
    n_a: int
    target: int = BLOCK
    fraction: float | None = None


def chunk_plan(n_cand: int, n_a: int, n_chunks: int, *, chunk: int = 1 << 20,
               fraction: float | None = None) -> list[PrefixChunk]:
    """Split the prefix enumeration (the blocks :func:`exhaustive` scores with the same ``chunk``
    and ``fraction``) into at most ``n_chunks`` contiguous ranges of about equal numbers of sets.
    No chunks when n_a < 1 or n_a > n_cand (there is no set)."""
    if n_a < 1 or n_a > n_cand:
        return []
    target = max(1, min(chunk, BLOCK))
    weights = np.array([plan_sets(d, n_cand, n_a) for d in prefix_plan(n_cand, n_a, target, fraction)], np.int64)
    cum = np.cumsum(weights)
    n_chunks = max(1, min(int(n_chunks), len(weights)))
    goals = cum[-1] * np.arange(1, n_chunks) / n_chunks
    cuts = np.unique(np.concatenate([[0], np.searchsorted(cum, goals, side="left") + 1, [len(weights)]]))
    cuts = cuts[cuts <= len(weights)]
    out = []
    for a, b in zip(cuts[:-1], cuts[1:]):
        out.append(PrefixChunk(len(out), int(a), int(b), int(weights[a:b].sum()), n_cand, n_a, target, fraction))
    return out


@dataclass(frozen=True, eq=False)
class PrefixSummary:
    """What one :class:`PrefixChunk` contributes to the tally (picklable, small): counts, the 20
    lexicographically smallest degenerate sets, its exact front, top-K (ties included) and best κ,
    and its blocks' plot-sample draws (in block order; ``sample_counts`` per block)."""

    chunk: PrefixChunk
    n: int
    n_mirrored: int
    n_degenerate: int
    degenerate_examples: np.ndarray
    front: Scores
    top: Scores
    best_kappa: Scores | None
    sample_sets: np.ndarray
    sample_keys: np.ndarray
    sample_counts: np.ndarray


def exhaustive_chunk(scorer: Scorer, part: PrefixChunk, top_k: int, seed: int = 0, *,
                     sample_size: int = 20000, mirror: np.ndarray | None = None,
                     hint: Tally | None = None) -> PrefixSummary:
    """Score the sets of one chunk (one thread, blocks filtered against the chunk's own tally).

    ``top_k``, ``seed`` and ``sample_size`` are those of the :class:`Tally` the summaries are
    merged into by :func:`merge_chunks`; the result then equals :func:`exhaustive`'s.
    ``hint``: a tally of sets of the same enumeration (canonical under ``mirror``) scored by
    ``scorer`` — e.g. :func:`sample_hint` — whose front and top-K the blocks are also filtered
    against from the first block on (only thresholds: the summary holds the chunk's sets only)."""
    n, n_a = scorer.n_cand, scorer.n_a
    if (part.n_cand, part.n_a) != (n, n_a):
        raise ValueError(f"chunk of C({part.n_cand}, {part.n_a}) given to a scorer of C({n}, {n_a})")
    if scorer.n_c < 0:
        raise ValueError("n_a > n_m: every set is degenerate; use exhaustive()")
    margin, tau0 = prefix_setup(scorer, sample_size, part.fraction)
    local = Tally(top_k=top_k, sample_size=sample_size, seed=seed)
    warm = None                                              # the filter's tally: hint + chunk
    if hint is not None and (hint.front is not None or hint.top is not None):
        warm = Tally(top_k=top_k, front=hint.front, top=hint.top, best_kappa=hint.best_kappa)
    running = RunningFilter(warm if warm is not None else local, margin[1], scorer.n_c == 0)
    sets, keys, counts = [], [], []
    blocks = islice(prefix_plan(n, n_a, part.target, part.fraction), part.first, part.stop)
    for i, desc in enumerate(blocks, part.first):
        P, start, masked = materialise(desc, n, n_a)
        b = score_block(scorer, Block(P, start, masked, (seed, i)), running.current(), mirror, top_k, tau0, margin)
        local.merge_stats(b)
        if warm is not None:
            warm.merge_stats(b)
        sets.append(b.sample)
        keys.append(b.sample_keys)
        counts.append(len(b.sample_keys))
    empty = empty_scores(n_a)
    return PrefixSummary(
        part, local.n_evaluated, local.n_mirrored, local.n_degenerate,
        np.array(local.degenerate_examples, np.int64).reshape(-1, n_a),
        local.front if local.front is not None else empty, local.top if local.top is not None else empty,
        local.best_kappa,
        np.concatenate(sets) if sets else np.empty((0, n_a), np.int64),
        np.concatenate(keys) if keys else np.empty(0), np.array(counts, np.int64))


def sample_hint(scorer: Scorer, top_k: int, mirror: np.ndarray | None = None, size: int = 1 << 14,
                seed: int = 0) -> Tally:
    """Front, top-K and best κ of ≈ ``size`` seeded random sets (canonical under ``mirror``), scored
    exactly: a warm filter for :func:`exhaustive_chunk`."""
    from .candidates import canonical

    n, n_a = scorer.n_cand, scorer.n_a
    hint = Tally(top_k=top_k, sample_size=1)
    if n_a < 1 or n_a > n or scorer.n_c < 0:
        return hint
    rng = np.random.default_rng(seed)
    if comb(n, n_a) <= size:
        sets = next(combination_chunks(n, n_a, size))
    else:
        if n_a * n_a <= n:                                   # uniform random n_a-subsets: tuples with
            sets = np.sort(rng.integers(0, n, (2 * size, n_a)), axis=1)       # repeats rejected (< 1/2)
            sets = sets[~np.any(sets[:, 1:] == sets[:, :-1], axis=1)][:size]
        else:                                                # or the first n_a of random permutations
            rows, batch = [], max(1, (1 << 22) // n)
            for r0 in range(0, size, batch):
                u = rng.random((min(batch, size - r0), n))
                rows.append(np.argpartition(u, n_a - 1, axis=1)[:, :n_a] if n_a < n else np.argsort(u, axis=1))
            sets = np.sort(np.concatenate(rows), axis=1)
        sets = np.unique(sets.astype(np.int64), axis=0)
    sets = sets[canonical(sets, mirror)]
    s = scorer(sets)
    front, top, best = reduce_exact(s, top_k)
    hint.front, hint.best_kappa = front, best
    hint.top = ranked(top, top_k)
    return hint


def merge_chunks(tally: Tally, scorer: Scorer, summaries) -> Tally:
    """Merge the summaries of a whole :func:`chunk_plan` (any order) into ``tally`` and score its
    plot sample: the same counts, front, top-K, best κ, degenerate examples and sample as
    :func:`exhaustive` with the plan's ``chunk`` and ``fraction``."""
    summaries = sorted(summaries, key=lambda c: c.chunk.first)
    for c in summaries:
        tally.merge_stats(c)
    for c in summaries:                       # the sample depends on the order: enumeration order
        ends = np.cumsum(c.sample_counts)
        for a, b in zip(np.concatenate([[0], ends[:-1]]), ends):
            tally.add_sample(c.sample_sets[a:b], c.sample_keys[a:b])
    tally.flush_sample(scorer)
    return tally
