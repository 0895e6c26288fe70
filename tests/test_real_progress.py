"""Progress bars (cmsoc.progress): drawn on a terminal, silent elsewhere, never in stdout.

The rich path is tested in process on a console forced to be a terminal
(``Console(force_terminal=True, file=io.StringIO())``); the real terminal, with a Ctrl-C in the
middle of a bar, through a pseudo-terminal (slow).
"""

from __future__ import annotations

import io
import os
import re
import signal
import subprocess
import sys
import time

import pytest

from cmsoc import progress as progress_module
from cmsoc.progress import Progress

from helpers import CONFIGS, ROOT, run_cli, with_search

ANSI = re.compile(r"\x1b\[[0-9;?]*[A-Za-z]")
SECONDS = re.compile(r", \d+(?:\.\d+)? s\)")        # a search group's wall time, different on every run


def _terminal(width: int = 160):
    from rich.console import Console
    buf = io.StringIO()
    return Console(force_terminal=True, file=buf, width=width, color_system="standard"), buf


def _plain(text: str) -> str:
    return ANSI.sub("", text).replace("\r", "\n")


def test_bars_on_a_terminal(beam):
    """One bar per group with its label, percentage, done/total sets and the rate; notes above them."""
    from cmsoc.placement.search import run_search

    console, buf = _terminal()
    with Progress(console=console) as bar:
        result = run_search(with_search(beam, top=2), progress=bar, with_control=False)
        bar.note("an estimate of a long run")
    text = _plain(buf.getvalue())
    label = f"n_m={result.groups[0].n_modes} n_a={result.groups[0].n_actuators}"
    done = [line for line in text.splitlines() if line.startswith(label)]
    assert done, text
    n = result.groups[0].n_sets
    assert "100%" in done[-1] and f"{n}/{n} sets" in done[-1], done[-1]
    assert "an estimate of a long run" in text
    assert "\x1b[?25h" in buf.getvalue()            # the cursor is shown again when the bars stop


def test_each_label_keeps_its_own_bar_and_detail_is_shown():
    """A new label starts a bar below; the last one stays where it was reported (a branch and bound
    stopped at its time limit is not drawn at 100 %)."""
    console, buf = _terminal()
    with Progress(console=console, unit="steps") as bar:
        bar("local search", 10, 0)              # a total not known in advance
        bar("group A", 5, 10)
        bar.detail("group A", "1,234 nodes, best 3.42")
        bar("group B", 1, 4)
        bar.task("group C")(2, 2)
    text = _plain(buf.getvalue())
    last = {}
    for line in text.splitlines():
        for name in ("group A", "group B", "group C"):
            if line.startswith(name):
                last[name] = line
    assert " 50%" in last["group A"] and "5/10 steps" in last["group A"] and "1,234 nodes" in last["group A"]
    assert " 25%" in last["group B"] and "1/4 steps" in last["group B"] and "2/2 steps" in last["group C"]


def test_silent_without_a_terminal_and_when_quiet(capsys):
    """stdout and stderr captured (not terminals): no bar, no control characters, nothing imported
    from rich; quiet: no bar even on a terminal.  Notes are written in every case."""
    bar = Progress()
    assert not bar.enabled
    bar("n_m=3 n_a=2", 5, 10)
    bar.detail("n_m=3 n_a=2", "x")
    bar.note("a note")
    bar.close()
    out, err = capsys.readouterr()
    assert out == "" and err == "a note\n"
    console, buf = _terminal()
    quiet = Progress(quiet=True, console=console)
    quiet("g", 1, 2)
    quiet.close()
    assert not quiet.enabled and buf.getvalue() == ""


@pytest.mark.slow
def test_stdout_is_the_same_with_and_without_the_bar(capsys, tmp_path, monkeypatch):
    """search on a (forced) terminal draws its bars on stderr's console; stdout — the summary lines — is
    byte for byte what --quiet prints (but for the group's seconds)."""
    console, buf = _terminal()
    monkeypatch.setattr(progress_module, "_terminal", lambda stream: True)
    monkeypatch.setattr(progress_module, "_stderr_console", lambda: console)
    code, with_bar, err = run_cli(capsys, "search", CONFIGS / "beam.toml", "--out", tmp_path / "a")
    assert code == 0, err
    assert "100%" in _plain(buf.getvalue()) and "sets" in _plain(buf.getvalue())
    assert "\x1b" not in with_bar and "━" not in with_bar
    chars = len(buf.getvalue())
    code, quiet, err = run_cli(capsys, "search", CONFIGS / "beam.toml", "--out", tmp_path / "a", "--quiet")
    assert code == 0, err
    assert len(buf.getvalue()) == chars                # --quiet: nothing more drawn
    assert SECONDS.sub("", with_bar) == SECONDS.sub("", quiet)


def test_ctrl_c_in_a_bar_stops_it_and_exits_130(capsys, tmp_path, monkeypatch):
    """A KeyboardInterrupt raised while a bar is drawn: the display is stopped (its refresh thread
    joined, the cursor shown), the command prints 'interrupted' and returns 130, no report is written."""
    import cmsoc.placement.search as search_module

    console, buf = _terminal()
    monkeypatch.setattr(progress_module, "_terminal", lambda stream: True)
    monkeypatch.setattr(progress_module, "_stderr_console", lambda: console)
    seen = []

    def interrupted(study, progress=None, **kw):
        progress("n_m=2 n_a=1", 10, 99)
        seen.append(progress)
        raise KeyboardInterrupt
    monkeypatch.setattr(search_module, "run_search", interrupted)
    code, out, err = run_cli(capsys, "search", CONFIGS / "beam.toml", "--out", tmp_path / "r")
    assert code == 130 and err.strip().endswith("interrupted") and out == ""
    bars = seen[0]._bars
    assert not bars.live.is_started and "\x1b[?25h" in buf.getvalue()
    assert not (tmp_path / "r").exists()


def test_rich_is_imported_only_for_a_bar():
    code = ("import sys, cmsoc.cli, cmsoc.progress; p = cmsoc.progress.Progress(); p('g', 1, 2); p.note('n'); "
            "p.close(); print([m for m in sys.modules if m.split('.')[0] == 'rich'])")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, check=True)
    assert out.stdout.strip() == "[]", out.stdout


# -- a real terminal ---------------------------------------------------------------------------------
def _pty_run(argv, env, until=None, timeout=120.0):
    """Run ``cmsoc-place ARGV`` on a pseudo-terminal (stdin, stdout, stderr): (status, everything
    printed).  ``until(text, proc)`` is called as output arrives (to send a signal)."""
    import pty
    import select

    master, slave = pty.openpty()
    proc = subprocess.Popen([sys.executable, "-c", "from cmsoc.cli import run; run()", *map(str, argv)],
                            stdin=slave, stdout=slave, stderr=slave, env=env, cwd=ROOT, close_fds=True)
    os.close(slave)
    chunks, t0 = [], time.monotonic()
    try:
        while time.monotonic() - t0 < timeout:
            ready, _, _ = select.select([master], [], [], 0.2)
            if ready:
                try:
                    data = os.read(master, 65536)
                except OSError:          # the child closed the terminal
                    break
                if not data:
                    break
                chunks.append(data.decode("utf-8", "replace"))
                if until is not None:
                    until("".join(chunks), proc)
            elif proc.poll() is not None:
                break
        status = proc.wait(timeout=30)
    finally:
        os.close(master)
        if proc.poll() is None:
            proc.kill()
    return status, "".join(chunks)


@pytest.mark.slow
def test_a_real_terminal_shows_the_bar_and_ctrl_c_exits_130(tmp_path):
    """On a pseudo-terminal the search draws its bar; SIGINT once the bar is up (and the readiness line
    written) ends the run with 130 and 'interrupted', the cursor restored."""
    ready = tmp_path / "ready"
    env = dict(os.environ, CMSOC_READY_FILE=str(ready), COLUMNS="150")
    status, text = _pty_run(["search", CONFIGS / "beam.toml", "--out", tmp_path / "beam"], env)
    assert status == 0, text
    assert "━" in text and "sets" in text and "decision summary:" in text
    sent = []

    def interrupt(text, proc):
        if not sent and "━" in text and ready.exists() and "ready" in ready.read_text():
            proc.send_signal(signal.SIGINT)
            sent.append(time.monotonic())
    status, text = _pty_run(["search", CONFIGS / "frame.toml", "--out", tmp_path / "frame"], env, until=interrupt)
    assert sent, text
    assert status == 130 and "interrupted" in text, text
    assert "\x1b[?25h" in text                       # rich showed the cursor again
    assert not (tmp_path / "frame").exists()


def test_loops_over_cases_draw_a_transient_bar(capsys, monkeypatch):
    """control on a (forced) terminal: a bar counts the cases and is removed when done; --quiet draws
    none; stdout is the same."""
    console, buf = _terminal()
    monkeypatch.setattr(progress_module, "_terminal", lambda stream: True)
    monkeypatch.setattr(progress_module, "_stderr_console", lambda: console)
    code, out, err = run_cli(capsys, "control", CONFIGS / "gantry.toml")
    assert code == 0, err
    drawn = _plain(buf.getvalue())
    assert "control stage" in drawn and "cases" in drawn
    assert "\x1b[?25h" in buf.getvalue() and buf.getvalue().endswith("\x1b[2K")   # stopped, line erased
    size = len(buf.getvalue())
    code, quiet, err = run_cli(capsys, "control", CONFIGS / "gantry.toml", "--quiet")
    assert code == 0 and quiet == out and len(buf.getvalue()) == size


def test_newmark_reports_its_steps_to_the_end(frame):
    """verify_case(progress=...) follows a Newmark run: step counts that only grow, about 200 reports,
    the last one the whole run (round(t_end/dt) steps)."""
    from cmsoc import verify_case

    seen = []
    verify_case(frame, frame.case("verify2"), method="newmark", t_end=0.02, progress=lambda d, t: seen.append((d, t)))
    n_steps = round(0.02 / frame.verification.dt)
    assert seen[-1] == (n_steps, n_steps) and all(t == n_steps for _, t in seen)
    assert [d for d, _ in seen] == sorted(d for d, _ in seen) and 100 <= len(seen) <= 202
