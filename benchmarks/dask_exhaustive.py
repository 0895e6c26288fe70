"""The exhaustive route in-process vs on Dask: sets per second, and Dask's overheads.

Run: python benchmarks/dask_exhaustive.py [--quick] [--chunks N]

Random modal participations (n_m = 6) of C(300, 3) and C(141, 4) (the mast's size:
141 member candidates, 4 actuators).  Rows:

* in-process — ``exhaustive`` (prefix kernel, 2 threads, the default);
* dask 1 / dask 2 — ``exhaustive_distributed`` on a local cluster of 1 / 2 worker
  processes started once beforehand (its start-up is reported separately), and
  "+start" the same with the cluster started and closed by the call (what the
  command line does with --workers N);
* every Dask result is checked to equal the in-process tally exactly.

Overheads reported: cluster start-up and shut-down, a no-op task's round trip, and
the per-chunk cost (wall time with n chunks vs 1 chunk on one worker, / (n − 1)).
The load average is printed: a shared machine slows the wall clock down.
"""

from __future__ import annotations

import argparse
import logging
import os
import time
from math import comb

import numpy as np

from cmsoc.placement.exhaustive_dask import DaskOptions, default_chunks, exhaustive_distributed
from cmsoc.placement.enumerate import exhaustive
from cmsoc.placement.tally import Tally
from cmsoc.placement.scoring import Scorer
from cmsoc.threads import single_threaded_blas
from timing import best_of


def same(a: Tally, b: Tally) -> bool:
    if (a.n_evaluated, a.n_degenerate, a.degenerate_examples) != (b.n_evaluated, b.n_degenerate, b.degenerate_examples):
        return False
    return all(np.array_equal(getattr(getattr(a, f), g), getattr(getattr(b, f), g), equal_nan=True)
               for f in ("front", "top", "best_kappa", "sample") for g in ("sets", "lam", "kappa"))




def main():
    from distributed import Client, LocalCluster

    ap = argparse.ArgumentParser()
    ap.add_argument("--quick", action="store_true", help="C(300, 3) only, one repeat")
    ap.add_argument("--chunks", type=int, default=None, help="chunks (default: default_chunks)")
    args = ap.parse_args()
    single_threaded_blas()
    repeat = 1 if args.quick else 3
    print(f"cores {os.cpu_count()}, load average {os.getloadavg()[0]:.2f}")
    problems = [(300, 3)] if args.quick else [(300, 3), (141, 4)]
    rng = np.random.default_rng(0)
    data = {p: rng.normal(size=(p[0], 6)) for p in problems}
    ref = {}
    for (n, n_a), b in data.items():
        t, ref[n, n_a] = best_of(lambda: exhaustive(Scorer(b, n_a), Tally(top_k=10)), repeat)
        print(f"C({n},{n_a}) = {comb(n, n_a):>10,}  in-process (2 threads) {t:6.2f} s  {comb(n, n_a) / t / 1e6:6.1f} M sets/s")
    kw = dict(threads_per_worker=1, processes=True, dashboard_address=None, silence_logs=logging.ERROR,
              scheduler_kwargs={"dashboard_address": ":0"})
    for w in (1, 2):
        t0 = time.perf_counter()
        cluster = LocalCluster(n_workers=w, **kw)
        client = Client(cluster)
        t_start = time.perf_counter() - t0
        t_task, _ = best_of(lambda: client.submit(int, 1, pure=False).result(), 20)
        for (n, n_a), b in data.items():
            nch = args.chunks or default_chunks(n, n_a)
            run = lambda k: exhaustive_distributed(Scorer(b, n_a), Tally(top_k=10),
                                                   DaskOptions(scheduler=cluster.scheduler_address, n_chunks=k))
            t, got = best_of(lambda: run(nch), repeat)
            assert same(ref[n, n_a], got), "distributed result differs"
            line = f"C({n},{n_a})  dask {w} worker(s), {nch} chunks {t:6.2f} s  {comb(n, n_a) / t / 1e6:6.1f} M sets/s"
            if w == 1:
                t1, _ = best_of(lambda: run(1), repeat)
                line += f"   (1 chunk {t1:.2f} s: per-chunk overhead {(t - t1) / max(nch - 1, 1) * 1e3:.1f} ms)"
            print(line)
        t0 = time.perf_counter()
        client.close()
        cluster.close()
        print(f"  {w} worker(s): cluster start {t_start:.2f} s, close {time.perf_counter() - t0:.2f} s, "
              f"no-op task round trip {t_task * 1e3:.1f} ms")
        for (n, n_a), b in data.items():
            t, got = best_of(lambda: exhaustive_distributed(Scorer(b, n_a), Tally(top_k=10), DaskOptions(workers=w)), 1)
            assert same(ref[n, n_a], got)
            print(f"C({n},{n_a})  dask {w} worker(s) +start (cluster started and closed by the call) {t:6.2f} s")


if __name__ == "__main__":
    main()
