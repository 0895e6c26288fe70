"""The TOML layer of ``[model]``: the configuration's model tables -> a typed model spec.

``[model]`` (and, for frames, ``[materials]``, ``[sections]``, the mesh, supports, point masses, rigid
bodies and ties) are read here into the frozen specs of :mod:`cmsoc.model.spec`; every problem raises
:class:`~cmsoc.errors.InputError` naming the field.  :func:`cmsoc.model.build.build_model` builds the
model from the spec; nothing under :mod:`cmsoc.model` reads TOML.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .choices import MODEL_TYPES
from .tables import Table, check
from .errors import InputError
from .model.matrices import MatrixFiles
from .model.readers import FORMATS as MATRIX_FORMATS
from .model.spec import (AnsysSpec, BeamSpec, ElementSpec, FrameSpec, LineSpec, LumpedSpec, Material,
                         MatricesSpec, ModelSpec, NastranSpec, NODE_DOFS, PointMassSpec, RigidBodySpec,
                         SectionSpec, SupportSpec, TieSpec, TRANSLATIONS)


def model_spec(top: Table, path: Path, title: str) -> ModelSpec:
    """The model spec of the configuration whose top table is ``top`` (``path`` resolves the relative
    file names of an imported model)."""
    mt = top.table("model")
    kind = mt.get("type", "str")
    if kind not in MODEL_TYPES:
        raise InputError("model.type", f"unknown model type {kind!r} (one of: {', '.join(MODEL_TYPES)})")
    base = path.parent
    rel = lambda key, required=False: (base / mt.get(key, "str")) if mt.has(key) or required else None
    if kind in ("frame2d", "frame3d"):
        spec = _frame(kind, top, title)
    elif kind == "lumped":
        spec = LumpedSpec(mt.get("mass", "list"), mt.get("stiffness", "list"), mt.get("damping", "list", None),
                          mt.get("dofs", "strings", None), title=title)
    elif kind == "matrices":
        fmt = mt.get("format", "str", "auto")
        if fmt not in MATRIX_FORMATS:
            raise InputError("model.format", f"unknown format {fmt!r} (one of: {', '.join(MATRIX_FORMATS)})")
        spec = MatricesSpec(MatrixFiles(mass=rel("mass", True), stiffness=rel("stiffness", True), dofs=rel("dofs"),
                                        damping=rel("damping"), format=fmt, nodes=rel("nodes"),
                                        elements=rel("elements")), title=title)
    elif kind == "nastran":
        spec = NastranSpec(bdf=rel("bdf", True), matrices=rel("matrices"), mass=mt.get("mass", "str", "MAA"),
                           stiffness=mt.get("stiffness", "str", "KAA"), uset=rel("uset"), dofs=rel("dofs"),
                           f06=rel("f06"), sections=mt.get("sections", "table", {}), title=title)
    elif kind == "ansys":
        spec = AnsysSpec(full=rel("full", True), nodes=rel("nodes"), elements=rel("elements"), title=title)
    else:
        spec = BeamSpec(mt.get("length", "positive", 1.0), mt.get("EI", "positive", 1.0),
                        mt.get("mass_per_length", "positive", 1.0), title=title)
    mt.finish()
    return spec


# -- frames -----------------------------------------------------------------
def _frame(kind: str, top: Table, title: str) -> FrameSpec:
    dim = 2 if kind == "frame2d" else 3
    materials = {}
    mats = top.table("materials")
    for name in mats.data:
        t = Table(mats.get(name, "table"), f"materials.{name}")
        E = t.get("E", "positive")
        rho = t.get("density", "nonnegative")         # 0: massless members (condensed statically)
        G = t.get("G", "positive", None)
        nu = t.get("nu", "number", None)
        if G is None and nu is not None and not -1 < nu < 0.5:
            raise InputError(t.field("nu"), f"Poisson's ratio must lie in (-1, 0.5), got {nu}")
        yield_stress = t.get("yield_stress", "positive", None)
        t.finish()
        materials[name] = Material(E, rho, G, nu if G is None else None, yield_stress, field=f"materials.{name}")
    mats.finish()
    sections = {}
    secs = top.table("sections")
    for name in secs.data:
        t = Table(secs.get(name, "table"), f"sections.{name}")
        mat = t.get("material", "str")
        if mat not in materials:
            raise InputError(t.field("material"), f"unknown material {mat!r}")
        d = t.get("diameter", "positive", None)
        prop = lambda key: t.get(key, "positive") if d is None or t.has(key) else None
        area, Iz = prop("area"), prop("Iz")
        Iy = J = orient = None
        if dim == 3:
            Iy, J = prop("Iy"), prop("J")
            if materials[mat].shear_modulus is None:
                raise InputError(f"materials.{mat}", "frame3d needs the shear modulus G (or nu) for torsion")
            o = t.get("orientation", "numbers", None)
            if o is not None:
                if len(o) != 3 or not np.linalg.norm(o) > 0:
                    raise InputError(t.field("orientation"), "must be a non-zero vector of 3 numbers")
                orient = tuple(o)
        buckling = t.get("buckling_length_factor", "positive", 1.0)
        curve = t.get("buckling_curve", "str", None)
        t.finish()
        sections[name] = SectionSpec(mat, area=area, Iz=Iz, Iy=Iy, J=J, diameter=d, orientation=orient,
                                     buckling_length_factor=buckling, buckling_curve=curve, field=f"sections.{name}")
    secs.finish()

    explicit = top.has("nodes") or top.has("elements")
    if explicit and (top.has("keypoints") or top.has("lines")):
        both = "nodes" if top.has("nodes") else "elements"
        raise InputError(both, "give either [nodes] with [[elements]] or [keypoints] with [[lines]], not both")
    if explicit:
        mesh = dict(nodes=_points(top.table("nodes"), kind, dim, "node"), elements=_elements(top, sections))
    else:
        mesh = dict(keypoints=_points(top.table("keypoints"), kind, dim, "keypoint"), lines=_lines(top, sections))
    node_dofs, translations = NODE_DOFS[kind], TRANSLATIONS[kind]

    supports = []
    for i, s in enumerate(top.get("supports", "list", [])):
        t = Table(s, f"supports[{i}]")
        refs = t.get("nodes", "list") if t.has("nodes") else [t.get("node", "any")]
        dofs = t.get("dofs", "any", "all")
        if dofs != "all" and (not isinstance(dofs, list) or not all(isinstance(d, str) and d in node_dofs
                                                                    for d in dofs)):
            raise InputError(t.field("dofs"), f'must be "all" or a list of {", ".join(node_dofs)}, got {dofs!r}')
        t.finish()
        supports.append(SupportSpec(tuple(refs), dofs if dofs == "all" else tuple(dofs), field=f"supports[{i}]"))

    n_rot = 1 if dim == 2 else 3
    masses = []
    for i, p in enumerate(top.get("point_masses", "list", [])):
        t = Table(p, f"point_masses[{i}]")
        node = t.get("node", "any")
        m = t.get("mass", "nonnegative")
        inertia = t.get("inertia", "any", [0.0] * n_rot)
        if isinstance(inertia, (int, float)) and not isinstance(inertia, bool):
            inertia = [inertia]
        inertia = check(inertia, "numbers", t.field("inertia"))
        if len(inertia) != n_rot or min(inertia) < 0:
            raise InputError(t.field("inertia"), f"must be {n_rot} non-negative number(s), got {inertia}")
        acts = _dof_names(t, "dofs", translations, "translations") if t.has("dofs") else ()
        t.finish()
        masses.append(PointMassSpec(node, m, tuple(inertia), acts, field=f"point_masses[{i}]"))

    ties = []
    for i, tt in enumerate(top.get("ties", "list", [])):
        t = Table(tt, f"ties[{i}]")
        nodes = t.get("nodes", "list")
        if len(nodes) < 2:
            raise InputError(t.field("nodes"), f"a tie needs at least two nodes (the first is kept), got {len(nodes)}")
        dofs = _dof_names(t, "dofs", node_dofs, "DOFs")
        t.finish()
        ties.append(TieSpec(tuple(nodes), dofs, field=f"ties[{i}]"))

    bodies = []
    for i, rb in enumerate(top.get("rigid_bodies", "list", [])):
        t = Table(rb, f"rigid_bodies[{i}]")
        master = t.get("master", "any")
        slaves = t.get("nodes", "list")
        t.finish()
        bodies.append(RigidBodySpec(master, tuple(slaves), field=f"rigid_bodies[{i}]"))
    return FrameSpec(kind=kind, materials=materials, sections=sections, supports=tuple(supports),
                     point_masses=tuple(masses), ties=tuple(ties), rigid_bodies=tuple(bodies), title=title, **mesh)


def _dof_names(t: Table, key: str, allowed, what: str) -> tuple[str, ...]:
    """A non-empty list of distinct names out of ``allowed`` (the model's translations or DOFs)."""
    dofs = t.get(key, "any")
    if (not isinstance(dofs, list) or not dofs or len(set(map(str, dofs))) != len(dofs)
            or not all(isinstance(d, str) and d in allowed for d in dofs)):
        raise InputError(t.field(key), f"must be a list of distinct {what} out of {', '.join(allowed)}, "
                                       f"got {dofs!r}"[:200])
    return tuple(dofs)


def _points(t: Table, kind: str, dim: int, what: str) -> dict[str, tuple[float, ...]]:
    """A table of ``name = [x, y(, z)]`` with the model's dimension."""
    out = {}
    for key in t.data:
        xyz = t.get(key, "numbers")
        if len(xyz) != dim:
            raise InputError(t.field(key), f"a {kind} {what} has {dim} coordinates, got {len(xyz)}")
        out[str(key)] = tuple(float(x) for x in xyz)
    t.finish()
    return out


def _section_name(t: Table, sections: dict) -> str:
    sec = t.get("section", "str")
    if sec not in sections:
        raise InputError(t.field("section"), f"unknown section {sec!r}")
    return sec


def _lines(top: Table, sections: dict) -> tuple[LineSpec, ...]:
    """``[[lines]]``: from, to, section, divisions (meshed in ANSYS ``lmesh`` order when built)."""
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
        specs.append(LineSpec(a, b, sec, div, field=f"lines[{i}]"))
    return tuple(specs)


def _elements(top: Table, sections: dict) -> tuple[ElementSpec, ...]:
    """``[[elements]]``: two node ids, a section and an optional name each."""
    specs = []
    for i, el in enumerate(top.get("elements", "list")):
        t = Table(el, f"elements[{i}]")
        ends = t.get("nodes", "list")
        if len(ends) != 2 or not all(isinstance(n, (int, str)) and not isinstance(n, bool) for n in ends):
            raise InputError(t.field("nodes"), f"must name two nodes [i, j], got {ends!r}")
        sec = _section_name(t, sections)
        name = t.get("name", "str", "")
        t.finish()
        specs.append(ElementSpec((str(ends[0]), str(ends[1])), sec, name, field=f"elements[{i}]"))
    return tuple(specs)
