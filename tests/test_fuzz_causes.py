"""The last causes the fuzz of issue #34 listed (tests/test_real_fuzz.py, KNOWN), each at its root, and two
model fixes found beside them:

1. a tiny effort weight makes the maneuver's Hamiltonian roots span more than float64 resolves: the exact
   solve met NaN (``configs/frame.toml`` with effort = 1e-60) and the propagator a step count beyond any
   float (the frame3d at 1e-150); now every method answers with one diagnostic naming the effort weight
   and the ratio (:func:`cmsoc.maneuver.exact.check_spread`), and the propagator takes any span;
2. the DMIG punch reader passed pyyeti's exceptions through in Python's words; now each problem is named
   by its file, line and card;
3. one npz size check for both routes to an npz (``readers.check_npz_size``);
4. the frame's mechanism check compares each DOF kind with its own largest stiffness, so a fine mesh of
   a short line is not called a mechanism for its units.
"""

from __future__ import annotations

import io
import re
import zipfile

import numpy as np
import pytest

from cmsoc.control import ModalProblem
from cmsoc.control.problem import energy_weights
from cmsoc.errors import InputError, SolverError
from cmsoc.maneuver import Request, exact_maneuver, plan
from cmsoc.control.problem import check_spread
from cmsoc.maneuver.exact import _Propagator
from cmsoc.tolerances import SPREAD_LIMIT
from cmsoc.model import readers
from cmsoc.model.matrices import read_matrix
from cmsoc.tolerances import MAX_DOFS, MODES_MEMORY_LIMIT
from helpers import CONFIGS, NAME, assert_bad_input, parse_json, run_cli, write_config

# Python's own words in a message (an exception's name, the codec's phrase, unpacking and operand errors)
PYTHON_WORDS = re.compile(r"codec can't|not enough values to unpack|unsupported operand|not supported between|"
                          r"list index out of range|\b[A-Z][A-Za-z]*(?:Error|Exception)\b")

# -- 1. tiny effort weights in maneuvers ------------------------------------------------------------
TWO_DOF = '''[model]
type = "lumped"
dofs = ["a", "b"]
mass = [[1.0, 0.0], [0.0, 1.0]]
stiffness = [[200.0, -100.0], [-100.0, 200.0]]
[actuators]
A = { vector = { "a" = 1.0 } }
[control]
weights = { potential = 1.0, kinetic = 1.0, effort = EFFORT }
[[cases]]
name = "c"
actuators = ["A"]
modes = 2
initial_modal = [0.01, 0.0]
[maneuver]
case = "c"
horizon = 2.0
'''
OMEGA = np.sqrt([100.0, 300.0])                          # the 2-DOF chain's modes: ω² = 100, 300
B_HAT = np.array([[1.0], [1.0]]) / np.sqrt(2.0)          # Φᵀ b of the actuator on "a"
X0 = np.array([0.01, 0.0, 0.0, 0.0])


def two_dof(effort: float) -> ModalProblem:
    """The 2-DOF chain's modal problem with the energy-form weights a = b = 1 and c = ``effort``."""
    Qd, Qv, R = energy_weights(OMEGA, 1.0, 1.0, effort)
    return ModalProblem(OMEGA, B_HAT, Qd, Qv, R, np.zeros((2, 2)))


@pytest.mark.parametrize("method", ["exact", "collocation", "qp"])
@pytest.mark.parametrize("effort", ["1e-150", "1e-60", "1e-20"])
def test_tiny_effort_weight_is_one_diagnostic_for_every_method(tmp_path, capsys, effort, method):
    """The brief's 2-DOF config: effort = 1e-150 ended in "internal error (ValueError: array must not contain
    infs or NaNs)", 1e-60 in a "singular" note, and collocation and the QP failed in IPOPT's and the
    solver's words.  Now: exit 0, no result, one diagnostic naming the effort weight and the ratio."""
    path = write_config(tmp_path, TWO_DOF.replace("EFFORT", effort))
    code, out, err = run_cli(capsys, "maneuver", path, "--method", method, "--json")
    assert code == 0, err
    doc = parse_json(out)
    assert doc["peak_forces"] is None and doc["cost"] is None
    assert doc["diagnostic"].startswith(f"no {method} maneuver: the effort weight is too small against the state "
                                        "weights"), doc["diagnostic"]
    ratio = float(re.search(r"is ([0-9.e+]+) times the structure's fastest rate", doc["diagnostic"]).group(1))
    assert ratio > SPREAD_LIMIT
    assert "raise the effort weight (weights.effort, or R)" in doc["diagnostic"]


@pytest.mark.parametrize("effort", ["1e-150", "1e-20"])
def test_the_control_stage_names_a_tiny_effort_weight(tmp_path, capsys, effort):
    """The same root in the control stage: at effort 1e-20 (and below) it said "root(s) of (3.17) on the
    imaginary axis: an undamped mode is uncontrollable or unweighted" — not what is wrong.  Now the control
    stage asks the same spread check (cmsoc.control.problem.check_spread) and names the effort weight."""
    path = write_config(tmp_path, TWO_DOF.replace("EFFORT", effort))
    code, out, err = run_cli(capsys, "control", path, "--json")
    assert code == 0, err
    case = parse_json(out)["cases"][0]
    assert case["poles"] == [] and case["cost"] is None                       # no solution, and said why
    assert case["diagnostic"].startswith("the effort weight is too small against the state weights"), case


def test_shipped_frame_with_a_tiny_effort_weight_has_a_diagnostic(tmp_path, capsys):
    """The fuzz's reproduction: configs/frame.toml, effort = 1e-60, --case maneuver1 (an internal error)."""
    text = (CONFIGS / "frame.toml").read_text(encoding="utf-8")
    old = "weights = { potential = 1.0, kinetic = 1.0, effort = 1.0 }"
    assert text.count(old) == 1
    path = write_config(tmp_path, text.replace(old, old.replace("effort = 1.0", "effort = 1e-60")))
    code, out, err = run_cli(capsys, "maneuver", path, "--case", "maneuver1")
    assert code == 0 and "internal error" not in err, err
    assert "no exact maneuver: the effort weight is too small" in out


def test_the_spread_limit_lies_where_the_answers_are_still_right():
    """Below the limit the exact maneuver is the cheap-control limit it converges to; just beyond it, where
    the split took the slow roots for centre roots (a 'solution' meeting rest with a cost of -7.6e-14), it
    is refused.  The ratio falls as 1/√c: c = 1e-12 is 7.1e5 (inside), 1e-15 is 2.2e7 (outside)."""
    near = exact_maneuver(two_dof(1e-12), X0, 2.0, n_points=201)
    safe = exact_maneuver(two_dof(1e-8), X0, 2.0, n_points=201)
    assert near.info["route"] == "stable/anti-stable manifolds"
    assert near.info["terminal_error"] < 1e-8
    # J converges as c → 0 (to ½x0ᵀP₀x0 of the singular limit): within √c-sized terms of each other
    assert near.cost == pytest.approx(safe.cost, rel=1e-4)
    with pytest.raises(SolverError, match=r"effort weight is too small .* is 2\.2e\+07 times"):
        check_spread(two_dof(1e-15))
    with pytest.raises(SolverError, match="effort weight is too small"):
        exact_maneuver(two_dof(1e-15), X0, 2.0)


def test_weights_that_scale_out_are_not_refused():
    """Minimum effort with Q = 0 (the gantry's case A): R = 1e-150 is the same problem as R = 1 (the split
    normalises the weights), the same forces, the cost × 1e-150 — nothing spreads."""
    omega = OMEGA
    p1 = ModalProblem(omega, B_HAT, np.zeros(2), np.zeros(2), np.ones(2), np.zeros((2, 2)))
    tiny = ModalProblem(omega, B_HAT, np.zeros(2), np.zeros(2), np.full(2, 1e-150), np.zeros((2, 2)))
    a = plan(p1, X0, Request(horizon=2.0))
    b = plan(tiny, X0, Request(horizon=2.0))
    assert b.solution is not None and not any("effort" in d for d in b.diagnostics)
    np.testing.assert_allclose(b.peak_forces, a.peak_forces, rtol=1e-9)
    assert b.cost == pytest.approx(a.cost * 1e-150, rel=1e-9)


def test_propagator_takes_a_span_beyond_any_step_count():
    """span·‖M‖/θ beyond 2⁶⁴ (the frame3d at effort 1e-150: a Python int reached np.sqrt, TypeError):
    the propagator falls back to one expm a sample, and its values are e^{Ms}c."""
    rate = 1e12
    prop = _Propagator(np.array([[-rate]]), np.array([2.0]), span=1e10)
    assert not prop.dense
    s = np.array([0.0, 1e-12, 5e-12, 1.0])
    np.testing.assert_allclose(prop(s)[:, 0], 2.0 * np.exp(-rate * s), rtol=1e-12, atol=0)
    inf_span = _Propagator(np.array([[-1e300]]), np.array([1.0]), span=1e300)    # span·‖M‖ overflows to inf
    assert not inf_span.dense


# -- 2. the DMIG punch reader's messages -----------------------------------------------------------------
HEADER = "DMIG    KAAX           0       6       2       0                       2\n"
COLUMN1 = ("DMIG*   KAAX                           1               1\n"
           "*                      1               1 2.000000000D+03\n"
           "*                      2               1-1.000000000D+03\n")
COLUMN2 = ("DMIG*   KAAX                           2               1\n"
           "*                      2               1 1.000000000D+03\n")
GOOD = HEADER + COLUMN1 + COLUMN2
K_GOOD = np.array([[2000.0, -1000.0], [-1000.0, 1000.0]])


def read_punch(tmp_path, data: bytes, role: str = "stiffness"):
    path = tmp_path / "model.pch"
    path.write_bytes(data)
    return readers.read_matrix_file(path, "nastran_dmig", f"model.{role}", role)


def test_good_punch_files_still_read(tmp_path):
    """Large field (as pyyeti and Nastran punch), and free field without NCOL (as the glider deck of the
    public Nastran data writes its DMIG STIFF)."""
    pytest.importorskip("pyyeti")
    k = read_punch(tmp_path, GOOD.encode())
    np.testing.assert_array_equal(k.matrix.toarray(), K_GOOD)
    assert k.dofs == (("1", "ux"), ("2", "ux"))
    s = read_punch(tmp_path, b"$ a comment: caf\xc3\xa9\nDMIG, STIFF, 0, 6, 1, 0\nDMIG, STIFF, 1000, 0,, 1000, 0, 1.\n")
    assert s.matrix.toarray().tolist() == [[1.0]] and s.dofs == (("1000", "s"),)


@pytest.mark.parametrize("data, message", [
    # the brief's reproduction: one header line with a latin-1 byte at its end
    (b"DMIG    MAAX           0       6       2       0                       4\xe9",
     r"model\.pch, line 1: not a UTF-8 text file \(byte 0xe9 at column 73\)"),
    ((GOOD[:150] + "\x00" + GOOD[150:]).encode(), r"model\.pch, line 3: a NUL byte at column 21: .*is text"),
    (GOOD.replace("D+03\n*", "D+03\n\x1b", 1).encode(), r"line 4: the control character 0x1b at column 1"),
    (b"DMIG    KAAX\n", r"line 1: the first DMIG KAAX card has too few fields: its header card"),
    (b"DMIG    KAAX           0\n" + COLUMN1.encode(), r"line 1: the DMIG KAAX header card has too few fields"),
    (COLUMN1.encode(), r"line 1: the first DMIG KAAX card is a column card \(GJ = 1\)"),
    (b"DMIG    1234           0       6       2       0\n", r"line 1: a DMIG card without a matrix name"),
    (HEADER.replace("6       2", "6       3").encode() + COLUMN1.encode(),
     r"line 1: DMIG KAAX is complex \(TIN = 3\): M, K and C must be real"),
    (HEADER.replace("0       6", "0       5").encode() + COLUMN1.encode(), r"line 1: .*the form IFO = 5"),
    (HEADER.encode(), r"line 1: DMIG KAAX has a header card but no column cards"),
    ((HEADER + COLUMN1 + HEADER).encode(), r"line 5: a second DMIG KAAX header card \(the first at line 1\)"),
    ((GOOD + "$\n" + HEADER + COLUMN2).encode(), r"line 8: a second DMIG KAAX header card \(the first at line 1\)"),
    ((GOOD + (HEADER + COLUMN2).replace("KAAX", "MAAX") + HEADER + COLUMN2).encode(),
     r"line 10: DMIG KAAX again \(its header card is at line 1\): a matrix's column cards must follow"),
    (GOOD[:GOOD.index(" 1.000000000D+03")].encode(), r"line 6: row entry 1 of DMIG KAAX column 2-1 has no value"),
    (GOOD.replace("*                      2               1-1", "*                      2                -1")
     .encode(), r"line 4: row entry 2 of DMIG KAAX column 1-1 has no component C"),
    (GOOD.replace("1-1.000000000D+03", "1      one       ").encode(),
     r"line 4: the value of row entry 2 of DMIG KAAX column 1-1 is 'one': a finite number expected"),
    (GOOD.replace("1-1.000000000D+03", "1            nan").encode(), r"line 4: the value .* is nan"),
    (GOOD.replace("2               1 1.0", "2               9 1.0").encode(),
     r"line 6: DOF 9 is not a structural DOF"),
    (GOOD.replace("DMIG*   KAAX                           2", "DMIG*   KAAX                         two").encode(),
     r"line 5: the grid GJ of a DMIG KAAX column card is 'two'"),
    (b"INCLUDE 'k.pch'\n" + GOOD.encode(), r"line 1: an INCLUDE in a DMIG punch file is not followed"),
])
def test_dmig_problems_are_named_by_line_and_card(tmp_path, data, message):
    """Each problem pyyeti met as UnicodeDecodeError, ValueError (unpacking), TypeError (a blank or a word
    added to an int) or IndexError, named in the user's terms with its line."""
    pytest.importorskip("pyyeti")
    with pytest.raises(InputError) as info:
        read_punch(tmp_path, data)
    text = str(info.value)
    assert re.search(message, text), text
    assert text.startswith("model.stiffness: model.pch, line ") and not PYTHON_WORDS.search(text), text


def test_a_punch_of_the_stiffness_alone_is_not_taken_for_the_mass(tmp_path):
    """One matrix a file is taken whatever the role, unless its name says it is another (a truncated punch
    of KAAX and MAAX keeping KAAX only had K read as the mass as well)."""
    pytest.importorskip("pyyeti")
    with pytest.raises(InputError, match=r"holds only DMIG KAAX, by its name the stiffness matrix, not the mass"):
        read_punch(tmp_path, GOOD.encode(), role="mass")
    assert read_punch(tmp_path, GOOD.replace("KAAX", "STIF").encode(), role="mass").matrix.shape == (2, 2)


def test_every_damaged_line_of_a_pyyeti_punch_is_named(tmp_path):
    """The fuzz's file mutations on a punch written by pyyeti (KAAX and MAAX with a scalar point): 0xe9 or
    NUL in the middle of each line, and the file cut at each tenth.  Each reads or is refused with its
    line, never in Python's words."""
    pd = pytest.importorskip("pandas")
    bulk = pytest.importorskip("pyyeti.nastran.bulk")
    idx = pd.MultiIndex.from_tuples([(1, 1), (2, 1), (104, 0)])
    K = 100.0 * (2 * np.eye(3) - np.eye(3, k=1) - np.eye(3, k=-1))
    fh = io.StringIO()
    bulk.wtdmig(fh, {"KAAX": pd.DataFrame(K, idx, idx), "MAAX": pd.DataFrame(np.eye(3), idx, idx)})
    good = fh.getvalue().encode()
    lines = good.split(b"\n")
    damaged = [(b"\n".join(lines[:k] + [lines[k][:len(lines[k]) // 2] + b + lines[k][len(lines[k]) // 2:]]
                           + lines[k + 1:]), k + 1) for k in range(len(lines) - 1) for b in (b"\xe9", b"\x00")]
    for data, line in damaged:
        with pytest.raises(InputError) as info:
            read_punch(tmp_path, data)
        assert f"model.pch, line {line}: " in str(info.value) and not PYTHON_WORDS.search(str(info.value))
    for tenth in range(1, 10):
        try:
            read_punch(tmp_path, good[:len(good) * tenth // 10])
        except InputError as err:
            assert not PYTHON_WORDS.search(str(err)), str(err)
    np.testing.assert_array_equal(read_punch(tmp_path, good).matrix.toarray(), K)


def test_dmig_error_line_through_the_command_line(tmp_path, capsys):
    """The brief's reproduction end to end: one error line naming the config, the field, the file and line."""
    pytest.importorskip("pyyeti")
    (tmp_path / "model.pch").write_bytes(b"DMIG    MAAX           0       6       2       0                       4\xe9")
    path = write_config(tmp_path, '[model]\ntype = "matrices"\nformat = "nastran_dmig"\nmass = "model.pch"\n'
                                  'stiffness = "model.pch"\n')
    line = assert_bad_input(*run_cli(capsys, "modes", path), f"{NAME}: model.mass: model.pch, line 1: not a UTF-8 "
                                                             "text file (byte 0xe9 at column 73)")
    assert not PYTHON_WORDS.search(line), line


# -- 3. one npz size check for both routes -------------------------------------------------------------------
def npz_declaring(path, shape) -> None:
    """An npz of one .npy whose header declares ``shape`` (float64) and holds no data: kilobytes on disk."""
    with zipfile.ZipFile(path, "w") as z, z.open("arr_0.npy", "w") as fh:
        np.lib.format.write_array_header_1_0(fh, {"descr": "<f8", "fortran_order": False, "shape": shape})


@pytest.mark.parametrize("shape, message", [
    ((MAX_DOFS + 1, MAX_DOFS + 1), "is above the limit of 1,000,000 DOFs"),
    ((100_000, 100_000), "a dense 100,000 × 100,000 matrix needs 74.5 GiB"),
])
def test_both_npz_routes_refuse_the_same_declared_size(tmp_path, shape, message):
    """By extension (matrices.read_matrix) and by content (readers.read_matrix_file): the same check, the
    same words, before anything is allocated (the extension route did not check dense memory)."""
    assert 8.0 * shape[0] * shape[1] > MODES_MEMORY_LIMIT
    path = tmp_path / "K.npz"
    npz_declaring(path, shape)
    with pytest.raises(InputError) as by_extension:
        read_matrix(path, "model.stiffness")
    with pytest.raises(InputError) as by_content:
        readers.read_matrix_file(path, "npz", "model.stiffness")
    assert message in str(by_extension.value)
    assert str(by_extension.value) == str(by_content.value)


# -- 4. the frame's mechanism check, each DOF kind against its own largest ------------------------------------
SHORT_LINE = '''[model]
type = "frame2d"
[materials.steel]
E = 2.1e11
density = 7850.0
[sections.wire]
material = "steel"
area = 1e-8
Iz = 1e-17
[keypoints]
a = [0.0, 0.0]
b = [LENGTH, 0.0]
[[lines]]
from = "a"
to = "b"
section = "wire"
divisions = 3000
[[supports]]
nodes = ["a"]
dofs = "all"
[[supports]]
nodes = ["b"]
dofs = ["uy"]
'''


@pytest.mark.parametrize("length", ["0.0005", "0.5"])
def test_a_fine_short_line_is_not_a_mechanism(length):
    """A 0.5 mm frame2d line in 3,000 elements has K_rz/K_uy ≈ L_e²/3 ≈ 1e-14: against one maximum for both
    kinds its rotations were "mechanism: DOF 2.rz has no stiffness"; the 0.5 m line was accepted."""
    import tomllib

    import cmsoc

    model = cmsoc.study_from_dict(tomllib.loads(SHORT_LINE.replace("LENGTH", length))).model
    assert model.n_dof == 3 * 3001 - 4                   # every DOF kept: node a fixed, b's uy supported
    d = model.stiffness.diagonal()
    rz = np.array([lbl.endswith(".rz") for lbl in model.dof_labels])
    # an inner node's 8EI/L_e against the larger of 24EI/L_e³ (bending) and 2EA/L_e (axial): 1e-14 at 0.5 mm
    ratio = d[rz].max() / d[~rz].max()
    assert ratio == pytest.approx(min((float(length) / 3000) ** 2 / 3, 4 * 1e-17 / 1e-8), rel=1e-6)


@pytest.mark.parametrize("stiffness, loose", [
    ([1e9, 1e9, 1e-5, 1e9, 1e9, 2e-5], None),              # every rotation small against the translations
    ([1e9, 1e9, 1e-5, 1e9, 1e9, 1e-18], "2.rz"),           # one rotation empty against the other
    ([1e9, 1e-4, 1e-5, 1e9, 1e9, 2e-5], "1.uy"),           # a translation empty against the others
])
def test_mechanism_check_compares_each_kind_with_its_own(stiffness, loose):
    import scipy.sparse as sp

    from cmsoc.model.frame import _check_connected

    labels = ["1.ux", "1.uy", "1.rz", "2.ux", "2.uy", "2.rz"]
    K = sp.diags(np.array(stiffness)).tocsr()
    kinds = np.array([True, True, False, True, True, False])
    if loose is None:
        _check_connected(K, labels, kinds)
    else:
        with pytest.raises(InputError, match=rf"mechanism: DOF {re.escape(loose)} has no stiffness"):
            _check_connected(K, labels, kinds)


# -- a Matrix Market comment that is not UTF-8 (fuzz run 88 of the plan with issue 32's mutations) -------
@pytest.mark.parametrize("comment, ok", [("% written by café".encode("latin-1"), False),
                                         ("% written by café".encode("utf-8"), True)])
def test_matrix_market_comment_must_be_utf8(tmp_path, comment, ok):
    """scipy's reader decodes the comment lines: a latin-1 byte there is refused naming its line and
    column, in the user's words (before: the codec's message); a UTF-8 comment still reads."""
    from cmsoc.errors import InputError
    from cmsoc.model.matrices import read_matrix

    path = tmp_path / "K.mtx"
    path.write_bytes(b"%%MatrixMarket matrix coordinate real symmetric\n" + comment + b"\n2 2 2\n1 1 2.0\n2 2 3.0\n")
    if ok:
        assert read_matrix(path, "model.stiffness").toarray().tolist() == [[2.0, 0.0], [0.0, 3.0]]
        return
    with pytest.raises(InputError, match=r"K\.mtx: byte 0xe9 at line 2, column 17: a comment that is not UTF-8") as e:
        read_matrix(path, "model.stiffness")
    assert e.value.field == "model.stiffness" and "codec" not in str(e.value)
