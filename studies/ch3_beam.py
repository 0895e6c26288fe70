"""Chapter 3, §3.2.2: λ and κ of one actuator on a simply supported beam (Figure 3-3)."""

from __future__ import annotations

import sys

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from _common import CONFIGS, out_dir
from cmsoc import thesis as th
from cmsoc.actuators import beam_position, modal_input_matrix
from cmsoc.config import load_study
from cmsoc.placement.search import run_search
from cmsoc.report.document import Document
from cmsoc.report.search_report import beam_figure, pareto_figure
from cmsoc.structural import structural_stage
from cmsoc.analysis import analysis


def run(out=None):
    study = load_study(CONFIGS / "beam.toml")
    beam = study.model
    s = beam.normalisation
    doc = Document("Chapter 3 — the simply supported beam of §3.2.2")
    doc.text("One transverse actuator at x attenuates the first two modes. §3.2.2 derives, with the "
             "unnormalised shapes sin(iπx/L), λ = 1/(2cos(πx/L)) and κ = 1/sin(πx/L). cmsoc uses mass-normalised "
             f"modes φ_i = s·sin(iπx/L), s = sqrt(2/(ρA L)) = {s:.4g} here: λ is unchanged, κ is divided by s.")
    rows = []
    for x in (0.25, 1 / 3, 0.4, 2 / 3, 0.75):
        r = structural_stage(modal_input_matrix(beam, analysis(study).modes, [beam_position(beam, "b", x)], 2))
        lam_t, kap_t = float(th.beam_rate_parameter(x)), float(th.beam_effort_parameter(x))
        rows.append((f"λ at x/L = {x:.4g}", lam_t, r.rate_parameter, "§3.2.2 closed form"))
        rows.append((f"κ·s at x/L = {x:.4g}", kap_t, r.effort_parameter * s, "mass normalisation factor s removed"))
    doc.heading("λ and κ against the closed forms")
    doc.comparison(rows)
    r = structural_stage(modal_input_matrix(beam, analysis(study).modes, [beam_position(beam, "mid", 0.5)], 2))
    doc.text(f"At the midpoint the actuator does not see mode 2: cmsoc reports λ undefined (null) with the "
             f"diagnostic “{r.diagnostic}”, and κ = {r.effort_parameter:.4g} (its minimum), as Figure 3-3 shows.")
    x = np.linspace(0.005, 0.995, 397)
    B = np.stack([np.sin(np.pi * x), np.sin(2 * np.pi * x)], axis=-1)
    fig, ax = plt.subplots(figsize=(7, 4.5), layout="tight")
    ax.plot(x, th.beam_rate_parameter(x), label="λ (thesis, closed form)")
    ax.plot(x, th.beam_effort_parameter(x), label="κ (thesis, unnormalised shapes)")
    from cmsoc.structural import effort_parameter, rate_parameter
    ax.plot(x[::12], rate_parameter(B[::12, :, None]), "o", ms=3, label="λ (cmsoc)")
    ax.plot(x[::12], effort_parameter(B[::12, :, None]), "s", ms=3, label="κ (cmsoc, same shapes)")
    ax.set_ylim(0, 5)
    ax.axhline(1, c="k", lw=0.5, ls=":")
    ax.set_xlabel("x / L")
    ax.legend()
    ax.grid(alpha=0.3)
    ax.set_title("Figure 3-3 reproduced")
    doc.figure("figure_3_3", fig, "λ and κ against x/L (Figure 3-3): thesis closed forms and cmsoc")
    result = run_search(study)
    g = result.groups[0]
    doc.heading("Placement search over 99 positions")
    doc.text(f"`cmsoc-place search configs/beam.toml`: best positions {', '.join(' '.join(r.actuators) for r in g.top[:4])}"
             f" (λ ≈ 1 at the third points, §3.2.2's recommendation); {g.n_degenerate} degenerate set (the midpoint).")
    doc.figure("beam_search", beam_figure(result, g), "λ and κ over the search grid (mass-normalised κ)")
    doc.figure("beam_pareto", pareto_figure(g), "Pareto front of λ vs κ")
    return doc.write(out_dir("ch3_beam", out))


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
