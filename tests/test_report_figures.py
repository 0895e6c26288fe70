"""Every figure the report and plot functions make has labelled axes with units."""

import dataclasses
import re

from matplotlib.figure import Figure

from cmsoc.cases import control_case, maneuver_case, output_matrix, verify_case
from cmsoc.placement.search import run_search
from cmsoc.report import plots
from cmsoc.report.search_report import beam_figure, pareto_figure
from cmsoc.report.structure import mode_shape_figures, structure_figure

from helpers import with_search
from cmsoc.analysis import analysis

UNIT = re.compile(r"\[[^\]]+\]")
# dimensionless labels allowed without a bracketed unit (listed explicitly)
DIMENSIONLESS = ("rank by κ",)


def _check(fig: Figure, where: str) -> None:
    assert isinstance(fig, Figure) and getattr(fig.canvas, "manager", None) is None, f"{where}: made by pyplot"
    axes = [ax for ax in fig.axes if ax.get_visible()]
    assert axes, where
    for ax in axes:
        labels = [("x", ax.get_xlabel()), ("y", ax.get_ylabel())]
        if hasattr(ax, "get_zlabel"):
            labels.append(("z", ax.get_zlabel()))
        shared = ax.get_shared_x_axes().get_siblings(ax)
        for axis, text in labels:
            if axis == "x" and not text and len(shared) > 1:      # shared time axis: labelled on the bottom panel
                assert any(UNIT.search(a.get_xlabel()) for a in shared), f"{where}: no x label on shared axes"
                continue
            assert text, f"{where}: {axis} axis without a label ({ax.get_title()!r})"
            assert UNIT.search(text) or text.startswith(DIMENSIONLESS), f"{where}: {axis} label {text!r} has no unit"
    fig.canvas.draw() if hasattr(fig.canvas, "draw") else None


def test_control_and_verification_figures(frame):
    case = frame.case("case1")
    cc = control_case(frame, case)
    names, rows = output_matrix(frame, case)
    figs = plots.control_figures(cc, 0.5, names, rows, n_points=300)
    assert {"modal_variables", "modal_controls", "forces", "outputs"} <= set(figs)
    for k, f in figs.items():
        _check(f, f"control {k}")
    vc = verify_case(frame, frame.case("verify2"))
    for k, f in plots.verification_figures(vc).items():
        _check(f, f"verification {k}")


def test_verification_noise_is_reported_not_plotted(frame):
    vc = verify_case(frame, frame.case("verify2"))
    same = dataclasses.replace(vc, response=vc.control_response * (1 + 1e-15) + 1e-19)
    fig = plots.verification_figures(same)["verification_difference"]
    _check(fig, "verification difference (noise)")
    for ax in fig.axes:
        assert not ax.get_lines(), "rounding noise plotted as a curve"
        assert any("identical to rounding" in t.get_text() for t in ax.texts)
    real = plots.verification_figures(vc)["verification_difference"]
    assert all(ax.get_lines() for ax in real.axes)       # real differences are still drawn


def test_maneuver_figures_separate_units(gantry):
    mc = maneuver_case(gantry, sweep=True)
    figs = plots.maneuver_figures(mc)
    assert "sweep" in figs
    for k, f in figs.items():
        _check(f, f"maneuver {k}")
    sweep = figs["sweep"]
    ylabels = [ax.get_ylabel() for ax in sweep.axes]
    assert any("[N]" in y for y in ylabels) and any("[m]" in y for y in ylabels)
    assert not any("[N]" in y and "[m]" in y for y in ylabels)          # never both on one axis


def test_search_and_structure_figures(frame, beam, tmp_path):
    s = with_search(frame, actuators=(1, 3), top=3)
    r = run_search(s)
    for g in r.groups:
        _check(pareto_figure(g), f"pareto {g.key}")
        f = structure_figure(s.model, r.candidates[g.n_modes], g.best.actuators)
        _check(f, f"structure {g.key}")
        f.savefig(tmp_path / f"structure_{g.key}.png")
    named = [s.actuators[a] for a in ("F1", "F2")]
    figs = mode_shape_figures(s.model, analysis(s).modes_upto(3), 3, named)
    assert list(figs) == ["mode_1", "mode_2", "mode_3"]
    for k, f in figs.items():
        _check(f, k)
    rb = run_search(with_search(beam, top=2))
    for g in rb.groups:
        _check(pareto_figure(g), "beam pareto")
        if g.n_actuators == 1:
            _check(beam_figure(rb, g), "beam λ κ")
    for k, f in mode_shape_figures(beam.model, analysis(beam).modes_upto(2), 2).items():
        _check(f, f"beam {k}")


def test_structure_3d_mast(mast):
    from cmsoc.placement.candidates import build_candidates
    c = build_candidates(mast.model, analysis(mast).modes_upto(2), "members", mast.actuators, 2, mast.search)
    f = structure_figure(mast.model, c, ["C", "B"])
    _check(f, "mast structure")
    assert f.axes[0].name == "3d"
    figs = mode_shape_figures(mast.model, analysis(mast).modes_upto(2), 2, [mast.actuators["C"]])
    for k, fig in figs.items():
        _check(fig, f"mast {k}")


def test_fixed_layout_crops_like_bbox_tight(frame):
    """Saving through fixed_layout (the layout run once, the crop box measured once) gives the
    picture bbox_inches="tight" gives — nothing clipped, e.g. a title wider than the figure — and
    leaves the caller's figure as it was (layout engine, resolution)."""
    import io

    from PIL import Image

    from cmsoc.report.files import fixed_layout

    title = "Three-level plane frame (thesis Chapter 5), a title wider than the figure"

    def figure():
        return mode_shape_figures(frame.model, frame.modes, count=1, title=title)["mode_1"]

    def png(fig, **kw):
        buf = io.BytesIO()
        fig.savefig(buf, format="png", dpi=120, **kw)
        return Image.open(io.BytesIO(buf.getvalue())).size

    reference = png(figure(), bbox_inches="tight")
    fig = figure()
    engine, dpi = fig.get_layout_engine(), fig.dpi
    with fixed_layout(fig, 120) as crop:
        ours = png(fig, bbox_inches=crop)
    assert fig.get_layout_engine() is engine and fig.dpi == dpi
    assert abs(ours[0] - reference[0]) <= 2 and abs(ours[1] - reference[1]) <= 2, (ours, reference)
    assert ours[0] > 120 * fig.get_figwidth(), "the title reaches beyond the figure: the crop must include it"
