"""Control-stage figures like Figure 5-3 (modal variables, modal controls,
actuator forces, output responses) and Figure 6-2c (path of a point in the
xy-plane), maneuver figures (Figure 4-2, with the limits of a limited maneuver), the
Pareto plot of a search group, and the units every label and terminal line uses.
Pure functions returning matplotlib figures; saving is separate.  matplotlib is imported
when a figure is made (the command line uses the unit helpers without it).

Units.  Modes are mass-normalised (Φᵀ M Φ = I), so with q in m and M in kg the modal
coordinates η (q = Φη) are in m·√kg and Φ in kg^-½; B maps an actuator force [N] onto
the DOFs (dimensionless for a force along translations), so B̂ = ΦᵀB is in kg^-½ and the
modal controls U = B̂F_a in N/√kg.  The effort parameter κ = |det B̄a| = 1/|det B̂[first
n_a rows]| is therefore in kg^(n_a/2) (:func:`kappa_unit`: √kg for n_a = 1, kg for 2,
kg^1.5 for 3), and λ = |det B̂[first n_a rows]| / |det B̂[last n_a rows]| is
dimensionless (both minors are in kg^(-n_a/2)).  The cost (3.7)
J = ½∫(ηᵀQ_dη + η̇ᵀQ_vη̇ + UᵀRU) dt integrates an energy over time: J·s with the
energy-form weights (2.8) (Q_d = aΩ in s⁻², Q_v = b, R = cΩ⁻¹ in s²).
"""

from __future__ import annotations

import numpy as np


def subplots(nrows: int = 1, ncols: int = 1, **kw):
    """A figure and its axes, made without pyplot: no global state and no backend
    switch (a notebook keeps its own); saving goes through the Agg canvas."""
    from matplotlib.figure import Figure

    figsize = kw.pop("figsize", None)
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


from ..units import kappa_unit  # noqa: E402,F401  (the one definition; imported from here by the views)

KAPPA_UNIT_NOTE = ("κ in kg^(n_a/2): B̂ = ΦᵀB of mass-normalised modes is in kg^-½ (forces in N), "
                   "κ = 1/|det B̂[first n_a rows]|; λ is dimensionless")


SUPERSCRIPTS = str.maketrans("-0123456789", "⁻⁰¹²³⁴⁵⁶⁷⁸⁹")


def plain_log_ticks(ax, axis: str = "y", mathtext: bool = True) -> None:
    """Tick labels of a log axis as plain numbers ('2', '0.5', '300') rather than '2×10⁰': decades
    from 10⁻³ to 10⁴ are written out, beyond them matplotlib's 10ⁿ labels stay (``mathtext=False``:
    as plain text with superscript digits, '10⁵', which is drawn without laying out mathtext)."""
    from matplotlib.ticker import FuncFormatter, LogLocator

    def label(v, _pos=None):
        if not np.isfinite(v) or v <= 0:
            return ""
        if 1e-3 <= v < 1e4:
            return f"{v:.4g}"
        e = int(np.floor(np.log10(v) + 1e-9))
        m = v / 10.0 ** e
        if mathtext:
            return f"$10^{{{e}}}$" if abs(m - 1) < 1e-6 else f"${m:.2g}\\times10^{{{e}}}$"
        power = "10" + str(e).translate(SUPERSCRIPTS)          # plain text: no mathtext to lay out
        return power if abs(m - 1) < 1e-6 else f"{m:.2g}×{power}"

    target = ax.yaxis if axis == "y" else ax.xaxis
    target.set_major_locator(LogLocator(numticks=8))            # at most 8 decades labelled
    target.set_major_formatter(FuncFormatter(label))
    target.set_minor_locator(_FewMinor(subs=(2.0, 5.0)))      # 2 and 5 of each decade, over a few decades only
    target.set_minor_formatter(FuncFormatter(lambda v, pos: label(v) if _few_decades(target) else ""))


def _minor_locator_class():
    from matplotlib.ticker import LogLocator

    class FewMinor(LogLocator):
        """Minor ticks of a log axis at 2 and 5 of each decade where it spans at most three decades; none
        beyond (unlabelled there, and each tick is drawn at a cost)."""

        def __call__(self):
            lo, hi = sorted(self.axis.get_view_interval())
            if lo <= 0 or hi / lo > 1e3:
                return []
            return super().__call__()
    return FewMinor


def _FewMinor(**kw):
    return _minor_locator_class()(**kw)


def _few_decades(axis) -> bool:
    """Minor ticks are labelled on a log axis spanning at most one decade (matplotlib's own rule)."""
    lo, hi = sorted(axis.get_view_interval())
    return lo > 0 and hi / lo <= 10.0


ROTATIONS = ("rx", "ry", "rz")


def unit(dof: str) -> str:
    """[rad] for rotation DOFs ('27.rz'), else [m] (translations; lumped and matrices labels count as
    translational, as in the modes' sign convention)."""
    return "[rad]" if dof.rpartition(".")[2] in ROTATIONS else "[m]"


def with_unit(dof: str) -> str:
    return f"{dof} {unit(dof)}"


NOISE_RTOL = 1e-12       # differences below this fraction of the response are rounding, not shown as curves


def _panels(t, series, labels, ylabel, title):
    n = series.shape[1]
    fig, axes = subplots(n, 1, figsize=(7, 1.9 * n + 0.6), sharex=True, squeeze=False)
    for i, ax in enumerate(axes[:, 0]):
        ax.plot(t, series[:, i], lw=1.2)
        ax.set_ylabel(labels[i])
        ax.grid(alpha=0.3)
    axes[-1, 0].set_xlabel("t [s]")
    axes[0, 0].set_title(title)
    fig.supylabel(ylabel)
    fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
    return fig


def control_figures(cc, t_end: float, outputs: list[str], output_rows: np.ndarray, n_points: int = 2000):
    """Figures of a :class:`~cmsoc.cases.ControlCase` over [0, t_end]: name -> Figure."""
    t = np.linspace(0.0, t_end, n_points)
    x = cc.states(t)
    n = cc.problem.n_modes
    F = -x @ cc.law.gains.T
    U = -x @ cc.law.modal_gains.T
    figs = {
        "modal_variables": _panels(t, x[:, :n], [f"η{i + 1} [m·√kg]" for i in range(n)],
                                   "modal variables (mass-normalised modes)", f"{cc.name}: modal variables"),
        "modal_controls": _panels(t, U, [f"u{i + 1} [N/√kg]" for i in range(n)], "modal controls U = B̂ F_a",
                                  f"{cc.name}: modal controls"),
        "forces": _panels(t, F, [f"{a} [N]" for a in cc.structural.actuators], "actuator forces",
                          f"{cc.name}: actuator forces"),
    }
    if len(outputs):
        q = x @ output_rows.T
        figs["outputs"] = _panels(t, q, [with_unit(o) for o in outputs], "displacements",
                                  f"{cc.name}: output responses")
        nodes = {}
        for j, o in enumerate(outputs):
            node, _, dof = o.rpartition(".")
            nodes.setdefault(node, {})[dof] = j
        for node, dofs in nodes.items():
            if "ux" in dofs and "uy" in dofs:
                fig, ax = subplots(figsize=(4.5, 4.5))
                ax.plot(q[:, dofs["ux"]], q[:, dofs["uy"]], lw=1.0)
                ax.plot(q[0, dofs["ux"]], q[0, dofs["uy"]], "o", label="t = 0")
                ax.set_xlabel(f"{node}.ux [m]")
                ax.set_ylabel(f"{node}.uy [m]")
                ax.set_aspect("equal", adjustable="datalim")
                ax.grid(alpha=0.3)
                ax.legend()
                ax.set_title(f"{cc.name}: path of node {node} in the xy-plane")
                figs[f"path_{node}"] = fig
    return figs


def close(figs) -> None:
    """Release figures (pyplot-free figures need no closing; kept for callers)."""
    for f in figs.values():
        f.clear()


# A series longer than 2 × ENVELOPE_BINS samples is drawn as the min/max envelope of at most this many runs
# (:func:`envelope`); shorter ones (the shipped configs' 4,001 samples) as they are.
ENVELOPE_BINS = 2500


def envelope(t: np.ndarray, y: np.ndarray, bins: int = ENVELOPE_BINS) -> tuple[np.ndarray, np.ndarray]:
    """A long series reduced for drawing: its samples split into at most ``bins`` runs of consecutive
    samples (k = ⌈n/bins⌉ each, the last one shorter), each run replaced by its smallest and its largest
    sample, in time order, at their own times.

    A figure 7 inches wide has 840 pixel columns at the 120 dpi it is saved at (2,100 at 300 dpi), so
    the line through these ≤ 5,000 points covers the pixels the full series would (each column is crossed
    from its run's min to its max), while drawing it and its SVG stay small
    (``verify --dt 1e-7``: 4 million samples a line took minutes and GiBs).  Every run keeps its exact
    extremes, so no peak is lost: the envelope's max and min are the series' own, at the same times.  A
    series of at most 2·``bins`` samples is returned as it is.

    Returns
    -------
    t, y : (m,) ndarrays
        m ≤ 2·bins samples of the series (all of them when it is short).
    """
    t, y = np.asarray(t), np.asarray(y)
    n = len(y)
    if n <= 2 * bins:
        return t, y
    k = -(-n // bins)                                  # samples a run
    full = n // k
    runs = y[:full * k].reshape(full, k)
    idx = [np.stack([runs.argmin(axis=1), runs.argmax(axis=1)], axis=1) + (k * np.arange(full))[:, None]]
    if full * k < n:                                   # the shorter last run
        tail = y[full * k:]
        idx.append(np.array([[full * k + tail.argmin(), full * k + tail.argmax()]]))
    idx = np.sort(np.concatenate(idx), axis=1).ravel()          # each run's two in time order
    return t[idx], y[idx]


def verification_figures(vc):
    """Figures 5-10/5-11/C-6 style: each output DOF, verification vs control stage (and passive).

    Each line is drawn as its :func:`envelope` (at most 5,000 points, the exact extremes of every run
    kept), however many samples the verification took; the differences are formed from the full
    series first."""
    figs = {}
    n = len(vc.outputs)
    t = vc.times
    fig, axes = subplots(n, 1, figsize=(7, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        if vc.passive_response is not None:
            ax.plot(*envelope(t, vc.passive_response[:, j]), lw=0.6, c="0.6", label="no control")
        ax.plot(*envelope(t, vc.control_response[:, j]), lw=1.6, c="C1",
                label=f"control stage ({vc.control.problem.n_modes} modes)")
        ax.plot(*envelope(t, vc.response[:, j]), lw=0.9, c="C0", ls="--",
                label=f"verification ({vc.method}, {vc.n_modes_model} modes)")
        ax.set_ylabel(with_unit(vc.outputs[j]))
        ax.grid(alpha=0.3)
    # "best" given explicitly: matplotlib warns on stderr when an implicit "best" takes over 1 s (it tests
    # every point of every line); on the envelopes it tests at most 3 × 5,000 points a panel, in milliseconds
    axes[0, 0].legend(fontsize=7, loc="best")
    axes[0, 0].set_title(f"{vc.name}: verification stage")
    axes[-1, 0].set_xlabel("t [s]")
    fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
    figs["verification"] = fig
    fig, axes = subplots(n, 1, figsize=(7, 2.0 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        d = vc.response[:, j] - vc.control_response[:, j]
        size = max(float(np.max(np.abs(vc.response[:, j]))), float(np.max(np.abs(vc.control_response[:, j]))))
        dmax = float(np.max(np.abs(d))) if len(d) else 0.0
        if dmax <= NOISE_RTOL * size:
            # the two stages agree to rounding: a curve would only show floating-point noise
            ax.text(0.5, 0.5, f"identical to rounding (max |Δ| = {dmax:.1e} {unit(vc.outputs[j])[1:-1]}, "
                              f"response up to {size:.3g})", ha="center", va="center", transform=ax.transAxes)
            ax.set_ylim(-1, 1)
            ax.set_yticks([])
            ax.set_xlim(vc.times[0], vc.times[-1])
        else:
            ax.plot(*envelope(t, d), lw=0.8)
        ax.set_ylabel(f"Δ {with_unit(vc.outputs[j])}")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(f"{vc.name}: verification − control stage (spillover, sampling)")
    axes[-1, 0].set_xlabel("t [s]")
    fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
    figs["verification_difference"] = fig
    return figs


def maneuver_figures(mc, force_limit: float | None = None, output_limits: dict | None = None):
    """Figure 4-2 style: outputs and forces over [0, t_f]; and the horizon sweep (log–log).

    ``force_limit`` (|F_a| ≤ F_max [N]) and ``output_limits`` ({output: limit}) are drawn as
    dashed ±limit lines on the force and output panels (labelled; a method other than ``qp``
    does not enforce them, and the label says so)."""
    sol = mc.solution
    figs = {}
    x, f = (sol.evaluate(np.linspace(0, mc.horizon, 1500)) if sol.evaluate is not None else (sol.states, sol.forces))
    t = np.linspace(0, mc.horizon, 1500) if sol.evaluate is not None else sol.times
    series = np.hstack([x @ mc.output_rows.T, f]) if len(mc.outputs) else f
    labels = [with_unit(o) for o in mc.outputs] + [f"{a} [N]" for a in mc.actuators]
    fig = _panels(t, series, labels, "", f"{mc.name}: {mc.method} maneuver, t_f = {mc.horizon:g} s")
    limits = [(output_limits or {}).get(o) for o in mc.outputs] + [force_limit] * len(mc.actuators)
    names = [f"{o} limit" for o in mc.outputs] + ["F_max"] * len(mc.actuators)
    units = [unit(o)[1:-1] for o in mc.outputs] + ["N"] * len(mc.actuators)
    enforced = "" if mc.method == "qp" else " (not enforced by this method)"
    for ax, lim, name, u in zip(fig.axes, limits, names, units):
        if lim is not None:
            _limit_lines(ax, float(lim), f"±{name} = {lim:g} {u}{enforced}")
    figs["maneuver"] = fig
    if mc.sweep:
        # forces [N] and displacements [m] on separate axes (one unit per axis)
        T = np.array(mc.sweep["horizons"])
        k = mc.sweep["slope_force"]
        shown = [(name, y, k2) for name, y, k2 in zip(mc.outputs, mc.sweep["max_outputs"], mc.sweep["slope_outputs"])
                 if k2 is not None]
        fig, axes = subplots(2 if shown else 1, 1, figsize=(6, 6.5 if shown else 4.5), sharex=True, squeeze=False)
        ax = axes[0, 0]
        ax.loglog(T, mc.sweep["peak_force"], "o-", label="peak force" + (f" (slope {k:.2f})" if k is not None else ""))
        ax.loglog(T, mc.sweep["peak_force"][0] * (T / T[0]) ** -2.0, "k:", lw=0.8, label="∝ t_f^-2")
        ax.set_ylabel("peak force [N]")
        plain_log_ticks(ax, "x")
        plain_log_ticks(ax, "y")
        ax.set_title(f"{mc.name}: peak force and outputs vs t_f")
        if shown:
            ax2 = axes[1, 0]
            for name, y, k2 in shown:
                ax2.loglog(T, y, "s--", label=f"max |{name}| (slope {k2:.2f})")
            units = {unit(name) for name, _, _ in shown}
            ax2.set_ylabel("max |output| " + (units.pop() if len(units) == 1 else "[m] or [rad]"))
            plain_log_ticks(ax2, "x")
            plain_log_ticks(ax2, "y")
            ax2.grid(alpha=0.3, which="both")
            ax2.legend(fontsize=8)
        axes[-1, 0].set_xlabel("horizon t_f [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
        figs["sweep"] = fig
    return figs


LIMIT_STYLE = dict(color="C3", ls="--", lw=0.9)


def _limit_lines(ax, limit: float, label: str) -> None:
    """Dashed lines at ±limit (one legend entry), the limits kept in view."""
    ax.axhline(limit, label=label, **LIMIT_STYLE)
    ax.axhline(-limit, **LIMIT_STYLE)
    lo, hi = ax.get_ylim()
    ax.set_ylim(min(lo, -1.08 * limit), max(hi, 1.08 * limit))
    ax.legend(fontsize=7, loc="best")


# -- the search's Pareto plot ------------------------------------------------------------
MARKERS = "sDo^vP*X"       # one marker shape per top set (with its colour): told apart also in grey print


def pareto_figure(g, top_labels: int = 5):
    """|ln λ| against κ (log axis) with the Pareto front and the top sets, each named in the legend.

    A fully actuated group (n_m = n_a) has no λ: every set is then shown as κ against its rank (log–log,
    left panel) and the top sets get a panel of their own (right: κ of ranks 1..K on a linear rank axis),
    where they are told apart — on the sample's rank axis they would all sit in the first corner.  Only
    finite, positive values are drawn (degenerate sets have none).  κ is in kg^(n_a/2)
    (:func:`kappa_unit`); log axes carry plain tick labels (:func:`plain_log_ticks`)."""
    full = g.n_modes == g.n_actuators
    kunit = kappa_unit(g.n_actuators)
    top = [r for r in g.top[:top_labels] if r.kappa]
    if full:
        fig, (ax, ax_top) = subplots(1, 2, figsize=(10, 4.8), gridspec_kw={"width_ratios": [3, 2]})
    else:
        fig, ax = subplots(figsize=(7, 5))
        ax_top = ax
    drawn = False
    if g.sample is not None and len(g.sample.sets):
        kap = np.asarray(g.sample.kappa, float)
        ok = np.isfinite(kap) & (kap > 0) & ~np.asarray(g.sample.degenerate)
        if full:
            kap = np.sort(kap[ok])
            ax.scatter(np.arange(1, len(kap) + 1), kap, s=4, c="0.7", rasterized=True,
                       label=f"sets by κ ({len(kap):,} of {g.n_evaluated:,} shown)")
            if len(kap):
                ax.set_xscale("log")
        else:
            lam = np.asarray(g.sample.lam, float)
            ok &= np.isfinite(lam) & (lam > 0)
            ax.scatter(np.abs(np.log(lam[ok])), kap[ok], s=4, c="0.7", rasterized=True,
                       label=f"sets ({int(ok.sum()):,} of {g.n_evaluated:,} shown)")
        drawn = bool(ok.any())
    if not full:
        front = sorted((r for r in g.pareto if r.lam and r.kappa), key=lambda r: abs(np.log(r.lam)))
        if front:
            ax.plot([abs(np.log(r.lam)) for r in front], [r.kappa for r in front], "o-", c="C3", ms=4,
                    label="Pareto front" + ("" if g.front_exact else " (of the sets evaluated)"))
            drawn = True
    for k, r in enumerate(top):
        x = r.rank if full else (abs(np.log(r.lam)) if r.lam else 0.0)
        ax_top.plot(x, r.kappa, MARKERS[k % len(MARKERS)], ms=7, c=f"C{k % 10}", mec="k", mew=0.5,
                    label=f"top {r.rank}: {' '.join(r.actuators)}", zorder=5)
        drawn = True
    ylabel = f"effort parameter κ [{kunit}] (small is good)"
    if drawn:
        ax.set_yscale("log")
        plain_log_ticks(ax, "y", mathtext=False)
        if full and ax.get_xscale() == "log":
            plain_log_ticks(ax, "x", mathtext=False)
    else:
        ax.text(0.5, 0.5, "every set is degenerate", ha="center", transform=ax.transAxes)
    ax.set_ylabel(ylabel)
    if full:
        ax.set_xlabel("rank by κ [–] (fully actuated: λ undefined)")
        ax.set_title(f"n_m = {g.n_modes}, n_a = {g.n_actuators}: κ of every set by rank", y=1.0)
        ax_top.set_xlabel("rank by κ [–]")
        ax_top.set_ylabel(f"κ [{kunit}]")
        ax_top.set_title(f"the top {len(top)} sets", y=1.0)
        ax_top.set_xticks([r.rank for r in top] or [1])
        ax_top.set_xlim(0.5, max([r.rank for r in top] or [1]) + 0.5)
        if top:
            lo, hi = min(r.kappa for r in top), max(r.kappa for r in top)
            pad = 0.08 * (hi - lo) if hi > lo else 0.02 * hi
            ax_top.set_ylim(lo - pad, hi + pad)
        ax_top.grid(alpha=0.3)
        if top:
            ax_top.legend(fontsize=7, loc="best")
    else:
        ax.set_xlabel("|ln λ| [–]  (0: ideal rate parameter λ = 1)")
        ax.set_title(f"n_m = {g.n_modes}, n_a = {g.n_actuators}: |ln λ| vs κ", y=1.0)   # y: no search for overlaps
    if ax.get_legend_handles_labels()[0]:
        # a fixed place (a search for the best one tests every one of thousands of points): fully actuated,
        # κ grows with the rank and the upper left is free; else the good sets lie low, near |ln λ| = 0
        ax.legend(fontsize=7, loc="upper left" if full else "upper right", framealpha=0.85)
    ax.grid(alpha=0.3, which="both")
    # a fixed layout: the tight layout of log axes measures every minor tick label (0.5 s a figure), and
    # the axis labels at fixed places (placing them by the tick labels' boxes measures those too)
    fig.subplots_adjust(left=0.1 if full else 0.13, right=0.98, bottom=0.11, top=0.92, wspace=0.3)
    ax.xaxis.set_label_coords(0.5, -0.075)
    ax.yaxis.set_label_coords(-0.1 if full else -0.11, 0.5)
    if full:                                # the top sets' panel: linear κ, tick labels up to 6 digits wide
        ax_top.xaxis.set_label_coords(0.5, -0.075)
        ax_top.yaxis.set_label_coords(-0.19, 0.5)
    fig._cmsoc_fixed = True
    return fig
