"""The studies run end to end from the public API and write their reports (issue: studies)."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.slow
def test_run_all_writes_every_report(tmp_path):
    proc = subprocess.run([sys.executable, str(ROOT / "studies" / "run_all.py"), str(tmp_path)],
                          capture_output=True, text=True, timeout=600)
    assert proc.returncode == 0, proc.stderr[-2000:]
    for name in ("ch3_beam", "ch4_gantry", "ch5_frame", "appC_verification", "ch6_mast"):
        md = (tmp_path / name / "report.md").read_text()
        page = (tmp_path / name / "report.html").read_text()
        assert "| quantity | thesis | ours | rel. difference | note |" in md
        assert "data:image/png;base64," in page and "http" not in page
    assert not list(tmp_path.rglob(".*.tmp"))


@pytest.mark.slow
def test_run_all_interrupted(tmp_path):
    """SIGINT: exit 130, one line; every report folder left is complete, no unfinished folder remains."""
    import os
    import signal
    import subprocess
    import sys
    import time

    env = {**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)}
    proc = subprocess.Popen([sys.executable, str(ROOT / "studies" / "run_all.py"), str(tmp_path)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    time.sleep(1.5)                       # the pool is running the first studies
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert err.strip().splitlines()[-1] == "interrupted"
    for folder in tmp_path.iterdir():
        assert not folder.name.startswith("."), f"unfinished folder left: {folder.name}"
        assert (folder / "report.html").is_file() and (folder / "report.md").is_file(), folder
