"""Chapter 5 and Appendix A: the three-level plane frame — modes, Table 5-1, Table 5-2."""

from __future__ import annotations

import sys

import numpy as np

from _common import CONFIGS, out_dir, row
from cmsoc import thesis as th
from cmsoc.actuators import modal_input_matrix
from cmsoc.cases import control_case, output_matrix, structural_case
from cmsoc.config import load_study
from cmsoc.report.document import Document
from cmsoc.report.plots import control_figures
from cmsoc.analysis import analysis


def run(out=None):
    study = load_study(CONFIGS / "frame.toml")
    m, modes = study.model, analysis(study).modes
    doc = Document("Chapter 5 — the three-level plane frame (with Appendix A)")
    doc.text("Model from the ANSYS input of Appendix C.7: 40 nodes, BEAM3-equivalent elements (5 per member), the "
             "rigid 1 kg top member as one stiff element, both base keypoints fixed; 114 free DOFs. Mode signs as in "
             "Appendix A (positive ux at nodes 27, 2, 2; mode 4 from (5.2)).")
    doc.heading("Modes (Appendix A (2.1), (2.4); §5.3)")
    rows = [row(f"ω{i + 1} [rad/s]", v, modes.omega[i]) for i, v in enumerate(th.FRAME_OMEGA)]
    rows.append(row("f4 [Hz]", th.FRAME_F4_HZ, modes.frequency_hz[3]))
    for dof, vals in th.FRAME_MODE_SHAPES_UX.items():
        ours = m.dof_vector(dof, dof) @ modes.shapes[:, :3]
        rows += [row(f"φ{i + 1} at {dof}", v, o) for i, (v, o) in enumerate(zip(vals, ours))]
    q0 = modes.shapes[:, :4] @ np.array(th.FRAME_ETA0)
    for dof, mm in th.FRAME_INITIAL_MM.items():
        rows.append(row(f"{dof} at t = 0 [mm]", mm, 1e3 * m.dof_vector(dof, dof) @ q0, "from η(0) of (5.1)"))
    doc.comparison(rows)

    doc.heading("Structural stage: Table 5-1 and case 1 in detail ((5.3)–(5.6), Appendix A)")
    rows = []
    for name, ref in th.TABLE_5_1.items():
        if name in th.FRAME_CASES_NOT_REPRODUCED and name != "case6":
            continue
        r = structural_case(study, study.case(name))
        rows.append(row(f"{name} λ", ref.lam, r.rate_parameter, r.diagnostic or ""))
        rows.append(row(f"{name} κ", ref.kappa, r.effort_parameter, "" if r.effort_parameter else (r.diagnostic or "")))
    r1 = structural_case(study, study.case("case1"))
    rows += [row(f"case 1 B̂_{i + 1}", v, r1.B_hat[i, 0]) for i, v in enumerate(th.FRAME_CASE1_B_HAT)]
    rows += [row(f"case 1 Ā_{i + 1}{j + 1}", v, r1.A_bar[i, j]) for (i, j), v in th.FRAME_CASE1_A_BAR.items()]
    rows.append(row("case 1 B̄a", th.FRAME_CASE1_B_A_BAR, r1.B_a_bar[0, 0]))
    doc.comparison(rows)
    doc.text("Case 5 (actuator F4) is not reproduced: " + th.FRAME_CASES_NOT_REPRODUCED["case5"] + ".")

    doc.heading("Control stage: Table 5-2 ((5.9), (5.10), Appendix A (3.24)–(3.76))")
    rows = []
    results = {}
    for name, ref in th.TABLE_5_2.items():
        if name == "case5":
            continue
        r = control_case(study, study.case(name))
        results[name] = r
        if r.law is None:
            rows.append((f"{name}", None, None, f"no solution: {r.diagnostic}"))
            continue
        for p, a, b in zip(r.poles, ref.alpha, ref.beta):
            rows.append(row(f"{name} α{p.mode}", a, p.alpha))
            rows.append(row(f"{name} β{p.mode}", b, p.beta))
        rows.append(row(f"{name} t_ef [s]", ref.t_ef, r.t_ef, "3.5/α_min"))
        for act, pk, f in zip(r.structural.actuators, ref.peak_forces, r.peak_forces):
            rows.append(row(f"{name} peak |{act}| [N]", pk, f, "ours located by a refined search"))
    r = results["case1"]
    rows += [row(f"case 1 modal gain g_d{i + 1}", v, r.law.gd[0, i]) for i, v in enumerate(th.FRAME_CASE1_GD)]
    rows += [row(f"case 1 modal gain g_v{i + 1}", v, r.law.gv[0, i]) for i, v in enumerate(th.FRAME_CASE1_GV)]
    doc.comparison(rows)
    doc.text("Routes (a) (the thesis' operator E_p(D)) and (b) (Riccati in an orthonormal basis of range(B̂)) agree "
             "on every case's poles to " + f"{max(x.route_agreement or 0 for x in results.values() if x.law):.0e}.")
    for name, caption in (("case1", "Figure 5-3 (case 1)"), ("case2", "Figure 5-4b (case 2)"),
                          ("case3", "Figure 5-4c (case 3)"), ("case4", "Figure 5-5 (case 4)"),
                          ("case7", "Figure 5-8 (case 7)")):
        c = study.case(name)
        names, rows_ = output_matrix(study, c)
        figs = control_figures(results[name], c.control.t_end or 0.6, names, rows_)
        keys = ("modal_variables", "modal_controls", "forces", "outputs") if name == "case1" else ("forces", "outputs")
        for k in keys:
            doc.figure(f"{name}_{k}", figs[k], f"{caption}: {k.replace('_', ' ')}")
    return doc.write(out_dir("ch5_frame", out))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
