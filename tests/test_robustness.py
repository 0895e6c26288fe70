"""Bad input beyond the config fields — paths, magnitudes, sizes, output folders, matrices-model
files, degenerate physics — and Ctrl-C and reproducible output.

Each test fails on code that answers such input with a traceback, exit 0 with a broken result, a
hang, or a mix of old and new files.
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import scipy.io
import scipy.sparse as sp

from helpers import (CONFIGS, FRAME_LINE2, FRAME_SIGN_DOFS, FRAME_SUPPORTS, NAME, assert_bad_input, chain_model,
                     mutate, parse_json, run_cli, subprocess_env, wait_ready, write_config)


# -- the configuration path --------------------------------------------------------------
@pytest.mark.parametrize("kind", ["too-long", "deep-missing", "proc-mem", "empty"])
def test_config_path(tmp_path, capsys, kind):
    path = {"too-long": str(tmp_path / ("a" * 300 + ".toml")),
            "deep-missing": str(tmp_path.joinpath(*"abcdefgh") / NAME),
            "proc-mem": "/proc/self/mem", "empty": ""}[kind]
    needle = {"too-long": "aaaa", "deep-missing": NAME, "proc-mem": "mem", "empty": "(empty path)"}[kind]
    code, out, err = run_cli(capsys, "modes", path)
    assert_bad_input(code, out, err, needle)


# -- absurd magnitudes ------------------------------------------------------------------
@pytest.mark.parametrize(("old", "new", "field"), [
    ("Iz = 4585.33e-12", "Iz = 1e300", "sections.member.Iz"),
    ("E = 7.17e10", "E = 1e200", "materials.al.E"),
    ("area = 76e-6", "area = 1e-200", "sections.member.area"),
    ("k8 = [1.0, 3.0]", "k8 = [1e160, 3.0]", "keypoints.k8"),
    ("Iz = 4585.33e-12", "Iz = 1e140", "sections.member"),      # each number fine, E·Iz/L³ is not
])
def test_absurd_frame_magnitudes(tmp_path, capsys, old, new, field):
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, mutate("frame", (old, new))))
    assert_bad_input(code, out, err, NAME, field)


@pytest.mark.parametrize("value", [1e308, 1e-320])
@pytest.mark.parametrize("which", ["mass", "stiffness"])
def test_matrix_entry_magnitudes(tmp_path, capsys, which, value):
    K = np.eye(4) - 0.5 * (np.eye(4, k=1) + np.eye(4, k=-1))
    M = np.eye(4)
    path = chain_model(tmp_path, K * value if which == "stiffness" else K, M * value if which == "mass" else M)
    code, out, err = run_cli(capsys, "modes", path)
    assert_bad_input(code, out, err, NAME, f"model.{which}")


def test_matrix_good_model_runs(tmp_path, capsys):
    code, out, err = run_cli(capsys, "modes", chain_model(tmp_path), "--json")
    assert code == 0, err
    assert parse_json(out)["n_dof"] == 4


# -- --plots and --t-end -----------------------------------------------------------------
@pytest.mark.parametrize("target", ["file", "under-dev-null", "cwd", "folder-with-other-files"])
def test_plots_folder_refused(tmp_path, capsys, monkeypatch, target):
    cfg = write_config(tmp_path, mutate("gantry"))
    monkeypatch.chdir(tmp_path)
    if target == "file":
        plots = cfg
    elif target == "under-dev-null":
        plots = "/dev/null/x"
    elif target == "cwd":
        plots = tmp_path
    else:
        plots = tmp_path / "figs"
        plots.mkdir()
        (plots / "notes.txt").write_text("mine")
    code, out, err = run_cli(capsys, "control", cfg, "--case", "caseC", "--plots", plots)
    assert_bad_input(code, out, err, NAME, "--plots")
    if target == "folder-with-other-files":
        assert (plots / "notes.txt").read_text() == "mine"


@pytest.mark.parametrize("value", ["inf", "nan", "1e300"])
def test_t_end_not_finite(tmp_path, capsys, value):
    code, out, err = run_cli(capsys, "control", CONFIGS / "frame.toml", "--case", "case1", "--t-end", value,
                             "--plots", tmp_path / "p")
    assert_bad_input(code, out, err, "--t-end")
    assert not (tmp_path / "p").exists()


@pytest.mark.slow
def test_plots_replace_old_figures_as_a_whole(frame_case1_plots):
    """--plots into a folder with an old figure: the folder is replaced as a whole."""
    code, out, err, plots = frame_case1_plots
    assert code == 0, err
    names = sorted(p.name for p in plots.iterdir())
    assert "stale_forces.png" not in names and "case1_forces.svg" in names
    assert sorted(p.name for p in plots.parent.iterdir()) == ["p"], "no temporary folders left beside"


@pytest.mark.slow
def test_plots_interrupted_keep_old_folder(tmp_path, capsys, monkeypatch):
    import cmsoc.report.files as files
    plots = tmp_path / "p"
    plots.mkdir()
    (plots / "case1_forces.png").write_bytes(b"old")
    calls = []

    def interrupted(fig, stem, formats=("png", "svg")):
        calls.append(stem)
        if len(calls) == 2:
            raise KeyboardInterrupt
        return real(fig, stem, formats)
    real = files.save_figure
    monkeypatch.setattr(files, "save_figure", interrupted)
    code, out, err = run_cli(capsys, "control", CONFIGS / "frame.toml", "--case", "case1", "--plots", plots)
    assert code == 130
    assert [p.name for p in plots.iterdir()] == ["case1_forces.png"]
    assert (plots / "case1_forces.png").read_bytes() == b"old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["p"]


@pytest.mark.slow
def test_figures_byte_identical(frame_case1_plots, tmp_path, capsys):
    """A second run of the same command writes the same bytes (no dates, no random ids)."""
    code, out, err, first = frame_case1_plots
    assert code == 0, err
    code, out, err = run_cli(capsys, "control", CONFIGS / "frame.toml", "--case", "case1", "--plots", tmp_path / "b")
    assert code == 0, err
    a = {p.name: p.read_bytes() for p in first.iterdir()}
    b = {p.name: p.read_bytes() for p in (tmp_path / "b").iterdir()}
    assert a.keys() == b.keys() and len(a) >= 8
    assert all(a[k] == b[k] for k in a), [k for k in a if a[k] != b[k]]
    svg = a["case1_forces.svg"].decode()
    assert "<dc:date>" not in svg


# -- a mesh too large ------------------------------------------------------------------------
def test_huge_divisions_refused_fast(tmp_path, capsys):
    text = mutate("frame", (FRAME_LINE2, FRAME_LINE2.replace("5", "1000000")))
    t0 = time.monotonic()
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text))
    assert time.monotonic() - t0 < 10
    line = assert_bad_input(code, out, err, NAME, "lines[2].divisions", "DOFs", "GiB")
    assert "3,000,105 DOFs" in line                    # the number of DOFs is quoted


# -- --count --------------------------------------------------------------------------------
@pytest.mark.parametrize("count", ["1e30", "100000000000000000000", "2.5"])
def test_modes_count_absurd(capsys, count):
    code, out, err = run_cli(capsys, "modes", CONFIGS / "beam.toml", "--count", count)
    assert_bad_input(code, out, err, "--count")


# -- a frame without supports ---------------------------------------------------------------
FREE = mutate("frame", (FRAME_SUPPORTS, ""), (FRAME_SIGN_DOFS, ""))
FREE_EXPLICIT = mutate(FREE, ("weights = { potential = 1.0, kinetic = 1.0, effort = 1.0 }",
                              "Qd = [1.0, 1.0, 1.0, 1.0]\nQv = [1.0, 1.0, 1.0, 1.0]\nR = [1.0, 1.0, 1.0, 1.0]"))


def test_free_frame_says_rigid_body_modes(tmp_path, capsys):
    path = write_config(tmp_path, FREE)
    code, out, err = run_cli(capsys, "modes", path)
    assert code == 0, err
    assert "rigid-body" in out and "no supports" in out
    code, out, err = run_cli(capsys, "structural", path, "--json", "--case", "case1")
    assert code == 0, err
    (c,) = parse_json(out)["cases"]
    assert "rigid-body" in c["diagnostic"] and "no supports" in c["diagnostic"]
    assert "equal frequencies" not in c["diagnostic"]
    assert c["kappa"] is None, "κ ≈ 1e12 from rounding is not a result"


@pytest.mark.slow
@pytest.mark.parametrize("command", ["control", "verify"])
def test_free_frame_control_and_verify_finish(tmp_path, command):
    path = write_config(tmp_path, FREE_EXPLICIT)
    proc = subprocess.run([sys.executable, "-m", "cmsoc.cli", command, str(path), "--json"], capture_output=True,
                          text=True, timeout=60, env=subprocess_env())
    assert proc.returncode == 0, proc.stderr
    for c in json.loads(proc.stdout)["cases"]:
        assert c["diagnostic"]


def test_peak_search_horizon_capped():
    from cmsoc.control import Flow, peak_abs
    A = np.array([[0.0, 1.0], [-1.0, -1e-12]])           # α = 5e-13: 50/α would be 1e14 s
    t0 = time.monotonic()
    best, _ = peak_abs(Flow(A, np.array([1.0, 0.0])), np.eye(2))
    assert time.monotonic() - t0 < 20
    assert best[0] == pytest.approx(1.0, rel=1e-6)


# -- bare command ---------------------------------------------------------------------------
def test_bare_command_prints_help(capsys):
    code, out, err = run_cli(capsys)
    assert code == 0
    assert "Usage" in out and "modes" in out
    assert "error" not in err.lower()


# -- deep nesting ---------------------------------------------------------------------------
@pytest.mark.parametrize("form", ["array", "inline-table"])
def test_deep_nesting(tmp_path, capsys, form):
    depth = 5000
    value = "[" * depth + "]" * depth if form == "array" else "{a = " * depth + "1" + "}" * depth
    text = mutate("gantry", append=f"deep = {value}\n")
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME)


# -- matrices model files -------------------------------------------------------------------
def test_matrices_mass_missing(tmp_path, capsys):
    code, out, err = run_cli(capsys, "modes", chain_model(tmp_path, mass=""))
    assert_bad_input(code, out, err, NAME, "model.mass")


def test_matrices_long_file_name(tmp_path, capsys):
    code, out, err = run_cli(capsys, "modes", chain_model(tmp_path, mass="m" * 300 + ".mtx"))
    line = assert_bad_input(code, out, err, NAME, "model.mass")
    assert len(line) < 300


@pytest.mark.parametrize("content", [pytest.param("d0\nd1\nd2\nd3\n".encode("utf-16"), id="utf-16"),
                                     pytest.param(b"\xff\xfed0\nd1\nd2\nd3\n", id="ff-fe")])
def test_matrices_dofs_not_utf8(tmp_path, capsys, content):
    path = chain_model(tmp_path)
    (tmp_path / "dofs.txt").write_bytes(content)
    code, out, err = run_cli(capsys, "modes", path)
    assert_bad_input(code, out, err, NAME, "model.dofs", "dofs.txt")


@pytest.mark.parametrize("kind", ["complex-mtx", "complex-npz", "pattern-mtx"])
def test_matrices_not_real(tmp_path, capsys, kind):
    path = chain_model(tmp_path, mass="M.npz" if kind == "complex-npz" else "M.mtx")
    if kind == "complex-mtx":
        scipy.io.mmwrite(str(tmp_path / "M.mtx"), sp.csr_matrix(np.eye(4) * (1 + 1j)))
    elif kind == "complex-npz":
        np.savez(tmp_path / "M.npz", m=np.eye(4) * (1 + 1j))
    else:
        (tmp_path / "M.mtx").write_text("%%MatrixMarket matrix coordinate pattern general\n4 4 4\n1 1\n2 2\n3 3\n4 4\n")
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("error")               # not a ComplexWarning and a truncated matrix
        code, out, err = run_cli(capsys, "modes", path)
    assert_bad_input(code, out, err, NAME, "model.mass")


# -- all frequencies equal (mass = K) --------------------------------------------------------
def test_equal_frequencies_control_and_verify(tmp_path, capsys):
    path = chain_model(tmp_path, mass="K.mtx")
    code, out, err = run_cli(capsys, "control", path, "--json")
    assert code == 0, err
    for c in parse_json(out)["cases"]:
        assert c["diagnostic"]
        assert all(t is None or t > 0 for t in c["settling_times"] or [])
    code, out, err = run_cli(capsys, "verify", path, "--json")
    assert code == 0, err
    assert "internal error" not in err
    assert parse_json(out)["cases"][0]["diagnostic"]


def test_settling_time_of_undamped_pole():
    from cmsoc.control import Pole
    assert Pole(1, 0.0, 1.0).settling_time == float("inf")


def test_verify_solver_error_is_a_diagnostic(capsys, monkeypatch):
    import cmsoc.verify as vf
    from cmsoc.errors import SolverError

    def resonance(*args, **kwargs):
        raise SolverError("a forcing exponent coincides with an open-loop modal pole (resonance)")
    monkeypatch.setattr(vf, "transient", resonance)
    code, out, err = run_cli(capsys, "verify", CONFIGS / "frame.toml", "--json")
    assert code == 0, err
    (c,) = parse_json(out)["cases"]
    assert "resonance" in c["diagnostic"]


# -- Ctrl-C ------------------------------------------------------------------------------
@pytest.mark.slow
def test_sigint_during_maneuver_exits_130(tmp_path):
    """Ctrl-C inside IPOPT, which CasADi turns into a solver failure: cmsoc.interrupts still exits 130,
    with one line and nothing half-written.  The interrupt is sent once the process says (its readiness
    line) that it has entered CasADi's Opti.solve."""
    text = (CONFIGS / "gantry.toml").read_text(encoding="utf-8")
    cfg = tmp_path / "cfg" / NAME                  # 1500 collocation intervals: about 1-2 s inside IPOPT
    cfg.parent.mkdir()
    cfg.write_text(text.replace("force_limit = 2.0", "nodes = 1500\nforce_limit = 2.0"), encoding="utf-8")
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    ready = tmp_path / "ready"
    proc = subprocess.Popen([sys.executable, "-m", "cmsoc.cli", "maneuver", str(cfg),
                             "--method", "collocation", "--plots", str(out_dir / "p")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=subprocess_env(CMSOC_READY_FILE=str(ready), CMSOC_READY_AT="casadi.casadi:Opti.solve"))
    wait_ready(proc, ready)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines() == ["interrupted"], err
    assert sorted(p.name for p in out_dir.iterdir()) == [], "nothing half-written"


READY_SCRIPT = """
import os, sys
from pathlib import Path
from cmsoc import interrupts
def marker():
    pass
ready = Path(os.environ["CMSOC_READY_FILE"])
interrupts.install()
print(ready.exists())
marker()
marker()
print(ready.read_text() == f"ready {os.getpid()}\\n")
"""


@pytest.mark.parametrize("at, before", [(None, True), ("__main__:marker", False)])
def test_readiness_line(tmp_path, at, before):
    """cmsoc.interrupts with CMSOC_READY_FILE: one line 'ready <pid>' once the handler is installed, or,
    with CMSOC_READY_AT, once the named function is first entered (what the SIGINT tests wait for)."""
    extra = {"CMSOC_READY_FILE": str(tmp_path / "ready"), **({"CMSOC_READY_AT": at} if at else {})}
    proc = subprocess.run([sys.executable, "-c", READY_SCRIPT], capture_output=True, text=True, timeout=60,
                          env=subprocess_env(**extra))
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.split() == [str(before), "True"]


def test_sigint_exits_130_in_process(capsys, monkeypatch):
    """KeyboardInterrupt anywhere in a command: exit 130 and one line (typer returned it as 0 before)."""
    import cmsoc.cases as cases

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt
    monkeypatch.setattr(cases, "maneuver_case", interrupted)
    code, out, err = run_cli(capsys, "maneuver", CONFIGS / "gantry.toml")
    assert code == 130
    assert err.strip().splitlines() == ["interrupted"]


# -- determinism ---------------------------------------------------------------------------
@pytest.mark.slow
def test_control_json_byte_identical(capsys):
    outs = []
    for _ in range(2):
        code, out, err = run_cli(capsys, "control", CONFIGS / "frame.toml", "--json")
        assert code == 0, err
        outs.append(out)
    assert outs[0] == outs[1]


@pytest.mark.slow
def test_sigint_during_search_exits_130_without_a_report(tmp_path):
    """An exhaustive mast search (n_a = 5 of 141 members, 4.3e8 sets) interrupted: status 130 at once,
    one line, and no report folder (the report is written beside and swapped in only when complete)."""
    text = (CONFIGS / "mast.toml").read_text(encoding="utf-8")
    text = text.replace("modes = [2, 3]", "modes = 6", 1).replace("actuators = [1, 2, 3]", "actuators = [5]", 1)
    text = text.replace('case = "case6"\n', 'case = "case6"\nload = "envelope"\nenergy = 1e-3\n')   # 6 modes: no case covers them
    cfg = tmp_path / NAME
    cfg.write_text(text, encoding="utf-8")
    proc = subprocess.Popen([sys.executable, "-m", "cmsoc.cli", "search", str(cfg), "--method", "exhaustive",
                             "--quiet", "--top", "1", "--out", str(tmp_path / "report")],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=subprocess_env())
    note = proc.stderr.readline()             # the estimate of the long run (also with --quiet): now enumerating
    assert "sets to score exhaustively" in note and proc.poll() is None, note + proc.communicate()[1]
    t = time.monotonic()
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert time.monotonic() - t < 10
    assert err.strip().splitlines()[-1] == "interrupted" and "Traceback" not in err
    assert out == "" and not (tmp_path / "report").exists()
    assert [p.name for p in tmp_path.iterdir()] == [NAME]
