"""M and K of the free DOFs imported from another FE program.

Formats: Matrix Market (``.mtx``, scipy.io.mmread) or ``.npz`` written by
``scipy.sparse.save_npz`` (or ``numpy.savez`` with a single dense array).
Optional DOF labels: a text file, one label per line.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.io
import scipy.sparse as sp

from ..errors import InputError
from .base import FEModel
from .lumped import build_lumped


def read_matrix(path: Path, field: str) -> sp.csr_matrix:
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    try:
        if path.suffix == ".mtx":
            return sp.csr_matrix(scipy.io.mmread(str(path)), dtype=float)
        if path.suffix == ".npz":
            try:
                return sp.load_npz(str(path)).tocsr().astype(float)
            except (ValueError, KeyError):
                with np.load(str(path)) as data:
                    if len(data.files) != 1:
                        raise InputError(field, f"{path.name}: expected one array, found {data.files}") from None
                    return sp.csr_matrix(data[data.files[0]], dtype=float)
    except InputError:
        raise
    except Exception as err:  # a malformed file: say which and why
        raise InputError(field, f"cannot read {path.name}: {err}") from None
    raise InputError(field, f"unknown matrix format {path.suffix!r} (use .mtx or .npz)")


def read_labels(path: Path, field: str) -> list[str]:
    if not path.is_file():
        raise InputError(field, f"file not found: {path}")
    return [ln.strip() for ln in path.read_text().splitlines() if ln.strip()]


def build_matrices(mass: Path, stiffness: Path, dofs: Path | None = None, damping: Path | None = None,
                   title: str = "") -> FEModel:
    M = read_matrix(mass, "model.mass")
    K = read_matrix(stiffness, "model.stiffness")
    C = read_matrix(damping, "model.damping") if damping is not None else None
    labels = read_labels(dofs, "model.dofs") if dofs is not None else None
    if labels is not None and len(labels) != M.shape[0]:
        raise InputError("model.dofs", f"{len(labels)} labels for {M.shape[0]} DOFs")
    return build_lumped(M, K, C, labels, title=title, kind="matrices")
