"""The search report opened in a real browser (headless Chromium): every image decodes and the
decision summary is the first table.

End to end (a browser process per page), so marked slow.  The browser is ``CMSOC_BROWSER`` or
``chromium`` on PATH.  Without one the tests skip with that reason on a user's machine; CI installs
Chromium and sets CMSOC_REQUIRE_BROWSER=1 (.ci/run), so there a missing browser fails."""

import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from cmsoc.placement.search import run_search
from cmsoc.report.search_report import write_search_report

from helpers import with_search

CHECK = """<script>
window.addEventListener('load', function () {
  var imgs = Array.prototype.slice.call(document.images);
  var bad = imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; })
                .map(function (i) { return i.alt; });
  var tables = document.querySelectorAll('table');
  var h2 = document.querySelector('h2');
  var summary = document.getElementById('summary');
  var out = {images: imgs.length, bad: bad, widths: imgs.map(function (i) { return i.naturalWidth; }),
             first_table: tables.length ? tables[0].id : null, first_heading: h2 ? h2.textContent : null,
             summary_rows: summary ? summary.rows.length - 1 : -1,
             summary_header: summary ? Array.prototype.map.call(summary.rows[0].cells,
                                                                function (c) { return c.textContent; }) : [],
             before_summary: summary ? summary.previousElementSibling.tagName + ':' +
                                       summary.previousElementSibling.textContent : null};
  var pre = document.createElement('pre');
  pre.id = 'cmsoc-check';
  pre.textContent = JSON.stringify(out);
  document.body.appendChild(pre);
});
</script>"""


def chromium() -> str:
    """The browser: ``CMSOC_BROWSER`` if set, else ``chromium`` / ``chromium-browser`` on PATH, nowhere else.
    Absent, the test skips with its reason — unless ``CMSOC_REQUIRE_BROWSER=1`` (set by .ci/run): then it fails,
    so CI cannot pass without the browser check."""
    named = os.environ.get("CMSOC_BROWSER")
    exe = named if named else (shutil.which("chromium") or shutil.which("chromium-browser"))
    if exe is None or not Path(exe).exists():
        why = (f"CMSOC_BROWSER={named!r} does not exist" if named else
               "chromium not found on PATH (install it, or name it with CMSOC_BROWSER)")
        if os.environ.get("CMSOC_REQUIRE_BROWSER") == "1":
            pytest.fail(f"{why}; the browser check of report.html is required here (CMSOC_REQUIRE_BROWSER=1)")
        pytest.skip(f"{why}: the browser check of report.html is skipped")
    return exe


def _flags(tmp: Path) -> list[str]:
    return ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-dev-shm-usage", f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=15000"]


def browse(report: Path, tmp: Path) -> dict:
    """The page's check result, opened away from its folder (the figures are embedded, nothing else is read)."""
    page = report.read_text(encoding="utf-8")
    assert "<script" not in page                                    # the report itself runs no code
    probe = tmp / "browser_check.html"
    probe.write_text(page.replace("</body>", CHECK + "</body>"), encoding="utf-8")
    proc = subprocess.run([chromium(), *_flags(tmp), "--dump-dom", probe.as_uri()], capture_output=True, text=True,
                          timeout=180)
    m = re.search(r'<pre id="cmsoc-check">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"no check result in the DOM (exit {proc.returncode}): {proc.stderr[-1500:]}"
    import html
    return json.loads(html.unescape(m.group(1)))


def _check_in_browser(result, out: Path, tmp: Path, n_images: int, structure: str) -> None:
    got = browse(out / "report.html", tmp)
    assert got["images"] == n_images, got
    assert got["bad"] == [] and all(w > 100 for w in got["widths"]), got
    assert got["first_table"] == "summary", got
    assert got["first_heading"] == "Decision summary", got
    assert got["before_summary"] == "H2:Decision summary", got
    assert got["summary_rows"] == len(result.groups), got
    header = got["summary_header"]
    for unit in ("length [m]", "t_ef [s]", "peak force per actuator [N]"):
        assert unit in header, header
    assert (out / structure).stat().st_size > 2000


@pytest.mark.slow
def test_mast_report_in_browser(mast_report, tmp_path):
    """frame3d (n_m = 2, n_a = 1, 2): a structure and a Pareto figure per group."""
    study, result, folder = mast_report
    _check_in_browser(result, folder, tmp_path, 4, "structure_nm2_na2.png")


@pytest.mark.slow
def test_frame_report_in_browser(frame, tmp_path):
    """frame2d (n_m = 3, n_a = 1, 2): a structure and a Pareto figure per group."""
    study = with_search(frame, modes=(3,), actuators=(1, 2), top=3)
    result = run_search(study)
    write_search_report(result, tmp_path / "report", study=study)
    _check_in_browser(result, tmp_path / "report", tmp_path, 4, "structure_nm3_na2.png")
