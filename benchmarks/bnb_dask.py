"""Branch and bound on Dask (cmsoc.placement.bnb_dask) against in-process, on 1 and 2 local workers.

Run: PYTHONPATH=src python benchmarks/bnb_dask.py [--problem mast|beam] [--na 6] [--candidates 200]
     [--objective kappa] [--time-limit 120] [--workers 1 2] [--repeat 1] [--route scale-out|subtrees]

For each engine — in-process, Dask with each count of ``--workers`` local workers — it prints the
status, the best value and set (bit-identical across engines when every run is proven: "same"), the
bound, the nodes, the number of tasks, the wall time (the local cluster's start included) and the
cluster's start alone; for the scale-out route (the default: the in-process tree's open children as
tasks, :mod:`cmsoc.engine.scale_out`) also the open children first handed out and the pickled bytes
of the part (scattered once) and of a task's groups (median and largest) and of what a task sent
back.  ``--route subtrees``: the member-tree subtrees of the checkpointed route.  Problems: the mast
(every member a candidate: 141, n_m = max(6, n_a)) or the smooth beam of bnb_benchmark.py
(k cos(kπx) at ``--candidates`` points, n_m = n_a).  Timings on a shared machine are upper bounds:
the load average is printed.
"""

from __future__ import annotations

import argparse
import os
import tempfile
import time
from pathlib import Path

import numpy as np

from cmsoc.placement.bnb import BnBOptions, branch_and_bound
from cmsoc.placement.bnb_dask import branch_and_bound_distributed, scale_out_bnb

from bnb_benchmark import beam, mast


def _kb(xs) -> str:
    return f"{np.median(xs) / 1024:.1f}/{max(xs) / 1024:.1f}" if xs else "-"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--problem", default="mast", choices=("mast", "beam"))
    ap.add_argument("--na", type=int, default=6)
    ap.add_argument("--candidates", type=int, default=200)
    ap.add_argument("--objective", default="kappa", choices=("kappa", "score"))
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--workers", type=int, nargs="*", default=[1, 2])
    ap.add_argument("--repeat", type=int, default=1, help="runs of each engine")
    ap.add_argument("--route", default="scale-out", choices=("scale-out", "subtrees"))
    a = ap.parse_args()
    n_m = max(6, a.na) if a.problem == "mast" else a.na
    P = mast(n_m) if a.problem == "mast" else beam(a.candidates, n_m)
    print(f"{a.problem}: {len(P)} candidates, n_m = {n_m}, n_a = {a.na}, objective {a.objective}, "
          f"time limit {a.time_limit:g} s, route {a.route}; load average {os.getloadavg()[0]:.2f} (2 cores)")
    print(f"{'engine':<14} {'status':<15} {'best':>22} {'same':>5} {'bound':>12} {'nodes':>8} {'tasks':>6} "
          f"{'wall [s]':>9} {'start [s]':>9} {'tasks [s]':>9} {'busy [s]':>8} {'frontier':>8} {'part kB':>8} "
          f"{'task kB':>11} {'back kB':>11}")
    opts = BnBOptions(time_limit=a.time_limit)
    ref = None
    for _ in range(a.repeat):
        t = time.perf_counter()
        r = branch_and_bound(P, a.na, a.objective, opts)
        ref = ref or r
        print(f"{'in-process':<14} {r.status:<15} {r.best_value!r:>22} {'':>5} {r.bound:>12.6g} {r.nodes:>8,} "
              f"{'-':>6} {time.perf_counter() - t:>9.2f}", flush=True)
    for workers in a.workers:
        for _ in range(a.repeat):
            t = time.perf_counter()
            if a.route == "scale-out":
                d = scale_out_bnb(P, a.na, a.objective, opts, workers=workers, measure=True)
            else:
                with tempfile.TemporaryDirectory() as tmp:
                    d = branch_and_bound_distributed(P, a.na, a.objective, opts, workers=workers,
                                                     checkpoint=Path(tmp) / "ck.json")
            wall = time.perf_counter() - t
            r2, st = d.result, d.stats
            same = "yes" if (r2.best_value == ref.best_value and r2.best_set == ref.best_set) else "NO"
            extra = "" if st is None else (f" {st.start_seconds:>9.2f} {st.tasks_seconds:>9.2f} {st.busy_seconds:>8.2f} "
                                           f"{st.frontier:>8} {st.part_bytes / 1024:>8.1f} "
                                           f"{_kb(st.task_bytes):>11} {_kb(st.back_bytes):>11}")
            print(f"{f'{workers}w: {d.engine}':<14} {r2.status:<15} {r2.best_value!r:>22} {same:>5} {r2.bound:>12.6g} {r2.nodes:>8,} "
                  f"{d.n_tasks:>6} {wall:>9.2f}{extra}", flush=True)


if __name__ == "__main__":
    main()
