"""Maximum-entropy sampling against the literature's instances (n = 63, 90, 124).

    OPENBLAS_NUM_THREADS=1 PYTHONPATH=src python benchmarks/mesp.py [--quick] [--time-limit 10]
        [--instances 63 90 124] [--s 2 5 10]

The covariances and the published figures are read from ../shared/data/mesp/ (data63.mat, data90.mat,
data124.mat, published.json: per s the best-known value ``lb`` and the smallest published root bound of
linx / DDFact / complementary DDFact), never copied into the project; without that folder the script says
so and exits 0.  Per s it prints our value, the best-known value and their difference (+: ours is higher),
the status, the final gap [nats], our root bound against the published one, the bound that pruned most,
nodes and time.

    PYTHONPATH=src python benchmarks/mesp.py --instances 124 --s 30 --time-limit 120 --workers 1 2

``--workers``: each s also on a local Dask cluster of that many workers (the best-first tree scaled
out, :mod:`cmsoc.engine.scale_out`), one line per count: the same columns, "same" when the set and
value equal the in-process ones bit for bit, the cluster's start, the tasks and the pickled bytes
of the part (scattered once) and of a task's nodes (median / largest).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")
os.environ.setdefault("OMP_NUM_THREADS", "1")
os.environ.setdefault("MKL_NUM_THREADS", "1")

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "src"))
from cmsoc.engine import solve_mesp  # noqa: E402

DATA = Path(__file__).resolve().parents[2] / "shared" / "data" / "mesp"
QUICK = {63: [2, 5, 10, 20], 90: [2, 5, 10, 20], 124: [2, 5, 10, 20]}


def load(n: int) -> np.ndarray:
    import scipy.io

    return np.asarray(scipy.io.loadmat(str(DATA / f"data{n}.mat"))["C"], dtype=float)


def on_dask(C: np.ndarray, s: int, ref, workers: int, time_limit: float) -> None:
    """s on a local Dask cluster of ``workers`` workers, against the in-process result ``ref``."""
    from cmsoc.engine.scale_out import ScaleOut
    from cmsoc.placement.dask_cluster import dask_client

    runner = ScaleOut(lambda: dask_client(None, workers), workers=workers, measure=True)
    r = solve_mesp(C, s, time_limit=time_limit, scale_out=runner)
    st = runner.stats
    same = "same" if (r.indices == ref.indices and r.value == ref.value) else "DIFFERS"
    kb = (f"{np.median(st.task_bytes) / 1024:.1f}/{max(st.task_bytes) / 1024:.1f}" if st.task_bytes else "-")
    print(f"{'':>4} {s:>3} {r.value:>12.6f} {same:>12} {'':>9} {r.status:>14} {r.gap:>8.4f}  dask {workers} "
          f"worker(s): {r.seconds:.2f} s (start {st.start_seconds:.2f} s), {st.tasks} tasks, {r.nodes} nodes, "
          f"part {st.part_bytes / 1024:.0f} kB, task {kb} kB", flush=True)


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a few s per instance")
    ap.add_argument("--time-limit", type=float, default=10.0, help="seconds per s")
    ap.add_argument("--instances", type=int, nargs="*", default=[63, 90, 124])
    ap.add_argument("--s", type=int, nargs="*", default=None, help="these s only")
    ap.add_argument("--workers", type=int, nargs="*", default=[], help="also on Dask with these local workers")
    args = ap.parse_args()
    if not DATA.is_dir():
        print(f"MESP data folder {DATA} not present (../shared/data/mesp beside the checkout); nothing to run")
        return 0
    try:
        from threadpoolctl import threadpool_limits

        threadpool_limits(1)
    except ImportError:
        pass
    pub = json.loads((DATA / "published.json").read_text())["instances"]
    head = (f"{'n':>4} {'s':>3} {'value':>12} {'best-known':>12} {'diff':>9} {'status':>14} {'gap':>8} "
            f"{'root ub':>11} {'pub root':>11} {'root-pub':>8} {'pruner':>7} {'nodes':>6} {'time':>6}")
    for n in args.instances:
        C = load(n)
        table = pub.get(str(n), {})
        ss = args.s if args.s else (QUICK.get(n, [2, 5]) if args.quick else list(range(2, n - 1)))
        print(f"\ninstance n = {n}  (time limit {args.time_limit:g} s per s)")
        print(head)
        tot = 0.0
        proven = 0
        for s in ss:
            r = solve_mesp(C, s, time_limit=args.time_limit)
            tot += r.seconds
            proven += r.status != "time_limit"
            p = table.get(str(s), {})
            lb = p.get("lb", float("nan"))
            pr = p.get("root_ub", float("nan"))
            root = min(r.root_bounds.values()) if r.root_bounds else r.value
            pruner = max(("ddfact", "comp", "linx"), key=lambda k: r.pruned_by.get(k, 0)) \
                if any(r.pruned_by.get(k) for k in ("ddfact", "comp", "linx")) else "-"
            print(f"{n:>4} {s:>3} {r.value:>12.6f} {lb:>12.6f} {r.value - lb:>+9.2e} {r.status:>14} "
                  f"{r.gap:>8.4f} {root:>11.5f} {pr:>11.5f} {root - pr:>+8.4f} {pruner:>7} {r.nodes:>6} "
                  f"{r.seconds:>6.2f}", flush=True)
            for w in args.workers:
                on_dask(C, s, r, w, args.time_limit)
        print(f"n = {n}: {proven}/{len(ss)} proven, {tot:.1f} s in all")
    return 0


if __name__ == "__main__":
    sys.exit(main())
