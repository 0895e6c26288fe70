"""``cmsoc-place``: a thin command line over the public API.

Exit status: 0 done, 2 bad input (one message naming the file and the field),
1 anything else.  With ``--json`` exactly one JSON object goes to stdout.
"""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Optional

import numpy as np
import typer

from . import jsonout
from .config import Study, load_study
from .errors import InputError
from .cases import control_case, output_matrix
from .modal import strain_energy_percent
from .report.files import save_figure
from .report.plots import close as close_figures
from .report.plots import control_figures
from .model.base import FEModel
from .structural import StructuralResult, actuator_set

app = typer.Typer(add_completion=False, no_args_is_help=True,
                  help="CMSOC design tool: modes, structural stage (λ, κ) and more.")

ConfigArg = typer.Argument(..., help="TOML configuration file", show_default=False)
JsonOpt = typer.Option(False, "--json", help="print one JSON object on stdout")


def _emit(obj: dict, as_json: bool, table: str) -> None:
    if as_json:
        sys.stdout.write(jsonout.dumps(obj) + "\n")
    else:
        sys.stdout.write(table.rstrip() + "\n")


@app.command()
def modes(config: Path = ConfigArg, count: Optional[int] = typer.Option(None, "--count", help="modes to compute"),
          as_json: bool = JsonOpt):
    """Natural frequencies, mass-normalised modes and strain-energy shares of member actuators."""
    study = load_study(config)
    if count is not None and count < 1:
        raise InputError("--count", f"must be a positive integer, got {count}", file=config.name)
    m = study.compute_modes(count, field="--count") if count is not None else study.modes
    out = {"title": study.title, "n_dof": study.model.n_dof if isinstance(study.model, FEModel) else None,
           "solver": m.solver, "n_rigid": m.n_rigid, "residual": m.residual,
           "modes": [{"index": i + 1, "omega": w, "frequency_hz": f} for i, (w, f) in
                     enumerate(zip(m.omega, m.frequency_hz))]}
    shares, skipped = member_strain_energy(study, m)
    out["strain_energy"] = shares
    out["diagnostic"] = (f"not members of the model, no strain-energy share: {', '.join(skipped)}"
                         if skipped else None)
    lines = [f"{study.title or config.name}: {out['n_dof'] or 'analytic'} DOFs, {m.count} modes "
             f"({m.solver}, max residual {m.residual:.1e})", f"{'mode':>4} {'omega [rad/s]':>14} {'f [Hz]':>10}"]
    lines += [f"{i + 1:>4} {w:>14.4f} {f:>10.4f}" for i, (w, f) in enumerate(zip(m.omega, m.frequency_hz))]
    if shares:
        lines.append("strain energy [% of mode]: " + "  ".join(f"m{i + 1}" for i in range(m.count)))
        lines += [f"  {n:<10} " + "  ".join(f"{p:.4g}" for p in v) for n, v in shares.items()]
    if out["diagnostic"]:
        lines.append(out["diagnostic"])
    _emit(out, as_json, "\n".join(lines))


def member_strain_energy(study: Study, m) -> tuple[dict, list[str]]:
    """Strain-energy percentages for actuators that replace a member (a line)."""
    model = study.model
    if not isinstance(model, FEModel) or model.mesh is None:
        return {}, []
    groups, skipped = {}, []
    for name, a in study.actuators.items():
        line = model.mesh.line_between(*a.nodes) if a.kind == "between" else None
        if line is None:
            skipped.append(name)
        else:
            groups[name] = line.elements
    return {k: v for k, v in strain_energy_percent(model, m, groups).items()}, skipped


@app.command()
def structural(config: Path = ConfigArg, case: Optional[str] = typer.Option(None, "--case", help="one case"),
               as_json: bool = JsonOpt):
    """λ, κ, B̂, Ā and B̄a of each case's actuator set (structural stage, §3.2)."""
    study = load_study(config)
    cases = [study.case(case)] if case else list(study.cases)
    if not cases:
        raise InputError("cases", "the configuration has no [[cases]]", file=config.name)
    results = []
    for c in cases:
        r = actuator_set(study.model, study.modes, study.actuator_list(c.actuators), c.modes)
        results.append((c, r))
    out = {"cases": [_structural_json(c.name, r) for c, r in results]}
    lines = [f"{'case':<10} {'n_m':>3} {'n_a':>3} {'lambda':>12} {'kappa':>12}  actuators / diagnostic"]
    for c, r in results:
        fmt = lambda v: f"{v:12.4g}" if v is not None else f"{'-':>12}"
        lines.append(f"{c.name:<10} {r.n_modes:>3} {r.n_actuators:>3} {fmt(r.rate_parameter)} "
                     f"{fmt(r.effort_parameter)}  {' '.join(r.actuators)}" + (f"  [{r.diagnostic}]" if r.diagnostic else ""))
    _emit(out, as_json, "\n".join(lines))


def _structural_json(name: str, r: StructuralResult) -> dict:
    return {"name": name, "actuators": list(r.actuators), "n_modes": r.n_modes, "n_actuators": r.n_actuators,
            "lambda": r.rate_parameter, "kappa": r.effort_parameter, "B_hat": r.B_hat, "A_bar": r.A_bar,
            "B_a_bar": r.B_a_bar, "diagnostic": r.diagnostic}


@app.command()
def control(config: Path = ConfigArg, case: Optional[str] = typer.Option(None, "--case", help="one case"),
            plots: Optional[Path] = typer.Option(None, "--plots", help="write PNG and SVG figures to DIR"),
            t_end: Optional[float] = typer.Option(None, "--t-end", help="plot horizon [s]"),
            route: str = typer.Option("riccati", "--route", help="riccati (b) or operator (a); the other cross-checks"),
            as_json: bool = JsonOpt):
    """Closed-loop poles, settling times, peak forces, cost and gains (control stage, §3.3)."""
    study = load_study(config)
    if t_end is not None and not t_end > 0:
        raise InputError("--t-end", f"must be positive, got {t_end}", file=config.name)
    if route not in ("riccati", "operator"):
        raise InputError("--route", f"unknown route {route!r} (riccati, operator)", file=config.name)
    cases = [study.case(case)] if case else list(study.cases)
    if not cases:
        raise InputError("cases", "the configuration has no [[cases]]", file=config.name)
    results = [(c, control_case(study, c, route=route)) for c in cases]
    if plots is not None:
        for c, r in results:
            if r.law is None:
                continue
            names, rows = output_matrix(study, c)
            horizon = t_end or c.control.get("t_end") or min(1.5 * (r.t_ef or 1.0), 1e3)
            figs = control_figures(r, horizon, names, rows)
            for key, fig in figs.items():
                save_figure(fig, plots / f"{c.name}_{key}")
            close_figures(figs)
    out = {"cases": [_control_json(r) for _, r in results]}
    lines = []
    for c, r in results:
        lines.append(f"{r.name}: " + ("  ".join(f"mode {p.mode}: α={p.alpha:.4g} β={p.beta:.4g}" for p in r.poles)
                                      or "no solution"))
        if r.law is not None:
            lines.append(f"  t_ef = {r.t_ef:.4g} s   J = {r.cost:.4g}   peak |F|: " +
                         ", ".join(f"{a} = {f:.4g} N" for a, f in zip(r.structural.actuators, r.peak_forces)) +
                         (f"   (routes agree to {r.route_agreement:.1e})" if r.route_agreement is not None else ""))
        if r.diagnostic:
            lines.append(f"  [{r.diagnostic}]")
    _emit(out, as_json, "\n".join(lines))


def _control_json(r) -> dict:
    st = r.structural
    solved = r.law is not None
    acts = list(st.actuators)
    return {
        "name": r.name, "actuators": acts, "lambda": st.rate_parameter, "kappa": st.effort_parameter,
        "poles": [{"mode": p.mode, "alpha": p.alpha, "beta": p.beta} for p in r.poles],
        "settling_times": r.settling_times, "t_ef": r.t_ef,
        "peak_forces": dict(zip(acts, r.peak_forces)) if solved else None,
        "peak_times": dict(zip(acts, r.peak_times)) if solved else None,
        "cost": r.cost,
        "modal_gains": {"gd": r.law.gd, "gv": r.law.gv} if solved else None,
        "gains": {"Gd": r.dof_gains[0], "Gv": r.dof_gains[1]} if solved and r.dof_gains else None,
        "sensor_gains": r.sensor_gains,
        "observability": ({"rank": r.observability_rank, "condition": r.observability_condition}
                          if r.observability_rank is not None else None),
        "initial_state": r.x0,
        "route": r.law.route if solved else None, "accuracy": r.law.accuracy if solved else None,
        "route_agreement": r.route_agreement,
        "diagnostic": r.diagnostic,
    }


@app.command()
def search(config: Path = ConfigArg, top: Optional[int] = typer.Option(None, "--top", help="sets through the control stage"),
           out: Optional[Path] = typer.Option(None, "--out", help="report folder (default reports/<config name>)"),
           quiet: bool = typer.Option(False, "--quiet", help="no progress bar"),
           as_json: bool = JsonOpt):
    """Placement search: rank actuator sets by λ and κ, bound κ, run the best through the control stage."""
    from .placement.search import run_search
    from .report.search_report import write_search_report

    study = load_study(config)
    if top is not None and top < 1:
        raise InputError("--top", f"must be a positive integer, got {top}", file=config.name)
    bar = None if quiet else _Progress()
    result = run_search(study, top=top, progress=bar)
    if bar:
        bar.done()
    folder = out if out is not None else Path("reports") / config.stem
    files = write_search_report(result, folder)
    payload = _search_json(result)
    payload["report"] = str(folder)
    lines = [f"{result.title or config.name}: {result.n_candidates} candidates, {result.n_evaluated:,} sets "
             f"evaluated ({result.method}); report in {folder}/"]
    for g in result.groups:
        lines.append(f"n_m = {g.n_modes}, n_a = {g.n_actuators}: {g.n_degenerate:,} degenerate; κ bound "
                     f"{_num(g.bound.kappa_bound)}, best κ {_num(g.best_kappa.kappa if g.best_kappa else None)}, "
                     f"gap {_num(g.gap)}")
        lines.append(f"  {'rank':>4} {'lambda':>10} {'kappa':>10} {'t_ef [s]':>9} {'peak [N]':>10}  actuators")
        for r in g.top:
            ok = r.control is not None and r.control.law is not None
            lines.append(f"  {r.rank:>4} {_num(r.lam):>10} {_num(r.kappa):>10} {_num(r.t_ef):>9} "
                         f"{_num(float(np.max(r.control.peak_forces)) if ok else None):>10}  {' '.join(r.actuators)}")
    _emit(payload, as_json, "\n".join(lines))


def _extreme(values, pick):
    values = [v for v in values if v is not None]
    return pick(values) if values else None


def _num(v) -> str:
    return "-" if v is None else f"{v:.4g}"


class _Progress:
    """A one-line progress bar on stderr, throttled."""

    def __init__(self):
        import time
        self._time, self._last = time.monotonic, 0.0

    def __call__(self, label: str, done: int, total: int) -> None:
        now = self._time()
        if now - self._last < 0.2 and done < total:
            return
        self._last = now
        frac = done / total if total else 1.0
        bar = "#" * int(30 * frac)
        sys.stderr.write(f"\r{label}: [{bar:<30}] {100 * frac:5.1f}% {done:,}/{total:,} sets")
        sys.stderr.flush()

    def done(self) -> None:
        sys.stderr.write("\n")


def _search_json(result) -> dict:
    def row(r, with_control=False):
        d = {"actuators": list(r.actuators), "n_modes": None, "lambda": r.lam, "kappa": r.kappa, "score": r.score}
        if with_control:
            c = r.control
            ok = c is not None and c.law is not None
            d.update({"rank": r.rank, "t_ef": c.t_ef if ok else None,
                      "slowest_mode": max(c.poles, key=lambda p: p.settling_time).mode if ok else None,
                      "peak_forces": dict(zip(r.actuators, c.peak_forces)) if ok else None,
                      "cost": c.cost if ok else None, "diagnostic": c.diagnostic if c else None})
        return d

    groups = []
    pareto, top = [], []
    for g in result.groups:
        p = [dict(row(r), n_modes=g.n_modes) for r in g.pareto]
        t = [dict(row(r, True), n_modes=g.n_modes) for r in g.top]
        pareto += p
        top += t
        groups.append({"n_modes": g.n_modes, "n_actuators": g.n_actuators, "method": g.method, "n_sets": g.n_sets,
                       "n_evaluated": g.n_evaluated, "degenerate": g.n_degenerate,
                       "degenerate_examples": [list(s) for s in g.degenerate_examples],
                       "kappa_bound": g.bound.kappa_bound, "bound_status": g.bound.status, "gap": g.gap,
                       "n_mirrored": g.n_mirrored,
                       "best_kappa": dict(row(g.best_kappa), n_modes=g.n_modes) if g.best_kappa else None,
                       "rank_correlation": g.rank_correlation, "pareto": p, "top": t,
                       "cases": [dict(row(r), name=name, rank=r.rank, n_modes=g.n_modes) for name, r in g.reference]})
    single = len(groups) == 1
    aliases = {k: list(v) for c in result.candidates.values() for k, v in (c.aliases or {}).items()}
    return {"title": result.title, "candidates": result.candidates_kind, "n_candidates": result.n_candidates,
            "equivalent": aliases or None,
            "n_evaluated": result.n_evaluated, "method": result.method, "pareto": pareto, "top": top,
            # one (n_m, n_a) group: its bound and gap; several: the smallest bound (valid for every set
            # searched) and the largest gap, each group's own in groups[]
            "kappa_bound": groups[0]["kappa_bound"] if single else _extreme([g.bound.kappa_bound for g in result.groups], min),
            "gap": groups[0]["gap"] if single else _extreme([g.gap for g in result.groups], max),
            "degenerate": sum(g["degenerate"] for g in groups),
            "cases": [c for g in groups for c in g["cases"]], "groups": groups,
            "diagnostic": (f"groups not formed (n_a > n_m): {'; '.join(result.skipped)}" if result.skipped else None)}


@app.command()
def verify(config: Path = ConfigArg, case: Optional[str] = typer.Option(None, "--case", help="one case"),
           modes_nv: Optional[int] = typer.Option(None, "--modes", help="n_v ≥ n_m modes in the transient model"),
           method: Optional[str] = typer.Option(None, "--method", help="modal (exact) or newmark (full model)"),
           dt: Optional[float] = typer.Option(None, "--dt", help="time step [s]"),
           t_end: Optional[float] = typer.Option(None, "--t-end", help="duration [s]"),
           load_step: Optional[float] = typer.Option(None, "--load-step", help="sample the force every h s (piecewise linear)"),
           plots: Optional[Path] = typer.Option(None, "--plots", help="write PNG and SVG figures to DIR"),
           as_json: bool = JsonOpt):
    """Verification stage: control forces on the n_v-mode or full FE model, errors, spillover."""
    from .cases import verify_case
    from .report.plots import verification_figures

    study = load_study(config)
    for name, v in (("--dt", dt), ("--t-end", t_end), ("--load-step", load_step)):
        if v is not None and not v > 0:
            raise InputError(name, f"must be positive, got {v}", file=config.name)
    settings = study.verification or {}
    if case:
        cases = [study.case(case)]
    elif "case" in settings:
        cases = [study.case(settings["case"])]
    else:
        cases = list(study.cases)
    if not cases:
        raise InputError("cases", "the configuration has no [[cases]]", file=config.name)
    results = [verify_case(study, c, modes_nv, method, dt, t_end, load_step) for c in cases]
    if plots is not None:
        for r in results:
            if len(r.times):
                figs = verification_figures(r)
                for key, fig in figs.items():
                    save_figure(fig, plots / f"{r.name}_{key}")
                close_figures(figs)
    out = {"cases": [_verify_json(r) for r in results]}
    lines = []
    for r in results:
        lines.append(f"{r.name}: {r.method}, {r.n_modes_model} modes; max |error| {_num(r.max_abs_error)} "
                     f"(relative {_num(r.max_rel_error)}) at {', '.join(r.outputs)}")
        for mode, f, amp in r.residual_modes:
            lines.append(f"  residual mode {mode}: {f:.4g} Hz, amplitude {amp:.3g}")
        if r.closed_loop is not None:
            status = ("stable" if r.closed_loop.stable else
                      "marginally stable (undamped residual modes)" if r.closed_loop.marginal else "UNSTABLE")
            lines.append(f"  closed loop ({r.n_modes_model} modes): {status}, max Re = {r.closed_loop.max_real_part:.4g}")
        if r.diagnostic:
            lines.append(f"  [{r.diagnostic}]")
    _emit(out, as_json, "\n".join(lines))


@app.command()
def maneuver(config: Path = ConfigArg, case: Optional[str] = typer.Option(None, "--case", help="case (default [maneuver].case)"),
             horizon: Optional[float] = typer.Option(None, "--horizon", help="t_f [s]"),
             method: Optional[str] = typer.Option(None, "--method", help="exact, collocation or qp"),
             plots: Optional[Path] = typer.Option(None, "--plots", help="write PNG and SVG figures to DIR"),
             as_json: bool = JsonOpt):
    """Finite-horizon open-loop maneuver to rest at t_f (§4.2): exact, CasADi collocation, or QP with limits."""
    from .cases import maneuver_case
    from .report.plots import maneuver_figures

    study = load_study(config)
    if horizon is not None and not horizon > 0:
        raise InputError("--horizon", f"must be positive, got {horizon}", file=config.name)
    r = maneuver_case(study, study.case(case) if case else None, horizon, method, sweep=plots is not None)
    if plots is not None and r.feasible and r.solution is not None:
        figs = maneuver_figures(r)
        for key, fig in figs.items():
            save_figure(fig, plots / f"{r.name}_{key}")
        close_figures(figs)
    out = {"case": r.name, "horizon": r.horizon, "method": r.method, "feasible": r.feasible,
           "peak_forces": dict(zip(r.actuators, r.peak_forces)) if r.peak_forces is not None else None,
           "cost": r.cost,
           "max_abs_outputs": dict(zip(r.outputs, r.max_abs_outputs)) if r.max_abs_outputs is not None else None,
           "agreement": r.agreement or None, "shortest_horizon": r.shortest_horizon,
           "exact_route": r.exact.info.get("route") if r.exact is not None else None,
           "closed_form": _closed_form_json(r),
           "sweep": r.sweep, "diagnostic": r.diagnostic}
    lines = [f"{r.name}: {r.method} maneuver to rest at t_f = {r.horizon:g} s" + ("" if r.feasible else ": INFEASIBLE")]
    if r.peak_forces is not None:
        lines.append("  peak |F|: " + ", ".join(f"{a} = {v:.4g} N" for a, v in zip(r.actuators, r.peak_forces)) +
                     f"   J = {r.cost:.6g}")
        if len(r.outputs):
            lines.append("  max |output|: " + ", ".join(f"{o} = {v:.4g}" for o, v in zip(r.outputs, r.max_abs_outputs)))
    for k, a in (r.agreement or {}).items():
        cost_rel = "-" if a["cost_rel"] is None else f"{a['cost_rel']:.1e}"
        lines.append(f"  vs {k} ({a['intervals']} intervals): peak force {a['peak_force_rel']:.1e}, cost {cost_rel} (relative)")
    if r.shortest_horizon is not None:
        lines.append(f"  shortest feasible t_f for the limits: {r.shortest_horizon:.4g} s")
    if r.diagnostic:
        lines.append(f"  [{r.diagnostic}]")
    _emit(out, as_json, "\n".join(lines))


def _closed_form_json(r):
    """Coefficients of the outputs and forces in the basis of (4.17) (exact method only)."""
    if r.exact is None or r.method != "exact":
        return None
    from .maneuver import closed_form_basis
    labels, coef, resid = closed_form_basis(r.exact, r.solution_problem, r.output_rows)
    names = list(r.outputs) + list(r.actuators)
    return {"basis": labels, "coefficients": {n: c for n, c in zip(names, coef)}, "fit_residual": resid}


def _loop_json(loop):
    if loop is None:
        return None
    weak = loop.least_damped_residual
    lam = loop.eigenvalues[loop.eigenvalues.imag >= 0]
    return {"stable": loop.stable, "marginal": loop.marginal, "max_real_part": loop.max_real_part,
            "eigenvalues": [{"alpha": float(-z.real), "beta": float(abs(z.imag))} for z in sorted(lam, key=abs)],
            "least_damped_residual": ({"mode": weak[0], "alpha": weak[1], "beta": weak[2]} if weak else None)}


def _verify_json(r) -> dict:
    return {"name": r.name, "method": r.method, "n_modes_model": r.n_modes_model, "outputs": list(r.outputs),
            "max_abs_error": r.max_abs_error, "max_rel_error": r.max_rel_error,
            "residual_modes": [{"mode": m, "frequency_hz": f, "amplitude": a} for m, f, a in r.residual_modes],
            "closed_loop": _loop_json(r.closed_loop), "closed_loop_full_model": _loop_json(r.closed_loop_full),
            "diagnostic": r.diagnostic}


def main(argv: list[str] | None = None) -> int:
    """Run the command line; returns the exit status (see the module docstring)."""
    try:
        app(args=argv, standalone_mode=False, prog_name="cmsoc-place")
    except InputError as err:
        sys.stderr.write(f"error: {err}\n")
        return 2
    except typer.Exit as e:
        return e.exit_code
    except typer.Abort:
        sys.stderr.write("aborted\n")
        return 1
    except Exception as err:
        if getattr(err, "exit_code", None) == 2:      # click usage errors: bad option, missing argument
            show = getattr(err, "format_message", lambda: str(err))
            sys.stderr.write(f"error: {show()}\n")
            return 2
        import traceback
        traceback.print_exc()
        sys.stderr.write(f"error: internal error ({type(err).__name__}: {err}); please report it\n")
        return 1
    return 0


def run() -> None:
    """Console-script entry point."""
    raise SystemExit(main())


if __name__ == "__main__":  # pragma: no cover
    run()
