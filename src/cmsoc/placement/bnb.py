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

So upper bounds on the window volumes |D_t|, |D_b| over a subtree bound the
objective from below; a subtree whose bound cannot reach the incumbent is
pruned, and the search is complete (status ``proven_optimal``) when every
subtree is pruned or scored.  The pieces, each with its derivation:

* :mod:`cmsoc.engine.volume` — the nodes (F, A), how a node branches so that every leaf
  lies in exactly one child (``pruned + scored`` = the size of the search
  space), the depth-first search and the open bound at the time limit; and
  cluster branching (``branching="cluster"``): nodes that fix how many members
  fall in each interval of neighbouring candidates, bounded by the metric bound
  that keeps those counts, searched best first — on smooth candidates (a strip
  of 400 positions, n_a = n_m = 8) it proves in seconds what member branching
  leaves at a 50 % gap;
* :mod:`cmsoc.engine.volume_bounds` — the projected-norm (Hadamard) bound, the metric bound
  of the log-det relaxation, the score bound of both windows, and their
  floating-point inflation;
* :mod:`.incumbent` — the best set so far (ties: the lexicographically
  smallest among equal reported values, as the exhaustive tally), the pruning
  threshold with its rounding margins, and the warm start (QR pivoting + swap
  descent, plus any ``incumbent`` given).

* :mod:`.robust` — the worst case over several models (the nominal and
  scenarios): a set's κ (score) is its largest over the models, and a node's
  bound the least of the models' bounds.

Subproblems for parallel workers (:func:`root_children`): the root's children
as require/exclude pairs, every set in exactly one of them.

The values reported are :class:`~cmsoc.placement.scoring.Scorer`'s, bit for bit
as on the exhaustive route; since the margins let every set within rounding of
the optimum be scored, the value found equals the exhaustive optimum.
Optionally the log-det relaxation's dual certificate (:mod:`cmsoc.engine.relaxation`)
joins the reported κ bound when the time limit stops the search.
"""

from __future__ import annotations

import time
from dataclasses import dataclass
from math import comb
from typing import Callable, Iterable, Sequence

import numpy as np

from ..engine.tree import Tree
from ..engine.volume import ClusterBranching, MemberBranching, Space
from ..engine.relaxation import kappa_lower_bound
from .incumbent import Incumbent
from .objective import objective as as_objective
from .robust import RobustScorer, as_models
from .scoring import Scorer, Scores

SMOOTH_COS = 0.95      # branching "auto": cluster branching when consecutive candidates are this collinear ...
AUTO_PROBE = 1.0       # ... and the member tree has not finished in this many seconds

__all__ = ["BnBOptions", "BnBProgress", "BnBResult", "branch_and_bound", "root_children", "smooth_candidates"]


@dataclass(frozen=True)
class BnBProgress:
    """Progress of a branch and bound run (passed to the ``progress`` callback)."""

    nodes: int
    pruned: int
    scored: int
    total: int
    best_value: float
    elapsed: float
    bound: float = float("nan")       # the lower bound on the objective so far (nan: not known)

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
    ``pruned + scored == total`` once the search is complete.  ``n_new``: the leaves scored that
    ``options.known`` did not hold (= ``scored`` without it) — with ``known`` the sets another route
    scored before, those plus ``n_new`` count every set once.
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
    n_new: int = 0
    near: Scores | None = None        # the near-optimal catalogue (options.near_optimal): best first
    near_complete: bool = False       # every set within the band is listed (proven, not capped)
    branching: str = "member"         # the tree searched: "member" or "cluster" (options.branching)

    @property
    def gap_nats(self) -> float:
        """The gap in nats of the objective's logarithm: ln(κ_best/κ_bound) = ½ × the log-det gap
        (ln κ = −½ log det B̂_topᵀB̂_top), or score_best − score_bound (the score is a sum of logs)."""
        if self.proven:
            return 0.0
        return as_objective(self.objective).gap_nats(self.gap)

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
    known: Callable[[np.ndarray], np.ndarray] | None = None
    near_optimal: float | None = None
    near_optimal_max: int = 10_000
    on_tick: Callable[[Incumbent], None] | None = None
    branching: str = "auto"
    cluster_leaves: int = 2048


def branch_and_bound(P: np.ndarray, n_a: int, objective: str = "kappa", options: BnBOptions | None = None, *,
                     incumbent: Sequence[int] | Iterable[Sequence[int]] | None = None,
                     progress: Callable[[BnBProgress], None] | None = None,
                     scorer: Scorer | None = None,
                     search: Callable[[Tree, float | None], float] | None = None) -> BnBResult:
    """Best set of ``n_a`` candidates for κ or the score, proven by branch and bound.

    Parameters
    ----------
    P : ndarray, (n_cand, n_m), or a list of them
        Modal participation, one row per candidate (row c = B̂[:, c]), as
        :attr:`~cmsoc.placement.candidates.Candidates.participation` and
        :class:`~cmsoc.placement.scoring.Scorer` take it — the transpose of B̂.  A list
        (the nominal model first, then scenarios: the same candidates and the nominal's modes)
        asks for the best set in the worst case (:mod:`.robust`): a set's κ (score) is its
        largest over the models, a set degenerate in any model is degenerate.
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
    scorer : Scorer or RobustScorer, optional
        The scorer of (n_cand, n_m) rows and n_a (built when not given; for several models a
        :class:`~.robust.RobustScorer` of the same objective).  A RobustScorer given with one
        array ``P`` (its nominal) brings its models: the search is then the worst case's.
    search : callable, optional
        ``search(tree, deadline)`` → the open bound, in place of ``tree.search(deadline)`` for the
        tree that decides the result (e.g. :meth:`cmsoc.engine.scale_out.ScaleOut.run`: its open
        children as Dask tasks, :mod:`.bnb_dask`); ``auto``'s member probe stays in-process.

    Other Parameters
    ----------------
    time_limit : float, optional
        Seconds for the tree search (the warm start is not counted); when it
        runs out the result has status ``"time_limit"`` and a valid bound.
    progress_every : float
        Seconds between ``progress`` calls.
    require, exclude : iterable of int
        Candidates forced into, or kept out of, every set.
    known : callable, optional
        ``known(sets)``: a boolean mask of the sets (sorted rows) already scored elsewhere; they are
        not counted in the result's ``n_new``.
    near_optimal, near_optimal_max : float, int
        List every set within ``near_optimal`` of the optimum (κ ≤ (1 + ε)κ*, score ≤ s* + ε;
        :mod:`.near`), at most ``near_optimal_max`` of them: the result's ``near`` and
        ``near_complete``.
    on_tick : callable, optional
        Called with the :class:`~.incumbent.Incumbent` about every ``progress_every`` seconds
        of the tree search (a distributed worker offers and reads the shared best set there).
    warm_start : bool
        Run QR pivoting + swap descent for a first incumbent.
    relaxation : bool
        For ``kappa``, also solve the log-det relaxation (:mod:`.bound`) and use
        it in the reported bound if the time limit stops the search.
    metric : bool
        Use the relaxation-metric bound besides the plain projected-norm one
        (False: the Hadamard bound alone, for comparison; ``member`` branching only).
    branching : {"auto", "member", "cluster"}
        ``member``: depth first on one candidate at a time (:class:`~cmsoc.engine.volume.MemberBranching`);
        ``cluster``: best first on how many members fall in each interval of neighbouring
        candidates (by index; :class:`~cmsoc.engine.volume.ClusterBranching`) — far stronger where
        neighbours are nearly collinear (smooth fields: strips, plates, fine beams);
        ``auto``: member branching; but when consecutive candidates are nearly collinear
        (:func:`smooth_candidates`) and at least 3 members are free, cluster branching if the
        member tree has not finished within ``AUTO_PROBE`` seconds (it restarts with the
        incumbent found; with two free members the member tree screens every pair exactly,
        and it wins on easy problems).  The result's ``branching`` says which tree finished.
    cluster_leaves : int
        ``cluster`` branching: a node holding at most this many sets is scored whole.

    Returns
    -------
    BnBResult
    """
    obj = as_objective(objective)          # ValueError unless kappa or score
    opts = BnBOptions() if options is None else options
    if opts.branching not in ("auto", "member", "cluster"):
        raise ValueError(f"branching must be 'auto', 'member' or 'cluster', got {opts.branching!r}")
    if not opts.cluster_leaves >= 1:
        raise ValueError(f"cluster_leaves must be at least 1, got {opts.cluster_leaves!r}")
    models, scorer = _models(P, n_a, objective, scorer)
    b = models[0]
    t0 = time.perf_counter()
    space = Space.of(models, n_a, obj.windows(b.shape[1], n_a), scorer.idle, opts.require, opts.exclude)
    best = Incumbent(scorer, objective, space.scale, opts.known, within=opts.near_optimal,
                     within_max=opts.near_optimal_max)
    if opts.warm_start:
        best.warm_start(space.windows[:space.g], space.require, space.allowed, space.r)   # the nominal's windows
    best.offer_known(incumbent, space.require, space.allowed)
    start_set, start_f = best.best_set, best.best_f
    switch = opts.branching == "auto" and space.r >= 3 and smooth_candidates(b[space.allowed, :n_a])

    def tree_of(cluster: bool) -> Tree:
        if cluster:
            cb = ClusterBranching(space, leaf_limit=opts.cluster_leaves)
            tree = Tree(cb, best, best_first=True, max_open=cb.max_open, max_bytes=cb.max_bytes)
        else:
            tree = Tree(MemberBranching(space, opts.metric), best)
        if progress or opts.on_tick:
            tree.tick = _Reporter(tree, progress, opts.progress_every, t0, opts.on_tick)
        return tree

    tree = tree_of(opts.branching == "cluster")
    t_tree = time.perf_counter()
    deadline = None if opts.time_limit is None else t_tree + opts.time_limit
    relax = None
    if opts.relaxation and obj.has_relaxation_bound:
        kb = kappa_lower_bound(b, n_a)
        relax = np.log(kb.kappa_bound) if kb.kappa_bound else None
    run = search or (lambda t, d: t.search(d))
    if switch:      # the member tree for a moment (easy problems end there), then cluster branching
        probe = t_tree + AUTO_PROBE
        open_bound = tree.search(probe if deadline is None else min(probe, deadline))
        if open_bound > -np.inf and (deadline is None or time.perf_counter() < deadline):
            best.n_new = 0          # the cluster tree scores its own leaves, each once
            tree = tree_of(True)
            open_bound = run(tree, deadline)
    else:
        open_bound = run(tree, deadline)            # −∞ … : max "val" over unresolved subtrees
    elapsed = time.perf_counter() - t0
    if progress:
        progress(_progress(tree, elapsed))
    return _result(tree, open_bound, relax, elapsed, start_set, start_f)


def smooth_candidates(W: np.ndarray) -> bool:
    """Whether neighbouring candidates (consecutive rows of W, the leading window) are nearly
    collinear: the median |cos| of their angles at least ``SMOOTH_COS`` — the case where cluster
    branching wins (the cos-participation strip: 0.999; the mast's members: 0.77 at n_a = 4)."""
    if len(W) < 3 or W.shape[1] < 2:
        return False
    nrm = np.linalg.norm(W, axis=1)
    ok = (nrm[1:] > 0) & (nrm[:-1] > 0)
    if not ok.any():
        return False
    c = np.abs(np.einsum("ij,ij->i", W[1:], W[:-1]))[ok] / (nrm[1:] * nrm[:-1])[ok]
    return bool(np.median(c) >= SMOOTH_COS)


def _models(P, n_a: int, objective: str, scorer):
    """The models of ``P`` (one, or the nominal and the scenarios) — or of ``scorer`` when it is a
    :class:`RobustScorer` — and the scorer (built if None).  The bounds are the worst case's only
    if the scorer rates that worst case: a robust scorer of the same objective (ValueError)."""
    models = as_models(P)
    if isinstance(scorer, RobustScorer):
        if scorer.objective != objective:
            raise ValueError(f"the robust scorer rates the worst {scorer.objective!r}, the objective is {objective!r}")
        if len(models) == 1:
            models = [s.b for s in scorer.scorers]
    elif scorer is not None and len(models) > 1:
        raise ValueError("several models need a RobustScorer (or none, to build one)")
    if scorer is None:
        scorer = Scorer(models[0], n_a) if len(models) == 1 else RobustScorer(models, n_a, objective)
    return models, scorer


def root_children(P, n_a: int, objective: str = "kappa", *, require: Iterable[int] = (),
                  exclude: Iterable[int] = (), scorer: Scorer | None = None,
                  depth: int = 1) -> list[tuple[tuple[int, ...], tuple[int, ...], float, int]]:
    """The subtrees below the root of :func:`branch_and_bound`, as subproblems for parallel workers.

    The root's candidates in branching order a_1, a_2, … (allowed ones by projected norm, then
    the idle ones, whose subtrees hold only degenerate sets) give child i = the sets holding a_i
    and none of a_1 … a_{i−1}: require ``require`` ∪ {a_i}, exclude ``exclude`` ∪ {a_1 … a_{i−1}}.
    Every set of the space lies in exactly one child, so the leaf counts sum to the space's size
    and the best of the children's optima is the whole problem's.  ``depth = 2`` splits each
    child (with r ≥ 2 members to choose) once more the same way: more, smaller subtrees.

    Parameters
    ----------
    P, n_a, objective, scorer
        As :func:`branch_and_bound` (P may be a list of models: the worst case).
    require, exclude : iterable of int
        The problem's required and excluded candidates.
    depth : int
        1 or 2.

    Returns
    -------
    list of (require, exclude, bound, leaves)
        Per subtree, in branching order (subtrees without a set left out): its required and
        excluded candidates (sorted tuples), a lower bound on its objective over its sets in
        reported units (κ, or the score; ∞ when it holds no usable set) and its number of sets.
    """
    as_objective(objective)                # ValueError unless kappa or score
    if depth not in (1, 2):
        raise ValueError(f"depth must be 1 or 2, got {depth!r}")
    models, scorer = _models(P, n_a, objective, scorer)
    space = Space.of(models, n_a, as_objective(objective).windows(models[0].shape[1], n_a), scorer.idle, require,
                     exclude)
    branching, inc = MemberBranching(space), Incumbent(scorer, objective, space.scale)
    root, cap = branching.start()
    exc = tuple(sorted({int(i) for i in exclude}))
    if root.r == 0:
        return [(space.require, exc, inc.value(-cap if np.isfinite(cap) else -np.inf), 1)]
    idle = [i for i in space.free if i not in set(space.allowed.tolist())]
    out: list = []
    _split(branching, inc, root, cap, exc, idle, depth, out)
    return out


def _split(tree: MemberBranching, inc: Incumbent, node, cap: float, exc: tuple, idle: list, depth: int,
           out: list) -> None:
    """Append the children of ``node`` (excluded ``exc``, idle free candidates ``idle``) to ``out``."""
    node, n2s, vals = tree.children(node, cap)
    order = [int(i) for i in node.idx] + idle
    vals = list(vals) + [-np.inf] * len(idle)
    n, k = len(order), node.r - 1
    for i, a in enumerate(order):
        leaves = comb(n - 1 - i, k)
        if not leaves:
            continue
        ex = tuple(sorted(exc + tuple(order[:i])))
        if depth > 1 and k >= 2 and i < len(order) - len(idle):
            _split(tree, inc, tree.child(node, n2s, i), vals[i], ex, idle, depth - 1, out)
            continue
        req = tuple(sorted(node.fixed + (a,)))
        out.append((req, ex, inc.value(-vals[i]), leaves))


class _Reporter:
    """``tick`` of the tree: a :class:`BnBProgress` to ``progress`` about every ``every`` seconds."""

    def __init__(self, tree: Tree, progress: Callable[[BnBProgress], None] | None, every: float, t0: float,
                 on_tick: Callable[[Incumbent], None] | None = None):
        self.tree, self.progress, self.every, self.t0, self.on_tick = tree, progress, every, t0, on_tick
        self.last = t0

    def __call__(self) -> None:
        now = time.perf_counter()
        if now - self.last > self.every:
            self.last = now
            if self.on_tick:
                self.on_tick(self.tree.incumbent)
            if self.progress:
                self.progress(_progress(self.tree, now - self.t0))


def _progress(tree: Tree, elapsed: float) -> BnBProgress:
    inc = tree.incumbent
    ob = tree.open_bound()
    bound = inc.value(min(inc.best_f, -ob)) if ob < np.inf else float("nan")
    return BnBProgress(tree.nodes, int(tree.pruned), int(tree.scored), tree.branching.space.total,
                       inc.value(inc.best_f), elapsed, bound)


def _result(tree: Tree, open_bound: float, relax, elapsed: float, start_set, start_f: float) -> BnBResult:
    """The result of a search whose open bound (val) is ``open_bound`` (−∞: complete); ``relax``:
    ln of the relaxation's κ bound, or None; the warm start's set and internal objective."""
    inc = tree.incumbent
    lb_f = min(inc.best_f, -open_bound)
    if relax is not None and open_bound > -np.inf:
        lb_f = max(lb_f, min(inc.best_f, relax))
    status = "proven_optimal" if open_bound == -np.inf else "time_limit"
    best_v, bound_v = inc.value(inc.best_f), inc.value(lb_f)
    if status == "proven_optimal":
        bound_v, gap = best_v, 0.0
    else:
        gap = inc.obj.gap(best_v, bound_v)
    near = inc.near.sets() if inc.near is not None else None
    complete = inc.near is not None and status == "proven_optimal" and not inc.near.overflow
    return BnBResult(inc.objective, inc.best_set, best_v, bound_v, status, float(gap), tree.nodes,
                     int(tree.pruned), int(tree.scored), tree.branching.space.total, elapsed, inc.best_row,
                     start_set, inc.value(start_f), inc.n_new, near, complete,
                     "cluster" if tree.best_first else "member")


