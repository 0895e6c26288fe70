"""Placement-search reports: ranking.csv, report.md, a self-contained report.html,
pareto.png (log–log λ vs κ, the front highlighted, the top sets labelled), the structure
with the best set of each group drawn on it and, for an ss_beam, λ and κ against x/L
(Figure 3-3).  All files are written atomically.

The report opens with the decision summary (:func:`summary_rows`: per group the best set,
where it goes, how strong and how fast it is, and what the search proved), then a section
per group with its own tables.  :func:`search_dict` is the search JSON with the actuators'
locations and lengths."""

from __future__ import annotations

from pathlib import Path

import numpy as np  # noqa: E402
import pandas as pd  # noqa: E402

import json

from .files import atomic_write_text  # noqa: E402
from .plots import subplots  # noqa: E402
from .structure import actuator_geometry, format_location, structure_figure  # noqa: E402


def ranking_table(result, geometry: dict | None = None) -> pd.DataFrame:
    """ranking.csv: one row per top, Pareto-front and configured-case set of every group.  Besides
    the documented columns: ``peak_forces_N`` ({actuator: N}, JSON), ``locations_m`` ({actuator:
    [[x, y(, z)], [x, y(, z)]]}, JSON) and ``length_m`` ({actuator: m}, JSON) where known."""
    rows = []
    geometry = geometry or {}
    for g in result.groups:
        c = result.candidates[g.n_modes]
        geo = geometry.get(g.n_modes, {})

        def add(kind, r, name=""):
            ctl = r.control
            solved = ctl is not None and ctl.law is not None
            rows.append({
                "n_modes": g.n_modes, "n_actuators": g.n_actuators, "kind": kind, "rank": r.rank, "case": name,
                "actuators": " ".join(r.actuators),
                "equivalent": "; ".join(f"{a} ≡ {', '.join(c.aliases[a])}" for a in r.actuators if a in c.aliases),
                "lambda": r.lam, "kappa": r.kappa, "score": r.score,
                "t_ef": ctl.t_ef if solved else None,
                "slowest_mode": max(ctl.poles, key=lambda p: p.settling_time).mode if solved else None,
                "peak_force": float(np.max(ctl.peak_forces)) if solved else None,
                "cost": ctl.cost if solved else None,
                "peak_forces_N": json.dumps(dict(zip(r.actuators, map(float, ctl.peak_forces)))) if solved else None,
                "locations_m": json.dumps({a: geo[a]["locations"] for a in r.actuators if a in geo})
                if any(a in geo for a in r.actuators) else None,
                "length_m": json.dumps({a: geo[a]["length"] for a in r.actuators if a in geo})
                if any(a in geo for a in r.actuators) else None,
            })
        for r in g.top:
            add("top", r)
        for r in g.pareto:
            add("pareto", r)
        for name, r in g.reference:
            add("case", r, name)
    table = pd.DataFrame(rows)
    for col in ("rank", "slowest_mode"):
        if col in table:
            table[col] = table[col].astype("Int64")          # integers, blank where undefined
    return table


def pareto_figure(g, top_labels: int = 5):
    """|ln λ| against κ (log axis) with the Pareto front and the top sets, each named in the legend.

    A fully actuated group (n_m = n_a) has no λ: its sets are shown as κ by rank instead.  Only finite,
    positive values are drawn (degenerate sets have none)."""
    fig, ax = subplots(figsize=(7, 5))
    full = g.n_modes == g.n_actuators
    drawn = False
    if g.sample is not None and len(g.sample.sets):
        kap = np.asarray(g.sample.kappa, float)
        ok = np.isfinite(kap) & (kap > 0) & ~np.asarray(g.sample.degenerate)
        if full:
            kap = np.sort(kap[ok])
            ax.scatter(np.arange(1, len(kap) + 1), kap, s=4, c="0.7",
                       label=f"sets by κ ({len(kap):,} of {g.n_evaluated:,} shown)")
        else:
            lam = np.asarray(g.sample.lam, float)
            ok &= np.isfinite(lam) & (lam > 0)
            ax.scatter(np.abs(np.log(lam[ok])), kap[ok], s=4, c="0.7",
                       label=f"sets ({int(ok.sum()):,} of {g.n_evaluated:,} shown)")
        drawn = bool(ok.any())
    if not full:
        front = sorted((r for r in g.pareto if r.lam and r.kappa), key=lambda r: abs(np.log(r.lam)))
        if front:
            ax.plot([abs(np.log(r.lam)) for r in front], [r.kappa for r in front], "o-", c="C3", ms=4,
                    label="Pareto front" + ("" if g.front_exact else " (of the sets evaluated)"))
            drawn = True
    for k, r in enumerate(g.top[:top_labels]):
        if r.kappa:
            x = k + 1 if full else (abs(np.log(r.lam)) if r.lam else 0.0)
            ax.plot(x, r.kappa, "s", ms=6, c=f"C{k % 10}", label=f"top {r.rank}: {' '.join(r.actuators)}")
            drawn = True
    if drawn:
        ax.set_yscale("log")
    else:
        ax.text(0.5, 0.5, "every set is degenerate", ha="center", transform=ax.transAxes)
    ax.set_xlabel("rank by κ (fully actuated: λ undefined)" if full else "|ln λ| [–]  (0: ideal rate parameter λ = 1)")
    ax.set_ylabel(f"effort parameter κ [kg^{g.n_actuators / 2:g}] (log scale; small is good)")
    ax.set_title(f"n_m = {g.n_modes}, n_a = {g.n_actuators}: " + ("κ by rank" if full else "|ln λ| vs κ"))
    ax.legend(fontsize=7, loc="best")
    ax.grid(alpha=0.3, which="both")
    fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
    return fig


def beam_figure(result, g):
    """λ and κ against x/L (Figure 3-3) for one-actuator ss_beam searches."""
    c = result.candidates[g.n_modes]
    x = c.positions / c.positions.max() * (len(c.positions) / (len(c.positions) + 1))
    from ..placement.scoring import Scorer
    s = Scorer(c.participation, 1)(np.arange(len(c))[:, None])
    fig, ax = subplots(figsize=(7, 4.5))
    ax.plot(x, s.lam, label="λ")
    ax.plot(x, s.kappa, label="κ (mass-normalised modes)")
    ax.axhline(1.0, c="k", lw=0.6, ls=":")
    for v in (1 / 3, 2 / 3):
        ax.axvline(v, c="0.6", lw=0.6, ls="--")
    ax.set_ylim(0, 5)
    ax.set_xlabel("position x / L [–]")
    ax.set_ylabel("λ [–], κ [√kg]")
    ax.set_title("Rate and effort parameters along the beam (cf. Figure 3-3)")
    ax.legend()
    ax.grid(alpha=0.3)
    fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
    return fig


STATUS = {"exhaustive": "exhaustive (every set scored)",
          "proven_optimal": "proven optimal (branch and bound closed)",
          "time_limit": "stopped at the time limit",
          "heuristic": "heuristic (local search, no claim)"}

CORRELATION_NAMES = {"score_vs_cost": "score vs cost J", "abs_log_lambda_vs_t_ef": "|ln λ| vs slowest settling time",
                     "log_kappa_vs_peak_force": "ln κ vs largest peak force"}

SUMMARY_HEADER = ["modes n_m", "actuators n_a", "best set", "where: member ends (x, y[, z]) [m]", "length [m]",
                  "λ [–]", "κ [kg^(n_a/2)]", "t_ef [s]", "peak force per actuator [N]", "cost J (3.7)", "search"]


def group_geometry(result, model=None, named=None) -> dict:
    """n_m -> {actuator name: {"locations", "length"}} for the candidates of each group (and the
    named actuators, so that configured cases are located too); {} without a model with a mesh."""
    if model is None or getattr(model, "mesh", None) is None:
        return {}
    base = actuator_geometry(list((named or {}).values()), model)
    return {n: base | actuator_geometry(c.actuators, model) for n, c in result.candidates.items()}


def search_dict(result, model=None, named=None) -> dict:
    """``search --json``: :meth:`SearchResult.to_dict` with, where the model has geometry,
    ``locations`` and ``length`` on every set listed (top, pareto, cases, best, infeasible)."""
    from ..jsonout import plain

    d = result.to_dict()
    geometry = group_geometry(result, model, named)
    if not geometry:
        return d
    groups = [plain(g.to_dict(geometry=geometry.get(g.n_modes))) for g in result.groups]
    d.update(groups=groups, top=[r for g in groups for r in g["top"]], pareto=[r for g in groups for r in g["pareto"]],
             cases=[c for g in groups for c in g["cases"]])
    return d


def _decision(g):
    """The set the group recommends: the best by the objective, with its control-stage figures from
    the top rows; when it is over the force limit, the best set within it (and the reason)."""
    best = g.best
    if best is None:
        return (g.top[0] if g.top else None), None
    over = next((r for r in g.infeasible if r.actuators == best.actuators), None)
    if over is not None:
        return (g.top[0] if g.top else None), best
    same = next((r for r in g.top if r.actuators == best.actuators), None)
    return (same or best), None


def summary_rows(result, geometry: dict | None = None, force_limit: float | None = None) -> list[dict]:
    """One plain dict per group: the decision.  Keys: ``n_modes``, ``n_actuators``, ``actuators``,
    ``locations`` ({actuator: [[x, y(, z)], [x, y(, z)]]} or None), ``length`` ({actuator: m} or None),
    ``lambda``, ``kappa``, ``score``, ``t_ef`` [s], ``peak_forces`` ({actuator: N} or None),
    ``force_limit`` [N] or None, ``cost``, ``status``, ``gap``, ``status_text`` (for people),
    ``fully_actuated``, ``over_limit`` (the best set by the objective when it exceeds the force limit).
    ``geometry``: as :func:`group_geometry` returns it.  The terminal output of ``search`` can print these."""
    out = []
    for g in result.groups:
        row, over = _decision(g)
        geo = (geometry or {}).get(g.n_modes, {})
        ctl = row.control if row is not None else None
        ok = ctl is not None and ctl.law is not None
        acts = list(row.actuators) if row is not None else []
        text = STATUS[g.status]
        if g.status == "time_limit":
            text += f", the best set is within {_fmt(g.gap, '.2%')} of the proven bound"
        out.append({
            "n_modes": g.n_modes, "n_actuators": g.n_actuators, "actuators": acts,
            "locations": {a: geo[a]["locations"] for a in acts if a in geo} or None,
            "length": {a: geo[a]["length"] for a in acts if a in geo} or None,
            "lambda": row.lam if row else None, "kappa": row.kappa if row else None,
            "score": row.score if row else None,
            "t_ef": ctl.t_ef if ok else None,
            "peak_forces": dict(zip(acts, map(float, ctl.peak_forces))) if ok else None,
            "force_limit": force_limit, "cost": ctl.cost if ok else None,
            "status": g.status, "gap": g.gap, "status_text": text,
            "fully_actuated": g.n_modes == g.n_actuators,
            "over_limit": list(over.actuators) if over is not None else None})
    return out


def _forces(peaks: dict | None, limit: float | None) -> str:
    if not peaks:
        return "–"
    if limit is None:
        return "; ".join(f"{a} {v:.4g}" for a, v in peaks.items())
    return "; ".join(f"{a} {v:.4g} ({100 * v / limit:.0f} % of {limit:g})" for a, v in peaks.items())


def _where(acts, geo) -> str:
    return "; ".join(f"{a}: {format_location(geo.get(a))}" for a in acts) if geo else "–"


def _lengths(acts, geo) -> str:
    return "; ".join(f"{a} {geo[a]['length']:.4g}" for a in acts if a in geo) if geo else "–"


def _summary_table(rows: list[dict]) -> list[list]:
    out = []
    for s in rows:
        geo = {a: {"locations": s["locations"][a], "length": s["length"][a]} for a in (s["locations"] or {})}
        status = s["status_text"]
        if s["over_limit"]:
            status += f"; the best by the objective ({' '.join(s['over_limit'])}) exceeds the force limit"
        out.append([int(s["n_modes"]), int(s["n_actuators"]), " ".join(s["actuators"]) or "–",
                    _where(s["actuators"], geo), _lengths(s["actuators"], geo),
                    "– (fully actuated)" if s["fully_actuated"] else s["lambda"], s["kappa"], s["t_ef"],
                    _forces(s["peak_forces"], s["force_limit"]), s["cost"], status])
    return out


def _row_cells(r, geo, limit):
    ctl = r.control
    ok = ctl is not None and ctl.law is not None
    return [" ".join(r.actuators), _where(r.actuators, geo), _lengths(r.actuators, geo), r.lam, r.kappa, r.score,
            ctl.t_ef if ok else None, max(ctl.poles, key=lambda p: p.settling_time).mode if ok else None,
            _forces(dict(zip(r.actuators, map(float, ctl.peak_forces))) if ok else None, limit),
            ctl.cost if ok else None]


SET_HEADER = ["actuators", "where: member ends [m]", "length [m]", "λ [–]", "κ [kg^(n_a/2)]", "score [–]", "t_ef [s]",
              "slowest mode", "peak force per actuator [N]", "cost J (3.7)"]


def write_search_report(result, out: Path, study=None, force_limit: float | None = None) -> list[Path]:
    """ranking.csv, report.md, report.html and the figures (pareto.png, structure.png, ...) in ``out``.

    ``study`` (the searched :class:`~cmsoc.config.Study`) gives the geometry (where the actuators go,
    the structure pictures) and the force limit; without it the report has neither."""
    from .document import Document

    out = Path(out)
    model = study.model if study is not None else None
    named = study.actuators if study is not None else None
    if force_limit is None and study is not None and study.search is not None:
        force_limit = study.search.force_limit
    geometry = group_geometry(result, model, named)
    table = ranking_table(result, geometry)
    single = len(result.groups) == 1
    doc = Document(f"Placement search: {result.title or 'untitled'}")
    doc.heading("Decision summary")
    rows = summary_rows(result, geometry, force_limit)
    doc.table(SUMMARY_HEADER, _summary_table(rows), id="summary")
    doc.text("One row per group of n_m controlled modes and n_a actuators: the best set by the ranking score "
             "s = |ln λ| + ln κ (small is good; λ = 1 is the ideal rate parameter, small κ means little effort), "
             "where its actuators go (the coordinates of their two ends), the settling time t_ef of its slowest "
             "controlled mode, the largest force each actuator gives in the control stage"
             + (" (against the force limit), " if force_limit is not None else ", ")
             + "the cost J and what the search proved about it.")
    if any(s["fully_actuated"] for s in rows):
        doc.text(FULLY_ACTUATED)
    doc.text(f"{result.n_candidates} candidates ({_candidates_kind(result.candidates_kind)}), "
             f"{result.n_evaluated:,} sets evaluated.")
    if result.skipped:
        doc.text(f"Groups not formed (more actuators than modes): {'; '.join(result.skipped)}.")
    for g in result.groups:
        geo = geometry.get(g.n_modes, {})
        lines = _group_summary(g)
        doc.heading(lines[0][3:])
        for line in lines[2:]:
            doc.text(line[2:])
        if g.n_modes == g.n_actuators:
            doc.text(FULLY_ACTUATED)
        if g.top:
            doc.text("Best sets by score, each through the control stage:")
            doc.table(["rank"] + SET_HEADER, [[int(r.rank) if r.rank is not None else None] + _row_cells(r, geo, force_limit)
                                              for r in g.top])
        if g.reference:
            best = g.top[0] if g.top else g.best
            doc.text("Configured cases beside the best set (structural stage; rank among the best sets by score):")
            ref = [["best set", " ".join(best.actuators), _where(best.actuators, geo), best.lam, best.kappa, best.score,
                    1, 0.0]] if best is not None else []
            for name, r in g.reference:
                ref.append([name, " ".join(r.actuators), _where(r.actuators, geo), r.lam, r.kappa, r.score,
                            int(r.rank) if r.rank is not None else f"> {len(g.top)}",
                            r.score - best.score if best is not None and r.score is not None and best.score is not None
                            else None])
            doc.table(["set", "actuators", "where: member ends [m]", "λ [–]", "κ [kg^(n_a/2)]", "score [–]", "rank",
                       "score above the best [–]"], ref)
        if g.pareto and g.n_modes != g.n_actuators:
            doc.text("Pareto front of |ln λ| and κ (no set is better in both)"
                     + ("" if g.front_exact else ", among the sets evaluated") + ":")
            doc.table(["actuators", "where: member ends [m]", "λ [–]", "κ [kg^(n_a/2)]", "score [–]"],
                      [[" ".join(r.actuators), _where(r.actuators, geo), r.lam, r.kappa, r.score]
                       for r in sorted(g.pareto, key=lambda r: abs(np.log(r.lam)) if r.lam else 0.0)])
        if g.infeasible:
            doc.text(f"Sets over the force limit ({force_limit:g} N), not ranked:" if force_limit is not None
                     else "Sets over the force limit, not ranked:")
            doc.table(SET_HEADER, [_row_cells(r, geo, force_limit) for r in g.infeasible])
        if model is not None and getattr(model, "mesh", None) is not None:
            best_row = _decision(g)[0]
            chosen = list(best_row.actuators) if best_row is not None else []
            doc.figure("structure" if single else f"structure_{g.key}",
                       structure_figure(model, result.candidates[g.n_modes], chosen, geometry=geo,
                                        title=f"n_m = {g.n_modes}, n_a = {g.n_actuators}: best set "
                                              f"{' '.join(chosen) or '–'}"),
                       f"Where the best set of n_m = {g.n_modes}, n_a = {g.n_actuators} goes: "
                       f"{' '.join(chosen) or '–'} (every candidate drawn faint)")
        doc.figure("pareto" if single else f"pareto_{g.key}", pareto_figure(g),
                   f"λ vs κ, n_m = {g.n_modes}, n_a = {g.n_actuators}")
        if result.candidates_kind == "positions" and g.n_actuators == 1:
            doc.figure("beam_lambda_kappa" if single else f"beam_{g.key}", beam_figure(result, g),
                       "λ and κ against x/L (cf. Figure 3-3)")
    written = [atomic_write_text(out / "ranking.csv", table.to_csv(index=False))]
    return written + doc.write(out)


FULLY_ACTUATED = ("Fully actuated groups (as many actuators as modes): the control weights act on the modal "
                  "controls (R weights U = B̂ F_a), so every set that can control all the modes gets the same "
                  "closed-loop poles, the same t_ef and the same cost J by design; λ is undefined. Their ranking "
                  "reflects κ only, that is the forces the actuators need for the same motion.")


def _candidates_kind(kind) -> str:
    return {"members": "every member as an axial actuator", "node_pairs": "pairs of nodes",
            "keypoint_pairs": "pairs of keypoints", "positions": "positions along the beam"}.get(kind, str(kind))


def _missing(v) -> bool:
    try:
        return bool(pd.isna(v))
    except (TypeError, ValueError):
        return False


def _fmt(v, spec=".4g"):
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


BOUND_STATUS = {"optimal": "solved", "optimal_inaccurate": "solved inaccurately"}


def _group_summary(g) -> list[str]:
    claim = {"exhaustive": "every set scored: the best set is the best there is",
             "proven_optimal": "branch and bound closed: the best set is proven the best there is",
             "time_limit": f"branch and bound stopped at the time limit: the best set is within {_fmt(g.gap, '.2%')} "
                           "of the proven bound",
             "heuristic": "local search: no claim on how far the best set found is from the best there is"}[g.status]
    objective = "κ" if g.objective == "kappa" else "score |ln λ| + ln κ"
    method = {"exhaustive": "enumeration", "branch_and_bound": "branch and bound", "local": "local search"}.get(
        g.method, g.method)
    plural = lambda n, w: f"{n} {w}" + ("" if n == 1 else "s")
    lines = [f"## {plural(g.n_modes, 'mode')}, {plural(g.n_actuators, 'actuator')} (n_m = {g.n_modes}, "
             f"n_a = {g.n_actuators})", "",
             f"- Search: **{STATUS[g.status]}** — {claim} (objective: {objective}; {g.seconds:.1f} s).",
             f"- Best set: {' '.join(g.best.actuators) if g.best else '–'} (λ {_fmt(g.best.lam if g.best else None)}, "
             f"κ {_fmt(g.best.kappa if g.best else None)}, score {_fmt(g.best.score if g.best else None)}); "
             f"proven lower bound of the objective {_fmt(g.objective_bound)}.",
             f"- Sets: {g.n_sets:,} possible, {g.n_evaluated:,} scored, {g.n_pruned:,} excluded by bounds ({method}); "
             f"{g.n_degenerate:,} degenerate (dependent actuators, a mode not seen, λ or κ undefined).",
             f"- Lower bound of κ from the convex relaxation: {_fmt(g.bound.kappa_bound)} "
             f"({BOUND_STATUS.get(g.bound.status, g.bound.status)}); "
             f"smallest κ found {_fmt(g.best_kappa.kappa if g.best_kappa else None)} "
             f"({' '.join(g.best_kappa.actuators) if g.best_kappa else '–'}).",
             "- Pareto front: " + ("exact (every set scored)." if g.front_exact else
                                   "approximate (the front of the sets evaluated).")]
    lines += [f"- {n[0].upper() + n[1:]}." for n in g.notes]
    if g.infeasible:
        lines.append("- Over the force limit: " + "; ".join(
            f"{' '.join(r.actuators)} (largest peak force {max(r.control.peak_forces):.4g} N)" for r in g.infeasible)
            + ".")
    if g.rank_correlation:
        lines.append("- Spearman rank correlation over the best sets: " +
                     ", ".join(f"{CORRELATION_NAMES.get(k, k)} {_fmt(v, '.2f')}" for k, v in g.rank_correlation.items())
                     + ".")
    if g.degenerate_examples:
        lines.append("- Degenerate examples: " + "; ".join(" ".join(s) for s in g.degenerate_examples[:5]) + ".")
    return lines
