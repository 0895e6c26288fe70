"""Combinatorial search beyond the exhaustive limit: multi-start swap local search.

Starts: the best sets of a seeded random sample, plus random sets.  From each
start, the whole swap neighbourhood (replace one member by any candidate not
in the set: n_a·(n_cand − n_a) sets) is scored in one vectorised call and the
best improving swap taken, until none improves (steepest descent).  The
objective is the scalar score |ln λ| + ln κ; every scored set also feeds the
tally (front, top-K), so the report reflects all evaluated sets.  Seeded,
hence deterministic.
"""

from __future__ import annotations

import numpy as np

from .tally import Tally
from .scoring import Scorer


def local_search(scorer: Scorer, tally: Tally, seed: int = 0, restarts: int = 16, sample: int = 20000,
                 max_steps: int = 200, mirror: np.ndarray | None = None) -> Tally:
    """Multi-start steepest swap descent; every distinct set is scored (and counted) once."""
    from math import comb

    from .enumerate import exhaustive
    rng = np.random.default_rng(seed)
    n, k = scorer.n_cand, scorer.n_a
    if comb(n, k) <= sample:               # small enough: the optimiser would only repeat itself
        return exhaustive(scorer, tally, mirror=mirror)
    seen: set[bytes] = set()

    def fresh(sets: np.ndarray) -> np.ndarray:
        keep = []
        for i, row in enumerate(sets):
            key = row.tobytes()
            if key not in seen:
                seen.add(key)
                keep.append(i)
        return sets[keep]

    pool = fresh(np.unique(np.sort(np.array([rng.choice(n, size=k, replace=False) for _ in range(sample)]),
                                   axis=1), axis=0))
    s = scorer(pool)
    tally.add(s)
    good = np.argsort(s.score)[: restarts // 2]
    starts = [pool[i] for i in good] + [rng.choice(n, size=k, replace=False) for _ in range(restarts - len(good))]
    for start in starts:
        current = np.sort(start)
        current_score = scorer(current[None]).score[0]
        for _ in range(max_steps):
            cand = np.sort(_neighbours(current, n), axis=1)
            if mirror is not None:
                from .candidates import canonical
                cand = cand[canonical(cand, mirror)]
            if not len(cand):
                break
            sc = scorer(cand)
            new = fresh(cand)                      # the tally counts each set once
            if len(new):
                tally.add(scorer(new))
            j = int(np.argmin(sc.score))
            if not sc.score[j] < current_score:
                break
            current, current_score = np.sort(cand[j]), sc.score[j]
    return tally


def _neighbours(current: np.ndarray, n: int) -> np.ndarray:
    outside = np.setdiff1d(np.arange(n), current)
    k = len(current)
    nb = np.repeat(current[None], k * len(outside), axis=0)
    pos = np.repeat(np.arange(k), len(outside))
    nb[np.arange(len(nb)), pos] = np.tile(outside, k)
    return nb
