"""The studies (studies/*.py), each run in process through its run(out): the report is written whole
and self-contained, and one number of its comparison table — as the report prints it — agrees with
the thesis.

The report prints our value to 4 significant digits (cmsoc.report.document), the thesis' value as
cmsoc.thesis records it; the check allows the thesis value's own tolerance (half a unit of its last
printed digit, or the looser one its note justifies) plus half a unit of the report's 4th digit.
"""

import importlib
import math
import signal
import subprocess
import sys

import pytest

from cmsoc import thesis as th
from helpers import ROOT, subprocess_env, wait_ready

STUDIES = ROOT / "studies"

# study: (heading of the report section, quantity row, the thesis value it reproduces)
CHECKS = {
    "ch3_beam": ("λ and κ against the closed forms", "λ at x/L = 0.3333",
                 th.Value(1.0, "§3.2.2: λ = 1/(2cos(πx/L)) = 1 at the third points (exact)")),
    "ch4_gantry": ("Case B", "α1", th.GANTRY_B.alpha[0]),
    "ch5_frame": ("Structural stage", "case1 κ", th.TABLE_5_1["case1"].kappa),
    "appC_verification": ("§5.4", "residual vibration frequency [Hz]", th.APPC_RESIDUAL_HZ),
    "ch6_mast": ("Frequencies", "ω1 [rad/s], xz bending", th.MAST_OMEGA[0]),
}


def printed_row(md: str, heading: str, quantity: str) -> list[str]:
    """The cells (quantity, thesis, ours, rel. difference, note) of the one row ``quantity`` in the
    section of report.md whose heading starts with ``heading``."""
    sections = [s for s in md.split("\n## ") if s.startswith(heading)]
    assert len(sections) == 1, f"{len(sections)} sections '{heading}…'"
    rows = [line[2:-2].split(" | ") for line in sections[0].splitlines() if line.startswith(f"| {quantity} | ")]
    assert len(rows) == 1, f"{len(rows)} rows '{quantity}' under '{heading}'"
    return rows[0]


def half_unit(text: str) -> float:
    """Half a unit of the last digit of a number printed with 4 significant digits ('{:.4g}')."""
    x = float(text)
    return 0.0 if x == 0 else 0.5 * 10.0 ** (math.floor(math.log10(abs(x))) - 3)


@pytest.fixture
def study_module(monkeypatch):
    monkeypatch.syspath_prepend(str(STUDIES))          # the studies import their _common module
    return lambda name: importlib.import_module(name)


@pytest.mark.slow
@pytest.mark.parametrize("name", list(CHECKS))
def test_study_report(study_module, name, tmp_path):
    files = study_module(name).run(tmp_path / name)
    assert {p.name for p in files} >= {"report.md", "report.html"}
    md = (tmp_path / name / "report.md").read_text(encoding="utf-8")
    page = (tmp_path / name / "report.html").read_text(encoding="utf-8")
    assert "| quantity | thesis | ours | rel. difference | note |" in md
    assert "data:image/png;base64," in page and "http" not in page        # figures embedded, no links
    assert not list(tmp_path.rglob(".*.tmp"))
    heading, quantity, value = CHECKS[name]
    _, thesis, ours, _, _ = printed_row(md, heading, quantity)
    assert float(thesis) == pytest.approx(value.printed, abs=half_unit(thesis))
    assert abs(float(ours) - value.expected) <= value.tolerance + half_unit(ours), \
        f"{name}: {quantity} = {ours} (printed), thesis {value.expected} ± {value.tolerance:.3g} ({value.source})"


def test_every_study_is_checked(study_module):
    assert sorted(CHECKS) == sorted(study_module("run_all").STUDIES)


@pytest.mark.slow
def test_run_all_interrupted(tmp_path):
    """run_all.py interrupted once its first study has begun (the worker's readiness line): exit 130,
    one line; every report folder left is complete, no unfinished folder remains."""
    ready = tmp_path / "ready"
    out = tmp_path / "out"
    proc = subprocess.Popen([sys.executable, str(STUDIES / "run_all.py"), str(out)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=subprocess_env(CMSOC_READY_FILE=str(ready)))
    wait_ready(proc, ready)                   # a worker installed its handler: a study is running
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted"
    for folder in out.iterdir() if out.exists() else ():
        assert not folder.name.startswith("."), f"unfinished folder left: {folder.name}"
        assert (folder / "report.html").is_file() and (folder / "report.md").is_file(), folder
