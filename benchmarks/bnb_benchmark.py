"""Branch and bound (cmsoc.placement.bnb): proven optima against the heuristics.

Run: PYTHONPATH=src python benchmarks/bnb_benchmark.py [--time-limit 120] [--na 4,5,6,7,8]
     [--problems mast,beam] [--candidates 400]
     PYTHONPATH=src python benchmarks/bnb_benchmark.py --techniques [--acceptance]

Problems: the shipped mast (configs/mast.toml, every member a candidate: 141;
n_m = max(6, n_a) modes) and a synthetic one — ``beam``: patch actuators at
``--candidates`` equally spaced points of a simply supported beam (participation
k cos(kπx), smooth and strongly correlated: a hard case for the bound), or
``gauss``: i.i.d. normal participation.  For each n_a and objective
(κ and the score |ln λ| + ln κ) it prints the value of

* QR — QR with column pivoting on the leading window (greedy maximum volume),
* swap — steepest swap descent from QR (cmsoc.placement.bnb.swap_descent),
* LS — the project's multi-start swap local search (cmsoc.placement.local_search,
  its best κ / best score),
* BnB — branch and bound (warm start QR + swap), its status, proven bound and gap,
  nodes and seconds,

and how far each heuristic is from the proven optimum (κ: ratio − 1; score:
difference).  Timings include the warm start, not the modal analysis.

``--techniques``: the hard smooth case (the beam, n_a = n_m, κ) with each technique of the
engine on and off — member branching (depth first, metric bound; and without the metric),
cluster branching (best first; depth first; without the relaxation's metric, i.e. Hadamard per
interval; without the warm start; with the local search's best sets as incumbents) — and the
multi-start swap local search's best κ beside it.  The default is short (200 candidates,
n_a = 5, 10 s per run); ``--acceptance`` runs the issue's cases instead (400 candidates,
n_a = 8, 300 s; 1,999 candidates, n_a = 6 and 8, 600 s; cluster branching and the local search
only — the other rows at 400 candidates).  Timings on a shared machine are upper bounds.
"""

from __future__ import annotations

import argparse
import time
from math import comb
from pathlib import Path

import numpy as np

from cmsoc.placement.bnb import BnBOptions, branch_and_bound
from cmsoc.engine.volume import qr_greedy
from cmsoc.placement.incumbent import swap_descent
from cmsoc.placement.tally import Tally
from cmsoc.placement.local_search import local_search
from cmsoc.placement.scoring import Scorer
from cmsoc.analysis import analysis

ROOT = Path(__file__).resolve().parents[1]


def mast(n_m: int) -> np.ndarray:
    from cmsoc.config import load_study
    from cmsoc.placement.candidates import build_candidates

    study = load_study(ROOT / "configs" / "mast.toml")
    return build_candidates(study.model, analysis(study).compute_modes(n_m), "members", study.actuators, n_m).participation


def beam(n: int, n_m: int) -> np.ndarray:
    x = np.arange(1, n + 1) / (n + 1)
    k = np.arange(1, n_m + 1)
    return np.cos(np.pi * np.outer(x, k)) * k


def gauss(n: int, n_m: int) -> np.ndarray:
    return np.random.default_rng(1).standard_normal((n, n_m))


def value(scorer: Scorer, sets: np.ndarray, objective: str) -> float:
    s = scorer(np.asarray(sets, dtype=np.int64).reshape(-1, scorer.n_a))
    if objective == "score":
        return float(s.score.min())
    return float(np.where(s.degenerate | ~np.isfinite(s.kappa), np.inf, s.kappa).min())


def distance(v: float, best: float, objective: str) -> str:
    if not (np.isfinite(v) and np.isfinite(best)):
        return "—"
    return f"{v / best - 1:+.2%}" if objective == "kappa" else f"{v - best:+.4f}"


def fmt(v: float, objective: str) -> str:
    return f"{v:.5g}" if objective == "kappa" else f"{v:.4f}"


def run(name: str, b: np.ndarray, n_a: int, time_limit: float) -> None:
    scorer = Scorer(b, n_a)
    for objective in ("kappa", "score"):
        f = (lambda s: s.score) if objective == "score" else \
            (lambda s: np.where(s.degenerate | ~np.isfinite(s.kappa), np.inf, np.log(s.kappa)))
        qr = np.sort(qr_greedy(b[:, :n_a], n_a))
        v_qr = value(scorer, qr, objective)
        v_sw = value(scorer, swap_descent(scorer, qr, f), objective)
        t0 = time.perf_counter()
        tally = local_search(scorer, Tally(top_k=1), seed=0)
        t_ls = time.perf_counter() - t0
        v_ls = float(tally.best_kappa.kappa[0]) if objective == "kappa" and tally.best_kappa is not None else \
            float(tally.top.score[0]) if objective == "score" and tally.top is not None else np.inf
        r = branch_and_bound(b, n_a, objective, BnBOptions(time_limit=time_limit))
        ref = r.best_value
        tag = "" if r.proven else f" (gap {r.gap:.3g})"
        print(f"{name:>5} {b.shape[0]:>4} {b.shape[1]:>3} {n_a:>3} {objective:>5} {comb(b.shape[0], n_a):>9.2e} "
              f"{fmt(v_qr, objective):>11} {distance(v_qr, ref, objective):>9} "
              f"{fmt(v_sw, objective):>11} {distance(v_sw, ref, objective):>9} "
              f"{fmt(v_ls, objective):>11} {distance(v_ls, ref, objective):>9} {t_ls:>5.1f} "
              f"{fmt(ref, objective):>11} {fmt(r.bound, objective):>11} {r.status + tag:>24} "
              f"{r.nodes:>8} {r.elapsed:>7.2f}", flush=True)


TECHNIQUES = {          # name: (options, ClusterTree attributes, incumbent from the local search)
    "member": ({"branching": "member"}, {}, False),
    "member, no metric": ({"branching": "member", "metric": False}, {}, False),
    "cluster": ({"branching": "cluster"}, {}, False),
    "cluster, depth first": ({"branching": "cluster"}, {"max_open": 0}, False),
    "cluster, no metric": ({"branching": "cluster"}, {"iters": 0, "root_iters": 0}, False),
    "cluster, no warm start": ({"branching": "cluster", "warm_start": False}, {}, False),
    "cluster + LS incumbent": ({"branching": "cluster"}, {}, True),
}


def techniques(n: int, n_a: int, time_limit: float, names) -> None:
    """The beam with n candidates, n_a = n_m, κ: each technique's best κ, bound, gap and time."""
    from cmsoc.engine.volume import ClusterBranching as ClusterTree

    b = beam(n, n_a)
    scorer = Scorer(b, n_a)
    t0 = time.perf_counter()
    tally = local_search(scorer, Tally(top_k=5), seed=0)
    t_ls = time.perf_counter() - t0
    ls = float(tally.best_kappa.kappa[0])
    print(f"beam {n} candidates, n_a = n_m = {n_a}, time limit {time_limit:g} s; "
          f"local search (16 starts) best κ {ls:.6g} in {t_ls:.1f} s", flush=True)
    for name in names:
        opts, attrs, seed_ls = TECHNIQUES[name]
        saved = {k: getattr(ClusterTree, k) for k in attrs}
        for k, v in attrs.items():
            setattr(ClusterTree, k, v)
        try:
            inc = [tuple(int(x) for x in row) for row in tally.top.sets] + [tuple(int(x) for x in tally.best_kappa.sets[0])] \
                if seed_ls else None
            r = branch_and_bound(b, n_a, "kappa", BnBOptions(time_limit=time_limit, **opts), incumbent=inc)
        finally:
            for k, v in saved.items():
                setattr(ClusterTree, k, v)
        print(f"  {name:<24} {r.best_value:.6g}  bound {r.bound:.6g}  gap {r.gap:8.3%}  {r.status:<14} "
              f"nodes {r.nodes:>8}  {r.elapsed:7.1f} s  vs LS {r.best_value / ls - 1:+.3%}", flush=True)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--time-limit", type=float, default=120.0, help="seconds per branch and bound run")
    ap.add_argument("--na", default="4,5,6,7,8")
    ap.add_argument("--problems", default="mast,beam,gauss")
    ap.add_argument("--candidates", type=int, default=400, help="candidates of the synthetic problems")
    ap.add_argument("--techniques", action="store_true", help="the hard smooth case, each technique on and off")
    ap.add_argument("--acceptance", action="store_true", help="with --techniques: the issue's long cases")
    args = ap.parse_args()
    if args.techniques:
        import os
        print(f"load average {os.getloadavg()[0]:.2f} (2 cores, shared)")
        if not args.acceptance:
            techniques(200, 5, 10.0, list(TECHNIQUES))
            return
        techniques(400, 8, 300.0, list(TECHNIQUES))
        for n_a in (6, 8):
            techniques(1999, n_a, 600.0, ["cluster"])
        return
    nas = [int(v) for v in args.na.split(",")]
    print(f"time limit {args.time_limit:g} s per run; distances: κ ratio − 1, score difference, "
          "to the best set branch and bound found (proven unless a gap is shown)")
    print(f"{'prob':>5} {'n_c':>4} {'n_m':>3} {'n_a':>3} {'obj':>5} {'sets':>9} {'QR':>11} {'':>9} {'swap':>11} "
          f"{'':>9} {'LS':>11} {'':>9} {'s':>5} {'BnB best':>11} {'bound':>11} {'status':>24} {'nodes':>8} "
          f"{'s':>7}")
    for name in args.problems.split(","):
        for n_a in nas:
            n_m = max(6, n_a)
            b = mast(n_m) if name == "mast" else beam(args.candidates, n_m) if name == "beam" else \
                gauss(args.candidates, n_m)
            run(name, b, n_a, args.time_limit)


if __name__ == "__main__":
    main()
