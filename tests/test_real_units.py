"""Every number the command line prints carries a unit, or is a quantity named as dimensionless.

The terminal output of each subcommand (docs/cli.md lists them) is run in process on the shipped
configs and walked for number tokens.  A token passes when

* a unit follows it (``0.4789 s``, ``130.7 N``, ``0.8215 √kg``, ``9.966 J·s``, ``15 %``), or it is a
  count (``393 candidates``, ``4 modes``, ``5 checked sets``), or part of a tuple with its unit after
  it (``(0, 0.4)–(1, 2.6) m``);
* it stands in a table column whose header has a unit (``omega [rad/s]``) or names a dimensionless
  quantity, or under a block header with a unit (``strain energy [% of mode]:``);
* a dimensionless label of :data:`DIMENSIONLESS` precedes it (λ, residuals, relative differences,
  indices...), each with the reason it has no unit.

Names are not numbers: actuator and candidate names (``F1``, ``1-19``, ``x=0.33L``), DOF labels
(``27.ux``), equation, section and chapter references (``(2.8)``, ``§3.2.2``, ``Chapter 5``) and the
paths of the run are removed first.  The plots' counterpart (every axis label with a unit, ±F_max on
a limited maneuver, supports by kind, the top sets of a fully actuated group apart) is at the end.
"""

from __future__ import annotations

import re

import numpy as np
import pytest

from helpers import CONFIGS, run_cli

# -- what the walk accepts -------------------------------------------------------------------------
UNITS = ("s⁻¹", "rad/s", "rad", "Hz", "N", "m·√kg", "m", "s", "J·s", "J", "√kg", "kg", "%", "L")
UNIT_AFTER = re.compile(r"^ ?(?:" + "|".join(re.escape(u) for u in sorted(UNITS, key=len, reverse=True))
                        + r"|kg\^[\d.]+)(?![\w/])")
COUNT_AFTER = re.compile(r"^ (?:\w+ )?(?:candidates|sets?|modes?|DOFs|intervals|degenerate|nodes?|elements?|"
                         r"actuators|cases|steps|more|workers|files)\b|^ of (?:the )?\d+ (?:\w+ )?(?:DOFs|sets|modes)\b|^ of them\b"
                         r"|^ (?:vector|point|between|position)\b"        # '400 vector, 3 between' (actuator kinds)
                         r"|^-[a-z]")           # '42 of the 49 DOFs', 'the 4-mode model'
# dimensionless quantities, by the label in front of them (the text before the number ends with it)
DIMENSIONLESS = {
    r"(?<!Re )λ ?=? ?": "λ = |m_0|/|m_nc|, a ratio of two minors in the same unit (not an eigenvalue 'Re λ')",
    r"max residual ": "relative residual ‖Kφ − ω²Mφ‖ / ((‖K‖ + ω²‖M‖)‖φ‖)",
    r"\bgap ": "the proven gap: κ_best/κ_bound − 1, or a difference of scores (ln of κ ratios)",
    r"\bmode\(?s?\)? ": "a mode's index",
    r"\bmodes? \d+(?:, \d+)*(?: and |, )": "a list of mode indices",
    r"\b(?:n_m|n_a|n_v|n_c) ?[=+≤] ?": "numbers of modes and actuators, and sums of them",
    r"\btop ": "a rank",
    r"σ_min/σ_max = ": "a ratio of singular values",
    r"≤ ": "the threshold of the ratio before it",
    r"\bat most ": "a count of modes or sets that follows",
    r"utilisation \(?": "a utilisation, value/limit (the decision's closest set)",
}
BEFORE = re.compile("(?:" + "|".join(DIMENSIONLESS) + r")$")
EXPRESSION_AFTER = re.compile(r"^ ?[×/·] ?[^\d\s]")       # a coefficient in a formula: 3.5/α_min, 3 × ω_2
RELATIVE_AFTER = re.compile(r"^ relative\b|^[^;:]*\(relative\)")
TABLE_DIMENSIONLESS = {"mode": "index", "rank": "index", "lambda": "λ (see above)", "residual": "relative residual",
                       "util.": "utilisation, value/limit", "n_m": "count", "n_a": "count"}

NUMBER = re.compile(r"(?<![\w.\-^])(?<!\d-)[-+−]?(?:\d{1,3}(?:,\d{3})+|\d+)(?:\.\d+)?(?:e[-+]\d+)?(?!\.?\w)(?!-\d)")
# names and references with digits that are not quantities
NAMES = [re.compile(p) for p in (
    r"\(\d+\.\d+[a-z]?\)",                       # equation references (2.8), (3.5a)
    r"§[\d.]*\d", r"\b(?:Chapter|Figure|Table|Appendix|Example) [\dA-C][\d.\-]*",
    r"\b\d+-\d+\b",                              # node pairs 1-19, keypoint pairs
    r"\bη\(\d\)|\bx\(\d\)|\bq\(\d\)",            # initial values η(0)
)]
TUPLE_WITH_UNIT = re.compile(r"\([^()]*\)(?:–\([^()]*\))*(?= (?:m|rad|m·√kg)\b)")
HEADER_FIELD = re.compile(r"\S+(?: \[[^\]]*\])?")


def _header(line: str) -> bool:
    """A table header: several fields, no number outside its brackets."""
    bare = re.sub(r"\[[^\]]*\]", "", line)
    return len(bare.split()) >= 3 and not NUMBER.search(bare) and not line.rstrip().endswith(":")


def _block_unit(line: str) -> bool:
    """'strain energy [% of mode]: m1  m2': the rows under it are in that unit."""
    return bool(re.match(r"^\S[^:]*\[[^\]]+\]: ", line))


def unitless_numbers(text: str) -> list[tuple[str, str]]:
    """(line, token) of every number that has neither a unit nor a dimensionless label."""
    bad = []
    header, block = None, False
    for raw in text.splitlines():
        line = raw
        for pat in NAMES:
            line = pat.sub(lambda m: "#" * len(m.group()), line)
        line = TUPLE_WITH_UNIT.sub(lambda m: re.sub(r"[\d.]", "#", m.group()), line)
        if _block_unit(raw):
            header, block = None, True
            continue
        if _header(raw):
            header, block = raw, False
            continue
        block = block and raw.startswith(" ")      # a block's rows are indented; a table's last to the next header
        for m in NUMBER.finditer(line):
            after, before = line[m.end():], line[:m.start()]
            if m.group() == "0" and re.search(r"[=>≠] $", before):
                continue                           # 'Qd = 0', 'Qd > 0': zero needs no unit
            if (UNIT_AFTER.match(after) or COUNT_AFTER.match(after) or BEFORE.search(before)
                    or EXPRESSION_AFTER.match(after) or RELATIVE_AFTER.match(after)):
                continue
            if block:
                continue
            if header is not None and _column_ok(header, m.end()):
                continue
            bad.append((raw, m.group()))
    return bad


def _column_ok(header: str, end: int) -> bool:
    """The header field right-aligned with the number ends at the same column and has a unit or
    names a dimensionless quantity."""
    for f in HEADER_FIELD.finditer(header):
        if f.end() == end:
            return "[" in f.group() or f.group() in TABLE_DIMENSIONLESS
    return False


# -- the walker's own checks: it finds what it should ------------------------------------------------
@pytest.mark.parametrize("line, missing", [
    ("caseA: peak |F|: Fa = 3.569 N   J = 9.96612", ["9.96612"]),
    ("  max |output|: x = 5, Ltheta = 0.2831", ["5", "0.2831"]),
    ("verify2: modal, 4 modes; max |error| 0.005049 (relative 0.1532) at 7.ux, 38.uy", ["0.005049", "0.1532"]),
    ("  t_ef = 0.4789 s   J = 0.1551 J·s   peak |F|: F1 = 130.7 N", []),
    ("  n_m = 3, n_a = 2: recommended 1-19 9-36; λ 0.9934, κ 3.417 kg, cost 0.08 J·s", []),
    ("  4-35: (0, 0.4)–(1, 2.6) m, length 2.42 m", []),
    ("  4-35: (0, 0.4)–(1, 2.6), 2.42 m", ["0", "0.4", "1", "2.6"]),
    ("mode(s) 1 are rigid-body (zero-frequency) modes; J (3.7) of Chapter 5, §3.2.2", []),
])
def test_the_walker_finds_numbers_without_units(line, missing):
    assert [t for _, t in unitless_numbers(line)] == missing


def test_the_walker_reads_table_columns():
    table = ("mode  omega [rad/s]     f [Hz]  residual\n"
             "   1        27.5650     4.3871   1.3e-17\n"
             "case       n_m n_a       lambda        kappa  actuators\n"
             "case1        3   1       0.1468        7.588  F1\n")
    assert [t for _, t in unitless_numbers(table)] == ["7.588"]          # kappa without its unit


# -- every subcommand --------------------------------------------------------------------------------
QUICK = [
    ("modes", "frame.toml"), ("modes", "gantry.toml"), ("modes", "beam.toml"),
    ("modes", "../tests/data/real/portal_frame2d.toml"), ("modes", "frame.toml", "--count", "6"),
    ("structural", "frame.toml"), ("structural", "gantry.toml"), ("structural", "beam.toml"),
    ("control", "gantry.toml"), ("control", "beam.toml"), ("control", "frame.toml", "--case", "case7"),
    ("verify", "frame.toml"), ("verify", "frame.toml", "--case", "spill2"), ("verify", "gantry.toml"),
    ("maneuver", "gantry.toml"), ("maneuver", "gantry.toml", "--method", "qp"),
    ("maneuver", "gantry.toml", "--method", "qp", "--horizon", "5"),
    ("search", "beam.toml", "--out", "{tmp}/beam", "--quiet"),
    ("export", "frame.toml", "--out", "{tmp}/export"),
]
SLOW = [
    ("control", "frame.toml"), ("maneuver", "frame.toml", "--case", "maneuver1"),
    ("verify", "frame.toml", "--method", "newmark"),
    ("search", "frame.toml", "--out", "{tmp}/frame", "--quiet"),
    ("modes", "mast.toml"),
    ("search", "{tmp}/mast.toml", "--out", "{tmp}/mast", "--quiet"),   # limits: capacity, closest sets
]


@pytest.fixture
def small_mast(tmp_path):
    """configs/mast.toml with a search of 2 modes and 1–2 actuators (its capacity limits kept), beside
    the original so that its paths still resolve."""
    text = (CONFIGS / "mast.toml").read_text(encoding="utf-8")
    assert text.count("modes = [2, 3]\nactuators = [1, 2, 3]") == 1
    (tmp_path / "mast.toml").write_text(text.replace("modes = [2, 3]\nactuators = [1, 2, 3]",
                                                     "modes = [2]\nactuators = [1, 2]"), encoding="utf-8")


def _run(capsys, tmp_path, argv):
    args = [a.format(tmp=tmp_path) for a in argv]
    args[1] = str(CONFIGS / args[1])           # an absolute path ({tmp}/...) stays as it is
    code, out, err = run_cli(capsys, *args)
    assert code == 0, err
    return out.replace(str(tmp_path), "<DIR>")


@pytest.mark.parametrize("argv", [pytest.param(a, id=" ".join(a)) for a in QUICK]
                         + [pytest.param(a, id=" ".join(a), marks=pytest.mark.slow) for a in SLOW])
def test_every_printed_number_has_a_unit(argv, capsys, tmp_path, request):
    if "{tmp}/mast.toml" in argv:
        request.getfixturevalue("small_mast")
    out = _run(capsys, tmp_path, argv)
    assert out.strip()
    bad = unitless_numbers(out)
    assert not bad, "numbers without a unit:\n" + "\n".join(f"  {tok!r} in {line!r}" for line, tok in bad)


def test_kappa_unit_written_once_and_explained(capsys, tmp_path):
    """structural: the κ column says kg^(n_a/2) and one line below the table spells it out per n_a
    (no 'kg^1': n_a = 2 is kg)."""
    out = _run(capsys, tmp_path, ("structural", "frame.toml"))
    assert out.count("kg^(n_a/2)") == 2 and "kg^1 " not in out and "kg^1\n" not in out
    assert out.splitlines()[-1].endswith("here n_a = 1: √kg, n_a = 2: kg")


def test_kappa_unit_exponent(tmp_path):
    """κ in kg^(n_a/2), checked on the model rather than on the formula: the gantry with every mass
    (and stiffness, so that ω stays) × c has mass-normalised modes Φ/√c, so κ of its one-actuator
    caseA grows by c^½ and of its two-actuator caseD by c^1 — the exponent n_a/2."""
    from cmsoc.cases import structural_case
    from cmsoc.config import load_study
    from cmsoc.report.plots import kappa_unit
    from helpers import mutate, write_config

    assert [kappa_unit(n) for n in (1, 2, 3, 4)] == ["√kg", "kg", "kg^1.5", "kg^2"]
    c = 4.0
    base = load_study(CONFIGS / "gantry.toml")
    heavy = load_study(write_config(tmp_path, mutate(
        (CONFIGS / "gantry.toml").read_text(encoding="utf-8"), ("mass = [[2.0, -1.0], [-1.0, 1.0]]", "mass = [[8.0, -4.0], [-4.0, 4.0]]"),
        ("stiffness = [[0.0, 0.0], [0.0, 9.8]]", "stiffness = [[0.0, 0.0], [0.0, 39.2]]"))))
    np.testing.assert_allclose(heavy.modes.omega, base.modes.omega, rtol=1e-12, atol=1e-12)
    for name in ("caseA", "caseD"):
        k0 = structural_case(base, base.case(name))
        k1 = structural_case(heavy, heavy.case(name))
        assert k1.effort_parameter / k0.effort_parameter == pytest.approx(c ** (k0.n_actuators / 2), rel=1e-9)


def test_cost_unit_is_energy_times_time(frame):
    """J in J·s.  With the energy-form weights (2.8) the only dimensional inputs of J are η(0)
    [m·√kg], B̂ [kg^-½] and ω [1/s]; J·s = kg·m²/s then forces J ∝ ω¹ at fixed η(0) and B̂ (an energy,
    kg·m²/s², would go as ω²).  Checked: the frame's case2 with every ω × 2 costs twice as much."""
    import dataclasses

    from cmsoc import control as ctl
    from cmsoc.cases import initial_state, modal_problem

    case = frame.case("case2")
    x0, _ = initial_state(frame, case)
    costs = []
    for scale in (1.0, 2.0):
        p = modal_problem(frame, case)
        omega = p.omega * scale
        Qd, Qv, R = ctl.energy_weights(omega, 1.0, 1.0, 1.0)
        p = dataclasses.replace(p, omega=omega, Qd=Qd, Qv=Qv, R=R, Delta=p.Delta * scale)
        law = ctl.riccati_route(p)
        costs.append(ctl.cost(p, law, x0))
    assert costs[1] / costs[0] == pytest.approx(2.0, rel=1e-9)


# -- long name lists ---------------------------------------------------------------------------------
def test_long_lists_of_names_are_counted(capsys, tmp_path):
    """400 vector actuators without a strain-energy share: one short line counting them by kind on the
    terminal (the first names and the last), every name in the JSON diagnostic; a short list is
    printed as before."""
    import json

    from helpers import mutate, write_config

    many = "".join(f'V{i} = {{ vector = {{ "27.ux" = 1.0 }} }}\n' for i in range(1, 401))
    cfg = write_config(tmp_path, mutate("frame", ("F3 = { between = [2, 12] }     # bottom bay diagonal\n",
                                                  "F3 = { between = [2, 12] }\n" + many)))
    code, out, err = run_cli(capsys, "modes", cfg)
    assert code == 0, err
    last = out.splitlines()[-1]
    assert last == ("403 actuators (400 vector, 3 between): no strain-energy share (not members of the model: "
                    "F1, F2, F3, …, V400)"), last
    code, out, err = run_cli(capsys, "modes", cfg, "--json")
    names = json.loads(out)["diagnostic"].split(": ", 1)[1].split(", ")
    assert len(names) == 403 and names[-1] == "V400"
    assert not unitless_numbers(last)
    code, out, err = run_cli(capsys, "modes", CONFIGS / "frame.toml")
    assert out.splitlines()[-1] == "not members of the model, no strain-energy share: F1, F2, F3, F5"


# -- the figures ---------------------------------------------------------------------------------------
def _drawn(fig):
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    FigureCanvasAgg(fig).draw()
    return fig


def test_limited_maneuver_draws_its_force_limit(gantry):
    """The QP maneuver with F_max = 2 N (t_f = 5 s): its force panel has dashed lines at +2 and −2 N,
    labelled with the value, and the force stays between them; no limit line on the output panels."""
    from cmsoc.cases import maneuver_case
    from cmsoc.report import plots

    limit = gantry.maneuver.force_limit
    mc = maneuver_case(gantry, method="qp", horizon=5.0)
    fig = plots.maneuver_figures(mc, force_limit=limit)["maneuver"]
    force_ax = fig.axes[len(mc.outputs)]                      # the panels: outputs, then forces
    flat = [ln for ln in force_ax.get_lines() if len(set(np.round(ln.get_ydata(), 12))) == 1]
    assert sorted(float(ln.get_ydata()[0]) for ln in flat) == [-limit, limit]
    assert any(ln.get_label() == f"±F_max = {limit:g} N" for ln in flat)
    curve = force_ax.get_lines()[0].get_ydata()
    assert np.max(np.abs(curve)) <= limit * (1 + 1e-6)        # the QP keeps to it (solver tolerance)
    lo, hi = force_ax.get_ylim()
    assert lo < -limit and hi > limit                          # both lines in view
    assert not any(len(set(np.round(ln.get_ydata(), 12))) == 1 for ln in fig.axes[0].get_lines())


@pytest.mark.slow
def test_the_command_line_hands_the_force_limit_to_the_figure(gantry, capsys, tmp_path, monkeypatch):
    """maneuver --plots (3–4 s: the horizon sweep and the files) passes [maneuver].force_limit on."""
    from cmsoc.report import plots

    seen = {}
    original = plots.maneuver_figures

    def spy(mc, **kw):
        seen.update(kw)
        return original(mc, **kw)
    monkeypatch.setattr(plots, "maneuver_figures", spy)
    code, out, err = run_cli(capsys, "maneuver", CONFIGS / "gantry.toml", "--method", "qp", "--horizon", "5",
                             "--plots", tmp_path / "figs")
    assert code == 0, err
    assert seen["force_limit"] == gantry.maneuver.force_limit == 2.0


def test_supports_are_drawn_by_kind(tmp_path):
    """The frame with k1 fixed, k2 pinned (ux, uy) and a roller (ux) at k4: one marker per kind, each at
    its node, told apart by shape and fill, and named in the legend."""
    from cmsoc.config import load_study
    from cmsoc.report.structure import structure_figure, support_kinds
    from helpers import FRAME_SUPPORTS, mutate, write_config

    text = mutate("frame", (FRAME_SUPPORTS, '[[supports]]\nnode = "k1"\ndofs = "all"\n\n'
                                            '[[supports]]\nnode = "k2"\ndofs = ["ux", "uy"]\n\n'
                                            '[[supports]]\nnode = "k4"\ndofs = ["ux"]\n'))
    study = load_study(write_config(tmp_path, text))
    mesh = study.model.mesh
    node = {k: mesh.keypoint_nodes[k] - 1 for k in ("k1", "k2", "k4")}
    assert support_kinds(study.model) == {"fixed": {"ux uy rz": [node["k1"]]}, "pin": {"ux uy": [node["k2"]]},
                                          "roller": {"ux": [node["k4"]]}}
    fig = _drawn(structure_figure(study.model, title="supports"))
    ax = fig.axes[0]
    marks = {c.get_label(): c for c in ax.collections if c.get_label().startswith(("fixed", "pin", "roller"))}
    assert set(marks) == {"fixed (every DOF): 1 node", "pin (translations fixed, rotations free): 1 node",
                          "roller (ux fixed): 1 node"}
    where = {k.split(" ")[0]: tuple(c.get_offsets()[0]) for k, c in marks.items()}
    for kind, key in (("fixed", "k1"), ("pin", "k2"), ("roller", "k4")):
        assert np.allclose(where[kind], mesh.coords[node[key]])
    paths = {k.split(" ")[0]: c.get_paths()[0].vertices.round(6).tobytes() for k, c in marks.items()}
    assert len(set(paths.values())) == 3                        # three marker shapes
    faces = {k.split(" ")[0]: tuple(np.round(c.get_facecolor()[0], 3)) if len(c.get_facecolor()) else None
             for k, c in marks.items()}
    assert faces["fixed"] == (0.0, 0.0, 0.0, 1.0) and faces["pin"] != faces["fixed"]
    legend = [t.get_text() for t in ax.get_legend().get_texts()]
    assert "pin (translations fixed, rotations free): 1 node" in legend


def test_fully_actuated_top_sets_are_apart(beam):
    """The beam with one mode and one actuator (fully actuated): the top 5 (x = 0.5L, 0.49L, 0.51L, ...,
    κ within 0.2 % of each other) are drawn on a panel of their own, each marker at least two marker
    sizes from every other on the screen, each with its own shape; κ's axis says √kg, never kg^1 or
    kg^0.5, and no log tick reads '×10⁰'."""
    from itertools import combinations

    from cmsoc.placement.search import run_search
    from cmsoc.report.plots import pareto_figure
    from helpers import with_search

    g = run_search(with_search(beam, modes=(1,), actuators=(1,), top=5), with_control=False).groups[0]
    assert g.n_modes == g.n_actuators == 1 and len(g.top) == 5
    fig = _drawn(pareto_figure(g))
    top_ax = fig.axes[1]
    marks = [ln for ln in top_ax.get_lines() if ln.get_label().startswith("top ")]
    assert [ln.get_label() for ln in marks] == [f"top {r.rank}: {' '.join(r.actuators)}" for r in g.top]
    px = [top_ax.transData.transform((ln.get_xdata()[0], ln.get_ydata()[0])) for ln in marks]
    size = max(ln.get_markersize() for ln in marks) * fig.dpi / 72
    assert min(np.hypot(*(a - b)) for a, b in combinations(px, 2)) >= 2 * size
    assert len({ln.get_marker() for ln in marks}) == 5
    labels = [ax.get_ylabel() for ax in fig.axes]
    assert all("√kg" in y for y in labels) and not any("kg^" in y for y in labels)
    ticks = [t.get_text() for ax in fig.axes for t in ax.get_yticklabels() + ax.get_xticklabels()]
    assert ticks and not any("10^{0}" in t or "times10^{0}" in t for t in ticks)


def test_plain_log_ticks():
    """Decades near 1 are plain numbers; far ones keep their power of ten."""
    from cmsoc.report.plots import plain_log_ticks, subplots

    fig, ax = subplots()
    ax.loglog([0.5, 3000], [2, 1e7])
    plain_log_ticks(ax, "x")
    plain_log_ticks(ax, "y")
    _drawn(fig)
    fmt = ax.yaxis.get_major_formatter()
    assert [fmt(v) for v in (2.0, 1.0, 0.5, 300.0, 1e5, 2e6)] == ["2", "1", "0.5", "300", "$10^{5}$",
                                                                    "$2\\times10^{6}$"]
