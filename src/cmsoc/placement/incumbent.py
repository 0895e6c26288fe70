"""The incumbent of branch and bound (:mod:`cmsoc.placement.bnb`): the best set scored so far,
the pruning threshold it sets, and the warm start that finds a first one.

Notation as in :mod:`cmsoc.placement.bnb`: D_t = m_0, D_b = m_{n_c}, a = ln|D_t|,
b = ln|D_b|; the internal objective is f = ln κ = −a (``kappa``) or
f = s = max(−b, b − 2a) (``score``), and the tree compares bounds on −f ("val").

Ties.  Sets are compared on the value reported — κ for ``kappa``, the score for
``score``, both as :class:`~cmsoc.placement.scoring.Scorer` computes them and as the
exhaustive tally compares them — and among equal values the lexicographically
smallest set is kept.  (Not on ln κ: two κ one ulp apart usually have the same
logarithm, ln compressing them below its own resolution, and the lexicographic
tie-break would then keep the larger κ.)

Pruning threshold.  A subtree is pruned when its bound on −f falls below
``need``, the incumbent's −f less a margin: with the relative margin r = 10⁻⁹,
the absolute one α = 10⁻¹³ and V_w = the largest possible volume of window w
(the product of the n_a largest row norms, Hadamard),

    kappa (or one window):  need = ln(|D_t*| (1 − r) − α V_t),
    score:                  need = −s* − 3r − 3α (V_t / |D_t*| + V_b / |D_b*|),

the score's margin covering its three logarithms (2a + b).  The margins exceed
the scorer's own determinant error (≲ n_a³ ε times the window's Hadamard
product, at most V_w), so every set within rounding of the incumbent is scored,
ties included, and the value found is the exhaustive one.

Warm start.  QR with column pivoting (greedy maximum volume, :func:`qr_greedy`)
on the top window — for the score also on the bottom and the stacked,
normalised windows — with the required members projected out, each start
followed by a steepest swap descent (:func:`swap_descent`).
"""

from __future__ import annotations

from typing import Callable, Sequence

import numpy as np

from ..engine.volume import qr_greedy
from .near import NearCatalogue
from .objective import objective as as_objective
from .scoring import Scorer, Scores

__all__ = ["Incumbent", "qr_greedy", "swap_descent"]

_REL_MARGIN = 1e-9          # prune only below the incumbent by this (relative) ...
_ABS_MARGIN = 1e-13         # ... plus this fraction of the largest possible volume
FLOOR = -np.finfo(float).max   # threshold without an incumbent: only zero volumes (exactly degenerate) pruned


class Incumbent:
    """The best set offered so far and the pruning threshold ``need`` it sets.

    ``scale``: the largest possible volume of each window (the absolute margin's scale);
    one window for κ (and for the score when n_m = n_a), two for the score.

    ``n_new`` counts the tree's leaves scored that ``known`` (a mask function of sorted rows: the
    sets another route scored before, e.g. the local search's) does not hold, so that together they
    count every set once (the warm start's sets are not counted, as its swap neighbourhoods are not)."""

    def __init__(self, scorer: Scorer, objective: str, scale: Sequence[float],
                 known: Callable[[np.ndarray], np.ndarray] | None = None, *, within: float | None = None,
                 within_max: int = 10_000):
        self.scorer, self.objective, self.scale = scorer, str(objective), list(scale)
        self.obj = as_objective(objective)
        self.near = None if within is None else NearCatalogue(objective, within, within_max)
        self.best_f = np.inf          # internal objective: ln κ or the score
        self.best_v = np.inf          # the value reported: κ or the score
        self.best_set: tuple[int, ...] | None = None
        self.best_row: Scores | None = None
        self.need = FLOOR             # a subtree must reach this (−f_best − margin) in "val" units
        self.known = known
        self.n_new = 0
        self.outside_v = np.inf       # the best value of sets outside the space (bounds only: offer_outside)
        self._outside_row: Scores | None = None

    def admits(self, bounds):
        """Whether subtrees of these bounds (val, elementwise) may hold a set better than the
        incumbent: bound ≥ ``need`` (the tree driver's pruning test, :mod:`cmsoc.engine.tree`)."""
        return bounds >= self.need

    def f(self, s: Scores) -> np.ndarray:
        """The internal objective of scored sets (∞ where unusable)."""
        return self.obj.internal(s)

    def _reported(self, s: Scores) -> np.ndarray:
        return self.obj.values(s)

    def offer(self, sets: np.ndarray, leaves: bool = False) -> None:
        """Score ``sets`` (sorted rows) and update the incumbent; ``leaves``: the tree's (each
        offered once), counted in ``n_new`` but those ``known``."""
        if not len(sets):
            return
        if leaves:
            self.n_new += len(sets) - (0 if self.known is None else int(np.count_nonzero(self.known(sets))))
        s = self.scorer(sets)
        v = self._reported(s)
        j = int(np.argmin(v))
        vj = v[j]
        if self.near is not None:
            admitted = self.near.admission
            self.near.add(s, v, min(self.best_v, float(vj)))
            if self.near.admission != admitted:
                self._update_need()
        if not np.isfinite(vj) or vj > self.best_v:
            return
        ties = np.flatnonzero(v == vj)
        if len(ties) > 1:
            order = np.lexsort(tuple(s.sets[ties][:, ::-1].T))
            j = int(ties[order[0]])
        cand = tuple(int(x) for x in s.sets[j])
        if vj < self.best_v or self.best_set is None or cand < self.best_set:
            self.best_v, self.best_set = float(vj), cand
            self.best_f = float(self.f(s)[j])
            self.best_row = Scores(s.sets[j:j + 1], s.lam[j:j + 1], s.kappa[j:j + 1], s.degenerate[j:j + 1])
            self._update_need()

    def offer_outside(self, sets: np.ndarray) -> None:
        """Score sets from outside this search space (another subtree's best, on a distributed run):
        their value tightens the pruning threshold as the incumbent's would, but they are never the
        result — so a subtree none of whose sets beats them ends with no best set of its own."""
        if not len(sets):
            return
        s = self.scorer(np.sort(np.asarray(sets, dtype=np.int64), axis=1))
        v = self._reported(s)
        j = int(np.argmin(v))
        if np.isfinite(v[j]) and v[j] < self.outside_v:
            self.outside_v = float(v[j])
            self._outside_row = Scores(s.sets[j:j + 1], s.lam[j:j + 1], s.kappa[j:j + 1], s.degenerate[j:j + 1])
            if self.near is not None:
                self.near.tighten(self.outside_v)
            self._update_need()

    def _update_need(self) -> None:
        """The pruning threshold from the best value known (the incumbent's or an outside set's) and,
        with a near-optimal catalogue, its admission value, with the rounding margin."""
        inside = self.best_row is not None and self.best_v <= self.outside_v
        s = self.best_row if inside else self._outside_row
        if s is None:
            return
        ref = self.best_v if inside else self.outside_v
        lim = ref if self.near is None else max(ref, self.near.admission)     # the value a set must reach
        top = 1.0 / float(s.kappa[0])
        if self.obj.ratio or len(self.scale) == 1:          # one window decides (the score with one: ln κ)
            top = min(top, self.obj.volume(lim))
            v = top * (1 - _REL_MARGIN) - _ABS_MARGIN * self.scale[0]
            self.need = np.log(v) if v > 0 else FLOOR
            return
        bot = top / float(s.lam[0])
        spread = np.exp(2 * (lim - ref))          # volumes within the band are at most this much smaller
        d = 3 * _REL_MARGIN + 3 * _ABS_MARGIN * spread * (self.scale[0] / top + self.scale[1] / bot)
        self.need = -lim - d

    def value(self, f: float) -> float:
        """The reported value (κ or the score) of the internal objective ``f``; the incumbent's own
        κ bit for bit as the scorer computed it."""
        if self.best_row is not None and f == self.best_f:
            return float(self.obj.of(self.best_row)[0])      # bit-identical to the scorer
        return float(self.obj.reported(f))

    def warm_start(self, windows: list[np.ndarray], require: Sequence[int], allowed: np.ndarray, r: int) -> None:
        """Offer the QR-pivoting starts of every window (required members projected out) and their
        swap-descent optima."""
        req = list(require)
        if r == 0 or len(allowed) < r:
            return
        starts = []
        mats = [w[allowed] for w in windows]
        if req:
            mats = [_project_out(m, w[req]) for m, w in zip(mats, windows)]
        if len(windows) == 2:
            stacked = np.hstack([m / (np.linalg.norm(m, axis=1).max() or 1.0) for m in mats])
            mats = mats + [stacked]
        for m in mats:
            starts.append(np.sort(np.concatenate([req, allowed[qr_greedy(m, r)]]).astype(np.int64)))
        for s0 in starts:
            self.offer(s0[None])
            s1 = swap_descent(self.scorer, s0, self.f, fixed=req, allowed=allowed)
            self.offer(s1[None])

    def offer_known(self, incumbent, require: Sequence[int], allowed: np.ndarray) -> None:
        """Offer known set(s) (one sequence of indices, or several): those of n_a distinct allowed
        candidates holding the required ones."""
        if incumbent is None:
            return
        n_a = self.scorer.n_a
        arr = [np.asarray(x, dtype=np.int64).ravel() for x in
               ([incumbent] if np.ndim(np.asarray(incumbent, dtype=object)) == 1 and
                all(np.isscalar(v) for v in incumbent) else incumbent)]
        ok = set(allowed.tolist()) | set(require)
        for x in arr:
            if len(x) == n_a and len(set(x.tolist())) == n_a and set(require) <= set(x.tolist()) \
                    and set(x.tolist()) <= ok:
                self.offer(np.sort(x)[None])


def _project_out(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Rows of X projected onto the orthogonal complement of the rows of F."""
    if not len(F):
        return X
    q, rr = np.linalg.qr(F.T)
    keep = np.abs(np.diag(rr)) > 1e-12 * (np.abs(rr).max() or 1.0)
    q = q[:, keep]
    return X - (X @ q) @ q.T


def swap_descent(scorer: Scorer, start: np.ndarray, f: Callable[[Scores], np.ndarray] | None = None,
                 fixed: Sequence[int] = (), allowed: np.ndarray | None = None, max_steps: int = 200) -> np.ndarray:
    """Steepest swap descent from ``start``: replace one member (not in ``fixed``) by any
    allowed non-member, all swaps scored in one call, until none improves.

    Parameters
    ----------
    scorer : Scorer
    start : ndarray of int
        The starting set (n_a indices).
    f : callable, optional
        Objective of a :class:`Scores` batch, smaller is better (default: the score).
    fixed : sequence of int
        Members never swapped out.
    allowed : ndarray of int, optional
        Candidates that may be swapped in (default: all).
    max_steps : int

    Returns
    -------
    ndarray of int
        The sorted local optimum.
    """
    f = f or (lambda s: s.score)
    cur = np.sort(np.asarray(start, dtype=np.int64))
    allowed = np.arange(scorer.n_cand) if allowed is None else np.asarray(allowed, dtype=np.int64)
    fixed = set(int(v) for v in fixed)
    cur_f = f(scorer(cur[None]))[0]
    for _ in range(max_steps):
        outside = np.setdiff1d(allowed, cur)
        pos = np.array([k for k, v in enumerate(cur) if int(v) not in fixed], dtype=np.int64)
        if not len(outside) or not len(pos):
            break
        nb = np.repeat(cur[None], len(pos) * len(outside), axis=0)
        nb[np.arange(len(nb)), np.repeat(pos, len(outside))] = np.tile(outside, len(pos))
        nb = np.sort(nb, axis=1)
        fv = f(scorer(nb))
        j = int(np.argmin(fv))
        if not fv[j] < cur_f:
            break
        cur, cur_f = nb[j], fv[j]
    return cur
