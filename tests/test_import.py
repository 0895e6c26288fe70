"""Explicit nodes/elements, imported models with geometry, readers, export.

The references are the thesis frame of configs/frame.toml: the same structure
entered another way must give the same numbers.  Tolerances: the same element
matrices assembled in another order (or read back from 17-digit text) differ
by rounding only, so ω, λ and κ agree to 1e-10 relative (observed ~1e-14).
"""

from pathlib import Path

import numpy as np
import pytest

from cmsoc.config import load_study
from cmsoc.errors import InputError
from cmsoc.structural import actuator_set
from cmsoc.analysis import analysis

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "import"
TABLE_CASES = ("case1", "case2", "case3", "case4", "case6", "case7")
RTOL = 1e-10


def explicit_frame_toml(frame) -> str:
    """configs/frame.toml with its keypoints and lines replaced by the meshed nodes and elements
    (ANSYS numbering kept, so 7, 13, 27 ... mean the same nodes)."""
    text = (ROOT / "configs" / "frame.toml").read_text()
    head, rest = text.split("[keypoints]", 1)
    rest = rest[rest.index("[[supports]]"):]
    mesh = frame.model.mesh
    kp = mesh.keypoint_nodes
    rest = rest.replace('nodes = ["k1", "k2"]', f'nodes = [{kp["k1"]}, {kp["k2"]}]')
    lines = ["[nodes]"] + [f"{k + 1} = [{float(x)!r}, {float(y)!r}]" for k, (x, y) in enumerate(mesh.coords)]
    for e, (i, j) in enumerate(mesh.elements):
        lines += ["[[elements]]", f"nodes = [{i}, {j}]", f'section = "{mesh.element_section[e]}"']
    return head + "\n".join(lines) + "\n\n" + rest


def structural(study, name):
    c = study.case(name)
    return actuator_set(study.model, analysis(study).modes, study.actuator_list(c.actuators), c.modes)


def assert_same_cases(a, b, cases=TABLE_CASES):
    for name in cases:
        ra, rb = structural(a, name), structural(b, name)
        for what in ("rate_parameter", "effort_parameter"):
            x, y = getattr(ra, what), getattr(rb, what)
            if x is None or y is None:       # case 6: F2, F5 dependent on the retained modes
                assert x is y and ra.diagnostic and rb.diagnostic, (name, what)
            else:
                assert x == pytest.approx(y, rel=RTOL), (name, what)


def test_explicit_nodes_elements_equal_keypoint_lines(frame, tmp_path):
    cfg = tmp_path / "frame_explicit.toml"
    cfg.write_text(explicit_frame_toml(frame))
    study = load_study(cfg)
    assert study.model.mesh.n_nodes == 40 and len(study.model.mesh.lines) == 41
    np.testing.assert_allclose(analysis(study).modes.omega, frame.modes.omega, rtol=RTOL)
    assert_same_cases(study, frame)
    assert study.model.dof_labels == frame.model.dof_labels


def test_explicit_nodes_keep_user_ids(tmp_path):
    """Non-contiguous ids and names: references use the user's ids, members are named."""
    cfg = tmp_path / "c.toml"
    cfg.write_text('''
[model]
type = "frame2d"
[materials.s]
E = 210e9
density = 7850.0
[sections.b]
material = "s"
area = 1e-4
Iz = 2e-8
[nodes]
100 = [0.0, 0.0]
7 = [1.0, 0.0]
tip = [1.0, 1.0]
[[elements]]
nodes = [100, 7]
section = "b"
[[elements]]
nodes = [7, "tip"]
section = "b"
name = "post"
[[supports]]
nodes = [100]
[actuators]
A = { between = [100, "tip"] }
P = { node = 7, direction = [0.0, 1.0] }
[search]
modes = 2
actuators = 1
candidates = "members"
''')
    s = load_study(cfg)
    m = s.model
    assert m.full_dof("7.uy", "x") == 4 and m.full_dof("tip.rz", "x") == 8
    assert m.dof_labels[0] == "7.ux"
    assert s.actuators["A"].nodes == (1, 3)
    from cmsoc.placement.candidates import build_candidates
    c = build_candidates(m, s.modes, "members", s.actuators, 2)
    assert c.names == ("100-7", "post")
    with pytest.raises(InputError, match="unknown node"):
        m.full_dof("3.ux", "f")


def test_explicit_and_keypoints_is_an_error(frame, tmp_path):
    cfg = tmp_path / "both.toml"
    text = explicit_frame_toml(frame).replace("[nodes]", '[keypoints]\nk1 = [0.0, 0.0]\n\n[nodes]')
    cfg.write_text(text)
    with pytest.raises(InputError, match="not both") as err:
        load_study(cfg)
    assert "both.toml" in str(err.value)


# -- item 2 and 4: export, re-import as matrices with nodes, DOF map and elements ----------
def imported_frame(frame, out):
    """``cmsoc-place export configs/frame.toml --out OUT``, then OUT/model.toml + frame.toml's cases etc."""
    from cmsoc.cli import main
    assert main(["export", str(ROOT / "configs" / "frame.toml"), "--out", str(out)]) == 0
    text = (ROOT / "configs" / "frame.toml").read_text()
    cfg = out / "imported.toml"
    cfg.write_text('title = "imported"\n' + (out / "model.toml").read_text() + "\n" + text[text.index("[modes]"):])
    return load_study(cfg)


@pytest.fixture(scope="module")
def imported(frame, tmp_path_factory):
    return imported_frame(frame, tmp_path_factory.mktemp("export") / "frame")


def test_export_files(imported):
    out = imported.path.parent
    assert sorted(p.name for p in out.iterdir()) == sorted(
        ["K.mtx", "M.mtx", "dofs.csv", "elements.csv", "imported.toml", "model.toml", "nodes.csv"])
    assert (out / "dofs.csv").read_text().splitlines()[:3] == ["node,dof", "2,ux", "2,uy"]
    assert (out / "elements.csv").read_text().splitlines()[1] == "k1-k3,1,2"


def test_roundtrip_frequencies_and_table_5_1(frame, imported):
    np.testing.assert_allclose(imported.modes.omega, frame.modes.omega, rtol=RTOL)
    assert imported.model.mesh.n_nodes == 40 and imported.model.n_dof == frame.model.n_dof
    assert imported.model.node_dofs == ("ux", "uy", "rz")
    assert_same_cases(imported, frame)
    # supports: node 1's DOFs are not in the map, so they are fixed
    assert not imported.model.dof_vector("1.ux", "x").any()


def test_roundtrip_node_pair_search_ranking(frame, imported):
    from cmsoc.placement.search import run_search
    a = run_search(frame, with_control=False)
    b = run_search(imported, with_control=False)
    for ga, gb in zip(a.groups, b.groups):
        ra = [(tuple(r.actuators), r.score) for r in ga.top]
        rb = [(tuple(r.actuators), r.score) for r in gb.top]
        assert [x for x, _ in ra] == [x for x, _ in rb]
        np.testing.assert_allclose([s for _, s in ra], [s for _, s in rb], rtol=RTOL)


def test_roundtrip_members_and_max_length(frame, imported):
    from cmsoc.placement.candidates import CandidateOptions, build_candidates
    opt = CandidateOptions(max_length=1.0)
    for kind in ("members", "node_pairs"):
        ca = build_candidates(frame.model, frame.modes, kind, frame.actuators, 3, opt)
        cb = build_candidates(imported.model, imported.modes, kind, imported.actuators, 3, opt)
        assert ca.names == cb.names
        np.testing.assert_allclose(cb.participation, ca.participation, rtol=1e-9, atol=1e-12 * abs(
            ca.participation).max())


# -- item 3: readers on hand-checked files --------------------------------------------
# tests/data/import/chain*: two springs k = 1000 N/m in series along x (ground node 0 - node 1
# - node 2), 2 kg at nodes 1 and 2.  K = k [[2, -1], [-1, 1]], M = 2 I over (1.ux, 2.ux), so
# ω² = (k/m)(3 ∓ √5)/2 exactly; the files hold 10-16 digits, hence rtol 1e-12.
K_CHAIN = 1000.0 * np.array([[2.0, -1.0], [-1.0, 1.0]])
OMEGA_CHAIN = np.sqrt(500.0 * np.array([(3 - 5**0.5) / 2, (3 + 5**0.5) / 2]))


def chain_config(tmp_path, mass, stiffness, extra=""):
    cfg = tmp_path / "chain.toml"
    cfg.write_text(f'[model]\ntype = "matrices"\nmass = "{DATA / mass}"\nstiffness = "{DATA / stiffness}"\n'
                   f'nodes = "{DATA / "chain_nodes.csv"}"\nelements = "{DATA / "chain_elements.csv"}"\n{extra}'
                   '[actuators]\nA = { between = [1, 2] }\n'
                   '[[cases]]\nname = "c"\nactuators = ["A"]\nmodes = 2\n'
                   '[search]\nmodes = 2\nactuators = 1\ncandidates = "members"\n')
    return load_study(cfg)


def check_chain(study):
    np.testing.assert_allclose(analysis(study).modes.omega, OMEGA_CHAIN, rtol=1e-12)
    m = study.model
    assert m.dof_labels == ("1.ux", "2.ux") and m.node_dofs == ("ux", "uy")
    np.testing.assert_allclose(m.stiffness.toarray(), K_CHAIN, rtol=1e-12)
    # the actuator between 1 and 2 pushes node 2 along +x, node 1 along -x
    np.testing.assert_allclose(m.input_matrix([study.actuators["A"]]).ravel(), [-1.0, 1.0])
    from cmsoc.placement.candidates import build_candidates
    assert build_candidates(m, analysis(study).modes, "members", study.actuators, 2).names == ("S1", "A")


@pytest.mark.parametrize("fmt", ["auto", "abaqus"])
def test_abaqus_matrix_generate(tmp_path, fmt):
    """One triangle (K) and the diagonal only (M), each carrying its own (node, dof) map."""
    check_chain(chain_config(tmp_path, "chain_MASS1.mtx", "chain_STIF1.mtx", f'format = "{fmt}"\n'))


def test_nastran_dmig_punch(tmp_path):
    """One punch file with KAAX and MAAX: the mass is the matrix whose name starts with M."""
    pytest.importorskip("pyyeti")
    check_chain(chain_config(tmp_path, "chain.pch", "chain.pch"))


def test_dmig_written_by_pyyeti(tmp_path):
    """A punch file written by pyyeti's own writer reads back the same matrices."""
    pytest.importorskip("pyyeti")
    import pandas as pd
    from pyyeti.nastran import bulk
    idx = pd.MultiIndex.from_tuples([(1, 1), (2, 1)], names=["id", "dof"])
    bulk.wtdmig(str(tmp_path / "k.pch"), {"KAAX": pd.DataFrame(K_CHAIN, index=idx, columns=idx)})
    bulk.wtdmig(str(tmp_path / "m.pch"), {"MAAX": pd.DataFrame(2 * np.eye(2), index=idx, columns=idx)})
    from cmsoc.model.readers import read_matrix_file
    k = read_matrix_file(tmp_path / "k.pch", "auto", "model.stiffness", "stiffness")
    assert k.format == "nastran_dmig" and k.dofs == (("1", "ux"), ("2", "ux"))
    np.testing.assert_allclose(k.matrix.toarray(), K_CHAIN, rtol=1e-12)


def test_harwell_boeing_with_ansys_mapping(tmp_path):
    """RSA (hand-written, lower triangle) for K, RUA written by scipy.io.hb_write for M; the DOF map is
    an ANSYS HBMAT mapping file."""
    import scipy.io
    import scipy.sparse as sp
    scipy.io.hb_write(str(tmp_path / "M.hb"), sp.csc_matrix(2.0 * np.eye(2)))
    check_chain(chain_config(tmp_path, tmp_path / "M.hb", "chain_K.hb",
                             f'format = "harwell_boeing"\ndofs = "{DATA / "chain.mapping"}"\n'))


def test_matrix_market_from_scipy_with_node_dof_map(tmp_path):
    import scipy.io
    scipy.io.mmwrite(str(tmp_path / "K.mtx"), K_CHAIN)          # detected by content, not extension
    scipy.io.mmwrite(str(tmp_path / "M.mtx"), 2.0 * np.eye(2))
    (tmp_path / "K.mtx").rename(tmp_path / "K.txt")
    (tmp_path / "M.mtx").rename(tmp_path / "M.txt")
    (tmp_path / "dofs.csv").write_text("1,1\n2,ux\n")            # dof as a number or a name
    check_chain(chain_config(tmp_path, tmp_path / "M.txt", tmp_path / "K.txt", f'dofs = "{tmp_path / "dofs.csv"}"\n'))


def test_reader_errors(tmp_path):
    import abaqus_mtx_parser
    sub = Path(abaqus_mtx_parser.__file__).parent / "mtx" / "symmetric" / "total.mtx"
    cases = [
        ("chain_MASS1.mtx", "chain_bad.mtx", "", r"chain_bad\.mtx, line 3"),
        ("chain_STIF1.mtx", "chain_STIF1.mtx", 'format = "matrix_market"\n', r"chain_STIF1\.mtx: is an abaqus file"),
        ("chain_MASS1.mtx", "chain_K.hb", 'format = "abaqus"\n', r"model\.stiffness: chain_K\.hb: is a harwell_boeing file"),
        ("chain_MASS1.mtx", str(sub), "", r"total\.mtx"),   # .mtx, not Matrix Market: the Matrix Market reader says so
        ("chain_MASS1.mtx", str(sub), 'format = "abaqus"\n', r"total\.mtx, line \d+"),
    ]
    for mass, stiff, extra, pattern in cases:
        with pytest.raises(InputError, match=pattern) as err:
            chain_config(tmp_path, mass, stiff, extra)
        assert "chain.toml" in str(err.value)
    import scipy.io
    scipy.io.mmwrite(str(tmp_path / "K.mtx"), K_CHAIN)
    scipy.io.mmwrite(str(tmp_path / "M.mtx"), 2.0 * np.eye(2))
    (tmp_path / "dofs.csv").write_text("1,ux\n2,ux\n2,uy\n")
    with pytest.raises(InputError, match=r"model\.dofs: dofs\.csv: 3 DOFs for 2x2 matrices"):
        chain_config(tmp_path, tmp_path / "M.mtx", tmp_path / "K.mtx", f'dofs = "{tmp_path / "dofs.csv"}"\n')
    (tmp_path / "dofs.csv").write_text("1,ux\n1,ux\n")
    with pytest.raises(InputError, match=r"dofs\.csv, line 2: DOF 1\.ux listed twice"):
        chain_config(tmp_path, tmp_path / "M.mtx", tmp_path / "K.mtx", f'dofs = "{tmp_path / "dofs.csv"}"\n')
    (tmp_path / "dofs.csv").write_text("1,ux\n9,ux\n")
    with pytest.raises(InputError, match=r"node '9' of the DOF map is not in chain_nodes\.csv"):
        chain_config(tmp_path, tmp_path / "M.mtx", tmp_path / "K.mtx", f'dofs = "{tmp_path / "dofs.csv"}"\n')


def test_export_cli_errors(tmp_path, capsys):
    from cmsoc.cli import main
    assert main(["export", str(ROOT / "configs" / "beam.toml"), "--out", str(tmp_path / "b")]) == 2
    assert "beam.toml: model.type" in capsys.readouterr().err
    (tmp_path / "f").write_text("")
    assert main(["export", str(ROOT / "configs" / "frame.toml"), "--out", str(tmp_path / "f")]) == 2
    assert not (tmp_path / "b").exists()


def test_export_into_existing_folder_leaves_no_temporary_files(frame, tmp_path):
    from cmsoc.model.export import export_model
    export_model(frame.model, tmp_path)
    export_model(frame.model, tmp_path)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(
        ["K.mtx", "M.mtx", "dofs.csv", "elements.csv", "model.toml", "nodes.csv"])
