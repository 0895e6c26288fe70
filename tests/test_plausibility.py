"""Issue 34, item 5: values no real material or member has are named once as a warning with the likely
unit (never an error); too few sensors for a case's observer is bad input when the study is loaded; the
message causes of the round-four fuzz (a mistyped command, complex input)."""

from __future__ import annotations

import dataclasses
import math
import warnings

import numpy as np
import pytest

import cmsoc
from cmsoc.config import Case, Sensors, load_study
from cmsoc.errors import InputError
from cmsoc.model import plausibility as pl
from cmsoc.model.plausibility import ImplausibleInputWarning, check_material, check_model
from helpers import CONFIGS, NAME, assert_bad_input, mutate, parse_json, run_cli, write_config

E_AL, RHO_AL, AREA = "E = 7.17e10", "density = 2800.0", "area = 76e-6"


def warning_lines(err: str) -> list[str]:
    return [line for line in err.splitlines() if line.startswith("warning:")]


# -- the implausible-unit cases of the acceptance: one warning naming the field and the unit ----------------
@pytest.mark.parametrize("edit, field, unit, si", [
    ((E_AL, "E = 71700"), "materials.al.E", "MPa (N/mm²)", "7.17e+10"),              # E in MPa
    ((AREA, "area = 0.76"), "sections.member.area", "cm²", "7.6e-05"),               # 76 mm² given in cm²
    ((RHO_AL, "density = 2.8"), "materials.al.density", "g/cm³", "2800"),            # density in g/cm³
])
def test_a_unit_mistake_prints_one_warning_naming_field_and_unit(tmp_path, capsys, edit, field, unit, si):
    path = write_config(tmp_path, mutate("frame", edit))
    code, out, err = run_cli(capsys, "modes", path, "--json")
    assert code == 0, err                                       # a warning, never an error
    parse_json(out)                                             # stdout stays one JSON object
    lines = warning_lines(err)
    assert len(lines) == 1, err
    assert lines[0].startswith(f"warning: {NAME}: {field}: ") and f"looks like {unit}" in lines[0], lines[0]
    assert f"expects {'Pa' if 'E' in field else 'kg/m³' if 'density' in field else 'm²'}" in lines[0]
    assert si in lines[0]
    assert len(err.strip().splitlines()) == 1, err              # and nothing else on stderr


def test_e_in_mpa_says_how_far_off_the_frequencies_are(tmp_path, capsys):
    """The second signal: f ∝ √E, so E in MPa puts every frequency √1e6 = 1000 × too low; the warning
    says so, and the computed frequencies agree with it."""
    nominal = load_study(CONFIGS / "frame.toml").modes.frequency_hz[0]
    path = write_config(tmp_path, mutate("frame", (E_AL, "E = 71700")))
    code, out, err = run_cli(capsys, "modes", path, "--json")
    low = parse_json(out)["modes"][0]["frequency_hz"]
    assert "1000 × too low" in err and low == pytest.approx(nominal / 1000, rel=1e-9)


def test_the_shipped_configs_print_no_warning(capsys):
    for path in sorted(CONFIGS.glob("*.toml")):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            with pl.printed():
                load_study(path)
        assert not [w for w in caught if issubclass(w.category, ImplausibleInputWarning)], path.name
        assert capsys.readouterr().err == "", path.name


def test_a_load_that_fails_prints_the_error_only(tmp_path, capsys):
    path = write_config(tmp_path, mutate("frame", (E_AL, "E = 71700"), ("modes = 2\n", "modes = 0\n")))
    code, out, err = run_cli(capsys, "modes", path)
    assert_bad_input(code, out, err, NAME, "modes")


def test_a_scenario_does_not_repeat_the_warning(tmp_path, capsys):
    """Each warning once per run: a scenario's scaled model is built without the checks."""
    text = mutate("frame", (E_AL, "E = 71700"),
                  append='[[scenarios]]\nname = "soft"\nscale = { "materials.al.E" = 0.9 }\n')
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text))
    assert code == 0 and len(warning_lines(err)) == 1, err


def test_a_consistent_mm_system_is_named_once(tmp_path, capsys):
    """E in MPa and the density in t/mm³ (the N–mm–t system): one warning naming both values."""
    text = mutate("frame", (E_AL, "E = 71700.0"), (RHO_AL, "density = 2.8e-9"))
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text))
    lines = warning_lines(err)
    assert code == 0 and len(lines) == 1, err
    assert "materials.al.E" in lines[0] and "N–mm–t" in lines[0] and "2800" in lines[0]


def test_a_nastran_deck_gets_the_same_checks(tmp_path, capsys):
    """MAT1 E in MPa in the shipped deck: one warning naming model.bdf, the deck, the card and the unit."""
    deck = (CONFIGS / "nastran_truss.bdf").read_text(encoding="utf-8")
    card = "MAT1    1       7.0+10  "
    assert deck.count(card) == 1
    (tmp_path / "nastran_truss.bdf").write_text(deck.replace(card, "MAT1    1       70000.  "), encoding="utf-8")
    cfg = write_config(tmp_path, (CONFIGS / "nastran_truss.toml").read_text(encoding="utf-8"))
    code, out, err = run_cli(capsys, "structural", cfg, "--json")
    lines = warning_lines(err)
    assert code == 0 and len(lines) == 1, err
    assert lines[0].startswith(f"warning: {NAME}: model.bdf: nastran_truss.bdf: MAT1 1: E = 70000 looks like MPa")


# -- a model built in Python asks for the checks --------------------------------------------------------
def truss(E: float, **kw):
    return cmsoc.frame_from_arrays(
        np.array([[0.0, 0.0], [1.0, 0.0], [1.0, 1.0]]), np.array([[0, 1], [1, 2], [0, 2]]),
        materials={"steel": cmsoc.Material(E=E, density=7850.0)},
        sections={"bar": cmsoc.SectionSpec("steel", area=1e-4, Iz=1e-9)}, supports={0: "all", 1: ("uy",)}, **kw)


def test_a_python_frame_warns_and_can_ask_for_the_findings():
    with pytest.warns(ImplausibleInputWarning, match=r"materials\.steel\.E: E = 210000 looks like MPa"):
        model = truss(2.1e5)
    (finding,) = check_model(model)
    assert finding.field == "materials.steel.E" and "2.1e+11" in finding.message
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert check_model(truss(2.1e11)) == ()                 # plausible: no finding, no warning
        truss(2.1e5, check=False)                               # asked not to check
    assert check_model(cmsoc.model_from_matrices(np.eye(2), np.eye(2))) == ()     # no materials to check


# -- the choice of unit -----------------------------------------------------------------------------------
def findings(E, rho, G=None, ys=None):
    return check_material(E, rho, G, ys, lambda key: (f"materials.m.{key}", key))


@pytest.mark.parametrize("E, rho, unit", [
    (210.0, 7850.0, "GPa"),            # 210 GPa, not 210 MPa (a polymer's): the wave speed of steel decides
    (210000.0, 7850.0, "MPa"),
    (21000.0, 7850.0, "kN/cm²"),       # the German steel tables' unit
    (30000.0, 2400.0, "MPa"),          # concrete in MPa, not kN/cm²
])
def test_the_wave_speed_picks_the_unit_of_e(E, rho, unit):
    (f,) = findings(E, rho)
    assert f.field == "materials.m.E" and f"looks like {unit}" in f.message


def test_no_unit_explains_it_the_warning_still_names_the_field():
    (f,) = findings(1e-3, 7850.0)
    assert f.field == "materials.m.E" and "softer than any structural material" in f.message
    (f,) = findings(1e15, 7850.0)
    assert "stiffer than any real material" in f.message and "rigid body" in f.message


def test_inconsistent_units_in_range_show_in_the_wave_speed():
    (f,) = findings(1.2e12, 10.0)                  # each at its extreme, together no solid: 3.5e5 m/s
    assert "wave speed" in f.message and f.field == "materials.m.E"


def test_massless_members_and_plausible_values_are_quiet():
    assert findings(2.1e11, 0.0) == [] and findings(2.1e11, 7850.0, 8.1e10, 3.55e8) == []
    (f,) = findings(2.1e11, 7850.0, ys=355.0)      # the yield stress in MPa
    assert f.field == "materials.m.yield_stress" and "looks like MPa" in f.message


def test_a_divided_member_is_one_member():
    """Collinear elements meeting two at a node are one member (a stepped beam too), so a stocky section
    on a finely divided beam is not compared with one element's length."""
    xyz = {k: np.array([0.1 * k, 0.0]) for k in range(11)}
    segments = [("a" if k < 9 else "b", k, k + 1) for k in range(10)]
    assert pl.member_lengths(segments, xyz.__getitem__) == pytest.approx({"a": 1.0, "b": 1.0})
    kinked = segments + [("c", 5, 11)]
    xyz[11] = np.array([0.5, 0.3])
    lengths = pl.member_lengths(kinked, xyz.__getitem__)
    assert lengths["a"] == pytest.approx(0.5) and lengths["c"] == pytest.approx(0.3)


def test_a_section_too_large_for_its_members_names_the_unit():
    at = lambda key: (f"sections.s.{key}", key)
    (f,) = pl.check_section({"area": 33.0, "Iz": 1e-5}, {"area": 33.0, "Iz": 1e-5}, None, 2.0, 10.0, at)
    assert f.field == "sections.s.area" and "looks like cm²" in f.message and "0.0033" in f.message
    (f,) = pl.check_section({"area": 7.8e-3, "Iz": 5696.0}, {"area": 7.8e-3, "Iz": 5696.0}, None, 2.0, 10.0, at)
    assert f.field == "sections.s.Iz" and "looks like cm⁴" in f.message
    small = 1.26e-3                                    # a 4 mm rod's I in cm⁴ with its area in m²: I/A² gives it away
    (f,) = pl.check_section({"area": 1.26e-5, "Iz": small}, {"area": 1.26e-5, "Iz": small}, None, 1.0, 2.0, at)
    assert "Iz/A²" in f.message and "looks like cm⁴" in f.message
    assert pl.check_section({"area": 76e-6, "Iz": 1e-4}, {"area": 76e-6, "Iz": 1e-4}, None, 1.0, 3.2, at) == []


# -- too few sensors for a case's observer: bad input when the study is loaded ------------------------------
VERIFY2 = "modes = 2\ninitial_modal = [0.05, 0.005]"


@pytest.mark.parametrize("sensors, counts", [
    ('{ position = ["27.ux"], velocity = ["27.ux", "7.ux"] }', "1 position and 2 velocity sensors"),
    ('{ position = ["27.ux", "27.ux"], velocity = ["27.ux", "7.ux"] }', "1 position and 2 velocity sensors on distinct"),
    ('{ position = ["27.ux", "7.ux"] }', "2 position and 0 velocity sensors"),
])
def test_too_few_sensors_are_refused_when_loaded(tmp_path, capsys, sensors, counts):
    text = mutate("frame", (VERIFY2, VERIFY2 + f"\nsensors = {sensors}"))
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text))
    line = assert_bad_input(code, out, err, NAME, "cases[5].sensors", counts, "2 controlled modes", "verify2")
    assert len(line) <= 400


def test_enough_sensors_pass_and_a_search_needs_them_for_its_modes(frame):
    case = next(c for c in frame.cases if c.name == "spill2")          # 2 + 2 sensors for 2 modes: fine
    Case(name="x", actuators=case.actuators, modes=2, sensors=case.sensors)
    with pytest.raises(InputError) as e:                # the search's groups of 3 modes on those sensors
        dataclasses.replace(frame, search=cmsoc.SearchSettings(modes=(3,), case="spill2"))
    i = [c.name for c in frame.cases].index("spill2")
    assert e.value.field == f"cases[{i}].sensors" and "3 controlled modes" in str(e.value)
    assert "search.modes" in str(e.value)
    with pytest.raises(InputError, match="0 position and 0 velocity"):
        Case(name="y", actuators=(), modes=1, sensors=Sensors())


# -- message causes: complex input, the mistyped command ----------------------------------------------------
@pytest.mark.parametrize("which", ["mass", "stiffness", "damping"])
def test_complex_matrices_from_python_are_refused(which):
    import scipy.sparse as sp

    mats = {"mass": np.eye(3), "stiffness": np.diag([1.0, 2.0, 3.0]), "damping": np.zeros((3, 3))}
    mats[which] = sp.csr_matrix(mats[which] + 1j * np.eye(3)) if which == "stiffness" else mats[which] + 1j
    with warnings.catch_warnings():
        warnings.simplefilter("error")                  # refused, not a ComplexWarning and a truncation
        with pytest.raises(InputError) as e:
            cmsoc.model_from_matrices(mats["mass"], mats["stiffness"], damping=mats["damping"])
    assert e.value.field == f"model.{which}" and "complex" in str(e.value)
    with pytest.raises(InputError, match="complex"):
        cmsoc.frame_from_arrays(np.array([[0, 0], [1, 1j]]), np.array([[0, 1]]), materials={}, sections={})


@pytest.mark.parametrize("argv, needle", [
    (["serach", "cfg.toml"], "no such command 'serach': did you mean 'search'?"),
    (["--quiet", "serach", "cfg.toml"], "no such command 'serach'"),
    (["--json", "modes", "cfg.toml"], "options follow the command"),
])
def test_a_mistyped_command_is_not_blamed_on_the_file(capsys, argv, needle):
    code, out, err = run_cli(capsys, *argv)
    line = assert_bad_input(code, out, err, needle)
    assert "cfg.toml" not in line.split(":")[1]


def test_binary_and_non_utf8_files_and_an_empty_key_are_named(tmp_path, capsys):
    for content, needle in ((b"\x00\xffbinary", "a binary file"), (b'title = "caf\xe9"\n', "another encoding"),
                            (b'[model]\n"" = 1\n', 'model: holds an empty key ("" = ...)')):
        (tmp_path / NAME).write_bytes(content)
        code, out, err = run_cli(capsys, "modes", tmp_path / NAME)
        assert_bad_input(code, out, err, NAME, needle)


def test_findings_read_like_errors():
    f = pl.Implausible("materials.a.E", "E = 1 ...")
    assert str(f) == "materials.a.E: E = 1 ..." and str(f.with_file("x.toml")) == "x.toml: materials.a.E: E = 1 ..."
    assert f.with_file("x.toml").with_file("y.toml").file == "x.toml"
    assert math.isclose(pl.member_lengths([("s", 0, 1)], {0: (0, 0), 1: (3, 4)}.__getitem__)["s"], 5.0)
