"""Bundles, regions and spacing in the placement search: the rules of ``[search]`` on the candidates,
κ and the score as rule objectives, and the four methods over the admissible sets.

The rules (:mod:`cmsoc.engine.rules`): ``bundles = "node"`` makes the point-force candidates at one
node (``candidates = "translations"``, or a list of point actuators) one unit, chosen or dropped
together; ``[[search.regions]]`` caps (``max``) or fixes (``exact``) how many chosen candidates lie
among given ones; ``min_distance`` keeps chosen candidates of different units apart (members and
pairs by their midpoints, point forces by their node, beam positions by x).  n_a counts actuators,
so a triaxial bundle is three of them.

Methods, each the :mod:`.methods` protocol (``run(problem, tally) -> Certificate``) and each over
the admissible sets only:

* exhaustive — every admissible set (:func:`~cmsoc.engine.rules.admissible_sets`) scored into the
  tally: the front, the top-K and the best are those of the admissible sets;
* branch and bound — the unit branching of :func:`~cmsoc.engine.rules.search_rules` with the volume
  bounds of :mod:`cmsoc.engine.volume_bounds` (Hadamard in each window, the score's joint form, the
  worst case's least over the models), their member sums bounded over unions of units
  (:meth:`~cmsoc.engine.rules.Rules.top`); seeded by the local search;
* local — unit swaps (:func:`~cmsoc.engine.rules.unit_swaps`) from the greedy start and seeded random
  admissible starts; every set scored joins the tally (no proof; for κ the convex relaxation's
  bound over all sets, which holds over the admissible ones too);
* Dask — branch and bound scaled out along the in-process unit tree (:mod:`cmsoc.engine.scale_out`:
  its open nodes as tasks, re-split every slice; the same set and value as in process); exhaustive
  as one task per subtree, the first units of the root order each in or out.
"""

from __future__ import annotations

import dataclasses
import math
from typing import Callable

import numpy as np

from ..engine.rules import Region, Rules, admissible_sets, greedy_start, root_order, search_rules, unit_swaps
from ..engine.volume import Space
from ..engine.relaxation import relaxation_weights
from ..engine.volume_bounds import inflation, root_bound
from ..errors import InputError
from .methods import METHODS, Certificate, _optimum, _scored_within
from .tally import row_keys
from .objective import objective as as_objective

__all__ = ["VolumeObjective", "rules_of", "RULED_METHODS", "method_of"]

_KEYS = {"min_distance": "min_distance", "regions": "regions", "groups": "bundles"}   # the rules' [search] keys
RESTARTS = 8            # local search: random admissible starts besides the greedy one
SPLIT_TASKS = 4         # Dask exhaustive: subtrees per worker (2^d ≥ this × workers, d units fixed in or out)
METRIC_STEPS = 30       # Frank–Wolfe steps of a node's metric (any weights give a valid bound)
METRIC_UNITS = 3        # ... computed where at least this many units are still to choose (as member branching:
                        # r ≥ 3; two bundles left: 2.6 s against 1.0 s on the mast's point forces)


def rules_of(model, c, role, index: Callable[[list, str], list[int]]) -> Rules | None:
    """The rules of the candidates ``c`` from the search's candidate role (None: no rule);
    ``index(names, key)`` the candidates' indices of names (InputError naming ``search.<key>``)."""
    groups = []
    if role.bundles == "node":
        by_node: dict = {}
        for i, a in enumerate(c.actuators):
            if a.kind == "point":
                by_node.setdefault(a.nodes[0], []).append(i)
        groups = [g for g in by_node.values() if len(g) > 1]
        if not groups:
            raise InputError("search.bundles", "no node has two or more point-force candidates to bundle")
    regions = [Region(r.name, tuple(index(list(r.candidates), f"regions[{j}].candidates")), r.count,
                      r.exact is not None) for j, r in enumerate(role.regions)]
    coords = None
    if role.min_distance is not None:
        from .candidates import coordinates

        coords = coordinates(model, c)
    if not groups and not regions and role.min_distance is None:
        return None
    return Rules.of(len(c), groups, regions, role.min_distance, coords)


class VolumeObjective:
    """κ or the score of sets of ``scorer.n_a`` candidates as a rule objective: val = −ln κ, or
    −score (−∞ where degenerate); the bound the least of the volume bounds' Hadamard and metric forms
    (the metric of the node's log-det relaxation weights, a few Frank–Wolfe steps: any weights are
    valid), their member sums bounded by the rules (module docstring)."""

    def __init__(self, scorer, objective: str):
        self.scorer, self.obj = scorer, as_objective(objective)
        self.models = [s.b for s in scorer.scorers] if hasattr(scorer, "scorers") else [scorer.b]
        n_m = self.models[0].shape[1]
        self.n_a = scorer.n_a
        self.windows = self.obj.windows(n_m, self.n_a)
        self.idle = np.zeros(len(self.models[0]), dtype=bool)

    def values(self, sets: np.ndarray) -> np.ndarray:
        f = self.obj.internal(self.scorer(np.asarray(sets, dtype=np.int64)))
        return np.where(np.isfinite(f), -f, -np.inf)

    def bound(self, fixed: np.ndarray, free: np.ndarray, r: int, top, need: float = -math.inf, units: int = 3):
        out = np.setdiff1d(np.arange(len(self.idle)), np.concatenate([fixed, free]))
        space = Space.of(self.models, self.n_a, self.windows, self.idle, fixed, out)
        node = space.root()
        infl = inflation(self.n_a)
        ub = root_bound(node.lv, node.Ps, node.wn, infl, r, None, len(fixed), space.g, top=top)
        with np.errstate(divide="ignore"):
            g = np.log(np.linalg.norm(node.Ps[0], axis=1) + infl * node.wn[0])
        g = np.where(np.isfinite(g), g, -1e300)
        if ub < need or units < METRIC_UNITS or len(free) <= r:
            return float(ub), g                     # Hadamard prunes, or too few units left to pay for the metric
        zs = [relaxation_weights(Pm, r, METRIC_STEPS) for Pm in node.Ps]
        return float(root_bound(node.lv, node.Ps, node.wn, infl, r, zs, len(fixed), space.g, top=top)), g

    def reported(self, val: float) -> float:
        """The objective's value (κ, or the score) of a val."""
        return self.obj.reported(-val) if math.isfinite(val) else (math.inf if val < 0 else -math.inf)


def _certificate(problem, res, notes=(), engine="in-process", near=None, tally=None):
    """The certificate of a rules search: a proven optimum's bound is the tally's best value itself."""
    obj = VolumeObjective(problem.scorer, problem.options.objective)
    best, bound = obj.reported(res.value), obj.reported(res.bound)
    proven = res.status in ("exhaustive", "proven_optimal")
    bound = (_optimum(problem, tally, best) if tally is not None else best) if proven else bound
    gap = 0.0 if proven else obj.obj.gap(best, bound)
    if res.screened:
        notes = (*notes, f"{res.screened:,} of the {res.total:,} sets of whole bundles break a region or the spacing "
                         "(screened by the rules)")
    return Certificate(res.status, bound if res.best_set is not None else None, gap, res.pruned, 0, tuple(notes),
                       engine, near, res.near_complete)


def _band(problem) -> tuple[float, int]:
    """The near-optimal band in val (ln(1 + ε) for κ, ε for the score) and the catalogue's cap."""
    cfg = problem.options
    if cfg.near_optimal is None:
        return 0.0, 0
    eps = float(cfg.near_optimal)
    return (math.log1p(eps) if as_objective(cfg.objective).ratio else eps), cfg.near_optimal_max


def _near(problem, res):
    if not res.near:
        return None
    return problem.scorer(np.array([S for S, _ in res.near], dtype=np.int64))


def ruled_exhaustive(problem, tally):
    """Every admissible set scored into the tally (module docstring)."""
    rules = problem.rules
    report = problem.report
    free, r = _free(rules, problem)
    total = rules.count(free, r)
    done = screened = 0
    for rows, out in admissible_sets(rules, problem.n_a, problem.require, chunk=problem.options.chunk_size):
        if len(rows):
            tally.add(problem.scorer(rows))
        done, screened = done + len(rows) + out, screened + out
        if report:
            report(done, total)
    if done == screened:
        _none_admissible(problem, total)
    return _exhaustive_certificate(problem, tally, screened)


def _none_admissible(problem, total: int) -> None:
    """InputError: no set of the group obeys the rules (proven: every union of whole bundles checked)."""
    rules = problem.rules
    key = _KEYS[rules.binding]
    what = (f"none of the {total:,} unions of whole bundles of n_a = {problem.n_a} obeys the regions and the spacing"
            if total else f"no union of whole bundles has n_a = {problem.n_a} actuators (bundle sizes: "
                          f"{', '.join(str(int(x)) for x in sorted(set(rules.sizes.tolist())))})")
    raise InputError(f"search.{key}", f"group n_m = {problem.scorer.n_m}, n_a = {problem.n_a}: {what}")


def _exhaustive_certificate(problem, tally, screened: int, engine: str = "in-process"):
    """Every admissible set scored: the tally's best is the optimum; the catalogue from the tally's
    sets (complete when the band holds no more than the tally keeps)."""
    notes = () if not screened else (f"{screened:,} sets of whole bundles break a region or the spacing "
                                     "(screened by the rules)",)
    cert = Certificate("exhaustive", _optimum(problem, tally), 0.0, screened, 0, notes, engine)
    if problem.options.near_optimal is not None:
        near = _scored_within(problem, tally)
        cert = dataclasses.replace(cert, near=near, near_complete=near is not None and len(near.sets) < tally.top_k)
    return cert


def _free(rules: Rules, problem):
    from ..engine.rules import space_of

    _, free, r = space_of(rules, problem.n_a, problem.require, ())
    return free, r


def ruled_local(problem, tally, record: bool | None = True):
    """Unit swaps from the greedy start and seeded random admissible starts; every set scored joins
    the tally once.  Returns (certificate, the best sets found, the keys of the sets scored); finding
    none is an InputError, unless ``record`` is None (branch and bound then finds out)."""
    rules = problem.rules
    obj = VolumeObjective(problem.scorer, problem.options.objective)
    seen: dict = {}

    class Recording:
        def values(self, sets):
            v = obj.values(sets)
            for S, x in zip(np.asarray(sets), v):
                seen[tuple(int(i) for i in S)] = float(x)
            return v

    rng = np.random.default_rng(problem.options.seed)
    w = np.log(np.linalg.norm(obj.models[0][:, :obj.n_a], axis=1) + 1e-300)
    starts = [greedy_start(rules, problem.n_a, w, require=problem.require)]
    for _ in range(RESTARTS):
        starts.append(greedy_start(rules, problem.n_a, rng.permutation(len(w)).astype(float),
                                   require=problem.require))
    for S in {s for s in starts if s is not None}:
        unit_swaps(Recording(), rules, S, require=problem.require)
    if not seen:
        if not record:
            return Certificate("heuristic"), [], np.empty(0, np.int64)
        key = _KEYS[rules.binding]
        raise InputError(f"search.{key}", f"group n_m = {problem.scorer.n_m}, n_a = {problem.n_a}: the local search "
                                          "found no set that obeys the bundles, regions and spacing (none may exist: "
                                          "method = \"branch_and_bound\" finds out)")
    sets = np.array(sorted(seen), dtype=np.int64)
    if record is not False:
        tally.add(problem.scorer(sets))
    bound = problem.relaxation.kappa_bound if obj.obj.has_relaxation_bound else None
    best = sorted(seen.items(), key=lambda kv: (-kv[1], kv[0]))[:4]
    return Certificate("heuristic", bound), [S for S, _ in best], np.unique(row_keys(sets))


def ruled_bnb(problem, tally):
    """The local search (top-K, front, warm start), then branch and bound over the admissible sets;
    the sets it scores that the local search had not are counted (``n_scored``)."""
    _, seeds, seen = ruled_local(problem, tally, record=None)
    if problem.execution.distributed:
        return _ruled_dask(problem, tally, False, seeds)
    obj = _Counting(VolumeObjective(problem.scorer, problem.options.objective))
    band, keep = _band(problem)
    res = search_rules(obj, problem.rules, problem.n_a, require=problem.require, time_limit=problem.time_limit,
                       start=seeds, band=band, keep=keep)
    if res.best_set is None and res.status != "time_limit":
        _none_admissible(problem, res.total)
    cert = _finish(problem, tally, res)
    return dataclasses.replace(cert, n_scored=obj.new(seen))


class _Counting:
    """A rule objective that keeps the keys of the sets it scores (to count them once)."""



    def __init__(self, objective):
        self.objective, self.keys = objective, []

    def values(self, sets):
        self.keys.append(row_keys(np.asarray(sets, dtype=np.int64)))
        return self.objective.values(sets)

    def bound(self, fixed, free, r, top, need=-math.inf, units=3):
        return self.objective.bound(fixed, free, r, top, need, units)

    def new(self, known: np.ndarray) -> int:
        """The distinct sets scored that are not among ``known`` (keys)."""
        keys = np.unique(np.concatenate(self.keys)) if self.keys else np.empty(0, np.int64)
        return int(len(np.setdiff1d(keys, known)))


def _finish(problem, tally, res, engine="in-process"):
    notes = ()
    if res.best_set is not None:
        tally.include(problem.scorer(np.array([res.best_set], dtype=np.int64)))
    if res.status == "time_limit":
        notes = (f"time limit {problem.time_limit:g} s reached: the best set is proven within the gap only",)
    cert = _certificate(problem, res, notes, engine, _near(problem, res), tally)
    return dataclasses.replace(cert, n_scored=res.scored)


def ruled_exhaustive_method(problem, tally):
    if problem.execution.distributed:
        return _ruled_dask(problem, tally, True, ())
    return ruled_exhaustive(problem, tally)


def ruled_local_method(problem, tally):
    cert, _, _ = ruled_local(problem, tally)
    return cert


# -- Dask -------------------------------------------------------------------------------------------
def _subtrees(rules: Rules, problem, order: np.ndarray, n_tasks: int) -> list[tuple[list, list]]:
    """(required rows, excluded rows) of the 2^d subtrees fixing the first d units of ``order``."""
    d = max(0, min(len(order), math.ceil(math.log2(max(n_tasks, 1)))))
    out = []
    for mask in range(2 ** d):
        inside = [int(order[j]) for j in range(d) if mask >> j & 1]
        outside = [int(order[j]) for j in range(d) if not mask >> j & 1]
        out.append((sorted(set(problem.require) | set(rules.rows_of(inside).tolist())),
                    rules.rows_of(outside).tolist()))
    return out


def _exhaustive_task(scorer, rules, k, require, exclude, top_k, seed):
    """One subtree's admissible sets on a worker, as tally summaries (and the sets screened)."""
    from .tally import summarise

    out, screened = [], 0
    try:
        for rows, n_out in admissible_sets(rules, k, require, exclude):
            screened += n_out
            if len(rows):
                out.append(summarise(scorer(rows), top_k, 0, seed))
    except ValueError:
        pass
    return out, screened


def _split(problem) -> list[tuple[list, list]]:
    """The subtrees of the problem's rules tree, by the root order of its units."""
    order = root_order(VolumeObjective(problem.scorer, problem.options.objective), problem.rules, problem.n_a,
                       require=problem.require)
    return _subtrees(problem.rules, problem, order, SPLIT_TASKS * max(problem.execution.workers, 1))


def _ruled_dask(problem, tally, exhaustive: bool, seeds):
    """On Dask: exhaustive as one task per subtree of the rules' tree (each scores its admissible sets
    into summaries); branch and bound scaled out along the in-process tree (:mod:`cmsoc.engine.scale_out`)."""
    if not exhaustive:
        return _ruled_scale_out(problem, tally, seeds)
    from .dask_cluster import dask_client

    run = problem.execution
    workers = max(run.workers, 1)
    parts = _split(problem)
    with dask_client(run.scheduler, workers) as client:
        n = len(client.scheduler_info().get("workers", {})) or workers
        engine = f"dask: {n} worker{'s' if n != 1 else ''}, {len(parts)} tasks"
        futs = [client.submit(_exhaustive_task, problem.scorer, problem.rules, problem.n_a, req, exc, tally.top_k,
                              problem.options.seed, pure=False) for req, exc in parts]
        results = [f.result() for f in futs]
    screened = 0
    for summaries, n_out in results:
        for c in summaries:
            tally.merge(c)
        screened += n_out
    if not tally.n_evaluated:
        _none_admissible(problem, problem.n_sets)
    return _exhaustive_certificate(problem, tally, screened, engine)


def _ruled_scale_out(problem, tally, seeds):
    """Branch and bound over the admissible sets, its tree's open nodes as Dask tasks (the same result
    as in-process; a tree that closes within the in-process probe starts no cluster)."""
    from .dask_cluster import scale_out_runner, scale_out_words

    run = problem.execution
    runner = scale_out_runner(run.scheduler, max(run.workers, 1))
    band, keep = _band(problem)
    res = search_rules(VolumeObjective(problem.scorer, problem.options.objective), problem.rules, problem.n_a,
                       require=problem.require, time_limit=problem.time_limit, start=seeds, band=band, keep=keep,
                       scale_out=runner)
    if res.best_set is None and res.status != "time_limit":
        _none_admissible(problem, res.total)
    engine, notes = scale_out_words(runner)
    cert = _finish(problem, tally, res, engine)
    return dataclasses.replace(cert, notes=cert.notes + notes)


RULED_METHODS = {"exhaustive": ruled_exhaustive_method, "branch_and_bound": ruled_bnb, "local": ruled_local_method}
if set(RULED_METHODS) != set(METHODS):
    raise ImportError(f"ruled methods {sorted(RULED_METHODS)} do not match the methods {sorted(METHODS)}")


def method_of(problem, name: str):
    """The search method ``name`` for this problem: over the admissible sets when it has rules (a
    resumed run refused: the rules' Dask route keeps no checkpoint, its subtrees run whole)."""
    if problem.rules is None:
        return METHODS[name]
    if problem.resume:
        raise InputError("--resume", "a search with bundles, regions or min_distance keeps no checkpoint (its Dask "
                                     "route runs every subtree whole): run it without --resume")
    return RULED_METHODS[name]
