"""ANSYS ``.full`` files through ansys-mapdl-reader (cmsoc.model.ansys.read_ansys_full), on the FULL file
the package ships (``ansys/mapdl/reader/examples/file.full``: 321 nodes, UX UY UZ, 963 equations, 63
constrained).  The package's README solves that file's eigenproblem and prints the first four natural
frequencies, 1283.200, 1283.200, 5781.975 and 6919.399 Hz: our matrices must give them.  Skipped with
the reason when the package is not installed (except the checks that need no package)."""

import importlib.util
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import scipy.linalg as sl
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from cmsoc.errors import InputError
from cmsoc.model.ansys import NEEDS, AnsysMatrices, read_ansys_full
from helpers import subprocess_env

README_HZ = (1283.200, 1283.200, 5781.975, 6919.399)     # the package's README, 3 decimals


def _examples() -> Path:
    spec = importlib.util.find_spec("ansys.mapdl.reader")
    if spec is None:
        pytest.skip("ansys-mapdl-reader is not installed (pip install 'cmsoc[ansys]')")
    return Path(spec.origin).parent / "examples"


@pytest.fixture(scope="module")
def full_path() -> Path:
    path = _examples() / "file.full"
    if not path.is_file():
        pytest.skip(f"ansys-mapdl-reader ships no {path}")
    return path


@pytest.fixture(scope="module")
def read(full_path) -> AnsysMatrices:
    return read_ansys_full(full_path)


@pytest.mark.slow
def test_import_is_lazy():
    """Importing cmsoc (and cmsoc.model.ansys) does not import ansys-mapdl-reader (pyvista, VTK)."""
    code = ("import sys, cmsoc, cmsoc.model.ansys, cmsoc.model.build, cmsoc.config; "
            "print(sorted(m for m in sys.modules if m.startswith(('ansys', 'pyvista', 'vtk'))))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=subprocess_env(),
                         check=True).stdout
    assert out.strip() == "[]"


def test_without_the_package(monkeypatch, tmp_path):
    path = tmp_path / "model.full"
    path.write_bytes(b"\0" * 64)
    for name in ("ansys.mapdl.reader", "ansys.mapdl.reader.full", "ansys.mapdl"):
        monkeypatch.setitem(sys.modules, name, None)         # import raises ImportError
    with pytest.raises(InputError) as info:
        read_ansys_full(path, field="model.full")
    assert info.value.field == "model.full"
    assert info.value.message == NEEDS
    assert "pip install 'cmsoc[ansys]'" in str(info.value)


def test_missing_file(tmp_path):
    with pytest.raises(InputError, match=r"model\.full: file not found: .*absent\.full"):
        read_ansys_full(tmp_path / "absent.full")


def test_not_a_full_file(tmp_path):
    _examples()
    text = tmp_path / "model.full"
    text.write_text("/PREP7\nET,1,SOLID185\n", encoding="utf-8")
    with pytest.raises(InputError, match=r"^model\.full: model\.full: not an ANSYS \.full file \(.+\)$") as info:
        read_ansys_full(text)
    assert "\n" not in str(info.value)                        # the reader's first line only
    rst = _examples() / "file.rst"
    if rst.is_file():
        with pytest.raises(InputError, match=r"file\.rst: an ANSYS binary file of another kind \(Result File\), "
                                             r"not a \.full"):
            read_ansys_full(rst, field="model.stiffness")


def test_structure(read):
    assert isinstance(read.mass, sp.csr_matrix) and isinstance(read.stiffness, sp.csr_matrix)
    n = len(read.dofs)
    assert n == 900 and read.mass.shape == read.stiffness.shape == (n, n)
    assert len(read.constrained) == 63
    assert not set(read.dofs) & set(read.constrained)
    assert {d for _, d in read.dofs} == {"ux", "uy", "uz"}
    assert all(isinstance(node, str) and node.isdigit() for node, _ in read.dofs)
    keys = [(int(node), ("ux", "uy", "uz").index(d)) for node, d in read.dofs]
    assert keys == sorted(keys) and len(set(keys)) == n       # node order, then ux uy uz
    for A in (read.mass, read.stiffness):
        assert abs(A - A.T).max() == 0                       # both triangles, mirrored exactly
        assert A.diagonal().min() > 0                        # no empty (constrained) rows left
    assert "file.full" in read.source and "900 free DOFs of 963" in read.source


def test_against_the_package_and_its_readme(read, full_path):
    """Our matrices equal the package's own (load_km(sort=False): the file's equation order, one
    triangle, constrained rows empty) mirrored and stripped by hand; their frequencies are the
    README's."""
    from ansys.mapdl import reader as pymapdl_reader

    full = pymapdl_reader.read_binary(str(full_path))
    dof_ref, k, m = full.load_km(sort=False)
    const = {tuple(x) for x in np.asarray(full.const).tolist()}
    names = ("ux", "uy", "uz")
    index = {(str(node), names[d]): i for i, (node, d) in enumerate(np.asarray(dof_ref).tolist())
             if (node, d) not in const}
    rows = np.array([index[p] for p in read.dofs])
    for ours, theirs in ((read.stiffness, k), (read.mass, m)):
        theirs = (theirs + sp.triu(theirs, 1).T).tocsr()
        np.testing.assert_array_equal(ours.toarray(), theirs[rows][:, rows].toarray())
    w2 = sl.eigh(read.stiffness.toarray(), read.mass.toarray(), eigvals_only=True)
    hz = np.sqrt(w2[:4]) / (2 * np.pi)
    np.testing.assert_allclose(hz, README_HZ, atol=5e-4)


def test_dense_and_sparse_shift_invert_agree(read):
    w2 = sl.eigh(read.stiffness.toarray(), read.mass.toarray(), eigvals_only=True)[:10]
    sigma = 0.5 * w2[0]
    mu = sla.eigsh(read.stiffness.tocsc(), k=10, M=read.mass.tocsc(), sigma=sigma, which="LM",
                   return_eigenvectors=False)
    np.testing.assert_allclose(np.sort(mu), w2, rtol=1e-9)


def test_a_full_file_with_the_runs_nodes_has_a_mesh(read, full_path, tmp_path):
    """type = "ansys" with a nodes file for the file's node numbers (id,x,y,z; here placed on a line, as
    the geometry does not enter M and K): DOF references and point forces by node work, the constrained
    DOFs are fixed, and the modes are those of the bare matrices."""
    import cmsoc

    ids = sorted({int(n) for n, _ in read.dofs} | {int(n) for n, _ in read.constrained})
    nodes = tmp_path / "nodes.csv"
    nodes.write_text("".join(f"{n},{0.01 * n},0.0,0.0\n" for n in ids), encoding="utf-8")
    bare = cmsoc.study_from_dict({"model": {"type": "ansys", "full": str(full_path)}})
    meshed = cmsoc.study_from_dict({"model": {"type": "ansys", "full": str(full_path), "nodes": str(nodes)},
                                    "actuators": {"tip": {"node": ids[4], "direction": [0.0, 1.0, 0.0]}}})
    assert meshed.model.mesh is not None and meshed.model.mesh.n_nodes == len(ids) and meshed.model.supported
    np.testing.assert_allclose(cmsoc.modal_analysis(meshed.model, 4).omega,
                               cmsoc.modal_analysis(bare.model, 4).omega, rtol=1e-12)
    assert meshed.model.full_dof(f"{ids[4]}.uy", "x") >= 0
    with pytest.raises(InputError) as e:
        cmsoc.study_from_dict({"model": {"type": "ansys", "full": str(full_path), "elements": str(nodes)}})
    assert e.value.field == "model.elements"
