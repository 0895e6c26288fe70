"""The trees of branch and bound (:mod:`cmsoc.placement.bnb`): their nodes, how a node branches,
and the searches that bound, prune and score — member branching, depth first (:class:`Tree`,
below), and cluster branching, best first (:class:`ClusterTree`, its derivation in its
docstring).  Several models (the worst case, :mod:`cmsoc.placement.robust`) only add windows:
the windows of every model are projected alike, and :mod:`.volume_bounds` takes the least of the
models' bounds.

A node is (F, A): the fixed members F and the allowed candidates A; its leaves
are the sets F ∪ R, R ⊆ A, |R| = r = n_a − |F|.  Required candidates are fixed
at the root (projected out of every window, :meth:`Space.root`); idle
candidates (``idle``, e.g. :attr:`cmsoc.placement.scoring.Scorer.idle`) are left out of A, their sets counted as
pruned.

Branching.  Expanding a node sorts A by inflated projected norm (largest first;
for the score the product of both windows' norms) as a_1, a_2, ... and makes
children (F ∪ {a_i}, {a_{i+1}, ...}): every leaf lies in exactly one child, and
the child counts

    leaves(i) = C(|A| − i, r − 1)

are the leaves a pruned child covers, so ``pruned + scored`` is exactly the
size of the search space.  A child's candidates are projected off its new
member p_i (one rank-one update per window); its volume factor
vol(F ∪ {a_i}) = vol(F) · ‖p_i‖ (inflated).  Children are bounded all at once
(:mod:`.volume_bounds`): first the cheap Hadamard screen, then for the survivors
the bound with their candidates projected off the child's member, then (with
the relaxation's weights, r ≥ 3) the metric bound; a child keeps the least of
its bounds and of its parent's (its leaves are the parent's too).  At r = 2
the children are the leaves, screened exactly; at r = 1 (the root only) the
leaves' values are exact.

Search.  Depth first, children in the sorted order (largest projected norm
first, so that the incumbent improves early); a child is pruned when its bound
falls below the incumbent's threshold, when its parent is expanded or, the
threshold having risen since, when it is visited.  At the time limit the open
bound is the largest bound of a child not yet visited on the stack: no leaf
below it can reach more, so min(f_best, −open bound) is a valid lower bound.
"""

from __future__ import annotations

from dataclasses import dataclass
from math import comb
from typing import Iterable

import numpy as np

from .volume_bounds import (child_bounds, cluster_bound, hadamard_screen, inflation, metric_child_bounds, pair_screen,
                         pair_values, projected_squares, root_bound, single_bounds)
from .tree import Children
from .relaxation import relaxation_weights
from .subsets import subsets

__all__ = ["ClusterBranching", "MemberBranching", "Node", "Space", "qr_greedy"]


@dataclass(frozen=True, eq=False)
class Space:
    """The search space of one problem: the windows bounded (``g`` per model: one for κ and for
    the score when n_m = n_a, two for the score; the models' in turn, the nominal's first),
    required and allowed candidates, r members to choose freely, and ``total`` sets,
    ``idle_sets`` of them holding an idle candidate."""

    b: np.ndarray
    n_a: int
    windows: list
    norms: list
    scale: list                  # the largest possible volume of each window kind (Hadamard; over the models)
    require: tuple
    allowed: np.ndarray
    r: int
    total: int
    idle_sets: int
    g: int = 1
    free: tuple = ()             # every candidate neither required nor excluded (idle ones too)

    @classmethod
    def of(cls, b, n_a: int, windows: int, idle: np.ndarray, require: Iterable[int] = (),
           exclude: Iterable[int] = ()) -> Space:
        """The space of ``b`` (n_cand, n_m), or of the models ``b`` (a list of them, the nominal
        first: the worst case), bounded on ``windows`` window minors per model (1: the top
        window, κ; 2: top and bottom, the score with n_m > n_a), ``idle`` the candidates that
        cannot help any set (e.g. the scorer's, :attr:`cmsoc.placement.scoring.Scorer.idle`), the
        arguments checked (ValueError)."""
        models = b if isinstance(b, list) else [b]
        b = models[0]
        n_cand, n_m = b.shape
        if not 1 <= n_a <= n_m:
            raise ValueError(f"n_a must be in 1..n_m = {n_m}, got {n_a}")
        req = tuple(sorted({int(i) for i in require}))
        exc = {int(i) for i in exclude}
        for i in (*req, *exc):
            if not 0 <= i < n_cand:
                raise ValueError(f"candidate index {i} out of range 0..{n_cand - 1}")
        if set(req) & exc:
            raise ValueError(f"candidates both required and excluded: {sorted(set(req) & exc)}")
        if len(req) > n_a:
            raise ValueError(f"{len(req)} candidates required, n_a = {n_a}")
        if windows not in (1, 2) or (windows == 2 and n_m == n_a):
            raise ValueError(f"windows must be 1, or 2 when n_m > n_a; got {windows} at n_m = {n_m}, n_a = {n_a}")
        g = windows
        windows = [w for bm in models for w in ([bm[:, :n_a], bm[:, n_m - n_a:]] if g == 2 else [bm[:, :n_a]])]
        norms = [np.linalg.norm(w, axis=1) for w in windows]
        vmax = [float(np.prod(np.sort(nr)[::-1][:n_a])) for nr in norms]
        scale = [max(vmax[t::g]) for t in range(g)]
        free = [i for i in range(n_cand) if i not in exc and i not in set(req)]
        r = n_a - len(req)
        allowed = np.array([i for i in free if not idle[i]], dtype=np.int64)
        total = comb(len(free), r)
        return cls(b, n_a, windows, norms, scale, req, allowed, r, total, total - comb(len(allowed), r), g,
                   tuple(free))

    def root(self):
        """The root node: required members fixed (projected out), every other allowed candidate free."""
        req = list(self.require)
        infl = inflation(self.n_a)
        lv = np.zeros(len(self.windows))
        Ps = []
        for w, (W, nr) in enumerate(zip(self.windows, self.norms)):
            F, Pm = W[req].copy(), W[self.allowed]
            for k in range(len(req)):
                f = F[k]
                nf = np.sqrt(f @ f)
                with np.errstate(divide="ignore"):
                    lv[w] += np.log(nf + infl * nr[req[k]])
                if nf > 0:
                    u = f / nf
                    F[k + 1:] -= np.outer(F[k + 1:] @ u, u)
                    Pm = Pm - np.outer(Pm @ u, u)
            Ps.append(Pm)
        return Node(tuple(req), lv, self.allowed.copy(), Ps, [nr[self.allowed] for nr in self.norms], self.r)


@dataclass(frozen=True, eq=False)
class Node:
    """(F, A) with r members still to choose: ``lv`` = ln vol(F) per window (inflated), ``Ps`` the
    candidates ``idx`` projected off F per window, ``wn`` their unprojected norms (error scale)."""

    fixed: tuple
    lv: np.ndarray
    idx: np.ndarray
    Ps: list
    wn: list
    r: int


class MemberBranching:
    """Member branching of one :class:`Space` for the tree driver (:class:`cmsoc.engine.tree.Tree`,
    depth first): a node's children fix one more candidate each, in sorted order (module docstring);
    leaves offered to the driver's incumbent.  ``start``, ``children`` and ``child`` serve the split
    into subproblems (:func:`cmsoc.placement.bnb.root_children`) too."""

    node_iters = 3           # Frank–Wolfe steps refining a node's metric from the root's weights

    def __init__(self, space: Space, metric: bool = True):
        self.space, self.use_metric = space, metric
        self.infl = inflation(space.n_a)
        n = len(space.b) + 1
        big = comb(n, min(space.n_a, n // 2)) >= 2 ** 62
        self.binom = np.array([[comb(i, k) for k in range(space.n_a + 1)] for i in range(n)],
                              dtype=object if big else np.int64)
        self.zw = None

    def start(self) -> tuple[Node, float]:
        """The root node and its own bound (val), the relaxation's weights set up for the metric bound."""
        root = self.space.root()
        self.zw = self._weights(root)
        if root.r < 2 or len(root.idx) < root.r:
            return root, np.inf
        zs = None if self.zw is None else [z[root.idx] for z in self.zw]
        return root, root_bound(root.lv, root.Ps, root.wn, self.infl, root.r, zs, len(root.fixed), self.space.g)

    def root(self, tree) -> Children | None:
        """The root's children (the driver's ``root``); small roots (r ≤ 1) resolved here."""
        tree.count(pruned=self.space.idle_sets)
        root, cap = self.start()
        inc = tree.incumbent
        if root.r == 0:
            inc.offer(np.array([sorted(root.fixed)], dtype=np.int64), leaves=True)   # the one leaf
            tree.count(scored=1)
            return None
        if len(root.idx) < root.r:
            return None
        if root.r == 1:
            v = single_bounds(root.lv, root.Ps, root.wn, self.infl, self.space.g)
            self._leaves(tree, root.fixed, root.idx[np.flatnonzero(v >= inc.need)], len(root.idx))
            return None
        tree.nodes += 1                                   # the root's expansion
        return self._expand(tree, root, cap)

    def expand(self, tree, child) -> Children | None:
        """Child i of an expanded node, materialised and expanded (the driver's ``expand``)."""
        ch, i = child
        node, n2s = ch.data
        return self._expand(tree, self.child(node, n2s, i), ch.bounds[i])

    def children(self, node: Node, cap: float = np.inf) -> tuple[Node, list | None, np.ndarray]:
        """Every child of ``node`` (r ≥ 1), none pruned nor scored: the node with its candidates in
        branching order, their squared projected norms (for :meth:`child`; None at r = 1) and the
        children's bounds (val; r = 1: the leaves' exact values)."""
        if len(node.idx) < node.r:
            return node, None, np.full(len(node.idx), -np.inf)
        if node.r == 1:
            return node, None, np.minimum(single_bounds(node.lv, node.Ps, node.wn, self.infl, self.space.g), cap)
        node, n2s, vals, _ = self._bound(node, cap, -np.inf, values=True)
        return node, n2s, vals

    def _weights(self, root: Node):
        """The log-det relaxation's weights of the root's candidates, per window (over all
        candidates; None: the metric bound is not used)."""
        if not (self.use_metric and root.r >= 3 and len(root.idx) > root.r):
            return None
        zw = []
        for Pm in root.Ps:
            z = np.zeros(len(self.space.b))
            z[root.idx] = relaxation_weights(Pm, root.r, 200)
            zw.append(z)
        return zw

    def child(self, node: Node, n2s: list, i: int) -> Node:
        """Child i of a sorted node (``n2s``: its squared projected norms): member ``idx[i]`` fixed,
        the candidates after it projected off it."""
        lv2 = node.lv.copy()
        Ps2 = []
        for w in range(len(node.Ps)):
            p = node.Ps[w][i]
            nrm = np.sqrt(n2s[w][i])
            lv2[w] += np.log(nrm + self.infl * node.wn[w][i])
            rest = node.Ps[w][i + 1:]
            if nrm > 0:
                u = p / nrm
                rest = rest - np.outer(rest @ u, u)
            Ps2.append(rest)           # p_i = 0 (to rounding): not projecting keeps the bound valid
        return Node(node.fixed + (int(node.idx[i]),), lv2, node.idx[i + 1:], Ps2, [x[i + 1:] for x in node.wn],
                    node.r - 1)

    def _expand(self, tree, node: Node, cap: float = np.inf) -> Children | None:
        """Expand a node with r ≥ 2 members to choose: score its leaves (r = 2) or return its
        children and their bounds (r ≥ 3)."""
        node, n2s, vals, pairs = self._bound(node, cap, tree.incumbent.need)
        if pairs is not None:
            self._pair_leaves(tree, node, *pairs)
            return None
        m, k = len(node.idx), node.r - 1
        return Children(vals, self.binom[m - 1 - np.arange(m), k], (node, n2s))

    def _bound(self, node: Node, cap: float, need: float, values: bool = False):
        """The node (r ≥ 2) sorted, its squared projected norms and its children's bounds (val;
        −∞: screened out below ``need``); at r = 2 instead the leaves that reach ``need`` (rows
        ``live``, mask ``sel``), or with ``values`` the best leaf of each child as its bound."""
        g = self.space.g
        node, n2s, nrms, infl, s_up, key = self._sorted(node)
        m, k = len(node.idx), node.r - 1
        heads, cheap = hadamard_screen(node.lv, s_up, key, k, g)
        live = np.flatnonzero(cheap >= need)
        Qs = projected_squares(node.Ps, n2s, nrms, infl, live)
        vals = np.full(m, -np.inf)
        if node.r == 2:
            if not values:
                return node, n2s, None, (live, pair_screen(need, heads, Qs, live, g))
            if len(live):
                vals[live] = np.minimum(np.minimum(pair_values(heads, Qs, live, g).max(axis=1), cheap[live]), cap)
            return node, n2s, vals, None
        vals[live] = np.minimum(np.minimum(child_bounds(heads, Qs, live, k, g), cheap[live]), cap)
        if self.zw is not None:
            alive = live[vals[live] >= need]
            if len(alive):
                zs = [z[node.idx] for z in self.zw]
                vals[alive] = np.minimum(vals[alive], metric_child_bounds(node.lv, node.Ps, zs, alive, k,
                                                                          len(node.fixed), self.node_iters, g))
        return node, n2s, vals, None

    def _sorted(self, node: Node):
        """The node with its candidates sorted by inflated projected norm (largest first), and per
        window their squared and plain norms, error allowances and inflated norms; the sort key."""
        nw = len(node.Ps)
        n2s = [np.einsum("ij,ij->i", p, p) for p in node.Ps]
        nrms = [np.sqrt(x) for x in n2s]
        infl = [self.infl * x for x in node.wn]              # absolute error allowance of each norm
        s_up = [nrms[w] + infl[w] for w in range(nw)]        # inflated projected norms
        key = s_up[0] if self.space.g == 1 else s_up[0] * s_up[1]      # the nominal model's
        order = np.argsort(-key, kind="stable")
        node = Node(node.fixed, node.lv, node.idx[order], [p[order] for p in node.Ps], [x[order] for x in node.wn],
                    node.r)
        n2s, nrms, infl, s_up = ([x[order] for x in y] for y in (n2s, nrms, infl, s_up))
        return node, n2s, nrms, infl, s_up, key[order]

    def _pair_leaves(self, tree, node: Node, live: np.ndarray, sel: np.ndarray) -> None:
        """r = 2: the leaves {a_i, a_j} of the rows that passed the screen and may beat the incumbent
        (``sel``) go to the scorer."""
        m = len(node.idx)
        ii, jj = np.nonzero(sel)
        sets = np.empty((len(ii), self.space.n_a), dtype=np.int64)
        if len(node.fixed):
            sets[:, :len(node.fixed)] = node.fixed
        sets[:, -2], sets[:, -1] = node.idx[live[ii]], node.idx[jj]
        tree.count(scored=len(ii), pruned=m * (m - 1) // 2 - len(ii))
        tree.incumbent.offer(np.sort(sets, axis=1), leaves=True)

    def _leaves(self, tree, F, chosen, m):
        sets = np.empty((len(chosen), self.space.n_a), dtype=np.int64)
        if len(F):
            sets[:, :len(F)] = F
        sets[:, -1] = chosen
        tree.count(scored=len(chosen), pruned=m - len(chosen))
        tree.incumbent.offer(np.sort(sets, axis=1), leaves=True)


class ClusterBranching:
    """Cluster branching for the tree driver (best first): member counts of intervals of
    neighbouring candidates (``branching="cluster"``, :mod:`cmsoc.placement.bnb`).

    A node is a list of intervals I of the allowed candidates (in index order: neighbours on a
    strip or a line of nodes are neighbouring indices), each with a count c_I ≥ 1; its leaves are
    the sets F ∪ R (F required) with exactly c_I members of R in each I and none elsewhere —
    Π C(|I|, c_I) of them.  Branching halves the largest interval not taken whole, I = I₁ ∪ I₂,
    into the children c₁ = |R ∩ I₁| = max(0, c_I − |I₂|) … min(c_I, |I₁|): every leaf lies in
    exactly one child.  A node's bound (:func:`~.volume_bounds.cluster_bound`) is the metric bound
    with the counts kept — vol(S)² ≤ det M · Π_{j∈S} ℓ_j(M) ≤ det M · Π_f ℓ_f · Π_I (the c_I
    largest ℓ_j in I) for every M ≻ 0 — with M the weights of the relaxation that keeps the
    counts (Frank–Wolfe, its linear step the c_I largest leverages per interval), started from
    the parent's.  Where neighbours are nearly collinear, 0/1 branching leaves the relaxation
    unchanged (a neighbour takes the weight), while a count per interval confines it: on the
    cos-participation strip the bound of the optimum's counts over intervals of 25 of 400
    candidates is within 0.4 % of the optimum volume, the root's 60 % above it.

    Search (the driver's best first): the open node of the largest bound next, so the least upper
    bound over the open nodes — the bound reported at the time limit — only falls; beyond
    ``max_open`` open nodes or ``max_bytes`` of their stored weights (4 bytes per candidate of a
    node: at most ~1 GB with the pending depth-first ones) new nodes are searched depth first,
    which keeps at most depth × (n_a + 1) of them.  A node of at most ``leaf_limit`` leaves
    (default 2048) is enumerated and its sets scored.
    """

    iters = 3                # Frank–Wolfe steps per child, from the parent's weights (3–5 fastest measured)
    root_iters = 60
    max_open = 200_000       # open nodes kept best first ...
    max_bytes = 256 << 20    # ... and the bytes of their stored weights (float32, the node's candidates)

    def __init__(self, space: Space, leaf_limit: int = 2048):
        self.space, self.leaf_limit = space, leaf_limit
        self.req = np.array(space.require, dtype=np.int64)
        self.Ws = [w[space.allowed] for w in space.windows]
        self.Fs = [w[self.req] for w in space.windows]

    def root(self, tree) -> Children | None:
        """The root as the one open child (the driver's ``root``), or its sets scored."""
        tree.count(pruned=self.space.idle_sets)
        r, m = self.space.r, len(self.space.allowed)
        if r == 0:
            tree.incumbent.offer(self.req[None].copy(), leaves=True)
            tree.count(scored=1)
            return None
        if m < r:
            return None
        return self._children(tree, [((0, m, r),)], None, np.inf, self.root_iters)

    def expand(self, tree, child) -> Children | None:
        """The children of an open node (the driver's ``expand``): its largest split interval halved."""
        ch, i = child
        node, zs = ch.data[i]
        ch.data[i] = None                               # its weights are not needed again
        sizes = [hi - lo if c < hi - lo else 0 for lo, hi, c in node]
        k = int(np.argmax(sizes))
        lo, hi, c = node[k]
        mid = (lo + hi) // 2
        zfull = None
        if zs is not None:
            act = _members(node)
            zfull = [np.zeros(len(self.space.allowed)) for _ in zs]
            for zf, z in zip(zfull, zs):
                zf[act] = z
        kids = [node[:k] + tuple(iv for iv in ((lo, mid, c1), (mid, hi, c - c1)) if iv[2] > 0) + node[k + 1:]
                for c1 in range(max(0, c - (hi - mid)), min(c, mid - lo) + 1)]
        return self._children(tree, kids, zfull, ch.bounds[i], self.iters)

    def _children(self, tree, nodes: list, zfull, cap: float, iters: int) -> Children | None:
        """Score the small nodes' sets; bound the others (at most ``cap``) as open children."""
        bounds, leaves, data, nbytes = [], [], [], []
        for node in nodes:
            n_leaves = 1
            for lo, hi, c in node:
                n_leaves *= comb(hi - lo, c)
            if n_leaves <= self.leaf_limit:
                self._leaves(tree, node, n_leaves)
                continue
            val, z = self._bound(node, zfull, iters)
            z = [x.astype(np.float32) for x in z]
            bounds.append(min(val, cap))
            leaves.append(n_leaves)
            data.append((node, z))
            nbytes.append(sum(x.nbytes for x in z))
        if not bounds:
            return None
        return Children(np.array(bounds), np.array(leaves, dtype=object if max(leaves) >= 2 ** 62 else np.int64),
                        data, nbytes=np.array(nbytes))

    def _bound(self, node: tuple, zfull, iters: int):
        """The cluster bound of a node (val) and its relaxation's weights."""
        act = _members(node)
        sizes = np.array([hi - lo for lo, hi, _ in node])
        starts = np.concatenate([[0], np.cumsum(sizes)[:-1]])
        seg = np.repeat(np.arange(len(node)), sizes)
        counts = np.array([c for _, _, c in node])
        zs = None
        if zfull is not None:
            zs = [_fill(zf[act], starts, seg, counts) for zf in zfull]
        return cluster_bound([W[act] for W in self.Ws], self.Fs, starts, seg, counts, zs, iters, self.space.g)

    def _leaves(self, tree, node: tuple, leaves: int) -> None:
        parts = [subsets(hi - lo, c) + lo for lo, hi, c in node]
        pos = parts[0]
        for p in parts[1:]:
            pos = np.hstack([np.repeat(pos, len(p), axis=0), np.tile(p, (len(pos), 1))])
        sets = np.hstack([np.broadcast_to(self.req, (len(pos), len(self.req))), self.space.allowed[pos]])
        tree.count(scored=leaves)
        tree.incumbent.offer(np.sort(sets, axis=1), leaves=True)


def _members(node: tuple) -> np.ndarray:
    """The positions (in the allowed candidates) of a cluster node's intervals, concatenated."""
    return np.concatenate([np.arange(lo, hi) for lo, hi, _ in node])


def _fill(z: np.ndarray, starts: np.ndarray, seg: np.ndarray, counts: np.ndarray) -> np.ndarray:
    """Weights made feasible for the counts: each segment's scaled to sum to its count, capped at 1
    (a few rescalings; uniform where a segment had none)."""
    z = np.maximum(z, 0.0) + 1e-9
    for _ in range(8):
        tot = np.add.reduceat(z, starts)
        z = np.minimum(z * (counts / tot)[seg], 1.0)
    return z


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
