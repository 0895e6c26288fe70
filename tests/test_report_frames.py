"""Tidy frames of a search (every checked set, feasible or not, the same rows and numbers as
ranking.csv), the report's helpers (infeasible sets grouped by reason, what governs) and the
figures' work estimated before drawing."""

import json
import math
import re

import numpy as np
import pandas as pd
import pytest

from cmsoc.errors import InputError
from cmsoc.placement.result import governs
from cmsoc.report.search_view import SearchView, infeasible_reasons, reason_of
from cmsoc.report.structure import FIGURE_MAX_SEGMENTS, drawing_work


def _same(a, b) -> bool:
    if a is None or (isinstance(a, float) and math.isnan(a)) or a is pd.NA:
        return b is None or (isinstance(b, float) and math.isnan(b)) or b is pd.NA
    if isinstance(a, float) or isinstance(b, float):
        return float(a) == pytest.approx(float(b), rel=1e-12, abs=0.0)
    return a == b


def test_frame_rows_equal_ranking_csv(mast_report):
    """The mast search has feasible and infeasible checked sets: to_frame() has every one of them, in
    ranking.csv's order, with the same numbers (the CSV read back)."""
    study, result, folder = mast_report
    df = result.to_frame()
    csv = pd.read_csv(folder / "ranking.csv")
    checked = csv[csv["kind"].isin(["top", "infeasible"])].reset_index(drop=True)
    assert set(df["kind"]) == {"top", "infeasible"} and df["feasible"].any() and not df["feasible"].all()
    assert len(df) == len(checked) == sum(len(g.top) + len(g.infeasible) for g in result.groups)
    assert [" ".join(a) for a in df["actuators"]] == list(checked["actuators"])
    for col in ("n_modes", "n_actuators", "kind", "rank", "lambda", "kappa", "score", "t_ef", "slowest_mode", "cost",
                "feasible", "peak_force", "stroke", "largest_utilisation", "governs"):
        for a, b in zip(df[col], checked[col]):
            assert _same(None if a is pd.NA else a, None if (isinstance(b, float) and math.isnan(b)) else b), (col, a, b)
    for a, b in zip(df["violations"], checked["violations"]):
        assert "; ".join(a) == ("" if isinstance(b, float) else b)
    for a, b in zip(df["peak_forces"], checked["peak_forces_N"]):
        assert a == pytest.approx(json.loads(b), rel=1e-12)
    for a, b in zip(df["strokes"], checked["stroke_m"]):
        assert a == pytest.approx(json.loads(b), rel=1e-12)
    # the old use: the best ranked set first
    top = df.iloc[0]
    assert top["rank"] == 1 and list(top["actuators"]) == list(result.groups[0].top[0].actuators)
    bad = df[~df["feasible"]]
    assert (bad["largest_utilisation"] > 1).all() and all(bad["violations"].map(len) > 0)
    assert set(bad["governs"]) <= {"force", "stroke", "settling_time", "spillover", "no solution"}
    sets = result.to_frame(kind="sets")
    assert len(sets) == sum(len(g.sample.sets) for g in result.groups if g.sample is not None) > 0
    assert {"actuators", "lambda", "kappa", "score", "degenerate"} <= set(sets.columns)
    with pytest.raises(InputError, match="kind"):
        result.to_frame(kind="everything")


def test_infeasible_reasons_grouped_once():
    rows = [{"actuators": ["a"], "violations": ["peak force 1474 N of a exceeds its member capacity 1266 N"]},
            {"actuators": ["b"], "violations": ["peak force 2000 N of b exceeds its member capacity 1266 N",
                                                 "stroke 0.0003 m of b exceeds 0.0002 m"]},
            {"actuators": ["c"], "violations": ["peak force 1780 N of c exceeds its member capacity 1266 N"]},
            {"actuators": ["d"], "violations": ["spillover: the sensor loop is unstable on the 6-mode model "
                                                "(max Re λ = 0.3 s⁻¹)"]}]
    got = infeasible_reasons(rows)
    assert [(k, [r["actuators"][0] for r in v]) for k, v in got] == [
        ("peak force above the member's capacity", ["a", "c"]),
        ("peak force above the member's capacity and stroke above the limit", ["b"]),
        ("spillover: the sensor loop is unstable", ["d"])]
    assert reason_of("something 12.5 N odd") == "something # N odd"
    assert governs({"utilisation": {"force": 1.2, "stroke": 0.4, "capacity": 2.0}, "violations": ["x"]}) == "force"
    assert governs({"utilisation": {"force": 0.5}, "violations": ["spillover: the sensor loop is unstable"]}) \
        == "spillover"
    assert governs({"utilisation": {}, "violations": ["no control-stage solution"]}) == "no solution"
    assert governs({}) is None


def test_drawing_work_refused_before_drawing():
    """A figure's work is estimated from its coordinates and element count; a hopeless one is refused
    with the number, naming the field (enormous coordinates: issue 34's 10-minute plots)."""
    x = np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]])
    assert drawing_work(x, 3) == 3
    with pytest.raises(InputError, match="model: .*1e-150"):
        drawing_work(x * 1e-150 + 1e150 * 0 + np.array([1e150, 0.0]), 3)
    with pytest.raises(InputError, match=f"{FIGURE_MAX_SEGMENTS + 1:,} lines"):
        drawing_work(x, FIGURE_MAX_SEGMENTS + 1)
    with pytest.raises(InputError, match="not finite"):
        drawing_work(np.array([[0.0, np.inf]]), 1)
    with pytest.raises(InputError, match="plots"):
        drawing_work(x + np.array([1e150, 0.0]), 3, field="plots")


def test_view_ranking_has_governs(mast_report):
    study, result, folder = mast_report
    table = SearchView.build(result, study.model, study.actuators).ranking_table()
    assert "governs" in table.columns and table["governs"].notna().any()


def test_ranking_csv_is_what_pandas_writes(mast_report):
    """ranking.csv is written without pandas, byte for byte as ``to_csv(index=False)`` of the frame."""
    study, result, folder = mast_report
    view = SearchView.build(result, study.model, study.actuators)
    with np.printoptions(legacy=False):        # pandas writes numpy floats by str(), which a legacy mode shortens
        assert view.ranking_csv() == view.ranking_table().to_csv(index=False)
    assert (folder / "ranking.csv").read_text() == view.ranking_csv()


def test_response_figure_follows_the_load(frame, tmp_path):
    """report.html draws the chosen set's control-stage responses (forces in kN, η against t over 1.5·t_ef) per
    group: under load = "case" from the case's state; under load = "envelope" from the reference case's state,
    said in the title; without a reference case, a note in its place."""
    from cmsoc.placement.search import run_search
    from cmsoc.report.interactive import RESPONSE_SAMPLES, RESPONSE_SPAN
    from cmsoc.report.search_report import write_search_report

    from helpers import with_search

    def figures(study, name):
        result = run_search(study)
        write_search_report(result, tmp_path / name, study=study)
        page = (tmp_path / name / "report.html").read_text(encoding="utf-8")
        figs = [json.loads(m) for m in re.findall(
            r'data-figure="response"[^>]*></div><script type="application/json" class="cmsoc-figure-data">(.*?)</script>',
            page, re.S)]
        return result, page, figs

    base = with_search(frame, modes=(3,), actuators=(2,), top=2)
    result, _, figs = figures(base, "case")
    g = result.groups[0]
    cc = g.chosen.control
    assert len(figs) == 1
    fig = figs[0]
    assert len(fig["data"]) == g.n_actuators + g.n_modes
    t = np.asarray(fig["data"][0]["x"])
    assert len(t) <= RESPONSE_SAMPLES[1] and math.isclose(t[-1], RESPONSE_SPAN * cc.t_ef, rel_tol=1e-5)
    forces = -cc.states(t) @ cc.law.gains.T / 1e3
    err = np.abs(np.asarray(fig["data"][0]["y"]) - forces[:, 0]).max()
    assert err <= 1e-3 * np.abs(forces[:, 0]).max(), err
    assert all("kN" in d["hovertemplate"] for d in fig["data"][:g.n_actuators])
    assert all("m·√kg" in d["hovertemplate"] for d in fig["data"][g.n_actuators:])
    assert "its initial state" in fig["layout"]["title"]["text"]

    energy = 0.5 * float(cc.x0 @ cc.x0)
    _, _, figs = figures(with_search(base, load="envelope", energy=energy), "envelope")
    assert len(figs) == 1 and f"{base.search.case}'s initial state" in figs[0]["layout"]["title"]["text"]
    assert "envelope" in figs[0]["layout"]["title"]["text"]

    _, page, figs = figures(with_search(base, load="envelope", energy=energy, case=None), "no-case")
    assert figs == [] and "No response figure" in page
