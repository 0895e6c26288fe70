"""The decision of a search group: which checked set to recommend, under which load and limits.

The search proves (or bounds) which set is best *by its objective* (κ or the
score |ln λ| + ln κ).  The design answer is a second statement: the best
``check_top`` sets by the objective go through the control stage under a
stated load, each is checked against the limits, and among the feasible ones
the criterion ``decide`` picks the recommended set.

* **Load** — ``case``: the reference case's initial state; ``envelope``: the
  worst case over every initial modal state of a given energy
  (:mod:`cmsoc.envelope`).  Every force and stroke belongs to that load.
* **Limits** — per actuator, the largest peak force against ``force_limit``
  (a number, or ``"capacity"``: min(σ_y A, π²EI/(KL)²) of the member it
  replaces, :mod:`cmsoc.capacity`); the largest stroke against
  ``stroke_limit``; the slowest settling time t_ef against
  ``settling_time_max``; with ``require_stable`` the sensor-feedback loop on
  the residual modes must be asymptotically stable.  The utilisation of a
  limit is value / limit (≤ 1 is within it).
* **Criterion** — ``score``: the first feasible set in the ranking order (the score |ln λ| + ln κ);
  ``peak_force``, ``settling_time``, ``cost``, ``stroke``: the least largest
  peak force, the least t_ef, the least cost J, the least largest stroke, ties
  broken by the objective's order.
* **Closest** — when no checked set is feasible: the solved set with the least
  largest utilisation; with ``require_stable`` an unstable sensor loop ranks above
  any utilisation (every stable set first; among unstable ones the least max Re λ).
* **Code resistances, actuator types, tuning** (issue 30) — with ``capacity_code``
  en1993 / aisc360 or an actuator type, each actuator's peak compressive and peak
  tensile force are checked each against its own limit (:class:`cmsoc.capacity.AxialCheck`);
  ``decide = "cost"`` takes the catalogue's cost where the types give one; with
  ``tune = "effort"`` every checked set is judged at its limit (t_ef there).

What this promises: the recommended set is the best of the N checked sets by
the criterion within the limits — nothing about the sets that were not
checked.  The objective's certificate (exhaustive, proven optimal, a gap) is
kept apart from it (:attr:`Decision.statement`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Sequence

from ..choices import DECISION_CRITERIA
from ..tolerances import DECISION_TIE_RTOL

CRITERION_WORDS = {"score": "the ranking score |ln λ| + ln κ", "peak_force": "the least largest peak force",
                   "settling_time": "the shortest settling time t_ef", "cost": "the least cost J",
                   "stroke": "the least largest stroke"}
CRITERION_UNITS = {"peak_force": "N", "settling_time": "s", "cost": "J·s", "stroke": "m"}


@dataclass(frozen=True)
class Limits:
    """What every checked set is compared with (the ``[search]`` keys of the same names)."""

    force: float | None = None               # N per actuator
    force_capacity: bool = False             # force_limit = "capacity": each actuator's member capacity
    stroke: float | None = None              # m
    settling_time: float | None = None       # s
    require_stable: bool = False

    @classmethod
    def of(cls, settings) -> "Limits":
        """The limits of a :class:`~cmsoc.settings.DecisionRole` (or the whole SearchSettings)."""
        f = settings.force_limit
        return cls(force=None if f is None or f == "capacity" else float(f), force_capacity=f == "capacity",
                   stroke=settings.stroke_limit, settling_time=settings.settling_time_max,
                   require_stable=bool(settings.require_stable))

    @property
    def any(self) -> bool:
        return self.force is not None or self.force_capacity or self.stroke is not None \
            or self.settling_time is not None or self.require_stable

    def to_dict(self) -> dict:
        return {"force_limit": "capacity" if self.force_capacity else self.force, "stroke_limit": self.stroke,
                "settling_time_max": self.settling_time, "require_stable": self.require_stable}

    def words(self) -> str:
        parts = []
        if self.force_capacity:
            parts.append("peak force ≤ the member's capacity")
        elif self.force is not None:
            parts.append(f"peak force ≤ {self.force:g} N")
        if self.stroke is not None:
            parts.append(f"stroke ≤ {self.stroke:g} m")
        if self.settling_time is not None:
            parts.append(f"t_ef ≤ {self.settling_time:g} s")
        if self.require_stable:
            parts.append("stable with the sensors on the residual modes")
        return ", ".join(parts) or "none"


@dataclass(frozen=True)
class Spillover:
    """The sensor-feedback loop of a set closed on the n_v-mode verification model (§3.4)."""

    stable: bool | None                      # None: the sensors cannot observe the modal state
    max_real: float | None                   # s⁻¹: the largest real part of the closed-loop poles
    n_modes: int                             # n_v
    note: str | None = None

    def to_dict(self) -> dict:
        return {"stable": self.stable, "max_real": self.max_real, "n_modes": self.n_modes, "note": self.note}


@dataclass(frozen=True)
class Check:
    """One set through the control stage under the stated load, against the limits."""

    actuators: tuple[str, ...]
    solved: bool
    peak_forces: tuple[float, ...] | None = None      # N, per actuator
    strokes: tuple[float, ...] | None = None          # m, per actuator
    capacities: tuple[float | None, ...] | None = None    # N, per actuator (None: no capacity)
    t_ef: float | None = None                         # s
    cost: float | None = None                         # J (3.7) under the load
    spillover: Spillover | None = None
    utilisation: dict = field(default_factory=dict)   # "force" | "stroke" | "settling_time" | "capacity" -> largest ratio
    violations: tuple[str, ...] = ()
    diagnostic: str | None = None
    stroke_limit: float | None = None                 # m, for the per-actuator utilisation
    force_limits: tuple[float | None, ...] | None = None  # N, per actuator: what the peak force is checked against
    axial: tuple | None = None                        # per actuator: capacity.AxialCheck (compression, tension)
    actuator_type: str | None = None                  # the actuator type the set gets (search.actuator)
    type_cost: float | None = None                    # the catalogue's cost of the set (n_a × the type's cost)
    tuned: dict | None = None                         # tune = "effort": {effort_scale, t_ef, cost, reached, reason}
    robust: dict | None = None                        # robust = "worst": {models, labels, words, nominal, per_model}

    @property
    def feasible(self) -> bool:
        return self.solved and not self.violations

    @property
    def unstable(self) -> bool:
        """The sensor loop is unstable (or cannot be closed) where stability is required."""
        return any(v.startswith("spillover") for v in self.violations)

    @property
    def worst(self) -> float:
        """The largest utilisation of any numeric limit (∞ when the control stage has no solution)."""
        if not self.solved:
            return math.inf
        return max((v for k, v in self.utilisation.items() if k != "capacity"), default=0.0)

    @property
    def instability(self) -> float | None:
        """max Re λ [s⁻¹] of the sensor loop where stability is required and it is unstable (∞: it cannot
        be closed); None where it is stable or not required."""
        if not self.unstable:
            return None
        s = self.spillover
        return math.inf if s is None or s.stable is None or s.max_real is None else s.max_real

    @property
    def reason(self) -> str | None:
        """Why the set is infeasible, in words (None when it is feasible)."""
        if self.feasible:
            return None
        if not self.solved:
            return "the control stage has no solution" + (f" ({self.diagnostic})" if self.diagnostic else "")
        return "outside the limits: " + "; ".join(self.violations)

    @property
    def peak_force(self) -> float | None:
        return max(self.peak_forces) if self.peak_forces else None

    @property
    def stroke(self) -> float | None:
        return max(self.strokes) if self.strokes else None

    def per_actuator(self, values) -> dict | None:
        return None if values is None else dict(zip(self.actuators, values))

    def utilisation_by_actuator(self) -> dict | None:
        """{actuator: {"force": peak/limit, "stroke": stroke/limit}} where a limit exists."""
        out = {}
        for i, a in enumerate(self.actuators):
            u = {}
            cap = self.capacities[i] if self.capacities is not None else None
            lim = self.force_limits[i] if self.force_limits is not None else None
            if self.peak_forces is not None and cap:
                u["capacity"] = self.peak_forces[i] / cap
            if self.peak_forces is not None and lim:
                u["force"] = self.peak_forces[i] / lim
            if self.strokes is not None and self.stroke_limit:
                u["stroke"] = self.strokes[i] / self.stroke_limit
            if u:
                out[a] = u
        return out or None

    def to_dict(self) -> dict:
        return {"peak_forces": self.per_actuator(self.peak_forces), "stroke": self.per_actuator(self.strokes),
                "capacity": self.per_actuator(self.capacities) if self.capacities is not None
                and any(c is not None for c in self.capacities) else None,
                "force_limits": self.per_actuator(self.force_limits) if self.force_limits is not None
                and any(c is not None for c in self.force_limits) else None,
                "utilisation": dict(self.utilisation) or None,
                "utilisation_per_actuator": self.utilisation_by_actuator(), "feasible": self.feasible,
                "violations": list(self.violations),
                "spillover": self.spillover.to_dict() if self.spillover is not None else None,
                **self._design_dict()}

    def _design_dict(self) -> dict:
        """The fourth wave's figures (issue 30), only where they exist: the axial check per actuator,
        the actuator type, the tuned effort, the reason an infeasible set fails, its instability."""
        out = {}
        if self.axial is not None and any(a is not None for a in self.axial):
            out[CAPACITY_CHECK_KEY] = {a: (c.to_dict() if c is not None else None)
                                       for a, c in zip(self.actuators, self.axial)}
        if self.actuator_type is not None:
            out["actuator_type"] = self.actuator_type
            out["actuator_cost"] = self.type_cost
        if self.tuned is not None:
            out["tuned"] = dict(self.tuned)
        if self.robust is not None:
            out[ROBUST_CHECK_KEY] = dict(self.robust)
        if not self.feasible:
            out["infeasible_reason"] = self.reason
        if self.instability is not None:
            out["instability"] = self.instability
        return out


def check_limits(actuators: Sequence[str], limits: Limits, *, solved: bool, peak_forces=None, strokes=None,
                 force_limits=None, capacities=None, t_ef=None, cost=None, spillover: Spillover | None = None,
                 diagnostic: str | None = None, axial=None, directional: bool = False, actuator_type=None,
                 type_cost=None, tuned=None, robust=None) -> Check:
    """Compare one set's control-stage figures with the limits.

    Parameters
    ----------
    actuators : sequence of str
    limits : Limits
    solved : bool
        Whether the control stage has a solution (an unsolved set is infeasible).
    peak_forces, strokes : sequences of float, optional
        Per actuator under the stated load [N], [m].
    force_limits : sequence of float or None, optional
        Per actuator [N]: what its peak force is checked against (``force_limit``, or its member's
        capacity with ``force_limit = "capacity"``); None: no force limit.
    capacities : sequence of float or None, optional
        Per actuator [N]: the capacity of the member it replaces, where known (reported, and
        the force limit with ``force_limit = "capacity"``).
    t_ef, cost : float, optional
    spillover : Spillover, optional
    axial : sequence of capacity.AxialCheck, optional
        Per actuator: its peak compressive and tensile forces against their own limits (reported).
    directional : bool
        Check the peak forces by ``axial`` (each sense against its own limit: a code's resistances, an
        actuator type's rating) instead of the largest |F_a| against ``force_limits``.
    actuator_type, type_cost, tuned : optional
        Carried on the Check (the type chosen, the catalogue's cost, the tuned effort).
    robust : dict, optional
        robust = "worst": the figures given are the worst over several models; this says so (K, the
        labels, the nominal figures, each model's largest), reported as ``robust_check``.

    Returns
    -------
    Check
        With ``utilisation`` {"force", "stroke", "settling_time"} (value / limit, the largest over the
        actuators; ``"capacity"``: peak / member capacity, reported even where it is not a limit) and the
        ``violations`` in words.
    """
    acts = tuple(actuators)
    tup = lambda v: None if v is None else tuple(None if x is None else float(x) for x in v)
    peak_forces, strokes, caps, flim = tup(peak_forces), tup(strokes), tup(capacities), tup(force_limits)
    util, bad = {}, []
    if not solved:
        bad.append("no control-stage solution")
    if solved and peak_forces is not None and directional and axial is not None:
        member = [c.member_utilisation() for c in axial if c is not None and c.member is not None]
        if member:
            util["capacity"] = max(member)
        ratios = [(c.utilisation, c, a) for a, c in zip(acts, axial) if c is not None and c.utilisation is not None]
        if ratios:
            util["force"] = max(r[0] for r in ratios)
            over = [r for r in ratios if r[0] > 1.0]
            if over:
                _, c, a = max(over, key=lambda r: r[0])
                sense = c.governing
                lim, why = c.limit(sense)
                peak = c.compression_peak if sense == "compression" else c.tension_peak
                bad.append(f"{'compressive' if sense == 'compression' else 'tensile'} peak force {peak:.4g} N of "
                           f"{a} exceeds {_limit_words(why, c)} {lim:.4g} N")
        caps = tuple(None if c is None or c.member is None else
                     getattr(c.member, c.governing or "compression") for c in axial)
        flim = tuple(None if c is None or c.governing is None else c.limit(c.governing)[0] for c in axial)
    elif solved and peak_forces is not None:
        if caps is not None and any(c for c in caps):
            util["capacity"] = max(f / c for f, c in zip(peak_forces, caps) if c)
        if flim is not None and any(c for c in flim):
            ratios = [(f / c, a, f, c) for a, f, c in zip(acts, peak_forces, flim) if c]
            util["force"] = max(r[0] for r in ratios)
            over = [r for r in ratios if r[0] > 1.0]
            if over:
                r = max(over)
                bad.append(f"peak force {r[2]:.4g} N of {r[1]} exceeds "
                           f"{'its member capacity' if limits.force_capacity else 'the force limit'} {r[3]:.4g} N")
    if solved and limits.stroke is not None and strokes is not None:
        util["stroke"] = max(strokes) / limits.stroke
        if util["stroke"] > 1.0:
            j = max(range(len(strokes)), key=lambda i: strokes[i])
            bad.append(f"stroke {strokes[j]:.4g} m of {acts[j]} exceeds {limits.stroke:g} m")
    if solved and limits.settling_time is not None and t_ef is not None:
        util["settling_time"] = t_ef / limits.settling_time
        if util["settling_time"] > 1.0:
            bad.append(f"t_ef {t_ef:.4g} s exceeds {limits.settling_time:g} s")
    if solved and limits.require_stable:
        if spillover is None or spillover.stable is None:
            bad.append("spillover: the sensor loop cannot be closed" + (f" ({spillover.note})" if spillover and
                                                                       spillover.note else ""))
        elif not spillover.stable:
            bad.append(f"spillover: the sensor loop is unstable on the {spillover.n_modes}-mode model "
                       f"(max Re λ = {spillover.max_real:.3g} s⁻¹)")
    return Check(acts, solved, peak_forces, strokes, caps, t_ef, cost, spillover, util, tuple(bad), diagnostic,
                 limits.stroke, flim, None if axial is None else tuple(axial), actuator_type, type_cost, tuned,
                 robust)


ROBUST_CHECK_KEY = "robust_check"         # the JSON key of a checked set's robust figures (robust = "worst")


CAPACITY_CHECK_KEY = "capacity_check"     # the JSON key of the per-actuator axial check (compression, tension,
                                          # governs, code); "capacity" stays {actuator: N} as the report reads it


def _limit_words(why: str | None, c) -> str:
    code = {"en1993": " (EN 1993-1-1)", "aisc360": " (AISC 360-16)"}.get(c.code, "")
    return {"buckling": f"its member's buckling resistance{code}", "yield": f"its member's yield resistance{code}",
            "actuator": f"the rating of actuator type {c.actuator_type}",
            "force_limit": "the force limit"}.get(why, "its limit")


@dataclass(frozen=True, eq=False)
class Decision:
    """The recommended set of a group (or, when no checked set is feasible, the closest one)."""

    criterion: str                           # one of DECISION_CRITERIA
    load: str                                # which initial state or envelope the forces belong to, in words
    limits: Limits
    n_checked: int
    n_feasible: int
    recommended: object | None = None        # a SetRow of the group (rank among the feasible sets)
    closest: object | None = None            # a SetRow, when nothing is feasible
    value: float | None = None               # the criterion's value of the recommended set
    reason: str = ""
    alternatives: tuple = ()                 # (criterion, SetRow, value): the best feasible set by each other criterion

    @property
    def chosen(self):
        """The recommended set, else the closest: the set the summary shows."""
        return self.recommended if self.recommended is not None else self.closest

    def statement(self) -> str:
        """The second of the two statements of a group's status: what the recommendation is."""
        if self.n_checked == 0:
            return "no set went through the control stage"
        if self.recommended is None:
            return (f"none of the {self.n_checked} checked sets is within the limits ({self.limits.words()}); "
                    f"the closest is {' '.join(self.closest.actuators) if self.closest is not None else '–'}")
        within = (f"{self.n_feasible} of them within the limits ({self.limits.words()})" if self.limits.any
                  else "no limits given")
        return (f"recommended {' '.join(self.recommended.actuators)}: the best of the {self.n_checked} checked sets "
                f"by {CRITERION_WORDS[self.criterion]}, {within}")


def criterion_value(row, criterion: str, objective: str) -> float | None:
    """The value a set is judged by (smaller is better); the objective's value for ``score``."""
    c = row.check
    if criterion == "score":
        return row.score
    if c is None or not c.solved:
        return None
    cost = c.type_cost if c.type_cost is not None else c.cost      # actuator types: the catalogue's cost
    return {"peak_force": c.peak_force, "settling_time": c.t_ef, "cost": cost, "stroke": c.stroke}[criterion]


def _first_within(scored):
    """Of (value, order, row) triples, the first in the objective's order among those whose value lies
    within DECISION_TIE_RTOL of the smallest: values equal to rounding are ties (two strokes one unit
    apart in the last digit must not let the run's rounding pick the set)."""
    if not scored:
        return None
    best = min(v for v, _, _ in scored)
    tie = DECISION_TIE_RTOL * abs(best)
    return min((t for t in scored if t[0] <= best + tie), key=lambda t: t[1])[2]


def decide(rows: Sequence, criterion: str, limits: Limits, load: str, objective: str = "score") -> Decision:
    """Pick the recommended set among checked ``rows`` (in the objective's order, each with ``.check``).

    Parameters
    ----------
    rows : sequence of SetRow
        The checked sets, best by the objective first.
    criterion : str
        One of ``score``, ``peak_force``, ``settling_time``, ``cost``, ``stroke``.
    limits : Limits
    load : str
        The load in words (kept on the decision for every output).
    objective : str
        ``score`` or ``kappa`` (the value reported for criterion ``score``).

    Returns
    -------
    Decision
    """
    if criterion not in DECISION_CRITERIA:
        raise ValueError(f"unknown criterion {criterion!r}")
    order = {id(r): k for k, r in enumerate(rows)}
    feasible = [r for r in rows if r.check is not None and r.check.feasible]

    def best_by(crit):
        scored = [(v, order[id(r)], r) for r in feasible for v in [criterion_value(r, crit, objective)]
                  if v is not None and math.isfinite(v)]
        if crit == "score":                       # the objective's order, whatever the value
            scored = [(order[id(r)], order[id(r)], r) for r in feasible]
        return _first_within(scored)

    rec = best_by(criterion)
    value = criterion_value(rec, criterion, objective) if rec is not None else None
    closest = None
    if rec is None:
        solved = [r for r in rows if r.check is not None and r.check.solved]
        if solved:
            stable = [r for r in solved if not r.check.unstable]
            if stable:                           # any stable set is closer than every unstable one
                closest = _first_within([(r.check.worst, order[id(r)], r) for r in stable])
            else:                                # the least unstable (max Re λ), then the least utilisation
                least = min(r.check.instability for r in solved)
                closest = _first_within([(r.check.worst, order[id(r)], r) for r in solved
                                         if r.check.instability == least])
    alternatives = []
    if rec is not None:
        for crit in ("peak_force", "settling_time", "cost", "stroke"):
            if crit == criterion:
                continue
            other = best_by(crit)
            if other is not None and other is not rec:
                alternatives.append((crit, other, criterion_value(other, crit, objective)))
    n_checked = len(rows)
    if rec is not None:
        unit = CRITERION_UNITS.get(criterion)
        shown = f" ({value:.4g} {unit})" if unit and value is not None else ""
        reason = (f"{CRITERION_WORDS[criterion]}{shown} among the {len(feasible)} feasible of the {n_checked} "
                  f"checked sets")
    elif closest is not None and closest.check.unstable:
        reason = (f"no checked set is within the limits, and none has a stable sensor loop; "
                  f"{' '.join(closest.actuators)} is the least unstable (max Re λ = {closest.check.instability:.3g} "
                  f"s⁻¹; largest utilisation {closest.check.worst:.3g})")
    elif closest is not None:
        reason = (f"no checked set is within the limits; {' '.join(closest.actuators)} has the least largest "
                  f"utilisation ({closest.check.worst:.3g})")
    else:
        reason = "no checked set has a control-stage solution"
    return Decision(criterion, load, limits, n_checked, len(feasible), rec, closest, value, reason,
                    tuple(alternatives))
