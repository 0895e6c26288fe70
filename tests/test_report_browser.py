"""The search report opened in a real browser (headless Chromium): every image decodes and the
decision summary is the first table.

Chromium is required: CI installs it (.ci/run).  Without it the test fails, unless
CMSOC_ALLOW_NO_BROWSER=1 is set (then it skips) — a missing browser must not pass silently."""

import dataclasses
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import pytest

from cmsoc.config import load_study
from cmsoc.placement.search import run_search
from cmsoc.report.search_report import write_search_report

from helpers import CONFIGS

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
    exe = next((p for p in (shutil.which("chromium"), shutil.which("chromium-browser"), "/usr/bin/chromium")
                if p and Path(p).exists()), None)
    if exe is None:
        if os.environ.get("CMSOC_ALLOW_NO_BROWSER") == "1":
            pytest.skip("chromium not installed (CMSOC_ALLOW_NO_BROWSER=1)")
        pytest.fail("chromium is needed for the browser check of report.html (apt-get install -y chromium; "
                    "set CMSOC_ALLOW_NO_BROWSER=1 to skip)")
    return exe


def _flags(tmp: Path) -> list[str]:
    return ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-dev-shm-usage", f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=15000"]


def browse(report: Path, tmp: Path) -> dict:
    page = report.read_text(encoding="utf-8")
    assert "<script" not in page                                    # the report itself runs no code
    probe = report.with_name("browser_check.html")
    probe.write_text(page.replace("</body>", CHECK + "</body>"), encoding="utf-8")
    proc = subprocess.run([chromium(), *_flags(tmp), "--dump-dom", probe.as_uri()], capture_output=True, text=True,
                          timeout=180)
    m = re.search(r'<pre id="cmsoc-check">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"no check result in the DOM (exit {proc.returncode}): {proc.stderr[-1500:]}"
    import html
    return json.loads(html.unescape(m.group(1)))


@pytest.mark.parametrize("config, modes, actuators, n_images", [
    ("mast.toml", (2,), (1, 2), 4),            # frame3d: a structure and a Pareto figure per group
    ("frame.toml", (3,), (1, 2), 4),
])
def test_report_in_browser(config, modes, actuators, n_images, tmp_path):
    study = load_study(CONFIGS / config)
    study = dataclasses.replace(study, search=dataclasses.replace(study.search, modes=modes, actuators=actuators,
                                                                    top=3))
    result = run_search(study)
    out = tmp_path / "report"
    write_search_report(result, out, study=study)
    got = browse(out / "report.html", tmp_path)
    assert got["images"] == n_images, got
    assert got["bad"] == [] and all(w > 100 for w in got["widths"]), got
    assert got["first_table"] == "summary", got
    assert got["first_heading"] == "Decision summary", got
    assert got["before_summary"] == "H2:Decision summary", got
    assert got["summary_rows"] == len(result.groups), got
    header = got["summary_header"]
    for unit in ("length [m]", "t_ef [s]", "peak force per actuator [N]"):
        assert unit in header, header
    assert (out / "structure_nm{}_na{}.png".format(modes[0], actuators[-1])).stat().st_size > 2000
