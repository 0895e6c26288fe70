"""Chapter 6: the mast — frequencies, Tables 6-1 to 6-3, tip trajectories, the headline search."""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from _common import CONFIGS, out_dir, row
from cmsoc import thesis as th
from cmsoc.cases import control_case, output_matrix, structural_case
from cmsoc.config import load_study
from cmsoc.modal import strain_energy_percent
from cmsoc.placement.search import run_search
from cmsoc.report.document import Document
from cmsoc.report.search_report import pareto_figure
from cmsoc.analysis import analysis


def run(out=None):
    study = load_study(CONFIGS / "mast.toml")
    m = study.model
    modes = analysis(study).modes
    doc = Document("Chapter 6 — the mast")
    doc.text("configs/mast.toml: 141 members of 4 mm steel rod (2 elements each), three chords on an isosceles "
             "triangle (140 mm base along y, 100 mm height), twelve 140 mm bays and two 70 mm half-bays, a rigid "
             "162 × 15 mm steel plate (point mass at p, rigid links to the top chord nodes), fixed base. The thesis "
             "does not give the bracing: battens at every level, X-bracing in every other full bay and one diagonal "
             "per face elsewhere (documented in the config). Everything that depends on the bracing differs from "
             "the thesis for that reason; the comparison below says where. Weights a = b = 1 and effort c = 10 in "
             "the convention of (2.8) (the thesis' program's c = 0.1, Appendix A computes R = 1/(cω²)).")
    doc.heading("Frequencies (§6.1)")
    doc.comparison([row(f"ω{i + 1} [rad/s], {kind}", th.MAST_OMEGA[i], modes.omega[i])
                    for i, kind in enumerate(("xz bending", "yz bending", "torsion"))])
    eta0 = np.array(th.MAST_ETA0)
    q0 = modes.shapes[:, :3] @ eta0
    tip = {d: float(m.dof_vector(f"p.{d}", d) @ q0) for d in ("ux", "uy", "rz")}
    ref = th.MAST_TIP_INITIAL
    doc.comparison([row("p: x displacement at t = 0 [mm]", ref["ux_mm"], 1e3 * tip["ux"]),
                    row("p: y displacement at t = 0 [mm]", ref["uy_mm"], 1e3 * tip["uy"]),
                    row("p: rotation about z at t = 0 [deg]", ref["rz_deg"], np.degrees(tip["rz"]))])

    doc.heading("Strain energy in members A–E (Table 6-2)")
    groups = {n: m.mesh.line_between(*study.actuators[n].nodes).elements for n in "ABCDE"}
    se = strain_energy_percent(m, modes, groups)
    rows = []
    for n, ref in th.TABLE_6_2.items():
        for i in range(3):
            rows.append(row(f"{n}, mode {i + 1} [%]", ref[i], se[n][i]))
    doc.comparison(rows)
    doc.text("The pattern the text relies on holds: B carries the largest share of mode 1 and almost none of "
             "mode 2 (it lies on the neutral axis of the yz bending), A and C carry mode 2, D and E mode 3.")

    doc.heading("Structural stage (Table 6-1)")
    rows = []
    for name, ref in th.TABLE_6_1.items():
        r = structural_case(study, study.case(name))
        if ref.lam is not None:
            rows.append(row(f"{name} λ", ref.lam, r.rate_parameter))
        rows.append(row(f"{name} κ", ref.kappa, r.effort_parameter))
    doc.comparison(rows)

    doc.heading("Control stage (Table 6-3)")
    rows = []
    results = {}
    for name, ref in th.TABLE_6_3.items():
        r = control_case(study, study.case(name))
        results[name] = r
        for p, a, b in zip(r.poles, ref.alpha, ref.beta):
            note = ""
            if name in ("case1", "case2"):
                note = "fully actuated: α = 0.2223 ω for a = b = 1, c = 10; ours follows our ω"
            rows.append(row(f"{name} α{p.mode}", a, p.alpha, note))
            rows.append(row(f"{name} β{p.mode}", b, p.beta))
        rows.append(row(f"{name} t_ef [s]", ref.t_ef, r.t_ef))
        for act, pk, f in zip(r.structural.actuators, ref.peak_forces, r.peak_forces):
            rows.append(row(f"{name} peak |F_{act}| [kN]", pk, float(f) / 1e3))
    doc.comparison(rows)
    doc.text("Cases 1 and 2 give identical motion (fully actuated: the poles depend on ω and the weights only) "
             "with forces an order of magnitude larger for D and E (κ), case 4 attenuates mode 2 slowly "
             "(B on its neutral axis), as §6.3 describes.")
    for name in ("case1", "case2", "case3", "case4", "case5", "case6", "case7"):
        r = results[name]
        t = np.linspace(0, 0.4, 2000)
        names, rows_ = output_matrix(study, study.case(name))
        q = r.states(t) @ rows_.T
        fig, axes = plt.subplots(1, 3, figsize=(12, 3.6), layout="tight")
        F = r.forces(t)
        for j, a in enumerate(r.structural.actuators):
            axes[0].plot(t, F[:, j] / 1e3, label=f"F_{a}")
        axes[0].set_xlabel("t [s]")
        axes[0].set_ylabel("force [kN]")
        axes[0].legend()
        axes[1].plot(t, 1e3 * q[:, names.index("p.ux")], label="d_x^p")
        axes[1].plot(t, 1e3 * q[:, names.index("p.uy")], label="d_y^p")
        axes[1].set_xlabel("t [s]")
        axes[1].set_ylabel("[mm]")
        axes[1].legend()
        axes[2].plot(1e3 * q[:, names.index("p.ux")], 1e3 * q[:, names.index("p.uy")])
        axes[2].set_xlabel("x [mm]")
        axes[2].set_ylabel("y [mm]")
        axes[2].set_aspect("equal", adjustable="datalim")
        for ax in axes:
            ax.grid(alpha=0.3)
        fig.suptitle(f"{name}: forces, tip deflections, path of p in the xy-plane (cf. Figures 6-2 to 6-8)")
        doc.figure(f"{name}_tip", fig, f"{name} (cf. Figures 6-2 to 6-8)")

    doc.heading("Headline search: cmsoc-place search configs/mast.toml")
    result = run_search(study)
    rows = []
    for g in result.groups:
        best, chosen = g.best, g.chosen
        dec = g.decision
        answer = (f"{' '.join(chosen.actuators)} ({max(chosen.check.peak_forces):.4g} N, "
                  f"{100 * chosen.check.utilisation.get('force', float('nan')):.0f} % of capacity)"
                  if dec.recommended is not None else
                  f"none within capacity; closest {' '.join(chosen.actuators)} "
                  f"({100 * chosen.check.worst:.0f} % of capacity)" if chosen is not None else "–")
        rows.append([f"n_m = {g.n_modes}, n_a = {g.n_actuators}", f"{g.n_evaluated:,}", " ".join(best.actuators),
                     best.lam, best.kappa, answer,
                     "; ".join(f"{name}: {' '.join(r.actuators)} rank {r.rank or '>' + str(len(g.top))}"
                               for name, r in g.reference) or "–"])
    doc.table(["group", "sets", "best set by score", "λ", "κ", "recommended within member capacity (case 6's state)",
               "thesis cases in this group (rank by score)"], rows)
    doc.text("The shipped search holds every checked set's peak forces (under case 6's initial state) against the "
             "capacity of the member each actuator replaces — min(σ_y·A, π²EI/L²) of the 4 mm rods, 1266 N for a "
             "0.14 m bay member (Euler), 2953 N squash load: the recommended set is the best by score within it; "
             "where none of the checked sets is, the closest is named with its utilisation.")
    g22 = next(g for g in result.groups if (g.n_modes, g.n_actuators) == (2, 2))
    ab = next((r for name, r in g22.reference if set(r.actuators) == {"A", "B"}), None)
    doc.text("For two actuators and two modes the thesis (and the experiment of ref. [1]) use A and B. The search "
             f"ranks {' and '.join(g22.best.actuators)} first (κ = {g22.best.kappa:.4g}) and A, B "
             f"{'at rank ' + str(ab.rank) if ab and ab.rank else 'lower'} (κ = {ab.kappa:.4g}): with two modes and "
             "two actuators the system is fully actuated, so every set gives the same motion and only the forces "
             "(κ) differ; in our bracing the diagonals' senses make the two base chords unequal, and chord C "
             "carries more of modes 1 and 2 than A (Table 6-2 above), so C with B needs slightly smaller forces. "
             "In the thesis' mast A and C are near mirror images and A, B is as good as C, B.")
    g32 = next(g for g in result.groups if (g.n_modes, g.n_actuators) == (3, 2))
    ab3 = next((r for name, r in g32.reference if set(r.actuators) == {"A", "B"}), None)
    doc.text(f"With three modes and two actuators (case 6) the search again puts {' and '.join(g32.best.actuators)} "
             f"first (λ = {g32.best.lam:.3g}, κ = {g32.best.kappa:.4g}); A, B (case 6: λ = {ab3.lam:.3g}, "
             f"κ = {ab3.kappa:.4g}) is rank {ab3.rank if ab3 and ab3.rank else '> ' + str(len(g32.top))}. The ranking "
             "score |ln λ| + ln κ weighs the two; the top sets' control-stage t_ef and forces are in the search "
             "report (reports/mast/).")
    doc.figure("pareto_nm3_na1", pareto_figure(next(g for g in result.groups
                                                     if (g.n_modes, g.n_actuators) == (3, 1))),
               "λ vs κ, one actuator, three modes")
    return doc.write(out_dir("ch6_mast", out))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
