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

    def to_dict(self, n_modes: int, with_control: bool = False) -> dict:
        d = {"actuators": list(self.actuators), "n_modes": n_modes, "lambda": self.lam, "kappa": self.kappa,
             "score": self.score}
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

    def to_dict(self) -> dict:
        n = self.n_modes
        return {"n_modes": n, "n_actuators": self.n_actuators, "method": self.method, "n_sets": self.n_sets,
                "n_evaluated": self.n_evaluated, "degenerate": self.n_degenerate,
                "degenerate_examples": [list(s) for s in self.degenerate_examples],
                "kappa_bound": self.bound.kappa_bound, "bound_status": self.bound.status, "gap": self.gap,
                "n_mirrored": self.n_mirrored,
                "best_kappa": self.best_kappa.to_dict(n) if self.best_kappa else None,
                "rank_correlation": self.rank_correlation, "pareto": [r.to_dict(n) for r in self.pareto],
                "top": [r.to_dict(n, with_control=True) for r in self.top],
                "cases": [dict(r.to_dict(n), name=name, rank=r.rank) for name, r in self.reference]}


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
            "diagnostic": (f"groups not formed (n_a > n_m): {'; '.join(self.skipped)}" if self.skipped else None)})

    def to_frame(self):
        """One row per top set of every group: n_m, n_a, rank, actuators, λ, κ, score, t_ef, peak force, cost."""
        import pandas as pd

        return pd.DataFrame([{k: v for k, v in r.items() if k not in ("peak_forces", "diagnostic")} |
                             {"actuators": " ".join(r["actuators"]),
                              "peak_force": max(r["peak_forces"].values()) if r["peak_forces"] else None}
                             for r in self.to_dict()["top"]])


def run_search(study: Study, top: int | None = None, progress: Callable[[str, int, int], None] | None = None,
               method: str | None = None, with_control: bool = True) -> SearchResult:
    """Score every (or the optimiser's) actuator set of each (n_m, n_a) group of ``[search]``."""
    cfg = study.search
    if cfg is None:
        raise InputError("search", "the configuration has no [search] section", file=study.name)
    cfg = dataclasses.replace(cfg, top=top or cfg.top, method=method or cfg.method)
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
    base = _reference_case(study, cfg.case)
    groups, skipped = [], []
    for n_m in cfg.modes:
        c = cands[n_m]
        for n_a in cfg.actuators:
            if n_a > len(c) or n_a > n_m:          # λ and κ need n_a ≤ n_m (§3.2)
                skipped.append(f"n_m = {n_m}, n_a = {n_a}")
                continue
            groups.append(_group(study, c, n_a, cfg, base, progress, with_control))
    if not groups:
        raise InputError("search.actuators", "no group can be formed: every n_a exceeds n_m or the number of "
                         "candidates", file=study.path.name)
    return SearchResult(study.title, cfg.candidates_kind, len(next(iter(cands.values()))), tuple(groups), cands, tuple(skipped))


def _group(study, c: Candidates, n_a, cfg, base, progress, with_control) -> GroupResult:
    n_m, top, method = c.participation.shape[1], cfg.top, cfg.method
    scorer = Scorer(c.participation, n_a)
    tally = Tally(top_k=top, seed=cfg.seed)
    n_sets = comb(len(c), n_a)
    use = method if method != "auto" else ("exhaustive" if n_sets <= cfg.exhaustive_limit else "optimiser")
    label = f"n_m={n_m} n_a={n_a}"
    if use == "exhaustive":
        exhaustive(scorer, tally, cfg.chunk_size, (lambda d, t: progress(label, d, t)) if progress else None,
                   mirror=c.mirror)
    else:
        local_search(scorer, tally, seed=cfg.seed, mirror=c.mirror)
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
