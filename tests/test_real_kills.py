"""Output folders under SIGKILL and concurrent runs: the folder is the old one or the new one, never a
mix and never missing; the next run removes what a kill left beside it; two runs on the same folder end
with one complete report.  The kills land where they hurt (readiness lines of cmsoc.interrupts): inside
the report writer, at the swap, inside the figure writer."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import ROOT, subprocess_env, wait_ready

FRAME = ROOT / "configs" / "frame.toml"
BEAM = ROOT / "configs" / "beam.toml"
CLI = [sys.executable, "-m", "cmsoc.cli"]          # the console entry: its signal handling and readiness


def _config(tmp_path: Path, top: int) -> Path:
    """The beam's placement search (1 s) with another ``top``: two runs whose reports differ."""
    text = BEAM.read_text().replace("top = 5\n", f"top = {top}\n", 1)
    path = tmp_path / f"beam_top{top}.toml"
    path.write_text(text)
    return path


def _snapshot(folder: Path) -> dict[str, bytes] | None:
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())} if folder.exists() else None


def _run(*argv, env=None, cwd=None) -> subprocess.Popen:
    return subprocess.Popen([*CLI, *map(str, argv)], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env=env or subprocess_env(), cwd=cwd, text=True)


def _leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.parent.iterdir() if p.name.startswith(f".{folder.name}."))


def _kill_at(tmp_path: Path, argv, where: str | None, delay: float = 0.0) -> None:
    """Start ``cmsoc-place ARGV``, wait until it enters ``where`` (a readiness line; None: its start,
    then ``delay`` seconds) and SIGKILL it."""
    import time
    ready = tmp_path / f"ready_{abs(hash((where, delay)))}"
    env = subprocess_env(CMSOC_READY_FILE=str(ready), **({"CMSOC_READY_AT": where} if where else {}))
    proc = _run(*argv, env=env)
    wait_ready(proc, ready)
    time.sleep(delay)
    proc.send_signal(signal.SIGKILL)
    proc.communicate(timeout=30)


@pytest.mark.slow
def test_sigkill_during_search_out_leaves_old_or_new(tmp_path):
    """Killed inside the report writer and, a second time, at the swap: the folder is the old report (an
    earlier run's files) or the new one, whole (the new one: what the next, complete run of the same search
    writes); that next run leaves nothing beside the folder."""
    folder = tmp_path / "out"
    folder.mkdir()
    for name in ("report.md", "report.html", "ranking.csv", "pareto.png"):      # an earlier run's report
        (folder / name).write_bytes(b"old " + name.encode())
    old = _snapshot(folder)
    cfg = _config(tmp_path, 2)
    after = []
    for where in ("cmsoc.report.search_report:write_search_report", "cmsoc.report.files:_exchange"):
        _kill_at(tmp_path, ("search", cfg, "--out", folder, "--quiet"), where)
        after.append(_snapshot(folder))
    proc = _run("search", cfg, "--out", folder, "--quiet")
    assert proc.wait(120) == 0, proc.stderr.read()
    new = _snapshot(folder)
    assert old != new
    assert all(snap in (old, new) for snap in after), "a mixed report after a kill"
    assert _leftovers(folder) == []


@pytest.mark.slow
def test_sigkill_during_control_plots(tmp_path):
    """`control --plots` killed while it saves figures: the folder holds the old figures or the new,
    and the next run leaves nothing beside it."""
    folder = tmp_path / "plots"
    folder.mkdir()
    for name in ("old_a.png", "old_b.svg"):           # an earlier run's figures
        (folder / name).write_bytes(name.encode())
    argv = ("control", ROOT / "configs" / "gantry.toml", "--case", "caseB", "--plots", folder)
    old = _snapshot(folder)
    _kill_at(tmp_path, argv, "cmsoc.report.files:save_figure")
    assert _snapshot(folder) == old
    left = _leftovers(folder)                          # the kill left its temporary folder ...
    assert left and all(name.endswith(".new") for name in left)
    proc = _run(*argv)
    assert proc.wait(120) == 0
    assert _leftovers(folder) == []                    # ... which the next run removes
    assert _snapshot(folder).keys() and not set(_snapshot(folder)) & set(old)


@pytest.mark.slow
def test_concurrent_runs_end_with_one_complete_report(tmp_path):
    """Two searches (top 5 and top 2) on the same --out at once: both finish, the folder is one whole
    report (its ranking has the rows of one of them, its files are a report's), nothing left beside it."""
    folder = tmp_path / "out"
    procs = [_run("search", _config(tmp_path, top), "--out", folder, "--quiet") for top in (5, 2)]
    codes = [p.wait(180) for p in procs]
    assert codes == [0, 0], [p.stderr.read() for p in procs]
    files = _snapshot(folder)
    assert {"report.md", "report.html", "ranking.csv"} <= set(files)
    tops = [ln for ln in files["ranking.csv"].decode().splitlines()[1:] if ln.split(",")[2] == "top"]
    assert len(tops) in (5, 2)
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
