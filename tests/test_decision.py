"""The answer an engineer can sign: the load behind the forces, member capacity and stroke, the decision
over the control-stage criteria, spillover — and every output naming the same set."""

import json
import math

import numpy as np
import pandas as pd
import pytest

from cmsoc.capacity import euler_load, member_capacity
from cmsoc.errors import InputError
from cmsoc.placement.decision import Limits, check_limits, decide
from cmsoc.placement.search import run_search

from helpers import CONFIGS, run_cli, with_search
from cmsoc.analysis import analysis

STEEL_YIELD = 2.35e8            # Pa, S235: the yield_stress of configs/mast.toml's steel


@pytest.fixture(scope="module")
def mast_text():
    return (CONFIGS / "mast.toml").read_text(encoding="utf-8")


def _mast_without_yield(tmp_path, mast_text, extra=""):
    """The shipped mast with the steel's yield stress removed (and ``extra`` in [search])."""
    text = "".join(line for line in mast_text.splitlines(keepends=True) if not line.startswith("yield_stress"))
    text = text.replace('force_limit = "capacity"\n', "")
    text = text.replace('case = "case6"\n', 'case = "case6"\n' + extra)
    path = tmp_path / "mast.toml"
    path.write_text(text, encoding="utf-8")
    return path


# -- the load ------------------------------------------------------------------------
def test_case_that_does_not_cover_the_modes_is_refused(mast, tmp_path, capsys):
    """modes = 8 with case6 (η(0) for 3 modes): no invented load, exit 2 naming search.case."""
    with pytest.raises(InputError) as err:
        run_search(with_search(mast, modes=(8,), actuators=(6,)))
    assert err.value.field == "search.case" and "case6" in err.value.message
    cfg = tmp_path / "mast8.toml"
    cfg.write_text((CONFIGS / "mast.toml").read_text().replace("modes = [2, 3]", "modes = 8")
                   .replace("actuators = [1, 2, 3]", "actuators = [6]"), encoding="utf-8")
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet")
    assert code == 2 and "search.case" in err and "case6" in err and "Traceback" not in err
    assert not (tmp_path / "r").exists()


def test_search_without_a_case_states_no_load_and_is_refused(frame):
    with pytest.raises(InputError) as err:
        run_search(with_search(frame, case=None, actuators=(1,)))
    assert err.value.field == "search.case" and "envelope" in err.value.message


@pytest.mark.slow
def test_every_output_names_the_load(frame, tmp_path, capsys):
    cfg = tmp_path / "frame.toml"
    cfg.write_text((CONFIGS / "frame.toml").read_text().replace("actuators = [1, 2]", "actuators = [1]"),
                   encoding="utf-8")
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet", "--top", "3", "--json")
    assert code == 0, err
    g = json.loads(out)["groups"][0]
    assert g["load"] == "case case1: its η(0)"
    assert g["load"] in (tmp_path / "r" / "report.md").read_text()
    assert set(pd.read_csv(tmp_path / "r" / "ranking.csv")["load"].dropna()) == {g["load"]}
    code, text, _ = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet", "--top", "3")
    assert f"load: {g['load']}" in text


@pytest.mark.slow
def test_envelope_scales_with_sqrt_energy_and_bounds_the_case(frame):
    """Peaks over the energy ellipsoid scale with √E; at the case's own energy they are never below
    the case's peak forces and strokes."""
    base = with_search(frame, actuators=(1, 2), top=4, check_top=4)
    case = run_search(base)
    eta = np.array(frame.case("case1").initial_modal)
    omega = analysis(frame).modes_upto(3).omega[:3]
    e0 = 0.5 * float(np.sum(omega**2 * eta**2))                  # η̇(0) = 0
    env = run_search(with_search(base, load="envelope", energy=e0))
    env4 = run_search(with_search(base, load="envelope", energy=4 * e0))
    for gc, ge, g4 in zip(case.groups, env.groups, env4.groups):
        assert ge.decision.load.startswith("envelope") and f"{e0:g} J" in ge.decision.load
        by_set = {r.actuators: r for r in gc.top + gc.infeasible}
        for r, r4 in zip(ge.top, g4.top):
            assert r.actuators == r4.actuators
            np.testing.assert_allclose(r4.check.peak_forces, 2 * np.array(r.check.peak_forces), rtol=1e-6)
            np.testing.assert_allclose(r4.check.strokes, 2 * np.array(r.check.strokes), rtol=1e-6)
            assert r4.check.cost == pytest.approx(4 * r.check.cost, rel=1e-9)
            c = by_set[r.actuators].check
            assert np.all(np.array(r.check.peak_forces) >= np.array(c.peak_forces) * (1 - 1e-9))
            assert np.all(np.array(r.check.strokes) >= np.array(c.strokes) * (1 - 1e-9))
            assert r.check.cost >= c.cost * (1 - 1e-9)


def test_stroke_is_the_elongation_of_the_actuator(frame):
    """The control stage's stroke of F1 equals max |b_1ᵀ q(t)| sampled from the DOF trajectory."""
    from cmsoc.cases import control_case

    cc = control_case(frame, frame.case("case1"))
    a = frame.actuators["F1"]
    t = np.linspace(0, 3 * cc.t_ef, 20001)
    eta = cc.states(t)[:, :3]
    q = eta @ analysis(frame).modes_upto(3).shapes[:, :3].T
    b = frame.model.input_matrix([a])[:, 0]
    sampled = np.abs(q @ b).max()
    assert cc.peak_strokes[0] == pytest.approx(sampled, rel=1e-6)
    assert cc.to_dict()["stroke"] == {"F1": pytest.approx(cc.peak_strokes[0])}


# -- capacity ------------------------------------------------------------------------
def test_euler_load_by_hand():
    """A 4 mm steel rod, 0.14 m, pin-ended: I = πd⁴/64 = 1.2566e-11 m⁴, EI = 2.5133 N·m²,
    π²EI/L² = 24.805/0.0196 = 1265.6 N (5 digits worked by hand); squash load σ_y·πd²/4 = 2953.1 N."""
    I = math.pi * 0.004**4 / 64
    assert I == pytest.approx(1.2566e-11, rel=5e-5)
    assert euler_load(200e9, I, 0.14) == pytest.approx(1265.6, abs=0.05)
    assert euler_load(200e9, I, 0.14, k=0.5) == pytest.approx(4 * 1265.6, abs=0.2)     # fixed-fixed: K = 0.5
    assert STEEL_YIELD * math.pi * 0.004**2 / 4 == pytest.approx(2953.1, abs=0.05)


def test_shipped_mast_members_have_their_capacity(mast):
    """Every member's capacity is min(σ_y·A, π²EI/L²) of its own section and length (1e-6)."""
    mesh = mast.model.mesh
    assert mast.search.force_limit == "capacity"
    from cmsoc.placement.candidates import build_candidates
    c = build_candidates(mast.model, analysis(mast).modes_upto(3), "members", mast.actuators, 3, mast.search)
    for a in c.actuators:
        cap = member_capacity(mast.model, a)
        line = next(ln for ln in mesh.lines if {ln.nodes[0], ln.nodes[-1]} == set(a.nodes))
        sec = mast.model.sections[line.section]
        L = np.linalg.norm(mesh.coords[a.nodes[1] - 1] - mesh.coords[a.nodes[0] - 1])
        expect = min(STEEL_YIELD * sec.area, math.pi**2 * sec.E * min(sec.Iy, sec.Iz) / L**2)
        assert cap.capacity == pytest.approx(expect, rel=1e-6)
        assert cap.governs == ("buckling" if expect < STEEL_YIELD * sec.area else "yield")


@pytest.mark.slow
def test_shipped_mast_search_answers_with_capacity(mast, tmp_path, capsys, monkeypatch):
    """The shipped search: every checked set's capacities are its members', every recommended set is
    within them, every group has a recommended or a closest set, and the terminal, report.md,
    ranking.csv and the JSON name the same set.  The terminal's lines are those the command renders
    from the same run without --json (its presentation model, kept as the command builds it)."""
    from cmsoc.report import search_view

    views = []
    build = search_view.SearchView.build
    monkeypatch.setattr(search_view.SearchView, "build",
                        staticmethod(lambda *args, **kwargs: views.append(build(*args, **kwargs)) or views[-1]))
    code, out, err = run_cli(capsys, "search", CONFIGS / "mast.toml", "--out", tmp_path / "r", "--quiet", "--json")
    assert code == 0, err
    d = json.loads(out)
    caps = {}
    for g in d["groups"]:
        assert g["limits"]["force_limit"] == "capacity"
        assert (g["recommended"] is None) != (g["closest"] is None)
        for r in g["top"] + g["infeasible"]:
            for a, cap in r["capacity"].items():
                caps.setdefault(a, cap)
                assert caps[a] == cap
        if g["recommended"]:
            rec = g["recommended"]
            assert all(rec["peak_forces"][a] <= rec["capacity"][a] for a in rec["actuators"])
            assert rec["utilisation"]["force"] <= 1.0
    for a, cap in caps.items():
        act = next(x for x in _candidates(mast) if x.name == a)
        assert cap == pytest.approx(member_capacity(mast.model, act).capacity, rel=1e-12)
    (view,) = views
    _same_set_everywhere(d, tmp_path / "r", capsys, None, "\n".join(view.terminal(tmp_path / "r", "mast.toml")))


def _candidates(study):
    from cmsoc.placement.candidates import build_candidates
    return build_candidates(study.model, analysis(study).modes_upto(3), "members", study.actuators, 3, study.search).actuators


def _same_set_everywhere(d, folder, capsys, argv, text=None):
    """The recommended (or closest) set of each group is the same in the JSON, the terminal, report.md
    and ranking.csv."""
    if text is None:
        code, text, err = run_cli(capsys, *argv)
        assert code == 0, err
    csv = pd.read_csv(folder / "ranking.csv")
    md = (folder / "report.md").read_text()
    summary = md.split("## Decision summary")[1].split("\n\n")[1].splitlines()[2:]
    for k, g in enumerate(d["groups"]):
        chosen = g["recommended"] or g["closest"]
        name = " ".join(chosen["actuators"])
        label = "recommended" if g["recommended"] else "NONE FEASIBLE, closest"
        assert f"n_m = {g['n_modes']}, n_a = {g['n_actuators']}: {label} {name};" in text
        row = csv[(csv.n_modes == g["n_modes"]) & (csv.n_actuators == g["n_actuators"]) & csv.recommended]
        assert list(row.actuators) == [name]
        cells = summary[k].split(" | ")
        assert cells[2].endswith(name)


# -- the decision --------------------------------------------------------------------
@pytest.mark.slow
def test_decide_peak_force_picks_the_least_largest_peak(mast, tmp_path, capsys, mast_text):
    """decide = "peak_force" over 30 checked sets of the mast (n_m = 2, n_a = 1, no yield stress here):
    the recommended set has the least largest peak force of the feasible checked sets, and every
    output names it."""
    cfg = _mast_without_yield(tmp_path, mast_text, 'decide = "peak_force"\ncheck_top = 30\n')
    text = cfg.read_text().replace("modes = [2, 3]", "modes = 2").replace("actuators = [1, 2, 3]", "actuators = 1")
    cfg.write_text(text, encoding="utf-8")
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet", "--json")
    assert code == 0, err
    g = json.loads(out)["groups"][0]
    assert g["n_checked"] == 30 and g["n_feasible"] == 30 and g["criterion"] == "peak_force"
    rows = g["top"] + g["infeasible"]
    least = min(rows, key=lambda r: max(r["peak_forces"].values()))
    assert g["recommended"]["actuators"] == least["actuators"]
    assert g["recommended"]["value"] == pytest.approx(max(least["peak_forces"].values()))
    assert g["recommended"]["actuators"] != g["best"]["actuators"]         # not the proxy's choice (C, 1474 N)
    assert "best of the 30 checked sets" in g["status_text"]["recommendation"]
    assert "every set scored" in g["status_text"]["objective"]
    _same_set_everywhere(json.loads(out), tmp_path / "r", capsys, ["search", cfg, "--out", tmp_path / "r", "--quiet"])


@pytest.mark.slow
def test_settling_time_limit_and_the_proxy_flag(mast, tmp_path, capsys, mast_text):
    """n_m = 3, n_a = 1 on the mast: the best score (B) settles in 3.7 s; with settling_time_max = 1 s
    the recommendation is a fast set, and B is listed as infeasible with its numbers."""
    cfg = _mast_without_yield(tmp_path, mast_text, "settling_time_max = 1.0\n")
    cfg.write_text(cfg.read_text().replace("modes = [2, 3]", "modes = 3").replace("actuators = [1, 2, 3]",
                                                                                  "actuators = 1"), encoding="utf-8")
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet", "--json")
    assert code == 0, err
    g = json.loads(out)["groups"][0]
    assert g["best"]["actuators"] == ["B"]
    assert g["recommended"]["t_ef"] <= 1.0 and g["recommended"]["actuators"] != ["B"]
    b = next(r for r in g["infeasible"] if r["actuators"] == ["B"])
    assert b["t_ef"] > 1.0 and b["peak_forces"]["B"] > 0 and "t_ef" in b["violations"][0]
    csv = pd.read_csv(tmp_path / "r" / "ranking.csv")
    assert "B" in set(csv[csv.kind == "infeasible"].actuators)


@pytest.mark.slow
def test_nothing_feasible_gives_the_closest_with_its_numbers(frame, tmp_path, capsys):
    """A 1 N force limit on the frame: no checked set is within it; every output shows the closest
    (the least largest utilisation) with its numbers, and ranking.csv keeps the infeasible rows."""
    r = run_search(with_search(frame, actuators=(1,), top=3, force_limit=1.0, check_top=12))
    g = r.groups[0]
    dec = g.decision
    assert dec.recommended is None and dec.closest is not None and dec.n_feasible == 0 and not g.top
    assert len(g.infeasible) == dec.n_checked == 12
    worst = [x.check.worst for x in g.infeasible]
    assert dec.closest.check.worst == min(worst)
    assert dec.closest.check.worst == pytest.approx(max(dec.closest.check.peak_forces) / 1.0)
    cfg = tmp_path / "frame.toml"
    cfg.write_text((CONFIGS / "frame.toml").read_text().replace("actuators = [1, 2]", "actuators = [1]")
                   .replace('case = "case1"\n', 'case = "case1"\nforce_limit = 1.0\ncheck_top = 12\n'), encoding="utf-8")
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet", "--top", "3", "--json")
    assert code == 0, err
    d = json.loads(out)
    assert d["groups"][0]["closest"]["actuators"] == list(dec.closest.actuators)
    csv = pd.read_csv(tmp_path / "r" / "ranking.csv")
    assert (csv.kind == "infeasible").sum() == 12 and csv.recommended.sum() == 1
    _same_set_everywhere(d, tmp_path / "r", capsys, ["search", cfg, "--out", tmp_path / "r", "--quiet", "--top", "3"])


def test_decide_on_hand_made_checks():
    """The rule on four hand-made checks: the criterion, ties by the order, the limits, the closest."""
    lim = Limits(force=10.0, stroke=1e-3)

    class Row:
        def __init__(self, name, score, peak, stroke, t_ef, cost):
            self.actuators, self.score, self.kappa = (name,), score, score
            self.check = check_limits((name,), lim, solved=True, peak_forces=[peak], strokes=[stroke],
                                      force_limits=[10.0], t_ef=t_ef, cost=cost)

    rows = [Row("a", 1.0, 9.0, 5e-4, 2.0, 3.0), Row("b", 2.0, 12.0, 1e-4, 0.5, 1.0),
            Row("c", 3.0, 4.0, 9e-4, 1.0, 2.0), Row("d", 4.0, 4.0, 2e-4, 3.0, 0.5)]
    assert not rows[1].check.feasible and "exceeds the force limit" in rows[1].check.violations[0]
    assert decide(rows, "score", lim, "x").recommended.actuators == ("a",)
    assert decide(rows, "peak_force", lim, "x").recommended.actuators == ("c",)     # c and d tie: order decides
    assert decide(rows, "settling_time", lim, "x").recommended.actuators == ("c",)
    assert decide(rows, "cost", lim, "x").recommended.actuators == ("d",)
    assert decide(rows, "stroke", lim, "x").recommended.actuators == ("d",)
    tight = Limits(force=1.0)
    for r in rows:
        r.check = check_limits(r.actuators, tight, solved=True, peak_forces=[r.check.peak_forces[0]],
                               force_limits=[1.0])
    d = decide(rows, "score", tight, "x")
    assert d.recommended is None and d.closest.actuators == ("c",) and d.n_feasible == 0


# -- spillover -----------------------------------------------------------------------
@pytest.mark.slow
def test_spillover_is_part_of_the_decision(frame, tmp_path, capsys):
    """With spill2's sensors as the reference case every checked set carries spillover; F2 itself
    (spill2's actuator) destabilises mode 3; with require_stable no ranked set is unstable."""
    study = with_search(frame, modes=(2,), actuators=(1,), case="spill2", top=5, check_top=25)
    g = run_search(study).groups[0]
    rows = g.checked
    assert len(rows) == 25 == g.decision.n_checked and all(r.check.spillover is not None for r in rows)
    assert any(r.check.spillover.stable is False for r in rows)
    from cmsoc.cases import verify_case
    v = verify_case(frame, frame.case("spill2"))
    f2 = next((r for r in rows if r.actuators == ("F2",)), None)
    if f2 is not None:                     # F2 among the checked: the verification stage's verdict
        assert f2.check.spillover.stable == v.closed_loop.stable
        assert f2.check.spillover.max_real == pytest.approx(v.closed_loop.max_real_part, rel=1e-9)
    g2 = run_search(with_search(study, require_stable=True)).groups[0]
    assert g2.top and all(r.check.spillover.stable for r in g2.top)
    assert all(not r.check.spillover.stable for r in g2.infeasible)
    assert g2.decision.recommended.check.spillover.stable


# -- bad input -----------------------------------------------------------------------
def test_capacity_without_yield_stress_names_the_field_and_actuators(tmp_path, capsys, mast_text):
    cfg = _mast_without_yield(tmp_path, mast_text, 'force_limit = "capacity"\n')
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet")
    assert code == 2 and "search.force_limit" in err and "capacity" in err and "Traceback" not in err
    assert len(err.strip().splitlines()) == 1


def test_capacity_on_vector_actuators_is_refused(gantry, tmp_path, capsys):
    text = (CONFIGS / "gantry.toml").read_text()
    text += '\n[search]\ncandidates = ["Fa"]\nmodes = 2\nactuators = 1\ncase = "caseB"\nforce_limit = "capacity"\n'
    cfg = tmp_path / "g.toml"
    cfg.write_text(text, encoding="utf-8")
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet")
    assert code == 2 and "search.force_limit" in err and "Fa" in err


def test_require_stable_without_sensors_is_refused(frame):
    with pytest.raises(InputError) as err:
        run_search(with_search(frame, actuators=(1,), require_stable=True))
    assert err.value.field == "search.require_stable"


@pytest.mark.parametrize("line, field", [
    ('decide = "fastest"', "search.decide"), ('load = "envelope"', "search.energy"),
    ('load = "envelope"\nenergy = 0.0', "search.energy"), ("stroke_limit = -1e-3", "search.stroke_limit"),
    ('force_limit = "yield"', "search.force_limit"), ("settling_time_max = 0", "search.settling_time_max"),
    ("check_top = 0", "search.check_top"), ('require_stable = "yes"', "search.require_stable")])
def test_bad_decision_keys(tmp_path, capsys, line, field):
    cfg = tmp_path / "frame.toml"
    cfg.write_text((CONFIGS / "frame.toml").read_text().replace('case = "case1"\n', f'case = "case1"\n{line}\n'),
                   encoding="utf-8")
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "r", "--quiet")
    assert code == 2 and field in err and "Traceback" not in err, err
