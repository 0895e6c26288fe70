"""The finite-element model shared by all model types.

A model is a pair of sparse symmetric matrices M, K over its *independent*
DOFs (free DOFs, after supports and rigid links are applied), plus what is
needed to talk about it in the user's terms: DOF labels ("27.ux"), nodes,
keypoints, members.  Node-based models (frame2d, frame3d) also carry a full
DOF space (every DOF of every node) and a sparse transformation ``T`` with
``q_full = T q``: fixed DOFs are zero rows, slave DOFs of a rigid body are
rows combining their master's DOFs, tied DOFs (equalDOF) copy their master's.  Then M = Tᵀ M_full T, K = Tᵀ K_full T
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
    notes: tuple[str, ...] = ()               # what an import read and did not build (SUPORT, ignored cards)
    spec: object | None = None                # the spec it was built from (cmsoc.model.spec; a scenario scales it)
    matrix_rtol: float = 0.0                  # relative rounding of the entries of M, K as given (imports: the
                                              # file's digits, 5e-10 for a 10-digit punch); 0: built by cmsoc

    has_dofs = True

    @property
    def n_dof(self) -> int:
        return self.mass.shape[0]

    @cached_property
    def massless(self) -> np.ndarray:
        """Indices of the independent DOFs without mass (M's row is zero: massless elements, directional
        point masses); :func:`cmsoc.modal.modal_analysis` condenses them statically."""
        return np.flatnonzero(self.mass.diagonal() == 0)

    @property
    def max_modes(self) -> int:
        """At most as many modes as independent DOFs that carry mass."""
        return self.n_dof - len(self.massless)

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
        if self.mesh is None or ref.endswith(".s"):          # no nodes, or a scalar point ("<id>.s")
            if ref in self._full_index:
                return self._full_index[ref]
            labels = self.full_dof_labels
            known = ", ".join(labels) if len(labels) <= 12 else f"{', '.join(labels[:10])}, ... ({len(labels)} DOFs)"
            raise InputError(field, f"unknown DOF {ref!r} (DOFs: {known})")
        node, sep, dof = ref.rpartition(".")
        if not sep or dof not in self.node_dofs:
            raise InputError(field, f"not a DOF reference: {ref!r} (use '<node>.<dof>' with dof one of {', '.join(self.node_dofs)})")
        return self.node_dof(self.node_id(node, field), dof)

    def node_dof(self, n: int, dof: str) -> int:
        """Index in the full DOF vector of DOF ``dof`` of mesh node ``n`` (1-based, not the user's id).
        The node DOFs come first, node by node; scalar points (imported models) follow them."""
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


def check_matrices(M: sp.spmatrix, K: sp.spmatrix, labels, field: str = "model", matrix_rtol: float = 0.0) -> None:
    """Shapes, symmetry and obvious singularity of M and K.

    ``matrix_rtol`` is the relative rounding of the entries as given: rounding every entry of K by it
    moves its eigenvalues by at most ‖δK‖₂ ≤ ``matrix_rtol``·‖K‖_∞, so a free structure's zero
    eigenvalues may come out that far below zero (a 10-digit DMIG punch of a free spacecraft) and are
    accepted; only a negative eigenvalue beyond it is refused."""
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
    check_mass(M, labels, field)
    dK = K.diagonal()
    if np.any(dK < -DEFINITE_RTOL * max(abs(dK).max(), TINY)):
        raise InputError(f"{field}.stiffness", "stiffness matrix has a negative diagonal entry")
    if n <= DENSE_EIG_LIMIT and K.nnz:
        ev = np.linalg.eigvalsh(K.toarray())
        tol = max(SEMIDEFINITE_RTOL * abs(ev).max(), 2 * matrix_rtol * float(abs(K).sum(axis=1).max()))
        if ev[0] < -tol:
            raise InputError(f"{field}.stiffness", f"stiffness matrix is not positive semi-definite "
                                                   f"(eigenvalue {ev[0]:.3g}, beyond the tolerance {tol:.2g} of "
                                                   "the entries' rounding)")


def check_mass(M: sp.spmatrix, labels, field: str = "model") -> None:
    """M is positive semi-definite with a positive definite block on the DOFs that carry mass: a DOF
    without mass (zero diagonal) must have a zero row (it is condensed statically), a negative diagonal
    or a singular block of the massive DOFs is refused."""
    dM = M.diagonal()
    bad = np.flatnonzero(dM < 0)
    if bad.size:
        raise InputError(f"{field}.mass", f"negative mass on DOF {labels[bad[0]]}")
    zero = dM == 0
    if zero.all():
        raise InputError(f"{field}.mass", "no DOF carries mass (the mass matrix is zero)")
    if zero.any():
        coupled = np.flatnonzero(zero & (abs(M).sum(axis=1).A1 > 0))
        if coupled.size:
            raise InputError(f"{field}.mass", f"DOF {labels[coupled[0]]} has no mass on the diagonal but mass "
                                              "coupling to other DOFs: the mass matrix is not positive semi-definite")
    keep = np.flatnonzero(~zero)
    if len(keep) <= DENSE_EIG_LIMIT:
        ev = np.linalg.eigvalsh(M[keep][:, keep].toarray())
        if ev[0] <= DEFINITE_RTOL * ev[-1]:
            raise InputError(f"{field}.mass", "singular mass matrix: it is not positive definite on the DOFs "
                                              "that carry mass")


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
                         slaves: dict[int, tuple[int, np.ndarray]],
                         ties: dict[int, int] | None = None) -> tuple[sp.csr_matrix, np.ndarray]:
    """Build T (n_full x n_independent) from fixed DOFs, rigid links and tied DOFs.

    ``slaves[node] = (master, r)`` with ``r = x_slave - x_master``: the slave
    moves with the master as a rigid body, u_s = u_m + θ_m × r, θ_s = θ_m
    (small rotations).  ``ties[j] = k`` (full DOF indices): DOF j equals DOF k
    (OpenSees' equalDOF).  Dependencies chain (a tie's master may follow a
    rigid body, and so on) and are resolved to independent DOFs; fixed DOFs
    drop out of the rows that name them.

    Raises
    ------
    ValueError
        A cycle of dependencies (the caller names the field).
    """
    nd = len(node_dofs)
    n_full = n_nodes * nd
    idx = {name: k for k, name in enumerate(node_dofs)}
    depends: dict[int, list[tuple[int, float]]] = {}
    for s, (m, r) in slaves.items():
        for dof_s, combo in _rigid_rows(node_dofs, r).items():
            depends[(s - 1) * nd + idx[dof_s]] = [((m - 1) * nd + idx[dof_m], w) for dof_m, w in combo if w != 0.0]
    for j, k in (ties or {}).items():
        depends[j] = [(k, 1.0)]
    return linear_constraints(n_full, np.asarray(fixed, dtype=bool), depends)


def linear_constraints(n_full: int, fixed: np.ndarray, depends: Mapping[int, Sequence[tuple[int, float]]]):
    """T (n_full × n_independent) with q_full = T q and the full index of each independent DOF.

    Independent DOFs map to themselves, ``fixed`` ones to zero rows, and ``depends[j] = [(k, w), ...]``
    (u_j = Σ_k w u_k: a rigid link's row, a tie, a Nastran RBE2/RBAR row) is resolved through chains of
    dependencies to independent DOFs; fixed DOFs drop out of the rows that name them.

    Raises
    ------
    ValueError
        A cycle of dependencies (the caller names the field).
    """
    dependent = np.zeros(n_full, dtype=bool)
    dependent[list(depends)] = True
    independent = ~np.asarray(fixed, dtype=bool) & ~dependent
    col = -np.ones(n_full, dtype=np.int64)
    col[independent] = np.arange(int(independent.sum()))
    resolved: dict[int, dict[int, float]] = {}

    def resolve(j: int, path: frozenset) -> dict[int, float]:
        if j not in depends:
            return {j: 1.0} if independent[j] else {}
        if j in resolved:
            return resolved[j]
        if j in path:
            raise ValueError(f"DOF {j} depends on itself")
        out: dict[int, float] = {}
        for k, w in depends[j]:
            for kk, ww in resolve(k, path | {j}).items():
                out[kk] = out.get(kk, 0.0) + w * ww
        resolved[j] = out
        return out

    rows, cols, vals = [np.flatnonzero(independent)], [col[independent]], [np.ones(int(independent.sum()))]
    for j in depends:
        terms = [(k, w) for k, w in resolve(j, frozenset()).items() if w != 0.0]
        if terms:
            rows.append(np.full(len(terms), j))
            cols.append(col[[k for k, _ in terms]])
            vals.append(np.array([w for _, w in terms]))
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
