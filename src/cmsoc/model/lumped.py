"""Lumped models: mass, stiffness (and damping) matrices given inline.

The gantry crane of §4.1 is the example: q = [x, Lθ], M = [[M+m, mL], ...].
Every DOF counts as translational for the sign rule.
"""

from __future__ import annotations

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from .base import FEModel, check_magnitude, check_matrices


def build_lumped(mass, stiffness, damping=None, dofs=None, title: str = "", kind: str = "lumped",
                 field: str = "model", matrix_rtol: float = 0.0) -> FEModel:
    """M, K (and C) over the DOFs ``dofs`` as given; ``matrix_rtol`` the relative rounding of their entries
    (an imported file's digits; :func:`cmsoc.modal.rigid_tolerance`)."""
    M = _as_sparse(mass, f"{field}.mass")
    K = _as_sparse(stiffness, f"{field}.stiffness")
    n = M.shape[0]
    labels = tuple(str(d) for d in dofs) if dofs is not None else tuple(str(i) for i in range(n))
    if len(set(labels)) != len(labels):
        raise InputError(f"{field}.dofs", "duplicate DOF labels")
    check_matrices(M, K, labels, field, matrix_rtol)
    C = None
    if damping is not None:
        C = _as_sparse(damping, f"{field}.damping")
        if C.shape != M.shape:
            raise InputError(f"{field}.damping", f"matrix is {C.shape[0]}x{C.shape[1]}, expected {n}x{n}")
        if not np.all(np.isfinite(C.data)):
            raise InputError(f"{field}.damping", "matrix has non-finite entries")
        check_magnitude(C, f"{field}.damping")
    return FEModel(kind=kind, mass=M, stiffness=K, damping=C, full_dof_labels=labels,
                   transform=sp.identity(n, format="csr"), dof_owner=np.arange(n),
                   translational=np.ones(n, dtype=bool), title=title, matrix_rtol=matrix_rtol)


def _as_sparse(a, field: str) -> sp.csr_matrix:
    if sp.issparse(a):
        return sp.csr_matrix(a, dtype=float)
    try:
        arr = np.array(a, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(field, "must be a square matrix of numbers (a list of rows)") from None
    if arr.ndim != 2 or arr.shape[0] != arr.shape[1] or arr.shape[0] == 0:
        raise InputError(field, f"must be a square matrix, got shape {arr.shape}")
    return sp.csr_matrix(arr)
