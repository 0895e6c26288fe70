"""Interactive figures of the search report (plotly), as plain figure dicts and HTML snippets.

Nothing here imports plotly's figure classes: a figure is ``{"data": [...], "layout": {...}}``
written as JSON into the page and drawn there by plotly.js, which the page carries once,
inlined (:func:`plotly_js`, from the installed plotly package): the report works offline and
loads nothing.  Each figure is a ``<div class="cmsoc-plot" data-figure="...">`` with the figure's
JSON in a ``<script type="application/json">`` beside it, drawn by one small script at the end
of the page (:data:`DRAW`).

Units for people: forces in kN, strokes in mm, times in ms (:func:`readable`); the JSON and the
CSV stay SI.
"""

from __future__ import annotations

import html
import json
import math
from functools import lru_cache

import numpy as np

UTIL_SCALE = [[0.0, "#1a9850"], [0.4, "#a6d96a"], [0.6, "#fee08b"], [0.667, "#fdae61"], [0.7, "#f46d43"],
              [1.0, "#a50026"]]            # largest utilisation 0 … 1.5: green below 0.8, red above 1 (at 2/3)
UTIL_MAX = 1.5                            # the colour scale's top (utilisation); 1 sits at 2/3 of it
CONFIG = {"displaylogo": False, "responsive": True, "showLink": False, "showSendToCloud": False,
          "modeBarButtonsToRemove": ["sendDataToCloud"]}


@lru_cache(maxsize=1)
def plotly_js() -> bytes:
    """plotly.js of the installed plotly package (minified, UTF-8), to inline once per page: the file
    plotly ships, read as bytes (4.8 MB: no decoding and encoding again), else
    ``plotly.offline.get_plotlyjs()``."""
    try:
        from importlib.resources import files

        data = (files("plotly") / "package_data" / "plotly.min.js").read_bytes()
    except (ImportError, OSError, TypeError):
        from plotly.offline import get_plotlyjs

        data = get_plotlyjs().encode("utf-8")
    return data.replace(b"</script", b"<\\/script")


# -- units for reading --------------------------------------------------------------------
def kn(v) -> str:
    return "–" if v is None else f"{v / 1e3:.3g} kN"


def mm(v) -> str:
    return "–" if v is None else f"{v * 1e3:.3g} mm"


def ms(v) -> str:
    return "–" if v is None else (f"{v * 1e3:.3g} ms" if v < 1 else f"{v:.3g} s")


def pct(v) -> str:
    return "–" if v is None or not math.isfinite(v) else f"{100 * v:.0f} %"


def util_colour(u) -> str:
    """The colour of a utilisation on :data:`UTIL_SCALE` (grey where unknown)."""
    if u is None or not math.isfinite(u):
        return "#888888"
    x = min(max(u / UTIL_MAX, 0.0), 1.0)
    for (a, ca), (b, cb) in zip(UTIL_SCALE, UTIL_SCALE[1:]):
        if x <= b:
            t = 0.0 if b == a else (x - a) / (b - a)
            rgb = [round(int(ca[i:i + 2], 16) * (1 - t) + int(cb[i:i + 2], 16) * t) for i in (1, 3, 5)]
            return "#" + "".join(f"{c:02x}" for c in rgb)
    return UTIL_SCALE[-1][1]


def largest_utilisation(r: dict):
    return max((v for k, v in (r.get("utilisation") or {}).items() if k != "capacity"), default=None)


def set_hover(r: dict) -> str:
    """A checked set in a few lines: the set, forces (kN), strokes (mm), utilisations, violations."""
    lines = [f"<b>{html.escape(' '.join(r['actuators']))}</b>" + (f" (rank {r['rank']})" if r.get("rank") else "")]
    if r.get("lambda") is not None or r.get("kappa") is not None:
        lines.append(f"λ {_g(r.get('lambda'))}, κ {_g(r.get('kappa'))}, t_ef {ms(r.get('t_ef'))}")
    per = r.get("utilisation_per_actuator") or {}
    for a, f in (r.get("peak_forces") or {}).items():
        u = per.get(a, {})
        s = (r.get("stroke") or {}).get(a)
        bits = [f"{a}: {kn(f)}"] + ([f"stroke {mm(s)}"] if s is not None else [])
        us = ", ".join(f"{UTIL_WORDS.get(k, k)} {pct(v)}" for k, v in u.items())
        lines.append(" ".join(bits) + (f" ({us})" if us else ""))
    lu = largest_utilisation(r)
    lines.append(f"largest utilisation {_g(lu, '.2f')}" + ("" if r.get("feasible", True) else " — outside the limits"))
    for v in r.get("violations") or []:
        lines.append("✗ " + html.escape(v))
    return "<br>".join(lines)


UTIL_WORDS = {"capacity": "of capacity", "force": "of force limit", "stroke": "of stroke limit",
              "settling_time": "of t_ef limit"}


def _g(v, spec=".4g") -> str:
    return "–" if v is None or (isinstance(v, float) and not math.isfinite(v)) else format(v, spec)


def _clean(v):
    """JSON-safe: NaN and ±∞ as null, numpy arrays and scalars as lists and numbers."""
    if isinstance(v, dict):
        return {k: _clean(x) for k, x in v.items()}
    if isinstance(v, np.ndarray):
        if v.dtype.kind == "f":
            return [x if x == x and x not in (math.inf, -math.inf) else None for x in v.tolist()]
        return _clean(v.tolist())
    if isinstance(v, (list, tuple)):
        if all(type(x) is float for x in v):
            return [x if x == x and x not in (math.inf, -math.inf) else None for x in v]
        return [_clean(x) for x in v]
    if isinstance(v, (np.floating, float)):
        return float(v) if math.isfinite(v) else None
    if isinstance(v, np.integer):
        return int(v)
    return v


def figure_html(kind: str, fig: dict, height: int = 420, key: str = "") -> str:
    """A figure's placeholder div and its JSON (drawn by :data:`DRAW` when the page has loaded)."""
    fig = _clean(fig)
    fig["layout"].setdefault("height", height)
    fig["layout"].setdefault("margin", {"l": 60, "r": 20, "t": 40, "b": 50})
    text = json.dumps(fig, ensure_ascii=False, allow_nan=False, separators=(",", ":")).replace("</", "<\\/")
    ident = f"{kind}-{key}" if key else kind
    return (f'<div class="cmsoc-plot" id="{html.escape(ident)}" data-figure="{html.escape(kind)}" '
            f'style="height:{height}px"></div><script type="application/json" class="cmsoc-figure-data">'
            f"{text}</script>")


DRAW = ("<script>(function(){var cfg=" + json.dumps(CONFIG) + ";var drawn=[];"
        "document.querySelectorAll('div.cmsoc-plot').forEach(function(d){"
        "var f=JSON.parse(d.nextElementSibling.textContent);"
        "drawn.push(Plotly.newPlot(d,f.data,f.layout,cfg));});"
        "window.cmsocDrawn=Promise.all(drawn);})();</script>")


# -- the λ–κ figure -----------------------------------------------------------------------
SAMPLE_SHOWN = 3000          # scored sets drawn grey behind the checked ones, at most (evenly thinned)


def front_figure(g, d: dict, names: list[str]) -> dict:
    """|ln λ| against κ (log) — κ against rank for a fully actuated group — with the scored sets grey,
    the Pareto front, every checked set coloured by its largest utilisation (circles within the
    limits, crosses outside), and the recommended (or closest) set marked."""
    full = g.fully_actuated
    data = []
    if g.sample is not None and len(g.sample.sets):
        kap = np.asarray(g.sample.kappa, float)
        lam = np.asarray(g.sample.lam, float)
        ok = np.isfinite(kap) & (kap > 0) & ~np.asarray(g.sample.degenerate)
        if not full:
            ok &= np.isfinite(lam) & (lam > 0)
        idx = np.flatnonzero(ok)
        if full:
            idx = idx[np.argsort(kap[idx], kind="stable")]
            xs_all = np.arange(1, len(idx) + 1, dtype=float)
        if len(idx) > SAMPLE_SHOWN:
            pick = np.unique(np.linspace(0, len(idx) - 1, SAMPLE_SHOWN).round().astype(int))
        else:
            pick = np.arange(len(idx))
        sel = idx[pick]
        xs = xs_all[pick] if full else np.abs(np.log(lam[sel]))
        data.append({"type": "scatter", "mode": "markers", "x": xs, "y": kap[sel], "hoverinfo": "skip",
                     "marker": {"size": 3, "color": "#bbbbbb"},
                     "name": f"scored sets ({len(sel):,} of {g.n_evaluated:,} shown)"})
    if not full:
        front = sorted((r for r in d["pareto"] if r.get("lambda") and r.get("kappa")),
                       key=lambda r: abs(math.log(r["lambda"])))
        if front:
            data.append({"type": "scatter", "mode": "lines+markers", "name": "Pareto front" + (
                "" if g.front_exact else " (of the sets scored)"), "line": {"color": "#555555", "width": 1},
                "marker": {"size": 4, "color": "#555555"},
                "x": [abs(math.log(r["lambda"])) for r in front], "y": [r["kappa"] for r in front],
                "text": [" ".join(r["actuators"]) for r in front], "hovertemplate": "%{text}<extra>front</extra>"})
    checked = list(d["top"]) + list(d["infeasible"])
    if full:
        order = sorted(checked, key=lambda r: r["kappa"] if r.get("kappa") else math.inf)
        xpos = {tuple(r["actuators"]): k + 1 for k, r in enumerate(order)}
        x_of = lambda r: xpos[tuple(r["actuators"])]
    else:
        x_of = lambda r: abs(math.log(r["lambda"])) if r.get("lambda") else None
    for feasible, symbol, name in ((True, "circle", "checked, within the limits"),
                                   (False, "x", "checked, outside the limits")):
        rows = [r for r in checked if r.get("kappa")]                      # sets with a κ, of this kind
        rows = [r for r in rows if bool(r.get("feasible", True)) is feasible]
        if not rows:
            continue
        util = [largest_utilisation(r) for r in rows]
        if all(u is None for u in util):         # no limits: nothing to colour by
            marker = {"symbol": symbol, "size": 9, "color": "#4c78a8", "line": {"width": 0.5, "color": "#333"}}
        else:
            marker = {"symbol": symbol, "size": 9, "color": [u if u is not None else 0 for u in util],
                      "colorscale": UTIL_SCALE, "cmin": 0, "cmax": UTIL_MAX, "line": {"width": 0.5, "color": "#333"}}
            if feasible or not any(r.get("feasible", True) for r in checked):
                marker["colorbar"] = {"title": {"text": "largest<br>utilisation"}, "len": 0.8,
                                      "tickvals": [0, 0.5, 1, 1.5], "ticktext": ["0", "0.5", "1", "≥ 1.5"]}
        data.append({"type": "scatter", "mode": "markers", "name": f"{name} ({len(rows)})",
                     "x": [x_of(r) for r in rows], "y": [r["kappa"] for r in rows],
                     "text": [set_hover(r) for r in rows], "hovertemplate": "%{text}<extra></extra>",
                     "customdata": [" ".join(r["actuators"]) for r in rows], "marker": marker})
    chosen = d["recommended"] or d["closest"]
    if chosen and chosen.get("kappa"):
        role = "recommended" if d["recommended"] else "closest (none within the limits)"
        data.append({"type": "scatter", "mode": "markers+text", "name": f"{role}: {' '.join(chosen['actuators'])}",
                     "x": [x_of(chosen)], "y": [chosen["kappa"]], "text": [" ".join(chosen["actuators"])],
                     "textposition": "top center", "hovertext": [set_hover(chosen)], "hoverinfo": "text",
                     "customdata": [" ".join(chosen["actuators"])], "meta": "recommended",
                     "marker": {"symbol": "star", "size": 18, "color": util_colour(largest_utilisation(chosen)),
                                "line": {"width": 1.5, "color": "black"}}})
    from ..units import kappa_unit
    xaxis = ({"title": {"text": "rank by κ [–] (fully actuated: λ undefined)"}, "type": "log"} if full else
             {"title": {"text": "|ln λ| [–]  (0: λ = 1, ideal)"}})
    return {"data": data, "layout": {
        "title": {"text": f"n_m = {g.n_modes}, n_a = {g.n_actuators}: every checked set", "x": 0.02},
        "xaxis": xaxis, "yaxis": {"title": {"text": f"κ [{kappa_unit(g.n_actuators)}] (small is good)"},
                                  "type": "log", "exponentformat": "power"},
        "hovermode": "closest", "legend": {"orientation": "h", "y": -0.18, "font": {"size": 11}},
        "plot_bgcolor": "white", "paper_bgcolor": "white"}}


# -- the structure -------------------------------------------------------------------------
def _lines(coords: np.ndarray, pairs, dim: int) -> dict:
    """x, y(, z) of segments separated by None (one trace for many lines)."""
    pairs = np.asarray(pairs, int).reshape(-1, 2)
    out = {k: [] for k in "xyz"[:dim]}
    for a, b in pairs:
        for j, k in enumerate("xyz"[:dim]):
            out[k] += [float(coords[a - 1, j]), float(coords[b - 1, j]), None]
    return out


def structure_plot(model, candidates, chosen: dict | None, geo: dict, *, recurrence: dict | None = None,
                   title: str = "", height: int = 420, legend: bool = True) -> dict:
    """The structure (grey), the other candidates (faint), and either the chosen set's actuators
    coloured by their utilisation (``chosen``: the set's plain dict) or, with ``recurrence``
    ({candidate: number of near-optimal sets}), every recurring candidate coloured by how often it
    recurs.  2-D: an SVG plot; 3-D: a rotatable scene."""
    from .structure import drawing_work

    mesh = model.mesh
    dim = mesh.dim
    acts = list(getattr(candidates, "actuators", candidates) or [])
    pairs = [a.nodes for a in acts if getattr(a, "kind", None) == "between" and len(a.nodes) == 2]
    drawing_work(mesh.coords, len(mesh.elements) + len(pairs))
    kind = "scatter3d" if dim == 3 else "scatter"
    data = [dict(type=kind, mode="lines", name=f"structure ({len(mesh.elements)} elements)", hoverinfo="skip",
                 line={"color": "#777777", "width": 2}, **_lines(mesh.coords, mesh.elements, dim))]
    if pairs:
        data.append(dict(type=kind, mode="lines", name=f"candidates ({len(pairs)})", hoverinfo="skip",
                         opacity=0.25 if dim == 2 else 0.3, line={"color": "#6baed6", "width": 1},
                         **_lines(mesh.coords, pairs, dim)))

    def mid(name):
        g = geo.get(name)
        return None if g is None else np.mean(np.asarray(g["locations"], float), axis=0)

    if recurrence:
        most = max(recurrence.values())
        for name, n in sorted(recurrence.items(), key=lambda kv: kv[1]):
            g = geo.get(name)
            if g is None:
                continue
            p = np.asarray(g["locations"], float)
            share = n / most
            data.append(dict(type=kind, mode="lines", showlegend=False, hoverinfo="skip",
                             line={"color": util_colour(UTIL_MAX * (1 - share)), "width": 1.5 + 4 * share},
                             **{k: list(p[:, j]) for j, k in enumerate("xyz"[:dim])}))
        known = [(name, n) for name, n in recurrence.items() if name in geo]
        mids = np.array([mid(name) for name, _ in known]) if known else np.zeros((0, dim))
        data.append(dict(type=kind, mode="markers", name="how often a candidate recurs",
                         text=[f"{name}: in {n:,} of the near-optimal sets" for name, n in known],
                         hovertemplate="%{text}<extra></extra>",
                         marker={"size": 6 if dim == 3 else 9, "color": [n for _, n in known],
                                 "colorscale": [[0, "#fdae61"], [1, "#1a9850"]], "cmin": 0, "cmax": most,
                                 "colorbar": {"title": {"text": "sets"}, "len": 0.7}},
                         **{k: list(mids[:, j]) for j, k in enumerate("xyz"[:dim])}))
    elif chosen:
        per = chosen.get("utilisation_per_actuator") or {}
        for a in chosen["actuators"]:
            g = geo.get(a)
            if g is None:
                continue
            u = per.get(a) or {}
            lu = max((v for k, v in u.items() if k != "capacity" or len(u) == 1), default=None)
            p = np.asarray(g["locations"], float)
            f = (chosen.get("peak_forces") or {}).get(a)
            s = (chosen.get("stroke") or {}).get(a)
            text = (f"<b>{html.escape(a)}</b>: {g['length']:.3g} m, peak {kn(f)}, stroke {mm(s)}"
                    + "".join(f"<br>{pct(v)} {UTIL_WORDS.get(k, k)}" for k, v in u.items()))
            data.append(dict(type=kind, mode="lines+markers+text", name=f"{a}: {pct(lu)}" if lu is not None else a,
                             text=["", a], textposition="top center", hovertext=[text, text], hoverinfo="text",
                             line={"color": util_colour(lu), "width": 9 if dim == 3 else 6},
                             marker={"size": 4 if dim == 3 else 7, "color": util_colour(lu)},
                             **{k: list(p[:, j]) for j, k in enumerate("xyz"[:dim])}))
    layout = {"title": {"text": title, "x": 0.02, "font": {"size": 13}}, "showlegend": legend,
              "legend": {"font": {"size": 10}}, "paper_bgcolor": "white", "plot_bgcolor": "white",
              "margin": {"l": 10, "r": 10, "t": 36, "b": 10}}
    if dim == 3:
        ext = np.ptp(mesh.coords, axis=0)
        span = float(ext.max()) or 1.0
        box = np.maximum(ext, 0.3 * span) / span          # a slender axis stretched to 0.3 of the longest
        layout["scene"] = {"aspectmode": "manual", "aspectratio": dict(zip("xyz", map(float, box))),
                           "xaxis": {"title": {"text": "x [m]"}}, "yaxis": {"title": {"text": "y [m]"}},
                           "zaxis": {"title": {"text": "z [m]"}},
                           "camera": {"eye": {"x": 1.3, "y": 1.0, "z": 0.45}, "center": {"x": 0, "y": 0, "z": -0.05}}}
    else:
        layout["xaxis"] = {"title": {"text": "x [m]"}, "showgrid": True, "gridcolor": "#eeeeee", "zeroline": False,
                           "constrain": "domain"}
        layout["yaxis"] = {"title": {"text": "y [m]"}, "scaleanchor": "x", "showgrid": True, "gridcolor": "#eeeeee",
                           "zeroline": False, "constrain": "domain"}
        layout["margin"].update({"l": 50, "b": 40})
    return {"data": data, "layout": layout}


# -- the control-stage responses of the chosen set ------------------------------------------
RESPONSE_SAMPLES = (400, 1200)    # samples over 1.5·t_ef, at least / at most (≈ 25 per period of the fastest pole)
RESPONSE_SPAN = 1.5               # the time axis: 0 … RESPONSE_SPAN · t_ef


def _sampled_states(flow, t: np.ndarray) -> np.ndarray:
    """x(t) on the uniform grid ``t``: the closed form Σ_k V_k c_k e^{λ_k t} (one vectorised product), or for a
    defective closed loop one matrix exponential of the step, applied sample after sample."""
    if flow.diagonal:
        return flow.states(t)
    import scipy.linalg as la

    step = la.expm(flow.A * (t[1] - t[0]))
    x = np.empty((len(t), len(flow.x0)))
    x[0] = flow.x0
    for k in range(1, len(t)):
        x[k] = step @ x[k - 1]
    return x


def _rounded(v: np.ndarray, digits: int = 5) -> np.ndarray:
    """``digits`` significant digits of the largest value (a smaller page, nothing seen lost)."""
    top = float(np.max(np.abs(v))) if v.size else 0.0
    if not top > 0 or not math.isfinite(top):
        return v
    return np.round(v, max(0, digits - 1 - int(math.floor(math.log10(top)))))


def response_figure(cc, flow=None, title: str = "") -> dict | None:
    """The control-stage responses of a solved set over 0 … 1.5·t_ef on one time grid: the actuator forces
    F_a(t) = −G x(t) [kN] above, the modal coordinates η(t) [m·√kg] below, a legend entry per trace and the
    units in the hover.  ``flow`` replaces the case's own closed-loop flow (another initial state).  None for
    a set without a control law or a finite t_ef."""
    if cc is None or cc.law is None or not cc.t_ef or not math.isfinite(cc.t_ef):
        return None
    flow = flow if flow is not None else cc.flow
    lam = np.asarray(flow.lam)
    t_end = RESPONSE_SPAN * cc.t_ef
    periods = float(np.abs(lam.imag).max(initial=0.0)) * t_end / (2 * np.pi)
    n = int(min(RESPONSE_SAMPLES[1], max(RESPONSE_SAMPLES[0], 25 * periods)))
    t = np.linspace(0.0, t_end, n)
    x = _sampled_states(flow, t)
    n_m = x.shape[1] // 2
    F = -x @ np.asarray(cc.law.gains).T / 1e3                       # kN
    ts = _rounded(t, 6)
    data = []
    for j, a in enumerate(cc.structural.actuators):
        data.append({"type": "scatter", "mode": "lines", "name": f"F_a {a} [kN]", "x": ts, "y": _rounded(F[:, j]),
                     "xaxis": "x", "yaxis": "y", "legendgroup": "forces", "line": {"width": 1.6},
                     "hovertemplate": f"{html.escape(a)}: %{{y:.4g}} kN at t = %{{x:.4g}} s<extra></extra>"})
    for i in range(n_m):
        data.append({"type": "scatter", "mode": "lines", "name": f"η{i + 1} [m·√kg]", "x": ts,
                     "y": _rounded(x[:, i]), "xaxis": "x2", "yaxis": "y2", "legendgroup": "modes",
                     "line": {"width": 1.2, "dash": "solid"},
                     "hovertemplate": f"η{i + 1}: %{{y:.4g}} m·√kg at t = %{{x:.4g}} s<extra></extra>"})
    line = {"type": "line", "xref": "x", "yref": "paper", "x0": cc.t_ef, "x1": cc.t_ef, "y0": 0, "y1": 1,
            "line": {"color": "#999999", "width": 1, "dash": "dot"}}
    return {"data": data, "layout": {
        "title": {"text": title or f"control-stage responses of {' '.join(cc.structural.actuators)}", "x": 0.02,
                  "font": {"size": 14}},
        "xaxis": {"anchor": "y", "matches": "x2", "showticklabels": False, "domain": [0, 1]},
        "yaxis": {"title": {"text": "F_a [kN]"}, "domain": [0.55, 1], "zeroline": True},
        "xaxis2": {"anchor": "y2", "title": {"text": "t [s]  (dotted: t_ef)"}, "domain": [0, 1]},
        "yaxis2": {"title": {"text": "η [m·√kg]"}, "domain": [0, 0.45], "zeroline": True},
        "shapes": [line], "hovermode": "closest", "legend": {"font": {"size": 11}},
        "plot_bgcolor": "white", "paper_bgcolor": "white"}}
