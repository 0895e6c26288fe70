"""Chapter 4: the gantry crane, cases A (finite-horizon maneuver) and B–D (time-invariant)."""

from __future__ import annotations

import sys

import numpy as np

from _common import CONFIGS, out_dir, row
from cmsoc import control as ctl
from cmsoc import thesis as th
from cmsoc import maneuver as mv
from cmsoc.cases import control_case, initial_state, maneuver_case, modal_problem, output_matrix
from cmsoc.config import load_study
from cmsoc.report.document import Document
from cmsoc.report.plots import control_figures, maneuver_figures


def run(out=None):
    study = load_study(CONFIGS / "gantry.toml")
    doc = Document("Chapter 4 — the gantry crane")
    doc.text("M = m = 1 kg, L = 1 m, g = 9.8 m/s², q = [x, Lθ] (4.1); x(0) = −5 m, θ(0) = 0. "
             "Costs are reported in the ½∫ convention of (3.7); (4.15) omits the ½.")

    # -- case A -------------------------------------------------------------------------
    a = maneuver_case(study, sweep=True)
    p = modal_problem(study, study.case("caseA"))
    labels, coef, resid = mv.closed_form_basis(a.exact, p, np.eye(4)[:2])
    doc.heading("Case A — open-loop maneuver to rest in t_f = 4 s (§4.2)")
    doc.text(f"Exact solution by {a.exact.info['route']}; basis of (4.17) fitted with relative residual {resid:.1e}.")
    ours = {"eta1": coef[0], "eta2_x100": 100 * coef[1], "u1": coef[2] / np.sqrt(2)}
    names = {"eta1": "η1", "eta2_x100": "100 η2", "u1": "u1"}
    rows = []
    for key, refs in th.GANTRY_A.items():
        for lab, t, o in zip(labels, refs, ours[key]):
            if t.printed or abs(o) > 1e-9:
                rows.append(row(f"{names[key]}: coefficient of {lab}", t, o))
    doc.comparison(rows)
    six = maneuver_case(study, horizon=6.0)
    doc.comparison([
        row("peak trolley force, t_f = 4 s [N]", th.GANTRY_A_PEAK_FORCE, a.peak_forces[0]),
        row("largest swing, t_f = 4 s [rad]", th.GANTRY_A_SWING, a.max_abs_outputs[1], "θ = Lθ/L"),
        row("peak trolley force, t_f = 6 s [N]", th.GANTRY_A_SIX_SECONDS_FORCE, six.peak_forces[0]),
        row("largest swing, t_f = 6 s [deg]", th.GANTRY_A_SIX_SECONDS_SWING_DEG, np.degrees(six.max_abs_outputs[1])),
        row("log–log slope of peak force vs t_f (2–8 s)", th.GANTRY_A_SWEEP_SLOPE, a.sweep["slope_force"]),
        ("collocation vs exact, peak force (rel.)", None, a.agreement["collocation"]["peak_force_rel"],
         f"CasADi, Legendre degree 3, {a.agreement['collocation']['intervals']} intervals"),
        ("collocation vs exact, cost (rel.)", None, a.agreement["collocation"]["cost_rel"], ""),
    ])
    qp = maneuver_case(study, method="qp")
    doc.text(f"With |F_a| ≤ 2 N the 4 s maneuver is {'feasible' if qp.feasible else 'infeasible'} (QP, Clarabel); "
             f"the shortest feasible horizon is t_f = {qp.shortest_horizon:.4g} s.")
    for key, fig in maneuver_figures(a).items():
        doc.figure(f"caseA_{key}", fig, {"maneuver": "Case A: x, Lθ and F_a (cf. Figure 4-2)",
                                          "sweep": "Peak force and swing against t_f"}[key])

    # -- cases B, C, D -----------------------------------------------------------------
    results = {n: control_case(study, study.case(n)) for n in ("caseB", "caseC", "caseD")}
    b, c, d = results["caseB"], results["caseC"], results["caseD"]
    doc.heading("Case B — reproducing ref. [3] (§4.3)")
    gb = np.concatenate([b.dof_gains[0][0], b.dof_gains[1][0]])
    G = ["G_d11", "G_d12", "G_v11", "G_v12"]
    rows = []
    for i, p in enumerate(b.poles):
        rows += [row(f"α{p.mode}", th.GANTRY_B.alpha[i], p.alpha), row(f"β{p.mode}", th.GANTRY_B.beta[i], p.beta)]
    rows += [row(k, t, o) for k, t, o in zip(G, th.GANTRY_B_GAINS, gb)]
    rows += [row(f"{k} of ref. [3]", t, o) for k, t, o in zip(G, th.GANTRY_B_REF3_GAINS, gb)]
    rows.append(row("peak trolley force [N]", th.GANTRY_B_PEAK_FORCE, b.peak_forces[0]))
    coefs = ctl.damped_sinusoids(b.flow, np.vstack([np.eye(4)[:2], -b.problem.B_hat[0, 0] * b.law.gains]),
                                 list(b.poles))
    for r, (key, name) in enumerate((("eta1", "η1"), ("eta2", "η2"), ("u1", "u1"))):
        for k, pair in enumerate(th.GANTRY_B_SOLUTION[key]):
            for trig, t, o in zip(("sin", "cos"), pair, coefs[r, k]):
                rows.append(row(f"{name}: e^(−α{k + 1}t) {trig}(β{k + 1}t)", t, o))
    doc.comparison(rows)

    doc.heading("Case C — improved response (§4.4)")
    gc = np.concatenate([c.dof_gains[0][0], c.dof_gains[1][0]])
    rows = [row(k, t, o) for k, t, o in zip(G, th.GANTRY_C_GAINS, gc)]
    for i, p in enumerate(c.poles):
        rows += [row(f"α{p.mode}", th.GANTRY_C.alpha[i], p.alpha), row(f"β{p.mode}", th.GANTRY_C.beta[i], p.beta)]
    rows += [row("peak trolley force [N]", th.GANTRY_C_PEAK_FORCE, c.peak_forces[0]),
             row("t_f 3 % [s], the trolley trajectory (the thesis' reading)", th.GANTRY_C_T_EF, c.output_settling["x"]),
             ("t_f 3 % [s] as 3.5/α_min (the other convention)", None, c.t_ef, "the thesis does not use it")]
    doc.comparison(rows)
    M, K = study.model.mass.toarray(), study.model.stiffness.toarray()
    Bv = np.array([[1.0], [0.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)],
                  [-np.linalg.solve(M, K + Bv @ [[v.printed for v in th.GANTRY_C_GAINS[:2]]]),
                   -np.linalg.solve(M, Bv @ [[v.printed for v in th.GANTRY_C_GAINS[2:]]])]])
    ev = np.linalg.eigvals(A)
    doc.text("The gains printed in (4.32), substituted into (3.23), give the closed-loop roots "
             + ", ".join(f"{z.real:.3g} ± {abs(z.imag):.3g}i" for z in ev if z.imag > 0)
             + " — ours — and not the roots printed in (4.31) ("
             + ", ".join(f"{a.printed:.3g} ± {b.printed:.3g}i" for a, b in zip(th.GANTRY_C.alpha, th.GANTRY_C.beta))
             + "). The weights stated in "
               "§4.4 reproduce (4.32), so (4.31) is the inconsistent one.")

    doc.heading("Case D — fully actuated (§4.5)")
    doc.comparison([
        row("α (mode 1, trolley)", th.GANTRY_D.alpha[0], d.poles[0].alpha),
        row("β (mode 1)", th.GANTRY_D.beta[0], d.poles[0].beta),
        row("α (mode 2, pendulum)", th.GANTRY_D.alpha[1], d.poles[1].alpha),
        row("β (mode 2)", th.GANTRY_D.beta[1], d.poles[1].beta),
        row("t_f 3 % [s], the trolley trajectory", th.GANTRY_D_T_EF, d.output_settling["x"]),
        ("t_f 3 % [s] as 3.5/α_min", None, d.t_ef, "the other convention"),
        row("peak force per actuator [N]", th.GANTRY_D_PEAK_FORCE, d.peak_forces[0]),
        row("with (4.37)'s swapped labels: F_a(0) [N]", th.GANTRY_D_SWAPPED_PEAK, _swapped(study, d)[0]),
        row("with (4.37)'s swapped labels: trolley 3 % [s]", th.GANTRY_D_SWAPPED_T_EF, _swapped(study, d)[1]),
    ])
    for name, r in results.items():
        names_, rows_ = output_matrix(study, study.case(name))
        figs = control_figures(r, study.case(name).control.t_end or 8.0, names_, rows_)
        for key in ("outputs", "forces"):
            doc.figure(f"{name}_{key}", figs[key], f"{name}: {key.replace('_', ' ')}")
    return doc.write(out_dir("ch4_gantry", out))


def _swapped(study, d):
    """F_a(0) and the trolley's 3 % time when the trolley mode gets (4.37)'s printed (pendulum) poles."""
    from cmsoc.control import Flow, output_settling_time

    omega = d.problem.omega
    poles = [(th.GANTRY_D.alpha[i].printed, th.GANTRY_D.beta[i].printed) for i in range(2)]
    k = np.array([a * a + b * b for a, b in poles])
    c = np.array([2 * a for a, _ in poles])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag(k), -np.diag(c)]])
    U = np.hstack([-np.diag(k - omega**2), -np.diag(c)])
    F0 = np.linalg.solve(d.structural.B_hat, U @ d.x0)
    names, rows = output_matrix(study, study.case("caseD"))
    return abs(F0[0]), output_settling_time(Flow(A, d.x0), rows[names.index("x")])


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
