"""What a placement search returns: sets, groups and the search, each with its decision.

A :class:`GroupResult` carries two statements that are kept apart:

* what was **proven about the objective** (κ or the score |ln λ| + ln κ): every
  set scored (``exhaustive``), branch and bound closed (``proven_optimal``), a
  proven gap (``time_limit``) or nothing (``heuristic``) — :meth:`GroupResult.objective_statement`;
* what is **recommended**: the best of the N checked sets by the decision
  criterion within the limits, under the stated load (:class:`~cmsoc.placement.decision.Decision`).

Reports, the terminal and the JSON render these; they do not derive them again.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..stage_results import ControlCase
from ..engine.relaxation import KappaBound
from .decision import Check, Decision
from .objective import objective as as_objective
from .scoring import Scores

@dataclass(frozen=True)
class SetRow:
    """One actuator set of a group, with its structural (and maybe control-stage) figures."""

    actuators: tuple[str, ...]
    indices: tuple[int, ...]
    lam: float | None
    kappa: float | None
    score: float | None
    rank: int | None = None                  # position among the group's ranked (feasible) sets, 1 = best
    control: ControlCase | None = None
    check: Check | None = None               # the control stage under the stated load, against the limits

    @property
    def solved(self) -> bool:
        return self.control is not None and self.control.law is not None

    @property
    def t_ef(self):
        return self.control.t_ef if self.solved else None

    @property
    def slowest_mode(self) -> int | None:
        return max(self.control.poles, key=lambda p: p.settling_time).mode if self.solved else None

    @property
    def peak_forces(self) -> dict | None:
        """{actuator: N} under the stated load (the control case's own peaks where no check was made)."""
        if self.check is not None:
            return self.check.per_actuator(self.check.peak_forces)
        return dict(zip(self.actuators, map(float, self.control.peak_forces))) if self.solved else None

    @property
    def peak_force(self) -> float | None:
        p = self.peak_forces
        return max(p.values()) if p else None

    @property
    def cost(self) -> float | None:
        if self.check is not None:
            return self.check.cost
        return self.control.cost if self.solved else None

    def to_dict(self, n_modes: int, with_control: bool = False, geometry: dict | None = None) -> dict:
        """Plain data; ``geometry`` (actuator name -> {"locations", "length"}) adds ``locations``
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
            d.update({"rank": self.rank, "t_ef": self.t_ef, "slowest_mode": self.slowest_mode,
                      "peak_forces": self.peak_forces, "cost": self.cost,
                      "diagnostic": c.diagnostic if c else None})
            if self.check is not None:
                d.update(self.check.to_dict())
                d["peak_forces"] = self.peak_forces
        return d


@dataclass(frozen=True, eq=False)
class NearOptimal:
    """The near-optimal catalogue of a group: every set within ``within`` of the optimum (κ ≤ (1 + ε)κ*,
    or score ≤ score* + ε), best first; ``complete`` when proven to hold every such set (branch and
    bound closed and the cap ``near_optimal_max`` not reached)."""

    within: float
    complete: bool
    sets: tuple[SetRow, ...]

    @property
    def count(self) -> int:
        return len(self.sets)

    def recurring(self, most: int = 10) -> list[tuple[str, int]]:
        """The candidates that recur most among the listed sets: (name, number of sets), most first."""
        from collections import Counter

        counts = Counter(a for r in self.sets for a in r.actuators)
        return sorted(counts.items(), key=lambda kv: (-kv[1], kv[0]))[:most]

    def statement(self, objective: str) -> str:
        """How many sets are within the band, whether that is all of them, and which candidates recur."""
        band = as_objective(objective).band_words(self.within)
        whole = ("complete: branch and bound proved there are no others" if self.complete else
                 "not proven complete (the cap near_optimal_max was reached, or the search did not close)")
        recur = ", ".join(f"{name} ({n:,} of {self.count:,})" for name, n in self.recurring(5))
        return (f"{self.count:,} set{'s' if self.count != 1 else ''} within the band {band}, {whole}"
                + (f"; the candidates that recur most: {recur}" if recur else ""))

    def to_dict(self) -> dict:
        return {"within": self.within, "complete": self.complete, "count": self.count,
                "sets": [list(r.actuators) for r in self.sets],
                "recurring": {name: n for name, n in self.recurring()}}


@dataclass(frozen=True, eq=False)
class RobustComparison:
    """The worst case over K models next to the nominal model's optimum.

    ``nominal`` is the nominal model's best set by the objective (its ``nominal_status``: what the
    nominal search proved), ``robust_nominal`` the worst-case optimum's figures in the nominal model,
    ``nominal_worst`` the nominal optimum's figures in its worst scenario; ``mac_min`` the least MAC
    of any matched mode of any scenario."""

    scenarios: tuple[str, ...]
    nominal: SetRow | None
    nominal_status: str
    robust_nominal: SetRow | None
    nominal_worst: SetRow | None
    mac_min: float
    objective: str = "score"

    @property
    def n_models(self) -> int:
        return len(self.scenarios) + 1

    @property
    def words(self) -> str:
        return f"worst over {self.n_models} models"

    def _value(self, r: SetRow | None) -> float | None:
        if r is None:
            return None
        return as_objective(self.objective).of(r)

    @property
    def nominal_cost(self) -> float | None:
        """What the robust choice costs in the nominal model: κ_nom(robust)/κ_nom* − 1, or the score's
        difference."""
        a, b = self._value(self.robust_nominal), self._value(self.nominal)
        if a is None or b is None:
            return None
        return as_objective(self.objective).cost(a, b)

    def statement(self) -> str:
        """The worst-case optimum next to the nominal one, and what the robust choice costs nominally."""
        obj = as_objective(self.objective)
        name = obj.symbol
        n_a = len(self.nominal.actuators) if self.nominal is not None else 0
        unit = f" {obj.unit(n_a)}" if obj.unit(n_a) else ""
        acts = lambda r: " ".join(r.actuators) if r is not None else "–"
        fmt = lambda v: "–" if v is None else f"{v:.4g}{unit}"
        cost = self.nominal_cost
        if cost is None:
            price = "its nominal cost is unknown"
        elif self.nominal is not None and self.robust_nominal is not None and \
                self.robust_nominal.indices == self.nominal.indices:
            price = "the robust choice is the nominal optimum itself: it costs nothing nominally"
        else:
            price = (f"the robust choice costs {_pct(cost)} in nominal κ" if obj.ratio else
                     f"the robust choice costs {cost:.3g} in the nominal score")
        return (f"worst case over the nominal model and {len(self.scenarios)} scenario"
                f"{'s' if len(self.scenarios) != 1 else ''} ({', '.join(self.scenarios)}; modes matched by MAC ≥ "
                f"{self.mac_min:.3f}); nominal optimum {acts(self.nominal)} (nominal {name} "
                f"{fmt(self._value(self.nominal))}, worst {fmt(self._value(self.nominal_worst))}); the worst-case "
                f"optimum's nominal {name} {fmt(self._value(self.robust_nominal))}: {price}")

    def to_dict(self, n: int) -> dict:
        row = lambda r: None if r is None else r.to_dict(n)
        return {"models": self.n_models, "scenarios": list(self.scenarios), "nominal_best": row(self.nominal),
                "nominal_status": self.nominal_status, "robust_best_nominal": row(self.robust_nominal),
                "nominal_best_worst": row(self.nominal_worst), "nominal_cost": self.nominal_cost,
                "mac_min": self.mac_min}


@dataclass(frozen=True, eq=False)
class GroupResult:
    """One (n_m, n_a) group: what was searched, what was proven, what is recommended."""

    n_modes: int
    n_actuators: int
    method: str
    n_sets: int                              # C(n_cand, n_a)
    n_evaluated: int
    n_degenerate: int
    n_mirrored: int                          # skipped as mirror images of another set
    degenerate_examples: tuple[tuple[str, ...], ...]
    pareto: tuple[SetRow, ...]
    top: tuple[SetRow, ...]                  # the feasible checked sets in the objective's order (ranked)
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
    infeasible: tuple[SetRow, ...] = ()      # checked sets outside the limits, with their numbers
    notes: tuple[str, ...] = ()
    decision: Decision | None = None         # None when the control stage was not run
    profile: Scores | None = None            # single-actuator λ, κ of every candidate (ss_beam positions)
    checked: tuple[SetRow, ...] = ()         # every set through the control stage, in the objective's order
    engine: str = "in-process"               # where the search ran: in-process | dask: N workers
    near: NearOptimal | None = None          # the near-optimal catalogue (search.near_optimal)
    robust: RobustComparison | None = None   # robust = "worst": the worst case next to the nominal optimum
    branching: str | None = None             # branch and bound's tree: member | cluster (None: not searched)

    @property
    def gap(self) -> float | None:
        """How far the best set may be from the optimum: 0 when exhaustive or proven;
        κ_best/κ_bound − 1 (objective κ) or score_best − score_bound (the score) otherwise."""
        if self.status in ("exhaustive", "proven_optimal"):
            return 0.0 if self.best is not None else None
        if self.best is None or self.objective_bound is None:
            return None
        obj = as_objective(self.objective)
        if obj.ratio and not self.objective_bound > 0:
            return None
        return float(obj.gap(obj.of(self.best), self.objective_bound))

    @property
    def gap_nats(self) -> float | None:
        """The gap in nats: ln κ_best − ln κ_bound = the gap in ln|det B̂_top| (κ = 1/|det B̂_top|),
        or the score's difference (the score is a sum of logarithms)."""
        g = self.gap
        if g is None:
            return None
        return as_objective(self.objective).gap_nats(g)

    def gap_words(self) -> str:
        """What the gap means: κ sets the scale of the forces, so no set has a κ below
        κ_best/(1 + gap); for the score, the difference in its logarithmic units."""
        g = self.gap
        if g is None or not np.isfinite(g):
            return "no finite bound"
        if as_objective(self.objective).ratio:
            return (f"gap {_pct(g)} in κ ({np.log1p(g):.3g} nats): κ sets the scale of the actuator forces, "
                    f"so no set can need forces below {1 / (1 + g):.1%} of this set's (by κ)")
        return (f"gap {g:.3g} in the score (nats, a factor e^{g:.3g} = {np.exp(g):.3g} in λ or κ): no set's score "
                f"is below {self.best.score - g:.4g}")

    @property
    def front_exact(self) -> bool:
        """The Pareto front is exact only where every set was scored."""
        return self.status == "exhaustive"

    @property
    def key(self) -> str:
        return f"nm{self.n_modes}_na{self.n_actuators}"

    @property
    def fully_actuated(self) -> bool:
        return self.n_modes == self.n_actuators

    @property
    def chosen(self) -> SetRow | None:
        """The set the group answers with: the recommended set, else the closest, else (no control
        stage) the best by the objective."""
        if self.decision is not None:
            return self.decision.chosen
        return self.best

    def objective_statement(self) -> str:
        """What was proven about the objective (the first of the two statements)."""
        obj = as_objective(self.objective).title
        best = " ".join(self.best.actuators) if self.best else "–"
        if self.best is None and self.status in ("exhaustive", "proven_optimal"):
            return f"every set scored: none controls the {self.n_modes} retained modes (every set is degenerate)"
        return {"exhaustive": f"every set scored: {best} is the best there is by the {obj}",
                "proven_optimal": f"branch and bound closed: {best} is proven the best there is by the {obj}",
                "time_limit": f"branch and bound stopped at the time limit: {best} is within the proven bound "
                              f"of the {obj} by a {self.gap_words()}",
                "heuristic": f"local search: no claim on how far {best} is from the best by the {obj}"}[self.status]

    def statement(self) -> str:
        """Both statements, for people: the objective's certificate; the recommendation."""
        text = self.objective_statement()
        return text + ("; " + self.decision.statement() if self.decision is not None else "")

    def to_dict(self, geometry: dict | None = None) -> dict:
        """Plain data (one entry of ``groups``); ``geometry`` as for :meth:`SetRow.to_dict` adds the
        actuators' ``locations`` and ``length`` to every set listed."""
        n, geo = self.n_modes, geometry
        dec = self.decision
        row = lambda r, extra=None: None if r is None else dict(r.to_dict(n, with_control=True, geometry=geo),
                                                                 **(extra or {}))
        out = {"n_modes": n, "n_actuators": self.n_actuators, "method": self.method, "status": self.status,
               "objective": self.objective, "best": self.best.to_dict(n, geometry=geo) if self.best else None,
               "bound": self.objective_bound, "n_sets": self.n_sets, "n_evaluated": self.n_evaluated,
               "n_pruned": self.n_pruned, "seconds": self.seconds, "front_exact": self.front_exact,
               "load": dec.load if dec else None, "limits": dec.limits.to_dict() if dec else None,
               "criterion": dec.criterion if dec else None,
               "recommended": row(dec.recommended, {"criterion": dec.criterion, "value": dec.value,
                                                    "reason": dec.reason}) if dec and dec.recommended else None,
               "closest": row(dec.closest, {"reason": dec.reason}) if dec and dec.closest else None,
               "n_checked": dec.n_checked if dec else 0, "n_feasible": dec.n_feasible if dec else 0,
               "alternatives": [{"criterion": c, "actuators": list(r.actuators), "value": v}
                                for c, r, v in dec.alternatives] if dec else [],
               "status_text": {"objective": self.objective_statement(),
                               "recommendation": dec.statement() if dec else None},
               "infeasible": [r.to_dict(n, with_control=True, geometry=geo) for r in self.infeasible],
               "notes": list(self.notes), "degenerate": self.n_degenerate,
               "degenerate_examples": [list(s) for s in self.degenerate_examples],
               "kappa_bound": self.bound.kappa_bound, "bound_status": self.bound.status, "gap": self.gap,
               "gap_nats": self.gap_nats, "engine": self.engine, "branching": self.branching,
               "near_optimal": self.near.to_dict() if self.near is not None else None,
               "robust": self.robust.words if self.robust is not None else "nominal",
               "robust_comparison": self.robust.to_dict(n) if self.robust is not None else None,
               "n_mirrored": self.n_mirrored,
               "best_kappa": self.best_kappa.to_dict(n, geometry=geo) if self.best_kappa else None,
               "rank_correlation": self.rank_correlation,
               "pareto": [r.to_dict(n, geometry=geo) for r in self.pareto],
               "top": [r.to_dict(n, with_control=True, geometry=geo) for r in self.top],
               "cases": [dict(r.to_dict(n, geometry=geo), name=name, rank=r.rank) for name, r in self.reference]}
        return out


def _pct(v) -> str:
    return "–" if v is None or not np.isfinite(v) else f"{v:.2%}"


@dataclass(frozen=True, eq=False)
class SearchResult:
    """The placement search of a study (:func:`cmsoc.run_search`), group by group.

    Attributes
    ----------
    title : str
        The study's title.
    candidates_kind : str
        ``"members"``, ``"node_pairs"``, ``"keypoint_pairs"``, ``"positions"`` or ``"list"``.
    n_candidates : int
        The candidates of the first n_m searched.
    groups : tuple of GroupResult
        One per (n_m, n_a) group searched.
    candidates : dict
        n_m -> the Candidates of that mode count.
    skipped : tuple of str
        The (n_m, n_a) groups not formed (n_a above n_m or above the number of candidates).
    """

    title: str
    candidates_kind: str
    n_candidates: int
    groups: tuple[GroupResult, ...]
    candidates: dict
    skipped: tuple[str, ...] = ()

    @property
    def n_evaluated(self) -> int:
        return sum(g.n_evaluated for g in self.groups)

    @property
    def method(self) -> str:
        methods = {g.method for g in self.groups}
        return methods.pop() if len(methods) == 1 else "mixed"

    def to_dict(self, geometry: dict | None = None) -> dict:
        """Plain data, as ``search --json`` prints it (the interface spec's search object);
        ``geometry`` (n_m -> actuator -> {"locations", "length"}) adds where the actuators go."""
        from ..jsonout import plain

        geometry = geometry or {}
        groups = [g.to_dict(geometry=geometry.get(g.n_modes)) for g in self.groups]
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

    def to_frame(self, kind: str = "checked"):
        """A tidy frame.

        ``kind="checked"`` (the default): one row per set checked in the control stage, of every group —
        the feasible ranked sets first (``rank`` 1, 2, …), then those outside the limits (``rank`` empty) —
        with n_modes, n_actuators, status, kind ("top" | "infeasible"), rank, actuators (a list), λ, κ,
        score, t_ef [s], slowest mode, cost J, feasible, violations (a list of sentences),
        largest_utilisation, governs (the limit with the largest utilisation: "force", "stroke",
        "settling_time"; "spillover" or "no solution" where that is what fails), peak_force [N] and
        stroke [m] (the largest of the set's), and per actuator ``peak_forces`` {actuator: N},
        ``strokes`` {actuator: m} and ``utilisation`` {actuator: {"force"|"capacity"|"stroke": ratio}}.
        Its rows are ranking.csv's ``top`` and ``infeasible`` rows, in the same order with the same numbers.

        ``kind="sets"``: every scored set the search kept (the sample of the Pareto plot; all of them for
        an exhaustive search of a small group): n_modes, n_actuators, actuators, λ, κ, score, degenerate."""
        import pandas as pd

        if kind == "sets":
            rows = []
            for g in self.groups:
                if g.sample is None:
                    continue
                names = self.candidates[g.n_modes].names
                score = g.sample.score
                for i, s in enumerate(np.asarray(g.sample.sets)):
                    rows.append({"n_modes": g.n_modes, "n_actuators": g.n_actuators,
                                 "actuators": [names[j] for j in s], "lambda": _finite(g.sample.lam[i]),
                                 "kappa": _finite(g.sample.kappa[i]), "score": _finite(score[i]),
                                 "degenerate": bool(g.sample.degenerate[i])})
            return pd.DataFrame(rows, columns=["n_modes", "n_actuators", "actuators", "lambda", "kappa", "score",
                                               "degenerate"])
        if kind != "checked":
            from ..errors import InputError
            raise InputError("kind", f'to_frame(kind={kind!r}): give "checked" or "sets"')
        rows = []
        for g in self.groups:
            d = g.to_dict()
            for set_kind in ("top", "infeasible"):
                for r in d[set_kind]:
                    rows.append({"n_modes": g.n_modes, "n_actuators": g.n_actuators, "status": g.status,
                                 "kind": set_kind, "rank": r.get("rank"), "actuators": list(r["actuators"])}
                                | {k: r.get(k) for k in FRAME_COLUMNS} | set_record(r)
                                | {"violations": list(r.get("violations") or []),
                                   "peak_forces": r.get("peak_forces"), "strokes": r.get("stroke"),
                                   "utilisation": r.get("utilisation_per_actuator")})
        columns = ["n_modes", "n_actuators", "status", "kind", "rank", "actuators", *FRAME_COLUMNS, "peak_force",
                   "stroke", "largest_utilisation", "governs", "violations", "peak_forces", "strokes", "utilisation"]
        table = pd.DataFrame(rows, columns=columns)
        for col in ("rank", "slowest_mode"):
            table[col] = table[col].astype("Int64")          # integers, blank where undefined (as in ranking.csv)
        return table

    def _repr_html_(self) -> str:
        from ..notebook import frame_html
        groups = "; ".join(f"n_m = {g.n_modes}, n_a = {g.n_actuators}: {g.status}" for g in self.groups)
        return frame_html(self.to_frame(), f"{self.title or 'search'}: {self.n_candidates:,} candidates, "
                                           f"{self.n_evaluated:,} sets evaluated ({groups})",
                          [g.statement() for g in self.groups])


FRAME_COLUMNS = ("lambda", "kappa", "score", "t_ef", "slowest_mode", "cost", "feasible")


def _finite(v):
    v = float(v)
    return v if np.isfinite(v) else None


def governs(r: dict) -> str | None:
    """Which limit governs a checked set (its plain dict): the one with the largest utilisation —
    "force" (the force limit or the member's capacity), "stroke", "settling_time" —, or, where no
    numeric limit is the one that fails, "spillover" or "no solution"; None where nothing is limited."""
    violations = r.get("violations") or []
    if any(v.startswith("no control-stage solution") for v in violations):
        return "no solution"
    util = {k: v for k, v in (r.get("utilisation") or {}).items() if k != "capacity" and v is not None}
    if util:
        key = max(util, key=util.get)
        if util[key] <= 1.0 and any(v.startswith("spillover") for v in violations):
            return "spillover"
        return key
    return "spillover" if any(v.startswith("spillover") for v in violations) else None


def set_record(r: dict) -> dict:
    """The summary numbers of a checked set (its plain dict), as ranking.csv and :meth:`SearchResult.to_frame`
    give them: peak_force [N] and stroke [m] (the largest over the actuators), largest_utilisation, governs."""
    return {"peak_force": max(r["peak_forces"].values()) if r.get("peak_forces") else None,
            "stroke": max(r["stroke"].values()) if r.get("stroke") else None,
            "largest_utilisation": max((v for k, v in (r.get("utilisation") or {}).items() if k != "capacity"),
                                       default=None),
            "governs": governs(r)}
