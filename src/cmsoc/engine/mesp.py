"""Certified maximum-entropy sampling: max ldet C[S, S] over |S| = s, by best-first branch and bound.

``solve_mesp(C, s, require=, exclude=, time_limit=, node_limit=)`` returns a :class:`MespResult`.

* Value: ``log_det(C, S)`` in nats, recomputed from C; a set whose principal submatrix has smallest
  eigenvalue ≤ ``SINGULAR_RTOL``·λ_max(C) counts as singular, value −inf, and is never chosen over a
  finite one (by interlacing, a node whose required block is singular holds only such sets).
* Bounds (derivations and the dual certificates in :mod:`cmsoc.engine.bounds`): the factorization bound
  DDFact on C, its complementary form on C⁻¹ with s → n − s (+ ldet C), and Anstreicher's linx bound;
  each is valid at any iterate of its relaxation (the reported bound never relies on the relaxation
  having converged).  Nodes condition on their required indices (Schur complement: ldet C[S,S] =
  ldet C[R,R] + ldet (C/C[R,R])[S∖R, S∖R]) and drop their excluded ones, so every node is a smaller MESP.
* Variable fixing: the certificate of each bound, with one coordinate forced to 0 or 1, bounds every set
  without / with that index; where that falls below the incumbent, the index is fixed the other way.
* Incumbent: greedy (largest conditional variance) then best-improvement swaps (closed-form det ratio
  σ_j A_ii + (A c_j)_i², A = C[S,S]⁻¹), repeated from the rounded relaxation at every node.
* Status: ``exhaustive`` (at most ``exhaustive_limit`` sets, all scored), ``proven_optimal`` (tree
  closed: no set beats ``value`` by more than ``tol`` nats), ``time_limit`` (stopped by time or nodes:
  ``bound`` still bounds every feasible set).
"""

from __future__ import annotations

import copy
import math
import time
from dataclasses import dataclass, field
from math import comb

import numpy as np

from .subsets import subsets
from .bounds import DDFact, Linx, ascend, project_capped_simplex
from .tree import Children, Tree

__all__ = ["MespResult", "solve_mesp", "log_det", "SINGULAR_RTOL", "BOUNDS"]

SINGULAR_RTOL = 1e-11
BOUNDS = ("ddfact", "comp", "linx")
_EPS = np.finfo(float).eps


@dataclass(frozen=True)
class MespResult:
    """What :func:`solve_mesp` found and proved.

    Attributes
    ----------
    indices : tuple of int
        The chosen set S, sorted.
    value : float
        ldet C[S, S] [nats], recomputed from C (−inf for a singular set).
    bound : float
        An upper bound on ldet C[T, T] of every feasible T (|T| = s, require ⊆ T, T ∩ exclude = ∅)
        [nats].
    gap : float
        bound − value [nats] (0 when proven).
    status : str
        ``exhaustive`` | ``proven_optimal`` | ``time_limit``.
    nodes : int
        Branch-and-bound nodes evaluated (0 for enumeration).
    seconds : float
        Wall time [s].
    root_bounds : dict
        Each bound at the root [nats] (the node's own bound is the smallest).
    pruned_by : dict
        Nodes closed by each means — ``ddfact``, ``comp``, ``linx`` (that bound fell below the
        incumbent), ``fixing`` (contradictory fixings), ``singular`` (required block singular),
        ``enumerated`` (small node scored set by set), ``leaf``.
    fixed : int
        Indices fixed by the duals (to 1 and to 0) over the whole search.
    n : int
        The order of C (the candidates).
    s : int
        The size of the sets.
    """

    indices: tuple
    value: float
    bound: float
    gap: float
    status: str
    nodes: int
    seconds: float
    root_bounds: dict = field(default_factory=dict)
    pruned_by: dict = field(default_factory=dict)
    fixed: int = 0
    n: int = 0
    s: int = 0


def log_det(C: np.ndarray, S, *, _lmax: float | None = None) -> float:
    """ldet C[S, S] in nats; −inf if its smallest eigenvalue is ≤ SINGULAR_RTOL·λ_max(C).

    Parameters
    ----------
    C : (n, n) ndarray
        A symmetric positive semi-definite matrix (a covariance).
    S : iterable of int
        The indices of the principal submatrix; empty: 0.

    Returns
    -------
    float
    """
    S = list(S)
    if not S:
        return 0.0
    lmax = float(np.linalg.eigvalsh(C)[-1]) if _lmax is None else _lmax
    w = np.linalg.eigvalsh(C[np.ix_(S, S)])
    if w[0] <= SINGULAR_RTOL * lmax:
        return -math.inf
    return float(np.sum(np.log(w)))


# --------------------------------------------------------------------------------------- heuristics


def _greedy(C, R, free, s, tau):
    S = list(R)
    cand = list(free)
    while len(S) < s:
        if S:
            A = C[np.ix_(S, S)]
            B = C[np.ix_(S, cand)]
            try:
                sig = np.diag(C)[cand] - np.sum(B * np.linalg.solve(A, B), axis=0)
            except np.linalg.LinAlgError:
                sig = np.diag(C)[cand].copy()
        else:
            sig = np.diag(C)[cand].copy()
        j = int(np.argmax(sig))
        S.append(cand.pop(j))
    return S


def _local_search(C, S, movable, allowed, tau, passes=50):
    """Best-improvement swaps: i ∈ S ∩ movable out, j ∈ allowed ∖ S in."""
    S = list(S)
    for _ in range(passes):
        out = [j for j in allowed if j not in set(S)]
        if not out:
            break
        A_ = C[np.ix_(S, S)]
        try:
            A = np.linalg.inv(A_)
        except np.linalg.LinAlgError:
            break
        if np.linalg.eigvalsh(A_)[0] <= tau:
            break
        Bc = C[np.ix_(S, out)]
        B = A @ Bc
        sig = np.diag(C)[out] - np.sum(Bc * B, axis=0)
        ratio = sig[None, :] * np.diag(A)[:, None] + B * B
        mov = np.array([i in movable for i in S])
        ratio[~mov, :] = -np.inf
        a, b = np.unravel_index(int(np.argmax(ratio)), ratio.shape)
        if ratio[a, b] <= 1.0 + 1e-10:
            break
        S[a] = out[b]
    return S


# ------------------------------------------------------------------------------------------ search


class _Search:
    def __init__(self, C, s, R, E, bounds, tol, deadline, node_limit, iters_root, iters_node):
        self.C = C
        self.n = C.shape[0]
        self.s = s
        self.lmax = float(np.linalg.eigvalsh(C)[-1])
        self.tau = SINGULAR_RTOL * self.lmax
        self.shift = 8.0 * self.n * _EPS * self.lmax
        self.bounds = list(bounds)
        self.tol = tol
        self.deadline = deadline
        self.node_limit = node_limit
        self.iters_root = iters_root
        self.iters_node = iters_node
        self.R0, self.E0 = tuple(sorted(R)), tuple(sorted(E))
        self.best_val = -math.inf
        self.best_set = None
        self.nodes = 0
        self.fixed = 0
        self.pruned = {k: 0 for k in (*BOUNDS, "fixing", "singular", "enumerated", "leaf", "incumbent")}
        self.gammas = {}
        self.order = list(bounds)
        self.node_margin = 0.15     # nodes use the bounds within this many nats of the best at the root
        self.scale_out = None       # a ScaleOut (:mod:`.scale_out`): the tree's open nodes as Dask tasks

    def fresh(self) -> _Search:
        """A search of the same problem and root (bounds' order, linx's γ) without incumbent or counts,
        sharing the arrays: one scale-out task's branching and incumbent (:class:`_MespPart`)."""
        other = copy.copy(self)
        other.best_val, other.best_set, other.nodes, other.fixed = -math.inf, None, 0, 0
        other.pruned = {k: 0 for k in self.pruned}
        other.deadline = other.node_limit = other.scale_out = None
        return other

    # incumbent
    def offer(self, S):
        v = log_det(self.C, S, _lmax=self.lmax)
        if v > self.best_val or self.best_set is None:
            self.best_val, self.best_set = v, sorted(S)
        return v

    def improve_from(self, S, R, allowed, passes=50):
        S = _local_search(self.C, S, set(S) - set(R), allowed, self.tau, passes)
        self.offer(S)

    # node evaluation
    def evaluate(self, R, E, xw, root=False):
        """Bound a node; returns (bound, R, E, x) for an open node, or None when it is closed.  Each
        round of dual fixing shrinks the free set and bounds the node again."""
        rnd = 0
        while True:
            sub = self._conditioned(R, E, root)
            if sub is None:
                return None
            free, sp, Cp, const = sub
            found = self._bounds(R, E, Cp, sp, free, xw, const, root, rnd)
            if found is None:
                return None
            ub_min, results, xfull = found
            fin, fout = self._fixings(results, free, self.best_val - const + self.tol)
            if fin & fout:
                self.pruned["fixing"] += 1
                return None
            if not fin and not fout:
                return (const + ub_min, tuple(R), tuple(E), xfull)
            self.fixed += len(fin) + len(fout)
            R, E = tuple(sorted(set(R) | fin)), tuple(sorted(set(E) | fout))
            xw, root, rnd = xfull, False, rnd + 1

    def _conditioned(self, R, E, root):
        """The node's free indices, sets still to choose, and C conditioned on R (Schur complement)
        with the constant ldet C[R, R]; None when the node closes here (its sets scored or none)."""
        C, n = self.C, self.n
        Rs, Es = set(R), set(E)
        free = [i for i in range(n) if i not in Rs and i not in Es]
        sp = self.s - len(R)
        if sp < 0 or sp > len(free):
            self.pruned["fixing"] += 1
            return None
        if sp == 0 or sp == len(free):
            self.offer(list(R) + (free if sp else []))
            self.pruned["leaf"] += 1
            return None
        const = 0.0
        Cp = C[np.ix_(free, free)]
        if R:
            CRR = C[np.ix_(R, R)]
            if np.linalg.eigvalsh(CRR)[0] <= self.tau:
                self.pruned["singular"] += 1
                return None
            L = np.linalg.cholesky(CRR)
            W = np.linalg.solve(L, C[np.ix_(R, free)])
            Cp = Cp - W.T @ W
            const = 2.0 * float(np.sum(np.log(np.diag(L))))
        Cp = 0.5 * (Cp + Cp.T)
        if comb(len(free), sp) <= 40 and not root:
            for T in subsets(len(free), sp):
                self.offer(list(R) + [free[i] for i in T])
            self.pruned["enumerated"] += 1
            return None
        return free, sp, Cp, const

    def _bounds(self, R, E, Cp, sp, free, xw, const, root, rnd):
        """The node's bounds (each in turn until one prunes), the incumbent improved from the rounded
        relaxation: (least bound, each bound's (ub, x, ub0, ub1), the full primal point), or None."""
        n = self.n
        target = self.best_val - const + self.tol
        x0 = xw[free] if xw is not None else np.full(len(free), sp / len(free))
        results, ub_min, by = {}, math.inf, None
        for name in (self.bounds if root else self.order):
            iters = self.iters_root if root else (self.iters_node if rnd == 0 else self.iters_node // 3)
            r = self._bound(name, Cp, sp, x0, target, iters, root)
            if r is None:
                continue
            ub, x, ub0, ub1, off = r
            results[name] = (ub + off, x, ub0 + off, ub1 + off)
            if ub + off < ub_min:
                ub_min, by = ub + off, name
            if ub_min < target and not root:
                break
        if root:
            self._rank_bounds(results, const)
        if ub_min < target:
            self.pruned[by] += 1
            return None
        xs = results.get("ddfact", results.get("linx", results.get(by)))[1]   # DDFact's primal point first
        xfull = np.zeros(n)
        xfull[list(R)] = 1.0
        xfull[free] = xs
        top = [free[i] for i in np.argsort(-xs)[:sp]]
        Es = set(E)
        self.improve_from(list(R) + top, R, [i for i in range(n) if i not in Es], passes=50 if root else 8)
        if ub_min < self.best_val - const + self.tol:
            self.pruned["incumbent"] += 1
            return None
        return ub_min, results, xfull

    def _rank_bounds(self, results, const):
        """At the root: record each bound and keep, for the nodes, those within ``node_margin`` of the
        best, strongest first."""
        self.root_bounds = {k: v[0] + const for k, v in results.items()}
        best_root = min(v[0] for v in results.values())
        self.order = sorted((k for k in results if results[k][0] <= best_root + self.node_margin),
                            key=lambda k: results[k][0])

    @staticmethod
    def _fixings(results, free, target):
        """Indices every better set must hold (``fin``) or avoid (``fout``): each bound's dual with one
        coordinate forced to 0 or 1 (complementary DDFact's sides swapped)."""
        fin, fout = set(), set()
        for name, (ub, x, ub0, ub1) in results.items():
            i0, i1 = np.nonzero(ub0 < target)[0], np.nonzero(ub1 < target)[0]
            if name == "comp":
                i0, i1 = i1, i0
            fin.update(free[i] for i in i0)
            fout.update(free[i] for i in i1)
        return fin, fout

    def _bound(self, name, Cp, sp, x0, target, iters, root):
        nf = Cp.shape[0]
        if name == "ddfact":
            b = DDFact(Cp, sp, self.shift)
            ub, x, u0, u1, _, _ = ascend(b, x0, target=target, iters=iters, **self._stall(root))
            return ub, x, u0, u1, 0.0
        if name == "comp":
            w = np.linalg.eigvalsh(Cp)
            if w[0] <= 1e-10 * w[-1]:
                return None
            L = np.linalg.cholesky(Cp)
            Li = np.linalg.inv(L)
            Ci = Li.T @ Li
            Ci = 0.5 * (Ci + Ci.T)
            ld = 2.0 * float(np.sum(np.log(np.diag(L))))
            lmi = 1.0 / w[0]
            b = DDFact(Ci, nf - sp, 8.0 * nf * _EPS * lmi)
            ub, y, u0, u1, _, _ = ascend(b, project_capped_simplex(1.0 - x0, nf - sp),
                                         target=target - ld, iters=iters, **self._stall(root))
            return ub, 1.0 - y, u0, u1, ld
        if name == "linx":
            if root:
                self.gamma = self._tune_gamma(Cp, sp, x0, max(15, iters // 20))
            b = Linx(Cp, sp, self.shift, getattr(self, "gamma", 1.0))
            try:
                ub, x, u0, u1, _, _ = ascend(b, x0, target=target, iters=iters, **self._stall(root))
            except np.linalg.LinAlgError:
                return None
            return ub, x, u0, u1, 0.0
        raise ValueError(name)

    @staticmethod
    def _stall(root):
        return {"stall": 25, "stall_tol": 1e-7} if root else {"hopeless_after": 6}

    def _tune_gamma(self, Cp, sp, x0, iters):
        """γ for linx: a coarse grid on log γ, then golden-section refinement (each γ gives a valid bound)."""
        cache = {}

        def f(lg):
            if lg not in cache:
                try:
                    cache[lg] = ascend(Linx(Cp, sp, self.shift, math.exp(lg)), x0, iters=iters)[0]
                except np.linalg.LinAlgError:
                    cache[lg] = math.inf
            return cache[lg]

        grid = np.linspace(math.log(1e-2), math.log(1e3), 6)
        vals = [f(g) for g in grid]
        j = int(np.argmin(vals))
        a, b = grid[max(j - 1, 0)], grid[min(j + 1, len(grid) - 1)]
        r = (math.sqrt(5) - 1) / 2
        c, d = b - r * (b - a), a + r * (b - a)
        for _ in range(5):
            if f(c) < f(d):
                b, d = d, c
                c = b - r * (b - a)
            else:
                a, c = c, d
                d = a + r * (b - a)
        lg = min(cache, key=cache.get)
        return math.exp(lg)

    # the tree driver's incumbent and branching
    def admits(self, bounds):
        """A node of this bound may hold a set better than the incumbent by more than ``tol``."""
        return bounds > self.best_val + self.tol

    def root(self, tree) -> Children | None:
        self.nodes = 1
        node = self.evaluate(self.R0, self.E0, None, root=True)
        self.root_bound = node[0] if node is not None else self.best_val
        return None if node is None else Children(np.array([node[0]]), np.ones(1, np.int64), [node])

    def expand(self, tree, child) -> Children | None:
        """Branch on the free index whose relaxation weight is nearest ½: in, then out."""
        ch, k = child
        b, R, E, x = ch.data[k]
        out = set(R) | set(E)
        free = [i for i in range(self.n) if i not in out]
        i = free[int(np.argmin(np.abs(x[free] - 0.5)))]
        kids = []
        for cR, cE in ((tuple(sorted(R + (i,))), E), (R, tuple(sorted(E + (i,))))):
            self.nodes += 1
            c = self.evaluate(cR, cE, x)
            if c is not None:
                kids.append((min(c[0], b), *c[1:]))
        if not kids:
            return None
        return Children(np.array([c[0] for c in kids]), np.ones(len(kids), np.int64), kids)

    def run(self):
        """Warm start, then the driver's best-first tree: (status, bound)."""
        n = self.n
        allowed = [i for i in range(n) if i not in set(self.E0)]
        free0 = [i for i in allowed if i not in set(self.R0)]
        S = _greedy(self.C, list(self.R0), free0, self.s, self.tau)
        self.offer(S)
        self.improve_from(S, self.R0, allowed)
        self.root_bounds = {}
        tree = Tree(self, self, best_first=True)
        stop = None if self.node_limit is None else (lambda: self.nodes >= self.node_limit)
        if self.scale_out is None:
            open_bound = tree.search(self.deadline, stop=stop)
        else:
            open_bound = self.scale_out.run(tree, self.deadline, stop=stop)
        self.pruned["incumbent"] += int(tree.pruned)
        if open_bound > -math.inf:
            return "time_limit", max(self.best_val, open_bound)
        return "proven_optimal", self.best_val


class _MespPart:
    """MESP as a scale-out part (:class:`.scale_out.Part`): the search after its root, shipped once;
    a task's branching and incumbent are a :meth:`_Search.fresh` copy primed with the best (value,
    set) known.  Its harvest: the task's best and its own counters (nodes, fixings, pruned by)."""

    def __init__(self, search: _Search):
        self.search = search.fresh()

    def task(self):
        s = self.search.fresh()
        return s, s

    def prime(self, inc: _Search, best) -> None:
        val, S = best
        if S is not None:
            inc.best_val, inc.best_set = val, list(S)

    def harvest(self, branching, inc: _Search):
        return inc.best_set, inc.nodes, inc.fixed, {k: v for k, v in inc.pruned.items() if v}


class _MespHost:
    """The driver's side: the best (value, set) to ship, the tasks' sets rescored and counters added."""

    def __init__(self, search: _Search):
        self.search = search

    def best(self):
        return self.search.best_val, self.search.best_set

    def absorb(self, found) -> None:
        S, nodes, fixed, pruned = found
        if S is not None:
            self.search.offer(S)
        self.search.nodes += nodes
        self.search.fixed += fixed
        for k, v in pruned.items():
            self.search.pruned[k] += v


def _mesp_part(tree: Tree):
    """The part and host of a MESP tree (its branching the driver's :class:`_Search`)."""
    return _MespPart(tree.branching), _MespHost(tree.branching)


def _check(C, s, require, exclude):
    C = np.asarray(C, dtype=float)
    if C.ndim != 2 or C.shape[0] != C.shape[1]:
        raise ValueError(f"C must be a square matrix, got shape {C.shape}")
    if not np.all(np.isfinite(C)):
        raise ValueError("C has non-finite entries")
    n = C.shape[0]
    scale = max(float(np.max(np.abs(C))), 1e-300)
    if np.max(np.abs(C - C.T)) > 1e-8 * scale:
        raise ValueError("C must be symmetric")
    C = 0.5 * (C + C.T)
    if int(s) != s or not 0 <= s <= n:
        raise ValueError(f"s must be an integer in 0..{n}, got {s}")
    R = sorted({int(i) for i in require})
    E = sorted({int(i) for i in exclude})
    for i in R + E:
        if not 0 <= i < n:
            raise ValueError(f"index {i} out of range 0..{n - 1}")
    if set(R) & set(E):
        raise ValueError(f"indices both required and excluded: {sorted(set(R) & set(E))}")
    if len(R) > s or n - len(E) < s:
        raise ValueError(f"no set of size {s} holds require ({len(R)}) and avoids exclude ({len(E)})")
    return C, int(s), R, E


def solve_mesp(C, s, *, require=(), exclude=(), time_limit=None, node_limit=None,
               bounds=BOUNDS, exhaustive_limit=2000, tol=1e-9,
               iters_root=400, iters_node=40, scale_out=None) -> MespResult:
    """Maximum-entropy sampling: the s-subset S (require ⊆ S, S ∩ exclude = ∅) maximising ldet C[S, S].

    Parameters
    ----------
    C : (n, n) array_like
        A symmetric positive semi-definite matrix (a covariance), finite.
    s : int
        The size of the set, 0 ≤ s ≤ n.
    require : iterable of int
        Indices every set contains.
    exclude : iterable of int
        Indices no set contains (none also in ``require``).
    time_limit : float, optional
        Seconds of branch and bound; reached, the status is ``time_limit`` with a valid ``bound``.
    node_limit : int, optional
        Branch-and-bound nodes; reached, as ``time_limit``.
    bounds : tuple of str
        Which of ``ddfact``, ``comp`` (complementary DDFact), ``linx`` to use (each node tries them in
        the order of their root strength and stops at the first that prunes).
    exhaustive_limit : int
        Search spaces of at most this many sets are enumerated (status ``exhaustive``); 0 forces
        branch and bound.
    tol : float
        [nats]: a node is closed when its bound is within ``tol`` of the incumbent.
    iters_root : int
        Iterations of each bound's relaxation at the root.
    iters_node : int
        Iterations of each bound's relaxation at a node (a third of them in later rounds).
    scale_out : cmsoc.engine.scale_out.ScaleOut, optional
        Search the best-first tree on a Dask cluster (its ``part_of`` set here when None): the same
        set and value as in-process (:mod:`.scale_out`).

    Returns
    -------
    MespResult

    Raises
    ------
    ValueError
        C not square, symmetric and finite; s or an index out of range; ``require`` and ``exclude``
        overlapping or leaving no set; an unknown bound.
    """
    t0 = time.perf_counter()
    C, s, R, E = _check(C, s, require, exclude)
    n = C.shape[0]
    for b in bounds:
        if b not in BOUNDS:
            raise ValueError(f"unknown bound {b!r}; choose from {BOUNDS}")
    free = [i for i in range(n) if i not in set(R) and i not in set(E)]
    sp = s - len(R)
    nsets = comb(len(free), sp)

    def done(S, status, bound, nodes=0, root=None, pruned=None, fixed=0):
        S = tuple(sorted(int(i) for i in S))
        v = log_det(C, S)
        if status != "time_limit":
            bound = v
        gap = 0.0 if status != "time_limit" else (bound - v if math.isfinite(v) else math.inf)
        return MespResult(S, v, float(bound), float(gap), status, nodes, time.perf_counter() - t0,
                          root or {}, pruned or {}, fixed, n, s)

    if nsets <= max(exhaustive_limit, 1) or sp == 0 or sp == len(free):
        lmax = float(np.linalg.eigvalsh(C)[-1]) if n else 0.0
        best, bestS = -math.inf, None
        for T in subsets(len(free), sp):
            S = R + [free[i] for i in T]
            v = log_det(C, S, _lmax=lmax)
            if bestS is None or v > best:
                best, bestS = v, S
        return done(bestS, "exhaustive", best)

    alpha = float(np.max(np.diag(C)))
    if alpha <= 0.0:                                      # PSD with a zero diagonal: C = 0
        return done(R + free[:sp], "proven_optimal", -math.inf)
    Cs = C / alpha
    lam = np.linalg.eigvalsh(Cs)
    if lam[n - s] <= SINGULAR_RTOL * lam[-1]:             # s-th largest eigenvalue ~ 0: every set singular
        return done(R + free[:sp], "proven_optimal", -math.inf)
    deadline = None if time_limit is None else t0 + float(time_limit)
    srch = _Search(Cs, s, R, E, bounds, tol, deadline, node_limit, iters_root, iters_node)
    if scale_out is not None:
        if scale_out.part_of is None:
            scale_out.part_of = _mesp_part
        srch.scale_out = scale_out
    status, bound = srch.run()
    off = s * math.log(alpha)
    root = {k: v + off for k, v in srch.root_bounds.items()}
    pruned = {k: v for k, v in srch.pruned.items() if v}
    return done(srch.best_set, status, bound + off, srch.nodes, root, pruned, srch.fixed)
