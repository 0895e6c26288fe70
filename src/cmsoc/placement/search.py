"""The placement search driver: groups of (n_m, n_a), each enumerated or optimised,
bounded, and its top sets run through the control stage."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from math import comb
from typing import Callable

import numpy as np

from ..cases import control_case
from ..results import ControlCase
from ..config import Case, Study
from ..errors import InputError
from .bound import KappaBound, kappa_lower_bound
from .candidates import Candidates, build_candidates
from .enumerate import EnumerationOptions, Tally, exhaustive
from .optimiser import local_search
from .scoring import Scorer, Scores
from ..tolerances import RELAXATION_CANDIDATES

EXHAUSTIVE_LIMIT = 5_000_000
CHUNK = 1 << 20


@dataclass(frozen=True)
class SetRow:
    """One actuator set of a group, with its structural (and maybe control-stage) figures."""

    actuators: tuple[str, ...]
    indices: tuple[int, ...]
    lam: float | None
    kappa: float | None
    score: float | None
    rank: int | None = None                  # position in the group's scalar ranking (1 = best)
    control: ControlCase | None = None

    @property
    def t_ef(self):
        return self.control.t_ef if self.control and self.control.law is not None else None

    def to_dict(self, n_modes: int, with_control: bool = False, geometry: dict | None = None) -> dict:
        """Plain data; ``geometry`` (actuator name -> {"locations", "length"}, as
        :func:`cmsoc.report.structure.actuator_geometry` gives it) adds ``locations``
        {actuator: [[x, y(, z)], [x, y(, z)]]} and ``length`` {actuator: m} where known."""
        d = {"actuators": list(self.actuators), "n_modes": n_modes, "lambda": self.lam, "kappa": self.kappa,
             "score": self.score}
        if geometry:
            known = [a for a in self.actuators if a in geometry]
            if known:
                d["locations"] = {a: geometry[a]["locations"] for a in known}
                d["length"] = {a: geometry[a]["length"] for a in known}
        if with_control:
            c = self.control
            ok = c is not None and c.law is not None
            d.update({"rank": self.rank, "t_ef": c.t_ef if ok else None,
                      "slowest_mode": max(c.poles, key=lambda p: p.settling_time).mode if ok else None,
                      "peak_forces": dict(zip(self.actuators, c.peak_forces)) if ok else None,
                      "cost": c.cost if ok else None, "diagnostic": c.diagnostic if c else None})
        return d


@dataclass(frozen=True, eq=False)
class GroupResult:
    n_modes: int
    n_actuators: int
    method: str
    n_sets: int                              # C(n_cand, n_a)
    n_evaluated: int
    n_degenerate: int
    n_mirrored: int                          # skipped as mirror images of another set
    degenerate_examples: tuple[tuple[str, ...], ...]
    pareto: tuple[SetRow, ...]
    top: tuple[SetRow, ...]
    best_kappa: SetRow | None
    bound: KappaBound                        # the convex relaxation's κ bound
    sample: Scores | None
    reference: tuple[tuple[str, SetRow], ...] = ()      # configured cases found among the candidates
    rank_correlation: dict = field(default_factory=dict)
    objective: str = "score"
    status: str = "exhaustive"               # exhaustive | proven_optimal | time_limit | heuristic
    best: SetRow | None = None               # the best set for the objective
    objective_bound: float | None = None     # proven lower bound of the objective over every set
    n_pruned: int = 0                        # sets excluded by the branch-and-bound bounds, never scored
    seconds: float = 0.0
    infeasible: tuple[SetRow, ...] = ()      # top sets over the force limit (with their peak forces)
    notes: tuple[str, ...] = ()

    @property
    def gap(self) -> float | None:
        """How far the best set may be from the optimum, relative: 0 when exhaustive or proven;
        κ_best/κ_bound − 1 (objective κ) or e^(score_best − score_bound) − 1 (score) otherwise."""
        if self.status in ("exhaustive", "proven_optimal"):
            return 0.0 if self.best is not None else None
        if self.best is None or self.objective_bound is None:
            return None
        if self.objective == "kappa":
            return self.best.kappa / self.objective_bound - 1.0 if self.objective_bound > 0 else None
        return float(np.expm1(self.best.score - self.objective_bound))

    @property
    def front_exact(self) -> bool:
        """The Pareto front is exact only where every set was scored."""
        return self.status == "exhaustive"

    @property
    def key(self) -> str:
        return f"nm{self.n_modes}_na{self.n_actuators}"

    def to_dict(self, geometry: dict | None = None) -> dict:
        """Plain data (one entry of ``groups``); ``geometry`` as for :meth:`SetRow.to_dict` adds the
        actuators' ``locations`` and ``length`` to every set listed."""
        n, geo = self.n_modes, geometry
        return {"n_modes": n, "n_actuators": self.n_actuators, "method": self.method, "status": self.status,
                "objective": self.objective, "best": self.best.to_dict(n, geometry=geo) if self.best else None,
                "bound": self.objective_bound, "n_sets": self.n_sets, "n_evaluated": self.n_evaluated,
                "n_pruned": self.n_pruned, "seconds": self.seconds, "front_exact": self.front_exact,
                "infeasible": [r.to_dict(n, with_control=True, geometry=geo) for r in self.infeasible],
                "notes": list(self.notes), "degenerate": self.n_degenerate,
                "degenerate_examples": [list(s) for s in self.degenerate_examples],
                "kappa_bound": self.bound.kappa_bound, "bound_status": self.bound.status, "gap": self.gap,
                "n_mirrored": self.n_mirrored,
                "best_kappa": self.best_kappa.to_dict(n, geometry=geo) if self.best_kappa else None,
                "rank_correlation": self.rank_correlation,
                "pareto": [r.to_dict(n, geometry=geo) for r in self.pareto],
                "top": [r.to_dict(n, with_control=True, geometry=geo) for r in self.top],
                "cases": [dict(r.to_dict(n, geometry=geo), name=name, rank=r.rank) for name, r in self.reference]}


@dataclass(frozen=True, eq=False)
class SearchResult:
    title: str
    candidates_kind: str
    n_candidates: int
    groups: tuple[GroupResult, ...]
    candidates: dict                         # n_m -> Candidates
    skipped: tuple[str, ...] = ()            # (n_m, n_a) groups not formed (n_a > n_m)

    @property
    def n_evaluated(self) -> int:
        return sum(g.n_evaluated for g in self.groups)

    @property
    def method(self) -> str:
        methods = {g.method for g in self.groups}
        return methods.pop() if len(methods) == 1 else "mixed"

    def to_dict(self) -> dict:
        """Plain data, as ``search --json`` prints it (the interface spec's search object)."""
        from ..jsonout import plain

        groups = [g.to_dict() for g in self.groups]
        single = len(groups) == 1
        aliases = {k: list(v) for c in self.candidates.values() for k, v in (c.aliases or {}).items()}
        bounds = [g.bound.kappa_bound for g in self.groups if g.bound.kappa_bound is not None]
        gaps = [g.gap for g in self.groups if g.gap is not None]
        return plain({
            "title": self.title, "candidates": self.candidates_kind, "n_candidates": self.n_candidates,
            "equivalent": aliases or None, "n_evaluated": self.n_evaluated, "method": self.method,
            "pareto": [r for g in groups for r in g["pareto"]], "top": [r for g in groups for r in g["top"]],
            # one (n_m, n_a) group: its bound and gap; several: the smallest bound (valid for every set
            # searched) and the largest gap, each group's own in groups[]
            "kappa_bound": groups[0]["kappa_bound"] if single else (min(bounds) if bounds else None),
            "gap": groups[0]["gap"] if single else (max(gaps) if gaps else None),
            "degenerate": sum(g["degenerate"] for g in groups),
            "cases": [c for g in groups for c in g["cases"]], "groups": groups,
            "diagnostic": "; ".join(self.notes) or None})

    @property
    def notes(self) -> list[str]:
        """Groups not formed and candidates left out."""
        out = [f"groups not formed (n_a > n_m): {'; '.join(self.skipped)}"] if self.skipped else []
        return out + sorted({n for c in self.candidates.values() for n in c.notes})

    def to_frame(self):
        """One row per top set of every group: n_m, n_a, rank, actuators, λ, κ, score, t_ef, peak force, cost."""
        import pandas as pd

        return pd.DataFrame([{k: v for k, v in r.items() if k not in ("peak_forces", "diagnostic")} |
                             {"actuators": " ".join(r["actuators"]),
                              "peak_force": max(r["peak_forces"].values()) if r["peak_forces"] else None}
                             for r in self.to_dict()["top"]])


def run_search(study: Study, top: int | None = None, progress: Callable[[str, int, int], None] | None = None,
               method: str | None = None, with_control: bool = True, checkpoint=None,
               resume: bool = False) -> SearchResult:
    """Score every (or the optimiser's) actuator set of each (n_m, n_a) group of ``[search]``."""
    cfg = study.search
    if cfg is None:
        raise InputError("search", "the configuration has no [search] section", file=study.name)
    cfg = dataclasses.replace(cfg, top=top or cfg.top, method=method or cfg.method)
    ctx = _Context(progress, with_control, _Run(checkpoint, resume))
    n_max = max(cfg.modes)
    cap = study.model.max_modes
    if cap is not None and n_max > cap:
        raise InputError("search.modes", f"{n_max} modes requested, the model has {cap}", file=study.name)
    modes = study.modes_upto(n_max)
    try:
        cands = {n: build_candidates(study.model, modes, cfg.candidates, study.actuators, n, cfg)
                 for n in cfg.modes}
    except InputError as err:
        raise err.with_file(study.name) from None
    if cfg.exclude:
        try:
            cands = {n: _without(c, _names_to_indices(c, cfg.exclude, "exclude")) for n, c in cands.items()}
        except InputError as err:
            raise err.with_file(study.name) from None
    base = _reference_case(study, cfg.case)
    groups, skipped = [], []
    for n_m in cfg.modes:
        c = cands[n_m]
        for n_a in cfg.actuators:
            if n_a > len(c) or n_a > n_m:          # λ and κ need n_a ≤ n_m (§3.2)
                skipped.append(f"n_m = {n_m}, n_a = {n_a}")
                continue
            try:
                groups.append(_group(study, c, n_a, cfg, base, ctx))
            except InputError as err:
                raise err.with_file(study.name) from None
    if not groups:
        raise InputError("search.actuators", "no group can be formed: every n_a exceeds n_m or the number of "
                         "candidates", file=study.path.name)
    return SearchResult(study.title, cfg.candidates_kind, len(next(iter(cands.values()))), tuple(groups), cands, tuple(skipped))


FORCE_LIMIT_CAP = 200           # at most this many top sets go through the control stage under a force limit
ESTIMATE_ABOVE = 10**8          # exhaustive runs beyond this many sets are timed on a slice first


def _note(progress, text: str) -> None:
    """A line for the user (the estimate of a long run); progress objects with ``note`` show it."""
    note = getattr(progress, "note", None)
    if note is not None:
        note(text)


def _without(c: Candidates, drop: list[int]) -> Candidates:
    """The candidates without ``drop`` (``exclude``; a merged candidate goes with its class);
    mirror indices renumbered."""
    keep = np.setdiff1d(np.arange(len(c)), drop)
    if not len(keep):
        raise InputError("search.exclude", "every candidate is excluded")
    new = -np.ones(len(c), int)
    new[keep] = np.arange(len(keep))
    mirror = None if c.mirror is None else np.where(c.mirror[keep] >= 0, new[np.maximum(c.mirror[keep], 0)], -1)
    return dataclasses.replace(c, names=tuple(c.names[i] for i in keep), actuators=tuple(c.actuators[i] for i in keep),
                               participation=c.participation[keep],
                               positions=None if c.positions is None else c.positions[keep], mirror=mirror,
                               aliases={k: v for k, v in (c.aliases or {}).items() if k not in {c.names[i] for i in drop}})


def _names_to_indices(c: Candidates, names, key: str) -> list[int]:
    index = {name: i for i, name in enumerate(c.names)}
    for rep, others in (c.aliases or {}).items():          # a merged candidate is found under its representative
        for o in others:
            index[o] = index[rep]
    out = []
    for j, name in enumerate(names):
        if name not in index:
            raise InputError(f"search.{key}[{j}]", f"unknown candidate {name!r} (not among the {len(c)} candidates; "
                                                  "check max_length, sections and exclude)")
        out.append(index[name])
    return out


def choose_method(method: str, n_sets: int, exhaustive_limit: int) -> str:
    """``auto``: exhaustive where it is cheap (≤ exhaustive_limit sets), branch and bound beyond."""
    if method != "auto":
        return method
    return "exhaustive" if n_sets <= exhaustive_limit else "branch_and_bound"


@dataclass(frozen=True)
class _Run:
    """Where an exhaustive run keeps its checkpoint, and whether to resume from it."""

    checkpoint: object = None
    resume: bool = False


@dataclass(frozen=True)
class _Context:
    """What every group of one :func:`run_search` shares: the progress callback, whether the top
    sets go through the control stage, and the checkpoint of exhaustive runs."""

    progress: Callable[[str, int, int], None] | None = None
    with_control: bool = True
    run: _Run = _Run()


def _group(study, c: Candidates, n_a, cfg, base, ctx: _Context = _Context()) -> GroupResult:
    import time

    progress, with_control, run = ctx.progress, ctx.with_control, ctx.run

    n_m = c.participation.shape[1]
    t0 = time.perf_counter()
    req = _names_to_indices(c, cfg.require, "require")
    scorer = Scorer(c.participation, n_a)
    keep = cfg.top if cfg.force_limit is None else min(max(5 * cfg.top, cfg.top + 20), FORCE_LIMIT_CAP)
    tally = Tally(top_k=keep, seed=cfg.seed)
    n_sets = comb(len(c) - len(req), n_a - len(req))
    use = choose_method(cfg.method, n_sets, cfg.exhaustive_limit)
    label = f"n_m={n_m} n_a={n_a}"
    report = (lambda d, t: progress(label, d, t)) if progress else None
    notes: list[str] = []
    mirror = c.mirror if not req else None
    if req and c.mirror is not None:
        notes.append("mirror images are not skipped when candidates are required")
    status, bound, pruned, scored = "heuristic", None, 0, 0
    if use == "exhaustive":
        if n_sets > ESTIMATE_ABOVE:
            _note(progress, _estimate(scorer, n_sets, label, cfg))
        if req:
            _exhaustive_required(scorer, tally, req, cfg.chunk_size, report)
        elif cfg.scheduler is not None or cfg.workers > 1 or run.resume:
            from .distributed import exhaustive_distributed
            ckpt = None if run.checkpoint is None else run.checkpoint / f"checkpoint_nm{n_m}_na{n_a}.npz"
            from .distributed import DaskOptions
            opts = DaskOptions(scheduler=cfg.scheduler, workers=max(cfg.workers, 1), checkpoint=ckpt,
                               resume=run.resume, chunk=cfg.chunk_size)
            exhaustive_distributed(scorer, tally, opts, mirror=mirror, progress=report)
        else:
            exhaustive(scorer, tally, EnumerationOptions(chunk=cfg.chunk_size), progress=report, mirror=mirror)
        status = "exhaustive"
    elif use == "branch_and_bound":
        from .bnb import BnBOptions, branch_and_bound

        if not req:
            local_search(scorer, tally, seed=cfg.seed, mirror=mirror)       # top-K, front and a warm start
        seeds = [list(row) for row in tally.top.sets[:5]] if tally.top is not None else None
        res = branch_and_bound(c.participation, n_a, cfg.objective, BnBOptions(time_limit=cfg.time_limit, require=req),
                               incumbent=seeds, scorer=scorer, progress=_bnb_progress(progress, label))
        if res.best is not None:
            tally.add(res.best)
        status, bound, pruned, scored = res.status, res.bound, res.pruned, res.scored
        if res.status == "time_limit":
            notes.append(f"time limit {cfg.time_limit:g} s reached: the best set is proven within the gap only")
    else:
        if req:
            _exhaustive_required(scorer, tally, req, cfg.chunk_size, report, local=True)
        else:
            local_search(scorer, tally, seed=cfg.seed, mirror=mirror)
        if progress:
            progress(label, tally.n_evaluated, tally.n_evaluated)
    rows = lambda s: _rows(c, s, n_m == n_a)
    top_rows = [dataclasses.replace(r, rank=i + 1) for i, r in enumerate(rows(tally.top) if tally.top is not None else [])]
    infeasible: list[SetRow] = []
    if with_control:
        top_rows, infeasible, more = _control_ranked(study, base, c, top_rows, cfg)
        notes += more
    best_k = rows(tally.best_kappa)[0] if tally.best_kappa is not None else None
    by_score = rows(tally.top)[0] if tally.top is not None and len(tally.top.sets) else None
    best = best_k if cfg.objective == "kappa" else (dataclasses.replace(by_score, rank=1) if by_score else None)
    if status in ("exhaustive", "proven_optimal") and best is not None:
        bound = best.kappa if cfg.objective == "kappa" else best.score
    relax = kappa_lower_bound(c.participation, n_a) if len(c) <= RELAXATION_CANDIDATES else \
        KappaBound(None, f"skipped (more than {RELAXATION_CANDIDATES:,} candidates)")
    if status == "heuristic" and cfg.objective == "kappa":
        bound = relax.kappa_bound
    reference = _reference_rows(study, c, scorer, n_m, n_a, tally)
    return GroupResult(n_m, n_a, use, comb(len(c), n_a), tally.n_evaluated + scored, tally.n_degenerate, tally.n_mirrored,
                       tuple(tuple(c.names[i] for i in s) for s in tally.degenerate_examples),
                       tuple(rows(tally.front)) if tally.front is not None else (), tuple(top_rows), best_k,
                       relax, tally.sample, tuple(reference), _correlations(top_rows), objective=cfg.objective,
                       status=status, best=best, objective_bound=bound, n_pruned=pruned,
                       seconds=time.perf_counter() - t0, infeasible=tuple(infeasible), notes=tuple(notes))


def _bnb_progress(progress, label):
    if progress is None:
        return None
    return lambda p: progress(label, p.pruned + p.scored, p.total)


def _estimate(scorer: Scorer, n_sets: int, label: str, cfg) -> str:
    """Time a slice of the enumeration and extrapolate (the rate of this machine, now)."""
    import time

    frac = min(1.0, 4e6 / n_sets)
    t = time.perf_counter()
    exhaustive(scorer, Tally(top_k=cfg.top, seed=cfg.seed), EnumerationOptions(chunk=cfg.chunk_size, fraction=frac))
    rate = frac * n_sets / max(time.perf_counter() - t, 1e-9)
    return (f"{label}: {n_sets:,} sets to score exhaustively, about {n_sets / rate:,.0f} s at the measured "
            f"{rate / 1e6:.1f} M sets/s (method branch_and_bound proves the optimum without scoring them all)")


def _exhaustive_required(scorer: Scorer, tally: Tally, req: list[int], chunk: int, progress, local: bool = False):
    """Every set containing the required candidates: the others' (n_a − |req|)-subsets, scored with them."""
    from .enumerate import combination_chunks

    others = np.setdiff1d(np.arange(scorer.n_cand), req)
    k = scorer.n_a - len(req)
    total = comb(len(others), k)
    if local and total > 5_000_000:
        raise InputError("search.method", f"local search with required candidates enumerates the remaining "
                                          f"{total:,} sets; use branch_and_bound")
    done = 0
    if k == 0:
        tally.add(scorer(np.array([sorted(req)])))
        return tally
    for sets in combination_chunks(len(others), k, chunk):
        full = np.sort(np.hstack([np.broadcast_to(req, (len(sets), len(req))), others[sets]]), axis=1)
        tally.add(scorer(full))
        done += len(sets)
        if progress:
            progress(done, total)
    return tally


def _control_ranked(study, base, c: Candidates, rows: list[SetRow], cfg):
    """The top sets through the control stage in score order; with a force limit, until ``top``
    sets within it are found (those over it are returned as infeasible, with their peak forces)."""
    out, over, notes = [], [], []
    for r in rows:
        if len(out) >= cfg.top:
            break
        r = dataclasses.replace(r, control=_control(study, base, c, r, c.participation.shape[1]))
        peaks = r.control.peak_forces if r.control is not None and r.control.law is not None else None
        if cfg.force_limit is not None and peaks is not None and float(np.max(peaks)) > cfg.force_limit:
            over.append(r)
            continue
        out.append(dataclasses.replace(r, rank=len(out) + 1))
    if cfg.force_limit is not None:
        if over:
            notes.append(f"{len(over)} of the {len(over) + len(out)} best sets checked exceed force_limit = "
                         f"{cfg.force_limit:g} N (listed as infeasible)")
        if len(out) < cfg.top:
            notes.append(f"only {len(out)} sets within force_limit among the {len(rows)} best by score "
                         f"(the control stage is run on at most {FORCE_LIMIT_CAP} sets)")
    return out, over, notes


def _rows(c: Candidates, s: Scores, full: bool) -> list[SetRow]:
    out = []
    for idx, lam, kap, sc in zip(s.sets, s.lam, s.kappa, s.score):
        out.append(SetRow(tuple(c.names[i] for i in idx), tuple(int(i) for i in idx),
                          None if full or not np.isfinite(lam) else float(lam),
                          float(kap) if np.isfinite(kap) else None, float(sc) if np.isfinite(sc) else None))
    return out


def _reference_case(study: Study, name) -> Case:
    if name is not None:
        return study.case(name)
    return Case(name="search", actuators=(), modes=1, control=study.control)


def _control(study: Study, base: Case, c: Candidates, row: SetRow, n_m: int) -> ControlCase:
    # the reference case's η(0) for the first n_m modes (a 3-mode case serves 2-mode groups too)
    init = tuple(base.initial_modal[:n_m]) if base.initial_modal is not None and len(base.initial_modal) >= n_m \
        else None
    vel = tuple(base.initial_modal_velocity[:n_m]) if init is not None and base.initial_modal_velocity else None
    case = dataclasses.replace(base, name="+".join(row.actuators), actuators=row.actuators, modes=n_m,
                               initial_modal=init, initial_modal_velocity=vel,
                               initial_displacement=None if init is not None else base.initial_displacement)
    if case.initial_modal is None and case.initial_displacement is None:
        case = dataclasses.replace(case, initial_modal=tuple([1.0] * n_m))
    return control_case(study, case, cross_check=False, actuators=[c.actuators[i] for i in row.indices])


def _reference_rows(study, c: Candidates, scorer: Scorer, n_m, n_a, tally):
    """Configured cases whose actuator set is among the candidates (e.g. F1, F2, F3 of Table 5-1)."""
    out = []
    index = {name: i for i, name in enumerate(c.names)}
    for rep, others in (c.aliases or {}).items():          # a merged actuator is found under its representative
        for o in others:
            index[o] = index[rep]
    for case in study.cases:
        if case.modes != n_m or len(case.actuators) != n_a or not all(a in index for a in case.actuators):
            continue
        s = scorer(np.array([[index[a] for a in case.actuators]]))
        row = dataclasses.replace(_rows(c, s, n_m == n_a)[0], actuators=tuple(case.actuators))
        better = None
        if tally.top is not None and row.score is not None:
            better = int(np.sum(tally.top.score < row.score))
        out.append((case.name, dataclasses.replace(row, rank=better + 1 if better is not None and
                                                    better < len(tally.top.score) else None)))
    return out


def _correlations(rows: list[SetRow]) -> dict:
    """Spearman rank correlations between structural and control-stage figures over the top sets."""
    ok = [r for r in rows if r.control is not None and r.control.law is not None]
    if len(ok) < 3:
        return {}
    score = [r.score for r in ok]
    lam = [abs(np.log(r.lam)) if r.lam else 0.0 for r in ok]
    kap = [np.log(r.kappa) for r in ok]
    J = [r.control.cost for r in ok]
    tef = [r.control.t_ef for r in ok]
    peak = [float(np.max(r.control.peak_forces)) for r in ok]
    return {"score_vs_cost": spearman(score, J), "abs_log_lambda_vs_t_ef": spearman(lam, tef),
            "log_kappa_vs_peak_force": spearman(kap, peak)}


def _ranks(a: np.ndarray) -> np.ndarray:
    """Ranks 1..n, ties given their average rank."""
    _, inverse, counts = np.unique(a, return_inverse=True, return_counts=True)
    upper = np.cumsum(counts)                     # rank of the last member of each group of equal values
    return (upper - (counts - 1) / 2.0)[inverse]


def spearman(a, b) -> float | None:
    """Spearman's ρ: the Pearson correlation of the ranks (ties averaged); None when a rank
    vector is constant or a value is not finite (no correlation to report)."""
    a, b = np.asarray(a, float), np.asarray(b, float)
    if not (np.all(np.isfinite(a)) and np.all(np.isfinite(b))):
        return None
    ra, rb = _ranks(a), _ranks(b)
    ra, rb = ra - ra.mean(), rb - rb.mean()
    den = np.sqrt((ra @ ra) * (rb @ rb))
    return float(ra @ rb / den) if den > 0 else None
