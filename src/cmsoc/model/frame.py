"""Frame models (frame2d, frame3d): sections, supports, point masses, rigid bodies.

Ties (OpenSees' equalDOF) make the listed DOFs of some nodes equal to the
first node's; point masses may act on some translations only (``dofs``);
sections of density 0 are massless (their DOFs are condensed statically by
:mod:`cmsoc.modal`).

Rigid bodies are master–slave constraints: every slave node follows its
master node as a rigid body (small rotations), u_s = u_m + θ_m × (x_s − x_m),
θ_s = θ_m.  The slave DOFs disappear from the independent DOFs; forces and
outputs at slave nodes still work through the transformation T (see
:mod:`cmsoc.model.base`).  A rigid plate is a master node at its centre
carrying the plate's mass and rotary inertia as a point mass, linked to the
nodes the plate is attached to.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import EMPTY_RTOL
from . import frame2d, frame3d
from .base import FEModel, assemble, check_magnitude, constraint_transform
from .section import Section  # noqa: F401  (re-exported)
from .mesh import Mesh


@dataclass(frozen=True)
class Support:
    node: int
    dofs: tuple[str, ...]


@dataclass(frozen=True)
class PointMass:
    node: int
    mass: float
    inertia: tuple[float, ...] = ()     # frame2d: (Izz,); frame3d: (Ixx, Iyy, Izz)
    dofs: tuple[str, ...] = ()          # the translations the mass acts on (empty: every translation)


@dataclass(frozen=True)
class Tie:
    """Equal DOFs (OpenSees' equalDOF, a rigid floor): the listed DOFs of ``nodes[1:]`` follow ``nodes[0]``'s."""

    nodes: tuple[int, ...]
    dofs: tuple[str, ...]


@dataclass(frozen=True)
class RigidBody:
    master: int
    slaves: tuple[int, ...]


def element_module(kind: str):
    return {"frame2d": frame2d, "frame3d": frame3d}[kind]


def build_frame(kind: str, mesh: Mesh, sections: dict[str, Section], supports=(), point_masses=(),
                rigid_bodies=(), title: str = "", ties=()) -> FEModel:
    mod = element_module(kind)
    nd = len(mod.NODE_DOFS)
    n_full = mesh.n_nodes * nd
    conn = mesh.elements - 1
    element_dofs = (conn[:, :, None] * nd + np.arange(nd)).reshape(len(conn), 2 * nd)
    xa, xb = mesh.coords[conn[:, 0]], mesh.coords[conn[:, 1]]

    ke = np.empty((len(conn), 2 * nd, 2 * nd))
    me = np.empty_like(ke)
    by_section: dict[str, list[int]] = {}
    for e, name in enumerate(mesh.element_section):
        by_section.setdefault(name, []).append(e)
    for name, idx in by_section.items():
        sec = sections[name]
        idx = np.array(idx)
        with np.errstate(over="ignore", invalid="ignore", under="ignore"):    # checked below
            if kind == "frame2d":
                k, m = mod.element_matrices(xa[idx], xb[idx], sec)
            else:
                k, m = mod.element_matrices(xa[idx], xb[idx], sec, field=f"sections.{name}.orientation")
        ke[idx], me[idx] = k, m
        for what, arr in (("stiffness", k), ("mass", m)):
            check_magnitude(sp.csr_matrix(arr.reshape(len(idx), -1)), f"sections.{name}",
                            f"the element {what} matrices of this section are out of range; check the units of "
                            "E, density, area, the moments of inertia and the coordinates")
    K, M = assemble(n_full, element_dofs, ke, me)
    M = M + _point_mass_matrix(mod, mesh.n_nodes, point_masses)
    check_magnitude(M, "point_masses", "the point masses and inertias are out of range; check the units")

    fixed = np.zeros(n_full, dtype=bool)
    for s in supports:
        for dof in s.dofs:
            fixed[(s.node - 1) * nd + mod.NODE_DOFS.index(dof)] = True
    slaves: dict[int, tuple[int, np.ndarray]] = {}
    for i, body in enumerate(rigid_bodies):
        for s in body.slaves:
            if s == body.master:
                continue
            if s in slaves:
                raise InputError(f"rigid_bodies[{i}].nodes", f"node {s} is already a slave of node {slaves[s][0]}")
            if np.any(fixed[(s - 1) * nd:s * nd]):
                raise InputError(f"rigid_bodies[{i}].nodes", f"node {s} is supported; support the master node instead")
            slaves[s] = (body.master, mesh.coords[s - 1] - mesh.coords[body.master - 1])
    masters = {b.master for b in rigid_bodies}
    if masters & set(slaves):
        raise InputError("rigid_bodies", f"node {sorted(masters & set(slaves))[0]} is both a master and a slave")
    tied = _tied_dofs(ties, nd, mod.NODE_DOFS, fixed, slaves, mesh)
    try:
        T, owner = constraint_transform(mesh.n_nodes, mod.NODE_DOFS, fixed, slaves, tied)
    except ValueError:
        raise InputError("ties", "the ties and rigid bodies make a DOF follow itself (a cycle of masters)") from None

    Kr = (T.T @ K @ T).tocsr()
    Mr = (T.T @ M @ T).tocsr()
    labels = tuple(f"{mesh.label(n + 1)}.{d}" for n in range(mesh.n_nodes) for d in mod.NODE_DOFS)
    _check_connected(Kr, [labels[i] for i in owner], np.tile(np.array(mod.TRANSLATIONAL), mesh.n_nodes)[owner])
    return FEModel(kind=kind, mass=Mr, stiffness=Kr, full_dof_labels=labels, transform=T, dof_owner=owner,
                   mesh=mesh, node_dofs=mod.NODE_DOFS,
                   translational=np.tile(np.array(mod.TRANSLATIONAL), mesh.n_nodes),
                   element_stiffness=ke, element_dofs=element_dofs, supported=bool(fixed.any()),
                   rigid_body_limit=3 if kind == "frame2d" else 6, title=title, sections=dict(sections))


def _tied_dofs(ties, nd: int, node_dofs, fixed: np.ndarray, slaves: dict, mesh: Mesh) -> dict[int, int]:
    """Full DOF of each tied (slave) DOF -> its master's full DOF, checked against supports and rigid bodies."""
    out: dict[int, int] = {}
    for i, tie in enumerate(ties):
        master = tie.nodes[0]
        for s in tie.nodes[1:]:
            if s == master:
                continue
            if s in slaves:
                raise InputError(f"ties[{i}].nodes", f"node {mesh.label(s)} follows a rigid body; tie its master "
                                                     "node instead")
            for dof in tie.dofs:
                j, k = (s - 1) * nd + node_dofs.index(dof), (master - 1) * nd + node_dofs.index(dof)
                if fixed[j]:
                    raise InputError(f"ties[{i}].nodes", f"{mesh.label(s)}.{dof} is supported; support the "
                                                         f"first node ({mesh.label(master)}) instead")
                if j in out:
                    raise InputError(f"ties[{i}].nodes", f"{mesh.label(s)}.{dof} is already tied")
                out[j] = k
    return out


def _point_mass_matrix(mod, n_nodes: int, point_masses) -> sp.csr_matrix:
    nd = len(mod.NODE_DOFS)
    rows, vals = [], []
    translations = [d for d, t in zip(mod.NODE_DOFS, mod.TRANSLATIONAL) if t]
    rot = [i for i, t in enumerate(mod.TRANSLATIONAL) if not t]
    for pm in point_masses:
        base = (pm.node - 1) * nd
        acts = [mod.NODE_DOFS.index(d) for d in (pm.dofs or translations)]
        rows += [base + i for i in acts]
        vals += [pm.mass] * len(acts)
        for r, inertia in zip(rot, pm.inertia):
            rows.append(base + r)
            vals.append(inertia)
    n = n_nodes * nd
    return sp.coo_matrix((vals, (rows, rows)), shape=(n, n)).tocsr()


def _check_connected(K: sp.csr_matrix, labels, translational: np.ndarray) -> None:
    """A DOF without stiffness is a mechanism the solver cannot see.

    A DOF's stiffness diagonal counts as zero at :data:`~cmsoc.tolerances.EMPTY_RTOL` of the largest diagonal
    of *its kind* (translations, rotations), as the Nastran route's empty-DOF check: the two kinds have
    different units (N/m against N·m/rad), so one maximum for both made the verdict depend on the units and
    the element length (a 0.5 mm line in 3,000 elements has K_rz/K_uy ≈ L_e²/3 ≈ 1e-14, and its rotations
    were called loose).
    """
    dk = np.abs(K.diagonal())
    if dk.size == 0:
        raise InputError("supports", "every DOF is supported: the model has no free DOFs")
    translational = np.asarray(translational, bool)
    loose = np.zeros(dk.size, bool)
    for kind in (translational, ~translational):
        if kind.any():
            loose[kind] = dk[kind] <= EMPTY_RTOL * max(float(dk[kind].max()), 1e-300)
    if loose.any():
        first = int(np.flatnonzero(loose)[0])
        raise InputError("model", f"mechanism: DOF {labels[first]} has no stiffness "
                                  "(a node on no element and in no rigid body, or a free hinge)")
