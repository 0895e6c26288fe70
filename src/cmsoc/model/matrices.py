"""M and K of the free DOFs imported from another FE program.

Formats: Matrix Market (``.mtx``, scipy.io.mmread; real or integer values,
not ``pattern`` or ``complex``) or ``.npz`` written by
``scipy.sparse.save_npz`` (or ``numpy.savez`` with a single dense array).
Optional DOF labels: a UTF-8 text file, one label per line.

Every problem with a file raises :class:`~cmsoc.errors.InputError` naming the
field (``model.mass``) and the file.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import MAX_DOFS
from .base import FEModel
from .lumped import build_lumped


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
            rows, cols, _, _, kind, _ = scipy.io.mminfo(str(path))
            if kind in ("complex", "pattern"):
                raise InputError(field, f"{name}: a {kind} Matrix Market file; M, K and C must be real")
            if max(rows, cols) > MAX_DOFS:
                raise InputError(field, f"{name}: {rows:,} × {cols:,} is above the limit of {MAX_DOFS:,} DOFs")
            return _real(scipy.io.mmread(str(path)), field, name)
        if path.suffix == ".npz":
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


def _real(a, field: str, name: str) -> sp.csr_matrix:
    """A real sparse matrix: complex data is refused (not silently truncated), 2-D only."""
    if np.iscomplexobj(a.data if sp.issparse(a) else np.asarray(a)):
        raise InputError(field, f"{name}: complex entries; M, K and C must be real")
    if not sp.issparse(a) and np.ndim(a) != 2:
        raise InputError(field, f"{name}: expected a 2-D matrix, got an array of shape {np.shape(a)}")
    return sp.csr_matrix(a, dtype=float)


def read_labels(path: Path, field: str) -> list[str]:
    _check_file(path, field)
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError:
        raise InputError(field, f"{_name(path)}: not a UTF-8 text file (one DOF label per line)") from None
    except OSError as err:
        raise InputError(field, f"cannot read {_name(path)}: {err.strerror or err}") from None
    if "\x00" in text:
        raise InputError(field, f"{_name(path)}: contains NUL bytes (UTF-16?); save it as UTF-8 text")
    return [ln.strip() for ln in text.splitlines() if ln.strip()]


def build_matrices(mass: Path, stiffness: Path, dofs: Path | None = None, damping: Path | None = None,
                   title: str = "") -> FEModel:
    M = read_matrix(mass, "model.mass")
    K = read_matrix(stiffness, "model.stiffness")
    C = read_matrix(damping, "model.damping") if damping is not None else None
    labels = read_labels(dofs, "model.dofs") if dofs is not None else None
    if labels is not None and len(labels) != M.shape[0]:
        raise InputError("model.dofs", f"{len(labels)} labels for {M.shape[0]} DOFs")
    return build_lumped(M, K, C, labels, title=title, kind="matrices")
