"""Output folders under SIGKILL and concurrent runs: the folder is the old one or the new one, never a
mix and never missing; the next run removes what a kill left beside it; two runs on the same folder end
with one complete report.  The kills land where they hurt (readiness lines of cmsoc.interrupts): inside
the report writer, at the swap, inside the figure writer, and at a random moment."""

from __future__ import annotations

import os
import random
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT, subprocess_env, wait_ready

FRAME = ROOT / "configs" / "frame.toml"
CLI = [sys.executable, "-m", "cmsoc.cli"]          # the console entry: its signal handling and readiness


def _config(tmp_path: Path, top: int) -> Path:
    """The thesis frame's search with another ``top``: two runs whose reports differ in every file."""
    text = FRAME.read_text().replace("top = 10\n", f"top = {top}\n", 1).replace("actuators = [1, 2]\n",
                                                                               "actuators = [1]\n", 1)
    path = tmp_path / f"frame_top{top}.toml"
    path.write_text(text)
    return path


def _snapshot(folder: Path) -> dict[str, bytes] | None:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())} if folder.exists() else None


def _run(*argv, env=None, cwd=None) -> subprocess.Popen:
    return subprocess.Popen([*CLI, *map(str, argv)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env or subprocess_env(), cwd=cwd, text=True)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


@pytest.fixture(scope="module")
def reports(tmp_path_factory):
    """The complete reports of the two configurations (the 'old' and the 'new' one)."""
    base = tmp_path_factory.mktemp("kills")
    out = {}
    for top in (10, 3):
        folder = base / f"ref{top}"
        proc = _run("search", _config(base, top), "--out", folder, "--quiet")
        assert proc.wait(120) == 0, proc.stderr.read()
        out[top] = _snapshot(folder)
    return base, out


@pytest.mark.slow
def test_sigkill_during_search_out_leaves_old_or_new(reports, tmp_path):
    """Killed inside the report writer, at the swap, and at a random moment: the old report or the new,
    whole; the next run completes and leaves nothing beside the folder."""
    import shutil
    import time
    base, ref = reports
    folder = tmp_path / "out"
    shutil.copytree(base / "ref10", folder)
    for trial, where in enumerate(("cmsoc.report.search_report:write_search_report",
                                   "cmsoc.report.files:_exchange", None)):
        ready = tmp_path / f"ready{trial}"
        env = subprocess_env(CMSOC_READY_FILE=str(ready), **({"CMSOC_READY_AT": where} if where else {}))
        proc = _run("search", _config(base, 3), "--out", folder, "--quiet", env=env)
        wait_ready(proc, ready)
        if where is None:
            time.sleep(random.Random(7).uniform(0.5, 2.5))
        proc.send_signal(signal.SIGKILL)
        proc.communicate(timeout=30)
        assert _snapshot(folder) in (ref[10], ref[3]), f"a mixed report after a kill at {where or 'random'}"
    proc = _run("search", _config(base, 10), "--out", folder, "--quiet")      # the next run cleans up
    assert proc.wait(120) == 0
    assert _snapshot(folder) == ref[10]
    assert _leftovers(folder) == []


@pytest.mark.slow
def test_sigkill_during_control_plots(tmp_path):
    """`control --plots` killed while it saves figures: the folder holds the old figures or the new,
    and the next run leaves nothing beside it."""
    folder = tmp_path / "plots"
    argv = ("control", FRAME, "--case", "case1", "--plots", folder)
    proc = _run(*argv)
    assert proc.wait(120) == 0, proc.stderr.read()
    old = _snapshot(folder)
    ready = tmp_path / "ready"
    env = subprocess_env(CMSOC_READY_FILE=str(ready), CMSOC_READY_AT="cmsoc.report.files:save_figure")
    proc = _run(*argv, env=env)
    wait_ready(proc, ready)
    proc.send_signal(signal.SIGKILL)
    proc.wait(30)
    assert _snapshot(folder) == old
    left = _leftovers(folder)                          # the kill left its temporary folder ...
    assert left and all(name.endswith(".new") for name in left)
    proc = _run(*argv)
    assert proc.wait(120) == 0
    assert _leftovers(folder) == []                    # ... which the next run removes
    assert _snapshot(folder).keys() == old.keys()


@pytest.mark.slow
def test_concurrent_runs_end_with_one_complete_report(reports, tmp_path):
    base, ref = reports
    folder = tmp_path / "out"
    procs = [_run("search", _config(base, top), "--out", folder, "--quiet") for top in (10, 3)]
    codes = [p.wait(180) for p in procs]
    assert codes == [0, 0], [p.stderr.read() for p in procs]
    assert _snapshot(folder) in (ref[10], ref[3])
    assert _leftovers(folder) == []


def test_leftover_of_a_dead_run_is_removed_but_a_living_one_is_kept(tmp_path):
    """The cleanup takes a leftover's lock first: a folder locked by a living process stays."""
    import fcntl
    from cmsoc.report.files import replaced_folder
    folder = tmp_path / "out"
    dead = tmp_path / ".out.abc123.new"
    dead.mkdir()
    alive = tmp_path / ".out.def456.new"
    alive.mkdir()
    fd = os.open(alive, os.O_RDONLY)
    fcntl.flock(fd, fcntl.LOCK_EX)
    try:
        with replaced_folder(folder) as tmp:
            (tmp / "a.txt").write_text("x")
        assert not dead.exists() and alive.exists()
        assert (folder / "a.txt").read_text() == "x"
    finally:
        os.close(fd)
