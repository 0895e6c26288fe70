"""The κ relaxation bound: the barrier method's dual certificate against cvxpy + Clarabel.

    PYTHONPATH=src python benchmarks/kappa_bound.py [--seed 1] [--no-cvxpy-beyond 1000]

Random participation rows b (m candidates, n_m = n_a + extra modes).  For each size it
prints the status and duality gap of the default route (``method="barrier"``), its
time, cvxpy's time (the first cvxpy problem includes cvxpy's set-up; its import is
timed separately) and the relative difference of the two bounds.
"""

from __future__ import annotations

import argparse
import time

import numpy as np

from cmsoc.engine.relaxation import kappa_lower_bound

SIZES = [(12, 1, 1), (12, 2, 1), (12, 3, 2), (141, 4, 2), (141, 6, 0), (1000, 5, 3), (5000, 6, 0), (20000, 8, 0)]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--no-cvxpy-beyond", type=int, default=5000, help="skip cvxpy above this many candidates")
    args = ap.parse_args()
    t = time.perf_counter()
    import cvxpy  # noqa: F401
    print(f"import cvxpy: {time.perf_counter() - t:.2f} s")
    rng = np.random.default_rng(args.seed)
    print(f"{'m':>6} {'n_a':>3}  {'status':<18} {'gap':>8}  {'barrier':>8}  {'cvxpy':>8}  {'rel. diff':>9}")
    for m, n_a, extra in SIZES:
        b = rng.standard_normal((m, n_a + extra))
        t = time.perf_counter()
        ours = kappa_lower_bound(b, n_a)
        t_ours = time.perf_counter() - t
        t_ref, diff = float("nan"), float("nan")
        if m <= args.no_cvxpy_beyond:
            t = time.perf_counter()
            ref = kappa_lower_bound(b, n_a, method="cvxpy")
            t_ref = time.perf_counter() - t
            diff = ours.kappa_bound / ref.kappa_bound - 1
        print(f"{m:>6} {n_a:>3}  {ours.status:<18} {ours.gap:8.1e}  {t_ours:7.3f}s  {t_ref:7.3f}s  {diff:9.1e}")


if __name__ == "__main__":
    main()
