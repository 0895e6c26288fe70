"""The placement search driver: groups of (n_m, n_a), each enumerated or optimised,
bounded, and its top sets run through the control stage."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from math import comb
from typing import Callable

import numpy as np

from ..cases import ControlCase, control_case
from ..config import Case, Study, check
from ..errors import InputError
from .bound import KappaBound, kappa_lower_bound
from .candidates import Candidates, build_candidates
from .enumerate import Tally, exhaustive
from .optimiser import local_search
from .scoring import Scorer, Scores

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
    bound: KappaBound
    sample: Scores | None
    reference: tuple[tuple[str, SetRow], ...] = ()      # configured cases found among the candidates
    rank_correlation: dict = field(default_factory=dict)

    @property
    def gap(self) -> float | None:
        """κ_best / κ_bound − 1 ≥ 0: how far the best κ found can be from the best possible."""
        if self.best_kappa is None or self.bound.kappa_bound is None:
            return None
        return self.best_kappa.kappa / self.bound.kappa_bound - 1.0

    @property
    def key(self) -> str:
        return f"nm{self.n_modes}_na{self.n_actuators}"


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


def _int_list(v, where) -> list[int]:
    vals = v if isinstance(v, list) else [v]
    for x in vals:
        check(x, "posint", where)
    return sorted(set(vals))


def search_settings(study: Study) -> dict:
    s = study.search
    if s is None:
        raise InputError("search", "the configuration has no [search] section", file=study.path.name)
    try:
        out = {
            "modes": _int_list(s.get("modes", 3), "search.modes"),
            "actuators": _int_list(s.get("actuators", 1), "search.actuators"),
            "candidates": s.get("candidates", "members"),
            "top": check(s.get("top", 10), "posint", "search.top"),
            "exhaustive_limit": check(s.get("exhaustive_limit", EXHAUSTIVE_LIMIT), "posint", "search.exhaustive_limit"),
            "chunk_size": check(s.get("chunk_size", CHUNK), "posint", "search.chunk_size"),
            "seed": check(s.get("seed", 0), "int", "search.seed"),
            "method": s.get("method", "auto"),
            "max_length": check(s["max_length"], "positive", "search.max_length") if "max_length" in s else None,
            "sections": check(s["sections"], "strings", "search.sections") if "sections" in s else None,
            "positions": s.get("positions"),
            "case": s.get("case"),
            "symmetry": s.get("symmetry"),
            "merge_equivalent": check(s.get("merge_equivalent", False), "any", "search.merge_equivalent"),
        }
        if not isinstance(out["merge_equivalent"], bool):
            raise InputError("search.merge_equivalent", "must be true or false")
        kind = out["candidates"]
        for key, kinds in (("max_length", ("node_pairs", "keypoint_pairs")), ("sections", ("members",)),
                           ("positions", ("positions",))):
            if key in s and kind not in kinds:
                raise InputError(f"search.{key}", f"applies to candidates = {' or '.join(kinds)}, not {kind!r}")
        if out["method"] not in ("auto", "exhaustive", "optimiser"):
            raise InputError("search.method", f"must be auto, exhaustive or optimiser, got {out['method']!r}")
        if not isinstance(out["candidates"], (str, list)):
            raise InputError("search.candidates", "must be a kind or a list of actuator names")
    except InputError as err:
        raise err.with_file(study.path.name) from None
    return out


def run_search(study: Study, top: int | None = None, progress: Callable[[str, int, int], None] | None = None,
               method: str | None = None, with_control: bool = True) -> SearchResult:
    """Score every (or the optimiser's) actuator set of each (n_m, n_a) group of ``[search]``."""
    cfg = search_settings(study)
    top = top or cfg["top"]
    method = method or cfg["method"]
    n_max = max(cfg["modes"])
    if n_max > study.modes.count:
        raise InputError("search.modes", f"{n_max} modes requested, the model has {study.modes.count}",
                         file=study.path.name)
    try:
        cands = {n: build_candidates(study.model, study.modes, cfg["candidates"], study.actuators, n,
                                     cfg["sections"], cfg["max_length"], cfg["positions"], cfg["symmetry"],
                                     cfg["merge_equivalent"])
                 for n in cfg["modes"]}
    except InputError as err:
        raise err.with_file(study.path.name) from None
    base = _reference_case(study, cfg["case"])
    groups, skipped = [], []
    for n_m in cfg["modes"]:
        c = cands[n_m]
        for n_a in cfg["actuators"]:
            if n_a > len(c) or n_a > n_m:          # λ and κ need n_a ≤ n_m (§3.2)
                skipped.append(f"n_m = {n_m}, n_a = {n_a}")
                continue
            groups.append(_group(study, c, n_m, n_a, top, method, cfg, base, progress, with_control))
    if not groups:
        raise InputError("search.actuators", "no group can be formed: every n_a exceeds n_m or the number of "
                         "candidates", file=study.path.name)
    kind = cfg["candidates"] if isinstance(cfg["candidates"], str) else "list"
    return SearchResult(study.title, kind, len(next(iter(cands.values()))), tuple(groups), cands, tuple(skipped))


def _group(study, c: Candidates, n_m, n_a, top, method, cfg, base, progress, with_control) -> GroupResult:
    scorer = Scorer(c.participation, n_a)
    tally = Tally(top_k=top, seed=cfg["seed"])
    n_sets = comb(len(c), n_a)
    use = method if method != "auto" else ("exhaustive" if n_sets <= cfg["exhaustive_limit"] else "optimiser")
    label = f"n_m={n_m} n_a={n_a}"
    if use == "exhaustive":
        exhaustive(scorer, tally, cfg["chunk_size"], (lambda d, t: progress(label, d, t)) if progress else None,
                   mirror=c.mirror)
    else:
        local_search(scorer, tally, seed=cfg["seed"], mirror=c.mirror)
        if progress:
            progress(label, tally.n_evaluated, tally.n_evaluated)
    rows = lambda s: _rows(c, s, n_m == n_a)
    top_rows = rows(tally.top) if tally.top is not None else []
    top_rows = [dataclasses.replace(r, rank=i + 1) for i, r in enumerate(top_rows)]
    if with_control:
        top_rows = [dataclasses.replace(r, control=_control(study, base, c, r, n_m)) for r in top_rows]
    reference = _reference_rows(study, c, scorer, n_m, n_a, tally)
    return GroupResult(n_m, n_a, use, n_sets, tally.n_evaluated, tally.n_degenerate, tally.n_mirrored,
                       tuple(tuple(c.names[i] for i in s) for s in tally.degenerate_examples),
                       tuple(rows(tally.front)) if tally.front is not None else (), tuple(top_rows),
                       rows(tally.best_kappa)[0] if tally.best_kappa is not None else None,
                       kappa_lower_bound(c.participation, n_a), tally.sample, tuple(reference),
                       _correlations(top_rows))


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
    return Case("search", (), 1, dict(study.control))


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
    import warnings

    from scipy.stats import spearmanr

    ok = [r for r in rows if r.control is not None and r.control.law is not None]
    if len(ok) < 3:
        return {}
    score = [r.score for r in ok]
    lam = [abs(np.log(r.lam)) if r.lam else 0.0 for r in ok]
    kap = [np.log(r.kappa) for r in ok]
    J = [r.control.cost for r in ok]
    tef = [r.control.t_ef for r in ok]
    peak = [float(np.max(r.control.peak_forces)) for r in ok]

    def rho(a, b):
        with warnings.catch_warnings():          # constant input: no correlation to report
            warnings.simplefilter("ignore")
            v = spearmanr(a, b).statistic
        return float(v) if np.isfinite(v) else None
    return {"score_vs_cost": rho(score, J), "abs_log_lambda_vs_t_ef": rho(lam, tef),
            "log_kappa_vs_peak_force": rho(kap, peak)}
