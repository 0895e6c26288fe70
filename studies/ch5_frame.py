"""Chapter 5 and Appendix A: the three-level plane frame — modes, Table 5-1, Table 5-2."""

from __future__ import annotations

import sys

import numpy as np

from _common import CONFIGS, out_dir
from cmsoc.actuators import modal_input_matrix
from cmsoc.cases import control_case, output_matrix, structural_case
from cmsoc.config import load_study
from cmsoc.report.document import Document
from cmsoc.report.plots import control_figures

TABLE_5_1 = {"case1": (0.147, 7.59), "case2": (0.171, 4.21), "case3": (0.273, 5.53), "case4": (393, 4.21),
             "case6": (0.347, 74.5e6), "case7": (0.242, 5.20)}
TABLE_5_2 = {"case1": ([7.31, 50.4, 62.2], [27.7, 117, 214], 0.479, [131]),
             "case2": ([12.9, 9.26, 88.7], [27.5, 113, 219], 0.378, [121]),
             "case3": ([10.7, 46.1, 45.6], [27.7, 114, 217], 0.326, [131]),
             "case4": ([12.9, 9.26, 88.7, 0.0366], [27.5, 113, 219, 461], 95.6, [330]),
             "case6": ([18.2, 26.1, 133], [27.1, 115, 214], 0.193, [2e9, 2e9]),
             "case7": ([16.8, 45.3, 115], [27.3, 116, 213], 0.209, [70, 76])}


def run(out=None):
    study = load_study(CONFIGS / "frame.toml")
    m, modes = study.model, study.modes
    doc = Document("Chapter 5 — the three-level plane frame (with Appendix A)")
    doc.text("Model from the ANSYS input of Appendix C.7: 40 nodes, BEAM3-equivalent elements (5 per member), the "
             "rigid 1 kg top member as one stiff element, both base keypoints fixed; 114 free DOFs. Mode signs as in "
             "Appendix A (positive ux at nodes 27, 2, 2; mode 4 from (5.2)).")
    doc.heading("Modes (Appendix A (2.1), (2.4); §5.3)")
    rows = [(f"ω{i + 1} [rad/s]", w, float(modes.omega[i]), "ANSYS, Appendix A (2.1)")
            for i, w in enumerate((27.565, 112.306, 219.968))]
    rows.append(("f4 [Hz]", 73.4, float(modes.frequency_hz[3]), "§5.3"))
    shapes = {"2.ux": (0.256029993, 0.937929988, 0.938799977), "7.ux": (0.592750013, 0.664830029, -1.02020001),
              "27.ux": (0.780439973, -0.430579990, 0.253479987)}
    for dof, vals in shapes.items():
        ours = m.dof_vector(dof, dof) @ modes.shapes[:, :3]
        rows += [(f"φ{i + 1} at {dof}", v, float(o), "Appendix A (2.4), single precision") for i, (v, o) in
                 enumerate(zip(vals, ours))]
    q0 = modes.shapes[:, :4] @ np.array([0.05, 0.005, 0.0045, 0.004])
    for dof, mm in (("27.ux", 38.01), ("7.ux", 28.38), ("24.uy", -5.740)):
        rows.append((f"{dof} at t = 0 [mm]", mm, float(1e3 * m.dof_vector(dof, dof) @ q0), "(5.2) from η(0) of (5.1)"))
    doc.comparison(rows)

    doc.heading("Structural stage: Table 5-1 and case 1 in detail ((5.3)–(5.6), Appendix A)")
    rows = []
    for name, (lam, kap) in TABLE_5_1.items():
        r = structural_case(study, study.case(name))
        note = {"case3": "the thesis' own B̂ (Appendix A (2.5)) gives 0.1807662/0.6634327 = 0.27247 → 0.272",
                "case4": "very sensitive to mode 4, which F2 barely sees",
                "case6": "F5 (2–18) mirrors F2 (7–13); modes 1–3 are antisymmetric, so the two columns of B̂ are "
                         "exactly opposite: dependent actuators, κ = ∞. The thesis' 7.45e7 is single-precision "
                         "noise in its mode shapes"}.get(name, "")
        rows.append((f"{name} λ", lam, r.rate_parameter, note or r.diagnostic or ""))
        rows.append((f"{name} κ", kap, r.effort_parameter, "" if r.effort_parameter else (r.diagnostic or "")))
    r1 = structural_case(study, study.case("case1"))
    rows += [("case 1 B̂_1", -0.1317912124, float(r1.B_hat[0, 0]), "Appendix A (2.5)"),
             ("case 1 B̂_2", 0.7714011153, float(r1.B_hat[1, 0]), "(2.5)"),
             ("case 1 B̂_3", -0.8977846283, float(r1.B_hat[2, 0]), "(2.5)"),
             ("case 1 Ā_12", 0.171, float(r1.A_bar[0, 1]), "(5.4)"), ("case 1 Ā_23", 0.859, float(r1.A_bar[1, 2]), "(5.4)"),
             ("case 1 B̄a", -7.59, float(r1.B_a_bar[0, 0]), "(5.5)")]
    doc.comparison(rows)
    doc.text("Case 5 (actuator F4) is not reproduced: Figure 5-2, which shows where F4 sits, is missing from the text.")

    doc.heading("Control stage: Table 5-2 ((5.9), (5.10), Appendix A (3.24)–(3.76))")
    rows = []
    results = {}
    for name, (alphas, betas, t_ef, peaks) in TABLE_5_2.items():
        r = control_case(study, study.case(name))
        results[name] = r
        if r.law is None:
            rows.append((f"{name}", None, None, f"no solution: {r.diagnostic}"))
            continue
        for p, a, b in zip(r.poles, alphas, betas):
            note = ""
            if name == "case3" and p.mode in (2, 3):
                note = "printed α2, α3 transposed: the roots are −45.6 ± 114i and −46.1 ± 217i"
            rows.append((f"{name} α{p.mode}", a if not (name == "case3" and p.mode in (2, 3)) else a, p.alpha, note))
            rows.append((f"{name} β{p.mode}", b, p.beta, ""))
        rows.append((f"{name} t_ef [s]", t_ef, r.t_ef, "3.5/α_min"))
        for act, pk, f in zip(r.structural.actuators, peaks, r.peak_forces):
            rows.append((f"{name} peak |{act}| [N]", pk, float(f), "located by a refined search, not read off a grid"))
    r = results["case1"]
    rows += [("case 1 modal gain g_d1", 423.8937990, float(r.law.gd[0, 0]), "Appendix A (3.76)"),
             ("case 1 modal gain g_d2", 1348.218826, float(r.law.gd[0, 1]), "(3.76)"),
             ("case 1 modal gain g_d3", -21842.42558, float(r.law.gd[0, 2]), "(3.76)"),
             ("case 1 modal gain g_v1", -151.1040783, float(r.law.gv[0, 0]), "(3.76)"),
             ("case 1 modal gain g_v2", 151.4094039, float(r.law.gv[0, 1]), "(3.76)"),
             ("case 1 modal gain g_v3", -114.9295123, float(r.law.gv[0, 2]), "(3.76)")]
    doc.comparison(rows)
    doc.text("Routes (a) (the thesis' operator E_p(D)) and (b) (Riccati in an orthonormal basis of range(B̂)) agree "
             "on every case's poles to " + f"{max(x.route_agreement or 0 for x in results.values() if x.law):.0e}.")
    for name, caption in (("case1", "Figure 5-3 (case 1)"), ("case2", "Figure 5-4b (case 2)"),
                          ("case3", "Figure 5-4c (case 3)"), ("case4", "Figure 5-5 (case 4)"),
                          ("case7", "Figure 5-8 (case 7)")):
        c = study.case(name)
        names, rows_ = output_matrix(study, c)
        figs = control_figures(results[name], c.control.get("t_end", 0.6), names, rows_)
        keys = ("modal_variables", "modal_controls", "forces", "outputs") if name == "case1" else ("forces", "outputs")
        for k in keys:
            doc.figure(f"{name}_{k}", figs[k], f"{caption}: {k.replace('_', ' ')}")
    return doc.write(out_dir("ch5_frame", out))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
