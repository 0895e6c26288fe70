"""Bundles, regions and spacing: rules on the sets every engine searches, with proofs.

Problem.  The rows 0 … n−1 are the candidates (sensor DOFs, actuators).  The rules are

* **units** — a partition of the rows: a *group* is chosen or dropped as a whole (a triaxial
  accelerometer, a collocated actuator pair), every other row is a unit of its own; a set is a
  union of units, and its size k counts rows;
* **regions** — row sets R_j with a count: |S ∩ R_j| ≤ max_j, or = exact_j;
* **spacing** — two rows of different units closer than ``min_distance`` are never both chosen
  (a conflict graph on the units; rows of one unit may share a point: a triaxial sensor).

A set obeying them is *admissible* (:meth:`Rules.admissible`).  Every objective of the engine
(log det, κ, the score, entropy) is searched over the admissible sets by one branching (below) on
the tree driver (:mod:`.tree`), by enumeration (:func:`admissible_sets`) or by unit swaps
(:func:`unit_swaps`, no proof).

Bounds.  Every node bound of the engine is, at its certificate, a nondecreasing function of a sum
over the set's free rows:

    val(F ∪ R) ≤ φ(Σ_{i∈R} g_i)  for every completion R,

— D-optimality: base + Σ ℓ_i (the tangent of log det at X, :mod:`.dopt`); DDFact:
Γ_s(X) + s log(Σ g_i / s) (:mod:`.bounds`); linx: base + Σ g_i; the volume bounds of κ and the
score: ln vol(F) + Σ ln ‖Π_F w_i‖ (:mod:`.volume_bounds`).  Without rules the engines bound the sum
by the r largest g_i, T(g).  Over admissible completions the sum is at most

    T_U(g) = max { Σ_u x_u G_u : Σ_u x_u s_u = r, x ∈ {0, 1} },   G_u = Σ_{i∈u} g_i,

the free units u of s_u rows — a knapsack with few distinct sizes, solved exactly: within a size
class the best t units are the t largest G_u (prefix sums), and the classes are combined by a
max-plus convolution over the row count (:meth:`Rules.top`).  Regions and spacing are left out of
T_U — a relaxation, so still an upper bound — and enforced by the branching instead.  T_U ≤ T (a
union of units is one of the r-subsets), so a bound is never weaker than without rules, and
bundles make it stronger: a triaxial sensor cannot take its best axis alone.

Branching.  A node is (F, A, r): the chosen units F, the units A still free (in the order of their
weight G_u at the root, largest first), r rows still to choose.  It branches on the first unit u
of A: child *in* (u joins F; the units in conflict with u leave A, and so do the other units of a
region that u fills to its count) and child *out* (u leaves A).  A node whose exact regions can
no longer be met (too few free rows left in them) holds no admissible set.  A node of at most
``leaf_limit`` completions is enumerated: every completion checked against the rules and the
admissible ones scored in one batch.  Depth first, child *in* first.

Counting.  The space is the unions of units of r rows holding the required ones (regions and
spacing not applied): :meth:`Rules.count` (the coefficient of x^r in Π_u (1 + x^{s_u})).  Every
such set ends scored (admissible and evaluated) or pruned — by a bound, or *screened* by the rules
(a unit dropped from A by a conflict or a full region, an exact region out of reach, an
enumerated completion that breaks a rule): ``pruned + scored == total`` when the search completes;
``screened`` counts the sets the rules removed.

Pruning and ties.  A subtree is pruned when its bound is below the incumbent's value less
``ROUND_MARGIN``·max(1, |value|), so every set within rounding of the optimum is scored; among
equal values the lexicographically smallest set (sorted rows) is kept, as enumeration keeps it.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from functools import cached_property
from typing import Iterable, Iterator, Protocol

import numpy as np

from .subsets import combination_chunks, subsets
from .tree import Children, Tree

__all__ = ["Region", "Rules", "RuleIncumbent", "RuleObjective", "RuleResult", "admissible_sets", "greedy_start",
           "root_order", "search_rules", "space_of", "unit_swaps"]

ROUND_MARGIN = 1e-9      # prune below the incumbent less this × max(1, |value|) [val]: rounding ties are scored
LEAF_LIMIT = 2_000       # a node with at most this many completions is enumerated (one batch)
CHUNK = 1 << 15          # sets per batch of the enumeration
SWAP_STEPS = 100         # unit swaps of the local search at most


@dataclass(frozen=True)
class Region:
    """A count limit on the rows ``rows``: at most ``count`` chosen (``exact``: exactly ``count``)."""

    name: str
    rows: tuple[int, ...]
    count: int
    exact: bool = False


class RuleObjective(Protocol):
    """What :func:`search_rules` needs of an objective ("val": larger is better).

    ``values(sets)``: the val of each row set (N, k), sorted rows; −inf for a set that cannot be
    chosen (singular, degenerate).  ``bound(fixed, free, r, top, need)``: (ub, g) — ub ≥
    val(fixed ∪ R) for every R ⊆ free of r rows whose sum bound ``top(g')`` the caller solves
    (``top`` maps per-row weights over ``free`` to the largest admissible sum, module docstring),
    and g the per-row weights of ``free`` used for the unit order (None when not separable);
    ``need`` the pruning threshold (a bound below it prunes: a cheaper bound may be returned then),
    ``units`` how many units at least are still to choose (a costly bound may not pay for few).
    """

    def values(self, sets: np.ndarray) -> np.ndarray: ...

    def bound(self, fixed: np.ndarray, free: np.ndarray, r: int, top, need: float = -math.inf,
              units: int = 0) -> tuple[float, np.ndarray | None]: ...


@dataclass(frozen=True, eq=False)
class Rules:
    """The units (groups), regions and conflicts of ``n`` rows (module docstring).

    Build it with :meth:`of`; the fields are derived: ``unit_of[i]`` the unit of row i, ``units``
    the rows of each unit (ascending, units ordered by their first row), ``sizes``, ``region_of``
    (regions × rows, bool), ``conflict`` (units × units, bool; None without spacing).
    """

    n: int
    unit_of: np.ndarray
    units: tuple[np.ndarray, ...]
    sizes: np.ndarray
    regions: tuple[Region, ...] = ()
    region_of: np.ndarray | None = None
    conflict: np.ndarray | None = None

    @classmethod
    def of(cls, n: int, groups: Iterable[Iterable[int]] = (), regions: Iterable[Region] = (),
           min_distance: float | None = None, coordinates=None) -> Rules:
        """The rules of ``n`` rows: ``groups`` (disjoint row lists; the other rows alone),
        ``regions`` (:class:`Region`), and, with ``min_distance`` > 0, the conflicts of rows whose
        ``coordinates`` (n × d) are closer than it.  Checked: ValueError naming what is wrong."""
        unit_of = np.full(n, -1, dtype=np.int64)
        lists = []
        for g, rows in enumerate(groups):
            rows = sorted({int(i) for i in rows})
            if not rows:
                raise ValueError(f"group {g} is empty")
            for i in rows:
                if not 0 <= i < n:
                    raise ValueError(f"group {g}: row {i} out of range 0..{n - 1}")
                if unit_of[i] >= 0:
                    raise ValueError(f"row {i} is in two groups")
                unit_of[i] = 0
            lists.append(rows)
        lists += [[i] for i in range(n) if unit_of[i] < 0]
        lists.sort(key=lambda u: u[0])
        units = tuple(np.array(u, dtype=np.int64) for u in lists)
        for j, u in enumerate(units):
            unit_of[u] = j
        regs = tuple(regions)
        region_of = np.zeros((len(regs), n), dtype=bool)
        for j, reg in enumerate(regs):
            for i in reg.rows:
                if not 0 <= i < n:
                    raise ValueError(f"region {reg.name!r}: row {i} out of range 0..{n - 1}")
            region_of[j, list(reg.rows)] = True
            if reg.count < 0:
                raise ValueError(f"region {reg.name!r}: the count must be ≥ 0, got {reg.count}")
        conflict = _conflicts(units, unit_of, min_distance, coordinates, n)
        return cls(n, unit_of, units, np.array([len(u) for u in units], dtype=np.int64), regs,
                   region_of if regs else None, conflict)

    @cached_property
    def table(self) -> np.ndarray:
        """Units × largest size: the rows of each unit, padded with −1."""
        t = np.full((len(self.units), int(self.sizes.max(initial=1))), -1, dtype=np.int64)
        for j, u in enumerate(self.units):
            t[j, :len(u)] = u
        return t

    @property
    def binding(self) -> str:
        """The rule to name when no set obeys them all: ``min_distance``, else ``regions``, else ``groups``."""
        return "min_distance" if self.conflict is not None else "regions" if self.regions else "groups"

    @property
    def trivial(self) -> bool:
        """No groups, regions or conflicts: every k-subset is admissible."""
        return len(self.units) == self.n and not self.regions and self.conflict is None

    def units_of_rows(self, rows: Iterable[int]) -> np.ndarray:
        """The units holding any of ``rows`` (ascending)."""
        rows = np.asarray(list(rows), dtype=np.int64)
        return np.unique(self.unit_of[rows]) if len(rows) else np.empty(0, dtype=np.int64)

    def rows_of(self, units) -> np.ndarray:
        """The rows of ``units``, ascending."""
        units = list(units)
        if not units:
            return np.empty(0, dtype=np.int64)
        return np.sort(np.concatenate([self.units[u] for u in units]))

    def admissible(self, sets: np.ndarray) -> np.ndarray:
        """Whether each row set (N, k) is a union of units obeying every region and conflict."""
        sets = np.asarray(sets, dtype=np.int64)
        N, k = sets.shape
        ok = np.ones(N, dtype=bool)
        if not N or not k:
            return ok if not self.regions else ok & self._regions_ok(sets)
        u = np.sort(self.unit_of[sets], axis=1)
        start = np.ones((N, k), dtype=bool)
        start[:, 1:] = u[:, 1:] != u[:, :-1]
        run = np.zeros((N, k), dtype=np.int64)              # the run length of each unit in its set
        idx = np.where(start, np.arange(k)[None, :], 0)
        np.maximum.accumulate(idx, axis=1, out=idx)
        ends = np.ones((N, k), dtype=bool)
        ends[:, :-1] = start[:, 1:]
        run[ends] = (np.arange(k)[None, :] - idx + 1)[ends]
        ok &= np.all(~ends | (run == self.sizes[u]), axis=1)
        if self.regions:
            ok &= self._regions_ok(sets)
        if self.conflict is not None:
            for a in range(k):
                ok &= ~np.any(self.conflict[u[:, a, None], u[:, a + 1:]], axis=1)
        return ok

    def _regions_ok(self, sets: np.ndarray) -> np.ndarray:
        counts = self.region_of[:, sets].sum(axis=2)        # regions × N
        ok = np.ones(len(sets), dtype=bool)
        for j, reg in enumerate(self.regions):
            ok &= counts[j] == reg.count if reg.exact else counts[j] <= reg.count
        return ok

    def count(self, units: np.ndarray, r: int) -> int:
        """Unions of ``units`` of exactly r rows (the regions and conflicts not applied): the
        coefficient of x^r in Π_u (1 + x^{s_u}), exact (Python int)."""
        if r < 0:
            return 0
        sizes = self.sizes[np.asarray(units, dtype=np.int64)]
        if not len(sizes) or (sizes == 1).all():
            return math.comb(len(sizes), r)
        poly = [1] + [0] * r
        for s, m in zip(*np.unique(sizes, return_counts=True)):
            s, m = int(s), int(m)
            terms = [(t * s, math.comb(m, t)) for t in range(min(m, r // s) + 1)]
            poly = [sum(poly[j - d] * c for d, c in terms if d <= j) for j in range(r + 1)]
        return poly[r]

    def top(self, units: np.ndarray, weights: np.ndarray, r: int) -> float:
        """T_U: the largest Σ of unit weights over unions of ``units`` of exactly r rows (module
        docstring); −inf when none has r rows."""
        units = np.asarray(units, dtype=np.int64)
        sizes = self.sizes[units]
        w = np.asarray(weights, dtype=float)
        if r == 0:
            return 0.0
        if (sizes == 1).all():
            if r > len(w):
                return -math.inf
            return float(np.partition(w, len(w) - r)[len(w) - r:].sum()) if r < len(w) else float(w.sum())
        best = np.full(r + 1, -np.inf)
        best[0] = 0.0
        for s in np.unique(sizes):
            s = int(s)
            g = np.sort(w[sizes == s])[::-1][: r // s]
            pref = np.concatenate([[0.0], np.cumsum(g)])
            new = np.full(r + 1, -np.inf)
            for t, p in enumerate(pref):
                d = t * s
                with np.errstate(invalid="ignore"):
                    new[d:] = np.maximum(new[d:], best[:r + 1 - d] + p)
            best = new
        return float(best[r])


def _conflicts(units, unit_of, min_distance, coordinates, n) -> np.ndarray | None:
    """Units × units: some rows of the two closer than ``min_distance`` (None: no spacing)."""
    if min_distance is None:
        return None
    d = float(min_distance)
    if not d > 0 or not math.isfinite(d):
        raise ValueError(f"min_distance must be a positive number, got {min_distance!r}")
    if coordinates is None:
        raise ValueError("min_distance needs the coordinates of the rows")
    X = np.asarray(coordinates, dtype=float)
    if X.ndim == 1:
        X = X[:, None]
    if X.shape[0] != n or not np.isfinite(X).all():
        raise ValueError(f"coordinates must be finite, one row per candidate ({n}), got shape {X.shape}")
    near = np.zeros((n, n), dtype=bool)
    for s in range(0, n, 2048):
        near[s:s + 2048] = ((X[s:s + 2048, None, :] - X[None, :, :]) ** 2).sum(-1) < d * d
    nu = len(units)
    conflict = np.zeros((nu, nu), dtype=bool)
    ii, jj = np.nonzero(near)
    conflict[unit_of[ii], unit_of[jj]] = True
    np.fill_diagonal(conflict, False)
    return conflict


# ------------------------------------------------------------------------------------ enumeration

def unit_subsets(sizes: np.ndarray, r: int, chunk: int = CHUNK) -> Iterator[np.ndarray]:
    """Every subset of positions 0 … len(sizes)−1 whose sizes sum to r, as arrays of positions
    (one width per batch), by size class: the product of the classes' subsets."""
    sizes = np.asarray(sizes, dtype=np.int64)
    classes = [(int(s), np.nonzero(sizes == s)[0]) for s in np.unique(sizes)]
    if not classes:
        if r == 0:
            yield np.empty((1, 0), dtype=np.int64)
        return
    for counts in _compositions([s for s, _ in classes], [len(p) for _, p in classes], r):
        *outer, last = [(p, t) for (_, p), t in zip(classes, counts)]
        heads = [np.empty((1, 0), dtype=np.int64)]
        for p, t in outer:
            heads = [np.hstack([h[np.repeat(np.arange(len(h)), len(sub))], p[np.tile(sub, (len(h), 1))]])
                     for h in heads for sub in [subsets(len(p), t)]]
        head = heads[0]
        p, t = last
        for tail in combination_chunks(len(p), t, max(1, chunk // max(len(head), 1))):
            yield np.hstack([head[np.repeat(np.arange(len(head)), len(tail))], p[np.tile(tail, (len(head), 1))]])


def _compositions(sizes: list, avail: list, r: int, i: int = 0):
    """Counts t_c ≤ avail_c with Σ t_c · sizes_c = r."""
    if i == len(sizes):
        if r == 0:
            yield []
        return
    s = sizes[i]
    for t in range(min(avail[i], r // s) + 1):
        for rest in _compositions(sizes, avail, r - t * s, i + 1):
            yield [t, *rest]


def admissible_sets(rules: Rules, k: int, require: Iterable[int] = (), exclude: Iterable[int] = (),
                    chunk: int = CHUNK) -> Iterator[tuple[np.ndarray, int]]:
    """Every admissible set of k rows holding ``require`` and none of ``exclude`` (each expanded to
    its whole units), in batches: (sets (N, k) sorted rows, sets of the batch the rules screened)."""
    fixed, free, r = space_of(rules, k, require, exclude)
    for rows in _expanded(rules, fixed, free, r, chunk):
        ok = rules.admissible(rows)
        yield rows[ok], int((~ok).sum())


def space_of(rules: Rules, k: int, require, exclude) -> tuple[np.ndarray, np.ndarray, int]:
    """(required units, free units, rows still to choose); ValueError when no set can exist."""
    req = rules.units_of_rows(require)
    exc = rules.units_of_rows(exclude)
    both = np.intersect1d(req, exc)
    if len(both):
        raise ValueError(f"rows {rules.rows_of(both).tolist()} are both required and excluded (whole groups)")
    r = int(k) - int(rules.sizes[req].sum())
    if r < 0:
        raise ValueError(f"the required rows (whole groups: {int(rules.sizes[req].sum())}) exceed k = {k}")
    free = np.setdiff1d(np.arange(len(rules.units)), np.union1d(req, exc))
    return req, free, r


# ------------------------------------------------------------------------------------ the search

@dataclass(frozen=True, eq=False)
class RuleResult:
    """Outcome of :func:`search_rules`: the best admissible set (None if none), its val, a bound on
    every admissible set's val, the status (``exhaustive`` | ``proven_optimal`` | ``time_limit``),
    the counts (module docstring: ``total`` = pruned + scored when complete), ``screened`` of them
    removed by the rules, and the wall time."""

    best_set: tuple[int, ...] | None
    value: float
    bound: float
    status: str
    nodes: int = 0
    pruned: int = 0
    scored: int = 0
    total: int = 0
    screened: int = 0
    elapsed: float = 0.0
    near: tuple = ()
    near_complete: bool = False


class RuleIncumbent:
    """The incumbent: the best val and its set (ties: the lexicographically smallest); with a
    ``band`` > 0 also every set scored within ``band`` of the best (at most ``keep`` of them)."""

    def __init__(self, band: float = 0.0, keep: int = 0):
        self.value, self.set = -math.inf, None
        self.band, self.keep = float(band), int(keep)
        self.near: dict = {}
        self.overflow = False

    def threshold(self) -> float:
        """The bound below which a subtree is pruned (−∞ before any set)."""
        v = self.value - self.band
        return v - ROUND_MARGIN * max(1.0, abs(v)) if math.isfinite(v) else -math.inf

    def admits(self, bounds):
        v = self.value - self.band
        return np.asarray(bounds) >= v - ROUND_MARGIN * max(1.0, abs(v)) if math.isfinite(v) else \
            np.asarray(bounds) > -np.inf

    def offer(self, sets: np.ndarray, vals: np.ndarray) -> None:
        if not len(sets):
            return
        top = float(np.max(vals))
        if self.band > 0:
            self._catalogue(sets, vals, max(top, self.value))
        if not top > -math.inf or top < self.value:
            return
        ties = sets[vals == top]
        cand = tuple(int(x) for x in ties[np.lexsort(ties.T[::-1])[0]])
        if top > self.value or cand < self.set:
            self.value, self.set = top, cand

    def _catalogue(self, sets, vals, best) -> None:
        floor = best - self.band
        for S, v in zip(sets[vals >= floor], vals[vals >= floor]):
            self.near[tuple(int(x) for x in S)] = float(v)
        if len(self.near) > 2 * max(self.keep, 1):
            self.near = {S: v for S, v in self.near.items() if v >= floor}
            if len(self.near) > self.keep:
                self.overflow = True
                self.near = dict(sorted(self.near.items(), key=lambda kv: (-kv[1], kv[0]))[:self.keep])

    def catalogue(self) -> list[tuple[tuple[int, ...], float]]:
        """The sets within the band of the final best, best first (ties by set), at most ``keep``."""
        floor = self.value - self.band
        out = sorted(((S, v) for S, v in self.near.items() if v >= floor), key=lambda kv: (-kv[1], kv[0]))
        if len(out) > self.keep:
            self.overflow = True
        return out[:self.keep]


@dataclass(eq=False)
class _Node:
    fixed: tuple            # chosen units
    free: np.ndarray        # free units, in the root's order
    r: int
    counts: np.ndarray      # rows chosen per region
    ub: float = math.inf


@dataclass(eq=False)
class RuleBranching:
    """Binary branching on units (module docstring) for the tree driver."""

    objective: RuleObjective
    rules: Rules
    best: RuleIncumbent
    root_node: _Node | None = None      # None: a scale-out task's branching (seeded with open nodes)
    leaf_limit: int = LEAF_LIMIT
    screened: int = 0

    def __post_init__(self):
        rules = self.rules
        self.caps = np.array([reg.count for reg in rules.regions], dtype=np.int64)
        self.exact = np.array([reg.exact for reg in rules.regions], dtype=bool)

    def root(self, tree: Tree) -> Children | None:
        node = self.root_node
        ub, g = self._bound(node)
        if g is not None and len(node.free):                # units by root weight per row, largest first
            G = np.bincount(self._positions(node), weights=g, minlength=len(node.free))
            node.free = node.free[np.argsort(-G / self.rules.sizes[node.free], kind="stable")]
        node.ub = ub
        return Children(np.array([ub]), [self.rules.count(node.free, node.r)], [node])

    def expand(self, tree: Tree, child) -> Children | None:
        ch, i = child
        node = ch.data[i]
        n_leaves = self.rules.count(node.free, node.r)
        if n_leaves <= self.leaf_limit or node.r == 0:
            self._enumerate(tree, node, n_leaves)
            return None
        u, rest = int(node.free[0]), node.free[1:]
        kids, bounds, leaves = [], [], []
        for kid in (self._inside(tree, node, u, rest), _Node(node.fixed, rest, node.r, node.counts)):
            if kid is None:
                continue
            n_kid = self.rules.count(kid.free, kid.r)
            if not n_kid or not self._reachable(kid):
                self._screen(tree, n_kid)
                continue
            kid.ub = min(node.ub, self._bound(kid)[0])
            kids.append(kid)
            bounds.append(kid.ub)
            leaves.append(n_kid)
        if not kids:
            return None
        return Children(np.array(bounds), np.array(leaves, dtype=object) if max(leaves) >= 2**62 else leaves, kids)

    def _inside(self, tree, node: _Node, u: int, rest: np.ndarray) -> _Node | None:
        """Child *in*: u chosen; the units it conflicts with and those touching a region it fills
        leave A (their sets counted as screened); None when u breaks a region's count."""
        rules, s = self.rules, int(self.rules.sizes[u])
        if s > node.r:
            return None                                     # no set of the node holds u
        before = rules.count(rest, node.r - s)
        keep = np.ones(len(rest), dtype=bool)
        if rules.conflict is not None:
            keep &= ~rules.conflict[u, rest]
        counts = node.counts
        if rules.regions:
            counts = counts + rules.region_of[:, rules.units[u]].sum(axis=1)
            if (counts > self.caps).any():
                self._screen(tree, before)
                return None
            full = counts >= self.caps
            if full.any():
                blocked = np.bincount(rules.unit_of, weights=rules.region_of[full].any(axis=0),
                                      minlength=len(rules.units)) > 0
                keep &= ~blocked[rest]
        rest = rest[keep]
        self._screen(tree, before - rules.count(rest, node.r - s))
        return _Node((*node.fixed, u), rest, node.r - s, counts)

    def _screen(self, tree, n: int) -> None:
        if n:
            tree.count(pruned=n)
            self.screened += n

    def _reachable(self, node: _Node) -> bool:
        """Whether every exact region can still reach its count from the free rows."""
        short = self.exact & (node.counts < self.caps)
        if not short.any():
            return True
        rows = self.rules.rows_of(node.free)
        have = self.rules.region_of[short][:, rows].sum(axis=1)
        return bool((node.counts[short] + have >= self.caps[short]).all())

    def _positions(self, node: _Node) -> np.ndarray:
        """The position in ``node.free`` of each free row's unit (rows ascending)."""
        where = np.full(len(self.rules.units), -1, dtype=np.int64)
        where[node.free] = np.arange(len(node.free))
        return where[self.rules.unit_of[self.rules.rows_of(node.free)]]

    def _bound(self, node: _Node) -> tuple[float, np.ndarray | None]:
        rules = self.rules
        fixed = rules.rows_of(node.fixed)
        if node.r == 0:
            return float(self.objective.values(fixed[None, :])[0]), None
        unit_pos = self._positions(node)

        def top(g) -> float:
            G = np.bincount(unit_pos, weights=np.asarray(g, dtype=float), minlength=len(node.free))
            return rules.top(node.free, G, node.r)

        units = -(-node.r // int(rules.sizes[node.free].max(initial=1)))      # at least this many units to choose
        return self.objective.bound(fixed, rules.rows_of(node.free), node.r, top, self.best.threshold(), units)

    def _enumerate(self, tree, node: _Node, n_leaves: int) -> None:
        """Every completion of the node checked against the rules, the admissible ones scored."""
        scored = 0
        for rows in _expanded(self.rules, node.fixed, node.free, node.r):
            rows = rows[self.rules.admissible(rows)]
            if len(rows):
                self.best.offer(rows, self.objective.values(rows))
            scored += len(rows)
        tree.count(scored=scored)
        self._screen(tree, n_leaves - scored)


def _expanded(rules: Rules, fixed, free: np.ndarray, r: int, chunk: int = CHUNK) -> Iterator[np.ndarray]:
    """The row sets (sorted) of ``fixed`` with every union of ``free`` units of r rows, in batches."""
    F = rules.rows_of(fixed)
    table = rules.table
    for pos in unit_subsets(rules.sizes[free], r, chunk):
        units = free[pos]
        cols = [table[units[:, j], :int(rules.sizes[units[0, j]])] for j in range(units.shape[1])] if len(units) else []
        rows = np.hstack([np.broadcast_to(F, (len(units), len(F))), *cols]) if cols else \
            np.broadcast_to(F, (len(units), len(F)))
        yield np.sort(rows, axis=1)


def search_rules(objective: RuleObjective, rules: Rules, k: int, *, require: Iterable[int] = (),
                 exclude: Iterable[int] = (), time_limit: float | None = None, exhaustive: bool = False,
                 start: Iterable[Iterable[int]] = (), leaf_limit: int = LEAF_LIMIT, band: float = 0.0,
                 keep: int = 0, scale_out=None) -> RuleResult:
    """The admissible set of k rows (``require`` in, ``exclude`` out, each as whole units) with the
    largest val, proven by branch and bound (module docstring) or by enumeration (``exhaustive``).

    Parameters
    ----------
    objective : RuleObjective
        ``values`` and ``bound`` of the objective.
    rules : Rules
        Units, regions, conflicts.
    k : int
        Rows per set.
    require, exclude : iterable of int
        Rows in, or out of, every set (their whole units).
    time_limit : float, optional
        Seconds of branch and bound; reached, status ``time_limit`` and a valid bound.
    exhaustive : bool
        Enumerate every admissible set instead.
    start : iterable of row sets
        Known sets (admissible ones seed the incumbent; others are ignored).
    leaf_limit : int
        Nodes of at most this many completions are enumerated.
    band, keep : float, int
        With ``band`` > 0, also every admissible set within ``band`` (val) of the optimum, at most
        ``keep`` of them (the result's ``near``, best first, and ``near_complete``: proven to hold
        every such set).
    scale_out : cmsoc.engine.scale_out.ScaleOut, optional
        Search the tree on Dask along its open nodes (:mod:`.scale_out`; the same result).

    Returns
    -------
    RuleResult
    """
    t0 = time.perf_counter()
    fixed, free, r = space_of(rules, k, require, exclude)
    total = rules.count(free, r)
    best = RuleIncumbent(band, keep)
    if exhaustive:
        scored = screened = 0
        for rows, out in admissible_sets(rules, k, require, exclude):
            best.offer(rows, objective.values(rows) if len(rows) else np.empty(0))
            scored, screened = scored + len(rows), screened + out
        near = tuple(best.catalogue()) if band > 0 else ()
        return RuleResult(best.set, best.value, best.value, "exhaustive", 0, screened, scored, total, screened,
                          time.perf_counter() - t0, near, band > 0 and not best.overflow)
    for S in start:
        S = np.array(sorted(int(i) for i in S), dtype=np.int64)[None, :]
        if S.shape[1] == k and rules.admissible(S)[0] and set(rules.rows_of(fixed)) <= set(S[0].tolist()):
            best.offer(S, objective.values(S))
    node = _root(rules, fixed, free, r)
    if node is None:                                    # the required units break a rule themselves
        return RuleResult(None, -math.inf, -math.inf, "proven_optimal", 0, total, 0, total, total,
                          time.perf_counter() - t0)
    br = RuleBranching(objective, rules, best, node, leaf_limit)
    br.screened = total - rules.count(node.free, r)
    tree = Tree(br, best)
    tree.count(pruned=br.screened)
    deadline = None if time_limit is None else time.perf_counter() + time_limit
    if scale_out is not None:
        scale_out.part_of = _rule_part
        open_bound = scale_out.run(tree, deadline)
    else:
        open_bound = tree.search(deadline)
    status = "proven_optimal" if open_bound == -math.inf else "time_limit"
    bound = best.value if status == "proven_optimal" else max(best.value, open_bound)
    near = tuple(best.catalogue()) if band > 0 else ()
    return RuleResult(best.set, best.value, bound, status, tree.nodes, tree.pruned, tree.scored, total,
                      br.screened, time.perf_counter() - t0, near,
                      band > 0 and status == "proven_optimal" and not best.overflow)


class _RulePart:
    """The rules' tree as a scale-out part (:class:`.scale_out.Part`): the objective and the rules,
    shipped once; a task's branching a fresh :class:`RuleBranching` on a fresh incumbent (the same
    band), primed with the best (value, set) known; its harvest the task's best, its catalogue and
    the sets its rules screened."""

    def __init__(self, branching: RuleBranching):
        self.objective, self.rules, self.leaf_limit = branching.objective, branching.rules, branching.leaf_limit
        self.band, self.keep = branching.best.band, branching.best.keep

    def task(self):
        best = RuleIncumbent(self.band, self.keep)
        return RuleBranching(self.objective, self.rules, best, None, self.leaf_limit), best

    def prime(self, inc: RuleIncumbent, best) -> None:
        val, S = best
        if S is not None:
            inc.value, inc.set = val, S

    def harvest(self, branching: RuleBranching, inc: RuleIncumbent):
        return inc.value, inc.set, dict(inc.near), branching.screened


class _RuleHost:
    """The driver's side: the tasks' best sets and catalogues offered to its incumbent (the tie rule
    decides), their screened counts added."""

    def __init__(self, branching: RuleBranching):
        self.branching = branching

    def best(self):
        return self.branching.best.value, self.branching.best.set

    def absorb(self, found) -> None:
        val, S, near, screened = found
        best = self.branching.best
        if S is not None:
            best.offer(np.array([S]), np.array([val]))
        if near:
            best.offer(np.array(list(near)), np.array(list(near.values())))
        self.branching.screened += screened


def _rule_part(tree: Tree):
    """The part and host of a rules tree (its branching the driver's :class:`RuleBranching`)."""
    return _RulePart(tree.branching), _RuleHost(tree.branching)


def _root(rules: Rules, fixed: np.ndarray, free: np.ndarray, r: int) -> _Node | None:
    """The root node: the required units fixed, the free units compatible with them (None: the
    required units themselves break a region or the spacing)."""
    counts = rules.region_of[:, rules.rows_of(fixed)].sum(axis=1) if rules.regions else np.zeros(0, np.int64)
    caps = np.array([g.count for g in rules.regions], dtype=np.int64)
    if (counts > caps).any() or (rules.conflict is not None and rules.conflict[np.ix_(fixed, fixed)].any()):
        return None
    return _Node(tuple(int(u) for u in fixed), _compatible(rules, fixed, free, counts, caps), r, counts)


def root_order(objective: RuleObjective, rules: Rules, k: int, *, require: Iterable[int] = (),
               exclude: Iterable[int] = ()) -> np.ndarray:
    """The free units in the order the unit tree branches on them (:meth:`RuleBranching.root`: by
    the root bound's weight per row, largest first)."""
    fixed, free, r = space_of(rules, k, require, exclude)
    node = _root(rules, fixed, free, r)
    if node is None:
        return free
    RuleBranching(objective, rules, RuleIncumbent(), node).root(None)
    return node.free


def _compatible(rules: Rules, fixed: np.ndarray, free: np.ndarray, counts: np.ndarray, caps: np.ndarray) -> np.ndarray:
    """The free units that neither conflict with a fixed one nor touch a region the fixed ones fill."""
    keep = np.ones(len(free), dtype=bool)
    if rules.conflict is not None and len(fixed):
        keep &= ~rules.conflict[np.ix_(free, fixed)].any(axis=1)
    full = counts >= caps
    if full.any():
        blocked = np.bincount(rules.unit_of, weights=rules.region_of[full].any(axis=0), minlength=len(rules.units)) > 0
        keep &= ~blocked[free]
    return free[keep]


def unit_swaps(objective: RuleObjective, rules: Rules, start: Iterable[int], *, require: Iterable[int] = (),
               exclude: Iterable[int] = (), steps: int = SWAP_STEPS) -> tuple[tuple[int, ...], float, int]:
    """Steepest ascent by unit swaps (one chosen unit out, one free unit of the same size in, the
    result admissible) from the admissible set ``start``: (set, val, sets evaluated).  No proof."""
    req = set(rules.units_of_rows(require).tolist())
    exc = set(rules.units_of_rows(exclude).tolist())
    cur = sorted(set(rules.units_of_rows(start).tolist()))
    S = rules.rows_of(cur)[None, :]
    val = float(objective.values(S)[0])
    seen = 1
    for _ in range(steps):
        sets = _swaps(rules, cur, req, exc)
        if not len(sets):
            break
        sets = sets[rules.admissible(sets)]
        if not len(sets):
            break
        vals = objective.values(sets)
        seen += len(sets)
        j = int(np.argmax(vals))
        if not vals[j] > val + ROUND_MARGIN * max(1.0, abs(val)):
            break
        val, cur = float(vals[j]), sorted(set(rules.units_of_rows(sets[j]).tolist()))
    return tuple(int(i) for i in rules.rows_of(cur)), val, seen


def _swaps(rules: Rules, cur: list, req: set, exc: set) -> np.ndarray:
    """Every set of one swap from the units ``cur``: a chosen unit (not required) out, a free unit of
    the same size (not excluded) in — sorted rows, one block of numpy per unit out."""
    free = np.setdiff1d(np.arange(len(rules.units)), np.array(sorted(set(cur) | exc), dtype=np.int64))
    blocks = []
    for a in cur:
        if a in req:
            continue
        s = int(rules.sizes[a])
        ins = free[rules.sizes[free] == s]
        if not len(ins):
            continue
        keep = rules.rows_of([u for u in cur if u != a])
        blocks.append(np.sort(np.hstack([np.broadcast_to(keep, (len(ins), len(keep))), rules.table[ins, :s]]), axis=1))
    return np.vstack(blocks) if blocks else np.empty((0, 0), dtype=np.int64)


def greedy_start(rules: Rules, k: int, weights: np.ndarray, *, require: Iterable[int] = (),
                 exclude: Iterable[int] = ()) -> tuple[int, ...] | None:
    """An admissible set by unit weight (the sum of ``weights`` over a unit's rows per row, largest
    first), skipping units that break a rule; None when this order finds none."""
    fixed, free, r = space_of(rules, k, require, exclude)
    G = np.array([weights[rules.units[u]].sum() / rules.sizes[u] for u in free])
    chosen = list(int(u) for u in fixed)
    for u in free[np.argsort(-G, kind="stable")]:
        s = int(rules.sizes[u])
        if s > r:
            continue
        trial = rules.rows_of([*chosen, int(u)])[None, :]
        if rules.conflict is not None and rules.conflict[int(u), chosen].any():
            continue
        if rules.regions and not _within_caps(rules, trial[0]):
            continue
        chosen.append(int(u))
        r -= s
        if r == 0:
            break
    S = rules.rows_of(chosen)
    if r or not rules.admissible(S[None, :])[0]:
        return None
    return tuple(int(i) for i in S)


def _within_caps(rules: Rules, rows: np.ndarray) -> bool:
    counts = rules.region_of[:, rows].sum(axis=1)
    return all(c <= reg.count for c, reg in zip(counts, rules.regions))


