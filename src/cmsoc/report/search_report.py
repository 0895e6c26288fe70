"""Placement-search reports: ranking.csv, report.md, a self-contained report.html,
pareto.png (log–log λ vs κ, the front highlighted, the top sets labelled), the structure
with the recommended set of each group drawn on it and, for an ss_beam, λ and κ against x/L
(Figure 3-3).  All files are written atomically.

The report opens with the decision summary (per group the recommended set — or, when no
checked set is within the limits, the closest — where it goes, the load its forces belong
to, how strong, how far it strokes, how fast it is, its utilisation, and the two statements:
what was proven about the objective, and that the recommendation is the best of the N
checked sets under the criterion), then a section per group with its own tables.  It
renders a :class:`~cmsoc.report.search_view.SearchView`: it neither scores sets nor
decides which one to recommend.
"""

from __future__ import annotations

import html
from pathlib import Path

import numpy as np  # noqa: E402

from ..placement.objective import objective as as_objective  # noqa: E402
from .files import atomic_write_text  # noqa: E402
from .plots import pareto_figure, subplots  # noqa: E402,F401
from .search_view import SearchView, forces, group_geometry, infeasible_reasons, strokes, alternatives  # noqa: E402,F401
from .interactive import kn, mm, ms  # noqa: E402
from .structure import format_location, structure_figure  # noqa: E402


def beam_figure(result, g):
    """λ and κ against x/L (Figure 3-3) for one-actuator ss_beam searches."""
    c = result.candidates[g.n_modes]
    x = c.positions / c.positions.max() * (len(c.positions) / (len(c.positions) + 1))
    s = g.profile                      # every candidate's single-actuator λ and κ, from the search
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

SUMMARY_HEADER = ["modes n_m", "actuators n_a", "recommended set", "where: member ends (x, y[, z]) [m]", "length [m]",
                  "λ [–]", "κ [kg^(n_a/2)]", "t_ef [s]", "peak force per actuator [kN]", "stroke per actuator [mm]",
                  "cost J (3.7) [J·s]", "largest utilisation [–]", "governs", "load"]


def search_dict(result, model=None, named=None) -> dict:
    """``search --json``: the result's plain data with, where the model has geometry, ``locations`` and
    ``length`` on every set listed (:attr:`SearchView.json`)."""
    return SearchView.build(result, model, named).json


def summary_rows(result, geometry: dict | None = None) -> list[dict]:
    """One plain dict per group: the decision (:attr:`SearchView.summary`)."""
    return SearchView(result, geometry or {}).summary


def _where(acts, geo) -> str:
    return "; ".join(f"{a}: {format_location(geo.get(a))}" for a in acts) if geo else "–"


def _lengths(acts, geo) -> str:
    return "; ".join(f"{a} {geo[a]['length']:.4g}" for a in acts if a in geo) if geo else "–"


def _summary_table(rows: list[dict], geometry: dict, governing: dict) -> list[list]:
    out = []
    for s in rows:
        geo = geometry.get(s["n_modes"], {})
        who = " ".join(s["actuators"]) or "–"
        if s["role"] == "closest":
            who = f"none feasible; closest: {who}"
        out.append([int(s["n_modes"]), int(s["n_actuators"]), who, _where(s["actuators"], geo),
                    _lengths(s["actuators"], geo), "– (fully actuated)" if s["fully_actuated"] else s["lambda"],
                    s["kappa"], s["t_ef"], forces_kn(s["peak_forces"], s["capacity"], s["force_limits"]),
                    strokes_mm(s["stroke"]), s["cost"], _largest(s), governing.get(s["n_modes"], {}).get(
                        s["n_actuators"], "–"), s["load"] or "–"])
    return out


def _largest(r: dict):
    return max((v for k, v in (r.get("utilisation") or {}).items() if k != "capacity"), default=None)


def _ms(v):
    return None if v is None else float(v) * 1e3


ALTERNATIVE_WORDS = {"peak_force": ("least peak force", kn), "settling_time": ("fastest", ms), "cost": ("least cost",
                     lambda v: f"{v:.3g} J·s"), "stroke": ("least stroke", mm)}


def readable_alternatives(s: dict) -> str:
    """'least peak force B (0.964 kN); fastest s0-s1 (766 ms)': the best set by each other criterion."""
    return "; ".join(f"{ALTERNATIVE_WORDS[a['criterion']][0]} {' '.join(a['actuators'])} "
                     f"({ALTERNATIVE_WORDS[a['criterion']][1](a['value'])})" for a in s["alternatives"]
                     if a["criterion"] in ALTERNATIVE_WORDS and a.get("value") is not None)


def forces_kn(peaks: dict | None, capacity: dict | None = None, limits: dict | None = None) -> str:
    """'C 1.47 kN (116 % of its capacity 1.27 kN)': :func:`.search_view.forces` in kN, for people."""
    return forces(peaks, capacity, limits, unit="kN", scale=1e-3, digits=".3g", empty="–")


def strokes_mm(values: dict | None) -> str:
    if not values:
        return "–"
    return ", ".join(f"{a} {v * 1e3:.3g} mm" for a, v in values.items())


SET_HEADER = ["actuators", "where: member ends [m]", "length [m]", "λ [–]", "κ [kg^(n_a/2)]", "score [–]",
              "t_ef [s]", "slowest mode", "peak force per actuator [kN]", "stroke per actuator [mm]",
              "cost J (3.7) [J·s]", "largest utilisation [–]", "spillover"]


def _row_cells(r: dict, geo) -> list:
    acts = r["actuators"]
    util = max((v for k, v in (r.get("utilisation") or {}).items() if k != "capacity"), default=None)
    sp = r.get("spillover")
    spill = "–" if not sp else ("cannot be closed" if sp["stable"] is None else
                                f"{'stable' if sp['stable'] else 'UNSTABLE'} (max Re λ {sp['max_real']:.3g} s⁻¹)")
    return [" ".join(acts), _where(acts, geo), _lengths(acts, geo), r["lambda"], r["kappa"], r["score"],
            r.get("t_ef"), r.get("slowest_mode"),
            forces_kn(r.get("peak_forces"), r.get("capacity"), r.get("force_limits")), strokes_mm(r.get("stroke")),
            r.get("cost"), util, spill]


INFEASIBLE_PER_REASON = 3        # the first few sets shown of each reason; every one is in ranking.csv


def write_search_report(result, out: Path, study=None, view: SearchView | None = None) -> list[Path]:
    """ranking.csv, report.md, report.html and the figures (pareto.png, structure.png, ...) in ``out``.

    ``study`` (the searched :class:`~cmsoc.config.Study`) gives the geometry (where the actuators go,
    the structure pictures); ``view`` is the :class:`SearchView` when the caller has built it already.
    report.html opens with the decision as a picture per group (:func:`.decision.decision_card`) and
    carries interactive figures (plotly, inlined once); report.md the same numbers with PNG figures."""
    from .decision import decision_card, governing_words
    from .document import Document
    from .interactive import figure_html, front_figure, structure_plot

    out = Path(out)
    model = study.model if study is not None else None
    drawable = model is not None and getattr(model, "mesh", None) is not None
    if view is None:
        view = SearchView.build(result, model, study.actuators if study is not None else None)
    geometry = view.geometry
    single = len(result.groups) == 1
    doc = Document(f"Placement search: {result.title or 'untitled'}")
    doc.heading("Decision summary")
    rows = view.summary
    governing = {}
    for g, s, d in zip(result.groups, rows, view.json["groups"]):
        governing.setdefault(g.n_modes, {})[g.n_actuators] = governing_words(s, model, result.candidates[g.n_modes])
    cards = []
    for g, s, d in zip(result.groups, rows, view.json["groups"]):
        pic = ""
        chosen = d["recommended"] or d["closest"] or None
        if drawable:
            pic = figure_html("structure", structure_plot(model, result.candidates[g.n_modes], chosen,
                                                          geometry.get(g.n_modes, {}), height=360, legend=False,
                                                          title=f"where {' '.join(s['actuators']) or '–'} goes"),
                              height=360, key=g.key)
        cards.append(decision_card(g, s, pic, governing[g.n_modes][g.n_actuators], result.n_candidates,
                                   readable_alternatives(s)))
    doc.raw("".join(cards))
    doc.table(SUMMARY_HEADER, _summary_table(rows, geometry, governing), id="summary")
    doc.raw("", "One row per group of n_m controlled modes and n_a actuators: the recommended set — the best of "
                "the sets checked in the control stage by the decision criterion, within the limits (when none is "
                "within them, the closest: the least largest utilisation) — where its actuators go (the "
                "coordinates of their two ends), the settling time t_ef of its slowest controlled mode, the "
                "largest force and stroke of each actuator under the stated load (against the member's capacity "
                "where it is known), the cost J, its largest utilisation and the limit that governs.")
    for s in rows:
        doc.raw("", f"n_m = {s['n_modes']}, n_a = {s['n_actuators']}: proven — {s['status_text']}; "
                    f"recommended — {s['decision_text'] or 'no control stage'}.")
    for s in rows:
        if readable_alternatives(s):
            doc.raw("", f"n_m = {s['n_modes']}, n_a = {s['n_actuators']}: best by other criteria — "
                        f"{readable_alternatives(s)}.")
    if any(s["fully_actuated"] for s in rows):
        doc.text(FULLY_ACTUATED)
    doc.text(f"{result.n_candidates} candidates ({_candidates_kind(result.candidates_kind)}), "
             f"{result.n_evaluated:,} sets evaluated. Forces in kN and strokes in mm here; "
             "ranking.csv and the JSON are in SI units (N, m, s).")
    if result.skipped:
        doc.text(f"Groups not formed (more actuators than modes): {'; '.join(result.skipped)}.")
    for g, d in zip(result.groups, view.json["groups"]):
        geo = geometry.get(g.n_modes, {})
        plural = lambda n, w: f"{n} {w}" + ("" if n == 1 else "s")
        doc.heading(f"{plural(g.n_modes, 'mode')}, {plural(g.n_actuators, 'actuator')} (n_m = {g.n_modes}, "
                    f"n_a = {g.n_actuators})")
        for line in _group_lines(g, d):
            doc.text(line)
        if g.fully_actuated:
            doc.text(FULLY_ACTUATED)
        doc.figure("pareto" if single else f"pareto_{g.key}", pareto_figure(g),
                   f"λ vs κ, n_m = {g.n_modes}, n_a = {g.n_actuators}: every checked set coloured by its largest "
                   "utilisation (hover for its forces and limits), the recommended set starred",
                   html_text=figure_html("front", front_figure(g, d, result.candidates[g.n_modes].names),
                                         height=460, key=g.key))
        if d["top"]:
            doc.text("Checked sets within the limits, ranked by score, each through the control stage under the "
                     f"load ({d['load']}):")
            doc.table(["rank"] + SET_HEADER, [[r.get("rank")] + _row_cells(r, geo) for r in d["top"]])
        if d["infeasible"]:
            reasons = infeasible_reasons(d["infeasible"])
            doc.text(f"{len(d['infeasible'])} checked sets outside the limits (not ranked), by reason — the first "
                     f"{INFEASIBLE_PER_REASON} of each with their numbers, every one in ranking.csv:")
            for reason, sets in reasons:
                rest = len(sets) - INFEASIBLE_PER_REASON
                doc.text(f"**{len(sets)} set{'s' if len(sets) != 1 else ''}: {reason}**"
                         + (f" ({rest} more in ranking.csv)" if rest > 0 else ""))
                doc.table(SET_HEADER, [_row_cells(r, geo) for r in sets[:INFEASIBLE_PER_REASON]])
        if g.reference:
            best = g.top[0] if g.top else g.best
            doc.text("Configured cases beside the best ranked set (structural stage; rank among the ranked sets):")
            ref = [["best ranked set", " ".join(best.actuators), _where(best.actuators, geo), best.lam, best.kappa,
                    best.score, 1, 0.0]] if best is not None else []
            for name, r in g.reference:
                ref.append([name, " ".join(r.actuators), _where(r.actuators, geo), r.lam, r.kappa, r.score,
                            int(r.rank) if r.rank is not None else f"> {len(g.top)}",
                            r.score - best.score if best is not None and r.score is not None and best.score is not None
                            else None])
            doc.table(["set", "actuators", "where: member ends [m]", "λ [–]", "κ [kg^(n_a/2)]", "score [–]", "rank",
                       "score above the best [–]"], ref)
        if g.pareto and not g.fully_actuated:
            doc.text("Pareto front of |ln λ| and κ (no set is better in both)"
                     + ("" if g.front_exact else ", among the sets evaluated") + ":")
            doc.table(["actuators", "where: member ends [m]", "λ [–]", "κ [kg^(n_a/2)]", "score [–]"],
                      [[" ".join(r.actuators), _where(r.actuators, geo), r.lam, r.kappa, r.score]
                       for r in sorted(g.pareto, key=lambda r: abs(np.log(r.lam)) if r.lam else 0.0)])
        resp = _response_block(g, study)
        if resp:
            doc.raw(resp)
        if drawable and g.near is not None and g.near.count:
            counts = {}
            for r in g.near.sets:
                for a in r.actuators:
                    counts[a] = counts.get(a, 0) + 1
            doc.raw(figure_html("recurrence", structure_plot(
                model, result.candidates[g.n_modes], None, geo, recurrence=counts, height=420,
                title=f"near-optimal catalogue: how often each candidate recurs in the {g.near.count:,} sets"),
                height=420, key=g.key))
        if drawable:
            chosen = list(g.chosen.actuators) if g.chosen is not None else []
            role = "recommended" if g.decision is None or g.decision.recommended is not None else "closest"
            doc.figure("structure" if single else f"structure_{g.key}",
                       structure_figure(model, result.candidates[g.n_modes], chosen, geometry=geo,
                                        title=f"n_m = {g.n_modes}, n_a = {g.n_actuators}: {role} set "
                                              f"{' '.join(chosen) or '–'}"),
                       f"Where the {role} set of n_m = {g.n_modes}, n_a = {g.n_actuators} goes: "
                       f"{' '.join(chosen) or '–'} (every candidate drawn faint)", html_text="")
        if g.profile is not None:
            doc.figure("beam_lambda_kappa" if single else f"beam_{g.key}", beam_figure(result, g),
                       "λ and κ against x/L (cf. Figure 3-3)")
    written = [atomic_write_text(out / "ranking.csv", view.ranking_csv())]
    return written + doc.write(out)


def _response_block(g, study) -> str:
    """The control-stage responses of the group's chosen set as an interactive figure (kind "response"),
    under the stated load: ``case`` — the set's control case, started from the reference case's state;
    ``envelope`` — the forces are the envelope's, so the trajectory drawn is of the reference case's state
    (said in the title), or a note where there is no reference case.  "" without a control solution."""
    from .interactive import figure_html, response_figure

    row = g.chosen
    cc = getattr(row, "control", None) if row is not None else None
    if cc is None or cc.law is None:
        return ""
    role = "recommended" if g.decision is None or g.decision.recommended is not None else "closest"
    acts = " ".join(row.actuators)
    settings = getattr(study, "search", None) if study is not None else None
    envelope = (settings.load == "envelope") if settings is not None else bool(
        g.decision is not None and str(g.decision.load).startswith("envelope"))
    flow, title = None, f"control-stage responses of the {role} set {acts} (n_m = {g.n_modes}): case "
    if not envelope:
        title += f"{getattr(settings, 'case', None) or cc.name}, its initial state"
    else:
        flow = _reference_flow(study, settings, cc, g.n_modes)
        if flow is None:
            return (f"<p class=\"note\">No response figure of the {role} set {html.escape(acts)}: the load is the "
                    "energy envelope (every force at its own worst initial state) and no reference case gives an "
                    "initial state to draw a trajectory of.</p>")
        title += (f"{settings.case}'s initial state (the forces checked are the envelope's, each at its own worst "
                  "state)")
    fig = response_figure(cc, flow, title)
    return "" if fig is None else figure_html("response", fig, height=480, key=g.key)


def _reference_flow(study, settings, cc, n_m: int):
    """The closed loop of ``cc`` started from the reference case's initial state cut to n_m (one
    decomposition), or None when there is no reference case with a state for every controlled mode."""
    import dataclasses

    from .. import control as ctl
    from ..cases import initial_state
    from ..errors import InputError

    if study is None or settings is None or settings.case is None:
        return None
    try:
        base = study.case(settings.case)
    except InputError:                     # a case that is not there: no figure, a note
        return None
    if not any(getattr(base, k) is not None for k in ("initial_modal", "initial_displacement", "initial_velocity",
                                                       "initial_modal_velocity")):
        return None
    cut = {k: tuple(getattr(base, k)[:n_m]) for k in ("initial_modal", "initial_modal_velocity")
           if getattr(base, k) is not None}
    if any(len(v) < n_m for v in cut.values()):
        return None
    x0, _ = initial_state(study, dataclasses.replace(base, modes=n_m, **cut))
    return ctl.Flow(cc.law.closed_loop, np.asarray(x0, float))


FULLY_ACTUATED = ("Fully actuated groups (as many actuators as modes): the control weights act on the modal "
                  "controls (R weights U = B̂ F_a), so every set that can control all the modes gets the same "
                  "closed-loop poles, the same t_ef and the same cost J by design; λ is undefined. Their ranking "
                  "reflects κ only, that is the forces the actuators need for the same motion.")


def _candidates_kind(kind) -> str:
    return {"members": "every member as an axial actuator", "node_pairs": "pairs of nodes",
            "keypoint_pairs": "pairs of keypoints", "positions": "positions along the beam"}.get(kind, str(kind))


def _fmt(v, spec=".4g"):
    return "–" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


BOUND_STATUS = {"optimal": "solved", "optimal_inaccurate": "solved inaccurately"}


def _group_lines(g, d: dict) -> list[str]:
    """The group's statements and figures, one paragraph each (rendered from the result)."""
    objective = as_objective(g.objective).title
    method = {"exhaustive": "enumeration", "branch_and_bound": "branch and bound", "local": "local search"}.get(
        g.method, g.method)
    best = g.best
    # no timings here: report.md / report.html of identical runs are byte-identical (the terminal and the JSON
    # carry the seconds), so a killed-and-rerun report can be told from a mixed one
    lines = [f"Search: **{STATUS[g.status]}** — {g.objective_statement()} (objective: {objective})."]
    if g.decision is not None:
        dec = g.decision
        lines.append(f"Decision: **{dec.statement()}**. Criterion: {d['criterion']}; {dec.reason}.")
        lines.append(f"Load: {dec.load}. Limits: {dec.limits.words()}.")
    lines += [f"Best set by the objective: {' '.join(best.actuators) if best else '–'} (λ {_fmt(best.lam if best else None)}, "
              f"κ {_fmt(best.kappa if best else None)}, score {_fmt(best.score if best else None)}); "
              f"proven lower bound of the objective {_fmt(g.objective_bound)}.",
              f"Sets: {g.n_sets:,} possible, {g.n_evaluated:,} scored, {g.n_pruned:,} excluded by bounds ({method}); "
              f"{g.n_degenerate:,} degenerate (dependent actuators, a mode not seen, λ or κ undefined).",
              f"Lower bound of κ from the convex relaxation: {_fmt(g.bound.kappa_bound)} "
              f"({BOUND_STATUS.get(g.bound.status, g.bound.status)}); "
              f"smallest κ found {_fmt(g.best_kappa.kappa if g.best_kappa else None)} "
              f"({' '.join(g.best_kappa.actuators) if g.best_kappa else '–'}).",
              "Pareto front: " + ("exact (every set scored)." if g.front_exact else
                                  "approximate (the front of the sets evaluated).")]
    lines.append(f"Ran {g.engine}" + (f"; {g.gap_words()}." if g.status == "time_limit" else "."))
    if g.near is not None:
        lines.append(f"Near-optimal catalogue: {g.near.statement(g.objective)} (all listed in the JSON of search --json).")
    if g.robust is not None:
        lines.append(f"Robust placement: {g.robust.statement()}.")
    lines += [f"{n[0].upper() + n[1:]}." for n in g.notes]
    if g.rank_correlation:
        lines.append("Spearman rank correlation over the ranked sets: " +
                     ", ".join(f"{CORRELATION_NAMES.get(k, k)} {_fmt(v, '.2f')}" for k, v in g.rank_correlation.items())
                     + ".")
    if g.degenerate_examples:
        lines.append("Degenerate examples: " + "; ".join(" ".join(s) for s in g.degenerate_examples[:5]) + ".")
    return lines
