"""The design check, round two (issue 30): code resistances (EN 1993-1-1 §6.3.1, AISC 360-16 §E3) by hand,
the peak compressive and tensile forces each against its own resistance, load = "none", stability in
"closest", actuator types and design to the limit (tune = "effort") against an independent bisection."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest

import cmsoc
from cmsoc.actuators import between
from cmsoc.capacity import AxialCheck, aisc360, en1993, member_capacity, peak_signed
from cmsoc.config import load_study
from cmsoc.errors import InputError

E, FY = 210e9, 355e6
D, T = 76.1e-3, 5e-3                   # CHS 76.1 × 5
ROD = 0.03                             # a solid 30 mm rod

TRUSS = """
title = "Test truss: CHS chords, rod diagonals"
point_masses = [{{ node = "f", mass = 200.0 }}]
[model]
type = "frame2d"
[materials.steel]
E = 210e9
density = 7850.0
yield_stress = 355e6
[sections.chs]
material = "steel"
area = {A_chs!r}
Iz = {I_chs!r}
{curve_chs}
[sections.rod]
material = "steel"
diameter = 0.03
{curve_rod}
[keypoints]
a = [0.0, 0.0]
b = [2.5, 0.0]
c = [5.0, 0.0]
d = [7.5, 0.0]
e = [1.25, 2.0]
f = [3.75, 2.0]
g = [6.25, 2.0]
[[lines]]
from = "a"
to = "b"
section = "chs"
[[lines]]
from = "b"
to = "c"
section = "chs"
[[lines]]
from = "c"
to = "d"
section = "chs"
[[lines]]
from = "e"
to = "f"
section = "chs"
[[lines]]
from = "f"
to = "g"
section = "chs"
[[lines]]
from = "a"
to = "e"
section = "rod"
[[lines]]
from = "e"
to = "b"
section = "rod"
[[lines]]
from = "b"
to = "f"
section = "rod"
[[lines]]
from = "f"
to = "c"
section = "rod"
[[lines]]
from = "c"
to = "g"
section = "rod"
[[lines]]
from = "g"
to = "d"
section = "rod"
[[supports]]
nodes = ["a"]
dofs = "all"
[[supports]]
nodes = ["d"]
dofs = ["uy"]
{cases}
[search]
candidates = "members"
modes = [2]
actuators = [1]
top = 3
{search}
"""

CASE = """
[[cases]]
name = "ref"
actuators = []
modes = 2
initial_modal = [0.02, 0.01]
"""


def chs():
    d = D - 2 * T
    return math.pi / 4 * (D**2 - d**2), math.pi / 64 * (D**4 - d**4)


def truss(tmp_path, search="", cases=CASE, curve_chs='buckling_curve = "a"', curve_rod='buckling_curve = "c"'):
    A, I = chs()
    text = TRUSS.format(A_chs=A, I_chs=I, curve_chs=curve_chs, curve_rod=curve_rod, cases=cases, search=search)
    p = tmp_path / "truss.toml"
    p.write_text(text)
    return load_study(p)


# -- hand numbers ----------------------------------------------------------------------------------------
def en_hand(A, I, L, alpha, g0=1.0, g1=1.0):
    Ncr = math.pi**2 * E * I / L**2
    lam = math.sqrt(A * FY / Ncr)
    Phi = 0.5 * (1 + alpha * (lam - 0.2) + lam**2)
    chi = 1.0 if lam <= 0.2 else min(1.0, 1 / (Phi + math.sqrt(Phi**2 - lam**2)))
    return dict(N_cr=Ncr, lambda_bar=lam, Phi=Phi, chi=chi, compression=min(A * FY / g0, chi * A * FY / g1),
                tension=A * FY / g0)


def aisc_hand(A, I, KL):
    r = math.sqrt(I / A)
    Fe = math.pi**2 * E / (KL / r) ** 2
    Fcr = 0.658 ** (FY / Fe) * FY if KL / r <= 4.71 * math.sqrt(E / FY) else 0.877 * Fe
    return dict(F_e=Fe, F_cr=Fcr, compression=0.9 * Fcr * A, tension=0.9 * FY * A)


def test_footbridge_diagonal_worked_example():
    """The notes' worked figures: CHS 76.1×5, L = 2.5 m, S355, curve a: χ = 0.47, N_b,Rd = 186.8 kN, N_cr = 235.2 kN."""
    A, I = chs()
    f = en1993(A, I, E, FY, 2.5, "a")
    assert f["N_cr"] == pytest.approx(235.2e3, abs=0.05e3)
    assert round(f["chi"], 2) == 0.47 and f["N_b_Rd"] == pytest.approx(186.8e3, abs=0.05e3)
    h = en_hand(A, I, 2.5, 0.21)
    for k in ("N_cr", "lambda_bar", "Phi", "chi"):
        assert f[k] == pytest.approx(h[k], rel=1e-12)
    g = aisc360(A, I, E, FY, 2.5)
    ha = aisc_hand(A, I, 2.5)
    for k in ("F_e", "F_cr", "compression", "tension"):
        assert g[k] == pytest.approx(ha[k], rel=1e-12)


@pytest.mark.parametrize("code", ["en1993", "aisc360"])
def test_truss_capacities_equal_hand_calculations(tmp_path, code):
    """Every member of the test truss (CHS chords on curve a, rod diagonals on curve c): the code's
    resistances equal the hand formulas to 1e-9, with γ_M0 = 1.05, γ_M1 = 1.1 for en1993."""
    study = truss(tmp_path)
    model = study.model
    A_chs, I_chs = chs()
    A_rod, I_rod = math.pi * ROD**2 / 4, math.pi * ROD**4 / 64
    g = (1.05, 1.1)
    x = model.mesh.coords
    n = 0
    for line in model.mesh.lines:
        act = between(model, line.label, line.nodes[0], line.nodes[-1])
        cap = member_capacity(model, act, code, g)
        L = float(np.linalg.norm(x[line.nodes[-1] - 1] - x[line.nodes[0] - 1]))
        A, I, alpha = (A_chs, I_chs, 0.21) if line.section == "chs" else (A_rod, I_rod, 0.49)
        h = en_hand(A, I, L, alpha, *g) if code == "en1993" else aisc_hand(A, I, L)
        assert cap.compression == pytest.approx(h["compression"], rel=1e-9)
        assert cap.tension == pytest.approx(h["tension"], rel=1e-9)
        keys = ("N_cr", "lambda_bar", "Phi", "chi") if code == "en1993" else ("F_e", "F_cr")
        for k in keys:
            assert cap.figures[k] == pytest.approx(h[k], rel=1e-9), (line.label, k)
        assert cap.tension_governs == "yield"
        n += 1
    assert n == 11


def test_tension_is_never_checked_against_buckling():
    """A tensile peak is held against A·f_y (yield), however slender the member; a compressive one against χ."""
    A, I = chs()
    from cmsoc.capacity import MemberCapacity

    f = en1993(A, I, E, FY, 2.5, "a")
    cap = MemberCapacity("m", "chs", 2.5, A * FY, math.pi**2 * E * I / 2.5**2, "en1993", f["compression"],
                         f["tension"], f)
    pull = AxialCheck("m", compression_peak=0.0, tension_peak=300e3, member=cap)
    assert pull.governing == "tension" and pull.governs == "yield"
    assert pull.utilisation == pytest.approx(300e3 / (A * FY), rel=1e-12) and pull.utilisation < 1
    push = AxialCheck("m", compression_peak=300e3, tension_peak=0.0, member=cap)
    assert push.governs == "buckling" and push.utilisation == pytest.approx(300e3 / f["N_b_Rd"], rel=1e-12)
    assert push.utilisation > 1
    rated = AxialCheck("m", compression_peak=100e3, tension_peak=0.0, member=cap, rating=50e3, actuator_type="P")
    assert rated.governs == "actuator" and rated.utilisation == pytest.approx(2.0)


def test_signed_peaks_of_a_trajectory():
    """max F and max −F by the sampled search against a fine grid; the larger is peak_abs exactly."""
    from cmsoc.control import Flow, peak_abs

    A = np.array([[0.0, 1.0], [-4.0, -0.4]])
    flow = Flow(A, np.array([1.0, 0.0]))
    C = np.array([[1.0, 0.0], [0.0, 1.0]])
    pa, _ = peak_abs(flow, C)
    push, pull = peak_signed(flow, C, pa)
    t = np.linspace(0, 40, 400001)
    y = flow.states(t) @ C.T
    assert np.allclose(push, y.max(axis=0), rtol=1e-8) and np.allclose(pull, (-y).max(axis=0), rtol=1e-8)
    assert np.all(np.maximum(push, pull) == pa)


@pytest.mark.slow
def test_search_en1993_checks_each_sense(tmp_path):
    """Through the search: every checked set's capacity_check holds both senses against the member's own
    resistances, the utilisation is the larger of the two ratios, and a tensile peak's limit is A·f_y."""
    study = truss(tmp_path, 'case = "ref"\nforce_limit = "capacity"\ncapacity_code = "en1993"\ngamma_m = [1.0, 1.1]\n'
                            "check_top = 6\n")
    res = cmsoc.run_search(study)
    d = res.to_dict()
    g = d["groups"][0]
    rows = g["top"] + g["infeasible"]
    assert rows
    for r in rows:
        for a, c in r["capacity_check"].items():
            assert c["code"] == "en1993"
            assert c["tension"]["governs"] == "yield"
            assert c["tension"]["resistance"] == pytest.approx(c["tension"]["member_resistance"])
            u = max(c["compression"]["peak"] / c["compression"]["resistance"],
                    c["tension"]["peak"] / c["tension"]["resistance"])
            assert c["utilisation"] == pytest.approx(u, rel=1e-12)
            assert r["utilisation"]["force"] >= u * (1 - 1e-12)
            assert max(c["compression"]["peak"], c["tension"]["peak"]) == r["peak_forces"][a]
    assert any("EN 1993-1-1" in n for n in g["notes"])


# -- bad input ----------------------------------------------------------------------------------------------
@pytest.mark.parametrize("search, field", [
    ('capacity_code = "bs5950"', "search.capacity_code"),
    ("gamma_m = [1.0]", "search.gamma_m"),
    ("gamma_m = [1.0, 0.0]", "search.gamma_m"),
    ('gamma_m = "1"', "search.gamma_m"),
    ('actuator = "P9"', "search.actuator"),
    ('tune = "effort"', "search.tune"),
    ('tune = "fast"', "search.tune"),
])
def test_bad_search_keys_name_the_field(tmp_path, search, field):
    with pytest.raises(InputError) as e:
        truss(tmp_path, 'case = "ref"\n' + search + "\n")
    assert e.value.field == field


def test_bad_curve_and_type_without_force(tmp_path):
    with pytest.raises(InputError) as e:
        truss(tmp_path, 'case = "ref"', curve_chs='buckling_curve = "e"')
    assert e.value.field == "sections.chs.buckling_curve"
    with pytest.raises(InputError) as e:
        truss(tmp_path, 'case = "ref"\nactuator = "P1"\n[actuator_types.P1]\nstroke = 1e-3\n')
    assert e.value.field == "actuator_types.P1.force"
    with pytest.raises(InputError) as e:
        truss(tmp_path, 'load = "none"\ntune = "effort"\nforce_limit = 1e3\n', cases="")
    assert e.value.field == "search.tune"


def test_en1993_without_a_curve_names_the_section(tmp_path):
    study = truss(tmp_path, 'case = "ref"\nforce_limit = "capacity"\ncapacity_code = "en1993"\n', curve_rod="")
    with pytest.raises(InputError) as e:
        cmsoc.run_search(study)
    assert e.value.field == "sections.rod.buckling_curve" and "en1993" in str(e.value)


# -- load = "none" -----------------------------------------------------------------------------------------
def test_a_study_without_cases_searches_the_objective_only(tmp_path, capsys):
    """No case, no load: the search runs, exits 0, no control stage, and says no load was stated."""
    from cmsoc.cli import main

    study = truss(tmp_path, "", cases="")
    assert study.search.load == "none"
    res = cmsoc.run_search(study)
    g = res.groups[0]
    assert g.decision is None and all(r.control is None for r in g.top)
    assert any("no load was stated" in n for n in g.notes)
    d = res.to_dict()
    assert any("no load was stated" in n for n in d["groups"][0]["notes"])
    code = main(["search", str(tmp_path / "truss.toml"), "--out", str(tmp_path / "out"), "--quiet"])
    out = capsys.readouterr().out
    assert code == 0 and "no load was stated" in out and 'load = "envelope"' in out
    with pytest.raises(InputError) as e:
        truss(tmp_path, "force_limit = 1e3\n", cases="")
    assert e.value.field == "search.force_limit"


# -- stability ------------------------------------------------------------------------------------------------
def test_closest_ranks_instability_above_utilisation():
    from cmsoc.placement.decision import Limits, Spillover, check_limits, decide
    from cmsoc.placement.result import SetRow

    lim = Limits(force=1.0, require_stable=True)
    mk = lambda name, f, stable, re: SetRow((name,), (0,), 0.5, 1.0, 1.0, check=check_limits(
        (name,), lim, solved=True, peak_forces=[f], force_limits=[1.0], spillover=Spillover(stable, re, 6)))
    rows = [mk("a", 1.2, False, 1e3), mk("b", 5.0, True, -1.0), mk("c", 1.1, False, 2.0)]
    dec = decide(rows, "score", lim, "case")
    assert dec.closest.actuators == ("b",)                 # stable first, whatever its utilisation
    dec = decide([rows[0], rows[2]], "score", lim, "case")
    assert dec.closest.actuators == ("c",) and "least unstable" in dec.reason
    assert rows[0].check.instability == 1e3 and "max Re λ" in rows[0].check.to_dict()["infeasible_reason"]


def test_too_few_sensors_are_refused_up_front(tmp_path):
    cases = CASE.replace("modes = 2\n", 'modes = 2\nsensors = { position = ["f.uy"], velocity = ["f.uy"] }\n')
    with pytest.raises(InputError) as e:           # when the study is loaded, before any search
        truss(tmp_path, 'case = "ref"\nrequire_stable = true\n', cases=cases)
    assert e.value.field.endswith("sensors") and "2 controlled modes" in str(e.value)


# -- actuator types and tuning -------------------------------------------------------------------------------
def catalogue(**types: tuple[float, float]) -> str:
    """``[actuator_types.<name>]`` tables: name = (force [N], cost), each with a 1e-2 m stroke."""
    return "".join(f"\n[actuator_types.{name}]\nforce = {force!r}\nstroke = 1e-2\ncost = {cost!r}\n"
                   for name, (force, cost) in types.items())


TYPES = catalogue(small=(50.0, 1.0), big=(5e5, 3.0))


def test_actuator_types_first_that_fits(tmp_path):
    study = truss(tmp_path, 'case = "ref"\nactuator = ["small", "big"]\ndecide = "cost"\ncheck_top = 4\n' + TYPES)
    res = cmsoc.run_search(study)
    g = res.to_dict()["groups"][0]
    for r in g["top"] + g["infeasible"]:
        peak = max(r["peak_forces"].values())
        want = "small" if peak <= 50.0 else "big" if peak <= 5e5 else None
        if want is not None:
            assert r["actuator_type"] == want and r["feasible"]
            assert r["actuator_cost"] == {"small": 1.0, "big": 3.0}[want]
        for c in r["capacity_check"].values():
            if c["actuator_type"] == "small" and c["utilisation"] > 1:
                assert c["governs"] == "actuator"


@pytest.mark.slow
def test_tune_effort_reaches_the_limit_and_agrees_with_a_bisection(tmp_path):
    """Every tuned set's largest utilisation is 1 ± 1e-3; its scale agrees with an independent bisection on
    the effort weight through the public control API (cmsoc.control_case with scaled weights)."""
    F = 2e4
    study = truss(tmp_path, f'case = "ref"\nforce_limit = {F}\ntune = "effort"\ncheck_top = 3\n')
    res = cmsoc.run_search(study)
    g = res.groups[0]
    checked = list(g.checked)
    assert checked
    base = study.case("ref")
    tef = {}
    for r in checked:
        t = r.check.tuned
        assert t is not None
        if not t["reached"]:
            assert t["reason"]
            continue
        assert 1.0 - 1e-3 <= r.check.utilisation["force"] <= 1.0 and r.check.feasible
        # the independent bisection: peak force = F, scale in log space
        acts = [res.candidates[2].actuators[i] for i in r.indices]

        def peak(scale):
            w = dataclasses.replace(base.control.weights, effort=scale * base.control.weights.effort)
            case = dataclasses.replace(base, name="x", actuators=r.actuators,
                                       control=dataclasses.replace(base.control, weights=w))
            return max(cmsoc.control_case(study, case, actuators=acts).peak_forces)
        lo, hi = 1e-8, 1e8
        for _ in range(200):
            mid = math.sqrt(lo * hi)
            lo, hi = (mid, hi) if peak(mid) > F else (lo, mid)
            if hi / lo < 1 + 1e-7:
                break
        assert t["effort_scale"] == pytest.approx(lo, rel=1e-2)
        tef[r.actuators] = t["t_ef"]
    if g.decision.recommended is not None and len(tef) > 1:
        assert g.decision.recommended.actuators == min(tef, key=tef.get)
    assert json.dumps(res.to_dict()["groups"][0]["top"][0]["tuned"])


# -- robust forces (robust = "worst") ------------------------------------------------------------------------
SCENARIOS = """
[[scenarios]]
name = "heavy"
scale = { "materials.steel.density" = 1.3 }
[[scenarios]]
name = "soft chords"
scale = { "sections.chs.area" = 0.8, "materials.steel.E" = 0.9 }
"""


def test_robust_forces_are_the_worst_over_the_models_one_by_one(tmp_path):
    """With robust = "worst" every checked set's peak force (and stroke, t_ef, cost) is the largest of the
    per-model figures computed one by one with cmsoc.control_case on each scenario's model (1e-9); the
    nominal figures stay alongside and every output says "worst over K models"."""
    from cmsoc.placement.scenarios import scenario_model

    study = truss(tmp_path, 'case = "ref"\nrobust = "worst"\ncheck_top = 4\n' + SCENARIOS)
    res = cmsoc.run_search(study)
    g = res.groups[0]
    checked = list(g.checked)
    assert len(checked) >= 2
    base = study.case("ref")
    models = [study] + [dataclasses.replace(study, model=scenario_model(study, sc)) for sc in study.scenarios]
    worst_not_nominal = 0
    for r in checked:
        acts = [res.candidates[2].actuators[i] for i in r.indices]
        case = dataclasses.replace(base, name="x", actuators=r.actuators)
        ccs = [cmsoc.control_case(st, case, actuators=acts) for st in models]
        peaks = [max(cc.peak_forces) for cc in ccs]
        strokes = [max(cc.peak_strokes) for cc in ccs]
        assert r.check.peak_force == pytest.approx(max(peaks), rel=1e-9, abs=0)
        assert r.check.stroke == pytest.approx(max(strokes), rel=1e-9, abs=0)
        assert r.check.t_ef == pytest.approx(max(cc.t_ef for cc in ccs), rel=1e-9)
        assert r.check.cost == pytest.approx(max(cc.cost for cc in ccs), rel=1e-9)
        rb = r.check.robust
        assert rb["models"] == 3 and rb["labels"] == ["nominal", "heavy", "soft chords"]
        assert "worst over 3 models" in rb["words"]
        assert max(rb["nominal"]["peak_forces"].values()) == pytest.approx(peaks[0], rel=1e-9, abs=0)
        assert [m["peak_force"] for m in rb["per_model"]] == pytest.approx(peaks, rel=1e-9, abs=0)
        worst_not_nominal += int(np.argmax(peaks) != 0)
    assert worst_not_nominal                   # the worst case is not merely the nominal model
    d = res.to_dict()["groups"][0]
    for row in d["top"] + d["infeasible"]:
        assert row["robust_check"]["models"] == 3 and row["robust_check"]["nominal"]["peak_forces"]
    assert any("worst over 3 models" in n for n in g.notes)


# -- actuator types: the larger type when the smaller's rating is exceeded; decide = "cost" ------------------
# At the truss's default weights the checked sets' peak forces are 5.38e5 N (b-c) to 2.41e6 N (b-f); a small
# type rated 5.5e5 N fits b-c only, the large one (5e6 N) every set.
TYPES_RATED = catalogue(small=(5.5e5, 1.0), large=(5e6, 3.0))


def test_a_set_over_the_small_rating_gets_the_large_type_and_cost_picks_the_cheapest(tmp_path):
    study = truss(tmp_path, 'case = "ref"\nactuator = ["small", "large"]\ndecide = "cost"\ncheck_top = 6\n'
                  + TYPES_RATED)
    res = cmsoc.run_search(study)
    g = res.groups[0]
    checked = list(g.checked)
    kinds = {}
    for r in checked:
        assert r.check.feasible, r.check.reason
        want = "small" if r.check.peak_force <= 5.5e5 else "large"
        assert r.check.actuator_type == want and r.check.type_cost == {"small": 1.0, "large": 3.0}[want]
        kinds[r.actuators] = want
    assert set(kinds.values()) == {"small", "large"}          # both happen: the test is not vacuous
    assert kinds[checked[0].actuators] == "large"             # the objective's best needs the large type ...
    rec = g.decision.recommended                              # ... so the cheapest set is another one
    assert rec is not None and rec.check.type_cost == min(r.check.type_cost for r in checked)
    first_cheapest = next(r for r in checked if r.check.type_cost == rec.check.type_cost)
    assert rec.actuators == first_cheapest.actuators and rec.actuators != checked[0].actuators
    assert g.decision.value == pytest.approx(1.0)


def test_a_set_over_the_only_types_rating_is_infeasible_naming_the_rating(tmp_path):
    study = truss(tmp_path, 'case = "ref"\nactuator = "small"\ncheck_top = 6\n' + TYPES_RATED)
    res = cmsoc.run_search(study)
    checked = list(res.groups[0].checked)
    over = [r for r in checked if r.check.peak_force > 5.5e5]
    assert over and len(over) < len(checked)
    for r in checked:
        assert r.check.feasible == (r.check.peak_force <= 5.5e5)
    for r in over:
        assert "rating of actuator type small" in r.check.reason and "5.5e+05 N" in r.check.reason, r.check.reason
        assert any(c.limit(c.governing)[1] == "actuator" for c in r.check.axial)
    d = res.to_dict()["groups"][0]
    assert all("rating of actuator type small" in row["infeasible_reason"] for row in d["infeasible"])
