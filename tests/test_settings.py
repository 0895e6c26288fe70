"""Settings validate themselves: the TOML file, Python and the command-line flags get the same checks.

Every settings class checks its values in ``__post_init__`` (so ``dataclasses.replace`` with a bad
value raises an InputError naming the field as the TOML file spells it); the reader builds the
objects; the command line replaces fields with its flags and the error names the flag.
"""

import dataclasses
import re
import subprocess
import sys

import pytest

from cmsoc import InputError
from cmsoc.config import load_study, study_from_dict
from cmsoc.settings import (Case, ControlSettings, ManeuverSettings, Rayleigh, SearchSettings, Symmetry,
                            VerificationSettings, Weights)
from helpers import CONFIGS

FRAME_TEXT = (CONFIGS / "frame.toml").read_text(encoding="utf-8")
NAME = "settings.toml"


def frame_search(extra: str = "", base: str = 'modes = 3\nactuators = [1, 2]\ncandidates = "node_pairs"\n'
                                             'case = "case1"\n') -> str:
    """The shipped frame config with its [search] replaced by ``base`` + ``extra``."""
    text, n = re.subn(r"\[search\]\n.*?(?=\n\[)", lambda _: f"[search]\n{base}{extra}\n", FRAME_TEXT, count=1,
                      flags=re.S)
    assert n == 1
    return text


def write(tmp_path, text: str):
    path = tmp_path / NAME
    path.write_text(text, encoding="utf-8")
    return path


def field_of(make) -> str:
    with pytest.raises(InputError) as err:
        make()
    return err.value.field


# -- the Python route: dataclasses.replace checks like the reader -------------------------------
BAD_SEARCH = [
    (dict(force_limit=-1.0), "search.force_limit"),
    (dict(force_limit=0), "search.force_limit"),
    (dict(force_limit="capacityy"), "search.force_limit"),
    (dict(force_limit=True), "search.force_limit"),
    (dict(top=-3), "search.top"),
    (dict(top=0), "search.top"),
    (dict(top=2.5), "search.top"),
    (dict(top=True), "search.top"),
    (dict(workers=0), "search.workers"),
    (dict(time_limit=0), "search.time_limit"),
    (dict(time_limit=float("inf")), "search.time_limit"),
    (dict(time_limit=1e200), "search.time_limit"),
    (dict(seed=-1), "search.seed"),
    (dict(decide="fastest"), "search.decide"),
    (dict(load="envelope"), "search.energy"),
    (dict(load="impact"), "search.load"),
    (dict(load="envelope", energy=0), "search.energy"),
    (dict(energy=1.0), "search.energy"),
    (dict(stroke_limit=0), "search.stroke_limit"),
    (dict(settling_time_max=-1.0), "search.settling_time_max"),
    (dict(check_top=0), "search.check_top"),
    (dict(require_stable="yes"), "search.require_stable"),
    (dict(merge_equivalent=1), "search.merge_equivalent"),
    (dict(scheduler="localhost"), "search.scheduler"),
    (dict(positions=0), "search.positions"),
    (dict(positions=10**7), "search.positions"),
    (dict(chunk_size=0), "search.chunk_size"),
    (dict(exhaustive_limit=0), "search.exhaustive_limit"),
    (dict(modes=()), "search.modes"),
    (dict(modes=(0,)), "search.modes"),
    (dict(actuators=(1, -2)), "search.actuators"),
    (dict(max_length=0.0), "search.max_length"),
    (dict(candidates="edges"), "search.candidates"),
    (dict(candidates=("a", "b"), max_length=1.0), "search.max_length"),
    (dict(exclude=("1-2", "1-2")), "search.exclude"),
    (dict(exclude=("1-2",), require=("1-2",)), "search.require"),
    (dict(require=("1-2", "2-3", "3-4")), "search.require"),
    (dict(method="simplex"), "search.method"),
    (dict(objective="volume"), "search.objective"),
    (dict(robust="bogus"), "search.robust"),
    (dict(robust=None), "search.robust"),
    (dict(near_optimal=-0.01), "search.near_optimal"),
    (dict(near_optimal=float("nan")), "search.near_optimal"),
    (dict(near_optimal="5%"), "search.near_optimal"),
    (dict(near_optimal_max=0), "search.near_optimal_max"),
    (dict(near_optimal_max=10**8), "search.near_optimal_max"),
]


@pytest.mark.parametrize(("changes", "field"), BAD_SEARCH)
def test_search_settings_check_themselves(frame, changes, field):
    assert field_of(lambda: dataclasses.replace(frame.search, **changes)) == field


def test_good_search_settings_are_accepted_and_normalised(frame):
    s = dataclasses.replace(frame.search, force_limit="capacity", load="envelope", energy=2, time_limit=3,
                            stroke_limit=1e-3, settling_time_max=1, require_stable=True, decide="peak_force",
                            check_top=4, seed=7)
    assert s.force_limit == "capacity" and s.load == "envelope" and s.check_top == 4
    assert isinstance(s.energy, float) and isinstance(s.time_limit, float) and s.time_limit == 3.0
    assert dataclasses.replace(frame.search, force_limit=250).force_limit == 250.0
    assert SearchSettings().decide == "score" and SearchSettings().load == "case" and SearchSettings().check_top is None
    assert SearchSettings(modes=[2, 3]).modes == (2, 3)


BAD_OTHERS = [
    (lambda: VerificationSettings(dt=0), "verification.dt"),
    (lambda: VerificationSettings(dt=True), "verification.dt"),
    (lambda: VerificationSettings(t_end=-1.0), "verification.t_end"),
    (lambda: VerificationSettings(hht_alpha=-0.5), "verification.hht_alpha"),
    (lambda: VerificationSettings(modes=0), "verification.modes"),
    (lambda: VerificationSettings(method="euler"), "verification.method"),
    (lambda: VerificationSettings(load_step=0.0), "verification.load_step"),
    (lambda: VerificationSettings(load_step=((1e-3, 0.1), (0.0, 0.2))), "verification.load_step[1]"),
    (lambda: ManeuverSettings(horizon=-1), "maneuver.horizon"),
    (lambda: ManeuverSettings(force_limit=0), "maneuver.force_limit"),
    (lambda: ManeuverSettings(nodes=0), "maneuver.nodes"),
    (lambda: ManeuverSettings(method="shooting"), "maneuver.method"),
    (lambda: ManeuverSettings(output_limits={"3.ux": 0.0}), "maneuver.output_limits.3.ux"),
    (lambda: Weights(effort=0), "control.weights.effort"),
    (lambda: Weights(potential=-1), "control.weights.potential"),
    (lambda: Weights(kinetic=False), "control.weights.kinetic"),
    (lambda: Rayleigh(alpha=-1e-3), "control.rayleigh.alpha"),
    (lambda: Rayleigh(beta=-1e-3), "control.rayleigh.beta"),
    (lambda: ControlSettings(Qd=(1.0,), Qv=(1.0,), R=(0.0,)), "control.R"),
    (lambda: ControlSettings(Qd=(-1.0,), Qv=(1.0,), R=(1.0,)), "control.Qd"),
    (lambda: ControlSettings(Qd=(1.0,), R=(1.0,)), "control.Qv"),
    (lambda: ControlSettings(damping_ratio=-0.1), "control.damping_ratio"),
    (lambda: ControlSettings(damping_ratio=(0.1, -0.1)), "control.damping_ratio"),
    (lambda: ControlSettings(damping_ratio=0.01, rayleigh=Rayleigh()), "control.rayleigh"),
    (lambda: ControlSettings(t_end=0), "control.t_end"),
    (lambda: Symmetry(axis="w", at=0.5), "search.symmetry"),
    (lambda: Case(name="c", actuators=("F1",), modes=0, field="cases[2]"), "cases[2].modes"),
    (lambda: Case(name="c", actuators=("F1", "F1"), modes=1, field="cases[2]"), "cases[2].actuators"),
    (lambda: Case(name="c", actuators=("F1",), modes=2, initial_modal=(1.0,), field="cases[2]"),
     "cases[2].initial_modal"),
    (lambda: Case(name="c", actuators=("F1",), modes=1, horizon=0, field="cases[2]"), "cases[2].horizon"),
    (lambda: Case(name="c", actuators=("F1",), modes=3, field="cases[2]",
                  control=ControlSettings(Qd=(1.0,), Qv=(1.0,), R=(1.0,))), "cases[2].Qd"),
]


@pytest.mark.parametrize(("make", "field"), BAD_OTHERS)
def test_other_settings_check_themselves(make, field):
    assert field_of(make) == field


def test_replace_on_the_loaded_settings(frame, gantry):
    assert field_of(lambda: dataclasses.replace(frame.verification, dt=0)) == "verification.dt"
    assert field_of(lambda: dataclasses.replace(gantry.maneuver, horizon=-1)) == "maneuver.horizon"
    case = frame.cases[0]
    assert field_of(lambda: dataclasses.replace(case, modes=0)) == f"{case.field}.modes"
    assert field_of(lambda: dataclasses.replace(case.control, t_end=-1.0)) == "control.t_end"


def test_ints_are_numbers_and_bools_are_not():
    assert Weights(effort=2).effort == 2.0 and isinstance(Weights(effort=2).effort, float)
    assert VerificationSettings(dt=1, t_end=3).dt == 1.0
    assert ManeuverSettings(horizon=4).horizon == 4.0
    assert Rayleigh(alpha=0, beta=1).beta == 1.0
    assert ControlSettings(damping_ratio=0).damping_ratio == 0.0
    for make in (lambda: ManeuverSettings(horizon=True), lambda: SearchSettings(max_length=True),
                 lambda: SearchSettings(workers=True), lambda: SearchSettings(seed=False)):
        with pytest.raises(InputError, match="must be an? (number|integer)"):
            make()


# -- the TOML route names the same fields ----------------------------------------------------
BAD_TOML = [
    ("force_limit = -1.0", "search.force_limit"),
    ('force_limit = "capacityy"', "search.force_limit"),
    ("force_limit = true", "search.force_limit"),
    ("top = -3", "search.top"),
    ("workers = 0", "search.workers"),
    ("time_limit = 0", "search.time_limit"),
    ("seed = -1", "search.seed"),
    ('decide = "fastest"', "search.decide"),
    ('load = "envelope"', "search.energy"),
    ('load = "envelope"\nenergy = 0.0', "search.energy"),
    ("energy = 5.0", "search.energy"),
    ("stroke_limit = 0", "search.stroke_limit"),
    ("settling_time_max = -0.5", "search.settling_time_max"),
    ("check_top = 0", "search.check_top"),
    ('require_stable = "yes"', "search.require_stable"),
    ('scheduler = "localhost"', "search.scheduler"),
    ("chunk_size = 0", "search.chunk_size"),
    ('exclude = ["1-2", "1-2"]', "search.exclude"),
    ('robust = "worst"', "search.robust"),
    ('robust = "average"', "search.robust"),
    ("near_optimal = -1", "search.near_optimal"),
    ("near_optimal = 0.1\nnear_optimal_max = 0", "search.near_optimal_max"),
    ("near_optimal_max = 50", "search.near_optimal_max"),
]


@pytest.mark.parametrize(("line", "field"), BAD_TOML)
def test_toml_route_names_the_same_fields(tmp_path, line, field):
    with pytest.raises(InputError) as err:
        load_study(write(tmp_path, frame_search(line)))
    assert err.value.field == field and err.value.file == NAME


def test_toml_reads_the_new_search_keys(tmp_path):
    s = load_study(write(tmp_path, frame_search('load = "envelope"\nenergy = 12\nforce_limit = "capacity"\n'
                                                'stroke_limit = 2e-3\nsettling_time_max = 0.5\nrequire_stable = true\n'
                                                'decide = "cost"\ncheck_top = 7\n'))).search
    assert (s.load, s.energy, s.force_limit, s.stroke_limit, s.settling_time_max, s.require_stable, s.decide,
            s.check_top) == ("envelope", 12.0, "capacity", 2e-3, 0.5, True, "cost", 7)
    assert load_study(write(tmp_path, frame_search("force_limit = 3"))).search.force_limit == 3.0


@pytest.mark.parametrize(("old", "new", "field"), [
    ("dt = 1e-4", "dt = 0.0", "verification.dt"),
    ("dt = 1e-4", "dt = true", "verification.dt"),
    ('method = "modal"', 'method = "modal"\nhht_alpha = 0.1', "verification.hht_alpha"),
    ('method = "modal"', 'method = "modal"\nload_step = [[1e-3, 0.1], [-1e-3, 0.2]]', "verification.load_step[1]"),
    ("modes = 4\n", "modes = 0\n", "verification.modes"),
])
def test_toml_verification_fields(tmp_path, old, new, field):
    block = FRAME_TEXT[FRAME_TEXT.index("[verification]"):]
    text = FRAME_TEXT.replace(block, block.replace(old, new, 1))
    with pytest.raises(InputError) as err:
        load_study(write(tmp_path, text))
    assert err.value.field == field


def _lumped(**tables):
    return {"model": {"type": "lumped", "dofs": ["x", "Ltheta"], "mass": [[2.0, -1.0], [-1.0, 1.0]],
                      "stiffness": [[0.0, 0.0], [0.0, 9.8]]},
            "actuators": {"Fa": {"vector": {"x": 1.0}}}, **tables}


CASE = {"name": "B", "actuators": ["Fa"], "modes": 2, "initial_displacement": {"x": -5.0}}


@pytest.mark.parametrize(("tables", "field"), [
    ({"control": {"weights": {"effort": 0.0}}}, "control.weights.effort"),
    ({"cases": [dict(CASE, weights={"effort": 0.0})]}, "cases[0].weights.effort"),
    ({"cases": [dict(CASE, Qd=[1.0, 1.0], Qv=[1.0, 1.0], R=[1.0, 0.0])]}, "cases[0].R"),
    ({"control": {"Qd": [1.0], "Qv": [1.0], "R": [1.0]}, "cases": [CASE]}, "control.Qd"),
    ({"cases": [dict(CASE, Qd=[1.0], Qv=[1.0], R=[1.0])]}, "cases[0].Qd"),
    ({"cases": [dict(CASE, rayleigh={"alpha": -1.0})]}, "cases[0].rayleigh.alpha"),
    ({"cases": [dict(CASE, damping_ratio=0.1, rayleigh={"alpha": 1.0})]}, "cases[0].rayleigh"),
    ({"cases": [dict(CASE, t_end=0.0)]}, "cases[0].t_end"),
    ({"cases": [dict(CASE, modes=0)]}, "cases[0].modes"),
    ({"cases": [dict(CASE, horizon=-2.0)]}, "cases[0].horizon"),
    ({"cases": [CASE], "maneuver": {"case": "B", "horizon": -1.0}}, "maneuver.horizon"),
    ({"cases": [CASE], "maneuver": {"case": "B", "nodes": 0}}, "maneuver.nodes"),
])
def test_control_and_case_fields_name_where_they_were_given(tables, field):
    with pytest.raises(InputError) as err:
        study_from_dict(_lumped(**tables), "in-python")
    assert err.value.field == field and err.value.file == "in-python"


# -- materials and sections: yield stress and buckling length factor --------------------------
def test_yield_stress_and_buckling_factor_arrive_on_the_sections(tmp_path, frame):
    text = FRAME_TEXT.replace("density = 2800.0\n", "density = 2800.0\nyield_stress = 2.4e8\n", 1)
    text = text.replace('Iz = 4585.33e-12\n', 'Iz = 4585.33e-12\nbuckling_length_factor = 0.7\n', 1)
    sections = load_study(write(tmp_path, text)).model.sections
    assert sections["member"].yield_stress == 2.4e8 and sections["member"].buckling_length_factor == 0.7
    assert sections["top"].yield_stress == 2.4e8 and sections["top"].buckling_length_factor == 1.0
    default = frame.model.sections
    assert set(default) == {"member", "top"}
    assert default["member"].yield_stress is None and default["member"].buckling_length_factor == 1.0


@pytest.mark.parametrize(("old", "new", "field"), [
    ("density = 2800.0\n", "density = 2800.0\nyield_stress = 0.0\n", "materials.al.yield_stress"),
    ("density = 2800.0\n", 'density = 2800.0\nyield_stress = "steel"\n', "materials.al.yield_stress"),
    ("Iz = 4585.33e-12\n", "Iz = 4585.33e-12\nbuckling_length_factor = -1.0\n",
     "sections.member.buckling_length_factor"),
])
def test_bad_yield_stress_or_buckling_factor(tmp_path, old, new, field):
    with pytest.raises(InputError) as err:
        load_study(write(tmp_path, FRAME_TEXT.replace(old, new, 1)))
    assert err.value.field == field


# -- the command line: flags go through the same checks and name the flag ------------------------
def run_cli(capsys, *argv):
    from cmsoc.cli import main
    code = main([str(a) for a in argv])
    cap = capsys.readouterr()
    return code, cap.out, cap.err


@pytest.mark.parametrize(("args", "flag"), [
    (["--top", "0"], "--top"), (["--top", "-3"], "--top"), (["--workers", "0"], "--workers"),
    (["--time-limit", "0"], "--time-limit"), (["--time-limit", "nan"], "--time-limit"),
    (["--scheduler", "localhost"], "--scheduler"),
])
def test_search_flags_are_checked_by_the_settings(tmp_path, capsys, args, flag):
    cfg = write(tmp_path, frame_search())
    code, out, err = run_cli(capsys, "search", cfg, "--out", tmp_path / "report", "--quiet", *args)
    assert code == 2, err
    assert out == "" and len(err.strip().splitlines()) == 1 and "Traceback" not in err
    assert err.startswith(f"error: {NAME}: {flag}: ")
    assert not (tmp_path / "report").exists()


@pytest.mark.parametrize(("command", "args", "flag"), [
    ("verify", ["--dt", "0"], "--dt"), ("verify", ["--t-end", "-1"], "--t-end"),
    ("verify", ["--load-step", "inf"], "--load-step"), ("verify", ["--modes", "0"], "--modes"),
])
def test_verify_flags_are_checked_by_the_settings(tmp_path, capsys, command, args, flag):
    code, out, err = run_cli(capsys, command, CONFIGS / "frame.toml", "--case", "verify2", *args)
    assert code == 2 and err.startswith(f"error: frame.toml: {flag}: ") and err.count("\n") == 1, err


def test_maneuver_horizon_flag_is_checked_by_the_settings(capsys):
    code, out, err = run_cli(capsys, "maneuver", CONFIGS / "gantry.toml", "--horizon", "-1")
    assert code == 2 and err.startswith("error: gantry.toml: --horizon: ") and err.count("\n") == 1, err


def test_cli_choices_are_the_settings_lists():
    from cmsoc import cli, control, settings
    for enum, values in ((cli.Route, settings.CONTROL_ROUTES), (cli.VerifyMethod, settings.VERIFICATION_METHODS),
                         (cli.ManeuverMethod, settings.MANEUVER_METHODS), (cli.SearchMethod, settings.SEARCH_METHODS),
                         (cli.Objective, settings.SEARCH_OBJECTIVES)):
        assert tuple(m.value for m in enum) == values
        assert all(isinstance(m, str) and m == m.value for m in enum)
    assert tuple(control.ROUTES) == settings.CONTROL_ROUTES


def test_the_settings_layer_imports_no_model_and_the_cli_no_numpy():
    code = ("import sys, cmsoc.settings; bad = [m for m in ('cmsoc.modal', 'cmsoc.model.build', 'cmsoc.model.frame', "
            "'cmsoc.config', 'scipy') if m in sys.modules]; import cmsoc.cli; print(bad)")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"
    code = "import sys, cmsoc.cli; print('numpy' in sys.modules, 'cmsoc.settings' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True).stdout
    assert out.strip() == "False False"
