"""Branch and bound on Dask (cmsoc.placement.bnb_dask) against in-process, on 1 and 2 local workers.

Run: PYTHONPATH=src python benchmarks/bnb_dask.py [--problem mast|beam] [--na 6] [--candidates 200]
     [--objective kappa] [--time-limit 120]

For each engine — in-process, Dask with 1 local worker, Dask with 2 — it prints the status, the
best value (bit-identical across engines when every run is proven), the bound, the nodes, the
number of tasks and the wall time (the local cluster's start included: 1–5 s on this machine).
Problems: the mast (every member a candidate: 141, n_m = max(6, n_a)) or the smooth beam of
bnb_benchmark.py (k cos(kπx) at ``--candidates`` points, n_m = n_a).  Timings on a shared machine
are upper bounds.
"""

from __future__ import annotations

import argparse
import time

from cmsoc.placement.bnb import BnBOptions, branch_and_bound
from cmsoc.placement.bnb_dask import branch_and_bound_distributed

from bnb_benchmark import beam, mast


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="mast", choices=("mast", "beam"))
    ap.add_argument("--na", type=int, default=6)
    ap.add_argument("--candidates", type=int, default=200)
    ap.add_argument("--objective", default="kappa", choices=("kappa", "score"))
    ap.add_argument("--time-limit", type=float, default=120.0)
    a = ap.parse_args()
    n_m = max(6, a.na) if a.problem == "mast" else a.na
    P = mast(n_m) if a.problem == "mast" else beam(a.candidates, n_m)
    print(f"{a.problem}: {len(P)} candidates, n_m = {n_m}, n_a = {a.na}, objective {a.objective}, "
          f"time limit {a.time_limit:g} s")
    print(f"{'engine':<18} {'status':<15} {'best':>22} {'bound':>12} {'nodes':>8} {'tasks':>6} {'wall [s]':>9}")
    opts = BnBOptions(time_limit=a.time_limit)
    t = time.perf_counter()
    r = branch_and_bound(P, a.na, a.objective, opts)
    print(f"{'in-process':<18} {r.status:<15} {r.best_value!r:>22} {r.bound:>12.6g} {r.nodes:>8,} {'-':>6} "
          f"{time.perf_counter() - t:>9.2f}")
    for workers in (1, 2):
        t = time.perf_counter()
        d = branch_and_bound_distributed(P, a.na, a.objective, opts, workers=workers)
        r2 = d.result
        same = "" if r2.best_value == r.best_value else "  (differs)"
        print(f"{d.engine:<18} {r2.status:<15} {r2.best_value!r:>22} {r2.bound:>12.6g} {r2.nodes:>8,} "
              f"{d.n_tasks:>6} {time.perf_counter() - t:>9.2f}{same}")


if __name__ == "__main__":
    main()
