"""The decision of a group as a picture (report.html): the structure with the recommended set, one
utilisation bar per actuator and limit against 1, what governs, and the two statements — what was
proven about the objective, and that the recommendation is the best of the N checked sets — as two
short lines.  Numbers for people: kN, mm, ms.  It renders a summary row of
:class:`~cmsoc.report.search_view.SearchView`; it decides nothing.
"""

from __future__ import annotations

import html

from ..placement.result import governs
from ..units import COST_UNIT, kappa_unit
from .interactive import UTIL_MAX, kn, mm, ms, pct, util_colour

LIMIT_WORDS = {"force": "force limit", "stroke": "stroke limit", "settling_time": "settling-time limit",
               "spillover": "spillover (the sensor loop's stability)", "no solution": "no control-stage solution"}


def _capacity_kind(model, candidates, name: str) -> str | None:
    """"buckling" or "yield": which sets the capacity of the member an actuator replaces (None: unknown)."""
    if model is None or candidates is None:
        return None
    try:
        from ..capacity import member_capacity

        cap = member_capacity(model, candidates.actuators[list(candidates.names).index(name)])
    except (ValueError, AttributeError, IndexError, TypeError):
        return None
    return None if cap is None else cap.governs


def governing_words(s: dict, model=None, candidates=None) -> str:
    """What governs the group's chosen set, in words: the limit with the largest utilisation, for a
    force limit at the member's capacity which actuator and whether buckling or yield sets it."""
    key = governs(s)
    if key is None:
        return "no limit set"
    if key == "force":
        peaks, lim = s.get("peak_forces") or {}, s.get("force_limits") or {}
        ratios = {a: f / lim[a] for a, f in peaks.items() if lim.get(a)}
        if not ratios:
            return "force limit"
        a = max(ratios, key=ratios.get)
        cap = (s.get("capacity") or {}).get(a)
        if (s.get("limits") or {}).get("force_limit") == "capacity" or (cap and abs(cap - lim[a]) <= 1e-9 * cap):
            how = _capacity_kind(model, candidates, a)
            return f"member capacity of {a}" + (f" ({how}, {kn(lim[a])})" if how else f" ({kn(lim[a])})")
        return f"force limit {kn(lim[a])} ({a})"
    if key == "stroke":
        st = s.get("stroke") or {}
        a = max(st, key=st.get) if st else ""
        return f"stroke limit {mm((s.get('limits') or {}).get('stroke_limit'))}" + (f" ({a})" if a else "")
    return LIMIT_WORDS.get(key, key)


def _bar(label: str, value: float | None, text: str) -> str:
    width = 0.0 if value is None else min(max(value, 0.0), UTIL_MAX) / UTIL_MAX * 100
    cls = "over" if value is not None and value > 1.0 else ""
    return (f'<div class="bar"><span class="name">{html.escape(label)}</span><span class="track">'
            f'<span class="fill" style="width:{width:.1f}%;background:{util_colour(value)}"></span>'
            f'<span class="one" title="1: the limit"></span></span>'
            f'<span class="{cls}">{html.escape(pct(value))}</span> <span class="muted">{html.escape(text)}</span></div>')


def utilisation_bars(s: dict) -> list[str]:
    """One bar per actuator and limit (force against its limit, force against the member's capacity
    where that is not the limit, stroke against its limit), and the settling time's against its limit."""
    out = []
    peaks, strokes = s.get("peak_forces") or {}, s.get("stroke") or {}
    lim, cap = s.get("force_limits") or {}, s.get("capacity") or {}
    limits = s.get("limits") or {}
    capacity_limit = limits.get("force_limit") == "capacity"
    for a in s.get("actuators") or []:
        f = peaks.get(a)
        if f is not None and lim.get(a):
            what = "capacity" if capacity_limit else "limit"
            out.append(_bar(f"{a}: force", f / lim[a], f"{kn(f)} of its {what} {kn(lim[a])}"))
        if f is not None and not lim.get(a) and not cap.get(a):
            out.append(f'<div class="bar"><span class="name">{html.escape(a)}: force</span>'
                       f'<span class="muted">{kn(f)} (no force limit)</span></div>')
        if f is not None and cap.get(a) and not capacity_limit:
            out.append(_bar(f"{a}: member", f / cap[a], f"{kn(f)} of the member's capacity {kn(cap[a])} "
                                                        "(reported; the limit is the force limit)"))
        st = strokes.get(a)
        if st is not None and limits.get("stroke_limit"):
            out.append(_bar(f"{a}: stroke", st / limits["stroke_limit"], f"{mm(st)} of {mm(limits['stroke_limit'])}"))
        elif st is not None:
            out.append(f'<div class="bar"><span class="name">{html.escape(a)}: stroke</span>'
                       f'<span class="muted">{mm(st)} (no stroke limit)</span></div>')
    t = s.get("t_ef")
    if t is not None and limits.get("settling_time_max"):
        out.append(_bar("settling time t_ef", t / limits["settling_time_max"],
                        f"{ms(t)} of {ms(limits['settling_time_max'])}"))
    return out


def decision_card(g, s: dict, picture: str, governing: str, n_candidates: int, others: str = "") -> str:
    """The group's decision as one block of the page (``picture``: its structure figure's HTML)."""
    who = " ".join(s["actuators"]) or "–"
    head = (f"n_m = {s['n_modes']}, n_a = {s['n_actuators']}: "
            + {"recommended": f'recommended <span class="ok">{html.escape(who)}</span>',
               "closest": f'<span class="over">none within the limits</span>; closest {html.escape(who)}',
               "best": f"best by the objective {html.escape(who)} (no control stage)"}[s["role"]])
    numbers = [f"t_ef {ms(s['t_ef'])}"] if s.get("t_ef") is not None else []
    if s.get("lambda") is not None:
        numbers.append(f"λ {s['lambda']:.3g}")
    if s.get("kappa") is not None:
        numbers.append(f"κ {s['kappa']:.4g} {kappa_unit(s['n_actuators'])}")
    if s.get("cost") is not None:
        numbers.append(f"cost {s['cost']:.3g} {COST_UNIT}")
    bars = utilisation_bars(s)
    over = "; ".join(s.get("violations") or [])
    parts = [f'<section class="decision" id="decision-{g.key}">']
    if picture:
        parts.append(f'<div class="pic">{picture}</div>')
    parts.append('<div class="facts">')
    parts.append(f"<h3>{head}</h3>")
    if numbers:
        parts.append(f"<p>{html.escape(' · '.join(numbers))}</p>")
    parts += bars
    parts.append(f"<p><b>Governs:</b> {html.escape(governing)}</p>")
    if over:
        parts.append(f'<p class="over">Over: {html.escape(over)}</p>')
    if s.get("load"):
        parts.append(f'<p class="muted">Load: {html.escape(s["load"])}</p>')
    parts.append(f'<p class="proven"><b>Proven:</b> {html.escape(s["status_text"])}.</p>')
    checked = s["decision_text"] or (f"no control stage: the best by the objective among {n_candidates} candidates")
    parts.append(f'<p class="checked"><b>Checked:</b> {html.escape(checked)}.</p>')
    if others:
        parts.append(f'<p class="muted">Best by other criteria: {html.escape(others)}.</p>')
    parts.append("</div></section>")
    return "".join(parts)
