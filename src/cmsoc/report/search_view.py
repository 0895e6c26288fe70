"""The presentation model of a search: built once from the result, rendered four ways.

:class:`SearchView` takes a :class:`~cmsoc.placement.result.SearchResult` (which
carries each group's decision) and the model's geometry, and holds what every
output shows: the JSON object (``search --json``), the summary rows (one per
group: the recommended or closest set, its load, numbers, utilisation and the
two statements), the ranking table (ranking.csv) and the terminal lines.
report.md/report.html (:mod:`.search_report`) render the same view.  Nothing
here scores a set or decides which set to recommend: it reads the result.
"""

from __future__ import annotations

import json
from dataclasses import dataclass
from functools import cached_property

import numpy as np

from ..jsonout import plain
from ..placement.objective import objective as as_objective
from ..placement.result import set_record
from ..units import COST_UNIT, kappa_unit
from .structure import actuator_geometry, format_location


def group_geometry(result, model=None, named=None) -> dict:
    """n_m -> {actuator name: {"locations", "length"}} for the candidates of each group (and the
    named actuators, so that configured cases are located too); {} without a model with a mesh."""
    if model is None or getattr(model, "mesh", None) is None:
        return {}
    base = actuator_geometry(list((named or {}).values()), model)
    return {n: base | actuator_geometry(c.actuators, model) for n, c in result.candidates.items()}


@dataclass(frozen=True, eq=False)
class SearchView:
    """A search result with its geometry, and every rendering of it."""

    result: object
    geometry: dict                        # n_m -> actuator -> {"locations", "length"}

    @classmethod
    def build(cls, result, model=None, named=None) -> "SearchView":
        """The view of ``result`` with its geometry; its JSON and summary are made here, once (every
        rendering reads them: the terminal, ``--json``, ranking.csv and the report)."""
        view = cls(result, group_geometry(result, model, named))
        view.summary                        # noqa: B018  (cached: also makes the JSON)
        return view

    @cached_property
    def json(self) -> dict:
        """``search --json``: the result's plain data with the actuators' locations and lengths."""
        return plain(self.result.to_dict(self.geometry))

    @cached_property
    def summary(self) -> list[dict]:
        """One plain dict per group (the JSON group's decision fields, flattened for tables)."""
        out = []
        for g, d in zip(self.result.groups, self.json["groups"]):
            role = "recommended" if d["recommended"] else "closest" if d["closest"] else "best"
            row = d["recommended"] or d["closest"] or d["best"] or {}
            chosen = g.chosen
            out.append({
                "n_modes": g.n_modes, "n_actuators": g.n_actuators, "role": role,
                "actuators": list(row.get("actuators", [])), "locations": row.get("locations"),
                "length": row.get("length"), "lambda": row.get("lambda"), "kappa": row.get("kappa"),
                "score": row.get("score"), "t_ef": row.get("t_ef"), "peak_forces": row.get("peak_forces"),
                "stroke": row.get("stroke"), "capacity": row.get("capacity"), "force_limits": row.get("force_limits"),
                "utilisation": row.get("utilisation"), "cost": row.get("cost"),
                "violations": row.get("violations") or [], "spillover": row.get("spillover"),
                "load": d["load"], "limits": d["limits"], "criterion": d["criterion"],
                "reason": row.get("reason"), "n_checked": d["n_checked"], "n_feasible": d["n_feasible"],
                "alternatives": d["alternatives"], "status": g.status, "gap": g.gap,
                "status_text": d["status_text"]["objective"], "decision_text": d["status_text"]["recommendation"],
                "fully_actuated": g.fully_actuated,
                "best_by_objective": list(g.best.actuators) if g.best is not None and chosen is not None
                and tuple(g.best.actuators) != tuple(chosen.actuators) else None})
        return out

    # -- ranking.csv --------------------------------------------------------------------
    def ranking_table(self):
        """ranking.csv as a frame: one row per checked (top and infeasible), Pareto-front and
        configured-case set of every group.  ``recommended`` marks the group's recommended (or closest)
        set; dict columns (``peak_forces_N``, ``stroke_m``, ``capacity_N``, ``utilisation``,
        ``locations_m``, ``length_m``) are JSON."""
        import pandas as pd

        table = pd.DataFrame(self.ranking_rows())
        for col in ("rank", "slowest_mode"):
            if col in table:
                table[col] = table[col].astype("Int64")          # integers, blank where undefined
        return table

    def ranking_csv(self) -> str:
        """ranking.csv's text: :meth:`ranking_table` as ``to_csv(index=False)`` writes it, without pandas
        (its import is a third of a small report's time)."""
        import csv
        import io

        rows = self.ranking_rows()
        buf = io.StringIO()
        if not rows:
            return "\n"
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(list(rows[0]))
        cell = lambda v: "" if v is None or (isinstance(v, float) and v != v) else repr(v) if isinstance(v, float) \
            else str(v)
        for r in rows:
            w.writerow([cell(v) for v in r.values()])
        return buf.getvalue()

    def ranking_rows(self) -> list[dict]:
        """The rows of ranking.csv, plain."""
        rows = []
        dumps = lambda v: json.dumps(v) if v else None
        for g, d in zip(self.result.groups, self.json["groups"]):
            c = self.result.candidates[g.n_modes]
            chosen = d["recommended"] or d["closest"]
            pick = tuple(chosen["actuators"]) if chosen else None

            def add(kind, r, name=""):
                rec = set_record(r)
                rows.append({
                    "n_modes": g.n_modes, "n_actuators": g.n_actuators, "kind": kind, "rank": r.get("rank"),
                    "case": name, "actuators": " ".join(r["actuators"]),
                    "recommended": kind in ("top", "infeasible") and tuple(r["actuators"]) == pick,
                    "feasible": r.get("feasible"),
                    "equivalent": "; ".join(f"{a} ≡ {', '.join(c.aliases[a])}" for a in r["actuators"]
                                            if a in (c.aliases or {})),
                    "lambda": r["lambda"], "kappa": r["kappa"], "score": r["score"], "t_ef": r.get("t_ef"),
                    "slowest_mode": r.get("slowest_mode"),
                    "peak_force": rec["peak_force"], "stroke": rec["stroke"], "cost": r.get("cost"),
                    "largest_utilisation": rec["largest_utilisation"], "governs": rec["governs"],
                    "violations": "; ".join(r.get("violations") or []),
                    "spillover_stable": (r.get("spillover") or {}).get("stable"),
                    "peak_forces_N": dumps(r.get("peak_forces")), "stroke_m": dumps(r.get("stroke")),
                    "capacity_N": dumps(r.get("capacity")), "utilisation": dumps(r.get("utilisation")),
                    "locations_m": dumps(r.get("locations")), "length_m": dumps(r.get("length")),
                    "load": d["load"]})
            for r in d["top"]:
                add("top", r)
            for r in d["infeasible"]:
                add("infeasible", r)
            for r in d["pareto"]:
                add("pareto", r)
            for r in d["cases"]:
                add("case", r, r["name"])
        return rows

    # -- the terminal -------------------------------------------------------------------
    def terminal(self, folder, label: str) -> list[str]:
        """The ``search`` command's lines: the decision summary first, then each group's table."""
        r = self.result
        lines = [f"{r.title or label}: {r.n_candidates} candidates, {r.n_evaluated:,} sets evaluated; "
                 f"report in {folder}/", "decision summary:"]
        for s, g in zip(self.summary, r.groups):
            role = {"recommended": "recommended", "closest": "NONE FEASIBLE, closest", "best": "best"}[s["role"]]
            lines.append(f"  n_m = {s['n_modes']}, n_a = {s['n_actuators']}: {role} {' '.join(s['actuators']) or '-'}; "
                         f"λ {_num(s['lambda'])}, κ {_unit(s['kappa'], kappa_unit(s['n_actuators']))}, "
                         f"t_ef {_unit(s['t_ef'], 's')}, "
                         f"peak {forces(s['peak_forces'], s['capacity'], s['force_limits'])}; "
                         f"stroke {strokes(s['stroke'])}; cost {_unit(s['cost'], COST_UNIT)}")
            if s["load"]:
                lines.append(f"      load: {s['load']}")
            lines.append(f"      objective: {s['status_text']}")
            if s["decision_text"]:
                lines.append(f"      decision: {s['decision_text']}")
            for a in s["actuators"]:
                geo = (self.geometry.get(s["n_modes"]) or {}).get(a)
                if geo:
                    lines.append(f"      {a}: {format_location(geo)} m, length {geo['length']:.3g} m")
            if s["fully_actuated"]:
                lines.append("      (fully actuated: the same t_ef and J for every set; ranked by κ)")
            if s["best_by_objective"]:
                lines.append(f"      (the best set by the objective, {' '.join(s['best_by_objective'])}, is not the "
                             "one recommended: see the group's table)")
            if s["alternatives"]:
                lines.append("      best by other criteria: " + "; ".join(
                    f"{CRITERION_LABEL[a['criterion']]} {' '.join(a['actuators'])} ({_num(a['value'])} "
                    f"{CRITERION_UNIT[a['criterion']]})" for a in s["alternatives"] if a["criterion"] in CRITERION_LABEL))
        for g, d in zip(r.groups, self.json["groups"]):
            gap = "" if g.status in ("exhaustive", "proven_optimal") else f", {_gap(g)}"
            engine = "" if g.engine == "in-process" else f", {g.engine}"
            lines.append(f"n_m = {g.n_modes}, n_a = {g.n_actuators}: {g.status} ({g.method}{engine}, {g.objective}, "
                         f"{g.n_sets:,} sets, {g.seconds:.1f} s{gap}); {g.n_degenerate:,} degenerate; "
                         f"best by the objective {' '.join(g.best.actuators) if g.best else '-'}")
            if g.near is not None:
                lines.append(f"  near-optimal: {g.near.statement(g.objective)} (every set in the JSON of search --json)")
            if g.robust is not None:
                lines.append(f"  robust: {g.robust.statement()}")
            kappa = f"kappa [{kappa_unit(g.n_actuators)}]"
            lines.append(f"  {'rank':>4} {'lambda':>10} {kappa:>14} {'t_ef [s]':>9} {'peak [N]':>10} "
                         f"{'stroke [m]':>10} {'util.':>6}  actuators")
            shown = d["infeasible"][:INFEASIBLE_SHOWN]
            for t in d["top"] + shown:
                util = max((v for k, v in (t.get("utilisation") or {}).items() if k != "capacity"), default=None)
                rank = t.get("rank") if t.get("rank") is not None else "x"
                why = ("  — " + " and ".join(dict.fromkeys(reason_of(v) for v in t.get("violations") or ()))
                       if rank == "x" and t.get("violations") else "")
                lines.append(f"  {rank:>4} {_num(t['lambda']):>10} {_num(t['kappa']):>14} {_num(t.get('t_ef')):>9} "
                             f"{_num(max(t['peak_forces'].values()) if t.get('peak_forces') else None):>10} "
                             f"{_num(max(t['stroke'].values()) if t.get('stroke') else None):>10} "
                             f"{_num(util, '.2f'):>6}  {' '.join(t['actuators'])}{why}")
            if d["infeasible"]:
                more = len(d["infeasible"]) - len(shown)
                lines.append("  (x: outside the limits, not ranked" + (f"; {more} more in ranking.csv and report.md)"
                                                                       if more > 0 else ")"))
            for n in g.notes:
                lines.append(f"  [{n}]")
        return lines


def _gap(g) -> str:
    """The gap at the time limit: in % of κ (and nats), or the score's difference."""
    return as_objective(g.objective).gap_short(g.gap, g.gap_nats)


INFEASIBLE_SHOWN = 5             # the terminal lists the first few infeasible sets; the files list them all

CRITERION_LABEL = {"peak_force": "least peak force", "settling_time": "fastest", "cost": "least cost",
                   "stroke": "least stroke"}
CRITERION_UNIT = {"peak_force": "N", "settling_time": "s", "cost": COST_UNIT, "stroke": "m"}


def alternatives(s: dict) -> list[str]:
    """'fastest feasible: C (t_ef 0.767 s)' for each other criterion whose best set differs."""
    return [f"(best by another criterion — {CRITERION_LABEL[a['criterion']]}: {' '.join(a['actuators'])}, "
            f"{_num(a['value'])} {CRITERION_UNIT[a['criterion']]})" for a in s["alternatives"]
            if a["criterion"] in CRITERION_LABEL]


def _num(v, spec: str = ".4g") -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def _unit(v, unit: str) -> str:
    """'3.643 √kg', or '-' for a missing value (no unit after it)."""
    text = _num(v)
    return text if text == "-" or not unit else f"{text} {unit}"


def forces(peaks: dict | None, capacity: dict | None = None, limits: dict | None = None, unit: str = "N",
           scale: float = 1.0, digits: str = ".4g", empty: str = "-") -> str:
    """'C 1474 N (116 % of its capacity 1266 N)': each actuator's peak force, against the force limit
    it is checked against and its member's capacity where they are known (in ``unit`` = N × ``scale``)."""
    if not peaks:
        return empty
    cap, lim = capacity or {}, limits or {}

    def against(a, v):
        parts = []
        if lim.get(a) and lim.get(a) != cap.get(a):
            parts.append(f"{100 * v / lim[a]:.0f} % of the limit {lim[a] * scale:.4g} {unit}")
        if cap.get(a):
            parts.append(f"{100 * v / cap[a]:.0f} % of its capacity {cap[a] * scale:.4g} {unit}")
        return f" ({'; '.join(parts)})" if parts else ""
    return ", ".join(f"{a} {v * scale:{digits}} {unit}{against(a, v)}" for a, v in peaks.items())


def strokes(values: dict | None) -> str:
    if not values:
        return "-"
    return ", ".join(f"{a} {v:.3g} m" for a, v in values.items())


REASONS = (                      # (pattern of a violation, the reason it is grouped under)
    (r"^peak force .* exceeds its member capacity", "peak force above the member's capacity"),
    (r"^peak force .* exceeds the force limit", "peak force above the force limit"),
    (r"^compressive peak force .* exceeds its member's buckling", "compressive peak above the member's buckling resistance"),
    (r"^compressive peak force .* exceeds its member's yield", "compressive peak above the member's yield resistance"),
    (r"^tensile peak force .* exceeds its member's yield", "tensile peak above the member's yield resistance"),
    (r"peak force .* exceeds the rating of actuator type", "peak force above the actuator type's rating"),
    (r"peak force .* exceeds the force limit", "peak force above the force limit"),
    (r"^stroke .* exceeds", "stroke above the limit"),
    (r"^t_ef .* exceeds", "settling time t_ef above the limit"),
    (r"^spillover: the sensor loop is unstable", "spillover: the sensor loop is unstable"),
    (r"^spillover: the sensor loop cannot be closed", "spillover: the sensor loop cannot be closed"),
    (r"^no control-stage solution", "no control-stage solution"),
)


def reason_of(violation: str) -> str:
    """The reason a violation is grouped under: its sentence without the set's own numbers."""
    import re

    for pattern, reason in REASONS:
        if re.search(pattern, violation):
            return reason
    return re.sub(r"[-+]?\d[\d.,]*(e[-+]?\d+)?", "#", violation)


def infeasible_reasons(rows: list[dict]) -> list[tuple[str, list[dict]]]:
    """The checked sets outside the limits grouped by their reasons (a set over two limits is under
    both, joined by " and "), the largest group first, each group's sets in the objective's order."""
    groups: dict[str, list[dict]] = {}
    for r in rows:
        key = " and ".join(dict.fromkeys(reason_of(v) for v in (r.get("violations") or []))) or "outside the limits"
        groups.setdefault(key, []).append(r)
    return sorted(groups.items(), key=lambda kv: -len(kv[1]))
