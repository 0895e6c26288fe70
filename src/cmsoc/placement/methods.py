"""The search methods of a group, behind one protocol.

Every method is a function

    run(problem: GroupProblem, tally: Tally) -> Certificate

that scores sets of the group's search space into ``tally`` (the front, top-K
and best κ the report ranks; at least the best set it finds) and returns what
it proves about the optimum f* of the objective (κ, or the score |ln λ| + ln κ)
over every set of the space, as a :class:`Certificate`:

================  ==========================================================
status            claim
================  ==========================================================
exhaustive        every set scored: the tally's best is f*, ``bound`` = f*
proven_optimal    branch and bound closed: likewise, ``bound`` = f*
time_limit        branch and bound stopped: bound ≤ f* ≤ best, ``gap`` between
heuristic         local search: no claim on f*; for κ the convex relaxation's
                  bound (:func:`~cmsoc.engine.relaxation.kappa_lower_bound`)
================  ==========================================================

:data:`METHODS` is the one table of them, keyed by the names of
:data:`cmsoc.choices.SEARCH_METHODS` (``auto`` is not a method of its own:
:func:`choose_method` resolves it by the size of the space).  The exhaustive
method has three routes, each with the same protocol: in-process
(:func:`~cmsoc.placement.enumerate.exhaustive`), on Dask
(:mod:`cmsoc.placement.exhaustive_dask`: a scheduler, local workers or a resumed
checkpoint) and, when candidates are required, the remaining candidates'
subsets scored with them.
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from functools import cached_property
from math import comb
from pathlib import Path
from typing import Callable, Protocol

import numpy as np

from ..choices import SEARCH_METHODS
from ..errors import InputError
from ..settings import ExecutionRole, MethodRole
from ..tolerances import CHECK_SECONDS, ESTIMATE_AFTER, MAX_CHECKED_SETS, RELAXATION_CANDIDATES
from ..engine.relaxation import KappaBound, kappa_lower_bound
from ..engine.rules import Rules
from ..engine.subsets import combination_chunks
from .enumerate import EnumerationOptions, exhaustive
from .objective import objective as as_objective
from .local_search import local_search
from .scoring import Scorer, Scores
from .tally import Tally, concat, row_keys

__all__ = ["Certificate", "GroupProblem", "METHODS", "SearchMethod", "choose_method"]

ESTIMATE_ABOVE = 10**8          # exhaustive runs beyond this many sets get a note of their measured duration
LOCAL_REQUIRED_LIMIT = 5_000_000    # local search with required candidates enumerates at most this many sets


@dataclass(frozen=True, eq=False)
class GroupProblem:
    """One (n_m, n_a) group to search: the ``scorer`` of its candidates, ``n_a``, the ``[search]``
    settings (``options``), the ``time_limit`` of branch and bound, the required candidates'
    indices, the mirror map (None: mirror images not skipped), and how to report: the group's
    ``label`` and the search's ``progress(label, done, total)`` (with ``note(text)`` when it has
    one); ``checkpoint``/``resume``: the exhaustive run's checkpoint file.  The methods read the
    search's role of ``[search]`` only (``options``: method, limits, objective) and where it runs
    (``execution``)."""

    scorer: Scorer
    n_a: int
    options: MethodRole
    time_limit: float | None = None
    require: tuple[int, ...] = ()
    mirror: np.ndarray | None = None
    label: str = ""
    progress: Callable[[str, int, int], None] | None = None
    checkpoint: Path | None = None
    resume: bool = False
    models: tuple[np.ndarray, ...] | None = None    # robust: the nominal's and every scenario's participation
    execution: ExecutionRole = ExecutionRole()
    rules: Rules | None = None           # bundles, regions, spacing (:mod:`.ruled`); None: every n_a-subset

    @property
    def n_sets(self) -> int:
        """Sets in the search space (those holding every required candidate; with rules, the unions of
        whole bundles of n_a candidates, regions and spacing not applied)."""
        if self.rules is not None:
            from ..engine.rules import space_of

            _, free, r = space_of(self.rules, self.n_a, self.require, ())
            return self.rules.count(free, r)
        return comb(self.scorer.n_cand - len(self.require), self.n_a - len(self.require))

    @property
    def report(self) -> Callable[[int, int], None] | None:
        """``progress`` of this group: (done, total)."""
        if self.progress is None:
            return None
        return lambda done, total: self.progress(self.label, done, total)

    def note(self, text: str) -> None:
        """A line for the user (the estimate of a long run); progress objects with ``note`` show it."""
        note = getattr(self.progress, "note", None)
        if note is not None:
            note(text)

    def detail(self, text: str) -> None:
        """A few words beside the group's progress bar (branch and bound's nodes and best value);
        progress objects with ``detail`` show them."""
        detail = getattr(self.progress, "detail", None)
        if detail is not None:
            detail(self.label, text)

    @cached_property
    def relaxation(self) -> KappaBound:
        """The convex relaxation's κ bound over every n_a-subset of the candidates."""
        if self.scorer.n_cand <= RELAXATION_CANDIDATES:
            return kappa_lower_bound(self.scorer.b, self.n_a)
        return KappaBound(None, f"skipped (more than {RELAXATION_CANDIDATES:,} candidates)")


@dataclass(frozen=True)
class Certificate:
    """What a method proves about the optimum of the objective over the group's sets: ``status``
    (exhaustive | proven_optimal | time_limit | heuristic), ``bound`` a lower bound on it (None:
    no claim), ``gap`` between the best set found and the bound (0 when proven, None: no claim),
    ``n_pruned`` sets excluded by bounds and ``n_scored`` sets scored outside the tally; ``notes``
    for the report; the ``engine`` that ran it; the near-optimal catalogue (``near``, best first,
    ``near_complete`` when proven to hold every set within the band)."""

    status: str
    bound: float | None = None
    gap: float | None = None
    n_pruned: int = 0
    n_scored: int = 0
    notes: tuple[str, ...] = ()
    engine: str = "in-process"
    near: Scores | None = None
    near_complete: bool = False
    branching: str | None = None       # branch and bound's tree: member | cluster (None: no tree searched)


class SearchMethod(Protocol):
    """A search method: scores sets of ``problem`` into ``tally`` and certifies what it found."""

    def __call__(self, problem: GroupProblem, tally: Tally) -> Certificate: ...


def choose_method(method: str, n_sets: int, exhaustive_limit: int) -> str:
    """``auto``: exhaustive where it is cheap (≤ exhaustive_limit sets), branch and bound beyond."""
    if method != "auto":
        return method
    return "exhaustive" if n_sets <= exhaustive_limit else "branch_and_bound"


def _optimum(problem: GroupProblem, tally: Tally, otherwise: float | None = None) -> float | None:
    """The tally's best value of the objective, when it is the optimum (``otherwise`` without one)."""
    obj = as_objective(problem.options.objective)
    rows = obj.best_rows(tally)
    best = obj.of(rows) if rows is not None else ()
    if not len(best):
        return otherwise
    return float(best[0]) if np.isfinite(best[0]) else None


def _every_set_scored(problem: GroupProblem, tally: Tally) -> Certificate:
    return Certificate("exhaustive", _optimum(problem, tally), 0.0)


# -- exhaustive ------------------------------------------------------------------------------------
def exhaustive_method(problem: GroupProblem, tally: Tally) -> Certificate:
    """Every set scored, by the route the problem asks for (a long run timed as it goes: a note)."""
    if problem.n_sets > ESTIMATE_ABOVE and problem.progress is not None:
        problem = dataclasses.replace(problem, progress=_Timed(problem))
    cfg = problem.options
    notes = ()
    if problem.require or problem.models is not None:      # the worst case has no prefix minors: set by set
        route = exhaustive_required
        if problem.models is not None and _distributed(problem):
            notes = ("the worst case over the scenarios is scored exhaustively in-process (the Dask route "
                     "enumerates the nominal model's prefix minors only)",)
    elif _distributed(problem):
        route = exhaustive_dask
    else:
        route = exhaustive_in_process
    cert = route(problem, tally)
    cert = dataclasses.replace(cert, notes=cert.notes + notes)
    if cfg.near_optimal is not None:
        cert = _with_catalogue(problem, tally, cert)
    return cert


def _distributed(problem: GroupProblem) -> bool:
    """Whether the problem runs on Dask: a scheduler, more than one local worker, or a resumed run."""
    return problem.execution.distributed or problem.resume


def _with_catalogue(problem: GroupProblem, tally: Tally, cert: Certificate) -> Certificate:
    """The near-optimal catalogue of a proven optimum: branch and bound seeded with the best set,
    pruning against the band (:mod:`.near`) — complete when it closes."""
    seeds = _seeds(tally, problem.options.objective)
    res, engine, notes = _run_bnb(problem, seeds, known=None, time_limit=problem.time_limit)
    return dataclasses.replace(cert, near=res.near, near_complete=res.near_complete, notes=cert.notes + notes,
                               engine=cert.engine if engine == "in-process" else engine)


def exhaustive_in_process(problem: GroupProblem, tally: Tally) -> Certificate:
    """The prefix enumeration on this machine's threads."""
    exhaustive(problem.scorer, tally, EnumerationOptions(chunk=problem.options.chunk_size), progress=problem.report,
               mirror=problem.mirror)
    return _every_set_scored(problem, tally)


def exhaustive_dask(problem: GroupProblem, tally: Tally) -> Certificate:
    """The prefix enumeration in chunks on a Dask cluster (with a checkpoint, resumable)."""
    from .exhaustive_dask import DaskOptions, exhaustive_distributed

    run = problem.execution
    opts = DaskOptions(scheduler=run.scheduler, workers=max(run.workers, 1), checkpoint=problem.checkpoint,
                       resume=problem.resume, chunk=problem.options.chunk_size)
    exhaustive_distributed(problem.scorer, tally, opts, mirror=problem.mirror, progress=problem.report)
    return _every_set_scored(problem, tally)


def exhaustive_required(problem: GroupProblem, tally: Tally) -> Certificate:
    """Every set containing the required candidates."""
    _score_required(problem, tally)
    return _every_set_scored(problem, tally)


def _score_required(problem: GroupProblem, tally: Tally, limit: int | None = None) -> None:
    """The other candidates' (n_a − |req|)-subsets, scored with the required ones (at most ``limit``
    sets: InputError beyond)."""
    scorer, req = problem.scorer, list(problem.require)
    others = np.setdiff1d(np.arange(scorer.n_cand), req)
    k = scorer.n_a - len(req)
    total = comb(len(others), k)
    if limit is not None and total > limit:
        raise InputError("search.method", f"local search with required candidates enumerates the remaining "
                                          f"{total:,} sets; use branch_and_bound")
    if k == 0:
        tally.add(scorer(np.array([sorted(req)])))
        return
    done = 0
    report = problem.report
    for sets in combination_chunks(len(others), k, problem.options.chunk_size):
        full = np.sort(np.hstack([np.broadcast_to(req, (len(sets), len(req))), others[sets]]), axis=1)
        tally.add(scorer(full))
        done += len(sets)
        if report:
            report(done, total)


class _Timed:
    """The group's progress, timing the run itself: the first report (start-up and the first block or
    chunk behind it) starts the clock, and once ESTIMATE_AFTER seconds of scoring have passed a note
    extrapolates the rate measured since to the sets left — the rate of this route, its filters, the
    mirror images it skips and this machine now (a separate trial slice measured none of these)."""

    def __init__(self, problem: GroupProblem):
        self.problem, self.progress = problem, problem.progress
        self.t_start, self.first, self.said = time.perf_counter(), None, False

    def note(self, text: str) -> None:
        self.problem.note(text)

    def detail(self, label: str, text: str) -> None:
        detail = getattr(self.progress, "detail", None)
        if detail is not None:
            detail(label, text)

    def __call__(self, label: str, done: int, total: int) -> None:
        now = time.perf_counter()
        if self.first is None:
            self.first = (now, done)
        elif not self.said and now - self.first[0] >= ESTIMATE_AFTER and done < total:
            t0, d0 = self.first
            rate = (done - d0) / (now - t0)
            if rate > 0:
                self.said = True
                left = (total - done) / rate
                self.problem.note(f"{label}: {self.problem.n_sets:,} sets to score exhaustively, about "
                                  f"{_duration(now - self.t_start + left)} in all ({_duration(left)} more) at the "
                                  f"{rate / 1e6:.1f} M sets/s measured over the last {now - t0:.1f} s (method "
                                  "branch_and_bound proves the optimum without scoring them all)")
        self.progress(label, done, total)


def admit(problem: GroupProblem, tally: Tally) -> None:
    """Refuse, before a set is scored, a group whose best sets for the control stage are too many
    (the search driver asks before it runs any method).

    The tally keeps ``tally.top_k`` (= max(check count, top)) best sets, and that many (all of them
    when the group has fewer: a top beyond the sets means every set) then go through the control
    stage, a Riccati solution and a peak search each (50–130 ms a set).  Beyond MAX_CHECKED_SETS
    the group (and every group of the same candidates, the first of them checked before any work)
    is refused with the number (InputError naming ``search.top`` or ``search.check_top``)."""
    cfg, n_cand, req = problem.options, problem.scorer.n_cand, len(problem.require)
    sizes = {n_a: comb(n_cand - req, n_a - req) for n_a in cfg.actuators
             if req <= n_a <= min(n_cand, problem.scorer.n_m)} | {problem.n_a: problem.n_sets}
    for n_a, n_sets in sorted(sizes.items()):
        checks = min(tally.top_k, n_sets)
        if checks > MAX_CHECKED_SETS:
            key = "check_top" if cfg.check_top is not None and cfg.check_top > cfg.top else "top"
            every = f"every one of its {n_sets:,} sets" if checks == n_sets else f"its best {checks:,} sets"
            raise InputError(f"search.{key}", f"the control stage would check {every} in group n_m = "
                             f"{problem.scorer.n_m}, n_a = {n_a}: about {_duration(checks * CHECK_SECONDS)} at "
                             f"~{CHECK_SECONDS:g} s a set; at most {MAX_CHECKED_SETS:,} sets are checked per group: "
                             f"give a smaller value")


def _duration(seconds: float) -> str:
    """A duration for a note: 4.2 s, 53 s, 16 min, 12.7 h."""
    if seconds < 10:
        return f"{seconds:.1f} s"
    if seconds < 600:
        return f"{seconds:.0f} s"
    return f"{seconds / 60:,.0f} min" if seconds < 5400 else f"{seconds / 3600:,.1f} h"


# -- branch and bound ------------------------------------------------------------------------------
def branch_and_bound_method(problem: GroupProblem, tally: Tally) -> Certificate:
    """Local search for the top-K, the front and a warm start (no required candidates), then branch
    and bound; its best set joins the tally.  Every set scored is counted once: the local search's
    in the tally, branch and bound's (``n_scored``) where the local search had not scored them."""
    known = None
    if not problem.require:
        known = _local_search_counted(problem, tally)       # top-K, front and a warm start
    res, engine, notes = _run_bnb(problem, _seeds(tally, problem.options.objective), known, problem.time_limit)
    if res.best is not None:
        tally.include(res.best)                  # counted where it was scored
    if res.status == "time_limit":
        notes += (f"time limit {problem.time_limit:g} s reached: the best set is proven within the gap only",)
    bound = _optimum(problem, tally, res.bound) if res.proven else res.bound
    return Certificate(res.status, bound, res.gap, res.pruned, res.n_new, notes, engine, res.near, res.near_complete,
                       res.branching)


def _seeds(tally: Tally, objective: str) -> list | None:
    """The tally's best sets (the local search's, or the exhaustive optimum) as incumbents."""
    rows = [list(row) for row in tally.top.sets[:5]] if tally.top is not None else []
    best = as_objective(objective).best_rows(tally)
    if best is not tally.top and best is not None:       # κ: the least-κ set first
        rows.insert(0, list(best.sets[0]))
    return rows or None


def _run_bnb(problem: GroupProblem, seeds, known, time_limit):
    """Branch and bound of the problem in-process or on Dask (:mod:`.bnb_dask`): the result and the
    engine's words."""
    from .bnb import BnBOptions, branch_and_bound

    cfg, scorer, report = problem.options, problem.scorer, problem.report
    P = list(problem.models) if problem.models is not None else scorer.b
    opts = BnBOptions(time_limit=time_limit, require=problem.require, known=known, near_optimal=cfg.near_optimal,
                      near_optimal_max=cfg.near_optimal_max)
    obj = as_objective(cfg.objective)

    def progress(p) -> None:
        report(p.pruned + p.scored, p.total)
        gap = ""
        if np.isfinite(p.bound) and np.isfinite(p.best_value):
            gap = obj.progress_gap(p.best_value, p.bound)
        problem.detail(f"{p.nodes:,} nodes, best {obj.symbol} {p.best_value:.5g}{gap}")

    progress = progress if report else None
    notes: tuple[str, ...] = ()
    if _distributed(problem):
        from .bnb_dask import branch_and_bound_distributed

        run = problem.execution
        out = branch_and_bound_distributed(P, problem.n_a, cfg.objective, opts, scheduler=run.scheduler,
                                           workers=max(run.workers, 1), incumbent=seeds, scorer=scorer,
                                           known=known, checkpoint=_bnb_checkpoint(problem),
                                           resume=problem.resume, progress=progress)
        return out.result, out.engine, notes + out.notes
    return branch_and_bound(P, problem.n_a, cfg.objective, opts, incumbent=seeds, scorer=scorer,
                            progress=progress), "in-process", notes


def _bnb_checkpoint(problem: GroupProblem) -> Path | None:
    """Branch and bound's checkpoint next to the exhaustive route's (its own name and format)."""
    if problem.checkpoint is None:
        return None
    return problem.checkpoint.with_name(problem.checkpoint.stem.replace("checkpoint", "bnb_checkpoint") + ".json")


def _local_search_counted(problem: GroupProblem, tally: Tally) -> Callable[[np.ndarray], np.ndarray]:
    """The local search into ``tally``; returns the mask function of the sets it scored (sorted
    rows), for branch and bound to count the others only."""
    tally.record = []
    try:
        local_search(problem.scorer, tally, seed=problem.options.seed, mirror=problem.mirror)
        recorded = tally.record
    finally:
        tally.record = None
    if not recorded and tally.n_evaluated + tally.n_mirrored == problem.n_sets:
        return _Canonical(problem.mirror)        # a small space, enumerated: every set but mirror images
    keys = np.unique(np.concatenate(recorded)) if recorded else np.empty(0, "V8")
    return _Known(keys)


@dataclass(frozen=True, eq=False)
class _Known:
    """Mask of the sets among ``keys`` (sorted row keys): picklable, for Dask's workers."""

    keys: np.ndarray

    def __call__(self, sets: np.ndarray) -> np.ndarray:
        return _member(row_keys(sets), self.keys)


@dataclass(frozen=True, eq=False)
class _Canonical:
    """Mask of the sets that are not the mirror image of a smaller one (every set without a mirror)."""

    mirror: np.ndarray | None

    def __call__(self, sets: np.ndarray) -> np.ndarray:
        from .candidates import canonical

        return canonical(sets, self.mirror)


def _member(q: np.ndarray, keys: np.ndarray) -> np.ndarray:
    """Which keys ``q`` are among the sorted ``keys``."""
    if not len(keys):
        return np.zeros(len(q), bool)
    i = np.minimum(np.searchsorted(keys, q), len(keys) - 1)
    return keys[i] == q


# -- local search ----------------------------------------------------------------------------------
def local_method(problem: GroupProblem, tally: Tally) -> Certificate:
    """Multi-start swap local search (with required candidates: every remaining set, if few)."""
    if problem.require:
        _score_required(problem, tally, limit=LOCAL_REQUIRED_LIMIT)
    else:
        local_search(problem.scorer, tally, seed=problem.options.seed, mirror=problem.mirror)
    if problem.report:
        problem.report(tally.n_evaluated, tally.n_evaluated)
    bound = problem.relaxation.kappa_bound if as_objective(problem.options.objective).has_relaxation_bound else None
    cert = Certificate("heuristic", bound)
    if problem.options.near_optimal is not None:          # within the band of the best found, among those scored
        cert = dataclasses.replace(cert, near=_scored_within(problem, tally))
    return cert


def _scored_within(problem: GroupProblem, tally: Tally) -> Scores | None:
    """The tally's sets within the near-optimal band of its best (no claim of completeness)."""
    from .near import NearCatalogue

    cfg = problem.options
    if tally.top is None:
        return None
    rows = tally.top if tally.best_kappa is None else concat(tally.top, tally.best_kappa)
    cat = NearCatalogue(cfg.objective, cfg.near_optimal, cfg.near_optimal_max)
    v = as_objective(cfg.objective).values(rows)
    cat.add(rows, v, float(v.min()) if len(v) else np.inf)
    return cat.sets()


METHODS: dict[str, SearchMethod] = {
    "exhaustive": exhaustive_method,
    "branch_and_bound": branch_and_bound_method,
    "local": local_method,
}

if set(METHODS) | {"auto"} != set(SEARCH_METHODS):
    raise ImportError(f"search methods {sorted(METHODS)} do not match cmsoc.choices.SEARCH_METHODS {SEARCH_METHODS}")
