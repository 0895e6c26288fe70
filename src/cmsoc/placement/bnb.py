"""Branch and bound: the proven best actuator set for κ or the scalar score.

Notation (as in :mod:`cmsoc.placement.scoring`): candidate c has modal
participation b_c ∈ R^{n_m}; a set S of n_a candidates has window minors
m_k(S) = det B̂_S[k : k+n_a].  Write w_c = b_c[:n_a] (top window) and
v_c = b_c[n_c:] (bottom window, n_c = n_m − n_a), D_t(S) = m_0(S),
D_b(S) = m_{n_c}(S), a = ln|D_t|, b = ln|D_b|.

Objectives (both minimised):

* ``kappa``: ln κ = −a, i.e. maximise the volume |det W_S| — maximum-volume
  (D-optimal) subset selection on the rows w_c.
* ``score``: s = |ln λ| + ln κ = |a − b| − a = max(−b, b − 2a).  When b ≤ a,
  s = −b; when b ≥ a, s = b − 2a ≥ −a.  Hence **s ≥ −min(a, b)**, with equality
  when b ≤ a.  For n_m = n_a there is one window and s = ln κ (λ ≡ 1, as in
  the scorer).

The tree.  A node is (F, A): the fixed members F and the allowed candidates
A; its leaves are the sets F ∪ R, R ⊆ A, |R| = r = n_a − |F|.  Expanding a
node sorts A by projected norm (largest first) as a_1, a_2, ... and makes
children (F ∪ {a_i}, {a_{i+1}, ...}): every leaf lies in exactly one child,
and the child counts C(|A| − i, r − 1) are the leaves a pruned child covers,
so ``pruned + scored`` is exactly the size of the search space.

The volume bound.  Let Π_F project onto the orthogonal complement of
span{w_f : f ∈ F}.  Gram–Schmidt gives, for any R,

    |det W_{F∪R}| = vol(F) · vol(Π_F R)  ≤  vol(F) · Π_{j∈R} ‖Π_F w_j‖      (Hadamard)

and the right side is at most vol(F) times the product of the r largest
projected norms over A: an upper bound on the volume of every leaf of the
node.  Since projections only shorten vectors (Π_{F∪{c}} = Π_c' Π_F), the
bound is monotone down the tree.  It is evaluated for *all children of a
node at once*: with p_j = Π_F w_j, G = P Pᵀ, the norms of p_j projected off
p_i are Q_ij = ‖p_j‖² − G_ij²/‖p_i‖², so child i's bound is

    U_i = vol(F) · ‖p_i‖ · Π (the r − 1 largest √Q_ij, j > i)

— one matrix product and one partial sort per node.  At r = 2 the same
matrix gives every leaf's volume exactly (vol(F)·‖p_i‖·√Q_ij), so the
leaves of a node are screened in one operation and only those that can beat
the incumbent go to :class:`~cmsoc.placement.scoring.Scorer`, whose λ, κ,
score and degeneracy rule (relative minors, idle candidates) decide — the
values reported are bit-identical to the exhaustive route.  Degenerate sets
are never optimal and the bound never needs to know about them: it bounds
the volume of all sets, degenerate or not.

The metric bound.  Hadamard's inequality holds in any metric: for M ≻ 0 on
the r-dimensional complement and ℓ_j = p_jᵀ M⁻¹ p_j,

    vol(Π_F R)² = det M · det(Gram of M^{-1/2} p_j, j ∈ R)  ≤  det M · Π_{j∈R} ℓ_j,

so vol(F)² det M times the r largest ℓ_j bounds every leaf — M = I is the
bound above, and M = X* = Σ z*_j p_j p_jᵀ, the optimum of the log-det
relaxation (0 ≤ z ≤ 1, Σ z = r; see :mod:`cmsoc.placement.bound`), makes it
as tight as that relaxation (by its optimality conditions) — on the mast a
factor ≈ 1.3 above the optimum volume where Hadamard's is ≈ 270.  The bound
is valid for *every* M, so M needs no exact solver: the weights come from a
Frank–Wolfe run at the root (:func:`relaxation_weights`), refined by a few
steps at each node on its projected candidates, with a small ridge c·I
(det M then counts only the complement: det(Y + cI)/c^{|F|}).  For all
children at once, with H = P M⁻¹ Pᵀ the compression of M to p_i⊥ has
det M · H_ii/‖p_i‖² and leverages H_jj − H_ij²/H_ii (Schur complement), so
child i's bound is vol(F)² · det M · H_ii · Π (the r − 1 largest
H_jj − H_ij²/H_ii, j > i) — the same one-product form; the smaller of the two
bounds is used.

The score bound.  With the same bound on both windows, a ≤ ln U^t and
b ≤ ln U^b over the subtree; moreover |D_t D_b| ≤ vol_t(F) vol_b(F) ·
Π_{j∈R} ‖Π^t_F w_j‖ ‖Π^b_F v_j‖ (Hadamard in each window, the *same* j), so
a + b ≤ ln U^j with U^j built from the r largest per-candidate products.
Then min(a, b) ≤ min(ln U^t, ln U^b, ½ ln U^j) and

    s ≥ −min(ln U^t, ln U^b, ½ ln U^j).

Both the plain and the metric bound serve, per window and jointly.  At
r = 2 both windows' leaf volumes are exact, so s itself is screened.

Floating point.  Projected norms are computed by repeated one-vector
projection (modified Gram–Schmidt); each carries an absolute error of a few
n_a·ε·‖w_j‖, and the cancellation in Q_ij one of a few ε‖p_j‖².  Every
factor of a bound is inflated by these amounts, so the computed bound stays
above the exact one; a subtree is pruned only when its bound falls below the
incumbent by a margin (relative 1e-9 plus 1e-13 of the largest possible
volume), which also covers the scorer's own determinant error — so every set
within rounding of the optimum is scored, ties included, and among equal
values the lexicographically smallest set is kept (the set the exhaustive
tally reports).

Warm start: QR with column pivoting (greedy maximum volume) on the top
window (for the score also the bottom and the stacked, normalised windows),
each followed by a steepest swap descent, plus any ``incumbent`` given.
Optionally the log-det relaxation's dual certificate (:mod:`cmsoc.placement.bound`)
joins the reported κ bound when the time limit stops the search.
The metric bound carries a relative margin of 1e-7 (its Cholesky and solves);
a badly conditioned M only weakens it, and the plain bound remains.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from math import comb
from typing import Callable, Iterable, Sequence

import numpy as np

from .scoring import Scorer, Scores
from .bound import kappa_lower_bound, relaxation_weights

__all__ = ["BnBOptions", "BnBProgress", "BnBResult", "branch_and_bound", "qr_greedy", "relaxation_weights",
           "swap_descent"]

_EPS = np.finfo(float).eps
_REL_MARGIN = 1e-9          # prune only below the incumbent by this (relative) ...
_ABS_MARGIN = 1e-13         # ... plus this fraction of the largest possible volume
_FLOOR = -np.finfo(float).max   # threshold without an incumbent: only zero volumes (exactly degenerate) pruned


@dataclass(frozen=True)
class BnBProgress:
    """Progress of a branch and bound run (passed to the ``progress`` callback)."""

    nodes: int
    pruned: int
    scored: int
    total: int
    best_value: float
    elapsed: float

    @property
    def fraction(self) -> float:
        """Share of the search space resolved (pruned or scored)."""
        return (self.pruned + self.scored) / self.total if self.total else 1.0


@dataclass(frozen=True, eq=False)
class BnBResult:
    """Outcome of :func:`branch_and_bound`.

    ``best_value`` is κ (objective ``kappa``) or the score |ln λ| + ln κ, as the
    scorer computes it; ``bound`` a lower bound on the objective over every set
    of the search space (= ``best_value`` when proven).  ``gap`` is
    κ_best/κ_bound − 1 for κ and score_best − score_bound for the score.
    ``pruned + scored == total`` once the search is complete.
    """

    objective: str
    best_set: tuple[int, ...] | None
    best_value: float
    bound: float
    status: str                       # "proven_optimal" or "time_limit"
    gap: float
    nodes: int
    pruned: int
    scored: int
    total: int
    elapsed: float
    best: Scores | None = None        # the scorer's row of the best set (λ, κ, degenerate)
    start_set: tuple[int, ...] | None = None   # the warm start's set and value
    start_value: float = float("inf")

    @property
    def proven(self) -> bool:
        return self.status == "proven_optimal"


@dataclass(frozen=True, kw_only=True)
class BnBOptions:
    """Tuning knobs of :func:`branch_and_bound` (see its parameters)."""

    time_limit: float | None = None
    progress_every: float = 0.5
    warm_start: bool = True
    relaxation: bool = False
    metric: bool = True
    require: Iterable[int] = ()
    exclude: Iterable[int] = ()


def branch_and_bound(P: np.ndarray, n_a: int, objective: str = "kappa", options: BnBOptions | None = None, *,
                     incumbent: Sequence[int] | Iterable[Sequence[int]] | None = None,
                     progress: Callable[[BnBProgress], None] | None = None,
                     scorer: Scorer | None = None) -> BnBResult:
    """Best set of ``n_a`` candidates for κ or the score, proven by branch and bound.

    Parameters
    ----------
    P : ndarray, (n_cand, n_m)
        Modal participation, one row per candidate (row c = B̂[:, c]), as
        :attr:`~cmsoc.placement.candidates.Candidates.participation` and
        :class:`~cmsoc.placement.scoring.Scorer` take it — the transpose of B̂.
    n_a : int
        Number of actuators, 1 ≤ n_a ≤ n_m.
    objective : {"kappa", "score"}
        Minimise κ = 1/|m_0|, or the score |ln λ| + ln κ.
    options : BnBOptions, optional
        The tuning knobs, its fields listed under Other Parameters (default
        ``BnBOptions()``).
    incumbent : sequence of int, or iterable of them, optional
        Known good set(s) (e.g. the swap local search's best); the best valid
        one seeds the incumbent.
    progress : callable, optional
        Called with a :class:`BnBProgress` about every ``options.progress_every``
        seconds and once at the end.
    scorer : Scorer, optional
        The scorer of (n_cand, n_m) rows and n_a (built when not given).

    Other Parameters
    ----------------
    time_limit : float, optional
        Seconds for the tree search (the warm start is not counted); when it
        runs out the result has status ``"time_limit"`` and a valid bound.
    progress_every : float
        Seconds between ``progress`` calls.
    require, exclude : iterable of int
        Candidates forced into, or kept out of, every set.
    warm_start : bool
        Run QR pivoting + swap descent for a first incumbent.
    relaxation : bool
        For ``kappa``, also solve the log-det relaxation (:mod:`.bound`) and use
        it in the reported bound if the time limit stops the search.
    metric : bool
        Use the relaxation-metric bound besides the plain projected-norm one
        (False: the Hadamard bound alone, for comparison).

    Returns
    -------
    BnBResult
    """
    if objective not in ("kappa", "score"):
        raise ValueError(f"objective must be 'kappa' or 'score', got {objective!r}")
    opts = BnBOptions() if options is None else options
    b = np.asarray(P, float)
    if scorer is None:
        scorer = Scorer(b, n_a)
    search = _Search(b, n_a, objective, scorer, opts, progress)
    search.use_metric = opts.metric
    return search.run(opts.time_limit, incumbent, opts.warm_start, opts.relaxation)


class _Search:
    def __init__(self, b, n_a, objective, scorer, options: BnBOptions, progress):
        require, exclude, progress_every = options.require, options.exclude, options.progress_every
        t0 = time.perf_counter()
        self.t0 = t0
        n_cand, n_m = b.shape
        if not 1 <= n_a <= n_m:
            raise ValueError(f"n_a must be in 1..n_m = {n_m}, got {n_a}")
        self.b, self.n_a, self.n_m, self.objective, self.scorer = b, n_a, n_m, objective, scorer
        self.n_c = n_m - n_a
        req = tuple(sorted({int(i) for i in require}))
        exc = {int(i) for i in exclude}
        for i in (*req, *exc):
            if not 0 <= i < n_cand:
                raise ValueError(f"candidate index {i} out of range 0..{n_cand - 1}")
        if set(req) & exc:
            raise ValueError(f"candidates both required and excluded: {sorted(set(req) & exc)}")
        if len(req) > n_a:
            raise ValueError(f"{len(req)} candidates required, n_a = {n_a}")
        self.require, self.exclude = req, exc
        self.progress, self.progress_every = progress, progress_every
        # one window for κ (and for the score when n_m = n_a), two for the score
        self.windows = [b[:, :n_a]]
        if objective == "score" and self.n_c > 0:
            self.windows.append(b[:, self.n_c:])
        self.nw = len(self.windows)
        self.norms = [np.linalg.norm(w, axis=1) for w in self.windows]
        # the largest possible volume of each window (Hadamard): the absolute pruning margin's scale
        self.scale = [float(np.prod(np.sort(nr)[::-1][:n_a])) for nr in self.norms]
        self.infl = 16 * n_a * _EPS                       # absolute error of a projected norm, per ‖w_j‖
        free = [i for i in range(n_cand) if i not in exc and i not in set(req)]
        self.r = n_a - len(req)
        self.total = comb(len(free), self.r)
        self.allowed = np.array([i for i in free if not scorer.idle[i]], dtype=np.int64)
        self.pruned = self.total - comb(len(self.allowed), self.r)      # sets with an idle candidate
        self.scored = 0
        self.nodes = 0
        n = n_cand + 1
        big = comb(n, min(n_a, n // 2)) >= 2 ** 62
        self.binom = np.array([[comb(i, k) for k in range(n_a + 1)] for i in range(n)],
                              dtype=object if big else np.int64)
        self.best_f = np.inf          # internal objective: ln κ or the score
        self.best_set: tuple[int, ...] | None = None
        self.best_row: Scores | None = None
        self.need = _FLOOR            # a subtree must reach this (−f_best − margin) in "val" units
        self.last_report = t0
        self.use_metric = True
        self.node_iters = 3           # Frank–Wolfe steps refining a node's metric from the root's weights
        self.zw = None

    # ---- objective of scored sets -------------------------------------------------------------
    def _f(self, s: Scores) -> np.ndarray:
        if self.objective == "score":
            return s.score
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.log(s.kappa)
        return np.where(s.degenerate | ~np.isfinite(f), np.inf, f)

    def _offer(self, sets: np.ndarray) -> None:
        """Score ``sets`` (sorted rows) and update the incumbent."""
        if not len(sets):
            return
        s = self.scorer(sets)
        f = self._f(s)
        j = int(np.argmin(f))
        fj = f[j]
        if not np.isfinite(fj) or fj > self.best_f:
            return
        ties = np.flatnonzero(f == fj)
        if len(ties) > 1:
            order = np.lexsort(tuple(s.sets[ties][:, ::-1].T))
            j = int(ties[order[0]])
        cand = tuple(int(v) for v in s.sets[j])
        if fj < self.best_f or self.best_set is None or cand < self.best_set:
            self.best_f, self.best_set = float(fj), cand
            self.best_row = Scores(s.sets[j:j + 1], s.lam[j:j + 1], s.kappa[j:j + 1], s.degenerate[j:j + 1])
            self._update_need()

    def _update_need(self) -> None:
        """The pruning threshold from the incumbent, with the rounding margin."""
        s = self.best_row
        top = 1.0 / float(s.kappa[0])
        if self.objective == "kappa" or self.nw == 1:
            v = top * (1 - _REL_MARGIN) - _ABS_MARGIN * self.scale[0]
            self.need = np.log(v) if v > 0 else _FLOOR
            return
        bot = top / float(s.lam[0])
        d = 3 * _REL_MARGIN + 3 * _ABS_MARGIN * (self.scale[0] / top + self.scale[1] / bot)
        self.need = -self.best_f - d

    # ---- warm start ---------------------------------------------------------------------------
    def warm_start(self) -> None:
        req, allowed, r = list(self.require), self.allowed, self.r
        if r == 0 or len(allowed) < r:
            return
        starts = []
        mats = [w[allowed] for w in self.windows]
        if req:
            mats = [_project_out(m, w[req]) for m, w in zip(mats, self.windows)]
        if self.nw == 2:
            stacked = np.hstack([m / (np.linalg.norm(m, axis=1).max() or 1.0) for m in mats])
            mats = mats + [stacked]
        for m in mats:
            starts.append(np.sort(np.concatenate([req, allowed[qr_greedy(m, r)]]).astype(np.int64)))
        for s0 in starts:
            self._offer(s0[None])
            s1 = swap_descent(self.scorer, s0, self._f, fixed=req, allowed=allowed)
            self._offer(s1[None])

    def offer_incumbents(self, incumbent) -> None:
        if incumbent is None:
            return
        arr = [np.asarray(x, dtype=np.int64).ravel() for x in
               ([incumbent] if np.ndim(np.asarray(incumbent, dtype=object)) == 1 and
                all(np.isscalar(v) for v in incumbent) else incumbent)]
        ok = set(self.allowed.tolist()) | set(self.require)
        for x in arr:
            if len(x) == self.n_a and len(set(x.tolist())) == self.n_a and set(self.require) <= set(x.tolist()) \
                    and set(x.tolist()) <= ok:
                self._offer(np.sort(x)[None])

    # ---- the tree -----------------------------------------------------------------------------
    def root(self):
        """The root node: required members fixed (projected out), every other allowed candidate free."""
        req = list(self.require)
        Ps = [w[self.allowed] for w in self.windows]
        wn = [nr[self.allowed] for nr in self.norms]
        lv, Ps = self._fix_required(req, Ps)
        return tuple(req), lv, self.allowed.copy(), Ps, wn

    def _fix_required(self, req, Ps):
        lv = np.zeros(self.nw)
        Fs = [w[req].copy() for w in self.windows]
        for w in range(self.nw):
            F, Pm = Fs[w], Ps[w]
            for k in range(len(req)):
                f = F[k]
                nf = np.sqrt(f @ f)
                with np.errstate(divide="ignore"):
                    lv[w] += np.log(nf + self.infl * self.norms[w][req[k]])
                if nf > 0:
                    u = f / nf
                    F[k + 1:] -= np.outer(F[k + 1:] @ u, u)
                    Pm = Pm - np.outer(Pm @ u, u)
            Ps[w] = Pm
        return lv, Ps

    def run(self, time_limit, incumbent, warm, relaxation) -> BnBResult:
        if warm:
            self.warm_start()
        self.offer_incumbents(incumbent)
        start_set, start_f = self.best_set, self.best_f
        t_tree = time.perf_counter()
        deadline = None if time_limit is None else t_tree + time_limit
        relax = None
        if relaxation and self.objective == "kappa":
            kb = kappa_lower_bound(self.b, self.n_a)
            relax = np.log(kb.kappa_bound) if kb.kappa_bound else None
        open_bound = self._tree(deadline)          # −∞ … : max "val" over unresolved subtrees
        lb_f = min(self.best_f, -open_bound)
        if relax is not None and open_bound > -np.inf:
            lb_f = max(lb_f, min(self.best_f, relax))
        status = "proven_optimal" if open_bound == -np.inf else "time_limit"
        elapsed = time.perf_counter() - self.t0
        if self.progress:
            self.progress(BnBProgress(self.nodes, int(self.pruned), int(self.scored), self.total,
                                      self._value(self.best_f), elapsed))
        best_v, bound_v = self._value(self.best_f), self._value(lb_f)
        if self.objective == "kappa":
            gap = best_v / bound_v - 1.0 if np.isfinite(best_v) and bound_v > 0 else (0.0 if status ==
                                                                                     "proven_optimal" else np.inf)
        else:
            gap = best_v - bound_v if np.isfinite(best_v) else (0.0 if status == "proven_optimal" else np.inf)
        if status == "proven_optimal":
            bound_v, gap = best_v, 0.0
        return BnBResult(self.objective, self.best_set, best_v, bound_v, status, float(gap), self.nodes,
                         int(self.pruned), int(self.scored), self.total, elapsed, self.best_row,
                         start_set, self._value(start_f))

    def _value(self, f: float) -> float:
        if self.objective == "kappa":
            if self.best_row is not None and f == self.best_f:
                return float(self.best_row.kappa[0])          # bit-identical to the scorer
            return float(np.exp(f)) if np.isfinite(f) else (np.inf if f > 0 else 0.0)
        return float(f)

    def _tree(self, deadline) -> float:
        F, lv, idx, Ps, wn = self.root()
        r = self.r
        self.zw = None
        if self.use_metric and r >= 3 and len(idx) > r:
            self.zw = []
            for w in range(self.nw):
                z = np.zeros(len(self.b))
                z[idx] = relaxation_weights(Ps[w], r, 200)
                self.zw.append(z)
        if r == 0:
            if self.best_set is None:
                self._offer(np.array([sorted(F)], dtype=np.int64))
            self.scored = 1
            self.pruned = 0
            return -np.inf
        if len(idx) < r:
            return -np.inf
        if r == 1:
            with np.errstate(divide="ignore", invalid="ignore"):
                vals = [lv[w] + np.log(np.linalg.norm(Ps[w], axis=1) + self.infl * wn[w]) for w in range(self.nw)]
                v = vals[0] if self.nw == 1 else vals[0] - np.abs(vals[0] - vals[1])
            self._leaves(F, idx[np.flatnonzero(v >= self.need)], len(idx))
            return -np.inf
        stack = []
        frame = self._frame(F, lv, idx, Ps, wn, r, self._root_bound(lv, Ps, wn, idx, r))
        if frame is not None:
            stack.append(frame)
        while stack:
            fr = stack[-1]
            if fr[6] >= len(fr[5]):
                stack.pop()
                continue
            i = fr[5][fr[6]]
            fr[6] += 1
            vals, leaves = fr[3], fr[4]
            if not vals[i] >= self.need:
                self.pruned += leaves[i]
                continue
            if deadline is not None and time.perf_counter() > deadline:
                fr[6] -= 1
                return self._open_bound(stack)
            child = self._child(fr, i)
            c = self._frame(*child, vals[i])
            if c is not None:
                stack.append(c)
            if self.progress and time.perf_counter() - self.last_report > self.progress_every:
                self.last_report = time.perf_counter()
                self.progress(BnBProgress(self.nodes, int(self.pruned), int(self.scored), self.total,
                                          self._value(self.best_f), self.last_report - self.t0))
        return -np.inf

    def _open_bound(self, stack) -> float:
        best = -np.inf
        for fr in stack:
            rest = fr[5][fr[6]:]
            if len(rest):
                best = max(best, float(np.max(fr[3][rest])))
        return best

    def _child(self, fr, i):
        F, lv, (idx, Ps, wn, n2s), r = fr[0], fr[1], fr[2], fr[7]
        lv2 = lv.copy()
        Ps2 = []
        for w in range(self.nw):
            p = Ps[w][i]
            nrm = np.sqrt(n2s[w][i])
            lv2[w] += np.log(nrm + self.infl * wn[w][i])
            rest = Ps[w][i + 1:]
            if nrm > 0:
                u = p / nrm
                rest = rest - np.outer(rest @ u, u)
            Ps2.append(rest)           # p_i = 0 (to rounding): not projecting keeps the bound valid
        return F + (int(idx[i]),), lv2, idx[i + 1:], Ps2, [x[i + 1:] for x in wn], r - 1

    def _frame(self, F, lv, idx, Ps, wn, r, cap=np.inf):
        """Expand a node with r ≥ 2 members to choose: score its leaves (r = 2) or return a
        frame of its children and their bounds (r ≥ 3).

        Children are screened first by the cheap bound (each child's candidates projected
        off F only — with the candidates sorted by that norm, the r − 1 largest after i are
        the next r − 1), then the survivors by the bound with their candidates projected
        off the child's new member too (one (s × m) product per window)."""
        self.nodes += 1
        m, k, nw = len(idx), r - 1, self.nw
        n2s = [np.einsum("ij,ij->i", p, p) for p in Ps]
        nrms = [np.sqrt(x) for x in n2s]
        infl = [self.infl * x for x in wn]                  # absolute error allowance of each norm
        s_up = [nrms[w] + infl[w] for w in range(nw)]       # inflated projected norms
        key = s_up[0] if nw == 1 else s_up[0] * s_up[1]
        order = np.argsort(-key, kind="stable")
        idx, key = idx[order], key[order]
        Ps = [p[order] for p in Ps]
        wn = [x[order] for x in wn]
        n2s, nrms, infl, s_up = ([x[order] for x in y] for y in (n2s, nrms, infl, s_up))
        with np.errstate(divide="ignore", invalid="ignore"):
            heads = [lv[w] + np.log(s_up[w]) for w in range(nw)]
            lk = np.log(key)
            cs = np.concatenate([[0.0], np.cumsum(lk)])
            nxt = np.full(m, -np.inf)
            nxt[: m - k] = cs[k + 1: m + 1] - cs[1: m - k + 1]       # Σ of log key_j, j = i+1 .. i+k
            nxt = np.nan_to_num(nxt, nan=-np.inf)
            cheap = heads[0] + nxt if nw == 1 else 0.5 * (heads[0] + heads[1] + nxt)
        live = np.flatnonzero(cheap >= self.need)
        # squared norms of the candidates projected off child i's member, inflated (rows: survivors)
        Qs = []
        cols = np.arange(m)[None, :]
        later = cols > live[:, None]
        for w in range(nw):
            Pm, n2 = Ps[w], n2s[w]
            G = Pm[live] @ Pm.T
            with np.errstate(divide="ignore", invalid="ignore"):
                Q = n2[None, :] - G * G / n2[live][:, None]
            Q[n2[live] <= 0] = n2                         # p_i = 0 to rounding: no projection (still a bound)
            Q = np.maximum(Q, 0.0) + (8 * _EPS * n2 + 2 * infl[w] * nrms[w] + infl[w] ** 2)[None, :]
            Qs.append(np.where(later, Q, 0.0))
        if r == 2:
            self._pair_leaves(F, idx, live, heads, Qs, m)
            return None
        vals = np.full(m, -np.inf)
        with np.errstate(divide="ignore"):
            fine = [heads[w][live] + 0.5 * np.log(_topk(Qs[w], k)).sum(axis=1) for w in range(nw)]
            if nw == 1:
                v = fine[0]
            else:
                joint = 0.5 * (heads[0][live] + heads[1][live] + 0.5 * np.log(_topk(Qs[0] * Qs[1], k)).sum(axis=1))
                v = np.minimum(np.minimum(fine[0], fine[1]), joint)
        vals[live] = np.minimum(np.minimum(v, cheap[live]), cap)      # a child's leaves are the node's too
        if self.zw is not None:
            alive = live[vals[live] >= self.need]
            if len(alive):
                vals[alive] = np.minimum(vals[alive], self._metric_vals(lv, Ps, idx, alive, k, len(F)))
        leaves = self.binom[m - 1 - np.arange(m), k]
        keep = vals >= self.need
        self.pruned += leaves[~keep].sum()
        live = np.flatnonzero(keep)
        if not len(live):
            return None
        return [F, lv, (idx, Ps, wn, n2s), vals, leaves, live, 0, r]

    def _root_bound(self, lv, Ps, wn, idx, r) -> float:
        """The root's own bound (val): plain Hadamard and, with the weights, the metric one."""
        with np.errstate(divide="ignore"):
            logs = [np.log(np.linalg.norm(p, axis=1) + self.infl * x) for p, x in zip(Ps, wn)]
            had = [lv[w] + np.sort(logs[w])[::-1][:r].sum() for w in range(self.nw)]
            v = min(had)
            if self.nw == 2:
                v = min(v, 0.5 * (lv.sum() + np.sort(logs[0] + logs[1])[::-1][:r].sum()))
        if self.zw is None:
            return float(v)
        mets = []
        for w in range(self.nw):
            Pm = Ps[w]
            Y = (Pm.T * self.zw[w][idx]) @ Pm
            c = 1e-3 * float(np.trace(Y)) / r
            try:
                Lc = np.linalg.cholesky(Y + c * np.eye(len(Y)))
            except np.linalg.LinAlgError:
                return float(v)
            logdet = 2 * np.log(np.diag(Lc)).sum() - len(self.require) * np.log(c)
            T = np.linalg.solve(Lc, Pm.T)
            with np.errstate(divide="ignore"):
                mets.append(0.5 * np.log(np.einsum("ij,ij->j", T, T)))
            mets[-1] = (lv[w] + 0.5 * logdet, mets[-1])
        m_v = [hd + np.sort(l)[::-1][:r].sum() for hd, l in mets]
        mv = m_v[0] if self.nw == 1 else min(min(m_v), 0.5 * (mets[0][0] + mets[1][0] +
                                                               np.sort(mets[0][1] + mets[1][1])[::-1][:r].sum()))
        return float(min(v, mv + 1e-7 * (1 + abs(mv)) if np.isfinite(mv) else mv))   # −∞: no volume below

    def _metric_vals(self, lv, Ps, idx, rows, k, n_fixed):
        """Children bounds in the metric of M = Y + cI, Y = Σ_j z_j p_j p_jᵀ (the relaxation's
        weights): vol² ≤ vol(F)² det_c(M) H_ii Π top (H_jj − H_ij²/H_ii), H = P M⁻¹ Pᵀ."""
        from scipy.linalg import solve_triangular

        fine = []
        m = len(idx)
        later = np.arange(m)[None, :] > rows[:, None]
        for w in range(self.nw):
            Pm = Ps[w]
            z = self.zw[w][idx]
            if self.node_iters:
                z = relaxation_weights(Pm, k + 1, self.node_iters, z)
            Y = (Pm.T * z) @ Pm
            tr = float(np.trace(Y))
            if not tr > 0:
                return np.full(len(rows), np.inf)
            c = 1e-3 * tr / (k + 1)
            try:
                Lc = np.linalg.cholesky(Y + c * np.eye(len(Y)))
            except np.linalg.LinAlgError:
                return np.full(len(rows), np.inf)
            logdet = 2 * np.log(np.diag(Lc)).sum() - n_fixed * np.log(c)
            Pt = solve_triangular(Lc, Pm.T, lower=True).T
            h = np.einsum("ij,ij->i", Pt, Pt)
            H = Pt[rows] @ Pt.T
            with np.errstate(divide="ignore", invalid="ignore"):
                Q = h[None, :] - H * H / h[rows][:, None]
                Q = np.where(later, np.maximum(Q, 0.0) + 8 * _EPS * h[None, :], 0.0)
                head = lv[w] + 0.5 * logdet + 0.5 * np.log(h[rows])
                fine.append((head, Q))
        with np.errstate(divide="ignore"):
            vals = [hd + 0.5 * np.log(_topk(Q, k)).sum(axis=1) for hd, Q in fine]
            if self.nw == 1:
                v = vals[0]
            else:
                joint = 0.5 * (fine[0][0] + fine[1][0] + 0.5 * np.log(_topk(fine[0][1] * fine[1][1], k)).sum(axis=1))
                v = np.minimum(np.minimum(vals[0], vals[1]), joint)
        return np.nan_to_num(v, nan=np.inf) + 1e-7 * (1 + np.abs(v))

    def _pair_leaves(self, F, idx, live, heads, Qs, m):
        """r = 2: the exact (inflated) objective of every leaf {a_i, a_j}, i < j, of the rows
        that passed the screen; the leaves that may beat the incumbent go to the scorer."""
        need = self.need
        with np.errstate(over="ignore", under="ignore"):
            if self.nw == 1:          # a = head_i + ½ ln Q_ij ≥ need
                sel = Qs[0] >= np.exp(2 * (need - heads[0][live]))[:, None]
            else:                     # −s = min(b, 2a − b) ≥ need
                ht, hb = heads[0][live][:, None], heads[1][live][:, None]
                Qt, Qb = Qs
                sel = (Qb >= np.exp(2 * (need - hb))) & (Qt * Qt >= Qb * np.exp(2 * (need - 2 * ht + hb)))
        sel &= (Qs[0] > 0) & (Qs[-1] > 0)
        ii, jj = np.nonzero(sel)
        sets = np.empty((len(ii), self.n_a), dtype=np.int64)
        if len(F):
            sets[:, :len(F)] = F
        sets[:, -2], sets[:, -1] = idx[live[ii]], idx[jj]
        self.scored += len(ii)
        self.pruned += m * (m - 1) // 2 - len(ii)
        self._offer(np.sort(sets, axis=1))

    def _leaves(self, F, chosen, m):
        sets = np.empty((len(chosen), self.n_a), dtype=np.int64)
        if len(F):
            sets[:, :len(F)] = F
        sets[:, -1] = chosen
        self.scored += len(chosen)
        self.pruned += m - len(chosen)
        self._offer(np.sort(sets, axis=1))


def _topk(Q: np.ndarray, k: int) -> np.ndarray:
    """The k largest entries of each row, (rows, k)."""
    m = Q.shape[1]
    if k == 1:
        return Q.max(axis=1, keepdims=True)
    return np.partition(Q, m - k, axis=1)[:, m - k:]


def _project_out(X: np.ndarray, F: np.ndarray) -> np.ndarray:
    """Rows of X projected onto the orthogonal complement of the rows of F."""
    if not len(F):
        return X
    q, rr = np.linalg.qr(F.T)
    keep = np.abs(np.diag(rr)) > 1e-12 * (np.abs(rr).max() or 1.0)
    q = q[:, keep]
    return X - (X @ q) @ q.T


def qr_greedy(W: np.ndarray, r: int) -> np.ndarray:
    """Greedy maximum volume: the first ``r`` pivots of QR with column pivoting.

    Parameters
    ----------
    W : ndarray, (n_cand, d)
        One row per candidate.
    r : int
        Number of rows to choose.

    Returns
    -------
    ndarray of int
        Row indices, in pivot order.
    """
    from scipy.linalg import qr

    _, _, piv = qr(np.asarray(W, float).T, mode="economic", pivoting=True)
    if len(piv) >= r:
        return piv[:r]
    rest = np.setdiff1d(np.arange(len(W)), piv)          # d < r: pad with the largest remaining rows
    nrm = np.linalg.norm(W[rest], axis=1)
    return np.concatenate([piv, rest[np.argsort(-nrm)][: r - len(piv)]])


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
