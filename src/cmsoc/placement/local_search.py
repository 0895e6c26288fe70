"""Combinatorial search beyond the exhaustive limit: multi-start swap local search.

Starts: the best sets of a seeded random sample, plus random sets.  From each
start, the whole swap neighbourhood (replace one member by any candidate not
in the set: n_a·(n_cand − n_a) sets) is scored in one vectorised call and the
best improving swap taken, until none improves (steepest descent).  A
neighbourhood of more than ``LOCAL_NEIGHBOURHOOD`` sets (a million beam
positions) is sampled: each step swaps in a seeded random choice of the
candidates outside the set.  The objective is the scalar score
|ln λ| + ln κ; every scored set also feeds the tally (front, top-K), so the
report reflects all evaluated sets, each counted once (:class:`SeenSets`:
8 bytes a set).  The search stops after ``LOCAL_MAX_SCORED`` scorings, which
bounds its time and that memory.  Seeded, hence deterministic.
"""

from __future__ import annotations

import numpy as np

from ..tolerances import LOCAL_MAX_SCORED, LOCAL_NEIGHBOURHOOD
from .scoring import Scorer
from .tally import Tally, take


def local_search(scorer: Scorer, tally: Tally, seed: int = 0, restarts: int = 16, sample: int = 20000,
                 max_steps: int = 200, mirror: np.ndarray | None = None,
                 neighbourhood: int = LOCAL_NEIGHBOURHOOD, max_scored: int = LOCAL_MAX_SCORED) -> Tally:
    """Multi-start steepest swap descent; every distinct set is scored (and counted) once.

    Parameters
    ----------
    scorer : Scorer
    tally : Tally
        Receives every distinct set scored.
    seed : int
        Of the random sample, the random starts and the sampled neighbourhoods.
    restarts : int
        Starts: the best half of the sample's sets, then random sets.
    sample : int
        Random sets scored first (every set when there are no more: exhaustive).
    max_steps : int
        Descent steps per start at most.
    mirror : array, optional
        Candidate mirror images: a set and its mirror image are scored once.
    neighbourhood : int
        Swap sets a step scores at most; beyond, a seeded sample of the outside candidates is swapped in.
    max_scored : int
        Scorings (repeats included, all starts) after which the search stops with what it found.

    Returns
    -------
    Tally
        ``tally``, with the sets scored.
    """
    from math import comb

    from .enumerate import exhaustive
    rng = np.random.default_rng(seed)
    n, k = scorer.n_cand, scorer.n_a
    if comb(n, k) <= sample:               # small enough: the optimiser would only repeat itself
        return exhaustive(scorer, tally, mirror=mirror)
    seen = SeenSets(n)
    budget = [int(max_scored)]             # scorings left

    def score(sets: np.ndarray):
        budget[0] -= len(sets)
        return scorer(sets)

    pool = np.unique(np.sort(np.array([rng.choice(n, size=k, replace=False) for _ in range(sample)]), axis=1),
                     axis=0)
    pool = pool[seen.fresh(pool)]
    s = score(pool)
    tally.add(s)
    good = np.argsort(s.score)[: restarts // 2]
    starts = [pool[i] for i in good] + [rng.choice(n, size=k, replace=False) for _ in range(restarts - len(good))]
    for start in starts:
        if budget[0] <= 0:
            break
        current = np.sort(start)
        current_score = score(current[None]).score[0]
        for _ in range(max_steps):
            cand = np.sort(_neighbours(current, n, neighbourhood, rng), axis=1)
            if mirror is not None:
                from .candidates import canonical
                cand = cand[canonical(cand, mirror)]
            if not len(cand) or budget[0] <= 0:
                break
            sc = score(cand)
            new = seen.fresh(cand)                 # the tally counts each set once
            if new.any():
                tally.add(take(sc, new))            # their scores from this call, not scored again
            j = int(np.argmin(sc.score))
            if not sc.score[j] < current_score:
                break
            current, current_score = np.sort(cand[j]), sc.score[j]
    return tally


def _neighbours(current: np.ndarray, n: int, limit: int | None = None, rng=None) -> np.ndarray:
    """The swap neighbours of ``current`` (each member replaced by a candidate outside it), or, when there
    are more than ``limit``, those with a seeded sample of ⌊limit / n_a⌋ outside candidates (``rng``)."""
    free = np.ones(n, bool)
    free[current] = False
    outside = np.flatnonzero(free)                 # (np.setdiff1d took 1 s a step at a million candidates)
    k = len(current)
    if limit is not None and k * len(outside) > limit:
        pick = rng.choice(len(outside), size=max(1, limit // k), replace=False)
        outside = outside[np.sort(pick)]
    nb = np.repeat(current[None], k * len(outside), axis=0)
    pos = np.repeat(np.arange(k), len(outside))
    nb[np.arange(len(nb)), pos] = np.tile(outside, k)
    return nb


class SeenSets:
    """The sets (sorted rows of candidate indices) met so far, 8 bytes each, for counting each set once.

    A set's key is exact, Σ_i row_i·n^i, when n^{n_a} < 2⁶³ (a million candidates, n_a ≤ 3); beyond, a
    64-bit mix of the row (splitmix64), where two of the at most ``LOCAL_MAX_SCORED`` sets share a key
    with probability below 1e-6 (the later one is then not tallied; the descent still sees its score).
    Keys are kept in sorted runs merged as a binary counter: a look-up is a few binary searches, an
    insertion amortised O(log) per key; no Python object per set (a ``set`` of bytes took ~100 bytes a
    set: 3 GiB in 59 s for a million beam positions).
    """

    def __init__(self, n_cand: int):
        self.n_cand = int(n_cand)
        self.runs: list[np.ndarray] = []

    def __len__(self) -> int:
        return sum(len(r) for r in self.runs)

    def keys(self, sets: np.ndarray) -> np.ndarray:
        """One uint64 key per row of ``sets``."""
        rows = np.asarray(sets, dtype=np.int64)
        k = rows.shape[1]
        if self.n_cand ** k < 2**63:                       # exact: the row as digits of base n_cand
            key = np.zeros(len(rows), np.int64)
            for c in range(k - 1, -1, -1):
                key = key * self.n_cand + rows[:, c]
            return key.view(np.uint64)
        key = np.full(len(rows), 0x9E3779B97F4A7C15, np.uint64)
        for c in range(k):
            key = _mix(key ^ rows[:, c].astype(np.uint64))
        return key

    def fresh(self, sets: np.ndarray) -> np.ndarray:
        """Mask of the rows of ``sets`` not met before (the first of equal rows), which are remembered."""
        mask = np.zeros(len(sets), bool)
        if not len(sets):
            return mask
        keys, first = np.unique(self.keys(sets), return_index=True)
        new = np.ones(len(keys), bool)
        for run in self.runs:
            i = np.minimum(np.searchsorted(run, keys), len(run) - 1)
            new &= run[i] != keys
        mask[first[new]] = True
        self._insert(keys[new])
        return mask

    def _insert(self, keys: np.ndarray) -> None:
        if not len(keys):
            return
        self.runs.append(keys)
        while len(self.runs) > 1 and len(self.runs[-2]) <= 2 * len(self.runs[-1]):
            b, a = self.runs.pop(), self.runs.pop()
            merged = np.concatenate([a, b])
            merged.sort(kind="stable")
            self.runs.append(merged)


def _mix(x: np.ndarray) -> np.ndarray:
    """splitmix64's finaliser (wrapping uint64 arithmetic)."""
    x = (x ^ (x >> np.uint64(30))) * np.uint64(0xBF58476D1CE4E5B9)
    x = (x ^ (x >> np.uint64(27))) * np.uint64(0x94D049BB133111EB)
    return x ^ (x >> np.uint64(31))
