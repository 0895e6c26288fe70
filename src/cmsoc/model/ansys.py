"""M and K from an ANSYS Mechanical APDL ``.full`` file (the binary FULL file of a modal analysis).

Read through ansys-mapdl-reader (``pip install 'cmsoc[ansys]'``), imported
only when a ``.full`` file is read: the package pulls in pyvista and VTK,
about a second of import time that nothing else in cmsoc pays.

What the package gives and what :func:`read_ansys_full` makes of it:

* ``FullFile.load_km(sort=True)`` returns the **upper triangle** of K and M
  (``neqn × neqn``, csc), rows in node order and, per node, in the order of
  the file's DOF reference list.  The full symmetric matrices are rebuilt
  here (a file whose matrices came with both triangles would be taken as
  given).
* Constrained DOFs (``D`` commands, ``const < 0`` in the file) stay in
  ``dof_ref`` with **empty rows and columns**; they are dropped here, so the
  matrices are over the free DOFs the file keeps, and listed in
  :attr:`AnsysMatrices.constrained`.
* ``dof_ref[:, 1]`` is an index into the file's list of DOF reference
  numbers (ANSYS: 1..6 = UX UY UZ ROTX ROTY ROTZ, 7.. AX, TEMP, ...), not
  the number itself; the list is the file's third record.  Only structural
  DOFs are accepted: ``ux uy uz rx ry rz`` (ROTX → rx).

Lumped-mass and unsymmetric FULL files are refused (the package cannot read
them).
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import MAX_DOFS
from .readers import DOF_NAMES, sort_dofs

NEEDS = "reading ANSYS .full files needs ansys-mapdl-reader: pip install 'cmsoc[ansys]'"
# ANSYS DOF reference numbers of the structural DOFs (Programmer's Reference; the package's _rst_keys.DOF_REF)
_STRUCTURAL = {1: "ux", 2: "uy", 3: "uz", 4: "rx", 5: "ry", 6: "rz"}
_OTHER = {7: "AX", 8: "AY", 9: "AZ", 10: "VX", 11: "VY", 12: "VZ", 16: "WARP", 17: "CONC", 18: "HDSP",
          19: "PRES", 20: "TEMP", 21: "VOLT", 22: "MAG", 23: "ENKE", 24: "ENDS", 25: "EMF", 26: "CURR"}


@dataclass(frozen=True, eq=False)
class AnsysMatrices:
    """M and K of an ANSYS ``.full`` file over the free DOFs it keeps.

    Attributes
    ----------
    mass, stiffness : scipy.sparse.csr_matrix
        Full symmetric n × n matrices (both triangles), rows as ``dofs``.
    dofs : tuple of (node id, dof)
        One per row, node ids as text (``"27"``), dof one of
        ``ux uy uz rx ry rz``; sorted by node, then in that order.
    source : str
        What was read: the file, its ANSYS version and job name, the counts.
    constrained : tuple of (node id, dof)
        The DOFs the file lists as constrained (dropped from the matrices).
    """

    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    dofs: tuple[tuple[str, str], ...]
    source: str
    constrained: tuple[tuple[str, str], ...] = ()


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return (text[0] if text else type(err).__name__)[:160]


def _err(field: str, path: Path, message: str) -> InputError:
    return InputError(field, f"{path.name}: {message}")


def _import_reader(field: str):
    """The package, imported now (lazily: pyvista/VTK come with it)."""
    try:
        with warnings.catch_warnings():         # pyvista/VTK deprecation notes are not the user's business
            warnings.simplefilter("ignore")
            from ansys.mapdl import reader as pymapdl_reader
            from ansys.mapdl.reader.full import FullFile
    except ImportError:
        raise InputError(field, NEEDS) from None
    return pymapdl_reader, FullFile


def _dof_list(path: Path) -> np.ndarray:
    """The file's DOF reference numbers (its third record: standard header, FULL header, DOF list)."""
    from ansys.mapdl.reader.common import read_table

    with open(path, "rb") as f:
        read_table(f, skip=True)
        read_table(f, skip=True)
        return np.asarray(read_table(f, cython=True), dtype=int)


def _symmetric(A, n: int) -> sp.csr_matrix:
    """One triangle (as the package returns) -> the full symmetric matrix; both triangles: as given."""
    A = sp.coo_matrix(A, shape=(n, n))
    if np.any(A.row < A.col) and np.any(A.row > A.col):
        return A.tocsr()
    return (A + sp.triu(A, 1).T + sp.tril(A, -1).T).tocsr()


def read_ansys_full(path: Path, field: str = "model.full") -> AnsysMatrices:
    """M and K of an ANSYS ``.full`` file, over the free DOFs it keeps.

    Parameters
    ----------
    path : Path
        A binary FULL file (``Jobname.full``, from a modal analysis: ``WRFULL``
        or the solve itself), consistent mass.
    field : str
        The configuration field for messages.

    Returns
    -------
    AnsysMatrices

    Raises
    ------
    InputError
        ansys-mapdl-reader not installed; the file missing; not a FULL file
        (the file and the first line of the reader's error); lumped or
        unsymmetric matrices; no mass or stiffness matrix; above
        :data:`~cmsoc.tolerances.MAX_DOFS` equations; a non-structural DOF;
        non-finite entries.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    pymapdl_reader, FullFile = _import_reader(field)
    try:
        from ansys.mapdl.reader.common import ANSYS_BINARY_FILE_TYPES, read_standard_header

        kind = int(read_standard_header(str(path))["file format"])
        if kind != 4:                   # not FULL: say what it is before the package parses a result's mesh
            what = ANSYS_BINARY_FILE_TYPES.get(kind, f"file format {kind}")
            raise _err(field, path, f"an ANSYS binary file of another kind ({what}), not a .full (FULL) file")
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            full = pymapdl_reader.read_binary(str(path))
    except InputError:
        raise
    except NotImplementedError as err:       # a lumped-mass or unsymmetric FULL file
        raise _err(field, path, f"cannot read this FULL file: {_first_line(err)}") from None
    except Exception as err:  # noqa: BLE001  anything the reader says about a file it cannot parse
        raise _err(field, path, f"not an ANSYS .full file ({_first_line(err)})") from None
    if not isinstance(full, FullFile):
        raise _err(field, path, f"an ANSYS binary file of another kind ({type(full).__name__}), not a .full "
                                "(FULL) file")
    neqn = int(full.neqn)
    if neqn > MAX_DOFS:
        raise _err(field, path, f"{neqn:,} equations, above the limit of {MAX_DOFS:,} DOFs")
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            dof_ref, k, m = full.load_km(as_sparse=True, sort=True)
        codes = _dof_list(path)
        constrained = {(int(a), int(b)) for a, b in np.asarray(full.const).reshape(-1, 2)}
    except Exception as err:  # noqa: BLE001  a truncated or damaged file
        raise _err(field, path, f"malformed .full file ({_first_line(err)})") from None
    for role, A in (("stiffness", k), ("mass", m)):
        if A is None:
            said = "; ".join(str(w.message) for w in caught)
            raise _err(field, path, f"holds no {role} matrix{f' ({said})' if said else ''}: write the FULL file "
                                    "of a modal analysis")
    dof_ref = np.asarray(dof_ref, dtype=np.int64).reshape(-1, 2)
    if dof_ref.shape[0] != neqn or k.shape != (neqn, neqn) or m.shape != (neqn, neqn):
        raise _err(field, path, f"inconsistent sizes: {dof_ref.shape[0]} DOF references, K {k.shape}, "
                                f"M {m.shape}, {neqn} equations")
    if dof_ref.size and (dof_ref[:, 1].min() < 0 or dof_ref[:, 1].max() >= codes.size):
        raise _err(field, path, f"DOF index out of the file's DOF list {codes.tolist()}")
    names = []
    for code in codes.tolist():
        names.append(_STRUCTURAL.get(code))
    used = sorted(set(dof_ref[:, 1].tolist()))
    foreign = [codes[i] for i in used if names[i] is None]
    if foreign:
        what = ", ".join(_OTHER.get(int(c), f"DOF reference {int(c)}") for c in foreign)
        raise _err(field, path, f"holds non-structural DOFs ({what}): cmsoc reads UX..ROTZ only")
    K, M = _symmetric(k, neqn), _symmetric(m, neqn)
    for role, A in (("stiffness", K), ("mass", M)):
        if not np.all(np.isfinite(A.data)):
            raise _err(field, path, f"non-finite entries in the {role} matrix")
    pairs = [(str(int(node)), names[int(i)]) for node, i in dof_ref]
    is_constrained = np.array([(int(node), int(i)) in constrained for node, i in dof_ref], dtype=bool)
    free = np.flatnonzero(~is_constrained)
    kept = [pairs[i] for i in free]
    order = sort_dofs(kept)                       # node, then ux..rz (already so from sort=True; made sure)
    pos = {p: j for j, p in enumerate(kept)}
    if len(pos) != len(kept):
        raise _err(field, path, "a DOF is listed twice")
    idx = free[np.array([pos[p] for p in order], dtype=np.int64)] if order else free
    K, M = K[idx][:, idx].tocsr(), M[idx][:, idx].tocsr()
    gone = tuple(sort_dofs(pairs[i] for i in np.flatnonzero(is_constrained)))
    header = getattr(full, "_standard_header", None) or {}
    about = ", ".join(x for x in (f"MAPDL {header['verstring']}" if header.get("verstring") else "",
                                  f"job {header['jobname']}" if header.get("jobname") else "") if x)
    used_names = {d for _, d in order}
    source = (f"ANSYS .full {path.name}{f' ({about})' if about else ''}: {len(order)} free DOFs of {neqn} "
              f"equations ({len(gone)} constrained, dropped), DOFs "
              f"{' '.join(n for n in DOF_NAMES if n in used_names)}")
    return AnsysMatrices(mass=M, stiffness=K, dofs=tuple(order), source=source, constrained=gone)
