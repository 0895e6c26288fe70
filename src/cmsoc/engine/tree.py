"""The one tree driver of branch and bound: it orders, prunes, counts and stops; a branching brings the rest.

Every certified search of cmsoc — κ and the score over actuator sets (:mod:`.volume`), log-det
D-optimal rows (:mod:`.dopt`), maximum-entropy sampling (:mod:`.mesp`) — is a tree whose nodes stand
for sets of leaves (candidate sets), each child of a node holding a disjoint part of its leaves.  What
differs between them is the *branching*: how a node splits, and the upper bound on every leaf below a
child.  What is the same is here.

A branching (duck-typed) has two methods:

* ``root(tree)`` → :class:`Children` of the root, or None when the root is resolved at once (its
  leaves scored or screened; counted through :meth:`Tree.count`);
* ``expand(tree, child)`` → :class:`Children` of an open child (``child`` = (children, i) handed back
  by the driver), or None when every leaf below it was scored or pruned by the branching itself.

An incumbent (duck-typed) says by ``admits(bounds)`` (elementwise on an array of bounds) whether a
subtree of that bound may still hold a better leaf; the branchings offer leaves to it themselves.

Values are "val": larger is better (κ: −ln κ; log det; entropy).

Search orders
-------------
* depth first (``best_first=False``): the children of a node in the order its branching lists them
  (``Children.order``), the first child's subtree searched whole before the second; a child is
  materialised only when visited, so a node with thousands of children costs one array of bounds;
* best first: the open child of the largest bound next (ties: the one created first), so the open
  bound only falls.  Beyond ``max_open`` open children, or ``max_bytes`` of the payload they keep
  (``Children.nbytes``), new children are searched depth first (the dive), which keeps at most
  depth × branching factor of them.

Pruning and counts.  A child the incumbent does not admit is pruned — when its parent is expanded
and, the incumbent having risen since, when it is visited — and its ``leaves`` are added to
``pruned``.  ``nodes`` counts expansions.  Every leaf of the space ends in ``pruned`` or ``scored``
once the search is complete (the branchings count the leaves they score or screen themselves).

Stopping.  :meth:`Tree.search` stops at a ``perf_counter`` deadline, at ``stop()`` or after
``node_limit`` expansions, checked before each expansion (after ``at_least`` expansions of the call),
and returns the open bound: the largest bound of a child not yet resolved — no unresolved leaf can
exceed it, so max(incumbent, open bound) bounds the whole space; −∞ when the tree is complete.  A
second call resumes where the first stopped.

Moving open children (the scale-out driver, :mod:`.scale_out`).  :meth:`Tree.export` takes every
open child out of the tree as groups — depth first: per expanded node, its :class:`Children` with
``order`` the children not yet visited (the node's data shared by them); best first: each open
child alone, ``data = [data[i]]`` (a best-first branching keeps child i's own data at
``data[i]``, as the cluster branching and MESP's do) — and :meth:`Tree.seed` starts another tree
(of a copy of the branching, on a worker) from such groups instead of the root.  Seeded groups are
pruned as new children are; ``elsewhere`` is the largest bound of children held outside the tree
(in tasks), counted in the open bound.  Neither changes a search that does not call them.
"""

from __future__ import annotations

import heapq
import time
from dataclasses import dataclass
from typing import Any, Callable

import numpy as np

__all__ = ["Children", "Tree", "leaf_sum"]


@dataclass(eq=False)
class Children:
    """The bounded children of one expanded node.

    ``bounds[i]`` bounds every leaf below child i (val); ``leaves[i]`` counts those leaves (int,
    or Python int in an object array when counts pass 2⁶³); ``data`` is the branching's, to make
    child i when it is visited; ``order`` the children in visiting order (None: index order);
    ``nbytes[i]`` the payload bytes child i keeps while open (best first's budget).
    """

    bounds: np.ndarray
    leaves: Any
    data: Any = None
    order: np.ndarray | None = None
    nbytes: Any = 0
    live: np.ndarray | None = None      # set by the driver: the admitted children, in visiting order
    pos: int = 0                        # depth first: the next of ``live`` to visit


def leaf_sum(leaves, idx) -> int:
    """The leaves of children ``idx`` as a Python int: counts of int64 arrays summed in int64 only
    where the sum cannot pass 2⁶³ (past 1,999 candidates at n_a = 8 the cluster tree's counts mix
    int64 and Python ints: an int64 running total overflowed, OverflowError)."""
    a = np.asarray(leaves)[idx]
    if a.dtype != object and len(a) and int(a.max()) < (2 ** 63 - 1) // len(a):
        return int(a.sum())
    return sum(int(x) for x in a)


class Tree:
    """Branch and bound over ``branching``'s tree, leaves offered to ``incumbent`` (module docstring).

    Parameters
    ----------
    branching : object
        With ``root(tree)`` and ``expand(tree, (children, i))``, each returning :class:`Children` or None.
    incumbent : object
        With ``admits(bounds)``: elementwise, whether a subtree of that bound may hold a better leaf.
    best_first : bool
        Best first (with the depth-first dive beyond the budget) instead of depth first.
    max_open, max_bytes : int
        Best first's budget of open children and of their payload bytes.
    tick : callable, optional
        Called after every expansion (progress reports).
    """

    def __init__(self, branching, incumbent, *, best_first: bool = False, max_open: int = 200_000,
                 max_bytes: int = 256 << 20, tick: Callable[[], None] | None = None):
        self.branching, self.incumbent, self.best_first = branching, incumbent, best_first
        self.max_open, self.max_bytes, self.tick = max_open, max_bytes, tick
        self.nodes = 0
        self.pruned = 0
        self.scored = 0
        self._stack: list = []       # depth first: expanded Children with children left to visit
        self._heap: list = []        # best first: (−bound, sequence, children, i, nbytes)
        self._dive: list = []        # best first beyond the budget, searched depth first: the same entries
        self._seq = 0
        self._bytes = 0
        self._last = None            # best first: the entry _next took, and whether from the dive
        self._started = False
        self.elsewhere = -np.inf     # the largest bound of open children held outside the tree (scale-out)

    def count(self, scored: int = 0, pruned: int = 0) -> None:
        """Leaves a branching scored or screened out itself."""
        self.scored += scored
        self.pruned += pruned

    def open_bound(self) -> float:
        """The largest bound (val) of a child still open: −∞ once complete (∞ before the search)."""
        if not self._started:
            return np.inf
        best = float(self.elsewhere)
        for ch in self._stack:
            rest = ch.live[ch.pos:]
            if len(rest):
                best = max(best, float(np.max(ch.bounds[rest])))
        for entry in self._dive:
            best = max(best, -entry[0])
        if self._heap:
            best = max(best, -self._heap[0][0])
        return best

    def search(self, deadline: float | None = None, *, stop: Callable[[], bool] | None = None,
               node_limit: int | None = None, at_least: int = 0) -> float:
        """Search until complete, ``deadline`` (``perf_counter``), ``stop()`` or ``node_limit``
        expansions (checked before each expansion, once ``at_least`` were made in this call);
        the open bound (val), −∞ when complete.  Called again, it resumes."""
        if not self._started:
            self._started = True
            self._add(self.branching.root(self))
        done = 0
        while True:
            nxt = self._next()
            if nxt is None:
                return -np.inf
            if done >= at_least and self._stopping(deadline, stop, node_limit):
                self._put_back(nxt)
                return self.open_bound()
            done += 1
            self.nodes += 1
            self._add(self.branching.expand(self, nxt))
            if self.tick:
                self.tick()

    def n_open(self) -> int:
        """How many children are open (admitted, not yet expanded)."""
        return (sum(len(ch.live) - ch.pos for ch in self._stack) + len(self._heap) + len(self._dive))

    def export(self) -> list[Children]:
        """Every open child taken out of the tree, as groups (module docstring), best bounds first for
        best first, the next-visited first for depth first; the tree is left without open children."""
        groups = []
        for ch in reversed(self._stack):
            rest = ch.live[ch.pos:]
            if len(rest):
                groups.append(Children(ch.bounds, ch.leaves, ch.data, order=np.array(rest), nbytes=ch.nbytes))
        entries = sorted(self._heap) + sorted(self._dive)
        for _, _, ch, i, nb in entries:
            groups.append(Children(ch.bounds[i:i + 1].copy(), np.asarray(ch.leaves)[i:i + 1].copy(), [ch.data[i]],
                                   nbytes=np.array([nb])))
        self._stack, self._heap, self._dive, self._bytes = [], [], [], 0
        self._started = True
        return groups

    def seed(self, groups: list[Children]) -> None:
        """Start from these open children (groups of :meth:`export`, the first searched first depth
        first) instead of the branching's root; they are pruned as new children are."""
        self._started = True
        for ch in (reversed(groups) if not self.best_first else groups):
            self._add(ch)

    # -- internals ------------------------------------------------------------------------------------
    def _stopping(self, deadline, stop, node_limit) -> bool:
        return ((deadline is not None and time.perf_counter() > deadline) or (stop is not None and stop())
                or (node_limit is not None and self.nodes >= node_limit))

    def _add(self, ch: Children | None) -> None:
        """Prune the new children the incumbent does not admit; keep the rest open."""
        if ch is None:
            return
        bounds = np.asarray(ch.bounds, dtype=float)
        ch.bounds = bounds
        order = np.arange(len(bounds)) if ch.order is None else np.asarray(ch.order, dtype=np.int64)
        keep = np.asarray(self.incumbent.admits(bounds[order]), dtype=bool)
        leaves = ch.leaves
        if not keep.all():
            self.pruned += leaf_sum(leaves, order[~keep])
        ch.live = order[keep]
        ch.pos = 0
        if not len(ch.live):
            return
        if not self.best_first:
            self._stack.append(ch)
            return
        nbytes = np.broadcast_to(np.asarray(ch.nbytes), bounds.shape)
        for i in ch.live:
            self._seq += 1
            self._bytes += int(nbytes[i])
            entry = (-float(bounds[i]), self._seq, ch, int(i), int(nbytes[i]))
            if len(self._heap) + len(self._dive) < self.max_open and self._bytes < self.max_bytes:
                heapq.heappush(self._heap, entry)
            else:
                self._dive.append(entry)

    def _next(self):
        """The next open child the incumbent admits, as (children, i); None when none is left."""
        while True:
            if not self.best_first:
                while self._stack and self._stack[-1].pos >= len(self._stack[-1].live):
                    self._stack.pop()
                if not self._stack:
                    return None
                ch = self._stack[-1]
                i = int(ch.live[ch.pos])
                ch.pos += 1
            else:
                if not (self._heap or self._dive):
                    return None
                dive = bool(self._dive)
                entry = self._dive.pop() if dive else heapq.heappop(self._heap)
                ch, i = entry[2], entry[3]
                self._bytes -= entry[4]
                self._last = (entry, dive)
            if self.incumbent.admits(ch.bounds[i]):
                return ch, i
            self.pruned += int(ch.leaves[i])

    def _put_back(self, nxt) -> None:
        ch, i = nxt
        if not self.best_first:
            ch.pos -= 1
            return
        entry, dive = self._last
        self._bytes += entry[4]
        if dive:
            self._dive.append(entry)
        else:
            heapq.heappush(self._heap, entry)
