"""Typed model specifications: what a structural model is made of, as plain frozen data.

A spec says what the model *is* — a frame's materials, sections, nodes and members, supports, point
masses, ties and rigid bodies; a pair of matrices and their DOFs; the files of an import — and
:func:`cmsoc.model.build.build_model` turns it into the matrices.  Specs are made by the TOML layer
(:mod:`cmsoc.config_model`), by the Nastran reader, or in Python; they check themselves when built
(an :class:`~cmsoc.errors.InputError` naming the field), and nothing in here knows of TOML.

A scenario of robust placement scales a spec (:meth:`FrameSpec.scaled`), and the model is built again
from the scaled spec, so whatever depends on a scaled property follows it (G from E and ν, a diameter's
area and moments).

Node references (``node``, ``nodes``, ``master``) are what a user writes: a node id (``27`` or ``"27"``),
a keypoint name, or coordinates; they are resolved against the mesh when the model is built.

Example
-------
>>> import cmsoc
>>> spec = cmsoc.FrameSpec(
...     kind="frame2d",
...     materials={"steel": cmsoc.Material(E=2.1e11, density=7850.0, yield_stress=3.55e8)},
...     sections={"bar": cmsoc.SectionSpec(material="steel", area=1e-3, Iz=1e-6)},
...     nodes={"1": (0.0, 0.0), "2": (1.0, 0.0), "3": (1.0, 1.0)},
...     elements=(cmsoc.ElementSpec(("1", "2"), "bar"), cmsoc.ElementSpec(("2", "3"), "bar")),
...     supports=(cmsoc.SupportSpec(nodes=("1",)),))
>>> model = cmsoc.build_model(spec)
>>> model.n_dof
6
"""

from __future__ import annotations

import dataclasses
import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping

import numpy as np

from ..errors import InputError
from ..tolerances import magnitude_ok

FRAME_KINDS = ("frame2d", "frame3d")
NODE_DOFS = {"frame2d": ("ux", "uy", "rz"), "frame3d": ("ux", "uy", "uz", "rx", "ry", "rz")}
TRANSLATIONS = {"frame2d": ("ux", "uy"), "frame3d": ("ux", "uy", "uz")}
MATERIAL_KEYS = ("E", "density", "G", "nu", "yield_stress")
SECTION_KEYS = ("area", "Iz", "Iy", "J", "diameter", "buckling_length_factor")


def _number(v: Any, where: str, kind: str = "number") -> float:
    """A finite real (not a bool) within the range cmsoc computes with; ``positive`` / ``nonnegative``."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not math.isfinite(float(v)):
        raise InputError(where, f"must be a number, got {v!r}"[:120])
    if kind == "positive" and not v > 0:
        raise InputError(where, f"must be positive, got {v!r}")
    if kind == "nonnegative" and v < 0:
        raise InputError(where, f"must not be negative, got {v!r}")
    if not magnitude_ok(float(v)):
        raise InputError(where, f"{v!r} is outside the range cmsoc computes with: check the units")
    return float(v)


def _optional(v: Any, where: str, kind: str = "positive") -> float | None:
    return None if v is None else _number(v, where, kind)


def _set(obj, name: str, value) -> None:
    object.__setattr__(obj, name, value)


def circle(d: float) -> dict[str, float]:
    """The section properties of a solid circle of diameter ``d``: A = πd²/4, I = πd⁴/64, J = πd⁴/32."""
    return {"area": np.pi * d**2 / 4, "Iz": np.pi * d**4 / 64, "Iy": np.pi * d**4 / 64, "J": np.pi * d**4 / 32}


def _ref(ref: Any, where: str):
    """A node reference as given: an id (int or str) or coordinates (a tuple of numbers)."""
    if isinstance(ref, bool):
        raise InputError(where, f"not a node reference: {ref!r}")
    if isinstance(ref, (int, np.integer, str)):
        return ref
    if isinstance(ref, (list, tuple, np.ndarray)):
        return tuple(float(x) if isinstance(x, (numbers.Real, np.floating)) and not isinstance(x, bool) else x
                     for x in ref)
    raise InputError(where, f"not a node reference: {ref!r} (use an id, a keypoint name or coordinates)"[:160])


def _dofs(dofs: Any, allowed, where: str, what: str = "DOFs") -> tuple[str, ...]:
    """A non-empty tuple of distinct names out of ``allowed``."""
    if isinstance(dofs, str) or not isinstance(dofs, (list, tuple)) or not dofs or len(set(dofs)) != len(dofs) \
            or not all(isinstance(d, str) and d in allowed for d in dofs):
        raise InputError(where, f"must be a list of distinct {what} out of {', '.join(allowed)}, got {dofs!r}"[:200])
    return tuple(dofs)


# -- frames ----------------------------------------------------------------------------------------
@dataclass(frozen=True)
class Material:
    """A ``[materials.<name>]`` entry: the elastic constants, the density and the yield stress.

    Parameters
    ----------
    E : float
        Young's modulus [Pa], > 0.
    density : float
        ρ [kg/m³], ≥ 0 (0: massless members, whose DOFs without mass are condensed statically).
    G : float, optional
        Shear modulus [Pa], > 0; frame3d needs G or ``nu`` (torsion).  Given both, G is used.
    nu : float, optional
        Poisson's ratio ν, −1 < ν < 0.5: G = E/(2(1 + ν)) when G is not given.
    yield_stress : float, optional
        σ_y [Pa], > 0: the members of this material get an axial capacity; None: not given.
    field : str
        Where the entry came from, for messages (``"materials.al"``).
    """

    E: float
    density: float
    G: float | None = None
    nu: float | None = None
    yield_stress: float | None = None
    field: str = "materials"

    def __post_init__(self):
        _set(self, "E", _number(self.E, f"{self.field}.E", "positive"))
        _set(self, "density", _number(self.density, f"{self.field}.density", "nonnegative"))
        _set(self, "G", _optional(self.G, f"{self.field}.G"))
        if self.nu is not None:
            nu = _number(self.nu, f"{self.field}.nu")
            if not -1 < nu < 0.5:
                raise InputError(f"{self.field}.nu", f"Poisson's ratio must lie in (-1, 0.5), got {nu}")
            _set(self, "nu", nu)
        _set(self, "yield_stress", _optional(self.yield_stress, f"{self.field}.yield_stress"))

    @property
    def shear_modulus(self) -> float | None:
        """G as given, else E/(2(1 + ν)) from ν, else None."""
        if self.G is not None:
            return self.G
        return None if self.nu is None else self.E / (2 * (1 + self.nu))


@dataclass(frozen=True)
class SectionSpec:
    """A ``[sections.<name>]`` entry: a member's section.

    Either the properties, or a solid circle's ``diameter`` (A = πd²/4, Iz = Iy = πd⁴/64,
    J = πd⁴/32), whose properties an explicit value overrides.

    Parameters
    ----------
    material : str
        The name of its material (a key of the frame's ``materials``).
    area : float, optional
        Cross-section area A [m²], > 0.
    Iz : float, optional
        Second moment of area [m⁴], > 0: frame2d bending; frame3d bending in the local x–y plane.
    Iy : float, optional
        Second moment of area [m⁴], > 0, for bending in the local x–z plane (frame3d).
    J : float, optional
        Torsion constant [m⁴], > 0 (frame3d).
    diameter : float, optional
        d [m], > 0, of a solid circular section.
    orientation : tuple of (float, float, float), optional
        frame3d: a non-zero vector in the local x–y plane (local z = x × orientation); None: the
        global z axis, or global x for elements (nearly) parallel to z.
    buckling_length_factor : float
        K, > 0, of the Euler load π²EI/(K·L)² of its members (effective length / length; default 1,
        pin-ended).
    buckling_curve : str, optional
        The EN 1993-1-1 Table 6.2 buckling curve, ``"a0"``, ``"a"``, ``"b"``, ``"c"`` or ``"d"``
        (needed by members checked with ``capacity_code = "en1993"``).
    field : str
        Where the entry came from, for messages (``"sections.top"``).
    """

    material: str
    area: float | None = None
    Iz: float | None = None
    Iy: float | None = None
    J: float | None = None
    diameter: float | None = None
    orientation: tuple[float, float, float] | None = None
    buckling_length_factor: float = 1.0
    buckling_curve: str | None = None
    field: str = "sections"

    def __post_init__(self):
        if not isinstance(self.material, str):
            raise InputError(f"{self.field}.material", f"must be a material's name, got {self.material!r}")
        for key in ("area", "Iz", "Iy", "J", "diameter"):
            _set(self, key, _optional(getattr(self, key), f"{self.field}.{key}"))
        _set(self, "buckling_length_factor",
             _number(self.buckling_length_factor, f"{self.field}.buckling_length_factor", "positive"))
        if self.buckling_curve is not None:
            from ..choices import BUCKLING_CURVES

            if self.buckling_curve not in BUCKLING_CURVES:
                raise InputError(f"{self.field}.buckling_curve", f"unknown buckling curve {self.buckling_curve!r} "
                                                                 f"({', '.join(BUCKLING_CURVES)}: EN 1993-1-1 Table 6.2)")
        if self.orientation is not None:
            o = tuple(_number(x, f"{self.field}.orientation") for x in self.orientation) \
                if isinstance(self.orientation, (list, tuple, np.ndarray)) else ()
            if len(o) != 3 or not np.linalg.norm(o) > 0:
                raise InputError(f"{self.field}.orientation", "must be a non-zero vector of 3 numbers")
            _set(self, "orientation", o)

    def properties(self, kind: str) -> dict[str, float]:
        """area, Iz (and for frame3d Iy, J): explicit values, else the diameter's; a missing one is an
        InputError naming it."""
        derived = circle(self.diameter) if self.diameter is not None else {}
        keys = ("area", "Iz") if kind == "frame2d" else ("area", "Iz", "Iy", "J")
        out = {}
        for key in keys:
            value = getattr(self, key)
            if value is None:
                value = derived.get(key)
            if value is None:
                raise InputError(f"{self.field}.{key}", "missing (give it, or a diameter)")
            out[key] = value
        return out


@dataclass(frozen=True)
class ElementSpec:
    """An ``[[elements]]`` entry: one two-node element, one member.

    Parameters
    ----------
    nodes : tuple of (node reference, node reference)
        Its two nodes (ids of the frame's ``nodes``).
    section : str
        The name of its section.
    name : str
        Its member (candidate) name; empty: ``"<i>-<j>"`` from the node ids.
    field : str
        Where the entry came from, for messages (``"elements[3]"``).
    """

    nodes: tuple[Any, Any]
    section: str
    name: str = ""
    field: str = "elements"


@dataclass(frozen=True)
class LineSpec:
    """A ``[[lines]]`` entry: a member from keypoint ``start`` to ``end`` meshed into ``divisions``
    equal elements (ANSYS ``lmesh`` numbering).

    Parameters
    ----------
    start : str
        The first keypoint's name (``from`` in TOML).
    end : str
        The second keypoint's name (``to``).
    section : str
        The name of its section.
    divisions : int
        The number of elements, ≥ 1.
    field : str
        Where the entry came from, for messages (``"lines[2]"``).
    """

    start: str
    end: str
    section: str
    divisions: int = 1
    field: str = "lines"


@dataclass(frozen=True)
class SupportSpec:
    """A ``[[supports]]`` entry: the ``dofs`` of each of ``nodes`` fixed (q = 0).

    Parameters
    ----------
    nodes : tuple of node references
        Ids, keypoint names or coordinates.
    dofs : str or tuple of str
        ``"all"``, or DOF names of the frame (``"ux"``, ``"uy"``, ``"rz"``, ...).
    field : str
        Where the entry came from, for messages (``"supports[0]"``).
    """

    nodes: tuple[Any, ...]
    dofs: Any = "all"
    field: str = "supports"

    def __post_init__(self):
        _set(self, "nodes", tuple(_ref(r, f"{self.field}.nodes[{j}]") for j, r in enumerate(self.nodes)))
        if not isinstance(self.dofs, str):
            _set(self, "dofs", tuple(self.dofs))


@dataclass(frozen=True)
class PointMassSpec:
    """A ``[[point_masses]]`` entry: a point mass at a node, with rotary inertia.

    Parameters
    ----------
    node : node reference
        An id, a keypoint name or coordinates.
    mass : float
        [kg], ≥ 0.
    inertia : tuple of float
        Rotary inertia [kg·m²], each ≥ 0: frame2d (Izz,), frame3d (Ixx, Iyy, Izz); empty: zero.
    dofs : tuple of str
        The translations it acts on (``"ux"``, ``"uy"``, ``"uz"``); empty: every translation.
    field : str
        Where the entry came from, for messages (``"point_masses[0]"``).
    """

    node: Any
    mass: float
    inertia: tuple[float, ...] = ()
    dofs: tuple[str, ...] = ()
    field: str = "point_masses"

    def __post_init__(self):
        _set(self, "node", _ref(self.node, f"{self.field}.node"))
        _set(self, "mass", _number(self.mass, f"{self.field}.mass", "nonnegative"))
        inertia = (self.inertia,) if isinstance(self.inertia, numbers.Real) else tuple(self.inertia)
        _set(self, "inertia", tuple(_number(x, f"{self.field}.inertia", "nonnegative") for x in inertia))
        _set(self, "dofs", tuple(self.dofs))


@dataclass(frozen=True)
class TieSpec:
    """A ``[[ties]]`` entry, equal DOFs (OpenSees' equalDOF): the ``dofs`` of ``nodes[1:]`` follow
    ``nodes[0]``'s.

    Parameters
    ----------
    nodes : tuple of node references
        At least two; the first node's DOFs are kept.
    dofs : tuple of str
        Distinct DOF names of the frame.
    field : str
        Where the entry came from, for messages (``"ties[0]"``).
    """

    nodes: tuple[Any, ...]
    dofs: tuple[str, ...]
    field: str = "ties"

    def __post_init__(self):
        _set(self, "nodes", tuple(_ref(r, f"{self.field}.nodes[{j}]") for j, r in enumerate(self.nodes)))
        if len(self.nodes) < 2:
            raise InputError(f"{self.field}.nodes", f"a tie needs at least two nodes (the first is kept), got "
                                                    f"{len(self.nodes)}")


@dataclass(frozen=True)
class RigidBodySpec:
    """A ``[[rigid_bodies]]`` entry: the ``nodes`` follow ``master`` as a rigid body (small rotations):
    u_s = u_m + θ_m × (x_s − x_m), θ_s = θ_m.

    Parameters
    ----------
    master : node reference
        The master node (an id, a keypoint name or coordinates).
    nodes : tuple of node references
        The slave nodes.
    field : str
        Where the entry came from, for messages (``"rigid_bodies[0]"``).
    """

    master: Any
    nodes: tuple[Any, ...]
    field: str = "rigid_bodies"

    def __post_init__(self):
        _set(self, "master", _ref(self.master, f"{self.field}.master"))
        _set(self, "nodes", tuple(_ref(r, f"{self.field}.nodes[{j}]") for j, r in enumerate(self.nodes)))


@dataclass(frozen=True)
class FrameSpec:
    """A plane (``frame2d``) or space (``frame3d``) frame: materials and sections by name, and either
    explicit ``nodes`` (id -> coordinates) with ``elements``, or ``keypoints`` with ``lines`` (meshed);
    supports, point masses, ties and rigid bodies.

    Parameters
    ----------
    kind : str
        ``"frame2d"`` (x–y; DOFs ux uy rz) or ``"frame3d"`` (DOFs ux uy uz rx ry rz); ``model.type``.
    materials : mapping of str to Material
        ``[materials]`` by name.
    sections : mapping of str to SectionSpec
        ``[sections]`` by name; each names a material of ``materials``.
    nodes : mapping of str to tuple of float, optional
        ``[nodes]``: node id -> coordinates [m] (2 or 3), with ``elements``.
    elements : tuple of ElementSpec
        ``[[elements]]`` between ``nodes``.
    keypoints : mapping of str to tuple of float, optional
        ``[keypoints]``: name -> coordinates [m], with ``lines`` (instead of nodes and elements).
    lines : tuple of LineSpec
        ``[[lines]]`` between ``keypoints``, meshed.
    supports : tuple of SupportSpec
        ``[[supports]]``.
    point_masses : tuple of PointMassSpec
        ``[[point_masses]]``.
    ties : tuple of TieSpec
        ``[[ties]]``.
    rigid_bodies : tuple of RigidBodySpec
        ``[[rigid_bodies]]``.
    title : str
        The model's title (the configuration's ``title``).
    """

    kind: str
    materials: Mapping[str, Material]
    sections: Mapping[str, SectionSpec]
    nodes: Mapping[str, tuple[float, ...]] | None = None
    elements: tuple[ElementSpec, ...] = ()
    keypoints: Mapping[str, tuple[float, ...]] | None = None
    lines: tuple[LineSpec, ...] = ()
    supports: tuple[SupportSpec, ...] = ()
    point_masses: tuple[PointMassSpec, ...] = ()
    ties: tuple[TieSpec, ...] = ()
    rigid_bodies: tuple[RigidBodySpec, ...] = ()
    title: str = ""

    def __post_init__(self):
        if self.kind not in FRAME_KINDS:
            raise InputError("model.type", f"a frame is one of {', '.join(FRAME_KINDS)}, got {self.kind!r}")
        for key, cls in (("materials", Material), ("sections", SectionSpec)):
            table = getattr(self, key)
            if not isinstance(table, Mapping) or not all(isinstance(v, cls) for v in table.values()):
                raise InputError(key, f"must map names to {cls.__name__} objects")
            _set(self, key, dict(table))
        for name, sec in self.sections.items():
            if sec.material not in self.materials:
                raise InputError(f"sections.{name}.material", f"unknown material {sec.material!r}")
        for key in ("elements", "lines", "supports", "point_masses", "ties", "rigid_bodies"):
            _set(self, key, tuple(getattr(self, key)))
        explicit = self.nodes is not None or bool(self.elements)
        if explicit and (self.keypoints is not None or self.lines):
            raise InputError("nodes" if self.nodes is not None else "elements",
                             "give either [nodes] with [[elements]] or [keypoints] with [[lines]], not both")

    @property
    def dim(self) -> int:
        return 2 if self.kind == "frame2d" else 3

    def scaled(self, table: str, name: str, prop: str, factor: float, where: str) -> "FrameSpec":
        """This spec with the numeric property ``table.name.prop`` multiplied by ``factor`` (a scenario):
        ``materials.<m>.<E | density | G | nu | yield_stress>``, ``sections.<s>.<area | Iz | Iy | J |
        diameter | buckling_length_factor>`` (a property a ``diameter`` gives is scaled alone),
        ``point_masses.<i>.<mass | inertia>``.  ``where`` names the key in errors."""
        if table == "point_masses":
            pms = list(self.point_masses)
            if not name.isdigit() or int(name) >= len(pms):
                raise InputError(where, f"no point mass {name!r}: the model has {len(pms)} (point_masses.0 to "
                                        f"point_masses.{len(pms) - 1})" if pms else "the model has no point masses")
            pm = pms[int(name)]
            if prop == "mass":
                pms[int(name)] = dataclasses.replace(pm, mass=pm.mass * factor)
            elif prop == "inertia" and pm.inertia:
                pms[int(name)] = dataclasses.replace(pm, inertia=tuple(x * factor for x in pm.inertia))
            else:
                given = ["mass"] + (["inertia"] if pm.inertia else [])
                raise InputError(where, f"point_masses.{name} has no entry {prop!r} (its numeric entries: "
                                        f"{', '.join(given)})")
            return dataclasses.replace(self, point_masses=tuple(pms))
        entries = self.materials if table == "materials" else self.sections
        if name not in entries:
            raise InputError(where, f"unknown {table[:-1]} {name!r} ({table}: {', '.join(map(str, entries)) or 'none'})")
        entry = entries[name]
        keys = MATERIAL_KEYS if table == "materials" else SECTION_KEYS
        value = getattr(entry, prop, None) if prop in keys else None
        if value is None and table == "sections" and entry.diameter is not None and prop in ("area", "Iz") + (
                ("Iy", "J") if self.kind == "frame3d" else ()):
            value = circle(entry.diameter)[prop]        # given explicitly now, it overrides the diameter's
        if value is None:
            given = [k for k in keys if getattr(entry, k, None) is not None]
            if table == "sections" and entry.diameter is not None:
                given += [k for k in ("area", "Iz") + (("Iy", "J") if self.kind == "frame3d" else ())
                          if k not in given]
            other = getattr(entry, prop, None) if prop in ("material", "orientation") else None
            what = f"{prop} = {other!r} is not a number"[:100] if other is not None else f"has no entry {prop!r}"
            raise InputError(where, f"{table}.{name} {what} (its numeric entries: {', '.join(given) or 'none'})")
        new = dict(entries)
        new[name] = dataclasses.replace(entry, **{prop: value * factor})
        return dataclasses.replace(self, **{table: new})


# -- matrices and imports --------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class LumpedSpec:
    """M, K (and C) given as arrays over the DOFs ``dofs``: ``model.type = "lumped"``, or
    :func:`cmsoc.model_from_matrices`.

    Parameters
    ----------
    mass : array_like or sparse matrix
        M (SI: kg; kg·m² on rotations), square and symmetric, positive definite on the DOFs that carry mass (a DOF without
        mass has a zero row and is condensed statically); ``model.mass``.
    stiffness : array_like or sparse matrix
        K (SI: N/m; N·m/rad on rotations) of the same size, symmetric and positive semi-definite; may be singular
        (rigid-body modes).
    damping : array_like or sparse matrix, optional
        C of the same size.
    dofs : tuple of str, optional
        One unique label per row; None: ``"0"``, ``"1"``, ….
    title : str
        The model's title.
    kind : str
        The model's kind as messages name it: ``"lumped"`` or ``"matrices"`` (from
        :func:`cmsoc.model_from_matrices`).
    matrix_rtol : float
        The relative rounding of the entries as given (0: exact); a free structure's rigid-body
        eigenvalues within it count as zero (:func:`cmsoc.modal.rigid_tolerance`).
    """

    mass: Any
    stiffness: Any
    damping: Any = None
    dofs: tuple[str, ...] | None = None
    title: str = ""
    kind: str = "lumped"
    matrix_rtol: float = 0.0


@dataclass(frozen=True)
class BeamSpec:
    """The analytic simply supported Euler–Bernoulli beam (§3.2.2): ``model.type = "ss_beam"``.

    Its modes are φᵢ(x) = s·sin(iπx/L), mass-normalised (s = √(2/(ρA·L))), with
    ωᵢ = (iπ/L)²·√(EI/ρA).

    Parameters
    ----------
    length : float
        L [m], > 0 (``model.length``).
    EI : float
        Bending stiffness [N·m²], > 0 (``model.EI``).
    mass_per_length : float
        ρA [kg/m], > 0 (``model.mass_per_length``).
    title : str
        The model's title.
    """

    length: float = 1.0
    EI: float = 1.0
    mass_per_length: float = 1.0
    title: str = ""

    def __post_init__(self):
        for key in ("length", "EI", "mass_per_length"):
            _set(self, key, _number(getattr(self, key), f"model.{key}", "positive"))


@dataclass(frozen=True)
class NastranSpec:
    """A Nastran bulk-data deck (``bdf``) the tool assembles itself, or whose exact matrices are given
    (``matrices``: an OP4 or OP2 with ``mass`` / ``stiffness`` by name, the DOF order from ``uset``, an
    OP2 with the USET table, or a ``dofs`` file); ``f06`` a run's REAL EIGENVALUES table to compare.

    The keys of ``model.type = "nastran"`` (docs/import.md).

    Parameters
    ----------
    bdf : Path
        The bulk-data deck (INCLUDE files followed).
    matrices : Path, optional
        An OP4 (or OP2) with Nastran's exact M and K; None: cmsoc assembles them from the deck.
    mass : str
        The mass matrix's name in ``matrices`` (default ``"MAA"``; ``"MGG"``: the g-set).
    stiffness : str
        The stiffness matrix's name in ``matrices`` (default ``"KAA"``).
    uset : Path, optional
        The OP2 with the USET table giving the matrices' DOF order (default: the ``.op2`` beside
        the ``.op4``).
    dofs : Path, optional
        Or the DOF order as ``grid,dof`` lines.
    f06 : Path, optional
        The run's ``.f06``, whose REAL EIGENVALUES table ``modes`` compares.
    sections : mapping of str to mapping
        What a deck cannot say of its sections, by name (``P<pid>``, ``CONROD<eid>`` or ``"all"``):
        ``buckling_curve`` (EN 1993-1-1) and ``buckling_length_factor``.
    title : str
        The model's title.
    """

    bdf: Path
    matrices: Path | None = None
    mass: str = "MAA"
    stiffness: str = "KAA"
    uset: Path | None = None
    dofs: Path | None = None
    f06: Path | None = None
    sections: Mapping[str, Mapping[str, Any]] = field(default_factory=dict)
    title: str = ""

    def __post_init__(self):
        """``sections``: what a deck cannot say of its sections, by name (``P<pid>``, ``CONROD<eid>``, or
        ``"all"``): ``buckling_curve`` (EN 1993-1-1) and ``buckling_length_factor``."""
        from ..choices import BUCKLING_CURVES

        if not isinstance(self.sections, Mapping):
            raise InputError("model.sections", "must be a table of section names")
        for name, entry in self.sections.items():
            where = f"model.sections.{name}"
            if not isinstance(entry, Mapping):
                raise InputError(where, "must be a table (buckling_curve, buckling_length_factor)")
            for key, value in entry.items():
                if key == "buckling_curve":
                    if value not in BUCKLING_CURVES:
                        raise InputError(f"{where}.{key}", f"unknown buckling curve {value!r} "
                                                           f"({', '.join(BUCKLING_CURVES)}: EN 1993-1-1 Table 6.2)")
                elif key == "buckling_length_factor":
                    _number(value, f"{where}.{key}", "positive")
                else:
                    raise InputError(f"{where}.{key}", "unknown key (expected one of: buckling_curve, "
                                                       "buckling_length_factor)")
        _set(self, "sections", {str(k): dict(v) for k, v in self.sections.items()})


@dataclass(frozen=True)
class AnsysSpec:
    """An ANSYS ``.full`` file (M, K and its DOF map, through ansys-mapdl-reader); optionally the run's
    ``nodes`` (``id,x,y,z`` lines, e.g. NLIST written as CSV) and ``elements`` (``name,node_i,node_j``).

    Parameters
    ----------
    full : Path
        The ``.full`` file; constrained DOFs dropped, DOFs named ``"<node>.ux"`` … ``"<node>.rz"``.
    nodes : Path, optional
        The run's nodes, ``id,x,y,z`` a line: a mesh (node references, ``between``).
    elements : Path, optional
        ``name,node_i,node_j`` a line (needs ``nodes``): member candidates.
    title : str
        The model's title.
    """

    full: Path
    nodes: Path | None = None
    elements: Path | None = None
    title: str = ""


@dataclass(frozen=True)
class MatricesSpec:
    """Imported matrix files: ``model.type = "matrices"``.

    Parameters
    ----------
    files : MatrixFiles
        The files (M, K, optionally C, the DOF map, nodes, elements) and their ``format``
        (:class:`cmsoc.model.matrices.MatrixFiles`).
    title : str
        The model's title.
    """

    files: Any
    title: str = ""


ModelSpec = FrameSpec | LumpedSpec | BeamSpec | NastranSpec | AnsysSpec | MatricesSpec
