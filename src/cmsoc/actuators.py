"""Actuators: how a set of actuator forces F_a enters the model, B (2.9b).

Each actuator is a column of B over the independent DOFs, F = B F_a.  Kinds
(interface spec): an axial pair ``between`` two nodes (equal and opposite
forces along the line joining them, positive pushing the nodes apart), a
point force at a ``node`` along a unit ``direction``, an explicit DOF
``vector``, and a ``position`` on the analytic simply supported beam.
Actuators add no mass or stiffness.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .errors import InputError
from .tolerances import LENGTH_RTOL, magnitude_ok
from .modal import Modes
from .model.base import FEModel
from .model.beam import SimplySupportedBeam


@dataclass(frozen=True)
class Actuator:
    """A resolved actuator: weights on full DOFs, or a beam position."""

    name: str
    kind: str                               # between | point | vector | position
    dofs: tuple[int, ...] = ()              # full DOF indices
    weights: tuple[float, ...] = ()
    nodes: tuple[int, ...] = ()             # between: the two end nodes; point: its node
    position: float | None = None           # ss_beam


def between(model: FEModel, name: str, a, b, field: str = "") -> Actuator:
    """An axial actuator pair between nodes ``a`` and ``b``: a column of B (2.9b).

    Equal and opposite unit forces along e = (x_b − x_a)/‖x_b − x_a‖: +e at b,
    −e at a, so F_a > 0 pushes the nodes apart.

    Parameters
    ----------
    model : FEModel
    name : str
        Actuator name.
    a, b : int or str
        Node references.
    field : str
        Configuration field for error messages (default ``actuators.<name>.between``).

    Returns
    -------
    Actuator
        ``kind="between"``.

    Raises
    ------
    InputError
        Unknown node, coincident nodes, or a model without translational DOFs.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.9b)
    """
    field = field or f"actuators.{name}.between"
    na, nb = model.node_id(a, field), model.node_id(b, field)
    xa, xb = model.mesh.coords[na - 1], model.mesh.coords[nb - 1]
    d = xb - xa
    L = float(np.linalg.norm(d))
    if na == nb or L <= LENGTH_RTOL * model.mesh.size:
        raise InputError(field, f"the two nodes ({na}, {nb}) coincide")
    e = d / L
    dim = model.mesh.dim
    dofs = [_translation(model, nb, t, field) for t in ("ux", "uy", "uz")[:dim]]
    dofs += [_translation(model, na, t, field) for t in ("ux", "uy", "uz")[:dim]]
    return Actuator(name, "between", tuple(dofs), tuple(np.concatenate([e, -e]).tolist()), nodes=(na, nb))


def point_force(model: FEModel, name: str, node, direction, field: str = "") -> Actuator:
    """A force at ``node`` along the unit vector of ``direction``: a column of B (2.9b).

    Parameters
    ----------
    model, name
        The model and the actuator's name, as for :func:`between`.
    node : int or str
        Node reference.
    direction : sequence of float
        Non-zero vector of the model's dimension; normalised here.
    field : str
        Configuration field for error messages (default ``actuators.<name>``).

    Returns an :class:`Actuator` of kind ``"point"``; raises :class:`~cmsoc.errors.InputError`
    (naming ``field``) for: unknown node, a bad direction, or a model without translational DOFs.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.9b)
    """
    field = field or f"actuators.{name}"
    n = model.node_id(node, f"{field}.node")
    dim = model.mesh.dim
    try:
        d = np.asarray(direction, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise InputError(f"{field}.direction", f"must be {dim} numbers") from None
    if d.shape != (dim,) or not np.all(np.isfinite(d)) or not np.linalg.norm(d) > 0:
        raise InputError(f"{field}.direction", f"must be a non-zero vector of {dim} numbers")
    d = d / np.linalg.norm(d)
    dofs = [_translation(model, n, t, field) for t in ("ux", "uy", "uz")[:dim]]
    return Actuator(name, "point", tuple(dofs), tuple(d.tolist()), (n,))


def _finite(x) -> bool:
    try:
        return bool(np.isfinite(float(x)))
    except OverflowError:
        return False


def _translation(model: FEModel, n: int, dof: str, field: str) -> int:
    """Full DOF index of translation ``dof`` of mesh node ``n``."""
    if dof not in model.node_dofs:
        raise InputError(field, f"the model has no {dof} DOFs (node DOFs: {', '.join(model.node_dofs)})")
    return model.node_dof(n, dof)


def dof_vector(model: FEModel, name: str, weights: dict, field: str = "") -> Actuator:
    """An actuator given as explicit weights on DOFs: a column of B (2.9b), F = B F_a.

    Parameters
    ----------
    model, name
        The model and the actuator's name, as for :func:`between`.
    weights : dict
        DOF reference -> finite weight (not all zero).
    field : str
        Configuration field for error messages (default ``actuators.<name>.vector``).

    Returns an :class:`Actuator` of kind ``"vector"``; raises :class:`~cmsoc.errors.InputError`
    (naming ``field``) for: empty or non-table ``weights``, a non-finite or out-of-range weight, an unknown
    DOF, or all weights zero.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.9b)
    """
    field = field or f"actuators.{name}.vector"
    if not isinstance(weights, dict) or not weights:
        raise InputError(field, "must be a table of DOF = weight")
    dofs, w = [], []
    for ref, val in weights.items():
        if isinstance(val, bool) or not isinstance(val, (int, float)) or not _finite(val):
            raise InputError(f"{field}.{ref}", f"weight must be a finite number, got {val!r}")
        if not magnitude_ok(float(val)):
            raise InputError(f"{field}.{ref}", f"weight {val!r} is outside the range cmsoc computes with")
        dofs.append(model.full_dof(ref, f"{field}.{ref}"))
        w.append(float(val))
    if not any(w):
        raise InputError(field, "all weights are zero")
    return Actuator(name, "vector", tuple(dofs), tuple(w))


def beam_position(model: SimplySupportedBeam, name: str, x, field: str = "") -> Actuator:
    """A transverse point force at position ``x`` on the analytic simply supported beam.

    Its entry in B̂ row i is the mass-normalised mode shape φ_i(x) = s·sin(iπx/L),
    s = √(2/(ρA·L)) (the thesis uses sin(iπx/L) unscaled, §3.2.2, Figure 3-2).

    Parameters
    ----------
    model : SimplySupportedBeam
    name : str
        Actuator name.
    x : float
        Position along the beam, 0 ≤ x ≤ L (the model's length unit).
    field : str
        Configuration field for error messages (default ``actuators.<name>.position``).

    Returns an :class:`Actuator` of kind ``"position"``; raises :class:`~cmsoc.errors.InputError`
    (naming ``field``) for: ``x`` is not a number in [0, L].

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.2 (Figure 3-2)
    """
    field = field or f"actuators.{name}.position"
    if isinstance(x, bool) or not isinstance(x, (int, float)) or not 0 <= x <= model.length:
        raise InputError(field, f"must be a number between 0 and the beam length {model.length}, got {x!r}")
    return Actuator(name, "position", position=float(x))


def input_matrix(model: FEModel, actuators) -> np.ndarray:
    """B over the independent DOFs, (n_dof, n_a): F = B F_a (see :meth:`FEModel.input_matrix`)."""
    return model.input_matrix(actuators)


def modal_input_matrix(model, modes: Modes, actuators, n_modes: int | None = None) -> np.ndarray:
    """B̂ = Φᵀ B over the first ``n_modes`` modes, (n_m, n_a) (2.9b), for any model."""
    return model.modal_input_matrix(modes, actuators, n_modes)
