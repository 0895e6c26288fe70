"""Bad input found by a structured fuzzer, each cause reproduced: exit 2 with one short line naming the
file and the field, no traceback, nothing written outside the named folder, links kept."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from helpers import assert_bad_input, run_cli

ROOT = Path(__file__).resolve().parents[1]
GANTRY = ROOT / "configs" / "gantry.toml"
FRAME = ROOT / "configs" / "frame.toml"
BEAM = ROOT / "configs" / "beam.toml"          # its placement search takes about a second


def test_a_5000_digit_integer_is_bad_input(tmp_path, capsys):
    """TOML reads it; Python then refuses to print it: the reader says so, for every subcommand."""
    cfg = tmp_path / "big.toml"
    cfg.write_text(GANTRY.read_text().replace("title =", "title_x = " + "9" * 5000 + "\ntitle =", 1))
    for command in ("modes", "structural", "maneuver"):
        code, out, err = run_cli(capsys, command, cfg)
        assert_bad_input(code, out, err, "big.toml", "cannot convert")
    from cmsoc.config import study_from_dict
    from cmsoc.errors import InputError
    with pytest.raises(InputError, match=r"model.mass\[0\]\[0\]: an integer of about 5,001 digits"):
        study_from_dict({"model": {"type": "lumped", "mass": [[10 ** 5000]], "stiffness": [[1]]}})


def test_error_lines_stay_short():
    """An echoed value never makes an error line longer than 400 characters; an empty key is named."""
    from cmsoc.errors import InputError
    assert len("error: " + str(InputError("model.x", "bad value " + "y" * 5000, file="f.toml"))) <= 400
    assert str(InputError("", "unknown key", file="f.toml")) == 'f.toml: "": unknown key'


@pytest.mark.parametrize("target", ["/dev/null/out", "file/out", "a" * 300, "b" * 240])
@pytest.mark.parametrize("command", ["search-out", "modes-plots", "export-out"])
def test_output_folders_that_cannot_be(tmp_path, capsys, monkeypatch, target, command):
    """`--out` / `--plots` inside something that is not a folder, or a name longer than the file system
    allows (with room for the temporary sibling): one line naming the option, nothing written."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "file").write_text("x")
    before = sorted(os.listdir(tmp_path))
    argv = {"search-out": ("search", FRAME, "--out"), "modes-plots": ("modes", GANTRY, "--plots"),
            "export-out": ("export", GANTRY, "--out")}[command]
    code, out, err = run_cli(capsys, *argv, target)
    assert_bad_input(code, out, err, argv[2])
    assert sorted(os.listdir(tmp_path)) == before


@pytest.mark.slow
def test_symlinked_output_folder_stays_a_link(tmp_path, capsys, monkeypatch):
    """A link to a folder receives the files and stays a link; nothing `.old`/`.new` is left beside it."""
    monkeypatch.chdir(tmp_path)
    (tmp_path / "real").mkdir()
    (tmp_path / "link").symlink_to("real")
    code, _, err = run_cli(capsys, "search", BEAM, "--out", "link", "--quiet")
    assert code == 0, err
    assert (tmp_path / "link").is_symlink() and (tmp_path / "real" / "ranking.csv").is_file()
    code, _, err = run_cli(capsys, "search", BEAM, "--out", "link", "--quiet")      # a second run replaces it
    assert code == 0, err
    assert (tmp_path / "link").is_symlink()
    assert sorted(os.listdir(tmp_path)) == ["link", "real"]


def test_harwell_boeing_written_by_scipy_is_read(tmp_path, capsys):
    """scipy.io.hb_write declares E25.16 and writes 24-character fields: read by the blanks between."""
    K = sp.csc_matrix(np.array([[2.0, -1.0], [-1.0, 2.0]]))
    scipy.io.hb_write(str(tmp_path / "K.hb"), K)
    scipy.io.hb_write(str(tmp_path / "M.hb"), sp.csc_matrix(np.eye(2)))
    cfg = tmp_path / "hb.toml"
    cfg.write_text('[model]\ntype = "matrices"\nformat = "harwell_boeing"\nmass = "M.hb"\nstiffness = "K.hb"\n')
    code, out, err = run_cli(capsys, "modes", cfg, "--json")
    assert code == 0, err
    import json
    assert [m["omega"] for m in json.loads(out)["modes"]] == pytest.approx([1.0, 3.0 ** 0.5], rel=1e-14)


@pytest.mark.parametrize("dense", [False, True])
def test_huge_npz_refused_before_it_is_allocated(tmp_path, capsys, dense):
    """An npz declaring 1e8 × 1e8 (one entry) or a dense 2 × 2e6 array: refused from the stored shape."""
    if dense:
        np.savez(tmp_path / "M.npz", np.zeros((2, 2 * 10 ** 6)))
    else:
        sp.save_npz(tmp_path / "M.npz", sp.coo_matrix(([1.0], ([0], [0])), shape=(10 ** 8, 10 ** 8)))   # COO: tiny
    (tmp_path / "K.npz").write_bytes((tmp_path / "M.npz").read_bytes())
    cfg = tmp_path / "npz.toml"
    cfg.write_text('[model]\ntype = "matrices"\nmass = "M.npz"\nstiffness = "K.npz"\n')
    code, out, err = run_cli(capsys, "modes", cfg)
    assert_bad_input(code, out, err, "model.mass", "above the limit of 1,000,000 DOFs")


@pytest.mark.parametrize(("flags", "field"), [
    (("--t-end", "8e40"), "--t-end"), (("--dt", "1e-7"), "--dt"), (("--t-end", "1e6"), "--t-end"),
    (("--load-step", "1e-9"), "--load-step"),
])
def test_transient_work_estimated_before_allocation(capsys, flags, field):
    """`verify` with a horizon or step that would need GiBs: refused with the sample count and the size."""
    code, out, err = run_cli(capsys, "verify", GANTRY, "--case", "caseB", *flags)
    assert_bad_input(code, out, err, "gantry.toml", field, "samples", "GiB", "more than the limit")


@pytest.mark.parametrize(("method", "extra"), [("collocation", ("--horizon", "1e4")), ("collocation", ()),
                                               ("qp", ())])
@pytest.mark.slow
def test_maneuver_grid_estimated_before_it_is_built(tmp_path, capsys, method, extra):
    """A collocation grid over a 1e4 s horizon, or [maneuver] nodes = 1e7: refused with the estimate."""
    cfg = tmp_path / "g.toml"
    text = GANTRY.read_text()
    cfg.write_text(text if extra else text.replace("horizon = 4.0\n", "horizon = 4.0\nnodes = 10000000\n", 1))
    code, out, err = run_cli(capsys, "maneuver", cfg, "--method", method, *extra)
    assert_bad_input(code, out, err, "g.toml", "--horizon" if extra else "maneuver.nodes", "intervals", "GiB")


def test_unlimited_qp_on_a_tiny_horizon_says_why(tmp_path, capsys):
    """No limits, t_f = 1e-6 s: the QP fails numerically; the output says so (not 'within the limits') and
    prints no NaN agreement."""
    cfg = tmp_path / "g.toml"
    cfg.write_text(GANTRY.read_text().replace("force_limit = 2.0", "# no limit"))
    code, out, err = run_cli(capsys, "maneuver", cfg, "--method", "qp", "--horizon", "1e-6")
    assert code == 0, err
    assert "within the limits" not in out and "nan" not in out.lower()
    assert "without limits every horizon is feasible" in out


def test_large_control_case_skips_the_costly_cross_check():
    """Above CROSS_CHECK_MAX_MODES the route (a) cross-check (a pencil of order 4·n_m) is skipped with a
    note; at or below it the two routes still run and agree."""
    from cmsoc.control import ModalProblem, solve_checked
    from cmsoc.tolerances import CROSS_CHECK_MAX_MODES
    for n in (4, CROSS_CHECK_MAX_MODES + 1):
        omega = np.linspace(1.0, 10.0, n)
        B = np.eye(n)
        problem = ModalProblem(omega=omega, B_hat=B, Qd=np.ones(n), Qv=np.ones(n), R=np.ones(n),
                               Delta=np.zeros((n, n)))
        law, agreement, notes = solve_checked(problem, "riccati", None, np.eye(n))
        if n > CROSS_CHECK_MAX_MODES:
            assert agreement is None and any("skipped" in t for t in notes)
        else:
            assert agreement is not None and agreement < 1e-6


@pytest.mark.slow
def test_identical_searches_write_identical_reports(tmp_path, capsys):
    """Two identical runs write byte-identical report folders: report.md / report.html carry no timings
    (the terminal and the JSON do), so a killed-and-rerun report cannot be mistaken for a mixed one."""
    import re
    outs = []
    for k in range(2):
        out = tmp_path / f"r{k}"
        code, _, err = run_cli(capsys, "search", BEAM, "--out", out, "--quiet")
        assert code == 0, err
        outs.append({p.name: p.read_bytes() for p in sorted(out.iterdir())})
    assert outs[0].keys() == outs[1].keys() and "report.md" in outs[0]
    assert [k for k in outs[0] if outs[0][k] != outs[1][k]] == []
    assert not re.search(r"\d s\)", outs[0]["report.md"].decode())


def test_criterion_ties_go_to_the_better_set_by_the_objective():
    """Two checked sets whose stroke differs by one unit in the last digit (the thesis frame's 1-21 8-36
    and 1-21 9-35) are tied: the earlier in the objective's order is taken, whichever rounding made
    smaller — so two identical runs recommend the same set."""
    from cmsoc.placement.decision import _first_within
    a, b = 0.014012345678901234, np.nextafter(0.014012345678901234, 0.0)
    assert _first_within([(a, 0, "first"), (b, 1, "second")]) == "first"
    assert _first_within([(b, 0, "first"), (a, 1, "second")]) == "first"
    assert _first_within([(1.0, 0, "first"), (0.9, 1, "second")]) == "second"
    assert _first_within([]) is None


@pytest.mark.slow
def test_long_horizon_maneuver_has_no_closed_form(capsys):
    """The frame's maneuver over 20 s: e^(a t_f) of its fastest root overflows the closed-form basis; the
    maneuver is reported (exit 0, valid JSON) with closed_form null instead of an internal error."""
    import json
    code, out, err = run_cli(capsys, "maneuver", FRAME, "--case", "maneuver1", "--horizon", "20", "--json")
    assert code == 0, err
    obj = json.loads(out)
    assert obj["closed_form"] is None and obj["peak_forces"]
