"""Bundles, regions and spacing (cmsoc.engine.rules): certificates on the mast, and agreement with brute force.

Run: PYTHONPATH=src python benchmarks/rules.py [--bundles 8] [--modes 6] [--time-limit 120] [--brute 200]

1. Triaxial accelerometers over the mast's joints (`configs/mast.toml`: the 40 keypoints with three free
   translations, their ux, uy, uz rows of the mode shapes as one bundle each): the D-optimal
   ``--bundles`` of them on ``--modes`` modes, by ``cmsoc.select(..., groups=...)`` — status, log det,
   nodes, wall time — next to the unconstrained D-optimal rows of the same count (the bundles' price),
   and the root bound with and without the bundles (T_U against T, module docstring of engine/rules).
2. The placement search with rules on the mast: members at least 0.3 m apart (κ, n_m = 6, n_a = 4 and 6,
   branch and bound) and point forces bundled by node (κ, n_m = n_a = 6).
3. ``--brute`` seeded random problems (n ≤ 11 rows, groups of 2–3, up to two regions, spacing) per
   objective: the unit tree and the enumeration against itertools brute force — how many agree.
"""

from __future__ import annotations

import argparse
import itertools
import math
import time

import numpy as np

import cmsoc
from cmsoc.engine.rules import Region, Rules, search_rules
from cmsoc.engine.rule_objectives import Entropy, LogDet
from cmsoc.placement.ruled import VolumeObjective
from cmsoc.placement.scoring import Scorer


def mast_bundles(n_bundles: int, n_modes: int, time_limit: float) -> None:
    study = cmsoc.load_study("configs/mast.toml")
    m = study.model
    modes = cmsoc.modal_analysis(m, n_modes)
    labels = list(m.dof_labels)
    rows, groups, names = [], [], []
    for kp, node in m.mesh.keypoint_nodes.items():
        idx = [f"{node}.{d}" for d in ("ux", "uy", "uz")]
        if all(i in labels for i in idx):
            groups.append(list(range(len(rows), len(rows) + 3)))
            rows += [labels.index(i) for i in idx]
            names.append(kp)
    B = modes.shapes[rows]
    k = 3 * n_bundles
    print(f"mast: {len(groups)} joints with three free translations, {n_modes} modes, {n_bundles} triaxial bundles "
          f"(k = {k} rows; C({len(groups)}, {n_bundles}) = {math.comb(len(groups), n_bundles):,} sets)")
    t = time.perf_counter()
    s = cmsoc.select(B, k, groups=groups, time_limit=time_limit)
    dt = time.perf_counter() - t
    chosen = [names[g] for g in range(len(groups)) if groups[g][0] in s.indices]
    print(f"  bundles      {s.status:<15} log det {s.value:10.5f}  gap {s.gap:.2g} nats  {s.nodes:6,} nodes "
          f"{dt:7.2f} s   joints {' '.join(chosen)}")
    t = time.perf_counter()
    u = cmsoc.select(B, k, time_limit=time_limit)
    print(f"  rows alone   {u.status:<15} log det {u.value:10.5f}  gap {u.gap:.2g} nats  {u.nodes:6,} nodes "
          f"{time.perf_counter() - t:7.2f} s   (the bundles cost {u.value - s.value:.3f} nats)")
    obj = LogDet(B, np.arange(len(rows)))
    free = np.arange(len(rows))
    for label, rules in (("T_U (bundles)", Rules.of(len(rows), groups)), ("T (rows)", Rules.of(len(rows)))):
        units = np.arange(len(rules.units))
        pos = rules.unit_of[free]
        ub, _ = obj.bound(np.empty(0, np.int64), free, k,
                          lambda g: rules.top(units, np.bincount(pos, weights=g, minlength=len(units)), k))
        print(f"  root bound {label:<14} {ub + obj.offset:10.5f}  (above the bundles' optimum by "
              f"{ub + obj.offset - s.value:.3f} nats)")


def search_rules_on_mast() -> None:
    text = open("configs/mast.toml").read()
    old = '[search]\ncandidates = "members"\nmodes = [2, 3]\nactuators = [1, 2, 3]\ntop = 10\ncase = "case6"\nforce_limit = "capacity"\n'
    assert old in text, "configs/mast.toml's [search] table changed: update this benchmark"
    cases = {"members, min_distance = 0.3 m, n_m = 6, n_a = 4":
             '[search]\ncandidates = "members"\nmodes = [6]\nactuators = [4]\nmin_distance = 0.3\n',
             "members, min_distance = 0.3 m, n_m = 6, n_a = 6":
             '[search]\ncandidates = "members"\nmodes = [6]\nactuators = [6]\nmin_distance = 0.3\n',
             "point forces bundled by node, n_m = n_a = 6":
             '[search]\ncandidates = "translations"\nbundles = "node"\nmodes = [6]\nactuators = [6]\n'}
    from cmsoc.config import study_from_dict
    import tomllib

    for label, table in cases.items():
        cfg = tomllib.loads(text.replace(old, table + 'top = 5\nload = "none"\nmethod = "branch_and_bound"\n'
                                                      'objective = "kappa"\n'))
        study = study_from_dict(cfg, "mast.toml")
        t = time.perf_counter()
        g = cmsoc.run_search(study).groups[0]
        print(f"  {label:<48} {g.status:<15} κ {g.best.kappa:.6g}  {' '.join(g.best.actuators)}  {g.n_sets:,} sets, "
              f"{g.n_pruned:,} pruned  {time.perf_counter() - t:.2f} s")


def brute(n_problems: int) -> None:
    rng = np.random.default_rng(2026)
    agree = {"logdet": [0, 0], "kappa": [0, 0], "entropy": [0, 0]}
    t = time.perf_counter()
    for _ in range(n_problems):
        n, m = int(rng.integers(6, 12)), int(rng.integers(2, 4))
        perm = rng.permutation(n)
        groups = [sorted(perm[i:i + 3].tolist()) for i in range(0, int(rng.integers(0, 7)), 3)]
        regions = [Region("r", tuple(sorted(rng.choice(n, n // 2, replace=False).tolist())), int(rng.integers(1, 3)),
                          bool(rng.integers(2)))]
        X = rng.uniform(size=(n, 2))
        rules = Rules.of(n, groups, regions, 0.3, X)
        B = rng.normal(size=(n, m))
        for name, k, obj in (("logdet", m + 1, LogDet(B, np.arange(n))), ("kappa", m, VolumeObjective(Scorer(B, m),
                                                                                                      "kappa")),
                             ("entropy", m + 1, Entropy(B @ B.T + 0.1 * np.eye(n)))):
            sets = np.array(list(itertools.combinations(range(n), k)))
            ok = rules.admissible(sets)
            v = obj.values(sets[ok]) if ok.any() else np.empty(0)
            best = float(v.max()) if len(v) and v.max() > -np.inf else -math.inf
            for res in (search_rules(obj, rules, k, leaf_limit=1), search_rules(obj, rules, k, exhaustive=True)):
                agree[name][1] += 1
                agree[name][0] += (res.best_set is None and best == -math.inf) or abs(res.value - best) <= 1e-9 * max(1, abs(best))
    print(f"  {n_problems} random problems × (tree, enumeration), {time.perf_counter() - t:.1f} s: " +
          ", ".join(f"{k} {a}/{b} agree" for k, (a, b) in agree.items()))


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--bundles", type=int, default=8)
    ap.add_argument("--modes", type=int, default=6)
    ap.add_argument("--time-limit", type=float, default=120.0)
    ap.add_argument("--brute", type=int, default=200)
    a = ap.parse_args()
    mast_bundles(a.bundles, a.modes, a.time_limit)
    print("search with rules on the mast (branch and bound, objective κ):")
    search_rules_on_mast()
    print("against brute force:")
    brute(a.brute)


if __name__ == "__main__":
    main()
