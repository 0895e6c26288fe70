"""Appendix C and §5.4: the verification stage on the frame (F2, two modes)."""

from __future__ import annotations

import dataclasses
import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from _common import CONFIGS, out_dir, row
from cmsoc import thesis as th
from cmsoc.cases import control_case, verify_case
from cmsoc.config import load_study
from cmsoc.report.document import Document
from cmsoc.report.plots import verification_figures


def run(out=None):
    study = load_study(CONFIGS / "frame.toml")
    v2 = study.case("verify2")
    appc = dataclasses.replace(v2, name="appC", initial_modal=th.APPC_ETA0)
    doc = Document("Appendix C and §5.4 — verification of the frame's control forces")
    doc.text("The control stage's force F2(t) (actuator between nodes 7 and 13, two modes) applied to the FE model. "
             "cmsoc integrates the modal equations exactly (closed form for the control stage's exponential force, "
             "exact linear-load propagators for a sampled force) and the full model by Newmark; the initial state "
             "is set exactly (q0 = Φη0), so none of ANSYS' initialising load steps are needed.")
    cc = control_case(study, appc)
    ours = cc.forces(th.APPC_FORCE_DT * np.arange(len(th.APPC_FORCE_SAMPLES)))[:, 0]
    doc.heading(f"Figure C-3: the sampled actuator force, η(0) = {th.APPC_ETA0}")
    doc.comparison([row(f"F_act({k}e-4 s) [N]", v, o) for k, (v, o) in enumerate(zip(th.APPC_FORCE_SAMPLES, ours))])

    doc.heading("§5.4: two modes reproduce the control stage; four modes show spillover into mode 3")
    r2 = verify_case(study, v2, modes=2, outputs=["7.ux", "38.uy"])
    r4 = verify_case(study, v2, modes=4, outputs=["7.ux", "38.uy"])
    (m3, f3, a3), (m4, f4, a4) = r4.residual_modes
    doc.comparison([
        ("max |Δd_x^7| / max |d_x^7|, 2-mode model", None, r2.max_rel_error, "Figure 5-10: indistinguishable"),
        row("residual vibration frequency [Hz]", th.APPC_RESIDUAL_HZ, f3, "mode 3"),
        ("mode 4 amplitude / mode 3 amplitude", None, a4 / a3, "Figure 5-11: mode 4 not excited"),
    ])
    for key, fig in verification_figures(r4).items():
        doc.figure(f"verify_4modes_{key}", fig, "Figures 5-11 / C-6: four-mode model vs the control stage (and no control)")

    doc.heading("Figure C-4: load steps")
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="tight")
    rows = []
    for h in (1e-3, 5e-4, 1e-4):
        r = verify_case(study, appc, modes=2, outputs=["7.ux"], load_step=h)
        e = np.abs(r.response - r.control_response)[:, 0]
        ax.semilogy(r.times[1:], e[1:] + 1e-16, label=f"load step {h:g} s")
        rows.append([f"{h:g}", float(e[r.times <= 0.03].max()), float(e[r.times >= 0.2].max()), float(e.max())])
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|d_x^7(sampled) − d_x^7(exact)| [m]")
    ax.legend()
    ax.grid(alpha=0.3, which="both")
    doc.table(["load step [s]", "max error, t ≤ 0.03 s [m]", "max error, t ≥ 0.2 s [m]", "max error [m]"], rows)
    doc.text("As in Figure C-4, the error of the piecewise-linear (sampled) force grows with the load step and with "
             "time; here it is the only error, because the integration itself is exact.")
    doc.figure("figure_c4", fig, "Error of the sampled force against the exact response (cf. Figure C-4)")

    doc.heading("Figure C-7: four modes vs the full model")
    full = verify_case(study, appc, modes=study.model.n_dof, outputs=["7.ux", "38.uy"])
    m4_ = verify_case(study, appc, modes=4, outputs=["7.ux", "38.uy"])
    nm = verify_case(study, appc, modes=4, method="newmark", outputs=["7.ux", "38.uy"], dt=1e-4)
    d = lambda a, b, j: float(np.abs(a.response[:, j] - b.response[:, j]).max())
    doc.comparison([
        row("max |4 modes − full (all 114 modes, exact)|, d_x^7 [m]", th.APPC_FOUR_MODES_VS_FULL, d(m4_, full, 0),
            "tests/test_verify.py checks the mode-acceleration correction"),
        ("max |4 modes − full|, d_y^38 [m]", None, d(m4_, full, 1), "Figure C-7b: higher modes visible"),
        ("max |Newmark (Δt = 1e-4 s) − full exact|, d_x^7 [m]", None, d(nm, full, 0),
         "Newmark's own error; it falls as Δt² (tests/test_verify.py)"),
    ])
    fig, axes = plt.subplots(2, 1, figsize=(7, 5), sharex=True, layout="tight")
    for j, ax in enumerate(axes):
        ax.plot(full.times, full.response[:, j], label="full model (exact, 114 modes)")
        ax.plot(m4_.times, m4_.response[:, j], "--", label="4 modes")
        ax.plot(nm.times, nm.response[:, j], ":", label="Newmark, full model")
        ax.set_ylabel(["d_x^7", "d_y^38"][j])
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8)
    axes[1].set_xlabel("t [s]")
    doc.figure("figure_c7", fig, "Four-mode superposition and the full model (cf. Figure C-7)")

    doc.heading("Closed loop through sensors (beyond the thesis)")
    sp = verify_case(study, study.case("spill2"), modes=4, outputs=["7.ux"])
    mode, alpha, beta = sp.closed_loop.least_damped_residual
    doc.text(f"Case spill2 feeds the two-mode gains back through position and velocity sensors at 27.ux and 7.ux "
             f"(G of (A.7)). On the two-mode model the loop is the control stage's; with four modes, observation "
             f"and control spillover move mode {mode}'s pole to Re = {-alpha:+.3g} s⁻¹ (β = {beta:.4g} rad/s): "
             f"unstable without passive damping. Collocated rate feedback through the actuator's own elongation "
             f"stays stable (tests/test_verify.py).")
    return doc.write(out_dir("appC_verification", out))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
