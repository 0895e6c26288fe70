"""The model factory: a typed model spec (:mod:`cmsoc.model.spec`) -> a structural model.

:func:`build_model` builds any spec — a frame from its materials, sections, mesh, supports, point
masses, rigid bodies and ties; lumped or imported matrices; a Nastran deck; an ANSYS ``.full`` file;
the analytic beam — and every problem raises :class:`~cmsoc.errors.InputError` naming the field.
:func:`scaled_model` builds a ``[[scenarios]]`` entry's model: a frame (or any model that keeps its
spec) built again from its spec with the named properties multiplied by their factors (whatever depends
on them follows), a matrices, lumped, Nastran or ss_beam model with its whole K or M scaled.

Nothing here reads TOML: the configuration's tables become specs in :mod:`cmsoc.config_model`.
"""

from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from ..choices import SCENARIO_MATRIX_KEYS
from ..errors import InputError
from ..tolerances import BYTES_PER_DOF, GEOMETRY_RTOL, MAX_DOFS, TINY, gib
from . import plausibility
from .base import FEModel, StructureModel, check_magnitude
from .beam import SimplySupportedBeam
from .frame import PointMass, RigidBody, Section, Support, Tie, build_frame
from .lumped import build_lumped
from .matrices import build_matrices
from .mesh import Mesh, mesh_elements, mesh_lines
from .spec import (NODE_DOFS, AnsysSpec, BeamSpec, FrameSpec, LumpedSpec, MatricesSpec, ModelSpec, NastranSpec,
                   _dofs)

SCALE_TABLES = ("materials", "sections", "point_masses")     # the spec tables a scenario scales


def build_model(spec: ModelSpec, *, check: bool = True) -> StructureModel:
    """The structural model a spec describes.

    Parameters
    ----------
    spec : FrameSpec, LumpedSpec, MatricesSpec, NastranSpec, AnsysSpec or BeamSpec
    check : bool
        Report the implausible materials and sections of a frame or a Nastran deck (a value in the wrong
        unit: :mod:`cmsoc.model.plausibility`; warnings, never errors).  A scenario's scaled model is
        built without (its nominal model has said it).

    Returns
    -------
    StructureModel
        A :class:`~cmsoc.model.base.FEModel` (its ``spec`` kept, so that a scenario can scale it) or
        the analytic :class:`~cmsoc.model.beam.SimplySupportedBeam`.

    Raises
    ------
    InputError
        Naming the field of the spec (``sections.top.area``, ``supports[0].nodes[1]``, ``model.bdf``).
    """
    if isinstance(spec, FrameSpec):
        model = build_frame_spec(spec)
        if check:
            plausibility.report(plausibility.check_frame(spec, model.mesh))
    elif isinstance(spec, LumpedSpec):
        _refuse_complex(spec)
        model = build_lumped(spec.mass, spec.stiffness, spec.damping, spec.dofs, title=spec.title, kind=spec.kind,
                             matrix_rtol=spec.matrix_rtol)
    elif isinstance(spec, MatricesSpec):
        model = build_matrices(spec.files, title=spec.title)
    elif isinstance(spec, NastranSpec):
        from .imported import build_nastran_model
        model = build_nastran_model(spec, check=check)
    elif isinstance(spec, AnsysSpec):
        from .imported import build_ansys_model
        model = build_ansys_model(spec)
    elif isinstance(spec, BeamSpec):
        return SimplySupportedBeam(spec.length, spec.EI, spec.mass_per_length, title=spec.title)
    else:
        raise InputError("model", f"not a model spec: {type(spec).__name__}")
    return dataclasses.replace(model, spec=spec)


def _refuse_complex(spec: LumpedSpec) -> None:
    """M, K and C of a lumped spec must be real: complex arrays (dense or sparse) are refused naming the
    matrix, never cast to their real part."""
    import scipy.sparse as sp

    for key in ("mass", "stiffness", "damping"):
        a = getattr(spec, key)
        if a is None:
            continue
        try:
            complex_ = np.iscomplexobj(a.data if sp.issparse(a) else a)
        except (TypeError, ValueError):          # a ragged list: build_lumped says what is wrong with it
            complex_ = False
        if complex_:
            raise InputError(f"model.{key}", "complex entries: M, K and C must be real (the imaginary part is "
                                             "not dropped silently)")


# -- scenarios: the model with named properties scaled ---------------------------
def scaled_model(model: StructureModel, scale: Mapping[str, float], field: str, parts=None) -> StructureModel:
    """``model`` with the properties named in ``scale`` multiplied by their factors (a ``[[scenarios]]`` entry).

    A frame is built again from its spec (:meth:`FrameSpec.scaled`: ``materials.<name>.<key>`` (E,
    density, G, nu, yield_stress), ``sections.<name>.<key>`` (area, Iz, Iy, J, diameter, ...; a section
    given by ``diameter`` also scales its derived area, Iz, Iy or J alone) and ``point_masses.<i>.mass`` /
    ``.inertia``), so whatever follows from them follows too (G from E and nu, a diameter's area and
    moments).  The DOFs, nodes and members are those of ``model``.  Any other model scales its whole
    ``stiffness`` or ``mass`` matrix, an ss_beam its EI (``stiffness``) or mass per length (``mass``).

    Parameters
    ----------
    model : StructureModel
        The study's (nominal) model.
    scale : mapping of str to float
        Property -> factor (positive, checked by :class:`~cmsoc.settings.Scenario`).
    field : str
        The scenario's field (``scenarios[1]``): errors name ``<field>.scale."<key>"``.
    parts : mapping of str to (table, name, property), optional
        ``scale``'s keys split (:func:`cmsoc.settings.scale_key`); by default split at the first and last dot.

    Raises
    ------
    InputError
        A key the model does not have (an unknown section, an entry that is not a number, a key of
        another model kind), or a scaled model the builder refuses.
    """
    where = f"{field}.scale"
    parts = parts or {key: _split(key) for key in scale}
    spec = getattr(model, "spec", None)
    if not isinstance(spec, FrameSpec):
        for key, (table, _, prop) in parts.items():
            if table:
                raise InputError(f'{where}."{key}"', f"a {model.kind} model has no [{table}]: scale "
                                                     f"{' or '.join(SCENARIO_MATRIX_KEYS)} (the whole matrix)")
        if model.kind == "ss_beam":
            attr = {"stiffness": "EI", "mass": "mass_per_length"}
            return dataclasses.replace(model, **{attr[p]: getattr(model, attr[p]) * scale[k]
                                                 for k, (_, _, p) in parts.items()})
        new = {}
        for key, (_, _, prop) in parts.items():
            new[prop] = (getattr(model, prop) * scale[key]).tocsr()
            check_magnitude(new[prop], f'{where}."{key}"', "the scaled matrix leaves the range cmsoc computes with")
        return dataclasses.replace(model, **new)
    for key, (table, name, prop) in parts.items():
        if not table:
            raise InputError(f'{where}."{key}"', f"scales the whole matrix of a matrices, lumped or ss_beam model; a "
                                                 f"{model.kind} model scales materials.<name>.E / .density, "
                                                 "sections.<name>.<property> or point masses")
        try:
            spec = spec.scaled(table, name, prop, scale[key], f'{where}."{key}"')
        except InputError as err:
            if err.field is not None and err.field.startswith(where):
                raise
            raise InputError(where, f"the scaled model is refused: {err}") from None
    try:
        scaled = build_model(spec, check=False)
    except InputError as err:
        raise InputError(where, f"the scaled model is refused: {err}") from None
    if scaled.dof_labels != model.dof_labels:       # the same mesh and constraints: the same DOFs
        raise AssertionError("a scaled model has other DOFs than the nominal model")
    return scaled


def _split(key: str) -> tuple[str, str, str]:
    if key in SCENARIO_MATRIX_KEYS:
        return "", "", key
    table, _, rest = key.partition(".")
    name, _, prop = rest.rpartition(".")
    return table, name, prop


# -- frames -----------------------------------------------------------------
def build_frame_spec(spec: FrameSpec) -> FEModel:
    """A plane or space frame from its spec: sections resolved against their materials, the mesh
    (explicit nodes and elements, or keypoints and lines meshed in ANSYS ``lmesh`` order), the node
    references of supports, point masses, ties and rigid bodies resolved against it."""
    kind, dim = spec.kind, spec.dim
    sections = {}
    for name, sec in spec.sections.items():
        mat = spec.materials[sec.material]
        G = mat.shear_modulus
        if dim == 3 and G is None:
            raise InputError(f"materials.{sec.material}", "frame3d needs the shear modulus G (or nu) for torsion")
        p = sec.properties(kind)
        sections[name] = Section(E=mat.E, density=mat.density, area=p["area"], Iz=p["Iz"], Iy=p.get("Iy", 0.0),
                                 J=p.get("J", 0.0), G=G or 0.0, orientation=sec.orientation if dim == 3 else None,
                                 yield_stress=mat.yield_stress, buckling_length_factor=sec.buckling_length_factor,
                                 buckling_curve=sec.buckling_curve)
    mesh = _mesh(spec)
    node_dofs = NODE_DOFS[kind]
    supports = []
    for s in spec.supports:
        dofs = node_dofs if s.dofs == "all" else s.dofs
        if not all(isinstance(d, str) and d in node_dofs for d in dofs):
            raise InputError(f"{s.field}.dofs", f'must be "all" or a list of {", ".join(node_dofs)}, got {list(dofs)!r}')
        for j, r in enumerate(s.nodes):
            supports.append(Support(mesh.node_id(r, f"{s.field}.nodes[{j}]"), tuple(dofs)))
    n_rot = 1 if dim == 2 else 3
    masses = []
    for p in spec.point_masses:
        inertia = p.inertia or (0.0,) * n_rot
        if len(inertia) != n_rot:
            raise InputError(f"{p.field}.inertia", f"must be {n_rot} non-negative number(s), got {list(inertia)}")
        acts = _dofs(p.dofs, node_dofs[:dim], f"{p.field}.dofs", "translations") if p.dofs else ()
        masses.append(PointMass(mesh.node_id(p.node, f"{p.field}.node"), p.mass, tuple(inertia), acts))
    ties = [Tie(tuple(mesh.node_id(r, f"{t.field}.nodes[{j}]") for j, r in enumerate(t.nodes)),
                _dofs(t.dofs, node_dofs, f"{t.field}.dofs")) for t in spec.ties]
    bodies = [RigidBody(mesh.node_id(b.master, f"{b.field}.master"),
                        tuple(mesh.node_id(r, f"{b.field}.nodes[{j}]") for j, r in enumerate(b.nodes)))
              for b in spec.rigid_bodies]
    model = build_frame(kind, mesh, sections, supports, masses, bodies, title=spec.title, ties=ties)
    if model.max_modes == 0:
        first = next(iter(spec.materials), "")
        raise InputError(f"materials.{first}.density" if first else "point_masses",
                         "no DOF carries mass: every member is massless (density 0) and no point mass is given")
    return model


def _mesh(spec: FrameSpec) -> Mesh:
    for what in ("nodes", "keypoints"):
        points = getattr(spec, what)
        for key, xyz in (points or {}).items():
            if len(xyz) != spec.dim:
                raise InputError(f"{what}.{key}", f"a {spec.kind} {what[:-1]} has {spec.dim} coordinates, got {len(xyz)}")
    for e in spec.elements:
        if e.section not in spec.sections:
            raise InputError(f"{e.field}.section", f"unknown section {e.section!r}")
    for ln in spec.lines:
        if ln.section not in spec.sections:
            raise InputError(f"{ln.field}.section", f"unknown section {ln.section!r}")
    if spec.nodes is not None or spec.elements:
        if not spec.nodes:
            raise InputError("nodes", "the model has no nodes")
        if not spec.elements:
            raise InputError("elements", "the model has no elements")
        nodes = {str(k): np.asarray(v, dtype=float) for k, v in spec.nodes.items()}
        return mesh_elements(nodes, [(e.name, str(e.nodes[0]), str(e.nodes[1]), e.section) for e in spec.elements])
    keypoints = {str(k): np.asarray(v, dtype=float) for k, v in (spec.keypoints or {}).items()}
    names = list(keypoints)
    pts = np.array([keypoints[n] for n in names])
    size = max(float(np.ptp(pts, axis=0).max()), TINY) if len(pts) else 1.0
    for i in range(len(pts)):
        close = np.flatnonzero(np.linalg.norm(pts[i + 1:] - pts[i], axis=1) <= GEOMETRY_RTOL * size)
        if close.size:
            raise InputError(f"keypoints.{names[i + 1 + close[0]]}", f"coincides with keypoint {names[i]!r}")
    _check_mesh_size(spec.kind, spec.lines, len(keypoints))
    return mesh_lines(keypoints, list(spec.lines))


def _check_mesh_size(kind: str, specs, n_keypoints: int) -> None:
    """Refuse, before meshing, a mesh whose DOFs exceed MAX_DOFS, quoting the numbers."""
    nd = 3 if kind == "frame2d" else 6
    nodes = n_keypoints + sum(s.divisions - 1 for s in specs)
    dofs = nodes * nd
    if dofs > MAX_DOFS:
        worst = max(range(len(specs)), key=lambda i: specs[i].divisions)
        need = dofs * BYTES_PER_DOF * (1 if kind == "frame2d" else 4)
        raise InputError(f"lines[{worst}].divisions",
                         f"the mesh would have {nodes:,} nodes and {dofs:,} DOFs (about {gib(need)} to mesh and "
                         f"solve), above the limit of {MAX_DOFS:,} DOFs: use fewer divisions")
