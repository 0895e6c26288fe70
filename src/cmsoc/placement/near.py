"""The near-optimal catalogue: every set within ε of the optimum, as branch and bound proves it.

Engineers choose among near-equivalent sets by wiring, access or mass, so the search can list
every set S whose value is within ε of the best one f*:

    kappa:  κ(S) ≤ (1 + ε) κ*          score:  s(S) ≤ s* + ε,

values as :class:`~cmsoc.placement.scoring.Scorer` computes them (the comparison in floating point
exactly as written, so a brute force that evaluates the same expression lists the same sets).

Branch and bound collects them by pruning against the catalogue's admission value instead of the
incumbent's: a subtree whose bound cannot come within ε of the incumbent holds no listed set,
and when the search closes every set within ε of the (then proven) optimum has been scored and
offered — the catalogue is *complete*.  The admission value only falls as the incumbent improves
(a set listed against an earlier, worse incumbent is dropped when it leaves the ε band of the
new one), so nothing a later incumbent admits is pruned earlier.

The cap.  At most ``cap`` sets are kept: beyond it the catalogue keeps the ``cap`` best (by value,
then the set's indices lexicographically, as the tally ranks) and its admission value becomes the
``cap``-th value — the search then prunes as for a top-``cap`` list, and the catalogue is marked
incomplete (``overflow``): more sets are within ε than it lists.
"""

from __future__ import annotations

import numpy as np

from .objective import objective as as_objective
from .scoring import Scores
from .tally import concat, row_keys, take

__all__ = ["NearCatalogue"]


class NearCatalogue:
    """The sets within ``within`` of the best value offered so far, at most ``cap`` of them.

    Parameters
    ----------
    objective : {"kappa", "score"}
        κ (the band is relative, κ ≤ (1 + ε) κ*) or the score (absolute, s ≤ s* + ε).
    within : float
        ε ≥ 0.
    cap : int
        The most sets kept.
    """

    def __init__(self, objective: str, within: float, cap: int):
        if not (within >= 0 and np.isfinite(within)):
            raise ValueError(f"near-optimal band must be a finite number ≥ 0, got {within!r}")
        if cap < 1:
            raise ValueError(f"near-optimal cap must be ≥ 1, got {cap!r}")
        self.objective, self.within, self.cap = objective, float(within), int(cap)
        self.overflow = False
        self._rows: Scores | None = None
        self._v = np.empty(0)
        self._best = np.inf

    def band(self, best: float) -> float:
        """The largest value within ε of ``best``: (1 + ε)·best (κ) or best + ε (score)."""
        return as_objective(self.objective).band(best, self.within)

    @property
    def admission(self) -> float:
        """The largest value a set may have to be listed now (∞ before any usable set)."""
        lim = self.band(self._best)
        if self.overflow and len(self._v) >= self.cap:
            lim = min(lim, float(self._v[-1]))
        return lim

    def add(self, s: Scores, v: np.ndarray, best: float) -> None:
        """Offer scored sets ``s`` (sorted rows) with their values ``v`` (∞: unusable), the best
        value known being ``best`` (the incumbent's, which may have just improved)."""
        self._best = min(self._best, float(best))
        lim = self.admission
        keep = np.flatnonzero(np.isfinite(v) & (v <= lim))
        stale = len(self._v) and self._v[-1] > lim
        if not len(keep) and not stale:
            return
        rows = concat(self._rows, take(s, keep))
        vals = np.concatenate([self._v, v[keep]])
        _, first = np.unique(row_keys(rows.sets), return_index=True)       # a set offered twice counts once
        ok = first[vals[first] <= lim]
        order = ok[np.lexsort((*rows.sets[ok][:, ::-1].T, vals[ok]))]
        if len(order) > self.cap:
            self.overflow = True
            order = order[: self.cap]
        self._rows, self._v = take(rows, order), vals[order]

    def tighten(self, best: float) -> None:
        """A better value is known (a set outside the catalogue's space): drop the sets that left
        its band."""
        self._best = min(self._best, float(best))
        if self._rows is not None:
            keep = self._v <= self.admission
            self._rows, self._v = take(self._rows, keep), self._v[keep]

    def sets(self) -> Scores | None:
        """The listed sets, best first (None: none)."""
        return self._rows if self._rows is not None and len(self._v) else None

    @property
    def count(self) -> int:
        return len(self._v)
