"""One view per command (issue #31, item 5): each command's terminal text and JSON come from one object
of :mod:`cmsoc.report.views`, and cli.py formats no result.

The views are checked on small results made here (a few modes, two outputs, a maneuver) so that every
number they print can be read back and compared with the number it came from, and on the gantry's
stages, whose command-line output must be the view's rendering, character for character.
"""

from __future__ import annotations

import ast
import json
import math
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest

from cmsoc.jsonout import dumps
from cmsoc.modal import Modes
from cmsoc.report.views import (EXPLICIT_WEIGHTS_NOTE, NAMES_SHOWN, ControlView, ExportView, ManeuverView, ModesView,
                                SearchCommandView, StructuralView, VerifyView, verification_error)
from cmsoc.stage_results import ManeuverCase, VerificationCase, structural_dict
from helpers import CONFIGS, ROOT, parse_json, run_cli

SIG4 = 5e-4          # a number printed with 4 significant digits ('.4g') is within half a unit of its 4th digit


def model_stub(n_dof=6, **kw):
    """What the modes view reads of a model: its DOFs, mesh, element matrices and notes."""
    return SimpleNamespace(**({"n_dof": n_dof, "has_dofs": True, "mesh": None, "notes": (), "kind": "matrices",
                                   "supported": True} | kw))


def few_modes(n_rigid=0, **kw):
    omega = np.array([0.0] * n_rigid + [12.5, 40.25, 91.0])[:3]
    return Modes(omega=omega, shapes=None, n_rigid=n_rigid, residual=3e-16, residuals=np.array([1e-16, 3e-16, 2e-16]),
                 rigid_omega2=np.zeros(n_rigid) if n_rigid else None, **kw)


# -- modes --------------------------------------------------------------------------------------------
def test_modes_view_prints_the_modes_it_holds():
    """The table reads back to the modes' ω and f (4 decimals), the JSON holds them exactly, and a
    rigid-body mode's note leads the diagnostic of both."""
    m = few_modes(n_rigid=1)
    view = ModesView.build(model_stub(), m, {}, {}, [], title="three modes", label="x.toml")
    lines = view.lines()
    assert lines[0].startswith("three modes: 6 DOFs, 3 modes (dense, max residual ")
    rows = [r.split() for r in lines[2:2 + m.count]]
    assert [int(r[0]) for r in rows] == [1, 2, 3]
    np.testing.assert_allclose([float(r[1]) for r in rows], m.omega, atol=5e-5)
    np.testing.assert_allclose([float(r[2]) for r in rows], m.omega / (2 * math.pi), atol=5e-5)
    obj = view.to_dict()
    assert [d["omega"] for d in obj["modes"]] == list(m.omega)
    assert obj["n_rigid"] == 1 and obj["rigid"]["omega2"] == [0.0]
    assert obj["diagnostic"].startswith("mode(s) 1 are rigid-body") and lines[-1] == obj["diagnostic"]
    assert json.loads(dumps(obj)) == json.loads(json.dumps(obj, default=float))      # plain data


def test_modes_view_without_notes_prints_no_diagnostic():
    view = ModesView.build(model_stub(), few_modes(), {}, {}, [], label="x.toml")
    assert view.to_dict()["diagnostic"] is None
    assert view.lines()[0].startswith("x.toml: ")               # no title: the file names the model
    assert len(view.lines()) == 2 + 3


def test_modes_view_counts_a_long_list_of_names_on_the_terminal():
    """More than NAMES_SHOWN actuators without a share: the terminal counts them by kind, the JSON
    names every one; the other notes follow on both."""
    names = [f"V{i}" for i in range(1, NAMES_SHOWN + 5)]
    acts = {n: SimpleNamespace(kind="vector") for n in names[:-1]} | {names[-1]: SimpleNamespace(kind="node")}
    view = ModesView.build(model_stub(notes=("read from a deck",)), few_modes(), acts, {}, names, label="x.toml")
    diag = view.to_dict()["diagnostic"]
    assert diag.split("; ")[0].split(": ", 1)[1].split(", ") == names
    assert diag.endswith("; read from a deck")
    assert view.lines()[-1] == (f"{len(names)} actuators ({len(names) - 1} vector, 1 node): no strain-energy share "
                                f"(not members of the model: V1, V2, V3, …, {names[-1]}); read from a deck")


def test_modes_view_names_the_condensed_dofs():
    view = ModesView.build(model_stub(n_dof=9), few_modes(n_condensed=5), {}, {}, [], label="x.toml")
    assert view.to_dict()["n_massless"] == 5
    assert view.lines()[-1] == "5 of the 9 DOFs carry no mass and are condensed statically: at most 4 modes"


# -- structural and control on the gantry: the command line prints the views ---------------------------
def test_structural_view_is_what_the_command_prints(gantry, capsys):
    from cmsoc.cases import structural_case

    results = [(c.name, structural_case(gantry, c)) for c in gantry.cases]
    view = StructuralView(tuple(results))
    code, out, err = run_cli(capsys, "structural", CONFIGS / "gantry.toml")
    assert code == 0, err
    assert out == "\n".join(view.lines()) + "\n"
    code, out, err = run_cli(capsys, "structural", CONFIGS / "gantry.toml", "--json")
    assert parse_json(out) == json.loads(dumps(view.to_dict()))
    for (name, r), row in zip(results, view.lines()[1:]):
        cells = row.split()
        assert cells[0] == name and int(cells[1]) == r.n_modes and int(cells[2]) == r.n_actuators
        if r.effort_parameter is not None:
            assert float(cells[4]) == pytest.approx(r.effort_parameter, rel=SIG4)
    assert view.to_dict()["cases"][0] == structural_dict(*results[0])
    assert view.lines()[-1].endswith("n_a = 1: √kg, n_a = 2: kg")      # the gantry's cases have one and two


def test_control_view_is_what_the_command_prints(gantry, capsys):
    from cmsoc.cases import control_case

    case = gantry.case("caseB")
    r = control_case(gantry, case)
    view = ControlView.build([(case, r)])
    code, out, err = run_cli(capsys, "control", CONFIGS / "gantry.toml", "--case", "caseB")
    assert code == 0, err
    assert out == "\n".join(view.lines()) + "\n"
    code, out, err = run_cli(capsys, "control", CONFIGS / "gantry.toml", "--case", "caseB", "--json")
    assert parse_json(out) == json.loads(dumps(view.to_dict())) == json.loads(dumps({"cases": [r.to_dict()]}))
    t_ef = next(float(x.split("t_ef = ")[1].split()[0]) for x in view.lines() if x.startswith("  t_ef = "))
    assert t_ef == pytest.approx(r.t_ef, rel=SIG4)
    assert case.control.explicit_weights and view.explicit_weights      # the gantry's weights are numbers
    assert view.lines()[-1] == EXPLICIT_WEIGHTS_NOTE


def test_control_view_notes_explicit_weights_of_solved_cases_only():
    """The unit note of J is about the J printed: a case without a solution prints no J and no note."""
    unsolved = SimpleNamespace(name="c", poles=(), law=None, diagnostic="no solution: a mechanism")
    explicit = SimpleNamespace(control=SimpleNamespace(explicit_weights=True))
    view = ControlView.build([(explicit, unsolved)])
    assert not view.explicit_weights
    assert view.lines() == ["c: no solution", "  [no solution: a mechanism]"]


# -- verify ---------------------------------------------------------------------------------------------
def verification(**kw):
    t = np.linspace(0.0, 1.0, 3)
    control = np.array([[0.0, 0.5], [0.02, -2.0], [0.0, 0.1]])           # largest |output|: 2 (b.rz)
    response = control + np.array([[0.0, 0.0], [0.003, 0.001], [0.0, 0.0]])  # largest error: 0.003 (a.ux)
    args = {"name": "v", "method": "modal", "n_modes_model": 5, "outputs": ("a.ux", "b.rz"), "times": t,
            "control_response": control, "response": response, "max_abs_error": 0.003, "max_rel_error": 0.003 / 2.0}
    return VerificationCase(**(args | kw))


def test_verify_view_says_where_the_error_is_and_against_what():
    """The largest error, at its output in that output's unit, relative to the largest control-stage
    output named with its own unit (here a rotation: rad)."""
    text = verification_error(verification())
    assert text == ("max |verification − control stage| 0.003 m at a.ux, 0.15 % of the control stage's largest "
                    "|output| 2 rad (at b.rz)")
    assert verification_error(verification(max_rel_error=None)).endswith(" (the control stage's outputs stay at 0)")
    failed = VerificationCase.failed("f", "modal", 4, ("a.ux", "b.rz"), None, ["no control law"])
    assert VerifyView((failed,)).lines() == ["f: modal, 4 modes; no transient (outputs a.ux, b.rz)",
                                             "  [no control law]"]
    assert VerifyView((failed,)).to_dict() == {"cases": [failed.to_dict()]}


@pytest.mark.parametrize("stable, marginal, word", [(True, False, "stable"), (False, True, "marginally stable"),
                                                    (False, False, "UNSTABLE")])
def test_verify_view_states_the_closed_loop(stable, marginal, word):
    loop = SimpleNamespace(stable=stable, marginal=marginal, max_real_part=0.25)
    r = verification(residual_modes=((6, 81.5, 1.25e-4),), closed_loop=loop)
    lines = VerifyView((r,)).lines()
    assert lines[1] == "  residual mode 6: 81.5 Hz, amplitude 0.000125 m·√kg (modal)"
    assert lines[2].startswith(f"  closed loop (5 modes): {word}") and lines[2].endswith("max Re = 0.25 s⁻¹")


# -- maneuver -------------------------------------------------------------------------------------------
def maneuver(**kw):
    args = {"name": "m", "horizon": 2.5, "method": "qp", "solution": None, "exact": None, "outputs": ("x",),
            "output_rows": np.zeros((1, 2)), "actuators": ("Fa",)}
    return ManeuverCase(**(args | kw))


def test_maneuver_view_of_an_infeasible_qp():
    r = maneuver(feasible=False, shortest_horizon=3.14159, diagnostics=("infeasible: no maneuver",))
    view = ManeuverView(r, explicit_weights=True)
    assert view.lines() == ["m: qp maneuver to rest at t_f = 2.5 s: INFEASIBLE",
                            "  shortest feasible t_f for the limits: 3.142 s", "  [infeasible: no maneuver]"]
    assert view.to_dict() == r.to_dict() and view.to_dict()["peak_forces"] is None


def test_maneuver_view_of_a_solved_maneuver():
    """Peak forces in N, J in J·s, outputs in their units, the agreement with the reference (a cost of
    zero has no relative difference: '-'), and the note on explicit weights after them."""
    r = maneuver(method="exact", peak_forces=np.array([3.5]), max_abs_outputs=np.array([0.125]), cost=9.5,
                 agreement={"collocation": {"peak_force_rel": 7e-5, "cost_rel": None, "intervals": 47}})
    lines = ManeuverView(r, explicit_weights=True).lines()
    assert lines[1:] == ["  peak |F|: Fa = 3.5 N   J = 9.5 J·s", "  max |output|: x = 0.125 m",
                         "  vs collocation (47 intervals): peak force 7.0e-05, cost - (relative)",
                         EXPLICIT_WEIGHTS_NOTE]
    assert ManeuverView(r).lines()[-1] != EXPLICIT_WEIGHTS_NOTE


# -- export and search ----------------------------------------------------------------------------------
def test_export_view(tmp_path):
    files = [tmp_path / "M.mtx", tmp_path / "model.toml"]
    model = SimpleNamespace(n_dof=12, mesh=SimpleNamespace(n_nodes=4))
    view = ExportView.build(model, tmp_path, files, title="t", label="f.toml")
    assert view.lines() == [f"f.toml: 12 DOFs exported to {tmp_path}: M.mtx, model.toml",
                            f"use it with the [model] table of {tmp_path / 'model.toml'}"]
    assert view.to_dict() == {"title": "t", "out": str(tmp_path), "files": [str(f) for f in files], "n_dof": 12,
                              "n_nodes": 4}
    assert ExportView.build(SimpleNamespace(n_dof=2, mesh=None), tmp_path, []).to_dict()["n_nodes"] is None


def test_search_command_view_adds_the_report_folder():
    inner = SimpleNamespace(json={"groups": []}, terminal=lambda folder, label: [f"{label} in {folder}"])
    view = SearchCommandView(inner, Path("reports/x"), "x.toml")
    assert view.to_dict() == {"groups": [], "report": str(Path("reports/x"))}
    assert inner.json == {"groups": []}                          # the search view's JSON is not changed
    assert view.lines() == [f"x.toml in {Path('reports/x')}"]


# -- cli.py formats no result ---------------------------------------------------------------------------
# f-strings cli.py may hold outside error messages: option, field and file names, progress labels.  Each
# interpolates one of these expressions, none with a format spec; a result's number or attribute is not
# among them (it belongs in a view).
NAME_EXPRESSIONS = {"k", "k.replace('_', '-')", "name.replace('_', '-')", "folder.name", "prefix", "key", "c.name",
                    "settings.method", "__version__"}
MESSAGE_FUNCTIONS = {"_dangling_link", "_usage_message"}      # they return the text of an InputError


def _is_message_call(node: ast.AST) -> bool:
    """InputError(...) or sys.stderr.write(...): a message about bad input or a failure."""
    if not isinstance(node, ast.Call):
        return False
    f = node.func
    return (isinstance(f, ast.Name) and f.id == "InputError") or \
        (isinstance(f, ast.Attribute) and f.attr == "write" and ast.unparse(f.value) == "sys.stderr")


def result_formatting(src: str) -> list[str]:
    """What formats results in the module ``src``: f-strings outside error messages that interpolate
    anything but the allowed names (or with a format spec), stdout written outside _emit, _version and
    _main (help), and lists of terminal lines built."""
    tree = ast.parse(src)
    parents = {child: node for node in ast.walk(tree) for child in ast.iter_child_nodes(node)}

    def context(node):
        while node in parents:
            node = parents[node]
            if _is_message_call(node):
                return "message"
            if isinstance(node, ast.FunctionDef):
                return "message" if node.name in MESSAGE_FUNCTIONS else node.name
        return None

    found = []
    for node in ast.walk(tree):
        if not isinstance(node, ast.JoinedStr) or isinstance(parents.get(node), ast.FormattedValue):
            continue                                    # a format spec: judged with its f-string
        if context(node) == "message":
            continue
        if any(isinstance(v, ast.FormattedValue) and (v.format_spec is not None or v.conversion != -1
                                                      or ast.unparse(v.value) not in NAME_EXPRESSIONS)
               for v in node.values):
            found.append(f"line {node.lineno}: {ast.get_source_segment(src, node)}")
    for n in ast.walk(tree):
        if isinstance(n, ast.Call) and isinstance(n.func, ast.Attribute) and n.func.attr == "write" \
                and ast.unparse(n.func.value) == "sys.stdout" and context(n) not in {"_emit", "_version", "_main"}:
            found.append(f"line {n.lineno}: stdout written in {context(n)}")
        if isinstance(n, ast.Name) and n.id == "lines":
            found.append(f"line {n.lineno}: terminal lines built")
    return found


def test_cli_formats_no_result():
    """Every f-string of cli.py is an error message, or a name from the allowed expressions without a
    format spec; stdout is written in one place (the views' rendering), besides --version and help."""
    found = result_formatting((ROOT / "src" / "cmsoc" / "cli.py").read_text(encoding="utf-8"))
    assert not found, "result formatting in cli.py (it belongs in cmsoc/report/views.py):\n" + "\n".join(found)


def test_the_rule_catches_result_formatting():
    """The check fails on what it forbids: a line as cli.py built them before the views, a result's
    attribute in a label, a number written to stdout; error messages and names pass."""
    before = ('def control(r, lines):\n    lines.append(f"  t_ef = {r.t_ef:.4g} s")\n'
              '    sys.stdout.write("\\n".join(lines))\n')
    assert len(result_formatting(before)) == 4          # the f-string, stdout and the two uses of lines
    assert result_formatting('def f(m):\n    return f"{m.count} modes"\n')
    assert not result_formatting('def f(c, n):\n    raise InputError("--count", f"got {n:.3g}", file=c.name)\n'
                                 'def g(c):\n    return f"{c.name}: Newmark"\n')
