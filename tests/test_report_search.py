"""The search report as a design decision: summary first, where the actuators go,
per-group tables with units, locations and lengths in JSON and CSV."""

import json

import numpy as np
import pandas as pd
import pytest

from cmsoc.placement.search import run_search
from cmsoc.report.search_report import FULLY_ACTUATED, search_dict, summary_rows, write_search_report, group_geometry

from helpers import with_search


@pytest.mark.slow
def test_summary_first_with_units(mast_report):
    study, result, folder = mast_report
    md = (folder / "report.md").read_text()
    lines = md.splitlines()
    assert lines[2] == "## Decision summary"
    assert lines[4].startswith("| modes n_m | actuators n_a | recommended set | where: member ends")
    for unit in ("length [m]", "t_ef [s]", "peak force per actuator [kN]", "stroke per actuator [mm]", "governs"):
        assert unit in lines[4]                                  # units for reading (the CSV and JSON stay SI)
    assert md.index("## Decision summary") < md.index("## 2 modes, 1 actuator")
    row = lines[6].split(" | ")
    assert row[0] == "| 2" and row[1] == "1"                     # integers as integers
    assert "% of the limit 1.5 kN" in lines[6]                               # against the force limit
    assert FULLY_ACTUATED in md
    for raw in ("abs_log_lambda", "abs log lambda", "log_kappa", "score_vs_cost", "proven_optimal", "peak_force,"):
        assert raw not in md
    html = (folder / "report.html").read_text()
    assert html.index('<table id="summary">') < html.index("<table>")
    for name in ("structure_nm2_na1.png", "structure_nm2_na2.png", "pareto_nm2_na1.png", "ranking.csv"):
        assert (folder / name).stat().st_size > 1000


def test_summary_rows(mast_report):
    study, result, _ = mast_report
    rows = summary_rows(result, group_geometry(result, study.model, study.actuators))
    assert [(r["n_modes"], r["n_actuators"]) for r in rows] == [(2, 1), (2, 2)]
    for r in rows:
        assert set(r["locations"]) == set(r["actuators"]) == set(r["peak_forces"]) == set(r["length"])
        assert r["status"] == "exhaustive" and r["gap"] == 0.0
        for a, ends in r["locations"].items():
            assert len(ends) == 2 and len(ends[0]) == 3
            assert np.linalg.norm(np.subtract(ends[1], ends[0])) == pytest.approx(r["length"][a])
        assert max(r["peak_forces"].values()) <= 1500.0
    assert rows[1]["fully_actuated"] and rows[1]["lambda"] is None


def test_json_and_csv_locations(mast_report):
    study, result, folder = mast_report
    d = search_dict(result, study.model, study.actuators)
    json.dumps(d)
    for g in d["groups"]:
        for t in g["top"] + g["infeasible"]:
            assert set(t["locations"]) == set(t["actuators"]) == set(t["length"]) == set(t["peak_forces"])
        assert g["best"]["locations"]
    assert d["top"] == [t for g in d["groups"] for t in g["top"]]
    c = d["groups"][0]["top"][0]["locations"]["C"]
    assert c == [[-0.03333333333333333, -0.07, 0.07], [-0.03333333333333333, -0.07, 0.21]]
    # without a model: the old JSON, no geometry
    plain = search_dict(result)
    assert "locations" not in plain["top"][0]
    csv = pd.read_csv(folder / "ranking.csv")
    top = csv[csv["kind"] == "top"]
    assert (folder / "ranking.csv").read_text().splitlines()[1].startswith("2,1,top,1,,")   # integers written as such
    first = top.iloc[0]
    assert json.loads(first["locations_m"])["C"][1][2] == pytest.approx(0.21)
    assert json.loads(first["length_m"])["C"] == pytest.approx(0.14)
    assert json.loads(first["peak_forces_N"])["C"] > 0


@pytest.mark.slow
def test_frame_time_limit_status_and_2d_geometry(frame, tmp_path):
    study = with_search(frame, actuators=(1,), top=2, method="local")
    result = run_search(study)
    rows = summary_rows(result, group_geometry(result, study.model, study.actuators))
    assert rows[0]["status"] == "heuristic" and "no claim" in rows[0]["status_text"]
    ends = next(iter(rows[0]["locations"].values()))
    assert len(ends[0]) == 2
    write_search_report(result, tmp_path, study=study)
    md = (tmp_path / "report.md").read_text()
    assert "heuristic (local search, no claim)" in md and "optimal" not in md.replace("proven optimal", "")
