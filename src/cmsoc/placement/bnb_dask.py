"""Branch and bound on Dask: subtrees as tasks, the incumbent shared between them.

Partition.  :func:`~cmsoc.placement.bnb.root_children` lists the subtrees of the search tree to a
given depth as subproblems (require R_i, exclude E_i) in branching order, with their bounds and
leaf counts; together they hold every set of the space exactly once.  Each is one task: the
ordinary :func:`~cmsoc.placement.bnb.branch_and_bound` on its subproblem, on a worker, with no
warm start of its own.

The shared incumbent.  The best set known travels in a ``distributed.Variable``: a task reads it
about every :data:`SHARE_SECONDS` and offers it to its incumbent *from outside*
(:meth:`~cmsoc.placement.incumbent.Incumbent.offer_outside`: it tightens the pruning threshold,
margins included, but is never the task's result), and publishes its own best set when that is
better.  The driver publishes every better set a finished task returns.  Sharing only prunes:
reads and writes may race, and a stale value prunes less, never wrongly.

The result.  The driver combines the tasks: the best set is the least value, ties by the set's
indices (lexicographically) — each task's best is the scorer's value, and the margins let every
set within rounding of the optimum be scored in the task that holds it, so the combined value is
the in-process one bit for bit; the bound is the least of the best value, the bounds of the tasks
the time limit stopped and the root bounds of the tasks never started; the status is
``proven_optimal`` only when every task closed; the counts (nodes, pruned, scored) add up, and
pruned + scored = the size of the space when proven.  The near-optimal catalogue is the union of
the tasks' (each admits at least the band of the final best), cut to the final band and cap.

Resuming.  With a checkpoint file, every finished task's outcome (best set and value, status,
bound, counts, catalogue) is added to it, in the one checkpoint format of the distributed routes
(:mod:`cmsoc.engine.checkpoint`: here JSON text without arrays, rewritten atomically), with the
problem's fingerprint (every model's participation matrix rounded to 24 bits of its largest entry,
so another BLAS kernel's last bits are the same problem; n_a, the objective, require/exclude, the
catalogue's band and cap, the task list) and a SHA-256 checksum of the content.  ``resume``
skips the tasks already done of the same problem and refuses another problem's file, or a
damaged one, with InputError naming the file; the content is checked too, not only its checksum
(no task twice or beyond the list, counts ≥ 0 and within the subtree's sets, sets in range and in
their subtree, each best value rescored and equal to the set's own, a bound not above it).

The cluster is the exhaustive route's (:mod:`.dask_cluster`): a local cluster of ``workers``
processes by default, or an existing scheduler.

Two routes.  Without a checkpoint (``checkpoint=None``, no ``resume``), and for cluster branching
always, the search is the in-process one scaled out (:func:`scale_out_bnb`,
:mod:`cmsoc.engine.scale_out`): the tree :func:`~cmsoc.placement.bnb.branch_and_bound` builds —
cluster branching best first on smooth candidates, the member tree depth first otherwise — probed
in-process, then its open children handed out as tasks, re-split every time slice; a problem that
closes within the probe starts no cluster.  That route keeps no checkpoint (the result's ``notes``
say so when one was asked for).  The member tree with a checkpoint: the subtrees above (the
checkpoint's unit: one subtree, one outcome; resumable).
"""

from __future__ import annotations

import dataclasses
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Callable, Sequence

import numpy as np

from ..engine import checkpoint as ck
from ..engine.checkpoint import Damaged
from ..tolerances import CHECKPOINT_RTOL
from .bnb import BnBOptions, BnBProgress, BnBResult, branch_and_bound, root_children
from .objective import objective as as_objective
from .dask_cluster import (PROBE_NOTE, _check_local_workers, dask_client, gather, import_distributed,
                           scale_out_runner, scale_out_words)
from .scoring import Scores
from .tally import concat, empty_scores

__all__ = ["branch_and_bound_distributed", "DaskBnB", "SHARE_SECONDS", "scale_out_bnb", "tree_of_tasks"]

SHARE_SECONDS = 0.5         # how often a task reads (and maybe writes) the shared best set
TASK_DEPTH = 1              # depth of the subtrees (2 where the root has fewer children than batches)
BATCHES_PER_WORKER = 4      # batches per worker: the subtrees dealt round robin into them
TASKS_PER_WORKER = 8        # subtrees per worker: the first children one by one, then "the rest" as one
NO_CHECKPOINT_NOTE = ("branch and bound (cluster branching) scaled out on Dask keeps no checkpoint: its open nodes "
                      "are not saved, so a stopped run starts again (--resume does not apply to it)")
ROUTE = ck.Route("cmsoc-bnb-checkpoint", 1, "branch-and-bound", arrays=False,
                 defined_by="participation, objective, require/exclude or near-optimal band")


@dataclass(frozen=True, eq=False)
class DaskBnB:
    """Outcome of :func:`branch_and_bound_distributed`: the combined ``result`` and the ``engine``
    that produced it ("dask: N workers"), ``n_tasks`` and ``resumed`` tasks read from the checkpoint."""

    result: BnBResult
    engine: str
    n_tasks: int
    resumed: int
    stats: object = None            # the scale-out route's ScaleOutStats (cmsoc.engine.scale_out)
    notes: tuple = ()               # for the report: e.g. that no checkpoint was kept


@dataclass(frozen=True)
class _Outcome:
    """What one task proved about its subtree (JSON-able for the checkpoint)."""

    index: int
    best_set: tuple[int, ...] | None
    best_value: float
    status: str
    bound: float
    nodes: int
    pruned: int
    scored: int
    n_new: int
    near: tuple[tuple[int, ...], ...] = ()
    near_overflow: bool = False
    started: bool = True

    def to_json(self) -> dict:
        return {"index": self.index, "best_set": None if self.best_set is None else list(self.best_set),
                "best_value": _num(self.best_value), "status": self.status, "bound": _num(self.bound),
                "nodes": self.nodes, "pruned": self.pruned, "scored": self.scored, "n_new": self.n_new,
                "near": [list(x) for x in self.near], "near_overflow": self.near_overflow}

    @classmethod
    def of_json(cls, d: dict) -> _Outcome:
        best = d["best_set"]
        return cls(int(d["index"]), None if best is None else tuple(int(x) for x in best), float(d["best_value"]),
                   str(d["status"]), float(d["bound"]), int(d["nodes"]), int(d["pruned"]), int(d["scored"]),
                   int(d["n_new"]), tuple(tuple(int(x) for x in s) for s in d["near"]), bool(d["near_overflow"]))


def _num(x: float):
    return x if np.isfinite(x) else ("inf" if x > 0 else "-inf")


def branch_and_bound_distributed(P, n_a: int, objective: str = "kappa", options: BnBOptions | None = None, *,
                                 scheduler: str | None = None, workers: int = 2,
                                 checkpoint: str | Path | None = None, resume: bool = False,
                                 incumbent: Sequence[Sequence[int]] | None = None, scorer=None,
                                 known: Callable[[np.ndarray], np.ndarray] | None = None,
                                 progress: Callable[[BnBProgress], None] | None = None,
                                 connect_timeout: float | None = None, depth: int = TASK_DEPTH) -> DaskBnB:
    """:func:`~cmsoc.placement.bnb.branch_and_bound` with its subtrees as tasks on a Dask cluster.

    Parameters
    ----------
    P : ndarray (n_cand, n_m), or a list of them
        The participation (the nominal model first, then scenarios: the worst case).
    n_a : int
    objective : {"kappa", "score"}
    options : BnBOptions, optional
        ``time_limit`` (for the whole run), ``require``, ``exclude``, ``near_optimal``,
        ``near_optimal_max``, ``metric``; ``known`` and the callbacks are not sent to the workers
        (give ``known`` here: a picklable mask function).
    scheduler, workers, connect_timeout
        An existing scheduler's address, or a local cluster of ``workers`` processes (as the
        exhaustive route, :mod:`.dask_cluster`).
    checkpoint, resume
        The tasks' checkpoint file; ``resume`` skips the tasks it holds (module docstring).  Without
        either, and for cluster branching always (no checkpoint kept: the result's ``notes`` say so),
        the tree is scaled out instead (:func:`scale_out_bnb`).
    incumbent : sequences of int, optional
        Known good sets (e.g. the local search's best): the best of them is shared first.
    scorer : optional
        The scorer of ``P`` (built when not given).
    known : callable, optional
        As ``BnBOptions.known``: counted out of ``n_new``; must pickle.
    progress : callable, optional
        A :class:`~cmsoc.placement.bnb.BnBProgress` as tasks finish.
    depth : int
        Depth of the subtrees sent as tasks.

    Returns
    -------
    DaskBnB
    """
    opts = BnBOptions() if options is None else options
    kept = checkpoint is not None or resume
    if kept and not resume and _decided(P, n_a, objective, opts, scorer) != "cluster":
        probed = _probe(P, n_a, objective, opts, incumbent, scorer, known, scheduler, workers)
        if probed is not None:
            return probed
    if not kept or _decided(P, n_a, objective, opts, scorer) == "cluster":
        out = scale_out_bnb(P, n_a, objective, opts, scheduler=scheduler, workers=workers, incumbent=incumbent,
                            scorer=scorer, known=known, progress=progress, connect_timeout=connect_timeout)
        return dataclasses.replace(out, notes=out.notes or (NO_CHECKPOINT_NOTE,)) if kept else out
    t0 = time.perf_counter()
    if scorer is None:
        scorer = _scorer(P, n_a, objective)
    import_distributed(scheduler)
    tasks = _tasks(P, n_a, objective, opts, scorer, workers, depth)
    total = sum(t[3] for t in tasks)
    key, about = _fingerprint(P, n_a, objective, opts, tasks), _about(P, n_a, objective, opts, tasks)
    path = Path(checkpoint) if checkpoint is not None else None
    done = _resumed(path, resume, key, tasks, scorer, objective, about)
    resumed = len(done)
    best = _first_best(P, n_a, objective, opts, scorer, done, incumbent)
    branching = tree_of_tasks(P, n_a, opts, scorer)           # decided once for every task
    deadline = None if opts.time_limit is None else time.time() + opts.time_limit
    job = _Job(_Problem(P, scorer), n_a, objective, tasks, key, known, deadline,
               {"near_optimal": opts.near_optimal, "near_optimal_max": opts.near_optimal_max,
                "metric": opts.metric, "branching": branching})
    todo = [i for i in range(len(tasks)) if i not in done]
    n_workers = workers
    if todo:
        save = None if path is None else ck.Throttled(
            lambda: _save(path, key, tasks, {i: x for i, x in done.items() if x.started}, about))
        report = None if progress is None else (lambda: progress(_progress(done, total, best, t0)))
        n_workers = _run_tasks(job, todo, done, best, (scheduler, workers, connect_timeout), save, report)
    res = _combine(tasks, done, best, objective, opts, scorer, total, time.perf_counter() - t0, branching)
    if progress:
        progress(_progress(done, total, best, t0))
    return DaskBnB(res, f"dask: {n_workers} worker{'s' if n_workers != 1 else ''}", len(tasks), resumed)



def _probe(P, n_a, objective, opts, incumbent, scorer, known, scheduler, workers) -> DaskBnB | None:
    """The checkpointed member route's in-process probe (as the scale-out's): a tree that closes within
    PROBE_SECONDS starts no cluster and keeps no checkpoint (None: it did not close)."""
    from ..engine.scale_out import PROBE_SECONDS

    import_distributed(scheduler)
    if scheduler is None:
        _check_local_workers(workers)            # refused before any search, as the scale-out route does
    limit = PROBE_SECONDS if opts.time_limit is None else min(PROBE_SECONDS, opts.time_limit)
    if not limit > 0:
        return None
    probe = dataclasses.replace(opts, time_limit=limit, known=known if known is not None else opts.known)
    res = branch_and_bound(P, n_a, objective, probe, incumbent=incumbent, scorer=scorer)
    if not res.proven:
        return None
    return DaskBnB(res, "in-process", 0, 0, notes=(PROBE_NOTE.format(PROBE_SECONDS),))


def scale_out_bnb(P, n_a: int, objective: str = "kappa", options: BnBOptions | None = None, *,
                  scheduler: str | None = None, workers: int = 2, incumbent=None, scorer=None, known=None,
                  progress: Callable[[BnBProgress], None] | None = None, connect_timeout: float | None = None,
                  measure: bool = False, client=None, **tuning) -> DaskBnB:
    """:func:`~cmsoc.placement.bnb.branch_and_bound` with its tree scaled out (module docstring): the
    same tree, branching and result, its open children searched as Dask tasks.

    Parameters are :func:`branch_and_bound_distributed`'s (no checkpoint); ``client``: a
    ``distributed.Client`` of the caller's to use (then ``scheduler`` and ``workers`` only size the
    frontier); ``measure`` records the pickled sizes of the tasks (the result's ``stats``); ``tuning``: ``probe``, ``per_worker``,
    ``slice_seconds`` of :class:`~cmsoc.engine.scale_out.ScaleOut`.  The engine is ``"dask: N
    workers"``, or ``"in-process"`` with a note when the tree closed within the probe (no cluster
    started); ``n_tasks`` counts the tasks submitted.
    """
    opts = BnBOptions() if options is None else options
    runner = scale_out_runner(scheduler, workers, connect_timeout, client, measure=measure, **tuning)
    runner.part_of = _kappa_part
    if known is not None:
        opts = dataclasses.replace(opts, known=known)
    if opts.branching == "auto":
        opts = dataclasses.replace(opts, branching=_auto_branching(P, n_a, objective, opts, scorer))
    res = branch_and_bound(P, n_a, objective, opts, incumbent=incumbent, scorer=scorer, progress=progress,
                           search=runner.run)
    engine, notes = scale_out_words(runner)
    return DaskBnB(res, engine, runner.stats.tasks, 0, runner.stats, notes)


def _decided(P, n_a: int, objective: str, opts: BnBOptions, scorer) -> str:
    """The tree the scale-out route searches: ``opts.branching``, ``auto`` decided (:func:`_auto_branching`)."""
    return _auto_branching(P, n_a, objective, opts, scorer) if opts.branching == "auto" else opts.branching


def _auto_branching(P, n_a: int, objective: str, opts: BnBOptions, scorer) -> str:
    """``auto`` decided at once: cluster branching where ``branch_and_bound`` would switch to it after
    its member probe (at least 3 members free, smooth candidates), member branching elsewhere — the
    scale-out's own probe (in-process) still ends easy problems early, and the AUTO_PROBE second of
    the member tree is not spent first."""
    from .bnb import smooth_candidates

    if scorer is None:
        scorer = _scorer(P, n_a, objective)
    b = np.asarray(P[0] if isinstance(P, (list, tuple)) else P, float)
    allowed = np.setdiff1d(np.flatnonzero(~np.asarray(scorer.idle)), list(opts.exclude) + list(opts.require))
    free = n_a - len(set(opts.require))
    return "cluster" if free >= 3 and smooth_candidates(b[allowed, :n_a]) else "member"


@dataclass(frozen=True, eq=False)
class _KappaPart:
    """κ and the score as a scale-out part (:class:`cmsoc.engine.scale_out.Part`): the driver's
    branching (its space's arrays; the member tree's root weights) and what builds a task's
    incumbent; primed with the best set known (outside the task: it prunes, it is never the task's
    result); its harvest the task's best set, its new leaves and its near-optimal catalogue."""

    branching: object
    scorer: object
    objective: str
    scale: list
    known: object
    within: float | None
    within_max: int

    def task(self):
        from .incumbent import Incumbent

        return self.branching, Incumbent(self.scorer, self.objective, self.scale, self.known, within=self.within,
                                         within_max=self.within_max)

    def prime(self, inc, best) -> None:
        if best is not None:
            inc.offer_outside(np.array([best], dtype=np.int64))

    def harvest(self, branching, inc):
        rows = [] if inc.near is None or inc.near.sets() is None else [tuple(r) for r in inc.near.sets().sets]
        return inc.best_set, inc.n_new, rows, inc.near is not None and inc.near.overflow


class _KappaHost:
    """The driver's side: its incumbent gets every task's best set and catalogue (the in-process tie
    rule decides), and counts their new leaves."""

    def __init__(self, inc):
        self.inc = inc

    def best(self):
        return self.inc.best_set

    def absorb(self, found) -> None:
        best, n_new, rows, overflow = found
        self.inc.n_new += n_new
        sets = list(rows) + ([best] if best is not None else [])
        if sets:
            self.inc.offer(np.sort(np.array(sets, dtype=np.int64), axis=1))
        if overflow:
            self.inc.near.overflow = True


def _kappa_part(tree):
    """The part and host of a κ / score tree (:func:`branch_and_bound`'s)."""
    inc = tree.incumbent
    near = inc.near
    part = _KappaPart(tree.branching, inc.scorer, inc.objective, inc.scale, inc.known,
                      None if near is None else near.within, 10_000 if near is None else near.cap)
    return part, _KappaHost(inc)


def _tasks(P, n_a: int, objective: str, opts: BnBOptions, scorer, workers: int, depth: int) -> list:
    """The subtrees sent as tasks: the root's children to ``depth`` (one level deeper where they are
    fewer than TASKS_PER_WORKER per worker), the weak later ones together (:func:`_with_rest`)."""
    tasks = root_children(P, n_a, objective, require=tuple(opts.require), exclude=tuple(opts.exclude),
                          scorer=scorer, depth=depth)
    want = TASKS_PER_WORKER * max(workers, 1)
    if len(tasks) < want and depth == TASK_DEPTH:
        tasks = root_children(P, n_a, objective, require=tuple(opts.require), exclude=tuple(opts.exclude),
                              scorer=scorer, depth=depth + 1)
    return _with_rest(tasks, want, tuple(opts.require))


def _first_best(P, n_a: int, objective: str, opts: BnBOptions, scorer, done: dict, incumbent) -> _Best:
    """The best set known before any task runs: the resumed tasks' best, the given incumbents and the
    in-process warm start (QR pivoting + swap descent), which seeds every task."""
    best = _Best(scorer, objective)
    for o in done.values():
        best.offer(o.best_set)
    for s in (incumbent or ()):
        best.offer(tuple(int(x) for x in s))
    if opts.warm_start:
        start = branch_and_bound(P, n_a, objective, BnBOptions(time_limit=0.0, require=opts.require,
                                                               exclude=opts.exclude, metric=False), scorer=scorer)
        best.offer(start.best_set)
    return best


@dataclass(frozen=True, eq=False)
class _Job:
    """What the tasks of one run share: the problem, its subtrees, the fingerprint (in the shared
    variable's name), the ``known`` mask, the deadline and the tasks' ``settings``."""

    problem: _Problem
    n_a: int
    objective: str
    tasks: list
    key: str
    known: object
    deadline: float | None
    settings: dict


def _run_tasks(job: _Job, todo: list[int], done: dict, best: _Best, where: tuple, save, report) -> int:
    """The subtrees of ``todo`` in batches on the cluster (``where``: scheduler, workers, connect
    timeout); every outcome into ``done`` as it comes, every better best set published to the tasks.
    Returns the number of workers the cluster had."""
    from distributed import Variable

    scheduler, workers, timeout = where
    with dask_client(scheduler, max(workers, 1), timeout) as client:
        n_workers = len(client.scheduler_info().get("workers", {})) or workers
        shared = Variable(f"cmsoc-bnb-{job.key[:16]}-{time.time_ns()}", client=client)
        shared.set(list(best.set) if best.set is not None else None)
        remote = client.scatter(job.problem, broadcast=True, hash=False)
        batches = _batches(todo, BATCHES_PER_WORKER * max(n_workers, 1))
        futures = [client.submit(_batch, remote, job.n_a, job.objective, job.settings,
                                 [(i, job.tasks[i][0], job.tasks[i][1]) for i in batch], job.deadline, shared.name,
                                 job.known, pure=False, priority=len(batches) - k) for k, batch in enumerate(batches)]

        def take(outs: list[_Outcome]) -> None:
            for o in outs:
                done[o.index] = o
                if best.offer(o.best_set):
                    shared.set(list(best.set))

        gather(client, futures, scheduler, take, save, report)
        try:
            shared.delete()
        except Exception:                      # noqa: BLE001 - the cluster may be closing
            pass
    return n_workers


def tree_of_tasks(P, n_a: int, opts: BnBOptions, scorer) -> str:
    """The tree every task searches, decided once for the whole problem: ``auto`` would spend its probe
    (AUTO_PROBE seconds of the member tree) in every task, so smooth candidates (:func:`smooth_candidates`,
    at least 3 members free below the subtrees' roots) take cluster branching from the start."""
    from .bnb import smooth_candidates

    if opts.branching != "auto":
        return opts.branching
    b = np.asarray(P[0] if isinstance(P, (list, tuple)) else P, float)
    allowed = np.setdiff1d(np.flatnonzero(~np.asarray(scorer.idle)), list(opts.exclude) + list(opts.require))
    free = n_a - len(tuple(opts.require)) - TASK_DEPTH
    return "cluster" if free >= 3 and smooth_candidates(b[allowed, :n_a]) else "member"


def _scorer(P, n_a: int, objective: str):
    """The scorer of ``P``; several models: their worst case *for the objective* (the model of the
    largest κ for ``kappa``: with the largest score's model a set's κ could come out below its nominal κ)."""
    if isinstance(P, (list, tuple)):
        from .robust import RobustScorer
        return RobustScorer(P, n_a, objective)
    from .scoring import Scorer
    return Scorer(np.asarray(P, float), n_a)


class _Best:
    """The best set known to the driver: least value, ties by the lexicographically smallest set."""

    def __init__(self, scorer, objective: str):
        self.scorer, self.objective = scorer, objective
        self.set: tuple[int, ...] | None = None
        self.value = np.inf
        self.row: Scores | None = None

    def offer(self, s: tuple[int, ...] | None) -> bool:
        if s is None:
            return False
        row = self.scorer(np.array([sorted(s)], dtype=np.int64))
        v = float(as_objective(self.objective).values(row)[0])
        if not np.isfinite(v):
            return False
        s = tuple(int(x) for x in row.sets[0])
        if v < self.value or (v == self.value and (self.set is None or s < self.set)):
            self.set, self.value, self.row = s, v, row
            return True
        return False


@dataclass(frozen=True, eq=False)
class _Problem:
    """What every task needs: the participation (one matrix or the models' list) and its scorer."""

    P: object
    scorer: object


def _with_rest(tasks: list, n: int, require: tuple) -> list:
    """The first n − 1 subtrees, and every later one of depth 1 together as one: the sets holding none
    of the first n − 1 children's members, i.e. the next child's ``exclude`` and the root's ``require``
    (its bound the least of theirs, its leaves their sum).  Subtrees of depth 2 are kept as they are."""
    if len(tasks) <= n or any(len(t[0]) != len(require) + 1 for t in tasks):
        return tasks
    rest = tasks[n - 1:]
    least = min(t[2] for t in rest)                       # a lower bound of the objective over their union
    return tasks[: n - 1] + [(tuple(require), rest[0][1], least, sum(t[3] for t in rest))]


def _batches(todo: list[int], n: int) -> list[list[int]]:
    """The subtrees dealt round robin into ``n`` batches (each mixes the strong first children and
    the weak later ones), in branching order within a batch."""
    n = max(1, min(n, len(todo)))
    return [todo[k::n] for k in range(n)]


def _batch(problem: _Problem, n_a: int, objective: str, settings: dict, subtrees, deadline, name: str,
           known) -> list[_Outcome]:
    """A batch of subtrees on a worker, one after the other, sharing the best set."""
    from distributed import Variable

    from ..threads import blas_threads

    shared = Variable(name)
    state = {"last": -np.inf, "seen": None}
    with blas_threads(1):
        return [_task(problem, n_a, objective, settings, i, req, exc, deadline, shared, state, known)
                for i, req, exc in subtrees]


def _task(problem: _Problem, n_a: int, objective: str, settings: dict, index: int, require, exclude, deadline,
          shared, state: dict, known) -> _Outcome:
    """One subtree: branch and bound on (require, exclude), reading and publishing the shared best
    set (``state``: when it was last read, and what was seen, for the batch)."""
    left = None if deadline is None else deadline - time.time()
    if left is not None and left <= 0:
        return _Outcome(index, None, np.inf, "time_limit", np.nan, 0, 0, 0, 0, started=False)
    state["last"] = -np.inf                      # every subtree starts from the shared best

    def share(inc) -> None:
        now = time.monotonic()
        if now - state["last"] < SHARE_SECONDS:
            return
        state["last"] = now
        try:
            got = shared.get(timeout=1)
        except Exception:                      # noqa: BLE001 - a slow scheduler: prune with what we have
            return
        if got is not None and tuple(got) != state["seen"]:
            state["seen"] = tuple(got)
            inc.offer_outside(np.array([got], dtype=np.int64))
        if inc.best_set is not None and inc.best_v < inc.outside_v:
            try:
                shared.set(list(inc.best_set))
            except Exception:                  # noqa: BLE001
                pass

    opts = BnBOptions(time_limit=left, warm_start=False, require=require, exclude=exclude, known=known,
                      near_optimal=settings["near_optimal"], near_optimal_max=settings["near_optimal_max"],
                      metric=settings["metric"], branching=settings["branching"], on_tick=share, progress_every=0.0)
    r = branch_and_bound(problem.P, n_a, objective, opts, scorer=problem.scorer)
    near = tuple(tuple(int(x) for x in row) for row in r.near.sets) if r.near is not None else ()
    return _Outcome(index, r.best_set, float(r.best_value), r.status, float(r.bound), r.nodes, r.pruned, r.scored,
                    r.n_new, near, r.near is not None and not r.near_complete and r.proven)


def _combine(tasks, done: dict[int, _Outcome], best: _Best, objective: str, opts: BnBOptions, scorer, total: int,
             elapsed: float, branching: str) -> BnBResult:
    """The tasks' outcomes as one :class:`BnBResult` (module docstring)."""
    proven = len(done) == len(tasks) and all(o.status == "proven_optimal" for o in done.values())
    bounds = [best.value]
    for i, t in enumerate(tasks):
        o = done.get(i)
        if o is None or not o.started:
            bounds.append(t[2])                          # never searched: its root bound
        elif o.status != "proven_optimal":
            bounds.append(o.bound)
    bound = best.value if proven else float(min(bounds))
    gap = 0.0 if proven else as_objective(objective).gap(best.value, bound)
    near, complete = None, False
    if opts.near_optimal is not None:
        near, complete = _near(done, best, objective, opts, scorer, proven)
    outs = list(done.values())
    return BnBResult(objective, best.set, best.value, bound, "proven_optimal" if proven else "time_limit", float(gap),
                     sum(o.nodes for o in outs), sum(o.pruned for o in outs), sum(o.scored for o in outs), total,
                     elapsed, best.row, None, np.inf, sum(o.n_new for o in outs), near, complete, branching)


def _near(done: dict[int, _Outcome], best: _Best, objective: str, opts: BnBOptions, scorer, proven: bool):
    """The union of the tasks' catalogues, in the final band, best first, capped."""
    from .near import NearCatalogue

    cat = NearCatalogue(objective, opts.near_optimal, opts.near_optimal_max)
    rows = [r for o in done.values() for r in o.near]
    n_a = scorer.n_a
    s = scorer(np.array(sorted(set(rows)), dtype=np.int64).reshape(-1, n_a)) if rows else empty_scores(n_a)
    cat.add(concat(None, s), as_objective(objective).values(s), best.value)
    overflow = cat.overflow or any(o.near_overflow for o in done.values())
    return cat.sets(), proven and not overflow


def _progress(done: dict[int, _Outcome], total: int, best: _Best, t0: float) -> BnBProgress:
    outs = list(done.values())
    return BnBProgress(sum(o.nodes for o in outs), sum(o.pruned for o in outs), sum(o.scored for o in outs), total,
                       best.value, time.perf_counter() - t0)


# -- checkpoint ------------------------------------------------------------------------------------
def _fingerprint(P, n_a: int, objective: str, opts: BnBOptions, tasks) -> str:
    """Hash of what determines the tasks' outcomes (:func:`cmsoc.engine.checkpoint.fingerprint`): every
    model's participation (rounded), n_a, the objective, require/exclude, the catalogue's band and cap,
    the metric and the task list."""
    models = P if isinstance(P, (list, tuple)) else [P]
    return ck.fingerprint(ROUTE, *(np.asarray(b) for b in models),
                          (n_a, objective, sorted(opts.require), sorted(opts.exclude), opts.near_optimal,
                           opts.near_optimal_max, opts.metric),
                          [(t[0], t[1], t[3]) for t in tasks])


def _about(P, n_a: int, objective: str, opts: BnBOptions, tasks) -> dict:
    """The problem in words, for the message that refuses another problem's checkpoint."""
    models = P if isinstance(P, (list, tuple)) else [P]
    n_cand, n_m = np.shape(models[0])[:2] if np.ndim(models[0]) >= 2 else (len(models[0]), 0)
    return {"n_cand": int(n_cand), "n_m": int(n_m), "n_models": len(models), "n_a": n_a, "objective": objective,
            "require": sorted(int(x) for x in opts.require), "exclude": sorted(int(x) for x in opts.exclude),
            "n_tasks": len(tasks)}


def _save(path: Path, key: str, tasks, done: dict[int, _Outcome], about: dict | None = None) -> None:
    """The finished tasks' outcomes to ``path`` (:func:`cmsoc.engine.checkpoint.save`)."""
    ck.save(path, ROUTE, key, {"n_tasks": len(tasks), "done": [done[i].to_json() for i in sorted(done)]},
            problem=about)


def _resumed(path: Path | None, resume: bool, key: str, tasks, scorer, objective: str,
             about: dict) -> dict[int, _Outcome]:
    """The tasks of the checkpoint when resuming (none else); the checkpoint's path checked."""
    if path is None:
        return {}
    ck.check_folder(path, resume, ROUTE)
    if resume and (path.exists() or path.is_symlink()):
        return _load(path, key, tasks, scorer, objective, about)
    return {}


def _load(path: Path, key: str, tasks, scorer, objective: str, about: dict | None = None) -> dict[int, _Outcome]:
    """The finished tasks of ``path`` (InputError ``--resume`` naming the file when it is not an
    intact checkpoint of this problem, :func:`cmsoc.engine.checkpoint.load`, or its content is not
    consistent: :func:`_outcomes`)."""
    return ck.load(path, ROUTE, key, lambda c: _outcomes(c.payload, tasks, scorer, objective), about)


def _outcomes(payload: dict, tasks, scorer, objective: str) -> dict[int, _Outcome]:
    """The tasks' outcomes, each checked (:class:`~cmsoc.engine.checkpoint.Damaged` says what is wrong):
    readable, of the task list, no task twice, a known status, consistent (:func:`_consistent`)."""
    n_tasks, records = len(tasks), payload.get("done")
    if payload.get("n_tasks") != n_tasks:
        raise Damaged(f"it holds the outcomes of {payload.get('n_tasks')!r:.20} tasks, the problem has {n_tasks}")
    if not isinstance(records, list):
        raise Damaged("its list of finished tasks is not a list")
    try:
        outs = [_Outcome.of_json(d) for d in records]
    except (KeyError, TypeError, ValueError, OverflowError) as err:
        raise Damaged(f"a finished task's outcome cannot be read ({type(err).__name__}: {err})") from None
    ck.check_done([o.index for o in outs], n_tasks, "task")
    for o in outs:
        if o.status not in ("proven_optimal", "time_limit"):
            raise Damaged(f"task {o.index} has the status {o.status!r:.40}, not proven_optimal or time_limit")
        why = _consistent(o, tasks[o.index], scorer, objective)
        if why:
            raise Damaged(f"task {o.index} {why}")
    return {o.index: o for o in outs}


def _consistent(o: _Outcome, task, scorer, objective: str) -> str | None:
    """Why a task's stored outcome cannot be this subtree's (None when it can): counts below 0 or beyond
    the subtree's sets, a best set that is not n_a increasing candidates of the subtree, a best value that
    is not the set's own rescored value (:func:`cmsoc.engine.checkpoint.differs`), a bound above the best
    value."""
    require, exclude, _, leaves = task
    n, n_a = scorer.n_cand, scorer.n_a
    counts = {"nodes": o.nodes, "pruned": o.pruned, "scored": o.scored, "n_new": o.n_new}
    neg = [f"{k} {v}" for k, v in counts.items() if v < 0]
    if neg:
        return f"has negative counts ({', '.join(neg)})"
    if o.pruned + o.scored > leaves or o.n_new > o.scored:
        return (f"counts {o.pruned:,} pruned + {o.scored:,} scored ({o.n_new:,} new) sets, more than its "
                f"{leaves:,} sets")
    for s in ((o.best_set,) if o.best_set is not None else ()) + tuple(o.near):
        if len(s) != n_a or any(not 0 <= x < n for x in s) or any(b <= a for a, b in zip(s, s[1:])):
            return f"holds a set ({' '.join(map(str, s))}) that is not {n_a} increasing indices of the {n} candidates"
    if o.best_set is None:
        return None if o.best_value == np.inf else f"has a best value {o.best_value} without a best set"
    if not set(require) <= set(o.best_set) or set(exclude) & set(o.best_set):
        return f"has a best set ({' '.join(map(str, o.best_set))}) outside its subtree"
    mine = float(as_objective(objective).values(scorer(np.array([o.best_set], dtype=np.int64)))[0])
    if ck.differs(mine, o.best_value, floor=1.0):
        what = as_objective(objective).symbol
        return (f"stores {what} {o.best_value:.10g} for its best set {' '.join(map(str, o.best_set))}, whose {what} "
                f"is {mine:.10g}")
    if o.bound > mine * (1 + CHECKPOINT_RTOL) + CHECKPOINT_RTOL:
        return f"has a bound {o.bound:.10g} above its best value {mine:.10g}"
    return None
