"""The placement search driver: groups of (n_m, n_a), each searched by one of the methods of
:mod:`.methods` (exhaustive, branch and bound, local search: one protocol, one table) and
certified; the best sets by the objective through the control stage under the stated load,
checked against the limits, and the group's decision (:mod:`.decision`)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from math import comb
from typing import Callable

import numpy as np

from ..analysis import analysis
from ..capacity import CODE_WORDS
from ..errors import InputError
from ..settings import Case, Study
from .candidates import Candidates, build_candidates
from .checks import (NO_LOAD_WORDS, CheckSetup, check_coverage, check_sensors, check_set, robust_words, setup_for,
                     stated_load)
from .decision import Limits, decide
from .methods import GroupProblem, admit, choose_method
from .ruled import method_of, rules_of
from .objective import objective as as_objective
from .result import GroupResult, NearOptimal, RobustComparison, SearchResult, SetRow
from .scoring import Scorer, Scores
from .tally import Tally

__all__ = ["run_search", "SearchResult", "GroupResult", "SetRow", "choose_method", "spearman"]


def run_search(study: Study, top: int | None = None, progress: Callable[[str, int, int], None] | None = None,
               method: str | None = None, with_control: bool = True, checkpoint=None,
               resume: bool = False) -> SearchResult:
    """Score every (or the optimiser's) actuator set of each (n_m, n_a) group of ``[search]``.

    Parameters
    ----------
    study : Study
        A study with ``[search]`` settings.
    top : int, optional
        Replaces ``search.top`` (``search --top``).
    progress : callable, optional
        ``progress(label, done, total)``, the group's label (``"n_m=3 n_a=2"``) and its sets done so
        far; an object with ``note(text)`` also receives the estimate of a long run, and one with
        ``detail(label, text)`` branch and bound's nodes and best value.
    method : str, optional
        Replaces ``search.method`` (``search --method``).
    with_control : bool
        False: the objective only, no control stage for the best sets (as ``load = "none"``).
    checkpoint : Path, optional
        The folder of the Dask routes' checkpoint files, one per group (exhaustive:
        ``checkpoint_nm<n_m>_na<n_a>.npz``; branch and bound: ``bnb_checkpoint_nm<n_m>_na<n_a>.json``);
        None: no checkpoint.
    resume : bool
        Continue an interrupted run from the checkpoint files (``search --resume``).

    Returns
    -------
    SearchResult

    Raises
    ------
    InputError
        Naming the file and the field: no ``[search]``, more modes than the model has, an unknown
        candidate, a load or limit the stage cannot check, no group that can be formed.
    """
    cfg = study.search
    if cfg is None:
        raise InputError("search", "the configuration has no [search] section", file=study.name)
    cfg = dataclasses.replace(cfg, top=top or cfg.top, method=method or cfg.method)
    ctx = _Context(progress, with_control, _Run(checkpoint, resume))
    cands = _candidates(study, cfg)
    if cfg.robust == "worst":                # the scenarios' participation of the same candidates, modes matched
        from .scenarios import scenario_participations

        try:
            ctx = dataclasses.replace(ctx, models={n: scenario_participations(study, n, c) for n, c in cands.items()})
        except InputError as err:
            raise err.with_file(study.name) from None
    base = _reference_case(study, cfg.case)
    setups = {}
    decision = cfg.decision                  # the role of [search] the control stage's checks read
    load = stated_load(study, decision) if with_control else None
    if load is not None and load.kind == "none":     # the objective only: no control stage, said in every output
        with_control = False
        ctx = dataclasses.replace(ctx, with_control=False, no_load=True)
    if with_control:                         # the load and the limits, checked before any work
        if cfg.require_stable and base.sensors is None:
            raise InputError("search.require_stable", f"the reference case {cfg.case or '(none)'} has no sensors: "
                                                      "give the case sensors = {position = [...], velocity = [...]}",
                             file=study.name)
        try:
            for n_m, c in cands.items():
                check_coverage(study, decision, load, n_m)
                check_sensors(study, base, decision, n_m)
                setups[n_m] = setup_for(study, decision, load, c, base)
        except InputError as err:
            raise err.with_file(study.name) from None
    groups, skipped = [], []
    for n_m in cfg.modes:
        c = cands[n_m]
        for n_a in cfg.actuators:
            if n_a > len(c) or n_a > n_m:          # λ and κ need n_a ≤ n_m (§3.2)
                skipped.append(f"n_m = {n_m}, n_a = {n_a}")
                continue
            try:
                groups.append(_group(study, c, n_a, cfg, base, ctx, setups.get(n_m)))
            except InputError as err:
                raise err.with_file(study.name) from None
    if not groups:
        raise InputError("search.actuators", "no group can be formed: every n_a exceeds n_m or the number of "
                         "candidates", file=study.path.name)
    return SearchResult(study.title, cfg.candidates_kind, len(next(iter(cands.values()))), tuple(groups), cands, tuple(skipped))


CHECK_CAP = 200                 # by default at most this many sets go through the control stage per group


def _candidates(study: Study, cfg) -> dict:
    """n_m -> the search's candidates for that many modes, ``exclude`` dropped (errors name the file)."""
    n_max = max(cfg.modes)
    cap = study.model.max_modes
    if cap is not None and n_max > cap:
        raise InputError("search.modes", f"{n_max} modes requested, the model has {cap}", file=study.name)
    modes = analysis(study).modes_upto(n_max)
    try:
        cands = {n: build_candidates(study.model, modes, cfg.candidates, study.actuators, n, cfg.candidate_role)
                 for n in cfg.modes}
        if cfg.exclude:
            cands = {n: _without(c, _names_to_indices(c, cfg.exclude, "exclude")) for n, c in cands.items()}
    except InputError as err:
        raise err.with_file(study.name) from None
    return cands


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
    models: dict = dataclasses.field(default_factory=dict)     # n_m -> the scenarios' ScenarioModes (robust)
    no_load: bool = False                    # load = "none": the objective only (said in every group's notes)


def checked_count(cfg) -> int:
    """How many of the best sets by the objective go through the control stage: ``check_top``, else
    ``top`` when nothing but the order decides, else min(max(5·top, top + 20), CHECK_CAP)."""
    if cfg.check_top is not None:
        return cfg.check_top
    if not Limits.of(cfg).any and cfg.decide == "score":
        return cfg.top
    return min(max(5 * cfg.top, cfg.top + 20), CHECK_CAP)


def _group(study, c: Candidates, n_a, cfg, base, ctx: _Context = _Context(),
           setup: CheckSetup | None = None) -> GroupResult:
    import time

    with_control = ctx.with_control

    n_m = c.participation.shape[1]
    t0 = time.perf_counter()
    models = ctx.models.get(n_m)
    n_check = checked_count(cfg)
    tally = Tally(top_k=max(n_check, cfg.top), seed=cfg.seed)
    problem, notes = _problem(c, n_a, cfg, ctx, models, study.model)
    scorer = problem.scorer
    use = choose_method(cfg.method, problem.n_sets, cfg.exhaustive_limit)
    admit(problem, tally)                    # too many sets for the control stage: refused before any work
    cert = method_of(problem, use)(problem, tally)
    notes += cert.notes
    rows = lambda s: _rows(c, s, n_m == n_a)
    top_rows = [dataclasses.replace(r, rank=i + 1) for i, r in enumerate(rows(tally.top) if tally.top is not None else [])]
    infeasible: list[SetRow] = []
    decision, checked = None, ()
    if with_control and setup is not None:
        top_rows, infeasible, decision, checked, more = _checked(study, base, c, top_rows[:n_check], cfg, setup)
        notes += more
    else:
        top_rows = top_rows[:cfg.top]
        if ctx.no_load:
            notes.append(NO_LOAD_WORDS)
    best_k = rows(tally.best_kappa)[0] if tally.best_kappa is not None else None
    ranked = as_objective(cfg.objective).best_rows(tally)
    best = rows(ranked)[0] if ranked is not None and len(ranked.sets) else None
    if best is not None and ranked is tally.top:          # the top list's first: rank 1 of the table
        best = dataclasses.replace(best, rank=1)
    reference = _reference_rows(study, c, scorer, n_m, n_a, tally)
    near = None
    if cfg.near_optimal is not None:
        near = NearOptimal(cfg.near_optimal, cert.near_complete,
                           tuple(rows(cert.near)) if cert.near is not None else ())
    robust = None
    if models is not None:
        robust = _nominal_comparison(problem, c, models, use, best)
    space = comb(len(c), n_a) if problem.rules is None else problem.rules.count(np.arange(len(problem.rules.units)),
                                                                               n_a)
    return GroupResult(n_m, n_a, use, space, tally.n_evaluated + cert.n_scored, tally.n_degenerate,
                       tally.n_mirrored, tuple(tuple(c.names[i] for i in s) for s in tally.degenerate_examples),
                       tuple(rows(tally.front)) if tally.front is not None else (), tuple(top_rows), best_k,
                       problem.relaxation, tally.sample, tuple(reference), _correlations(top_rows),
                       objective=cfg.objective, status=cert.status, best=best, objective_bound=cert.bound,
                       n_pruned=cert.n_pruned, seconds=time.perf_counter() - t0, infeasible=tuple(infeasible),
                       notes=tuple(notes), decision=decision, profile=_profile(c, n_a), checked=tuple(checked),
                       engine=cert.engine, near=near, robust=robust, branching=cert.branching)


def _problem(c: Candidates, n_a: int, cfg, ctx: _Context, models, model=None) -> tuple[GroupProblem, list[str]]:
    """The group's problem (its scorer: the worst case over ``models`` when given; the rules of
    bundles, regions and spacing, :mod:`.ruled`) and the notes on how it is posed (required
    candidates and mirror images, rigid modes no candidate moves)."""
    n_m = c.participation.shape[1]
    req = _names_to_indices(c, cfg.require, "require")
    scorer = Scorer(c.participation, n_a)
    if models is not None:                   # robust = "worst": a set's κ (score) is its worst over the models
        from .robust import RobustScorer

        scorer = RobustScorer([c.participation, *(m.participation for m in models)], n_a, cfg.objective)
    notes: list[str] = []
    if req and c.mirror is not None:
        notes.append("mirror images are not skipped when candidates are required")
    if c.unseen_rigid:
        which = ", ".join(str(i + 1) for i in c.unseen_rigid)
        notes.append(f"mode(s) {which} are rigid-body modes that no candidate can move (internal forces do no work "
                     "in a rigid motion): no set controls the retained modes, so none is ranked; the structure "
                     "floats freely: add supports, or candidates that act against the ground")
    mirror = c.mirror if not req else None
    if models is not None and mirror is not None:
        mirror = None
        notes.append("mirror images are not skipped in the worst case: the scenarios need not be symmetric")
    rules = rules_of(model, c, cfg.candidate_role, lambda names, key: _names_to_indices(c, names, key))
    if rules is not None and mirror is not None:
        mirror = None
        notes.append("mirror images are not skipped with bundles, regions or spacing")
    run = ctx.run
    problem = GroupProblem(scorer, n_a, cfg.method_role, cfg.time_limit, tuple(req), mirror,
                           f"n_m={n_m} n_a={n_a}", ctx.progress,
                           None if run.checkpoint is None else run.checkpoint / f"checkpoint_nm{n_m}_na{n_a}.npz",
                           run.resume, None if models is None else tuple(m.b for m in scorer.scorers),
                           cfg.execution, rules)
    return problem, notes


def _nominal_comparison(problem: GroupProblem, c: Candidates, models, method: str,
                        best: SetRow | None) -> RobustComparison:
    """The nominal model's optimum by the same method (no catalogue, no control stage), next to the
    worst-case optimum ``best``: each set's figures in the other's model."""
    nominal = Scorer(c.participation, problem.n_a)
    cfg = dataclasses.replace(problem.options, near_optimal=None)
    nom = dataclasses.replace(problem, scorer=nominal, options=cfg, models=None, progress=None, checkpoint=None,
                              resume=False, mirror=c.mirror if not problem.require else None)
    tally = Tally(top_k=1, seed=cfg.seed)
    cert = method_of(nom, method)(nom, tally)
    full = problem.n_a == c.participation.shape[1]
    source = as_objective(cfg.objective).best_rows(tally)
    nom_best = _rows(c, source, full)[0] if source is not None and len(source.sets) else None
    at = lambda scorer, r: None if r is None else _rows(c, scorer(np.array([r.indices])), full)[0]
    return RobustComparison(tuple(m.name for m in models), nom_best, cert.status, at(nominal, best),
                            at(problem.scorer, nom_best), float(min(np.min(m.mac) for m in models)), cfg.objective)


def _profile(c: Candidates, n_a: int) -> Scores | None:
    """λ and κ of every single candidate along an ss_beam (Figure 3-3), for the report."""
    if c.positions is None or n_a != 1:
        return None
    return Scorer(c.participation, 1)(np.arange(len(c))[:, None])


def _checked(study, base, c: Candidates, rows: list[SetRow], cfg, setup: CheckSetup):
    """The best sets by the objective through the control stage under the load, against the limits.

    Returns the feasible sets ranked in the objective's order (the first ``top``, and the recommended
    set wherever it ranks), the infeasible ones with their numbers, the decision and notes."""
    checked = []
    for r in rows:
        cc, chk = check_set(study, base, c, r, setup)
        checked.append(dataclasses.replace(r, control=cc, check=chk, rank=None))
    k = 0
    for i, r in enumerate(checked):                  # ranks among the feasible sets, in the objective's order
        if r.check.feasible:
            k += 1
            checked[i] = dataclasses.replace(r, rank=k)
    criterion = cfg.decide
    if setup.tune == "effort" and criterion == "score":   # at its limit, a set is judged by what it achieves
        criterion = "settling_time"
    decision = decide(checked, criterion, setup.limits, setup.load.words())
    feasible = [r for r in checked if r.check.feasible]
    top = feasible[:cfg.top]
    if decision.recommended is not None and all(r is not decision.recommended for r in top):
        top.append(decision.recommended)
    notes = []
    over = [r for r in checked if not r.check.feasible]
    if setup.limits.any or over:
        notes.append(f"{len(feasible)} of the {len(checked)} checked sets are within the limits "
                     f"({setup.limits.words()}); the others are listed as infeasible with their numbers")
    if setup.tune == "effort":
        reached = sum(1 for r in checked if r.check.tuned and r.check.tuned.get("reached"))
        notes.append(f'tune = "effort": each checked set\'s effort weight is scaled so that its largest utilisation '
                     f"(force, member, stroke) is 1 (to 1e-3); {reached} of the {len(checked)} reach it, the others "
                     "say why; the sets are ranked by " + ("t_ef at their limit, then the order of the objective"
                                                           if criterion == "settling_time" else
                                                           f"{criterion} at their limit"))
    if setup.robust:
        labels = ", ".join(lab for lab, _ in setup.models)
        notes.append(f'robust = "worst": every checked set went through the control stage in each of the '
                     f"{len(setup.models)} models ({labels}); its forces, strokes, utilisations, t_ef, cost and "
                     f"spillover are the {robust_words(len(setup.models)).split(':')[0]}, the limits checked "
                     "against them; the nominal figures are kept alongside (robust_check.nominal)")
    if setup.types:
        names = ", ".join(t.name for t in setup.types)
        notes.append(f"actuator types tried in this order: {names}; each set gets the first whose force and stroke "
                     "every limit admits")
    if setup.code != "euler":
        notes.append(f"member resistances by {CODE_WORDS[setup.code]}: a compressive peak against buckling, a "
                     "tensile one against yield" + (" (γ_M0, γ_M1 = " + ", ".join(f"{g:g}" for g in cfg.gamma_m)
                                                    + ")" if setup.code == "en1993" else " (φ_c = φ_t = 0.9)"))
    if decision.recommended is None and decision.closest is not None:
        notes.append(f"no checked set is within the limits: the closest is {' '.join(decision.closest.actuators)} "
                     f"(largest utilisation {decision.closest.check.worst:.3g}; {'; '.join(decision.closest.check.violations)})")
    return top, over, decision, checked, notes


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
    ok = [r for r in rows if r.solved and r.peak_force is not None and r.cost is not None]
    if len(ok) < 3:
        return {}
    score = [r.score for r in ok]
    lam = [abs(np.log(r.lam)) if r.lam else 0.0 for r in ok]
    kap = [np.log(r.kappa) for r in ok]
    J = [r.cost for r in ok]
    tef = [r.t_ef for r in ok]
    peak = [r.peak_force for r in ok]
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
