"""The model factory of a configuration: ``[model]`` (and, for frames, ``[materials]``,
``[sections]``, the mesh, supports, point masses, rigid bodies and ties) -> a structural model.

The reader (:mod:`cmsoc.config`) calls :func:`build_model` with the file's top
table; every problem raises :class:`~cmsoc.errors.InputError` naming the field.
:func:`scaled_model` builds a ``[[scenarios]]`` entry's model: a frame rebuilt
from the tables with the named numeric entries multiplied by their factors
(whatever depends on them follows), a matrices, lumped or ss_beam model with its
whole K or M scaled.
The settings layer (:mod:`cmsoc.settings`) imports nothing from here.
"""

from __future__ import annotations

import copy
import dataclasses
import numbers
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..choices import MODEL_TYPES, SCENARIO_MATRIX_KEYS
from ..config import Table, check
from ..settings import SCENARIO_TABLES, scale_key, short
from ..errors import InputError
from ..tolerances import BYTES_PER_DOF, GEOMETRY_RTOL, MAX_DOFS, TINY, gib
from .base import FEModel, StructureModel, check_magnitude
from .beam import SimplySupportedBeam
from .frame import PointMass, RigidBody, Section, Support, Tie, build_frame, element_module
from .lumped import build_lumped
from .matrices import MatrixFiles, build_matrices
from .mesh import LineSpec, Mesh, mesh_elements, mesh_lines
from .readers import FORMATS as MATRIX_FORMATS


def build_model(top: Table, path: Path, title: str) -> StructureModel:
    """The model of the configuration whose top table is ``top`` (``path`` resolves the relative
    file names of a ``matrices`` model)."""
    mt = top.table("model")
    kind = mt.get("type", "str")
    if kind not in MODEL_TYPES:
        raise InputError("model.type", f"unknown model type {kind!r} (one of: {', '.join(MODEL_TYPES)})")
    if kind in ("frame2d", "frame3d"):
        model = _frame(kind, top, title)
    elif kind == "lumped":
        model = build_lumped(mt.get("mass", "list"), mt.get("stiffness", "list"), mt.get("damping", "list", None),
                             mt.get("dofs", "strings", None), title=title)
    elif kind == "matrices":
        base = path.parent
        rel = lambda key, required=False: (base / mt.get(key, "str")) if mt.has(key) or required else None
        fmt = mt.get("format", "str", "auto")
        if fmt not in MATRIX_FORMATS:
            raise InputError("model.format", f"unknown format {fmt!r} (one of: {', '.join(MATRIX_FORMATS)})")
        model = build_matrices(MatrixFiles(mass=rel("mass", True), stiffness=rel("stiffness", True), dofs=rel("dofs"),
                                           damping=rel("damping"), format=fmt, nodes=rel("nodes"),
                                           elements=rel("elements")), title=title)
    else:
        model = SimplySupportedBeam(mt.get("length", "positive", 1.0), mt.get("EI", "positive", 1.0),
                                    mt.get("mass_per_length", "positive", 1.0), title=title)
    mt.finish()
    return model


# -- scenarios: the model with named properties scaled ---------------------------
def scaled_model(model: StructureModel, tables: Mapping[str, Any] | None, path: Path, scale: Mapping[str, float],
                 field: str) -> StructureModel:
    """``model`` with the properties named in ``scale`` multiplied by their factors (a ``[[scenarios]]`` entry).

    A frame (frame2d, frame3d) is rebuilt from its configuration ``tables`` with the numeric entries
    ``materials.<name>.<key>`` (E, density, G, nu, yield_stress), ``sections.<name>.<key>`` (area, Iz, Iy,
    J, diameter, ...; a section given by ``diameter`` also scales its derived area, Iz, Iy or J alone) and
    ``point_masses.<i>.mass`` / ``.inertia`` scaled, so whatever follows from them follows too (G from E
    and nu, a diameter's area and moments).  The DOFs, nodes and members are those of ``model``.  A
    matrices or lumped model scales its whole ``stiffness`` or ``mass`` matrix, an ss_beam its EI
    (``stiffness``) or mass per length (``mass``).

    Parameters
    ----------
    model : StructureModel
        The study's (nominal) model.
    tables : mapping or None
        The configuration's tables (``Study.tables``); None for a model built in Python.
    path : Path
        The configuration (resolves relative file names, as :func:`build_model`).
    scale : mapping of str to float
        Property -> factor (positive, checked by :class:`~cmsoc.settings.Scenario`).
    field : str
        The scenario's field (``scenarios[1]``): errors name ``<field>.scale."<key>"``.

    Raises
    ------
    InputError
        A key the model does not have (an unknown section, an entry that is not a number, a key of
        another model kind), or a scaled model the builder refuses.
    """
    where = f"{field}.scale"
    parts = {key: scale_key(key, where) for key in scale}
    if model.kind not in ("frame2d", "frame3d"):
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
    if tables is None:
        raise InputError(where, f"a {model.kind} scenario rebuilds the model from its configuration: build the study "
                                "with load_study or study_from_dict (a model built in Python has no [materials])")
    raw = dict(tables)                               # the tables a scale edits are copied, the rest shared
    raw.update({t: copy.deepcopy(raw[t]) for t in SCENARIO_TABLES if t in raw})
    for key, (table, name, prop) in parts.items():
        _scale_entry(raw, model.kind, key, table, name, prop, scale[key], f'{where}."{key}"')
    try:
        scaled = build_model(Table(raw, ""), path, model.title)
    except InputError as err:
        raise InputError(where, f"the scaled model is refused: {err}") from None
    if scaled.dof_labels != model.dof_labels:       # the same mesh and constraints: the same DOFs
        raise AssertionError("a scaled model has other DOFs than the nominal model")
    return scaled


def _scale_entry(raw: dict, kind: str, key: str, table: str, name: str, prop: str, factor: float, where: str) -> None:
    """Multiply the numeric entry ``table.name.prop`` of the configuration tables ``raw`` by ``factor``."""
    if not table:
        raise InputError(where, f"scales the whole matrix of a matrices, lumped or ss_beam model; a {kind} model "
                                "scales materials.<name>.E / .density, sections.<name>.<property> or point masses")
    entries = raw.get(table)
    if table == "point_masses":
        entries = entries if isinstance(entries, list) else []
        if not name.isdigit() or int(name) >= len(entries):
            raise InputError(where, f"no point mass {name!r}: the model has {len(entries)} (point_masses.0 to "
                                    f"point_masses.{len(entries) - 1})" if entries else "the model has no point masses")
        entry = entries[int(name)]
    else:
        entries = entries if isinstance(entries, dict) else {}
        if name not in entries:
            raise InputError(where, f"unknown {table[:-1]} {name!r} ({table}: {', '.join(map(str, entries)) or 'none'})")
        entry = entries[name]
    if not isinstance(entry, dict):
        raise InputError(where, f"{table}.{name} is not a table")
    value = entry.get(prop)
    derived = [k for k in _circle(1.0) if kind == "frame3d" or k in ("area", "Iz")] \
        if table == "sections" and "diameter" in entry else []
    if prop not in entry and prop in derived:
        d = entry["diameter"]
        if _is_number(d):
            entry[prop] = _circle(d)[prop] * factor         # given explicitly, it overrides the diameter's
            return
    if prop == "inertia" and isinstance(value, list) and all(_is_number(x) for x in value):
        entry[prop] = [x * factor for x in value]
        return
    if not _is_number(value):
        given = [k for k, v in entry.items() if _is_number(v)] + [k for k in derived if k not in entry]
        what = f"has no entry {prop!r}" if prop not in entry else f"{prop} = {short(value)} is not a number"
        raise InputError(where, f"{table}.{name} {what} (its numeric entries: {', '.join(given) or 'none'})")
    entry[prop] = value * factor


def _is_number(v: Any) -> bool:
    return isinstance(v, numbers.Real) and not isinstance(v, bool)


# -- frames -----------------------------------------------------------------
def _frame(kind: str, top: Table, title: str) -> FEModel:
    dim = 2 if kind == "frame2d" else 3
    materials = {}
    mats = top.table("materials")
    for name in mats.data:
        t = Table(mats.get(name, "table"), f"materials.{name}")
        E = t.get("E", "positive")
        rho = t.get("density", "nonnegative")         # 0: massless members (condensed statically)
        G = t.get("G", "positive", None)
        nu = t.get("nu", "number", None)
        if G is None and nu is not None:
            if not -1 < nu < 0.5:
                raise InputError(t.field("nu"), f"Poisson's ratio must lie in (-1, 0.5), got {nu}")
            G = E / (2 * (1 + nu))
        yield_stress = t.get("yield_stress", "positive", None)
        t.finish()
        materials[name] = (E, rho, G, yield_stress)
    mats.finish()

    sections = {}
    secs = top.table("sections")
    for name in secs.data:
        t = Table(secs.get(name, "table"), f"sections.{name}")
        mat = t.get("material", "str")
        if mat not in materials:
            raise InputError(t.field("material"), f"unknown material {mat!r}")
        E, rho, G, yield_stress = materials[mat]
        d = t.get("diameter", "positive", None)
        circle = {} if d is None else _circle(d)
        prop = lambda key: t.get(key, "positive") if d is None or t.has(key) else (t.used.add(key), circle[key])[1]
        area, Iz = prop("area"), prop("Iz")
        Iy = J = 0.0
        orient = None
        if dim == 3:
            Iy, J = prop("Iy"), prop("J")
            if G is None:
                raise InputError(f"materials.{mat}", "frame3d needs the shear modulus G (or nu) for torsion")
            o = t.get("orientation", "numbers", None)
            if o is not None:
                if len(o) != 3 or not np.linalg.norm(o) > 0:
                    raise InputError(t.field("orientation"), "must be a non-zero vector of 3 numbers")
                orient = tuple(o)
        buckling = t.get("buckling_length_factor", "positive", 1.0)
        t.finish()
        sections[name] = Section(E=E, density=rho, area=area, Iz=Iz, Iy=Iy, J=J, G=G or 0.0, orientation=orient,
                                 yield_stress=yield_stress, buckling_length_factor=buckling)
    secs.finish()

    explicit = top.has("nodes") or top.has("elements")
    if explicit and (top.has("keypoints") or top.has("lines")):
        both = "nodes" if top.has("nodes") else "elements"
        raise InputError(both, "give either [nodes] with [[elements]] or [keypoints] with [[lines]], not both")
    mesh = _explicit_mesh(top, kind, dim, sections) if explicit else _line_mesh(top, kind, dim, sections)
    node_dofs = element_module(kind).NODE_DOFS

    supports = []
    for i, s in enumerate(top.get("supports", "list", [])):
        t = Table(s, f"supports[{i}]")
        refs = t.get("nodes", "list") if t.has("nodes") else [t.get("node", "any")]
        dofs = t.get("dofs", "any", "all")
        if dofs == "all":
            dofs = list(node_dofs)
        elif not isinstance(dofs, list) or not all(isinstance(d, str) and d in node_dofs for d in dofs):
            raise InputError(t.field("dofs"), f'must be "all" or a list of {", ".join(node_dofs)}, got {dofs!r}')
        t.finish()
        for j, r in enumerate(refs):
            supports.append(Support(mesh.node_id(r, f"supports[{i}].nodes[{j}]"), tuple(dofs)))

    n_rot = 1 if dim == 2 else 3
    translations = tuple(d for d, tr in zip(node_dofs, element_module(kind).TRANSLATIONAL) if tr)
    masses = []
    for i, p in enumerate(top.get("point_masses", "list", [])):
        t = Table(p, f"point_masses[{i}]")
        node = mesh.node_id(t.get("node", "any"), t.field("node"))
        m = t.get("mass", "nonnegative")
        inertia = t.get("inertia", "any", [0.0] * n_rot)
        if isinstance(inertia, (int, float)) and not isinstance(inertia, bool):
            inertia = [inertia]
        inertia = check(inertia, "numbers", t.field("inertia"))
        if len(inertia) != n_rot or min(inertia) < 0:
            raise InputError(t.field("inertia"), f"must be {n_rot} non-negative number(s), got {inertia}")
        acts = _dof_names(t, "dofs", translations, "translations") if t.has("dofs") else ()
        t.finish()
        masses.append(PointMass(node, m, tuple(inertia), acts))

    ties = []
    for i, tt in enumerate(top.get("ties", "list", [])):
        t = Table(tt, f"ties[{i}]")
        nodes = [mesh.node_id(r, f"ties[{i}].nodes[{j}]") for j, r in enumerate(t.get("nodes", "list"))]
        if len(nodes) < 2:
            raise InputError(t.field("nodes"), f"a tie needs at least two nodes (the first is kept), got {len(nodes)}")
        dofs = _dof_names(t, "dofs", node_dofs, "DOFs")
        t.finish()
        ties.append(Tie(tuple(nodes), dofs))

    bodies = []
    for i, rb in enumerate(top.get("rigid_bodies", "list", [])):
        t = Table(rb, f"rigid_bodies[{i}]")
        master = mesh.node_id(t.get("master", "any"), t.field("master"))
        slaves = [mesh.node_id(r, f"rigid_bodies[{i}].nodes[{j}]") for j, r in enumerate(t.get("nodes", "list"))]
        t.finish()
        bodies.append(RigidBody(master, tuple(slaves)))
    model = build_frame(kind, mesh, sections, supports, masses, bodies, title=title, ties=ties)
    if model.max_modes == 0:
        first = next(iter(materials), "")
        raise InputError(f"materials.{first}.density" if first else "point_masses",
                         "no DOF carries mass: every member is massless (density 0) and no point mass is given")
    return model


def _circle(d: float) -> dict[str, float]:
    """The section properties of a solid circle of diameter ``d`` (a section given by ``diameter``)."""
    return {"area": np.pi * d**2 / 4, "Iz": np.pi * d**4 / 64, "Iy": np.pi * d**4 / 64, "J": np.pi * d**4 / 32}


def _dof_names(t: Table, key: str, allowed, what: str) -> tuple[str, ...]:
    """A non-empty list of distinct names out of ``allowed`` (the model's translations or DOFs)."""
    dofs = t.get(key, "any")
    if (not isinstance(dofs, list) or not dofs or len(set(map(str, dofs))) != len(dofs)
            or not all(isinstance(d, str) and d in allowed for d in dofs)):
        raise InputError(t.field(key), f"must be a list of distinct {what} out of {', '.join(allowed)}, "
                                       f"got {dofs!r}"[:200])
    return tuple(dofs)


def _check_mesh_size(kind: str, specs: list[LineSpec], n_keypoints: int) -> None:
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


def _points(t: Table, kind: str, dim: int, what: str) -> dict[str, np.ndarray]:
    """A table of ``name = [x, y(, z)]`` with the model's dimension."""
    out = {}
    for key in t.data:
        xyz = t.get(key, "numbers")
        if len(xyz) != dim:
            raise InputError(t.field(key), f"a {kind} {what} has {dim} coordinates, got {len(xyz)}")
        out[str(key)] = np.array(xyz)
    t.finish()
    return out


def _section_name(t: Table, sections: dict) -> str:
    sec = t.get("section", "str")
    if sec not in sections:
        raise InputError(t.field("section"), f"unknown section {sec!r}")
    return sec


def _line_mesh(top: Table, kind: str, dim: int, sections: dict) -> Mesh:
    """``[keypoints]`` + ``[[lines]]`` meshed in ANSYS ``lmesh`` order."""
    keypoints = _points(top.table("keypoints"), kind, dim, "keypoint")
    names = list(keypoints)
    pts = np.array([keypoints[n] for n in names])
    size = max(float(np.ptp(pts, axis=0).max()), TINY) if len(pts) else 1.0
    for i in range(len(pts)):
        close = np.flatnonzero(np.linalg.norm(pts[i + 1:] - pts[i], axis=1) <= GEOMETRY_RTOL * size)
        if close.size:
            raise InputError(f"keypoints.{names[i + 1 + close[0]]}", f"coincides with keypoint {names[i]!r}")

    specs, seen = [], {}
    for i, ln in enumerate(top.get("lines", "list")):
        t = Table(ln, f"lines[{i}]")
        a, b = t.get("from", "str"), t.get("to", "str")
        sec = _section_name(t, sections)
        div = t.get("divisions", "any", 1)
        if isinstance(div, bool) or not isinstance(div, int) or div < 1:
            raise InputError(t.field("divisions"), f"must be a positive integer, got {div!r}")
        t.finish()
        pair = frozenset((a, b))
        if pair in seen and len(pair) == 2:
            raise InputError(f"lines[{i}]", f"duplicate line {a}–{b} (same as lines[{seen[pair]}])")
        seen[pair] = i
        specs.append(LineSpec(a, b, sec, div))
    _check_mesh_size(kind, specs, len(keypoints))
    return mesh_lines(keypoints, specs)


def _explicit_mesh(top: Table, kind: str, dim: int, sections: dict) -> Mesh:
    """``[nodes]`` (id = coordinates) + ``[[elements]]``: one member per element, the user's ids kept."""
    nodes = _points(top.table("nodes"), kind, dim, "node")
    if not nodes:
        raise InputError("nodes", "the model has no nodes")
    items = top.get("elements", "list")
    if not items:
        raise InputError("elements", "the model has no elements")
    specs = []
    for i, el in enumerate(items):
        t = Table(el, f"elements[{i}]")
        ends = t.get("nodes", "list")
        if len(ends) != 2 or not all(isinstance(n, (int, str)) and not isinstance(n, bool) for n in ends):
            raise InputError(t.field("nodes"), f"must name two nodes [i, j], got {ends!r}")
        sec = _section_name(t, sections)
        name = t.get("name", "str", "")
        t.finish()
        specs.append((name, str(ends[0]), str(ends[1]), sec))
    return mesh_elements(nodes, specs)
