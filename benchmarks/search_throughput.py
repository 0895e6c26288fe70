"""Placement-search throughput: sets scored per second, with the exhaustive bookkeeping.

Run: python benchmarks/search_throughput.py [--quick] [--blas 1,2] [--workers 2]

Random modal participations of 300 candidates.  Three ways of scoring, side by side:

* loop — a plain Python loop calling numpy per set (np.linalg.det of the two
  n_a × n_a minors), timed on 20,000 sets;
* old  — the reference path, ``exhaustive(method="sets")``: chunks of 2^20
  explicit sets scored by ``Scorer.__call__`` (window minors of every set) and
  summarised whole (Pareto front, top-K, best κ, degenerate count, sample);
* new  — the default ``exhaustive(method="prefix")``: blocks of (n_a−1)-prefixes
  × all later candidates scored by prefix cofactors (one stacked matrix product
  per block), filtered against the running tally, reported sets rescored exactly.

Both old and new include all of the tally's bookkeeping.  For n_a ≥ 4 the
C(300, n_a) sets are too many to enumerate: old is timed on the first sets of the
enumeration, new on ``fraction=`` — the first ⌈f·C(j, n_a−2)⌉ prefixes ending in
every j, a slice with the whole enumeration's shape (block sizes, columns per
prefix).  Then two complete exhaustive searches: C(300, 3) and C(141, 4).

BLAS threads (threadpoolctl) are set to 1 and to 2 around each measurement;
exhaustive(method="prefix") itself pins BLAS to 1 thread while its enumeration
threads run (2 BLAS × 2 enumeration threads on 2 cores measured 2–6× slower), so
its "2" rows show that the pin works; the old path and the loop do use 2.

Rates are sets per wall-clock second and (in brackets) per CPU second of the
process, which is what an idle machine would show on one core; the load average
is printed because a shared machine slows the wall clock down.
"""

from __future__ import annotations

import argparse
import os
import time
import tracemalloc
from concurrent.futures import ThreadPoolExecutor
from itertools import islice
from math import ceil, comb

import numpy as np
from threadpoolctl import threadpool_limits

from cmsoc.placement.enumerate import EnumerationOptions, exhaustive, summarise
from cmsoc.engine.subsets import combination_chunks
from cmsoc.placement.tally import Tally
from cmsoc.placement.scoring import Scorer

N = 300


def timed(f):
    t0, c0 = time.perf_counter(), time.process_time()
    out = f()
    return out, time.perf_counter() - t0, time.process_time() - c0


def old_partial(scorer: Scorer, n_sets: int, workers: int, top_k=10) -> Tally:
    """exhaustive(method="sets") over the first n_sets sets of the enumeration (same code path)."""
    tally = Tally(top_k=top_k)
    chunks = islice(combination_chunks(scorer.n_cand, scorer.n_a, 1 << 20), max(1, ceil(n_sets / (1 << 20))))

    def work(item):
        i, sets = item
        return summarise(scorer(sets), tally.top_k, tally.sample_size, tally.seed + i)

    with ThreadPoolExecutor(max_workers=workers) as pool:
        for summary in pool.map(work, enumerate(chunks)):
            tally.merge(summary)
    return tally


def rate_old(b, n_a, n_sets, workers):
    sc = Scorer(b, n_a)
    total = comb(len(b), n_a)
    if total <= n_sets:
        t, dt, dc = timed(lambda: exhaustive(sc, Tally(top_k=10), EnumerationOptions(method="sets", workers=workers)))
    else:
        t, dt, dc = timed(lambda: old_partial(sc, n_sets, workers))
    return t.n_evaluated / dt, t.n_evaluated / dc


def rate_new(b, n_a, n_sets, workers):
    sc = Scorer(b, n_a)
    total = comb(len(b), n_a)
    frac = None if total <= n_sets else n_sets / total
    t, dt, dc = timed(lambda: exhaustive(sc, Tally(top_k=10), EnumerationOptions(workers=workers, fraction=frac)))
    return t.n_evaluated / dt, t.n_evaluated / dc


def rate_loop(b, n_a, n_sets=20_000):
    sets = next(combination_chunks(len(b), n_a, n_sets))
    t0 = time.perf_counter()
    for s in sets:
        B = b[s].T
        top, bottom = np.linalg.det(B[:n_a]), np.linalg.det(B[-n_a:])
        _ = 1 / abs(top), abs(top / bottom)
    return len(sets) / (time.perf_counter() - t0)


def fmt(r):
    return f"{r[0] / 1e6:5.1f} ({r[1] / 1e6:5.1f})"


def grid(workers, quick):
    n_old, n_new = (1_000_000, 4_000_000) if quick else (2_000_000, 16_000_000)
    modes = range(3, 9)
    print(f"{'':4}" + "".join(f"{'n_m=' + str(m):>29}" for m in modes))
    print(f"{'n_a':4}" + "".join(f"{'old':>14}{'new':>15}" for _ in modes) + f"{'loop (n_m=n_a+1)':>20}")
    rng = np.random.default_rng(0)
    for n_a in range(1, 7):
        cells = []
        for n_m in modes:
            if n_m < n_a:
                cells.append(" " * 29)
                continue
            b = rng.standard_normal((N, n_m))
            cells.append(f"{fmt(rate_old(b, n_a, n_old, workers)):>14}{fmt(rate_new(b, n_a, n_new, workers)):>15}")
        loop = rate_loop(rng.standard_normal((N, n_a + 1)), n_a)
        print(f"{n_a:<4}" + "".join(cells) + f"{loop / 1e6:>14.3f}", flush=True)


def full(n, n_a, n_m, workers):
    b = np.random.default_rng(1).standard_normal((n, n_m))
    sc = Scorer(b, n_a)
    out = []
    for method in ("sets", "prefix"):
        t, dt, dc = timed(lambda: exhaustive(sc, Tally(top_k=10), EnumerationOptions(method=method, workers=workers)))
        out.append((method, t, dt, dc))
    a, b_ = out[0][1], out[1][1]
    same = (a.n_evaluated == b_.n_evaluated and a.n_degenerate == b_.n_degenerate
            and np.array_equal(a.top.sets, b_.top.sets) and np.array_equal(a.front.sets, b_.front.sets)
            and np.array_equal(a.best_kappa.sets, b_.best_kappa.sets))
    print(f"exhaustive C({n}, {n_a}) = {comb(n, n_a):,} sets, n_m = {n_m}: " + "; ".join(
        f"{'old' if m == 'sets' else 'new'} {dt:.2f} s = {t.n_evaluated / dt / 1e6:.1f} M/s "
        f"({t.n_evaluated / dc / 1e6:.1f} per CPU-s)" for m, t, dt, dc in out) +
        f"; same counts/top/front/best κ: {same}", flush=True)


def memory(n, n_a, n_m):
    b = np.random.default_rng(1).standard_normal((n, n_m))
    sc = Scorer(b, n_a)
    peaks = []
    for method in ("sets", "prefix"):
        tracemalloc.start()
        exhaustive(sc, Tally(top_k=10), EnumerationOptions(method=method, workers=2))
        peaks.append(tracemalloc.get_traced_memory()[1] / 2**20)
        tracemalloc.stop()
    print(f"peak traced memory, exhaustive C({n}, {n_a}), n_m = {n_m}, 2 workers: old {peaks[0]:.0f} MiB "
          f"(chunks of 2^20 sets), new {peaks[1]:.0f} MiB (blocks of ≤ 2^18 sets)")


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="fewer sets per grid cell")
    ap.add_argument("--blas", default="1,2", help="BLAS thread counts to run (threadpoolctl)")
    ap.add_argument("--workers", type=int, default=2, help="enumeration threads")
    ap.add_argument("--no-grid", action="store_true")
    args = ap.parse_args()
    print(f"{N} candidates; {os.cpu_count()} CPUs; load average {os.getloadavg()[0]:.1f}; "
          f"M sets/s wall (per CPU-s), enumeration on {args.workers} threads")
    for blas in (int(x) for x in args.blas.split(",")):
        with threadpool_limits(blas):
            print(f"\n-- BLAS threads: {blas}")
            if not args.no_grid:
                grid(args.workers, args.quick)
            full(N, 3, 4, args.workers)
            full(N, 3, 8, args.workers)
            full(141, 4, 6, args.workers)
    with threadpool_limits(1):
        memory(N, 3, 8)
    print(f"load average at the end {os.getloadavg()[0]:.1f}")


if __name__ == "__main__":
    main()
