"""The command line's contract for bad input (interface spec, "Command line").

Bad input exits with status 2 and prints ONE short line on stderr,
``error: <file>: <field>: <message>``, naming the file and the offending
field, never a traceback.  Degenerate physics (a mode no actuator sees, more
modes than DOFs) is not bad input: status 0, ``null`` and a ``diagnostic``.

Each bad config is a frozen copy of a shipped config (tests/data/frame.toml,
gantry.toml, beam.toml, so that editing configs/ does not move the mutation
targets) with a small textual mutation, written to ``tmp_path``.
"""

from __future__ import annotations

import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from helpers import (CONFIGS, FRAME, FRAME_LINE2, FRAME_SIGN_DOFS, FRAME_SUPPORTS, GANTRY, NAME, assert_bad_input,
                     mutate, parse_json, run_cli, write_config)

# Snippets of the frozen configs that the mutations edit (the frame's supports, sign_dofs and
# lines[2] are in helpers.py, shared with test_robustness).
FRAME_CASE0 = 'name = "case1"\nactuators = ["F1"]\nmodes = 3\n'               # cases[0]
FRAME_K8 = "k8 = [1.0, 3.0]\n"
FRAME_F1 = "F1 = { between = [18, 27] }"
GANTRY_MASS = "mass = [[2.0, -1.0], [-1.0, 1.0]]"
GANTRY_STIFFNESS = "stiffness = [[0.0, 0.0], [0.0, 9.8]]"
GANTRY_CASE_A = 'name = "caseA"\nactuators = ["Fa"]\nmodes = 2\n'              # cases[0]


# -- helpers ------------------------------------------------------------------
def bad(id_: str, base: str, *edits: tuple[str, str], field: str, append: str = "", extra: tuple = ()):
    """One row of a bad-config table: the mutated text and the field the message must name."""
    return pytest.param(mutate(base, *edits, append=append), field, extra, id=id_)


COMMANDS = pytest.mark.parametrize("command", ["modes", "structural"])


# -- the file itself ------------------------------------------------------
@COMMANDS
def test_missing_config_file(tmp_path, capsys, command):
    path = tmp_path / "does-not-exist.toml"
    code, out, err = run_cli(capsys, command, path)
    assert_bad_input(code, out, err, "does-not-exist.toml", "not found")


@COMMANDS
def test_config_is_a_directory(tmp_path, capsys, command):
    code, out, err = run_cli(capsys, command, tmp_path)
    assert_bad_input(code, out, err, tmp_path.name)


MALFORMED = [
    pytest.param('[model\ntype = "frame2d"\n', id="unclosed-table-header"),
    pytest.param(mutate("frame", ('type = "frame2d"', 'type = "frame2d')), id="unterminated-string"),
    pytest.param(mutate("frame", ("E = 7.17e10", "E = ")), id="missing-value"),
    pytest.param(mutate("frame", ("density = 2800.0", "density 2800.0")), id="missing-equals"),
    # a TOML key defined twice is malformed TOML
    pytest.param(mutate("frame", (FRAME_F1, FRAME_F1 + "\n" + FRAME_F1)), id="duplicate-actuator-key"),
    pytest.param(mutate("frame", append='[model]\ntype = "frame2d"\n'), id="duplicate-model-table"),
]


@COMMANDS
@pytest.mark.parametrize("text", MALFORMED)
def test_malformed_toml(tmp_path, capsys, command, text):
    code, out, err = run_cli(capsys, command, write_config(tmp_path, text))
    line = assert_bad_input(code, out, err, NAME, "TOML")
    assert "line" in line, "the syntax error's location is the 'field' of malformed TOML"


def test_not_utf8(tmp_path, capsys):
    path = tmp_path / NAME
    path.write_bytes(b'title = "\xff\xfe"\n')
    code, out, err = run_cli(capsys, "structural", path)
    assert_bad_input(code, out, err, NAME)


# -- bad values in a well-formed file -----------------------
BAD_CONFIGS = [
    # unknown top-level section
    bad("unknown-section-modelz", "frame", append="[modelz]\ntype = 1\n", field="modelz"),
    bad("unknown-top-level-key", "gantry", ("title =", "colour = 1\ntitle ="), field="colour"),
    bad("model-missing", "gantry", ('[model]\ntype = "lumped"\n', "[mode]\n"), field="mode"),
    # unknown key inside a section
    bad("model-typo", "frame", ('[model]\ntype = "frame2d"\n', '[model]\ntype = "frame2d"\ntypo = 1\n'),
        field="model.typo"),
    bad("lumped-model-typo", "gantry", (GANTRY_MASS, GANTRY_MASS + "\ntypo = 1"), field="model.typo"),
    bad("beam-model-typo", "beam", ("EI = 1.0", "EI = 1.0\ntypo = 1"), field="model.typo"),
    bad("line-unknown-key", "frame", (FRAME_LINE2, FRAME_LINE2 + "colour = 1\n"), field="lines[2].colour"),
    bad("case-unknown-key", "frame", (FRAME_CASE0, FRAME_CASE0 + "colour = 1\n"), field="cases[0].colour"),
    bad("control-unknown-key", "frame", ("[control]\n", "[control]\ncolour = 1\n"), field="control.colour"),
    bad("weights-unknown-key", "frame", ("effort = 1.0 }", "effort = 1.0, greed = 1.0 }"),
        field="control.weights.greed"),
    bad("modes-unknown-key", "gantry", ("[modes]\ncount = 2\n", "[modes]\ncount = 2\ncolour = 1\n"),
        field="modes.colour"),
    bad("material-unknown-key", "frame", ("E = 7.17e10", "E = 7.17e10\ncolour = 1"), field="materials.al.colour"),
    bad("section-unknown-key", "frame", ("area = 76e-6", "area = 76e-6\ncolour = 1"),
        field="sections.member.colour"),
    bad("support-unknown-key", "frame", ('dofs = "all"\n', 'dofs = "all"\ncolour = 1\n'), field="supports[0].colour"),
    bad("actuator-unknown-key", "frame", (FRAME_F1, "F1 = { between = [18, 27], colour = 1 }"),
        field="actuators.F1.colour"),
    bad("maneuver-unknown-key", "gantry", ("horizon = 4.0", "horizon = 4.0\ncolour = 1"), field="maneuver.colour"),
    bad("search-unknown-key", "beam", ("top = 5", "top = 5\ncolour = 1"), field="search.colour"),
    bad("point-mass-unknown-key", "frame", append='[[point_masses]]\nnode = "k8"\nmass = 1.0\ncolour = 1\n',
        field="point_masses[0].colour"),
    # unknown model type
    bad("model-type-unknown", "frame", ('type = "frame2d"', 'type = "frame4d"'), field="model.type"),
    bad("model-type-not-string", "frame", ('type = "frame2d"', "type = 2"), field="model.type"),
    bad("model-type-missing", "gantry", ('type = "lumped"\n', ""), field="model.type"),
    # node references
    bad("between-unknown-node-id", "frame", (FRAME_F1, "F1 = { between = [18, 999] }"), field="actuators.F1"),
    bad("between-node-zero", "frame", (FRAME_F1, "F1 = { between = [0, 27] }"), field="actuators.F1"),
    bad("between-unknown-keypoint", "frame", (FRAME_F1, 'F1 = { between = ["k7", "k99"] }'), field="actuators.F1"),
    bad("between-coordinates-no-node", "frame", (FRAME_F1, "F1 = { between = [[0.5, 0.5], 27] }"),
        field="actuators.F1"),
    bad("between-coordinates-3d-in-2d", "frame", (FRAME_F1, "F1 = { between = [[0.0, 3.0, 0.0], 18] }"),
        field="actuators.F1"),
    bad("between-one-node", "frame", (FRAME_F1, "F1 = { between = [18] }"), field="actuators.F1.between"),
    bad("between-same-node", "frame", (FRAME_F1, 'F1 = { between = [27, "k7"] }'), field="actuators.F1"),
    bad("between-bool", "frame", (FRAME_F1, "F1 = { between = [18, true] }"), field="actuators.F1"),
    bad("actuator-no-kind", "frame", (FRAME_F1, "F1 = { }"), field="actuators.F1"),
    bad("actuator-not-table", "frame", (FRAME_F1, "F1 = 18"), field="actuators.F1"),
    bad("point-force-zero-direction", "frame", (FRAME_F1, "F1 = { node = 27, direction = [0.0, 0.0] }"),
        field="actuators.F1.direction"),
    bad("point-force-unknown-node", "frame", (FRAME_F1, "F1 = { node = 999, direction = [1.0, 0.0] }"),
        field="actuators.F1.node"),
    bad("lumped-between", "gantry", ('Fa = { vector = { "x" = 1.0 } }', 'Fa = { between = ["x", "Ltheta"] }'),
        field="actuators.Fa.between"),
    bad("lumped-vector-unknown-dof", "gantry", ('{ "x" = 1.0 }', '{ "y" = 1.0 }'), field="actuators.Fa.vector.y"),
    bad("vector-all-zero", "gantry", ('{ "x" = 1.0 }', '{ "x" = 0.0 }'), field="actuators.Fa.vector"),
    bad("vector-weight-string", "gantry", ('{ "x" = 1.0 }', '{ "x" = "one" }'), field="actuators.Fa.vector.x"),
    bad("beam-position-outside", "beam", ("position = 0.3333", "position = 1.5"), field="actuators.B1.position"),
    bad("line-unknown-keypoint", "frame", (FRAME_LINE2, FRAME_LINE2.replace('"k4"', '"k9"')), field="lines[2]"),
    bad("line-unknown-section", "frame", (FRAME_LINE2, FRAME_LINE2.replace('"member"', '"beam"')),
        field="lines[2].section"),
    bad("support-unknown-keypoint", "frame", ('nodes = ["k1", "k2"]', 'nodes = ["k1", "k99"]'),
        field="supports[0].nodes[1]"),
    bad("support-bad-dof", "frame", ('dofs = "all"', 'dofs = ["uz"]'), field="supports[0].dofs"),
    bad("point-mass-unknown-node", "frame", append='[[point_masses]]\nnode = 999\nmass = 1.0\n',
        field="point_masses[0].node"),
    bad("point-mass-negative", "frame", append='[[point_masses]]\nnode = "k8"\nmass = -1.0\n',
        field="point_masses[0].mass"),
    bad("keypoint-wrong-dimension", "frame", (FRAME_K8, "k8 = [1.0, 3.0, 0.0]\n"), field="keypoints.k8"),
    bad("section-unknown-material", "frame", ('material = "al"\narea = 0.0357e-2', 'material = "steel"\narea = 0.0357e-2'),
        field="sections.top.material"),
    # unknown actuator name in a case
    bad("case-unknown-actuator", "frame", (FRAME_CASE0, FRAME_CASE0.replace('"F1"', '"F9"')),
        field="cases[0].actuators[0]", extra=("F9",)),
    bad("case-unknown-second-actuator", "frame", ('actuators = ["F2", "F3"]', 'actuators = ["F2", "F9"]'),
        field="cases[4].actuators[1]", extra=("F9",)),
    bad("case-actuator-twice", "frame", (FRAME_CASE0, FRAME_CASE0.replace('["F1"]', '["F1", "F1"]')),
        field="cases[0].actuators"),
    bad("case-actuators-not-list", "frame", (FRAME_CASE0, FRAME_CASE0.replace('["F1"]', '"F1"')),
        field="cases[0].actuators"),
    # unknown DOFs in outputs and sign_dofs
    bad("outputs-bad-dof-name", "frame", ('outputs = ["27.ux"', 'outputs = ["27.uz"'), field="control.outputs[0]"),
    bad("outputs-unknown-node", "frame", ('"24.uy"]', '"999.uy"]'), field="control.outputs[2]"),
    bad("outputs-not-a-dof", "frame", ('outputs = ["27.ux"', 'outputs = ["27"'), field="control.outputs[0]"),
    bad("outputs-lumped-unknown-label", "gantry", ('outputs = ["x", "Ltheta"]', 'outputs = ["x", "theta"]'),
        field="control.outputs[1]"),
    bad("sign-dofs-bad-dof-name", "frame", (FRAME_SIGN_DOFS, FRAME_SIGN_DOFS.replace('"27.ux"', '"27.uz"')),
        field="modes.sign_dofs[0]"),
    bad("sign-dofs-unknown-node", "frame", (FRAME_SIGN_DOFS, FRAME_SIGN_DOFS.replace('"-24.uy"', '"-999.uy"')),
        field="modes.sign_dofs[3]"),
    bad("sign-dofs-lumped-unknown-label", "gantry", ("[modes]\ncount = 2\n", '[modes]\ncount = 2\nsign_dofs = ["y"]\n'),
        field="modes.sign_dofs[0]"),
    bad("case-initial-displacement-unknown-dof", "gantry", ('{ "x" = -5.0 }', '{ "y" = -5.0 }'),
        field="cases[0].initial_displacement.y"),
    bad("case-sensors-unknown-dof", "gantry", (GANTRY_CASE_A, GANTRY_CASE_A + 'sensors = { position = ["y"] }\n'),
        field="cases[0].sensors.position[0]"),
    # zero-length lines
    bad("line-from-equals-to", "frame", append='[[lines]]\nfrom = "k7"\nto = "k7"\nsection = "member"\n',
        field="lines[9]"),
    bad("keypoints-at-same-coordinates", "frame", (FRAME_K8, FRAME_K8 + "k9 = [0.0, 3.0]\n"),
        append='[[lines]]\nfrom = "k7"\nto = "k9"\nsection = "member"\n', field="keypoints.k9",
        extra=("k7",)),
    # non-positive material and section values, bad divisions
    bad("E-zero", "frame", ("E = 7.17e10", "E = 0.0"), field="materials.al.E"),
    bad("E-negative", "frame", ("E = 7.17e10", "E = -7.17e10"), field="materials.al.E"),
    bad("E-nan", "frame", ("E = 7.17e10", "E = nan"), field="materials.al.E"),
    bad("E-inf", "frame", ("E = 7.17e10", "E = inf"), field="materials.al.E"),
    bad("E-string", "frame", ("E = 7.17e10", 'E = "7.17e10"'), field="materials.al.E"),
    bad("density-zero", "frame", ("density = 2800.0", "density = 0.0"), field="materials.al.density"),
    bad("density-negative", "frame", ("density = 2800.0", "density = -1.0"), field="materials.al.density"),
    bad("area-zero", "frame", ("area = 76e-6", "area = 0.0"), field="sections.member.area"),
    bad("area-negative", "frame", ("area = 76e-6", "area = -76e-6"), field="sections.member.area"),
    bad("Iz-zero", "frame", ("Iz = 4585.33e-12", "Iz = 0.0"), field="sections.member.Iz"),
    bad("divisions-zero", "frame", (FRAME_LINE2, FRAME_LINE2.replace("5", "0")), field="lines[2].divisions"),
    bad("divisions-negative", "frame", (FRAME_LINE2, FRAME_LINE2.replace("5", "-3")), field="lines[2].divisions"),
    bad("divisions-non-integer", "frame", (FRAME_LINE2, FRAME_LINE2.replace("5", "2.5")),
        field="lines[2].divisions"),
    bad("divisions-string", "frame", (FRAME_LINE2, FRAME_LINE2.replace("5", '"5"')), field="lines[2].divisions"),
    bad("divisions-bool", "frame", (FRAME_LINE2, FRAME_LINE2.replace("5", "true")), field="lines[2].divisions"),
    bad("beam-EI-zero", "beam", ("EI = 1.0", "EI = 0.0"), field="model.EI"),
    bad("beam-length-negative", "beam", ("\nlength = 1.0", "\nlength = -1.0"), field="model.length"),
    # lumped matrices
    bad("mass-singular", "gantry", (GANTRY_MASS, "mass = [[1.0, 1.0], [1.0, 1.0]]"), field="model.mass"),
    bad("mass-coupled-massless", "gantry", (GANTRY_MASS, "mass = [[1.0, 0.5], [0.5, 0.0]]"), field="model.mass"),
    bad("mass-negative", "gantry", (GANTRY_MASS, "mass = [[1.0, 0.0], [0.0, -1.0]]"), field="model.mass"),
    bad("mass-not-positive-definite", "gantry", (GANTRY_MASS, "mass = [[1.0, 2.0], [2.0, 1.0]]"),
        field="model.mass"),
    bad("mass-not-symmetric", "gantry", (GANTRY_MASS, "mass = [[2.0, -1.0], [0.0, 1.0]]"), field="model.mass"),
    bad("mass-nan", "gantry", (GANTRY_MASS, "mass = [[2.0, -1.0], [-1.0, nan]]"), field="model.mass"),
    bad("mass-strings", "gantry", (GANTRY_MASS, 'mass = [["a", "b"], ["c", "d"]]'), field="model.mass"),
    bad("stiffness-ragged", "gantry", (GANTRY_STIFFNESS, "stiffness = [[0.0, 0.0], [0.0]]"),
        field="model.stiffness"),
    bad("stiffness-non-square", "gantry", (GANTRY_STIFFNESS, "stiffness = [[0.0, 0.0, 0.0], [0.0, 9.8, 0.0]]"),
        field="model.stiffness"),
    bad("stiffness-wrong-size", "gantry",
        (GANTRY_STIFFNESS, "stiffness = [[0.0, 0.0, 0.0], [0.0, 9.8, 0.0], [0.0, 0.0, 1.0]]"),
        field="model.stiffness"),
    bad("stiffness-vector", "gantry", (GANTRY_STIFFNESS, "stiffness = [0.0, 9.8]"), field="model.stiffness"),
    bad("stiffness-negative-diagonal", "gantry", (GANTRY_STIFFNESS, "stiffness = [[0.0, 0.0], [0.0, -9.8]]"),
        field="model.stiffness"),
    bad("dofs-duplicate", "gantry", ('dofs = ["x", "Ltheta"]', 'dofs = ["x", "x"]'), field="model.dofs"),
    bad("mass-missing", "gantry", (GANTRY_MASS, ""), field="model.mass"),
    # duplicate names
    bad("duplicate-case-name", "frame", ('name = "case2"', 'name = "case1"'), field="cases[1].name"),
    bad("duplicate-line", "frame", append='[[lines]]\nfrom = "k1"\nto = "k3"\nsection = "member"\n',
        field="lines[9]"),
    bad("duplicate-line-reversed", "frame", append='[[lines]]\nfrom = "k3"\nto = "k1"\nsection = "member"\n',
        field="lines[9]"),
    # case modes
    bad("case-modes-zero", "frame", (FRAME_CASE0, FRAME_CASE0.replace("modes = 3", "modes = 0")),
        field="cases[0].modes"),
    bad("case-modes-negative", "frame", (FRAME_CASE0, FRAME_CASE0.replace("modes = 3", "modes = -1")),
        field="cases[0].modes"),
    bad("case-modes-string", "frame", (FRAME_CASE0, FRAME_CASE0.replace("modes = 3", 'modes = "three"')),
        field="cases[0].modes"),
    bad("case-modes-float", "frame", (FRAME_CASE0, FRAME_CASE0.replace("modes = 3", "modes = 3.0")),
        field="cases[0].modes"),
    bad("case-modes-missing", "frame", (FRAME_CASE0, FRAME_CASE0.replace("modes = 3\n", "")),
        field="cases[0].modes"),
    bad("case-name-missing", "frame", (FRAME_CASE0, FRAME_CASE0.replace('name = "case1"\n', "")),
        field="cases[0].name"),
    bad("case-name-empty", "frame", (FRAME_CASE0, FRAME_CASE0.replace('"case1"', '""')), field="cases[0].name"),
    bad("case-initial-modal-string", "frame", ("initial_modal = [0.05, 0.005, 0.0045]\n\n[[cases]]\nname = \"case2\"",
                                               "initial_modal = \"big\"\n\n[[cases]]\nname = \"case2\""),
        field="cases[0].initial_modal"),
    bad("case-effort-weight-zero", "frame", (FRAME_CASE0, FRAME_CASE0 + "weights = { effort = 0.0 }\n"),
        field="cases[0].weights.effort"),
    bad("cases-not-array", "gantry", ("[[cases]]", "[cases]"), field="cases"),
    bad("modes-count-zero", "gantry", ("count = 2", "count = 0"), field="modes.count"),
    bad("control-damping-negative", "frame", ("damping_ratio = 0.0", "damping_ratio = -0.1"),
        field="control.damping_ratio"),
    bad("control-t-end-zero", "frame", ("t_end = 0.6", "t_end = 0.0"), field="control.t_end"),
    # sections referring to an unknown case
    bad("maneuver-unknown-case", "gantry", ('case = "caseA"', 'case = "nope"'), field="maneuver.case",
        extra=("nope",)),
    bad("search-unknown-case", "beam", ('case = "beam"', 'case = "nope"'), field="search.case", extra=("nope",)),
    bad("verification-unknown-case", "frame", append='[verification]\nmodes = 4\ncase = "nope"\n',
        field="verification.case", extra=("nope",)),
]


@COMMANDS
@pytest.mark.parametrize(("text", "field", "extra"), BAD_CONFIGS)
def test_bad_config(tmp_path, capsys, command, text, field, extra):
    code, out, err = run_cli(capsys, command, write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, field, *extra)


def test_message_format(tmp_path, capsys):
    """Exactly ``error: <file>: <field>: <message>``."""
    text = mutate("frame", (FRAME_LINE2, FRAME_LINE2.replace("5", "0")))
    code, out, err = run_cli(capsys, "structural", write_config(tmp_path, text))
    line = assert_bad_input(code, out, err)
    assert line.startswith(f"error: {NAME}: lines[2].divisions: ")
    assert len(line) < 300


def test_json_flag_does_not_change_errors(tmp_path, capsys):
    text = mutate("frame", (FRAME_F1, "F1 = { between = [18, 999] }"))
    code, out, err = run_cli(capsys, "structural", write_config(tmp_path, text), "--json")
    assert_bad_input(code, out, err, NAME, "actuators.F1")


@COMMANDS
def test_maneuver_case_not_a_string(tmp_path, capsys, command):
    text = mutate("gantry", ('case = "caseA"', 'case = ["caseA"]'))
    code, out, err = run_cli(capsys, command, write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, "maneuver.case")


# -- mechanisms and rigid-body modes ----------------------------------------------
FREE_FRAME = mutate("frame", (FRAME_SUPPORTS, ""), (FRAME_SIGN_DOFS, ""))


def test_free_floating_frame_has_three_rigid_modes(tmp_path, capsys):
    """(a) A frame2d without supports is a free body: 3 rigid-body modes, not an error."""
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, FREE_FRAME), "--json")
    assert code == 0, err
    obj = parse_json(out)
    assert obj["n_rigid"] == 3
    omegas = [m["omega"] for m in obj["modes"]]
    assert omegas[:3] == pytest.approx([0.0, 0.0, 0.0], abs=1e-6)
    assert omegas[3] > 1.0


MECHANISMS = [
    # (b) a supported frame with a node on no element (a point mass on a loose keypoint)
    bad("loose-point-mass", "frame", (FRAME_K8, FRAME_K8 + "k9 = [2.0, 0.0]\n"),
        append='[[point_masses]]\nnode = "k9"\nmass = 1.0\n', field="model", extra=("mechanism",)),
    # a supported frame with a second member attached to nothing: rigid modes although supported
    bad("supported-with-loose-member", "frame", (FRAME_K8, FRAME_K8 + 'k9 = [3.0, 0.0]\nk10 = [3.0, 1.0]\n'),
        append='[[lines]]\nfrom = "k9"\nto = "k10"\nsection = "member"\n', field="supports",
        extra=("mechanism",)),
    # a free frame plus a free member: 6 zero modes, more than a free plane body's 3
    bad("free-with-loose-member", FREE_FRAME, (FRAME_K8, FRAME_K8 + 'k9 = [3.0, 0.0]\nk10 = [3.0, 1.0]\n'),
        append='[[lines]]\nfrom = "k9"\nto = "k10"\nsection = "member"\n', field="model",
        extra=("mechanism",)),
]


@COMMANDS
@pytest.mark.parametrize(("text", "field", "extra"), MECHANISMS)
def test_mechanism_is_bad_input(tmp_path, capsys, command, text, field, extra):
    code, out, err = run_cli(capsys, command, write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, field, *extra)


NO_FREE_DOF = """\
[model]
type = "frame2d"
[materials.al]
E = 7.17e10
density = 2800.0
[sections.s]
material = "al"
area = 76e-6
Iz = 4585.33e-12
[keypoints]
a = [0.0, 0.0]
b = [1.0, 0.0]
[[lines]]
from = "a"
to = "b"
section = "s"
[[supports]]
nodes = ["a", "b"]
"""


def test_frame_with_no_free_dof(tmp_path, capsys):
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, NO_FREE_DOF))
    assert_bad_input(code, out, err, NAME)


ZERO_MODE_LUMPED = [
    pytest.param("stiffness = [[0.0, 0.0], [0.0, 0.0]]", id="2dof-zero-stiffness"),
    pytest.param(('dofs = ["a", "b", "c"]', "mass = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]",
                  "stiffness = [[1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [0.0, 0.0, 0.0]]"), id="3dof-rank-one"),
]


def _lumped(matrices: str | tuple[str, str, str]) -> str:
    """The gantry with other matrices: a stiffness line, or (dofs, mass, stiffness) of a 3-DOF model."""
    text = GANTRY
    if isinstance(matrices, tuple):
        dofs, mass, stiffness = matrices
        text = mutate(text, ('dofs = ["x", "Ltheta"]', dofs), (GANTRY_MASS, mass), (GANTRY_STIFFNESS, stiffness),
                      ('Fa = { vector = { "x" = 1.0 } }', 'Fa = { vector = { "a" = 1.0, "c" = 1.0 } }'),
                      ('outputs = ["x", "Ltheta"]', 'outputs = ["a", "c"]'),
                      ('{ "x" = -5.0 }', '{ "a" = -5.0 }'), ("Qd = [0.0, 0.0]", "Qd = [0.0, 0.0, 0.0]"),
                      ("count = 2", "count = 3"))
    else:
        text = mutate(text, (GANTRY_STIFFNESS, matrices))
    return text


@pytest.mark.parametrize("command", ["modes", "structural"])
@pytest.mark.parametrize("matrices", ZERO_MODE_LUMPED)
def test_lumped_rigid_body_modes_are_allowed(tmp_path, capsys, command, matrices):
    """(c) A lumped model's zero modes are rigid-body modes, not an error."""
    code, out, err = run_cli(capsys, command, write_config(tmp_path, _lumped(matrices)), "--json")
    assert code == 0, err
    parse_json(out)


def test_lumped_zero_stiffness_reports_rigid_modes(tmp_path, capsys):
    """K = 0: both modes are rigid, and the residual is a number (not 0/0)."""
    text = _lumped("stiffness = [[0.0, 0.0], [0.0, 0.0]]")
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text), "--json")
    assert code == 0, err
    obj = parse_json(out)
    assert obj["n_rigid"] == 2
    assert [m["omega"] for m in obj["modes"]] == [0.0, 0.0]
    assert obj["residual"] is not None
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text))
    assert code == 0, err
    assert "nan" not in out.lower()


def test_indefinite_stiffness_is_bad_input(tmp_path, capsys):
    text = mutate("gantry", (GANTRY_STIFFNESS, "stiffness = [[1.0, 2.0], [2.0, 1.0]]"))
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, "model.stiffness")


# -- command-line arguments ----------------------------------------------------
def test_unknown_case_option(tmp_path, capsys):
    path = write_config(tmp_path, FRAME)
    code, out, err = run_cli(capsys, "structural", path, "--case", "nope")
    assert_bad_input(code, out, err, NAME, "--case", "nope")


@pytest.mark.parametrize(("argv", "needle"), [
    pytest.param(["frobnicate", "{cfg}"], "frobnicate", id="unknown-subcommand"),
    pytest.param(["modes", "{cfg}", "--frobnicate"], "--frobnicate", id="unknown-option"),
    pytest.param(["structural", "{cfg}", "--count", "3"], "--count", id="option-of-another-command"),
    pytest.param(["modes"], "config", id="missing-config-argument"),
    pytest.param(["modes", "{cfg}", "--count", "abc"], "--count", id="count-not-integer"),
    pytest.param(["structural", "{cfg}", "--case"], "--case", id="case-without-value"),
    pytest.param(["modes", "{cfg}", "{cfg}"], "", id="extra-argument"),
])
def test_bad_command_line(tmp_path, capsys, argv, needle):
    path = write_config(tmp_path, GANTRY)
    code, out, err = run_cli(capsys, *[a.format(cfg=path) for a in argv])
    assert_bad_input(code, out, err, needle)


@pytest.mark.parametrize("count", ["0", "-1"])
def test_modes_count_not_positive(tmp_path, capsys, count):
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, GANTRY), "--count", count)
    assert_bad_input(code, out, err, "--count")


def test_modes_count_not_positive_names_file(tmp_path, capsys):
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, GANTRY), "--count", "0")
    assert_bad_input(code, out, err, NAME, "--count")


def test_modes_count_above_dof_count_names_option(tmp_path, capsys):
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, GANTRY), "--count", "5")
    assert_bad_input(code, out, err, NAME, "--count")


def test_modes_count_above_dof_count_is_bad_input(tmp_path, capsys):
    code, out, err = run_cli(capsys, "modes", write_config(tmp_path, GANTRY), "--count", "5")
    assert_bad_input(code, out, err, NAME)


# -- good input ---------------------------------------------------------------------------
SHIPPED = pytest.mark.parametrize("config", ["frame.toml", "gantry.toml", "beam.toml"])


@SHIPPED
@pytest.mark.parametrize("command", ["modes", "structural"])
def test_shipped_config_text_output(capsys, config, command):
    code, out, err = run_cli(capsys, command, CONFIGS / config)
    assert code == 0, err
    assert out.strip()
    assert "Traceback" not in err


@SHIPPED
def test_shipped_config_modes_json(capsys, config):
    code, out, err = run_cli(capsys, "modes", CONFIGS / config, "--json")
    assert code == 0, err
    obj = parse_json(out)
    assert {"n_dof", "modes", "strain_energy"} <= obj.keys()
    assert obj["modes"], "at least one mode"
    for i, m in enumerate(obj["modes"], start=1):
        assert {"index", "omega", "frequency_hz"} <= m.keys()
        assert m["index"] == i
        assert m["omega"] >= 0
        assert m["frequency_hz"] == pytest.approx(m["omega"] / (2 * 3.141592653589793))
    omegas = [m["omega"] for m in obj["modes"]]
    assert omegas == sorted(omegas)
    assert isinstance(obj["strain_energy"], dict)


def test_modes_count_option(capsys):
    code, out, err = run_cli(capsys, "modes", CONFIGS / "frame.toml", "--json", "--count", "6")
    assert code == 0, err
    assert len(parse_json(out)["modes"]) == 6


STRUCTURAL_KEYS = {"name", "actuators", "n_modes", "n_actuators", "lambda", "kappa", "B_hat", "A_bar",
                   "B_a_bar", "diagnostic"}
SHIPPED_CASES = {"frame.toml": ["case1", "case2", "case3", "case4", "case7", "verify2"],
                 "gantry.toml": ["caseA"], "beam.toml": ["beam"]}


@SHIPPED
def test_shipped_config_structural_json(capsys, config):
    code, out, err = run_cli(capsys, "structural", CONFIGS / config, "--json")
    assert code == 0, err
    obj = parse_json(out)
    assert "cases" in obj
    names = [c["name"] for c in obj["cases"]]
    assert set(SHIPPED_CASES[config]) <= set(names)
    for c in obj["cases"]:
        assert STRUCTURAL_KEYS <= c.keys()
        assert c["n_actuators"] == len(c["actuators"])
        assert len(c["B_hat"]) == c["n_modes"]
        assert all(len(row) == c["n_actuators"] for row in c["B_hat"])
        assert c["lambda"] is None or c["lambda"] > 0
        assert c["kappa"] is None or c["kappa"] > 0
        if c["lambda"] is None or c["kappa"] is None:
            assert c["diagnostic"], f"{c['name']}: a missing quantity needs a diagnostic"


def test_structural_one_case(capsys):
    code, out, err = run_cli(capsys, "structural", CONFIGS / "frame.toml", "--json", "--case", "case7")
    assert code == 0, err
    cases = parse_json(out)["cases"]
    assert [c["name"] for c in cases] == ["case7"]
    assert cases[0]["actuators"] == ["F2", "F3"]


def test_weights_per_mode_too_short(tmp_path, capsys):
    text = mutate("gantry", (GANTRY_CASE_A, GANTRY_CASE_A.replace("modes = 2", "modes = 3")))
    code, out, err = run_cli(capsys, "structural", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, "cases[0].Qd")


def test_weights_energy_and_explicit_together(tmp_path, capsys):
    text = mutate("gantry", ('R = [1.0, 1.0]', 'R = [1.0, 1.0]\nweights = { potential = 1.0 }'))
    code, out, err = run_cli(capsys, "structural", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, "cases[0].Qd")


def test_initial_modal_wrong_length(tmp_path, capsys):
    text = mutate("frame", ("initial_modal = [0.05, 0.005]", "initial_modal = [0.05]"))
    code, out, err = run_cli(capsys, "structural", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, "initial_modal")


# -- degenerate physics is not bad input --------------------------------------------------
DEGENERATE = [
    # modes = 3 on the 2-DOF gantry: more modes than free DOFs
    pytest.param(mutate("gantry", append='[[cases]]\nname = "big"\nactuators = ["Fa"]\nmodes = 3\n'
                                         'Qd = [0.0, 0.0, 0.0]\nQv = [0.0, 0.0, 0.0]\nR = [1.0, 1.0, 1.0]\n'),
                 "big", True, True, id="gantry-more-modes-than-dofs"),
    # a force on Ltheta only cannot see the rigid trolley mode (B-hat row 1 vanishes)
    pytest.param(mutate("gantry", ('Fa = { vector = { "x" = 1.0 } }',
                                   'Fa = { vector = { "x" = 1.0 } }\nFl = { vector = { "Ltheta" = 1.0 } }'),
                        append='[[cases]]\nname = "blind"\nactuators = ["Fl"]\nmodes = 2\n'),
                 "blind", True, True, id="gantry-mode-not-seen"),
    # the beam's midpoint is a node of mode 2: lambda undefined, kappa (mode 1 alone) is fine
    pytest.param(mutate("beam", ("position = 0.3333", "position = 0.5")), "beam", True, False,
                 id="beam-actuator-at-node-of-mode-2"),
    # the same actuator twice (two names): linearly dependent columns of B-hat
    pytest.param(mutate("frame", (FRAME_F1, FRAME_F1 + "\nF1b = { between = [18, 27] }"),
                        append='[[cases]]\nname = "twin"\nactuators = ["F1", "F1b"]\nmodes = 3\n'),
                 "twin", True, True, id="frame-dependent-actuators"),
    # more actuators than modes
    pytest.param(mutate("frame", append='[[cases]]\nname = "over"\nactuators = ["F1", "F2", "F3"]\nmodes = 2\n'),
                 "over", True, True, id="frame-more-actuators-than-modes"),
    # n_m = n_a: lambda does not apply, kappa does
    pytest.param(mutate("frame", append='[[cases]]\nname = "full"\nactuators = ["F1", "F2"]\nmodes = 2\n'),
                 "full", True, False, id="frame-fully-actuated"),
    # no actuators at all
    pytest.param(mutate("gantry", append='[[cases]]\nname = "none"\nactuators = []\nmodes = 2\n'),
                 "none", True, True, id="gantry-no-actuators"),
]


@pytest.mark.parametrize(("text", "case", "lambda_null", "kappa_null"), DEGENERATE)
def test_degenerate_case_is_not_an_error(tmp_path, capsys, text, case, lambda_null, kappa_null):
    path = write_config(tmp_path, text)
    code, out, err = run_cli(capsys, "structural", path, "--json", "--case", case)
    assert code == 0, err
    (c,) = parse_json(out)["cases"]
    assert c["name"] == case
    assert (c["lambda"] is None) == lambda_null
    assert (c["kappa"] is None) == kappa_null
    assert isinstance(c["diagnostic"], str) and c["diagnostic"].strip()
    # the table form works too and shows the diagnostic
    code, out, err = run_cli(capsys, "structural", path, "--case", case)
    assert code == 0, err
    assert c["diagnostic"] in out


# -- the installed console script ---------------------------------------------------------
def _console_script() -> str | None:
    found = shutil.which("cmsoc-place")
    if found:
        return found
    beside = Path(sys.executable).with_name("cmsoc-place")
    return str(beside) if beside.exists() else None


@pytest.mark.parametrize(("text", "needle"), [
    pytest.param(mutate("frame", (FRAME_LINE2, FRAME_LINE2.replace("5", "2.5"))), "lines[2].divisions",
                 id="bad-divisions"),
    pytest.param("[model\n", "TOML", id="malformed-toml"),
])
@pytest.mark.slow
def test_console_script_bad_input(tmp_path, text, needle):
    script = _console_script()
    if script is None:
        pytest.skip("cmsoc-place is not installed")
    path = write_config(tmp_path, text)
    proc = subprocess.run([script, "structural", str(path), "--json"], capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 2, proc.stderr
    assert "Traceback" not in proc.stderr
    lines = proc.stderr.strip("\n").splitlines()
    assert len(lines) == 1 and lines[0].startswith("error:"), proc.stderr
    assert NAME in lines[0] and needle in lines[0]
    assert proc.stdout == ""


@pytest.mark.slow
def test_console_script_good_input():
    script = _console_script()
    if script is None:
        pytest.skip("cmsoc-place is not installed")
    proc = subprocess.run([script, "modes", str(CONFIGS / "gantry.toml"), "--json"], capture_output=True,
                          text=True, timeout=120)
    assert proc.returncode == 0, proc.stderr
    assert parse_json(proc.stdout)["n_dof"] == 2


# -- found by the docs review -----------------------------------------------------
@pytest.mark.parametrize("edit, field", [
    ("initial_modal = 1.0", "initial_modal"),
    ('initial_displacement = { "k1.ux" = 0.01 }', "initial_displacement.k1.ux"),
], ids=["scalar-initial-modal", "initial-displacement-on-support"])
def test_initial_state_errors(tmp_path, capsys, edit, field):
    text = mutate("frame", append=f'[[cases]]\nname = "extra"\nactuators = ["F1"]\nmodes = 2\n{edit}\n')
    code, out, err = run_cli(capsys, "structural", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, field)


def test_beam_initial_displacement_rejected(tmp_path, capsys):
    text = mutate("beam", ("initial_modal = [1.0, 1.0]", 'initial_displacement = { "w" = 1.0 }'))
    code, out, err = run_cli(capsys, "structural", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, "initial_displacement")


def test_unknown_route(tmp_path, capsys):
    code, out, err = run_cli(capsys, "control", write_config(tmp_path, FRAME), "--route", "bogus")
    assert_bad_input(code, out, err, NAME, "--route")


@pytest.mark.parametrize("block, field", [
    ("dt = -1e-4", "verification.dt"),
    ('dt = "x"', "verification.dt"),
    ("hht_alpha = -0.5", "verification.hht_alpha"),
    ("load_step = 0.0", "verification.load_step"),
    ("initial_loads = 3", "verification.initial_loads"),
    ('method = "euler"', "verification.method"),
    ("modes = 0", "verification.modes"),
    ('outputs = ["999.ux"]', "verification.outputs[0]"),
], ids=lambda v: v if isinstance(v, str) and "." in v and " " not in v else None)
def test_bad_verification_settings(tmp_path, capsys, block, field):
    text = mutate("frame", append=f'[verification]\ncase = "verify2"\n{block}\n')
    code, out, err = run_cli(capsys, "verify", write_config(tmp_path, text))
    assert_bad_input(code, out, err, NAME, field)


def test_verify_modes_zero_option(tmp_path, capsys):
    code, out, err = run_cli(capsys, "verify", write_config(tmp_path, FRAME), "--case", "verify2", "--modes", "0")
    assert_bad_input(code, out, err, NAME, "--modes")


def test_verify_dt_longer_than_duration(tmp_path, capsys):
    code, out, err = run_cli(capsys, "verify", write_config(tmp_path, FRAME), "--case", "verify2", "--dt", "1")
    assert_bad_input(code, out, err, NAME, "--dt")
