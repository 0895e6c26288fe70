"""Control-stage figures like Figure 5-3 (modal variables, modal controls,
actuator forces, output responses) and Figure 6-2c (path of a point in the
xy-plane).  Pure functions returning matplotlib figures; saving is separate.
"""

from __future__ import annotations

import numpy as np
from matplotlib.figure import Figure


def subplots(nrows: int = 1, ncols: int = 1, **kw):
    """A figure and its axes, made without pyplot: no global state and no backend
    switch (a notebook keeps its own); saving goes through the Agg canvas."""
    figsize = kw.pop("figsize", None)
    fig = Figure(figsize=figsize)
    return fig, fig.subplots(nrows, ncols, **kw)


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


def verification_figures(vc):
    """Figures 5-10/5-11/C-6 style: each output DOF, verification vs control stage (and passive)."""
    figs = {}
    n = len(vc.outputs)
    fig, axes = subplots(n, 1, figsize=(7, 2.2 * n + 0.6), sharex=True, squeeze=False)
    for j, ax in enumerate(axes[:, 0]):
        if vc.passive_response is not None:
            ax.plot(vc.times, vc.passive_response[:, j], lw=0.6, c="0.6", label="no control")
        ax.plot(vc.times, vc.control_response[:, j], lw=1.6, c="C1", label=f"control stage ({vc.control.problem.n_modes} modes)")
        ax.plot(vc.times, vc.response[:, j], lw=0.9, c="C0", ls="--",
                label=f"verification ({vc.method}, {vc.n_modes_model} modes)")
        ax.set_ylabel(with_unit(vc.outputs[j]))
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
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
            ax.plot(vc.times, d, lw=0.8)
        ax.set_ylabel(f"Δ {with_unit(vc.outputs[j])}")
        ax.grid(alpha=0.3)
    axes[0, 0].set_title(f"{vc.name}: verification − control stage (spillover, sampling)")
    axes[-1, 0].set_xlabel("t [s]")
    fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
    figs["verification_difference"] = fig
    return figs


def maneuver_figures(mc):
    """Figure 4-2 style: outputs and forces over [0, t_f]; and the horizon sweep (log–log)."""
    sol = mc.solution
    figs = {}
    x, f = (sol.evaluate(np.linspace(0, mc.horizon, 1500)) if sol.evaluate is not None else (sol.states, sol.forces))
    t = np.linspace(0, mc.horizon, 1500) if sol.evaluate is not None else sol.times
    series = np.hstack([x @ mc.output_rows.T, f]) if len(mc.outputs) else f
    labels = [with_unit(o) for o in mc.outputs] + [f"{a} [N]" for a in mc.actuators]
    figs["maneuver"] = _panels(t, series, labels, "", f"{mc.name}: {mc.method} maneuver, t_f = {mc.horizon:g} s")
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
        ax.set_title(f"{mc.name}: peak force and outputs vs t_f")
        if shown:
            ax2 = axes[1, 0]
            for name, y, k2 in shown:
                ax2.loglog(T, y, "s--", label=f"max |{name}| (slope {k2:.2f})")
            units = {unit(name) for name, _, _ in shown}
            ax2.set_ylabel("max |output| " + (units.pop() if len(units) == 1 else "[m] or [rad]"))
            ax2.grid(alpha=0.3, which="both")
            ax2.legend(fontsize=8)
        axes[-1, 0].set_xlabel("horizon t_f [s]")
        ax.grid(alpha=0.3, which="both")
        ax.legend(fontsize=8)
        fig.set_layout_engine("tight")      # laid out when drawn: unused figures cost nothing
        figs["sweep"] = fig
    return figs
