"""Placement-search throughput: sets scored per second, and an exhaustive C(300, 3) search.

Run: python benchmarks/search_throughput.py
Random modal participations of 300 candidates; λ and κ of every set from the
window minors (cmsoc.placement.scoring), streamed in chunks of 2^20 sets
through the Tally (Pareto front, top-K, degenerate count).  The baseline is a
plain Python loop that calls numpy once per set (np.linalg.det of the two
n_a × n_a minors), timed on 20,000 sets.
"""

from __future__ import annotations

import resource
import time
from math import comb

import numpy as np

from cmsoc.placement.enumerate import Tally, combination_chunks, exhaustive
from cmsoc.placement.scoring import Scorer

N = 300


def rate_scoring(b, n_a, n_sets=2_000_000):
    scorer = Scorer(b, n_a)
    sets = next(combination_chunks(len(b), n_a, n_sets))
    sets = np.tile(sets, (int(np.ceil(n_sets / len(sets))), 1))[:n_sets]   # n_a = 1, 2 have fewer sets
    t0 = time.perf_counter()
    scorer(sets)
    return len(sets) / (time.perf_counter() - t0)


def rate_loop(b, n_a, n_sets=20_000):
    sets = next(combination_chunks(len(b), n_a, n_sets))
    t0 = time.perf_counter()
    for s in sets:
        B = b[s].T
        top, bottom = np.linalg.det(B[:n_a]), np.linalg.det(B[-n_a:])
        _ = 1 / abs(top), abs(top / bottom)
    return len(sets) / (time.perf_counter() - t0)


def main() -> None:
    rng = np.random.default_rng(0)
    print(f"sets scored per second (window minors only), {N} candidates")
    print(f"{'n_a':>3} " + " ".join(f"{'n_m=' + str(m):>12}" for m in range(3, 7)) + f" {'loop (n_m=3)':>13}")
    for n_a in (1, 2, 3):
        rates = []
        for n_m in range(3, 7):
            if n_m < n_a:
                rates.append(float("nan"))
                continue
            rates.append(rate_scoring(rng.standard_normal((N, n_m)), n_a))
        loop = rate_loop(rng.standard_normal((N, 3)), n_a)
        print(f"{n_a:>3} " + " ".join(f"{r:>12,.0f}" for r in rates) + f" {loop:>13,.0f}")
    b = rng.standard_normal((N, 4))
    scorer = Scorer(b, 3)
    t0 = time.perf_counter()
    tally = exhaustive(scorer, Tally(top_k=10))
    dt = time.perf_counter() - t0
    loop = rate_loop(b, 3)
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"\nexhaustive C({N}, 3) = {comb(N, 3):,} sets, n_m = 4, with front/top-K bookkeeping: "
          f"{dt:.2f} s = {tally.n_evaluated / dt:,.0f} sets/s; plain loop {loop:,.0f} sets/s "
          f"(ratio {tally.n_evaluated / dt / loop:,.0f}x); peak memory {peak:.0f} MiB "
          f"(chunks of 2^20 sets)")


if __name__ == "__main__":
    main()
