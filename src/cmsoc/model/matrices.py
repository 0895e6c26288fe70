"""M and K of the free DOFs imported from another FE program.

Formats: Matrix Market (``.mtx``, scipy.io.mmread; real or integer values,
not ``pattern`` or ``complex``) or ``.npz`` written by
``scipy.sparse.save_npz`` (or ``numpy.savez`` with a single dense array).
Optional DOF labels: a UTF-8 text file, one label per line.  Other formats (Abaqus,
Nastran DMIG, Harwell–Boeing), DOF maps of ``node,dof`` lines, nodes and
elements: :mod:`cmsoc.model.readers`; with nodes the model gets a mesh
(:func:`build_matrices`).

Every problem with a file raises :class:`~cmsoc.errors.InputError` naming the
field (``model.mass``) and the file.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import MAX_DOFS
from . import readers
from .base import TRANSLATIONS, FEModel, check_matrices
from .readers import _article
from .lumped import build_lumped
from .mesh import mesh_elements
from .rounding import entry_rtol


def _name(path: Path) -> str:
    name = path.name
    return name if len(name) <= 60 else name[:57] + "..."


def _check_file(path: Path, field: str) -> None:
    try:
        ok = path.is_file()
    except OSError as err:                  # a name too long for the file system, say
        raise InputError(field, f"cannot open {_name(path)}: {err.strerror or err}") from None
    if not ok:
        raise InputError(field, f"file not found: {_name(path) if len(str(path)) > 120 else path}")


def read_matrix(path: Path, field: str) -> sp.csr_matrix:
    _check_file(path, field)
    name = _name(path)
    try:
        if path.suffix == ".mtx":
            _check_ascii(path, field, name)
            rows, cols, _, _, kind, _ = scipy.io.mminfo(str(path))
            if kind in ("complex", "pattern"):
                raise InputError(field, f"{name}: a {kind} Matrix Market file; M, K and C must be real")
            if max(rows, cols) > MAX_DOFS:
                raise InputError(field, f"{name}: {rows:,} × {cols:,} is above the limit of {MAX_DOFS:,} DOFs")
            return _real(scipy.io.mmread(str(path)), field, name)
        if path.suffix == ".npz":
            readers.check_npz_size(path, field)
            try:
                return _real(sp.load_npz(str(path)), field, name)
            except (ValueError, KeyError):
                with np.load(str(path), allow_pickle=False) as data:
                    if len(data.files) != 1:
                        raise InputError(field, f"{name}: expected one array, found {data.files}") from None
                    return _real(data[data.files[0]], field, name)
    except InputError:
        raise
    except Exception as err:  # noqa: BLE001  a malformed file: say which and why
        text = str(err).splitlines()[0] if str(err) else type(err).__name__
        raise InputError(field, f"cannot read {name}: {text[:120]}") from None
    raise InputError(field, f"unknown matrix format {path.suffix[:20]!r} (use .mtx or .npz)")


def _check_ascii(path: Path, field: str, name: str) -> None:
    """A Matrix Market file is ASCII text: a byte outside printable ASCII, tab and line ends on any line but
    a ``%`` comment is refused, naming its line (scipy's reader crashes on a NUL and silently cuts a
    number at another byte: ``4\xe900.0`` read as 4), and so is a comment that is not UTF-8 (scipy's
    reader decodes it)."""
    data = np.fromfile(str(path), dtype=np.uint8)
    bad = np.flatnonzero((data > 126) | ((data < 32) & (data != 9) & (data != 10) & (data != 13)))
    if not len(bad):
        return
    raw = data.tobytes()
    for pos in bad:
        start = raw.rfind(b"\n", 0, int(pos)) + 1
        if raw[start:start + 1] == b"%":                 # a comment may hold any UTF-8 text, but only that
            end = raw.find(b"\n", int(pos))
            try:
                raw[start:end if end >= 0 else len(raw)].decode("utf-8")
                continue
            except UnicodeDecodeError as err:
                line = raw.count(b"\n", 0, start) + 1
                raise InputError(field, f"{name}: byte 0x{raw[start + err.start]:02x} at line {line}, column "
                                        f"{err.start + 1}: a comment that is not UTF-8 text (a file in another "
                                        "encoding, or damaged)") from None
        line = raw.count(b"\n", 0, int(pos)) + 1
        what = "a NUL byte" if data[pos] == 0 else f"byte 0x{int(data[pos]):02x}"
        raise InputError(field, f"{name}: {what} at line {line}, column {int(pos) - start + 1}: a Matrix Market "
                                "file is ASCII text (a binary file, or text damaged or in another encoding)")


def _real(a, field: str, name: str) -> sp.csr_matrix:
    """A real sparse matrix: complex data is refused (not silently truncated), 2-D only."""
    if np.iscomplexobj(a.data if sp.issparse(a) else np.asarray(a)):
        raise InputError(field, f"{name}: complex entries; M, K and C must be real")
    if not sp.issparse(a) and np.ndim(a) != 2:
        raise InputError(field, f"{name}: expected a 2-D matrix, got an array of shape {np.shape(a)}")
    return sp.csr_matrix(a, dtype=float)


@dataclass(frozen=True, kw_only=True)
class MatrixFiles:
    """The files of an imported model (see :func:`build_matrices`) and their ``format``."""

    mass: Path
    stiffness: Path
    damping: Path | None = None
    dofs: Path | None = None
    nodes: Path | None = None
    elements: Path | None = None
    format: str = "auto"


def build_matrices(files: MatrixFiles, title: str = "") -> FEModel:
    """An imported model: M, K (and C) of the free DOFs, optionally with geometry.

    Parameters
    ----------
    files : MatrixFiles
        The paths below and ``format`` (``"auto"``: detected by content).
    title : str
        The model's title.

    Other Parameters
    ----------------
    mass, stiffness, damping : Path
        Matrix files in ``format`` (see :mod:`cmsoc.model.readers`).
    dofs : Path, optional
        The DOF map: ``node,dof`` a line, an ANSYS mapping file, or one label a
        line.  Abaqus and DMIG files carry their own map; a ``dofs`` file given
        with them selects and orders the DOFs kept.
    nodes, elements : Path, optional
        ``id,x,y[,z]`` and ``name,node_i,node_j`` lines.  With nodes (and a
        node DOF map) the model has a mesh: DOF references ``"27.ux"``,
        ``between`` actuators, node-pair and member candidates work as on
        frames.  Node DOFs absent from the DOF map are fixed.

    Returns
    -------
    FEModel
    """
    mass, stiffness, damping, dofs = files.mass, files.stiffness, files.damping, files.dofs
    nodes, elements, format = files.nodes, files.elements, files.format
    files = {"mass": mass, "stiffness": stiffness}
    if damping is not None:
        files["damping"] = damping
    read = {role: _load(path, format, f"model.{role}", role) for role, path in files.items()}
    mats = {role: f.matrix for role, f in read.items()}
    matrix_rtol = max(entry_rtol(files[role], read[role].format) for role in ("mass", "stiffness"))
    carried = {role: f.dofs for role, f in read.items() if f.dofs is not None}
    for key, path in (("dofs", dofs), ("nodes", nodes), ("elements", elements)):
        if path is not None:
            _check_file(path, f"model.{key}")
    labels = readers.read_dof_map(dofs, "model.dofs") if dofs is not None else None
    if carried:
        mats, labels = _align(mats, carried, labels, files, dofs)
    n = mats["mass"].shape[0]
    if labels is not None and len(labels) != n:
        raise InputError("model.dofs", f"{dofs.name}: {len(labels)} DOFs for {n}x{n} matrices "
                                       f"({mass.name}); the DOF map must have one line per matrix row")
    node_map = labels is not None and bool(labels) and isinstance(labels[0], tuple)
    if elements is not None and nodes is None:
        raise InputError("model.elements", "elements need nodes = \"nodes.csv\" (id,x,y[,z] a line)")
    if nodes is not None and not node_map:
        raise InputError("model.nodes", "nodes need a DOF map of 'node,dof' lines (dofs = \"dofs.csv\")")
    if nodes is None:
        if node_map:
            labels = [f"{node}.{dof}" for node, dof in labels]
        return build_lumped(mats["mass"], mats["stiffness"], mats.get("damping"), labels, title=title,
                            kind="matrices", matrix_rtol=matrix_rtol)
    return _node_model(mats, labels, nodes, elements, title, matrix_rtol)


def _load(path: Path, fmt: str, field: str, role: str) -> readers.MatrixFile:
    """One matrix file: Matrix Market / npz with their usual extension through :func:`read_matrix`,
    everything else through :mod:`cmsoc.model.readers` (detection by content)."""
    if fmt not in readers.FORMATS:
        raise InputError("model.format", f"unknown format {fmt!r} (one of: {', '.join(readers.FORMATS)})")
    _check_file(path, field)
    found = readers.detect_format_quiet(path)
    if fmt != "auto" and found is not None and found != fmt:
        raise InputError(field, f"{path.name}: is {_article(found)} {found} file, not {fmt} (format = {fmt!r})")
    kind = found if fmt == "auto" else fmt
    standard = {".mtx": "matrix_market", ".npz": "npz"}.get(path.suffix)
    if standard is not None and kind in (None, standard):
        return readers.MatrixFile(read_matrix(path, field), standard)
    return readers.read_matrix_file(path, fmt, field, role)


def _align(mats, carried, labels, files, dofs_path):
    """Matrices that carry (node, dof) rows -> one DOF order for all (the union, or the ``dofs`` file's)."""
    union = readers.sort_dofs(set().union(*(set(d) for d in carried.values())))
    if labels is not None:
        if not labels or not isinstance(labels[0], tuple):
            raise InputError("model.dofs", f"{dofs_path.name}: the matrix files carry (node, dof) labels; "
                                           "give the DOFs to keep as 'node,dof' lines")
        known = set(union)
        missing = [p for p in labels if p not in known]
        if missing:
            raise InputError("model.dofs", f"{dofs_path.name}: DOF {missing[0][0]}.{missing[0][1]} is in no "
                                           "matrix file")
        order = list(labels)
    else:
        order = union
    index = {p: i for i, p in enumerate(order)}
    out = {}
    for role, A in mats.items():
        own = carried.get(role)
        if own is None:
            if A.shape[0] != len(order):
                raise InputError(f"model.{role}", f"{files[role].name}: {A.shape[0]} rows, but the other matrix "
                                                  f"files carry {len(order)} DOFs")
            out[role] = A
            continue
        pos = np.array([index.get(p, -1) for p in own])
        keep = np.flatnonzero(pos >= 0)
        P = sp.csr_matrix((np.ones(keep.size), (pos[keep], keep)), shape=(len(order), len(own)))
        out[role] = (P @ A @ P.T).tocsr()
    return out, order


def _node_model(mats, pairs, nodes_path: Path, elements_path: Path | None, title: str,
                matrix_rtol: float = 0.0) -> FEModel:
    """M, K over listed node DOFs + nodes (+ elements) -> a model with a mesh; unlisted node DOFs are fixed."""
    coords = readers.read_nodes(nodes_path, "model.nodes")
    elems = readers.read_elements(elements_path, "model.elements") if elements_path is not None else []
    try:
        mesh = mesh_elements(coords, [(name, i, j, "") for name, i, j in elems],
                             field="model.elements", nodes_field="model.nodes")
    except InputError as err:
        src = elements_path if err.field.startswith("model.elements") else nodes_path
        raise InputError(err.field, f"{src.name}: {err.message}") from None
    present = {d for _, d in pairs}
    node_dofs = tuple(d for d in readers.DOF_NAMES if d in present or d in TRANSLATIONS[:mesh.dim])
    known = set(mesh.node_labels)
    unknown = [p for p in pairs if p[1] != readers.SCALAR and p[0] not in known]
    if unknown:
        raise InputError("model.dofs", f"node {unknown[0][0]!r} of the DOF map is not in {nodes_path.name}")
    return node_dof_model(mats["mass"], mats["stiffness"], pairs, mesh, node_dofs, kind="matrices",
                          damping=mats.get("damping"), title=title,
                          matrix_rtol=matrix_rtol, supported=None)


def node_dof_model(M, K, pairs, mesh, node_dofs, *, kind: str, damping=None, title: str = "",
                   matrix_rtol: float = 0.0, field: str = "model", supported: bool | None = None,
                   rigid_body_limit: int | None = None, sections=None) -> FEModel:
    """M, K (and C) over the DOFs ``pairs`` ((node id, dof) each, dof one of ``node_dofs`` or ``"s"`` for a
    scalar point) on the nodes of ``mesh`` (every pair's node in it): the full vector has ``node_dofs`` per
    node, then the scalar points; node DOFs absent from ``pairs`` map to nothing (fixed, or reduced out).
    ``supported`` None: supported when some node DOF is absent."""
    scalars = [node for node, dof in pairs if dof == readers.SCALAR]
    nd = len(node_dofs)
    index = {lab: k for k, lab in enumerate(mesh.node_labels)}
    n, n_full = len(pairs), mesh.n_nodes * nd + len(scalars)
    extra = {node: mesh.n_nodes * nd + k for k, node in enumerate(scalars)}
    owner = np.array([extra[node] if dof == readers.SCALAR else index[node] * nd + node_dofs.index(dof)
                      for node, dof in pairs], dtype=np.int64)
    T = sp.csr_matrix((np.ones(n), (owner, np.arange(n))), shape=(n_full, n))
    full_labels = (tuple(f"{lab}.{d}" for lab in mesh.node_labels for d in node_dofs)
                   + tuple(f"{node}.{readers.SCALAR}" for node in scalars))
    M, K = sp.csr_matrix(M, dtype=float), sp.csr_matrix(K, dtype=float)
    check_matrices(M, K, [full_labels[i] for i in owner], field=field, matrix_rtol=matrix_rtol)
    if damping is not None and damping.shape != M.shape:
        raise InputError(f"{field}.damping", f"matrix is {damping.shape[0]}x{damping.shape[1]}, expected {n}x{n}")
    return FEModel(kind=kind, mass=M, stiffness=K, damping=damping, full_dof_labels=full_labels, transform=T,
                   dof_owner=owner, mesh=mesh, node_dofs=tuple(node_dofs),
                   translational=np.concatenate([np.tile(np.array([d in TRANSLATIONS for d in node_dofs]),
                                                         mesh.n_nodes), np.zeros(len(scalars), bool)]),
                   supported=n < n_full if supported is None else supported, rigid_body_limit=rigid_body_limit,
                   title=title, sections=sections, matrix_rtol=matrix_rtol)
