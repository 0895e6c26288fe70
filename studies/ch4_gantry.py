"""Chapter 4: the gantry crane, cases A (finite-horizon maneuver) and B–D (time-invariant)."""

from __future__ import annotations

import sys

import numpy as np

from _common import CONFIGS, out_dir
from cmsoc import control as ctl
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
    thesis = {"η1": [-7.09, -0.104, 1.41, -0.235, 0.0235, 0.0151, 0, 0],
              "100 η2": [14.4, -7.19, 0, 0, 0.451, -14.4, -3.33, 5.20],
              "u1": [2.82, -1.41, 0, 0, -0.460, -0.295, 0, 0]}
    ours = {"η1": coef[0], "100 η2": 100 * coef[1], "u1": coef[2] / np.sqrt(2)}
    rows = []
    for key, src in (("η1", "(4.18)"), ("100 η2", "(4.19)"), ("u1", "(4.21)")):
        for lab, t, o in zip(labels, thesis[key], ours[key]):
            if t or abs(o) > 1e-9:
                rows.append((f"{key}: coefficient of {lab}", t, float(o), src))
    doc.comparison(rows)
    six = maneuver_case(study, horizon=6.0)
    doc.comparison([
        ("peak trolley force, t_f = 4 s [N]", 3.6, float(a.peak_forces[0]), "§4.2 “approximately 3.6 N”"),
        ("largest swing, t_f = 4 s [rad]", 0.28, float(a.max_abs_outputs[1]), "§4.2 (θ = Lθ/L)"),
        ("peak trolley force, t_f = 6 s [N]", 1.6, float(six.peak_forces[0]),
         "the thesis scales the 4 s value by t_f⁻²; the exact optimum needs more"),
        ("largest swing, t_f = 6 s [deg]", 7.0, float(np.degrees(six.max_abs_outputs[1])), "same: 16°·(4/6)² = 7.1°"),
        ("log–log slope of peak force vs t_f (2–8 s)", -2.0, a.sweep["slope_force"], "“about as t_f⁻²”"),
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
    rows = [("α1", 0.853, b.poles[0].alpha, "(4.23)"), ("β1", 0.856, b.poles[0].beta, "(4.23)"),
            ("α2", 0.513, b.poles[1].alpha, "(4.23)"), ("β2", 4.46, b.poles[1].beta, "(4.23)")]
    rows += [(f"{k}", t, float(o), "(4.30)") for k, t, o in zip(["G_d11", "G_d12", "G_v11", "G_v12"],
                                                                [3.00, 0.732, 3.66, -0.924], gb)]
    rows += [(f"{k} of ref. [3]", t, float(o), "(4.28): [3]'s gains, approximately reproduced")
             for k, t, o in zip(["G_d11", "G_d12", "G_v11", "G_v12"], [3.00, 0.710, 3.69, -0.870], gb)]
    rows.append(("peak trolley force [N]", 15.0, float(b.peak_forces[0]), "§4.4 “case B (15N)”"))
    coefs = ctl.damped_sinusoids(b.flow, np.vstack([np.eye(4)[:2], -b.problem.B_hat[0, 0] * b.law.gains]),
                                 list(b.poles))
    names = [("η1", [(-7.70, -7.08), (12.6e-2, -0.564e-2)], "(4.24)"),
             ("η2", [(-0.565, 0.534), (0.149, -0.534)], "(4.25)"),
             ("u1", [(-10.3, 11.3), (-2.44, -0.686)], "(4.26)")]
    for r, (name, pairs, src) in enumerate(names):
        for k, pair in enumerate(pairs):
            for trig, t, o in zip(("sin", "cos"), pair, coefs[r, k]):
                note = src
                if name == "η1" and k == 1 and trig == "cos":
                    note = "(4.24) prints −0.564/100; η1(0) = −7.071 needs +0.564/100: a sign misprint"
                rows.append((f"{name}: e^(−α{k + 1}t) {trig}(β{k + 1}t)", t, float(o), note))
    doc.comparison(rows)

    doc.heading("Case C — improved response (§4.4)")
    gc = np.concatenate([c.dof_gains[0][0], c.dof_gains[1][0]])
    rows = [(k, t, float(o), "(4.32)") for k, t, o in zip(["G_d11", "G_d12", "G_v11", "G_v12"],
                                                         [3.46, 9.10, 5.43, 1.79], gc)]
    rows += [("α1", 1.63, c.poles[0].alpha, "(4.31) is inconsistent with (4.32): see below"),
             ("β1", 0.661, c.poles[0].beta, "(4.31)"), ("α2", 1.31, c.poles[1].alpha, "(4.31)"),
             ("β2", 1.65, c.poles[1].beta, "(4.31)"),
             ("peak trolley force [N]", 17.3, float(c.peak_forces[0]), "§4.4"),
             ("t_f 3 % [s]", 3.5, c.t_ef, "§4.4 reads it off the trolley plot; 3.5/α_min here")]
    doc.comparison(rows)
    M, K = study.model.mass.toarray(), study.model.stiffness.toarray()
    Bv = np.array([[1.0], [0.0]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)],
                  [-np.linalg.solve(M, K + Bv @ [[3.46, 9.10]]), -np.linalg.solve(M, Bv @ [[5.43, 1.79]])]])
    ev = np.linalg.eigvals(A)
    doc.text("The gains printed in (4.32), substituted into (3.23), give the closed-loop roots "
             + ", ".join(f"{z.real:.3g} ± {abs(z.imag):.3g}i" for z in ev if z.imag > 0)
             + " — ours — and not the roots printed in (4.31) (1.63 ± 0.661i, 1.31 ± 1.65i). The weights stated in "
               "§4.4 reproduce (4.32), so (4.31) is the inconsistent one.")

    doc.heading("Case D — fully actuated (§4.5)")
    doc.comparison([
        ("α (mode 1, trolley)", 1.49, d.poles[0].alpha, "(4.37) labels it α2: the roots of E_1 = r⁴ − 4r² + 6 (4.35)"),
        ("β (mode 1)", 0.474, d.poles[0].beta, "(4.37) β2"),
        ("α (mode 2, pendulum)", 3.62, d.poles[1].alpha, "(4.37) α1: the roots of E_2 (4.36)"),
        ("β (mode 2)", 2.78, d.poles[1].beta, "(4.37) β1"),
        ("t_f 3 % [s]", 0.78, d.t_ef, "§4.5's 0.78 s contradicts its own poles: 3.5/1.49 = 2.35 s"),
        ("peak force per actuator [N]", 104, float(d.peak_forces[0]),
         "the same x(0) as B and C gives 12.2 N; 104 N does not follow from the stated data"),
    ])
    for name, r in results.items():
        names_, rows_ = output_matrix(study, study.case(name))
        figs = control_figures(r, study.case(name).control.get("t_end", 8.0), names_, rows_)
        for key in ("outputs", "forces"):
            doc.figure(f"{name}_{key}", figs[key], f"{name}: {key.replace('_', ' ')}")
    return doc.write(out_dir("ch4_gantry", out))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
