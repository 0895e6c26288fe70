"""The search report opened in a real browser (headless Chromium), offline: the page loads with no
console error and fetches nothing, every interactive figure has drawn its traces, hovering the
recommended set's star shows that set, the decision summary comes first and is short; a screenshot
of it is written under the test's tmp folder.

End to end (a browser process per page), so marked slow.  The browser is ``CMSOC_BROWSER`` or
``chromium`` on PATH.  Without one the tests skip with that reason on a user's machine; CI installs
Chromium and sets CMSOC_REQUIRE_BROWSER=1 (.ci/run), so there a missing browser fails."""

import html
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
from cmsoc.report.search_view import infeasible_reasons

from helpers import with_search

WIDTH = 1280

# before anything else on the page: every error and console.error is recorded
TRAP = """<script>
window.cmsocErrors = [];
window.addEventListener('error', function (e) { window.cmsocErrors.push('error: ' + e.message); });
window.addEventListener('unhandledrejection', function (e) { window.cmsocErrors.push('rejection: ' + e.reason); });
(function () { var err = console.error; console.error = function () {
  window.cmsocErrors.push('console: ' + Array.prototype.join.call(arguments, ' ')); err.apply(console, arguments); }; })();
</script>"""

# after the page's own scripts: wait for every figure, hover the recommended star, report
CHECK = """<script>
(function () {
  function report(extra) {
    var imgs = Array.prototype.slice.call(document.images);
    var figs = Array.prototype.map.call(document.querySelectorAll('div.cmsoc-plot'), function (d) {
      return {id: d.id, kind: d.getAttribute('data-figure'), traces: d.data ? d.data.length : 0,
              drawn: d.querySelectorAll('.scatterlayer .trace').length + d.querySelectorAll('.gl-container canvas, canvas').length,
              points: d.querySelectorAll('.scatterlayer .point').length};
    });
    var summary = document.getElementById('summary');
    var first = document.querySelector('section.decision');
    var out = {images: imgs.length, bad: imgs.filter(function (i) { return !i.complete || i.naturalWidth === 0; }).length,
               figures: figs, errors: window.cmsocErrors,
               resources: performance.getEntriesByType('resource').map(function (r) { return r.name; }),
               first_heading: (document.querySelector('h2') || {}).textContent,
               first_after_heading: document.querySelector('h2').nextElementSibling.className,
               first_table: (document.querySelector('table') || {}).id,
               summary_rows: summary ? summary.rows.length - 1 : -1,
               summary_bottom: summary ? summary.getBoundingClientRect().bottom + window.scrollY : -1,
               cards: document.querySelectorAll('section.decision').length,
               bars: first ? first.querySelectorAll('.bar .track').length : 0,
               card_text: first ? first.querySelector('.facts').textContent : '',
               reasons: Array.prototype.map.call(document.querySelectorAll('p b'), function (b) { return b.textContent; })};
    for (var k in extra) out[k] = extra[k];
    var pre = document.createElement('pre');
    pre.id = 'cmsoc-check';
    pre.textContent = JSON.stringify(out);
    document.body.appendChild(pre);
  }
  (window.cmsocDrawn || Promise.resolve()).then(function () {
    var hover = {};
    var gd = document.querySelector('div.cmsoc-plot[data-figure="front"]');
    if (gd) {
      var i = gd.data.findIndex(function (t) { return t.meta === 'recommended'; });
      hover.star_set = i >= 0 ? gd.data[i].customdata[0] : null;
      if (i >= 0) {
        Plotly.Fx.hover(gd, [{curveNumber: i, pointNumber: 0}]);
      }
      setTimeout(function () {
        var layer = gd.querySelector('.hoverlayer');
        hover.hover_text = layer ? layer.textContent : null;
        report(hover);
      }, 300);
    } else { report(hover); }
  }, function (e) { window.cmsocErrors.push('draw: ' + e); report({}); });
})();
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


def _flags(tmp: Path, height: int = 2400) -> list[str]:
    """Headless, offline: every host name resolves to nothing and every request goes to a dead proxy."""
    return ["--headless", "--no-sandbox", "--disable-gpu", "--disable-quic", "--no-first-run",
            "--disable-background-networking", "--disable-component-update", "--disable-sync",
            "--disable-dev-shm-usage", f"--user-data-dir={tmp / 'profile'}", "--virtual-time-budget=20000",
            "--host-resolver-rules=MAP * ~NOTFOUND", "--proxy-server=127.0.0.1:9", "--hide-scrollbars",
            f"--window-size={WIDTH},{height}"]


def _offline_page(page: str) -> None:
    """Nothing in the page is fetched: no src/href to another place (plotly.js is inlined)."""
    assert not re.search(r"""<(script|link|img|iframe)[^>]+(src|href)\s*=\s*["']?(https?:)?//""", page, re.I)
    assert "cdn.plot.ly/plotly" not in page and "cdn.jsdelivr.net/npm/plotly" not in page
    assert page.count("<script>!function") + page.count("<script>/**") <= 1          # plotly.js once


def browse(report: Path, tmp: Path) -> dict:
    """The page's check result, opened away from its folder (everything is embedded, nothing else is read)."""
    page = report.read_text(encoding="utf-8")
    _offline_page(page)
    probe = tmp / "browser_check.html"
    probe.write_text(page.replace("<head>", "<head>" + TRAP, 1).replace("</body>", CHECK + "</body>"),
                     encoding="utf-8")
    proc = subprocess.run([chromium(), *_flags(tmp), "--dump-dom", probe.as_uri()], capture_output=True, text=True,
                          timeout=240)
    m = re.search(r'<pre id="cmsoc-check">(.*?)</pre>', proc.stdout, re.S)
    assert m, f"no check result in the DOM (exit {proc.returncode}): {proc.stderr[-1500:]}"
    return json.loads(html.unescape(m.group(1)))


def screenshot(report: Path, tmp: Path, height: int = 1400) -> Path:
    """A PNG of the top of the page (the decision summary) at 1,280 px wide."""
    shot = tmp / "decision_summary.png"
    subprocess.run([chromium(), *_flags(tmp, height), f"--screenshot={shot}", report.as_uri()],
                   capture_output=True, text=True, timeout=240)
    assert shot.exists() and shot.stat().st_size > 20_000, "no screenshot"
    return shot


def _check_in_browser(result, out: Path, tmp: Path, structure: str) -> dict:
    got = browse(out / "report.html", tmp)
    assert got["errors"] == [], got["errors"]
    assert got["resources"] == [], got["resources"]                 # offline: nothing fetched
    assert got["images"] == 0 and got["bad"] == 0, got              # the figures are interactive in the page
    kinds = [f["kind"] for f in got["figures"]]
    n = len(result.groups)
    assert kinds.count("front") == n and kinds.count("structure") == n, kinds
    for f in got["figures"]:
        assert f["traces"] >= 2 and f["drawn"] >= 1, f              # drawn: traces in the DOM (SVG or WebGL)
    assert all(f["points"] > 0 for f in got["figures"] if f["kind"] == "front"), got["figures"]
    # the control-stage responses of each group's chosen set (forces and η against t), where it has a solution
    responses = {f["id"]: f for f in got["figures"] if f["kind"] == "response"}
    for g in result.groups:
        cc = g.chosen.control if g.chosen is not None else None
        if cc is None or cc.law is None:
            assert f"response-{g.key}" not in responses
            continue
        f = responses.get(f"response-{g.key}")
        assert f is not None, (g.key, sorted(responses))
        assert f["traces"] == g.n_actuators + g.n_modes and f["drawn"] >= f["traces"], f
    star = got["star_set"]
    chosen = result.groups[0].chosen
    assert star == " ".join(chosen.actuators)
    assert got["hover_text"] and star in got["hover_text"] and "kN" in got["hover_text"], got.get("hover_text")
    assert got["first_heading"] == "Decision summary" and got["first_after_heading"] == "decision", got
    limited = any(g.decision is not None and (g.decision.limits.force is not None or g.decision.limits.force_capacity
                                              or g.decision.limits.stroke is not None) for g in result.groups)
    assert got["cards"] == n and (got["bars"] >= 1 or not limited), got
    assert "Proven:" in got["card_text"] and "Checked:" in got["card_text"] and "Governs:" in got["card_text"]
    assert got["first_table"] == "summary" and got["summary_rows"] == n, got
    assert (out / structure).stat().st_size > 2000                  # the PNGs stay for report.md
    return got


@pytest.mark.slow
def test_mast_report_in_browser(mast_report, tmp_path):
    """frame3d (n_m = 2, n_a = 1, 2): a rotatable structure and a λ–κ figure per group."""
    study, result, folder = mast_report
    got = _check_in_browser(result, folder, tmp_path, "structure_nm2_na2.png")
    assert "Governs: force limit 1.5 kN" in got["card_text"], got["card_text"]     # the fixture's 1500 N, in kN


@pytest.mark.slow
def test_frame_report_in_browser(frame, tmp_path):
    """frame2d (n_m = 3, n_a = 1, 2): a structure and a λ–κ figure per group."""
    study = with_search(frame, modes=(3,), actuators=(1, 2), top=3, near_optimal=0.5)
    result = run_search(study)
    assert all(g.near is not None and g.near.count > 1 for g in result.groups)
    write_search_report(result, tmp_path / "report", study=study)
    got = _check_in_browser(result, tmp_path / "report", tmp_path, "structure_nm3_na2.png")
    recurrence = [f for f in got["figures"] if f["kind"] == "recurrence"]      # the catalogue on the structure
    assert len(recurrence) == len(result.groups) and all(f["points"] > 0 for f in recurrence), got["figures"]


# -- a footbridge-sized truss: 31 members, most checked sets outside the limits ------------------------
def footbridge_toml(modal=(0.072, 0.036, 0.018), stroke=1.9e-4) -> str:
    """A Pratt truss of 31 members (S355, 2.5 m panels), every member an axial actuator, 1 actuator for
    3 modes, every set checked against its member's capacity and a stroke limit."""
    kp = {f"b{i}": (2.5 * i, 0.0) for i in range(9)} | {f"t{i}": (2.5 * i, 2.5) for i in range(1, 8)}
    lines = ([(f"b{i}", f"b{i + 1}", "chord") for i in range(8)] + [(f"t{i}", f"t{i + 1}", "chord") for i in range(1, 7)]
             + [(f"b{i}", f"t{i}", "post") for i in range(1, 8)] + [("b0", "t1", "chord"), ("t7", "b8", "chord")]
             + [(f"t{i}", f"b{i + 1}", "diag") for i in range(1, 4)] + [(f"b{i}", f"t{i + 1}", "diag") for i in range(4, 7)]
             + [("b3", "t4", "diag"), ("t4", "b5", "diag")])
    assert len(lines) == 31
    text = ['title = "Footbridge-sized truss (31 members)"', "[model]", 'type = "frame2d"',
            "[materials.s355]", "E = 210e9", "density = 7850.0", "yield_stress = 3.55e8",
            "[sections.chord]", 'material = "s355"', "area = 1.12e-3", "Iz = 7.4e-7",
            "[sections.post]", 'material = "s355"', "area = 6.0e-4", "Iz = 2.0e-7",
            "[sections.diag]", 'material = "s355"', "area = 6.0e-4", "Iz = 2.0e-7", "[keypoints]"]
    text += [f"{k} = [{x}, {y}]" for k, (x, y) in kp.items()]
    for a, b, s in lines:
        text += ["[[lines]]", f'from = "{a}"', f'to = "{b}"', f'section = "{s}"', "divisions = 2"]
    text += ["[[supports]]", 'nodes = ["b0"]', 'dofs = ["ux", "uy"]', "[[supports]]", 'nodes = ["b8"]',
             'dofs = ["uy"]', "[actuators]", 'A = { between = ["b3", "t4"] }',
             "[control]", "weights = { potential = 1.0, kinetic = 1.0, effort = 1.0 }", "damping_ratio = 0.0",
             "[[cases]]", 'name = "walk"', 'actuators = ["A"]', "modes = 3", f"initial_modal = {list(modal)}",
             "[search]", 'candidates = "members"', "modes = 3", "actuators = 1", "top = 31", 'case = "walk"',
             'force_limit = "capacity"', f"stroke_limit = {stroke}"]
    return "\n".join(text) + "\n"


@pytest.mark.slow
def test_footbridge_report_is_short_and_groups_reasons(tmp_path):
    """31 members, most of them outside the limits: the page is under 3,000 px to the end of the decision
    summary at 1,280 px wide, and every reason a set fails appears once, with its count."""
    path = tmp_path / "footbridge.toml"
    path.write_text(footbridge_toml())
    study = load_study(path)
    result = run_search(study)
    out = tmp_path / "report"
    write_search_report(result, out, study=study)
    g = result.groups[0]
    assert len(g.infeasible) >= 25 and len(g.top) >= 1
    got = _check_in_browser(result, out, tmp_path, "structure.png")
    assert 0 < got["summary_bottom"] < 3000, got["summary_bottom"]
    page = (out / "report.html").read_text(encoding="utf-8")
    reasons = infeasible_reasons(result.to_dict()["groups"][0]["infeasible"])
    assert len(reasons) >= 2 and sum(len(s) for _, s in reasons) == len(g.infeasible)
    for reason, sets in reasons:
        heading = f"{len(sets)} set{'s' if len(sets) != 1 else ''}: {reason}"
        assert got["reasons"].count(heading) == 1, (heading, got["reasons"])
        assert page.count(f"<b>{html.escape(heading)}</b>") == 1
    text = re.sub(r"<script.*?</script>", "", page, flags=re.S)       # what is read (the hover texts aside)
    for r in g.infeasible:                              # no sentence repeated set by set
        for v in r.check.violations:
            assert html.escape(v) not in text
    screenshot(out / "report.html", tmp_path)
