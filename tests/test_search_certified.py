"""Certified placement search: statuses, branch and bound against exhaustive enumeration on
the mast, design constraints (max_length, exclude, require, force_limit) and their bad input."""

import json
from math import comb

import numpy as np
import pytest

from cmsoc.placement.search import run_search
from helpers import CONFIGS, run_cli, with_search, write_config

FRAME_TEXT = (CONFIGS / "frame.toml").read_text(encoding="utf-8")


def frame_with(old: str = "", new: str = "") -> str:
    """The shipped frame config (its node-pair [search]) with one replacement."""
    assert not old or FRAME_TEXT.count(old) == 1, old
    return FRAME_TEXT.replace(old, new) if old else FRAME_TEXT


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["kappa", "score"])
def test_mast_branch_and_bound_proves_the_exhaustive_optimum(mast, objective):
    """n_a = 4 over the mast's 141 members and 6 modes (C(141, 4) = 15,777,195 sets): branch and
    bound (method auto) closes, and its best set is the exhaustive enumeration's."""
    auto = run_search(with_search(mast, modes=(6,), actuators=(4,), objective=objective), with_control=False)
    full = run_search(with_search(mast, modes=(6,), actuators=(4,), objective=objective, method="exhaustive"),
                      with_control=False)
    g, e = auto.groups[0], full.groups[0]
    assert (g.method, g.status, e.status) == ("branch_and_bound", "proven_optimal", "exhaustive")
    assert e.n_evaluated == comb(141, 4) == 15_777_195
    key = "kappa" if objective == "kappa" else "score"
    assert getattr(g.best, key) == getattr(e.best, key)            # bit-identical: the same scorer decides
    assert set(g.best.actuators) == set(e.best.actuators)
    assert g.objective_bound <= getattr(g.best, key) and g.gap == 0.0 and e.gap == 0.0
    assert g.n_pruned + g.n_evaluated >= comb(141, 4) // 2             # most of the space settled by bounds


@pytest.mark.slow
def test_mast_n6_kappa_optimum(mast):
    """The κ optimum of n_a = n_m = 6 over C(141, 6) = 9.8e9 sets, proven: κ = 2.6546e9, as README's figures
    table prints it (benchmarks/bnb_benchmark.py)."""
    g = run_search(with_search(mast, modes=(6,), actuators=(6,), objective="kappa"), with_control=False).groups[0]
    assert g.status == "proven_optimal"
    assert g.best.kappa == pytest.approx(2.6546e9, abs=0.00005e9)      # half a unit of the 5th digit printed


@pytest.mark.slow
def test_local_search_is_heuristic_and_exhaustive_gap_is_zero(frame):
    r = run_search(with_search(frame, actuators=(2,), method="local"), with_control=False)
    assert r.groups[0].status == "heuristic"
    r = run_search(with_search(frame, actuators=(1,)), with_control=False)
    assert r.groups[0].status == "exhaustive" and r.groups[0].gap == 0.0


@pytest.mark.slow
def test_time_limit_reports_a_valid_bound(mast):
    g = run_search(with_search(mast, modes=(6,), actuators=(6,), objective="kappa", method="branch_and_bound",
                           time_limit=1e-6), with_control=False).groups[0]
    if g.status == "time_limit":                  # the warm start may already close a tiny limit's search
        assert g.objective_bound <= g.best.kappa and g.gap >= 0
        assert any("time limit" in n for n in g.notes)
    else:
        assert g.status == "proven_optimal"


def test_max_length_keeps_short_candidates(frame):
    r = run_search(with_search(frame, max_length=1.5, actuators=(1,)), with_control=False)
    c = r.candidates[3]
    lengths = [np.linalg.norm(np.diff(frame.model.mesh.coords[np.array(a.nodes) - 1], axis=0)) for a in c.actuators]
    assert max(lengths) <= 1.5 + 1e-12 and len(c) < 393
    best = r.groups[0].best.actuators
    assert "4-35" not in best                     # the 2.42 m tendon of the unconstrained search is gone


def test_members_max_length(mast):
    x = mast.model.mesh.coords
    length = lambda a: np.linalg.norm(x[a.nodes[1] - 1] - x[a.nodes[0] - 1])
    limit = float(np.median([length(a) for a in run_search(with_search(mast, modes=(2,), actuators=(1,)),
                                                           with_control=False).candidates[2].actuators]))
    r = run_search(with_search(mast, modes=(2,), actuators=(1,), max_length=limit), with_control=False)
    assert all(length(a) <= limit for a in r.candidates[2].actuators)
    assert 0 < len(r.candidates[2]) < 141


def test_exclude_and_require(frame):
    base = run_search(with_search(frame, actuators=(2,)), with_control=False).groups[0]
    first = base.best.actuators[0]
    without = run_search(with_search(frame, actuators=(2,), exclude=(first,)), with_control=False).groups[0]
    assert first not in without.best.actuators and without.best.score >= base.best.score
    other = base.top[3].actuators[0]
    forced = run_search(with_search(frame, actuators=(2,), require=(other,)), with_control=False).groups[0]
    assert forced.status == "exhaustive"
    assert all(other in r.actuators for r in forced.top) and forced.best.score >= base.best.score
    assert forced.n_evaluated == len(run_search(with_search(frame, actuators=(1,)), with_control=False).candidates[3]) - 1


def test_require_with_branch_and_bound_equals_exhaustive(mast):
    req = ("C",)
    bb = run_search(with_search(mast, modes=(6,), actuators=(3,), require=req, method="branch_and_bound"),
                    with_control=False).groups[0]
    ex = run_search(with_search(mast, modes=(6,), actuators=(3,), require=req, method="exhaustive"),
                    with_control=False).groups[0]
    assert bb.status == "proven_optimal" and "C" in bb.best.actuators
    assert bb.best.score == ex.best.score


@pytest.mark.slow
def test_force_limit_ranks_feasible_sets_only(frame):
    free = run_search(with_search(frame, actuators=(1,), top=5))
    peak = max(free.groups[0].top[0].control.peak_forces)
    limit = 0.9 * peak                            # the best set is over the limit
    r = run_search(with_search(frame, actuators=(1,), top=5, force_limit=limit)).groups[0]
    assert r.infeasible and r.infeasible[0].actuators == free.groups[0].top[0].actuators
    assert all(max(x.control.peak_forces) > limit for x in r.infeasible)
    assert all(max(x.control.peak_forces) <= limit for x in r.top) and [x.rank for x in r.top] == [1, 2, 3, 4, 5]


@pytest.mark.slow
def test_search_json_groups_carry_status(tmp_path, capsys):
    code, out, err = run_cli(capsys, "search", write_config(tmp_path, frame_with("actuators = [1, 2]",
                                                                               "actuators = [1]")),
                             "--json", "--out", tmp_path / "rep", "--quiet", "--top", "2")
    assert code == 0, err
    g = json.loads(out)["groups"][0]
    assert g["status"] == "exhaustive" and g["gap"] == 0.0 and g["bound"] == g["best"]["score"]
    assert {"n_pruned", "seconds", "infeasible", "front_exact"} <= set(g)


BAD_SEARCH = [
    ("method = \"simplex\"", "search.method"),
    ("objective = \"volume\"", "search.objective"),
    ("require = [\"1-2\", \"2-3\", \"3-4\"]", "search.require"),
    ("exclude = [\"1-2\"]\nrequire = [\"1-2\"]", "search.require"),
    ("exclude = [\"no-such\"]", "search.exclude[0]"),
    ("time_limit = 0", "search.time_limit"),
    ("time_limit = -5", "search.time_limit"),
    ("scheduler = \"localhost\"", "search.scheduler"),
]


@pytest.mark.parametrize(("line", "field"), BAD_SEARCH)
def test_bad_search_settings(tmp_path, capsys, line, field):
    text = frame_with("merge_equivalent = true ", f"{line}\nmerge_equivalent = true ")
    code, out, err = run_cli(capsys, "search", write_config(tmp_path, text), "--out", tmp_path / "rep", "--quiet")
    assert code == 2, err
    assert "mutant.toml" in err and field in err and err.count("\n") == 1


@pytest.mark.parametrize(("args", "flag"), [(["--method", "simplex"], "--method"), (["--time-limit", "0"], "--time-limit"),
                                            (["--objective", "x"], "--objective"), (["--workers", "0"], "--workers")])
def test_bad_search_flags(tmp_path, capsys, args, flag):
    code, out, err = run_cli(capsys, "search", write_config(tmp_path, frame_with()), "--out", tmp_path / "r", *args)
    assert code == 2 and flag in err


def test_node_pairs_on_the_mast_skip_coincident_nodes(mast):
    """The plate's rigid links put nodes on top of each other: those pairs are skipped and counted."""
    r = run_search(with_search(mast, candidates="node_pairs", max_length=0.15, modes=(2,), actuators=(1,)),
                   with_control=False)
    assert any("pairs of coincident nodes skipped" in n for n in r.notes)
    assert r.groups[0].status == "exhaustive" and r.to_dict()["diagnostic"]


def test_too_many_positions_is_refused_with_the_number(tmp_path, capsys):
    text = (CONFIGS / "beam.toml").read_text(encoding="utf-8")
    assert "positions = " in text
    import re
    text = re.sub(r"positions = \d+", "positions = 100000000", text, count=1)
    code, out, err = run_cli(capsys, "search", write_config(tmp_path, text), "--out", tmp_path / "r", "--quiet")
    assert code == 2 and "search.positions" in err and "100,000,000" in err


@pytest.mark.parametrize("out", ["", "file"])
def test_search_out_must_be_a_folder(tmp_path, capsys, out):
    target = tmp_path / "a_file"
    target.write_text("x")
    code, _, err = run_cli(capsys, "search", write_config(tmp_path, frame_with()), "--out",
                           "" if out == "" else target, "--quiet")
    assert code == 2 and "--out" in err and "Traceback" not in err
    assert target.read_text() == "x"


def _without_timings(d):
    if isinstance(d, dict):
        return {k: _without_timings(v) for k, v in d.items() if k not in ("seconds", "report")}
    if isinstance(d, list):
        return [_without_timings(v) for v in d]
    return d


@pytest.mark.slow
def test_dask_route_from_the_cli_equals_in_process(tmp_path, capsys):
    """`search --workers 2 --resume` (a local Dask cluster, a checkpoint) gives the in-process result."""
    cfg = write_config(tmp_path, frame_with("actuators = [1, 2]", "actuators = [2]"))
    code, plain, err = run_cli(capsys, "search", cfg, "--json", "--quiet", "--out", tmp_path / "a", "--method",
                               "exhaustive")
    assert code == 0, err
    code, dask, err = run_cli(capsys, "search", cfg, "--json", "--quiet", "--out", tmp_path / "b", "--method",
                              "exhaustive", "--workers", "2", "--resume")
    assert code == 0, err
    assert _without_timings(json.loads(plain)) == _without_timings(json.loads(dask))
    assert not (tmp_path / ".b.checkpoint").exists()          # removed once the run completed


def test_unreachable_scheduler_is_bad_input(tmp_path, capsys, monkeypatch):
    import socket
    import time

    import cmsoc.tolerances
    monkeypatch.setattr(cmsoc.tolerances, "SCHEDULER_TIMEOUT", 0.5)       # the bound, shortened for the test
    with socket.socket() as sk:
        sk.bind(("127.0.0.1", 0))
        port = sk.getsockname()[1]
    t = time.monotonic()
    code, _, err = run_cli(capsys, "search", write_config(tmp_path, frame_with()), "--quiet", "--out", tmp_path / "r",
                           "--method", "exhaustive", "--scheduler", f"tcp://127.0.0.1:{port}")
    assert code == 2 and "--scheduler" in err and f"127.0.0.1:{port}" in err
    assert time.monotonic() - t < 0.5 + 10


@pytest.mark.slow
def test_search_outputs_are_deterministic(tmp_path, capsys):
    """Two runs of the same search: byte-identical ranking.csv and figures, identical JSON but for the timing
    fields (the report's prose quotes the time of each group)."""
    cfg = write_config(tmp_path, frame_with("actuators = [1, 2]", "actuators = [1]"))
    outs = []
    for k in range(2):
        code, out, err = run_cli(capsys, "search", cfg, "--json", "--quiet", "--top", "3", "--out", tmp_path / f"r{k}")
        assert code == 0, err
        outs.append(_without_timings(json.loads(out)))
    assert outs[0] == outs[1]
    names = sorted(p.name for p in (tmp_path / "r0").iterdir() if p.suffix in (".csv", ".png", ".svg"))
    assert "ranking.csv" in names and any(n.endswith(".png") for n in names)
    for name in names:
        assert (tmp_path / "r0" / name).read_bytes() == (tmp_path / "r1" / name).read_bytes(), name
