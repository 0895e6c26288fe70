"""``cmsoc.select``: the certified placement engine on any candidate × mode matrix.

(The module is ``cmsoc.selection``: a submodule named ``select`` would shadow the function
``cmsoc.select`` once imported.)

The rows of ``basis`` (m × n) are the candidates — the sensor DOFs of a mode-shape basis (row i:
the n mode shapes at DOF i), or actuators' modal participation (row c = B̂[:, c]) — and its
columns the modes.  Two objectives:

* ``logdet`` (k ≥ n): maximise f(S) = log det(B_Sᵀ B_S) over the sets S of k rows — D-optimal
  sensor placement: for y = B_S η + noise (iid), the least-squares estimate of the n modal
  coordinates η has the error ellipsoid of volume ∝ det(B_SᵀB_S)^{−1/2}.  At k = n,
  f = 2 ln|det B_S|.  Engine: :mod:`cmsoc.engine.dopt` (branch and bound on the log-det
  relaxation's dual certificate), or enumeration.
* ``kappa`` (k ≤ n): minimise κ = 1/|det B_S[:, :k]| (3.5b), the effort parameter of the placement
  search, on the first k columns, as the search computes it: sets it counts as degenerate (a
  vanishing minor of k consecutive columns, so Ā cannot be normalised) are never chosen.
  Engine: :func:`cmsoc.placement.bnb.branch_and_bound`, or enumeration.  At k = n both objectives
  choose the same set, log det = −2 ln κ.
* ``entropy`` (``basis`` a covariance C, n × n, symmetric positive semi-definite; 1 ≤ k ≤ n):
  maximum-entropy sampling, maximise log det C[S, S] over the k × k principal submatrices — the
  classic benchmark of this family (the κ objective is it on B̂ᵀB̂ with k = n_a).  Engine:
  :func:`cmsoc.engine.solve_mesp` (the factorization bound DDFact with its dual certificate, its
  complementary form, linx; variable fixing; best-first tree), or enumeration.

Statuses, as in the search: ``exhaustive`` (every set scored), ``proven_optimal`` (branch and
bound closed), ``time_limit`` (stopped: ``bound`` still bounds every set).  ``gap``: for
``logdet`` bound − value in nats of log det; for ``kappa`` κ/κ_bound − 1.  Spaces of at most
``EXHAUSTIVE_LIMIT`` sets are enumerated under ``method="auto"``.

Why not QR alone: QR with column pivoting (python-sensors' ``QR`` optimiser) is the greedy
maximum-volume heuristic — exact in nothing, with no bound; beyond k = n its pivots rank the
rows by what rounding leaves of them, so its log det barely grows with k (docs/select.md has
the figures on the shipped models).
"""

from __future__ import annotations

import numbers
import time
from dataclasses import dataclass
from math import comb

import numpy as np

from .errors import InputError
from .engine.subsets import combination_chunks
from .engine.dopt import EXHAUSTIVE_LIMIT, d_optimal

__all__ = ["Selection", "select", "OBJECTIVES", "METHODS"]

OBJECTIVES = ("logdet", "kappa", "entropy")
METHODS = ("auto", "exhaustive", "branch_and_bound")
ENUMERATION_MAX = 20 * EXHAUSTIVE_LIMIT    # sets ``method="exhaustive"`` accepts (≈ 10–20 s at n = 8)


@dataclass(frozen=True, eq=False)
class Selection:
    """The rows chosen by :func:`select` and what is proven about them.

    Attributes
    ----------
    indices : tuple of int
        The chosen rows of ``basis``, ascending.
    value : float
        ``logdet``: log det(B_SᵀB_S) [nats]; ``kappa``: κ = 1/|det B_S[:, :k]|; ``entropy``:
        log det C[S, S] [nats].
    status : str
        ``exhaustive``, ``proven_optimal`` or ``time_limit``.
    bound : float
        ``logdet``: an upper bound on every set's log det; ``kappa``: a lower bound on every set's κ
        (= ``value`` unless stopped at the time limit).
    gap : float
        ``logdet``: bound − value [nats]; ``kappa``: κ/κ_bound − 1.  0 when proven.
    objective, k, method : the problem and the engine that solved it
        (``exhaustive``, ``branch_and_bound`` for κ, ``d_optimal`` for log det, ``mesp`` for entropy,
        ``rules`` for any objective with groups, regions or spacing).
    n_sets : int
        Size of the search space (sets holding ``require``, none of ``exclude``; with groups, the
        unions of whole groups of k rows, regions and spacing not applied).
    nodes : int
        Branch-and-bound nodes (0 for enumeration).
    elapsed : float
        Wall time [s].
    leverage : tuple of float
        ``logdet``: ℓ_i = b_iᵀ(B_SᵀB_S)⁻¹b_i per chosen row (they sum to n; dropping row i
        lowers the log det by −ln(1 − ℓ_i)); empty for ``kappa``.
    """

    indices: tuple[int, ...]
    value: float
    status: str
    bound: float
    gap: float
    objective: str
    k: int
    method: str
    n_sets: int
    nodes: int = 0
    elapsed: float = 0.0
    leverage: tuple[float, ...] = ()

    @property
    def proven(self) -> bool:
        """True when ``value`` is the optimum (enumerated or proven by branch and bound)."""
        return self.status in ("exhaustive", "proven_optimal")

    def to_dict(self) -> dict:
        from .jsonout import plain
        return plain({"indices": list(self.indices), "value": self.value, "status": self.status,
                      "bound": self.bound, "gap": self.gap, "objective": self.objective, "k": self.k,
                      "method": self.method, "n_sets": self.n_sets, "nodes": self.nodes,
                      "elapsed": self.elapsed, "leverage": list(self.leverage) or None})

    def to_frame(self):
        """One row per chosen row of the basis (with its leverage for ``logdet``)."""
        import pandas as pd
        cols = {"row": list(self.indices)}
        if self.leverage:
            cols["leverage"] = list(self.leverage)
        return pd.DataFrame(cols)

    def _repr_html_(self) -> str:
        from .notebook import frame_html
        what = "log det(BₛᵀBₛ)" if self.objective == "logdet" else "κ"
        unit = " nats" if self.objective == "logdet" else ""
        gap = "" if self.proven else f", bound {self.bound:.6g}, gap {self.gap:.3g}{unit}"
        return frame_html(self.to_frame(), f"{self.k} rows: {what} = {self.value:.6g}{unit} ({self.status}{gap})",
                          [f"{self.method}, {self.n_sets} sets, {self.nodes} nodes, {self.elapsed:.3g} s"])


def select(basis, k: int, objective: str = "logdet", method: str = "auto", time_limit: float | None = None,
           require=(), exclude=(), *, groups=None, regions=None, min_distance: float | None = None,
           coordinates=None) -> Selection:
    """The best k rows of a candidate × mode matrix, with a proof (or a proven gap).

    Parameters
    ----------
    basis : array_like, (m, n)
        Rows are candidates (sensor DOFs of a mode-shape basis, actuators' participation), columns
        modes; finite.
    k : int
        Rows to choose: n ≤ k ≤ m for ``logdet``, 1 ≤ k ≤ n for ``kappa`` (both: at most the rows
        not excluded).
    objective : {"logdet", "kappa", "entropy"}
        Maximise log det(B_SᵀB_S), minimise κ = 1/|det B_S[:, :k]|, or maximise log det C[S, S] of a
        covariance ``basis`` = C (module docstring).
    method : {"auto", "exhaustive", "branch_and_bound"}
        ``auto``: enumeration when the space has at most ``EXHAUSTIVE_LIMIT`` sets, else branch
        and bound.
    time_limit : float, optional
        Seconds for the branch and bound (the warm start not counted); stopped, the result has
        status ``time_limit`` and a valid bound.
    require, exclude : iterable of int
        Rows in, or out of, every set (disjoint; at most k required; with ``groups``, whole groups).
    groups : list of lists of int, optional
        Rows chosen or dropped together (a triaxial sensor's three rows; disjoint); k counts rows.
    regions : mapping, optional
        ``{name: (rows, max_count)}``, or ``{name: {"rows": [...], "max": n}}`` / ``{"exact": n}``: at
        most (exactly) that many chosen rows among ``rows``.
    min_distance : float, optional
        No two chosen rows of different groups closer than this, by ``coordinates`` (m × d).
    coordinates : array_like, optional
        Each row's point, for ``min_distance``.

    With any of ``groups``, ``regions``, ``min_distance`` every objective is searched over the
    sets obeying them by :func:`cmsoc.engine.rules.search_rules` (the same statuses and proofs;
    ``method`` ``"rules"``) or by enumeration of those sets.

    Returns
    -------
    Selection

    Raises
    ------
    InputError
        Naming the argument: a basis that is not a finite 2-D array (or whose allowed rows span
        fewer than n directions for ``logdet``), k out of range, an unknown objective or method,
        a time limit that is not positive, rows out of range or both required and excluded.

    Examples
    --------
    >>> import numpy as np, cmsoc
    >>> x = np.linspace(0, 1, 20)
    >>> basis = np.sin(np.pi * np.outer(x, [1, 2, 3]))          # 3 mode shapes at 20 points
    >>> s = cmsoc.select(basis, 5)
    >>> s.status, len(s.indices), s.n_sets
    ('exhaustive', 5, 15504)
    >>> x = np.linspace(0, 1, 30)
    >>> s = cmsoc.select(np.sin(np.pi * np.outer(x, [1, 2, 3, 4])), 6)   # C(30, 6) = 593 775 sets
    >>> s.status, s.gap
    ('proven_optimal', 0.0)
    """
    t0 = time.perf_counter()
    B = _basis(basis)
    m, n = B.shape
    objective, method = _choice(objective, OBJECTIVES, "objective"), _choice(method, METHODS, "method")
    time_limit = _time_limit(time_limit)
    req, exc = _rows(require, m, "require"), _rows(exclude, m, "exclude")
    both = sorted(set(req) & set(exc))
    if both:
        raise InputError("require", f"rows both required and excluded: {both}")
    if groups is not None or regions is not None or min_distance is not None:
        rules = _rules(m, groups, regions, min_distance, coordinates)
        return _ruled(B, k, objective, method, time_limit, req, exc, rules, t0)
    if objective == "entropy":
        return _entropy(B, k, req, exc, time_limit, method, t0)
    k = _k(k, n, m - len(exc), objective)
    if len(req) > k:
        raise InputError("require", f"{len(req)} rows required, more than k = {k}")
    n_sets = comb(m - len(exc) - len(req), k - len(req))
    enumerate_ = method == "exhaustive" or (method == "auto" and n_sets <= EXHAUSTIVE_LIMIT)
    if enumerate_ and n_sets > ENUMERATION_MAX:
        raise InputError("method", f"{n_sets} sets are too many to enumerate (at most {ENUMERATION_MAX}): "
                                   "use 'branch_and_bound' or 'auto'")
    if objective == "logdet":
        return _logdet(B, k, req, exc, time_limit, enumerate_, n_sets, t0)
    return _kappa(B, k, req, exc, time_limit, enumerate_, n_sets, t0)


def _covariance(C) -> None:
    """InputError unless ``C`` (the basis of objective 'entropy') is a covariance matrix."""
    from .tolerances import SYMMETRY_RTOL

    m, n = C.shape
    if m != n:
        raise InputError("basis", f"objective 'entropy' takes a covariance matrix: square, got {m} × {n}")
    scale = float(np.abs(C).max()) if C.size else 0.0
    if np.abs(C - C.T).max(initial=0.0) > SYMMETRY_RTOL * max(scale, 1e-300):
        raise InputError("basis", "objective 'entropy' takes a covariance matrix: it is not symmetric")
    if n and float(np.linalg.eigvalsh(C)[0]) < -1e3 * np.finfo(float).eps * n * max(scale, 1e-300):
        raise InputError("basis", "objective 'entropy' takes a covariance matrix: it is not positive semi-definite")


def _entropy(C, k, req, exc, time_limit, method, t0) -> Selection:
    """Maximum-entropy sampling on the covariance ``C`` (:func:`cmsoc.engine.solve_mesp`)."""
    from .engine import solve_mesp

    _covariance(C)
    n = C.shape[0]
    if isinstance(k, bool) or not isinstance(k, numbers.Integral) or not 1 <= int(k) <= n - len(exc):
        raise InputError("k", f"must be an integer in 1..{n - len(exc)} (the rows not excluded), got {k!r}")
    k = int(k)
    if len(req) > k:
        raise InputError("require", f"{len(req)} rows required, more than k = {k}")
    n_sets = comb(n - len(exc) - len(req), k - len(req))
    limit = {"exhaustive": ENUMERATION_MAX, "branch_and_bound": 0}.get(method, EXHAUSTIVE_LIMIT)
    if method == "exhaustive" and n_sets > ENUMERATION_MAX:
        raise InputError("method", f"{n_sets} sets are too many to enumerate (at most {ENUMERATION_MAX}): "
                                   "use 'branch_and_bound' or 'auto'")
    try:
        r = solve_mesp(C, k, require=req, exclude=exc, time_limit=time_limit, exhaustive_limit=limit)
    except ValueError as err:
        raise InputError("basis", str(err)) from None
    return Selection(tuple(r.indices), r.value, r.status, r.bound, r.gap, "entropy", k,
                     "exhaustive" if r.status == "exhaustive" else "mesp", n_sets, r.nodes,
                     time.perf_counter() - t0)


def _rules(m: int, groups, regions, min_distance, coordinates):
    """The :class:`~cmsoc.engine.rules.Rules` of the arguments (InputError naming the one at fault)."""
    from .engine.rules import Region, Rules

    try:
        gs = [] if groups is None else [list(_rows(g, m, "groups")) for g in groups]
    except TypeError:
        raise InputError("groups", f"must be a list of lists of row indices, got {groups!r}") from None
    regs = []
    if regions is not None:
        if not hasattr(regions, "items"):
            raise InputError("regions", "must be a mapping {name: (rows, max_count)}")
        for name, spec in regions.items():
            if isinstance(spec, dict):
                unknown = set(spec) - {"rows", "max", "exact"}
                if unknown or ("max" in spec) == ("exact" in spec) or "rows" not in spec:
                    raise InputError(f"regions.{name}", 'must be {"rows": [...], "max": n} or {"rows": [...], '
                                                        '"exact": n}')
                rows, count, exact = spec["rows"], spec.get("max", spec.get("exact")), "exact" in spec
            elif isinstance(spec, (tuple, list)) and len(spec) == 2:
                (rows, count), exact = spec, False
            else:
                raise InputError(f"regions.{name}", "must be (rows, max_count) or a mapping with rows and max / exact")
            if isinstance(count, bool) or not isinstance(count, numbers.Integral) or count < 0:
                raise InputError(f"regions.{name}", f"the count must be an integer ≥ 0, got {count!r}")
            regs.append(Region(str(name), _rows(rows, m, f"regions.{name}"), int(count), exact))
    if min_distance is not None and (isinstance(min_distance, bool) or not isinstance(min_distance, numbers.Real)):
        raise InputError("min_distance", f"must be a positive number, got {min_distance!r}")
    try:
        return Rules.of(m, gs, regs, min_distance, coordinates)
    except ValueError as err:
        field = "groups" if "group" in str(err) or "two groups" in str(err) else \
            "coordinates" if "coordinates" in str(err) else "min_distance"
        raise InputError(field, str(err)) from None


def _ruled(B, k, objective, method, time_limit, req, exc, rules, t0) -> Selection:
    """Every objective over the sets obeying the rules (:func:`cmsoc.engine.rules.search_rules`)."""
    from .engine.rules import space_of, search_rules
    from .engine.rule_objectives import Entropy, LogDet

    m, n = B.shape
    if isinstance(k, bool) or not isinstance(k, numbers.Integral):
        raise InputError("k", f"must be an integer, got {k!r}")
    k = int(k)
    if objective == "entropy":
        _covariance(B)
        if not 1 <= k <= m:
            raise InputError("k", f"must be in 1..{m}, got {k}")
        obj = Entropy(B)
    else:
        k = _k(k, n, m - len(exc), objective)
        if objective == "logdet":
            obj = LogDet(B, np.setdiff1d(np.arange(m), exc), "exclude" if exc else "basis")
        else:
            from .placement.ruled import VolumeObjective
            from .placement.scoring import Scorer

            obj = VolumeObjective(Scorer(B, k), "kappa")
    try:
        _, free, r = space_of(rules, k, req, exc)
    except ValueError as err:
        raise InputError("require", str(err)) from None
    n_sets = rules.count(free, r)
    enumerate_ = method == "exhaustive" or (method == "auto" and n_sets <= EXHAUSTIVE_LIMIT)
    if enumerate_ and n_sets > ENUMERATION_MAX:
        raise InputError("method", f"{n_sets} sets are too many to enumerate (at most {ENUMERATION_MAX}): "
                                   "use 'branch_and_bound' or 'auto'")
    res = search_rules(obj, rules, k, require=req, exclude=exc, time_limit=time_limit, exhaustive=enumerate_)
    if res.best_set is None and res.status != "time_limit":
        raise InputError(rules.binding, f"no set of {k} rows obeys the groups, regions and spacing")
    return _ruled_selection(B, k, objective, res, n_sets, enumerate_, getattr(obj, "offset", 0.0), t0)


def _ruled_selection(B, k, objective, res, n_sets, enumerated, offset, t0) -> Selection:
    method = "exhaustive" if enumerated else "rules"
    if objective not in ("logdet", "entropy"):                 # κ: the val is −ln κ
        value = float(np.exp(-res.value)) if res.best_set is not None else float("inf")
        bound = value if res.status != "time_limit" else float(np.exp(-res.bound))
        gap = value / bound - 1.0 if bound > 0 and np.isfinite(value) else float("inf")
    else:
        value, bound = res.value + offset, res.bound + offset
        gap = bound - value if res.status == "time_limit" else 0.0
        bound = value if res.status != "time_limit" else bound
    lev = ()
    if objective == "logdet" and res.best_set is not None:
        q = np.linalg.qr(B[np.array(res.best_set, dtype=np.int64)])[0]
        lev = tuple(float(v) for v in np.einsum("ij,ij->i", q, q))
    return Selection(tuple(res.best_set or ()), value, res.status, bound, 0.0 if res.status != "time_limit" else gap,
                     objective, k, method, n_sets, res.nodes, time.perf_counter() - t0, lev)


def _logdet(B, k, req, exc, time_limit, enumerate_, n_sets, t0) -> Selection:
    r = d_optimal(B, k, require=req, exclude=exc, time_limit=time_limit,
                  method="exhaustive" if enumerate_ else "branch_and_bound")
    if r.best_set is None:                           # only when stopped before any set was scored
        return Selection((), -np.inf, r.status, r.bound, np.inf, "logdet", k, "d_optimal", n_sets, r.nodes,
                         time.perf_counter() - t0)
    q = np.linalg.qr(B[np.array(r.best_set, dtype=np.int64)])[0]      # B_S = QR: ℓ_i = ‖row i of Q‖²
    lev = np.einsum("ij,ij->i", q, q)
    return Selection(tuple(r.best_set), r.value, r.status, r.bound, r.gap, "logdet", k,
                     "exhaustive" if enumerate_ else "d_optimal", n_sets, r.nodes, time.perf_counter() - t0,
                     tuple(float(v) for v in lev))


def _kappa(B, k, req, exc, time_limit, enumerate_, n_sets, t0) -> Selection:
    if enumerate_:
        S, kappa = _kappa_exhaustive(B, k, req, exc)
        if S is None:
            raise InputError("basis", f"every set of {k} rows is degenerate: κ is undefined")
        return Selection(S, kappa, "exhaustive", kappa, 0.0, "kappa", k, "exhaustive", n_sets, 0,
                         time.perf_counter() - t0)
    from .placement.bnb import BnBOptions, branch_and_bound
    r = branch_and_bound(B, k, "kappa", BnBOptions(time_limit=time_limit, require=req, exclude=exc))
    if r.best_set is None:
        if r.proven:
            raise InputError("basis", f"every set of {k} rows is degenerate: κ is undefined")
        return Selection((), float("inf"), r.status, r.bound, float("inf"), "kappa", k, "branch_and_bound",
                         n_sets, r.nodes, time.perf_counter() - t0)
    return Selection(tuple(int(i) for i in r.best_set), r.best_value, r.status, r.bound, r.gap, "kappa", k,
                     "branch_and_bound", n_sets, r.nodes, time.perf_counter() - t0)


def _kappa_exhaustive(B, k, req, exc):
    """Every set scored by the search's scorer: the least κ among the non-degenerate sets, ties to
    the lexicographically smallest set (as the search's exhaustive tally)."""
    from .placement.scoring import Scorer

    scorer = Scorer(B, k)
    free = np.array([i for i in range(len(B)) if i not in set(exc) | set(req)], dtype=np.int64)
    best, best_set = np.inf, None
    r = k - len(req)
    for chunk in combination_chunks(len(free), r, 1 << 14):
        sets = np.sort(np.hstack([np.broadcast_to(np.array(req, np.int64), (len(chunk), len(req))), free[chunk]]),
                       axis=1)
        s = scorer(sets)
        kap = np.where(s.degenerate | ~np.isfinite(s.kappa), np.inf, s.kappa)
        top = kap.min()
        if not np.isfinite(top) or top > best:
            continue
        ties = sets[kap == top]
        cand = tuple(int(x) for x in ties[np.lexsort(ties.T[::-1])[0]])
        if top < best or cand < best_set:
            best, best_set = float(top), cand
    return best_set, best


def _basis(basis) -> np.ndarray:
    try:
        if np.iscomplexobj(np.asarray(basis)):
            complex_ = True
        else:
            complex_, B = False, np.array(basis, dtype=float)
    except (TypeError, ValueError):
        raise InputError("basis", "must be a 2-D array of numbers (rows: candidates, columns: modes)") from None
    if complex_:
        raise InputError("basis", "has complex entries: the basis must be real (mode shapes of an undamped model)")
    if B.ndim != 2 or not B.size:
        raise InputError("basis", f"must be a non-empty 2-D array (rows: candidates, columns: modes), "
                                  f"got shape {B.shape}")
    if not np.isfinite(B).all():
        bad = np.argwhere(~np.isfinite(B))[0]
        raise InputError("basis", f"must be finite: entry ({bad[0]}, {bad[1]}) is {B[tuple(bad)]}")
    return B


def _choice(value, allowed, field):
    if value not in allowed:
        raise InputError(field, f"must be one of {', '.join(allowed)}, got {value!r}")
    return value


def _time_limit(value):
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not np.isfinite(value) or value <= 0:
        raise InputError("time_limit", f"must be a positive number of seconds, got {value!r}")
    return float(value)


def _rows(values, m: int, field: str) -> tuple[int, ...]:
    try:
        if isinstance(values, (str, bytes)):
            raise TypeError
        items = list(np.ravel(values)) if isinstance(values, np.ndarray) else list(values)
    except TypeError:
        raise InputError(field, f"must be a sequence of row indices, got {values!r}") from None
    out = set()
    for v in items:
        if isinstance(v, (bool, np.bool_)) or not isinstance(v, numbers.Integral):
            raise InputError(field, f"row indices must be integers, got {v!r}")
        if not 0 <= int(v) < m:
            raise InputError(field, f"row {int(v)} is out of range 0..{m - 1}")
        out.add(int(v))
    return tuple(sorted(out))


def _k(k, n: int, m_allowed: int, objective: str) -> int:
    if isinstance(k, bool) or not isinstance(k, numbers.Integral):
        raise InputError("k", f"must be an integer, got {k!r}")
    k = int(k)
    many = objective == "logdet"                 # log det takes k ≥ n rows, κ at most n
    lo, hi = (n, m_allowed) if many else (1, min(n, m_allowed))
    if not lo <= k <= hi:
        why = (f"log det(B_SᵀB_S) needs k ≥ n = {n} columns (objective 'kappa' takes fewer)" if many and k < n else
               f"κ takes 1 ≤ k ≤ n = {n} columns (objective 'logdet' takes more)" if not many and k > n
               else f"only {m_allowed} rows may be chosen")
        raise InputError("k", f"must be in {lo}..{hi}, got {k}: {why}")
    return k
