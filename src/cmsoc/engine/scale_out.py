"""Branch and bound that scales out: the tree the in-process search builds, its open children as tasks.

Any search of the tree driver (:mod:`.tree`) — cluster and member branching for κ and the score,
maximum-entropy sampling — runs here on a Dask cluster the caller provides, and gives the result the
in-process search gives: the same best set and value, bit for bit.

Partition.  The driver's own tree is searched in-process first: for ``probe`` seconds at least, and
until ``per_worker`` × workers children are open.  A tree that closes by then is the answer, and no
cluster is started (``connect`` is never called).  Otherwise its open children are taken out
(:meth:`.tree.Tree.export`) into the driver's queue, largest bound first, and handed out as tasks:
a task is a few groups of open children (about 1/(2 × workers) of the queue, a depth-first group
of many children split into pieces); its worker seeds a tree of its own with them
(:meth:`.tree.Tree.seed`) and searches it for a time slice of ``slice_seconds``; what is still open
then comes back to the driver and is queued again (re-splitting: a large subtree is spread over
every worker slice by slice; work is never lost, only moved).  About two tasks per worker are in
flight, so a worker never waits for the driver.

What travels.  The problem — the branching with its arrays, and what a worker needs to build an
incumbent — is a ``part`` (:class:`Part`, picklable) scattered once to every worker; per task only
the groups (a node's small description: the cluster branching's intervals and float32 weights, a
member node's projected candidates, MESP's index sets and relaxation point) and the best solution
known travel, and back the open groups, the counts and the task's best.

The shared incumbent and bound.  Each task starts from the best solution the driver knows
(``host.best()``: it prunes with it, it is never the task's result); the driver folds in every
task's best as it comes (``host.absorb``), and prunes its queue with it.  A new best reaches the
running tasks at their next slice.  The bound: every open child is in the driver's queue or in a
task, so the largest bound among them (:attr:`.tree.Tree.elsewhere` while tasks run) bounds every
unresolved leaf, as in-process.  When every task closed, the tree is complete; the node, pruned and
scored counts of the tasks add up in the driver's tree (pruned + scored = the size of the space).

Result identity.  The value found equals the in-process one because both equal the best leaf: every
leaf that could be within rounding of the optimum is scored by whichever task holds it (the
incumbent's margins), and the driver keeps the best with the in-process tie rule.
"""

from __future__ import annotations

import heapq
import math
import pickle
import time
from dataclasses import dataclass, field
from typing import Any, Callable, ContextManager, Protocol

import numpy as np

from .tree import Children, Tree, leaf_sum

__all__ = ["Part", "Host", "ScaleOut", "SliceOut", "ScaleOutStats", "tune_malloc"]

PROBE_SECONDS = 0.5       # in-process first: problems this short never start a cluster
PER_WORKER = 8            # open children per worker before the frontier is handed out
SLICE_SECONDS = 2.0       # a task's time slice: then its open children come back to be re-split
IN_FLIGHT = 2             # tasks per worker submitted at once (one running, one waiting)


class Part(Protocol):
    """The problem as shipped to the workers (picklable; scattered once)."""

    def task(self) -> tuple[Any, Any]:
        """A branching and a fresh incumbent for one task (sharing the part's arrays)."""

    def prime(self, incumbent, best) -> None:
        """Give the task's incumbent the best solution known (for pruning only)."""

    def harvest(self, branching, incumbent) -> Any:
        """What the driver needs of a finished slice: its best solution, its own counters."""


class Host(Protocol):
    """The driver's side of the problem."""

    def best(self) -> Any:
        """The best solution known, as :meth:`Part.prime` takes it."""

    def absorb(self, found) -> None:
        """Fold a slice's :meth:`Part.harvest` into the driver's incumbent and counters."""


@dataclass(frozen=True)
class SliceOut:
    """What one task sends back: its tree's counts, its harvest, the groups still open."""

    nodes: int
    pruned: int
    scored: int
    found: Any
    open: list
    seconds: float


@dataclass
class ScaleOutStats:
    """How a scale-out ran: in-process only, or the tasks, their sizes and the cluster's start."""

    in_process: bool = True
    workers: int = 0
    tasks: int = 0
    frontier: int = 0                 # open children handed out at first
    start_seconds: float = 0.0        # the cluster's start (connect)
    task_bytes: list = field(default_factory=list)     # pickled size of each task's groups
    back_bytes: list = field(default_factory=list)     # pickled size of each task's returned groups
    part_bytes: int = 0               # the part, scattered once
    tasks_seconds: float = 0.0        # from the first task submitted to the last one back
    busy_seconds: float = 0.0         # the tasks' own time on the workers, summed
    returned: int = 0                 # groups of open children that tasks sent back (re-split)


class ScaleOut:
    """The scale-out search of a tree: ``run(tree, deadline)`` in place of ``tree.search(deadline)``.

    Parameters
    ----------
    connect : callable
        ``connect()`` → a context manager yielding a ``distributed.Client`` (called only when the
        tree does not close within the probe).
    part_of : callable
        ``part_of(tree)`` → (:class:`Part`, :class:`Host`) of the tree, after the probe.
    workers : int
        The workers expected (the frontier's size and the tasks in flight scale with it; the
        client's own count is used once connected).
    probe, per_worker, slice_seconds : float, int, float
        The in-process probe (None: ``PROBE_SECONDS``), the frontier per worker, a task's time slice
        (module docstring).
    measure : bool
        Record the pickled size of every task's groups and of what came back (``stats``).
    result : callable, optional
        ``result(future)`` → a finished task's value (default ``future.result()``; the caller's
        may turn a worker's failure into its own error).
    """

    def __init__(self, connect: Callable[[], ContextManager], part_of: Callable | None = None, *, workers: int = 2,
                 probe: float | None = None, per_worker: int = PER_WORKER, slice_seconds: float = SLICE_SECONDS,
                 measure: bool = False, result: Callable | None = None):
        self.connect, self.part_of, self.workers = connect, part_of, max(int(workers), 1)
        self.result = result or (lambda fut: fut.result())
        self.probe = PROBE_SECONDS if probe is None else probe          # read at run time (tests may set it)
        self.per_worker, self.slice_seconds, self.measure = per_worker, slice_seconds, measure
        self.stats = ScaleOutStats()

    def run(self, tree: Tree, deadline: float | None = None, stop: Callable[[], bool] | None = None) -> float:
        """Search ``tree`` (its branching and incumbent the driver's) to completion, the ``deadline``
        (``perf_counter``) or ``stop()``; the open bound as :meth:`.tree.Tree.search` returns it.
        After the probe the cluster starts in a thread while the driver's tree grows on."""
        self.stats = ScaleOutStats()
        until = time.perf_counter() + self.probe
        halt = (lambda: False) if stop is None else stop
        ob = tree.search(deadline, stop=lambda: time.perf_counter() >= until or halt())
        if ob == -np.inf or _past(deadline) or halt():
            return ob
        want = self.per_worker * self.workers
        with _Starting(self.connect) as starting:
            ob = tree.search(deadline, stop=lambda: (starting.ready() and (starting.error is not None
                                                                           or tree.n_open() >= want)) or halt())
            client = starting.client()
            self.stats.start_seconds = starting.seconds
            if ob == -np.inf or _past(deadline) or halt():
                return ob
            part, host = self.part_of(tree)
            queue = _Queue(tree)
            for g in tree.export():
                queue.push(g)
            self.stats.frontier = queue.children
            t0 = time.perf_counter()
            ob = self._tasks(client, tree, part, host, queue, deadline, stop)
            self.stats.tasks_seconds = time.perf_counter() - t0
            return ob

    def _tasks(self, client, tree: Tree, part, host, queue: _Queue, deadline, stop) -> float:
        """The queue's children as tasks until none is open, the deadline or ``stop()``."""
        from distributed import as_completed

        n = len(client.scheduler_info().get("workers", {})) or self.workers
        self.stats.workers, self.stats.in_process = n, False
        if self.measure:
            self.stats.part_bytes = len(pickle.dumps(part))
        remote = client.scatter(part, broadcast=True, hash=False)
        settings = {"best_first": tree.best_first, "max_open": tree.max_open, "max_bytes": tree.max_bytes}
        flying: dict = {}
        done = as_completed([], loop=client.loop)

        def refill() -> None:
            halt = _past(deadline) or (stop is not None and stop())
            while not halt and queue.children and len(flying) < IN_FLIGHT * n:
                groups = queue.take(max(1, math.ceil(queue.children / (IN_FLIGHT * n))))
                if not groups:
                    break
                if self.measure:
                    self.stats.task_bytes.append(len(pickle.dumps(groups)))
                end = None if deadline is None else time.time() + (deadline - time.perf_counter())
                fut = client.submit(_slice, remote, groups, host.best(), self.slice_seconds, end, settings,
                                    pure=False)
                flying[fut] = max(float(np.max(g.bounds[g.order])) for g in groups)
                done.add(fut)
                self.stats.tasks += 1
            tree.elsewhere = max(list(flying.values()) + [queue.bound()])

        refill()
        for fut in done:
            del flying[fut]
            out = self.result(fut)
            fut.release()
            self._absorb(tree, host, queue, out)
            refill()
            if tree.tick:
                tree.tick()
        tree.elsewhere = queue.bound()          # stopped: what is still queued stays open
        return tree.elsewhere

    def _absorb(self, tree: Tree, host, queue: _Queue, out: SliceOut) -> None:
        self.stats.busy_seconds += out.seconds
        tree.nodes += out.nodes
        tree.pruned += out.pruned
        tree.scored += out.scored
        host.absorb(out.found)
        if self.measure:
            self.stats.back_bytes.append(len(pickle.dumps(out.open)))
        self.stats.returned += len(out.open)
        for g in out.open:
            queue.push(g)


class _Starting:
    """``connect()``'s context entered in a thread (the cluster's start overlaps the driver's search);
    left, with the block's exception, where the block ends."""

    def __init__(self, connect):
        import threading

        self.cm = self.value = self.error = None
        self.seconds = 0.0
        self.done = threading.Event()
        self.thread = threading.Thread(target=self._enter, args=(connect,), name="cmsoc-dask-start", daemon=True)
        self.thread.start()

    def _enter(self, connect) -> None:
        t0 = time.perf_counter()
        try:
            cm = connect()
            self.value = cm.__enter__()
            self.cm = cm
        except BaseException as err:            # noqa: BLE001 - raised in the caller's thread by client()
            self.error = err
        finally:
            self.seconds = time.perf_counter() - t0
            self.done.set()

    def ready(self) -> bool:
        return self.done.is_set()

    def client(self):
        self.thread.join()
        if self.error is not None:
            raise self.error
        return self.value

    def __enter__(self) -> _Starting:
        return self

    def __exit__(self, *exc):
        self.thread.join()
        return self.cm.__exit__(*exc) if self.cm is not None else False


def _past(deadline) -> bool:
    return deadline is not None and time.perf_counter() > deadline


class _Queue:
    """The driver's open children: groups by their largest bound (ties: the oldest), pruned with the
    driver's incumbent when taken (their leaves counted in the driver's tree)."""

    def __init__(self, tree: Tree):
        self.tree, self.heap, self.seq, self.children = tree, [], 0, 0

    def push(self, g: Children) -> None:
        order = np.arange(len(g.bounds)) if g.order is None else np.asarray(g.order, dtype=np.int64)
        if not len(order):
            return
        g.order = order
        self.seq += 1
        self.children += len(order)
        heapq.heappush(self.heap, (-float(np.max(g.bounds[order])), self.seq, g))

    def bound(self) -> float:
        return -self.heap[0][0] if self.heap else -np.inf

    def take(self, n: int) -> list[Children]:
        """Groups of about ``n`` admitted children from the top (a larger group split)."""
        out, got = [], 0
        while self.heap and got < n:
            _, _, g = heapq.heappop(self.heap)
            self.children -= len(g.order)
            g = self._admitted(g)
            if g is None:
                continue
            if got + len(g.order) > n and len(g.order) > 1:
                k = max(n - got, 1)
                rest = Children(g.bounds, g.leaves, g.data, order=g.order[k:], nbytes=g.nbytes)
                g = Children(g.bounds, g.leaves, g.data, order=g.order[:k], nbytes=g.nbytes)
                self.push(rest)
            out.append(g)
            got += len(g.order)
        return out

    def _admitted(self, g: Children) -> Children | None:
        keep = np.asarray(self.tree.incumbent.admits(g.bounds[g.order]), dtype=bool)
        if not keep.all():
            self.tree.pruned += leaf_sum(g.leaves, g.order[~keep])
            if not keep.any():
                return None
            g = Children(g.bounds, g.leaves, g.data, order=g.order[keep], nbytes=g.nbytes)
        return g




_MALLOC_TUNED = False


def tune_malloc() -> None:
    """On a worker, glibc only, once per process: arrays < 32 MiB from the heap, trimmed beyond 64 MiB
    free (the nanny's MALLOC_TRIM_THRESHOLD_=65536 makes every block's arrays fresh mmaps: 3× slower)."""
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return
    _MALLOC_TUNED = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 32 << 20)             # M_MMAP_THRESHOLD
        libc.mallopt(-1, 64 << 20)             # M_TRIM_THRESHOLD
    except (OSError, AttributeError):          # not glibc: keep the allocator's defaults
        pass


def _slice(part, groups: list, best, seconds: float, end: float | None, settings: dict) -> SliceOut:
    """One task on a worker: a tree seeded with ``groups``, searched for ``seconds`` (or to the wall
    clock's ``end``), with the incumbent primed with ``best``; what is left open comes back."""
    from ..threads import blas_threads

    tune_malloc()
    t0 = time.perf_counter()
    stop_at = t0 + seconds if end is None else min(t0 + seconds, t0 + (end - time.time()))
    branching, inc = part.task()
    part.prime(inc, best)
    tree = Tree(branching, inc, **settings)
    with blas_threads(1):
        tree.seed(groups)
        ob = tree.search(stop_at, at_least=1)
    left = tree.export() if ob > -np.inf else []
    return SliceOut(tree.nodes, int(tree.pruned), int(tree.scored), part.harvest(branching, inc), left,
                    time.perf_counter() - t0)
