"""The finite-element model shared by all model types.

A model is a pair of sparse symmetric matrices M, K over its *independent*
DOFs (free DOFs, after supports and rigid links are applied), plus what is
needed to talk about it in the user's terms: DOF labels ("27.ux"), nodes,
keypoints, members.  Node-based models (frame2d, frame3d) also carry a full
DOF space (every DOF of every node) and a sparse transformation ``T`` with
``q_full = T q``: fixed DOFs are zero rows, slave DOFs of a rigid body are
rows combining their master's DOFs.  Then M = Tᵀ M_full T, K = Tᵀ K_full T
and a nodal force vector f_full maps to Tᵀ f_full.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from typing import Mapping, Protocol, Sequence, runtime_checkable

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import DEFINITE_RTOL, DENSE_EIG_LIMIT, MAGNITUDE_LIMIT, SEMIDEFINITE_RTOL, SYMMETRY_RTOL, TINY
from .mesh import Mesh
from .section import Section

TRANSLATIONS = ("ux", "uy", "uz")


@runtime_checkable
class StructureModel(Protocol):
    """What every stage needs of a structural model: the finite-element models
    (:class:`FEModel`) and the analytic beam (:class:`~cmsoc.model.beam.SimplySupportedBeam`) alike.

    Stages ask the model, never its type: ``has_dofs`` (is there a DOF space
    for outputs, sensors and gains?), ``mesh`` (geometry, or None),
    :meth:`modal_input_matrix` (B̂ = ΦᵀB of a set of actuators) and
    :meth:`full_dof` (a DOF reference, or an :class:`InputError` naming the field).
    """

    kind: str
    title: str

    @property
    def has_dofs(self) -> bool: ...

    @property
    def mesh(self) -> Mesh | None: ...

    @property
    def damping(self) -> sp.csr_matrix | None: ...

    @property
    def n_dof(self) -> int | None: ...

    @property
    def max_modes(self) -> int | None: ...

    def full_dof(self, ref: str, field: str) -> int: ...

    def modal_input_matrix(self, modes, actuators: Sequence, n_modes: int | None = None) -> np.ndarray: ...


@dataclass(frozen=True, eq=False)
class FEModel:
    """Mass, stiffness (and damping) over the independent DOFs."""

    kind: str
    mass: sp.csr_matrix
    stiffness: sp.csr_matrix
    full_dof_labels: tuple[str, ...]
    transform: sp.csr_matrix                  # (n_full, n): q_full = T q
    dof_owner: np.ndarray                     # full DOF index of each independent DOF
    damping: sp.csr_matrix | None = None
    mesh: Mesh | None = None
    node_dofs: tuple[str, ...] = ()           # DOF names per node (frames)
    translational: np.ndarray | None = None   # bool per full DOF
    element_stiffness: np.ndarray | None = None   # (n_e, d, d) global frame
    element_dofs: np.ndarray | None = None        # (n_e, d) full DOF indices
    supported: bool = False                   # any support present
    rigid_body_limit: int | None = None       # max zero modes without supports
    title: str = ""
    sections: Mapping[str, Section] | None = None     # frames: the sections by name (yield stress, buckling)

    has_dofs = True

    @property
    def n_dof(self) -> int:
        return self.mass.shape[0]

    @property
    def max_modes(self) -> int:
        """At most as many modes as independent DOFs."""
        return self.n_dof

    @property
    def n_full(self) -> int:
        return len(self.full_dof_labels)

    @cached_property
    def _full_index(self) -> dict[str, int]:
        return {lab: i for i, lab in enumerate(self.full_dof_labels)}

    @cached_property
    def dof_labels(self) -> tuple[str, ...]:
        """Labels of the independent DOFs (the columns of T)."""
        return tuple(self.full_dof_labels[i] for i in self.dof_owner)

    # -- references ---------------------------------------------------------
    def node_id(self, ref, field: str) -> int:
        """Resolve a node reference: id, keypoint name or coordinates."""
        if self.mesh is None:
            raise InputError(field, f"a {self.kind} model has no nodes; refer to DOFs by label")
        return self.mesh.node_id(ref, field)

    def full_dof(self, ref: str, field: str) -> int:
        """Index in the full DOF vector of ``"<node>.<dof>"`` or a DOF label."""
        if not isinstance(ref, str):
            raise InputError(field, f"a DOF is a string like '27.ux', got {ref!r}")
        if self.mesh is None:
            if ref in self._full_index:
                return self._full_index[ref]
            raise InputError(field, f"unknown DOF {ref!r} (DOFs: {', '.join(self.full_dof_labels)})")
        node, sep, dof = ref.rpartition(".")
        if not sep or dof not in self.node_dofs:
            raise InputError(field, f"not a DOF reference: {ref!r} (use '<node>.<dof>' with dof one of {', '.join(self.node_dofs)})")
        return self.node_dof(self.node_id(node, field), dof)

    def node_dof(self, n: int, dof: str) -> int:
        """Index in the full DOF vector of DOF ``dof`` of mesh node ``n`` (1-based, not the user's id)."""
        return (n - 1) * len(self.node_dofs) + self.node_dofs.index(dof)

    def dof_vector(self, ref: str, field: str) -> np.ndarray:
        """Row of T for a DOF: q_full[dof] = row @ q (independent DOFs)."""
        i = self.full_dof(ref, field)
        return self.transform[i].toarray().ravel()

    def to_independent(self, f_full: np.ndarray) -> np.ndarray:
        """Nodal force vector(s) over the full DOFs -> independent DOFs (Tᵀ f)."""
        return np.asarray(self.transform.T @ f_full)

    def to_full(self, q: np.ndarray) -> np.ndarray:
        return np.asarray(self.transform @ q)

    # -- outputs and states in modal coordinates ------------------------------
    def dof_rows(self, refs) -> np.ndarray:
        """Rows of T for DOF references, (len(refs), n_dof): q_full[ref] = rows @ q."""
        return np.array([self.dof_vector(ref, ref) for ref in refs]).reshape(-1, self.n_dof)

    def state_rows(self, refs, phi: np.ndarray, velocity: bool = False) -> np.ndarray:
        """Rows over the modal state x = (η, η̇) giving the displacements (or velocities) at ``refs``:
        q = Φη, so a DOF's row of T times Φ, placed in the η (or η̇) half.  (len(refs), 2n)."""
        n = phi.shape[1]
        rows = np.zeros((len(refs), 2 * n))
        rows[:, n * velocity:n * velocity + n] = self.dof_rows(refs) @ phi
        return rows

    def static_deflection(self, loads, field: str) -> np.ndarray:
        """q = K⁻¹ Tᵀ f of nodal loads ``{dof: value}`` [N] (independent DOFs); ``field`` names them in errors."""
        from scipy.sparse.linalg import spsolve

        f = np.zeros(self.n_full)
        for ref, val in loads.items():
            f[self.full_dof(ref, f"{field}.{ref}")] = val
        return spsolve(self.stiffness.tocsc(), self.to_independent(f))

    def modal_coordinates(self, values, phi: np.ndarray) -> np.ndarray:
        """η = ΦᵀM q (3.6a) of nodal values ``{dof: value}`` on independent DOFs."""
        q_full = np.zeros(self.n_full)
        for ref, v in values.items():
            q_full[self.full_dof(ref, ref)] = v
        return phi.T @ (self.mass @ q_full[self.dof_owner])

    # -- actuators ----------------------------------------------------------
    def input_matrix(self, actuators: Sequence) -> np.ndarray:
        """B over the independent DOFs, (n_dof, n_a): F = B F_a (2.9b).

        Each actuator contributes its ``weights`` on its full ``dofs``; the
        transformation T maps them to the independent DOFs (Tᵀ f).
        """
        Bf = np.zeros((self.n_full, len(actuators)))
        for j, a in enumerate(actuators):
            np.add.at(Bf[:, j], list(a.dofs), a.weights)
        return self.to_independent(Bf)

    def modal_input_matrix(self, modes, actuators: Sequence, n_modes: int | None = None) -> np.ndarray:
        """B̂ = Φᵀ B over the first ``n_modes`` modes, (n_m, n_a) (2.9b)."""
        n_modes = modes.count if n_modes is None else n_modes
        return modes.shapes[:, :n_modes].T @ self.input_matrix(actuators)


def check_matrices(M: sp.spmatrix, K: sp.spmatrix, labels, field: str = "model") -> None:
    """Shapes, symmetry and obvious singularity of M and K."""
    n = len(labels)
    for name, A in (("mass", M), ("stiffness", K)):
        if A.shape != (n, n):
            raise InputError(f"{field}.{name}", f"matrix is {A.shape[0]}x{A.shape[1]}, expected {n}x{n} (one row per DOF)")
        if not np.all(np.isfinite(A.data)):
            raise InputError(f"{field}.{name}", "matrix has non-finite entries")
        check_magnitude(A, f"{field}.{name}")
        asym = abs(A - A.T).max() if A.nnz else 0.0
        scale = abs(A).max() if A.nnz else 0.0
        if asym > SYMMETRY_RTOL * max(scale, TINY):
            raise InputError(f"{field}.{name}", "matrix is not symmetric")
    dM = M.diagonal()
    bad = np.flatnonzero(dM <= 0)
    if bad.size:
        raise InputError(f"{field}.mass", f"singular mass matrix: no positive mass on DOF {labels[bad[0]]}")
    if n <= DENSE_EIG_LIMIT:
        ev = np.linalg.eigvalsh(M.toarray())
        if ev[0] <= DEFINITE_RTOL * ev[-1]:
            raise InputError(f"{field}.mass", "singular mass matrix: it is not positive definite")
    dK = K.diagonal()
    if np.any(dK < -DEFINITE_RTOL * max(abs(dK).max(), TINY)):
        raise InputError(f"{field}.stiffness", "stiffness matrix has a negative diagonal entry")
    if n <= DENSE_EIG_LIMIT and K.nnz:
        ev = np.linalg.eigvalsh(K.toarray())
        if ev[0] < -SEMIDEFINITE_RTOL * abs(ev).max():
            raise InputError(f"{field}.stiffness", f"stiffness matrix is not positive semi-definite "
                                                   f"(eigenvalue {ev[0]:.3g})")


def check_magnitude(A: sp.spmatrix, field: str, hint: str = "rescale the units") -> None:
    """The largest entry of ``A`` is 0 or within [1/MAGNITUDE_LIMIT, MAGNITUDE_LIMIT] (and finite):
    the eigen-solution multiplies entries, which must stay inside the float range."""
    scale = float(abs(A).max()) if A.nnz else 0.0
    if not np.isfinite(scale) or scale > MAGNITUDE_LIMIT or 0 < scale < 1.0 / MAGNITUDE_LIMIT:
        raise InputError(field, f"matrix entries reach {scale:.3g}, outside the range cmsoc computes with "
                                f"({1 / MAGNITUDE_LIMIT:.0e} to {MAGNITUDE_LIMIT:.0e}): {hint}")


def assemble(n_full: int, element_dofs: np.ndarray, ke: np.ndarray, me: np.ndarray) -> tuple[sp.csr_matrix, sp.csr_matrix]:
    """Vectorised COO assembly of element matrices (n_e, d, d)."""
    d = element_dofs.shape[1]
    rows = np.repeat(element_dofs, d, axis=1).ravel()
    cols = np.tile(element_dofs, (1, d)).ravel()
    K = sp.coo_matrix((ke.ravel(), (rows, cols)), shape=(n_full, n_full)).tocsr()
    M = sp.coo_matrix((me.ravel(), (rows, cols)), shape=(n_full, n_full)).tocsr()
    return K, M


def constraint_transform(n_nodes: int, node_dofs: tuple[str, ...], fixed: np.ndarray,
                         slaves: dict[int, tuple[int, np.ndarray]]) -> tuple[sp.csr_matrix, np.ndarray]:
    """Build T (n_full x n_independent) from fixed DOFs and rigid links.

    ``slaves[node] = (master, r)`` with ``r = x_slave - x_master``: the slave
    moves with the master as a rigid body, u_s = u_m + θ_m × r, θ_s = θ_m
    (small rotations).  Fixed master DOFs drop out of the slave rows.
    """
    nd = len(node_dofs)
    n_full = n_nodes * nd
    fixed = np.asarray(fixed, dtype=bool)
    slave_dof = np.zeros(n_full, dtype=bool)
    for s in slaves:
        slave_dof[(s - 1) * nd:(s - 1) * nd + nd] = True
    independent = ~fixed & ~slave_dof
    col = -np.ones(n_full, dtype=np.int64)
    col[independent] = np.arange(int(independent.sum()))
    rows, cols, vals = [np.flatnonzero(independent)], [col[independent]], [np.ones(int(independent.sum()))]
    idx = {name: k for k, name in enumerate(node_dofs)}
    for s, (m, r) in slaves.items():
        terms = _rigid_rows(node_dofs, r)
        for dof_s, combo in terms.items():
            for dof_m, w in combo:
                j = (m - 1) * nd + idx[dof_m]
                if w != 0.0 and independent[j]:
                    rows.append(np.array([(s - 1) * nd + idx[dof_s]]))
                    cols.append(np.array([col[j]]))
                    vals.append(np.array([w]))
    T = sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                      shape=(n_full, int(independent.sum()))).tocsr()
    return T, np.flatnonzero(independent)


def _rigid_rows(node_dofs, r):
    """Slave DOF -> [(master DOF, weight)] for u_s = u_m + θ_m × r."""
    if len(node_dofs) == 3:     # plane: ux, uy, rz
        rx, ry = r
        return {"ux": [("ux", 1.0), ("rz", -ry)], "uy": [("uy", 1.0), ("rz", rx)], "rz": [("rz", 1.0)]}
    rx, ry, rz = r
    return {
        "ux": [("ux", 1.0), ("ry", rz), ("rz", -ry)],
        "uy": [("uy", 1.0), ("rz", rx), ("rx", -rz)],
        "uz": [("uz", 1.0), ("rx", ry), ("ry", -rx)],
        "rx": [("rx", 1.0)], "ry": [("ry", 1.0)], "rz": [("rz", 1.0)],
    }
