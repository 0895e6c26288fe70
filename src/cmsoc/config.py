"""TOML configuration -> a :class:`Study` of frozen, typed settings.

The format is the interface spec (``docs/config.md`` documents every key).
Every setting is parsed, defaulted and validated **here, once**, into the
dataclasses below; the stages take those objects and never read a raw dict.
Every problem with the input raises :class:`~cmsoc.errors.InputError` naming
the file and the field, e.g. ``frame.toml: lines[2].divisions: must be a
positive integer``.  Unknown keys and sections are errors too, so a typo
never passes silently.

A :class:`Study` can also be built in Python: :func:`study_from_dict` takes
the same tables as the TOML file, and every settings class can be made
directly (``ControlSettings(weights=Weights(effort=10.0))``).
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import Any, ClassVar, Mapping

import numpy as np

from . import actuators as act
from .errors import InputError
from .modal import Modes, modal_analysis
from .model.base import FEModel, StructureModel
from .model.beam import SimplySupportedBeam
from .model.frame import PointMass, RigidBody, Section, Support, build_frame, element_module
from .model.lumped import build_lumped
from .model.matrices import MatrixFiles, build_matrices
from .model.readers import FORMATS as MATRIX_FORMATS
from .model.mesh import LineSpec, Mesh, mesh_elements, mesh_lines
from .tolerances import (BYTES_PER_DOF, GEOMETRY_RTOL, MAGNITUDE_LIMIT, MAX_CANDIDATES, MAX_DOFS, TINY, gib,
                         magnitude_ok)

MODEL_TYPES = ("frame2d", "frame3d", "lumped", "matrices", "ss_beam")
MANEUVER_METHODS = ("exact", "collocation", "qp")
VERIFICATION_METHODS = ("modal", "newmark")
SEARCH_METHODS = ("auto", "exhaustive", "branch_and_bound", "local")
SEARCH_METHOD_ALIASES = {"optimiser": "local"}          # the first wave's spelling
SEARCH_OBJECTIVES = ("score", "kappa")
CANDIDATE_KINDS = ("members", "node_pairs", "keypoint_pairs", "positions")
CONTROL_ROUTES = ("riccati", "operator")
_MISSING = object()
class Table:
    """A TOML table being read: typed getters, unknown keys reported at the end."""

    def __init__(self, data: Any, path: str):
        if not isinstance(data, dict):
            raise InputError(path, f"must be a table, got {type(data).__name__}")
        self.data, self.path, self.used = data, path, set()

    def field(self, key: str) -> str:
        return f"{self.path}.{key}" if self.path else key

    def has(self, key: str) -> bool:
        return key in self.data

    def get(self, key: str, kind: str = "any", default: Any = _MISSING):
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise InputError(self.field(key), "missing (required)")
            return default
        return check(self.data[key], kind, self.field(key))

    def table(self, key: str, default: Any = _MISSING) -> "Table | None":
        self.used.add(key)
        if key not in self.data:
            if default is _MISSING:
                raise InputError(self.field(key), "missing (required)")
            return default
        return Table(self.data[key], self.field(key))

    def finish(self, allowed: set[str] | None = None) -> None:
        allowed = self.used if allowed is None else allowed | self.used
        unknown = [k for k in self.data if k not in allowed]
        if unknown:
            hint = f" (expected one of: {', '.join(sorted(allowed))})" if allowed else ""
            raise InputError(self.field(unknown[0]), f"unknown key{hint}")


def check(v: Any, kind: str, where: str):
    def num(x):
        if not isinstance(x, (int, float)) or isinstance(x, bool):
            return False
        try:
            return bool(np.isfinite(float(x)))
        except OverflowError:            # an integer beyond the float range
            return False

    def sized(x):
        if not magnitude_ok(x):
            raise InputError(where, f"{x!r} is outside the range cmsoc computes with (0 or 1e-150 ≤ |x| ≤ "
                                    f"{MAGNITUDE_LIMIT:.0e}): check the units")
        return float(x)
    if kind == "any":
        return v
    if kind == "str":
        if not isinstance(v, str) or not v:
            raise InputError(where, f"must be a non-empty string, got {_short(v)}")
        return v
    if kind in ("number", "positive", "nonnegative"):
        if not num(v):
            raise InputError(where, f"must be a number, got {_short(v)}")
        if kind == "positive" and not v > 0:
            raise InputError(where, f"must be positive, got {_short(v)}")
        if kind == "nonnegative" and v < 0:
            raise InputError(where, f"must not be negative, got {_short(v)}")
        return sized(v)
    if kind in ("int", "posint"):
        if not isinstance(v, int) or isinstance(v, bool):
            raise InputError(where, f"must be an integer, got {_short(v)}")
        if kind == "posint" and v < 1:
            raise InputError(where, f"must be a positive integer, got {_short(v)}")
        return v
    if kind == "numbers":
        if not isinstance(v, list) or not all(num(x) for x in v):
            raise InputError(where, f"must be a list of numbers, got {_short(v)}")
        return [sized(x) for x in v]
    if kind == "strings":
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise InputError(where, f"must be a list of strings, got {_short(v)}")
        return v
    if kind == "list":
        if not isinstance(v, list):
            raise InputError(where, f"must be a list, got {_short(v)}")
        return v
    if kind == "table":
        if not isinstance(v, dict):
            raise InputError(where, f"must be a table, got {_short(v)}")
        return v
    raise AssertionError(kind)


def _short(v: Any, limit: int = 80) -> str:
    """``repr(v)`` cut to ``limit`` characters (a message is one short line)."""
    text = repr(v)
    return text if len(text) <= limit else text[:limit - 3] + "..."




# -- settings ---------------------------------------------------------------------------
def _one_of(value, choices: tuple[str, ...], field: str) -> None:
    """The one check of a setting with a fixed set of values (parsed or given in Python)."""
    if value not in choices:
        raise InputError(field, f"must be one of {', '.join(choices)}, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class Weights:
    """Energy-form weights (2.8): Qd = a·Ω, Qv = b·I, R = c·Ω⁻¹."""

    potential: float = 1.0
    kinetic: float = 1.0
    effort: float = 1.0


@dataclass(frozen=True, kw_only=True)
class Rayleigh:
    """Rayleigh damping C = α M + β K, i.e. Δ_ii = α + β ω_i²."""

    alpha: float = 0.0
    beta: float = 0.0


@dataclass(frozen=True, kw_only=True)
class ControlSettings:
    """``[control]`` merged with a case's own control keys.

    Weights are either the energy form (``weights``) or explicit ``Qd``, ``Qv``,
    ``R`` (one value per mode).  Damping precedence (used by the control and
    the verification stage alike, :func:`cmsoc.cases.damping`): ``rayleigh``,
    then ``damping_ratio``, then the model's own damping matrix, else none.
    """

    weights: Weights = Weights()
    Qd: tuple[float, ...] | None = None
    Qv: tuple[float, ...] | None = None
    R: tuple[float, ...] | None = None
    damping_ratio: float | tuple[float, ...] | None = None
    rayleigh: Rayleigh | None = None
    outputs: tuple[str, ...] = ()
    t_end: float | None = None

    @property
    def explicit_weights(self) -> bool:
        return self.Qd is not None


@dataclass(frozen=True, kw_only=True)
class Sensors:
    """Sensor DOFs of a case (Appendix A): displacement and velocity sensors."""

    position: tuple[str, ...] = ()
    velocity: tuple[str, ...] = ()


@dataclass(frozen=True, kw_only=True)
class Case:
    """One ``[[cases]]`` entry: an actuator set, n_m, initial state, control settings."""

    name: str
    actuators: tuple[str, ...]
    modes: int
    control: ControlSettings = ControlSettings()
    initial_modal: tuple[float, ...] | None = None
    initial_modal_velocity: tuple[float, ...] | None = None
    initial_displacement: Mapping[str, float] | None = None
    initial_velocity: Mapping[str, float] | None = None
    sensors: Sensors | None = None
    horizon: float | None = None
    field: str = "control"            # where the case came from, for messages ("cases[2]")


@dataclass(frozen=True, kw_only=True)
class VerificationSettings:
    """``[verification]``: the transient check of the control stage (§3.4, Appendix C)."""

    modes: int | None = None          # n_v; None: chosen by the stage (more than n_m)
    method: str = "modal"             # modal | newmark
    dt: float = 1e-4                  # [s]
    t_end: float | None = None        # [s]; None: the case's control t_end, else FALLBACK_T_END
    case: str | None = None
    load_step: float | tuple[tuple[float, float], ...] | None = None
    hht_alpha: float = 0.0
    initial_loads: Mapping[str, float] | None = None
    outputs: tuple[str, ...] = ()
    FALLBACK_T_END: ClassVar[float] = 0.4     # [s] without t_end here or in the case's control settings

    def __post_init__(self):
        _one_of(self.method, VERIFICATION_METHODS, "verification.method")

    def for_case(self, case: Case, file: str | None = None) -> VerificationSettings:
        """These settings completed from ``case``: t_end (here, else the case's control t_end, else
        FALLBACK_T_END) and the outputs (here, else the case's); an InputError names the field."""
        t_end = self.t_end or case.control.t_end or self.FALLBACK_T_END
        if t_end < 10 * self.dt:
            raise InputError("verification.dt", f"the time step {self.dt:g} s leaves fewer than 10 steps in "
                                                f"t_end = {t_end:g} s", file=file)
        outputs = tuple(self.outputs or case.control.outputs)
        if not outputs:
            raise InputError("control.outputs", "the verification stage compares output DOFs: give outputs", file=file)
        return replace(self, t_end=t_end, outputs=outputs)


@dataclass(frozen=True, kw_only=True)
class ManeuverSettings:
    """``[maneuver]``: the finite-horizon maneuver of §4.2."""

    horizon: float | None = None      # t_f [s]
    case: str | None = None
    method: str = "exact"             # exact | collocation | qp
    force_limit: float | None = None  # [N], qp only
    output_limits: Mapping[str, float] | None = None
    nodes: int | None = None          # collocation / QP intervals; None: from the horizon

    def __post_init__(self):
        _one_of(self.method, MANEUVER_METHODS, "maneuver.method")


@dataclass(frozen=True, kw_only=True)
class Symmetry:
    """A mirror plane ``axis = at`` for the search's mirror-image skipping."""

    axis: str
    at: float


@dataclass(frozen=True, kw_only=True)
class SearchSettings:
    """``[search]``: the placement search."""

    modes: tuple[int, ...] = (3,)
    actuators: tuple[int, ...] = (1,)
    candidates: str | tuple[str, ...] = "members"
    max_length: float | None = None
    sections: tuple[str, ...] | None = None
    positions: int = 99
    top: int = 10
    case: str | None = None
    exhaustive_limit: int = 5_000_000
    seed: int = 0
    chunk_size: int = 1 << 20
    symmetry: Symmetry | None = None
    method: str = "auto"              # auto | exhaustive | branch_and_bound | local
    merge_equivalent: bool = False
    objective: str = "score"          # score = |ln λ| + ln κ | kappa
    time_limit: float | None = None   # [s] per group (branch and bound)
    exclude: tuple[str, ...] = ()     # candidate names never used
    require: tuple[str, ...] = ()     # candidates every set contains
    force_limit: float | None = None  # [N] per actuator, on the control stage's peak forces
    scheduler: str | None = None      # Dask scheduler address for the exhaustive route
    workers: int = 1                  # local Dask worker processes (1: in-process)

    def __post_init__(self):
        _one_of(self.method, SEARCH_METHODS, "search.method")
        _one_of(self.objective, SEARCH_OBJECTIVES, "search.objective")

    @property
    def candidates_kind(self) -> str:
        return self.candidates if isinstance(self.candidates, str) else "list"


@dataclass(frozen=True, eq=False, kw_only=True)
class Study:
    """Everything one configuration describes: a model, actuators, cases and settings.

    Build it with :func:`load_study` (a TOML file), :func:`study_from_dict` (the
    same tables in Python), or directly.  Modes are computed once, on first use,
    for the largest count any stage asks for (:meth:`modes_upto`).
    """

    model: StructureModel
    actuators: Mapping[str, act.Actuator] = field(default_factory=dict)
    cases: tuple[Case, ...] = ()
    control: ControlSettings = ControlSettings()
    search: SearchSettings | None = None
    maneuver: ManeuverSettings | None = None
    verification: VerificationSettings | None = None
    title: str = ""
    path: Path = Path("study")
    mode_count: int = 6
    sign_dofs: tuple[str, ...] | None = None

    @property
    def name(self) -> str:
        """The file name errors are reported against."""
        return self.path.name

    @cached_property
    def _mode_cache(self) -> dict:
        return {}

    @property
    def modes(self) -> Modes:
        """The first ``mode_count`` modes (computed once)."""
        return self.modes_upto(self.mode_count).head(self.mode_count)

    def modes_upto(self, count: int, field: str = "modes.count") -> Modes:
        """At least ``count`` modes (at most the model's DOFs), computed once and kept, so
        the stages share one solution.

        A request for more modes than computed so far solves the eigenproblem
        again for the larger count and keeps that; callers that need exactly
        ``count`` modes check ``.count``.
        """
        cache = self._mode_cache
        cap = self.model.max_modes
        count = min(count, cap) if cap is not None else count
        best = cache.get("modes")
        if best is not None and best.count >= count:
            return best
        modes = self.compute_modes(max(count, self.mode_count) if cap is None else
                                   min(max(count, self.mode_count), cap), field)
        cache["modes"] = modes
        return modes

    def compute_modes(self, count: int, field: str = "modes.count") -> Modes:
        """Solve for exactly ``count`` modes (not cached)."""
        try:
            return modal_analysis(self.model, count, self.sign_dofs, field=field)
        except InputError as err:
            raise err.with_file(self.name) from None

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise InputError("--case", f"unknown case {name!r} (cases: {', '.join(c.name for c in self.cases) or 'none'})",
                         file=self.name)

    def actuator_list(self, names) -> list[act.Actuator]:
        return [self.actuators[n] for n in names]


# -- loading ---------------------------------------------------------------------------
def load_study(path: str | Path) -> Study:
    """Read and validate a configuration file.

    Parameters
    ----------
    path : str or Path
        A TOML file in the format of ``docs/config.md``.

    Returns
    -------
    Study

    Raises
    ------
    InputError
        Naming the file and the field of the first problem found.
    """
    path = Path(path)
    label = path.name or str(path) or "(empty path)"
    try:
        if not path.is_file():
            raise InputError(None, "configuration file not found", file=str(path) or "(empty path)")
        text = path.read_bytes()
    except OSError as err:
        raise InputError(None, f"cannot read the configuration file ({err.strerror or err})",
                         file=label if len(label) < 120 else label[:117] + "...") from None
    try:
        raw = tomllib.loads(text.decode("utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(None, f"malformed TOML: {err}", file=label) from None
    except UnicodeDecodeError:
        raise InputError(None, "not a UTF-8 text file", file=label) from None
    except RecursionError:
        raise InputError(None, "malformed TOML: nested too deeply", file=label) from None
    return study_from_dict(raw, path)


def study_from_dict(raw: Mapping[str, Any], path: str | Path = "study") -> Study:
    """Build a :class:`Study` from the tables of a configuration (as :func:`tomllib.loads` gives them).

    ``path`` names the study in messages; relative file names of a
    ``matrices`` model are resolved against its folder.
    """
    path = Path(path)
    try:
        return _build(dict(raw), path)
    except InputError as err:
        raise err.with_file(path.name) from None
    except RecursionError:
        raise InputError(None, "a value is nested too deeply", file=path.name) from None


def _build(raw: dict, path: Path) -> Study:
    top = Table(raw, "")
    title = top.get("title", "str", "")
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

    modes_t = top.table("modes", None)
    count = sign_dofs = None
    if modes_t is not None:
        count = modes_t.get("count", "posint", None)
        sd = modes_t.get("sign_dofs", "strings", None)
        sign_dofs = tuple(sd) if sd is not None else None
        modes_t.finish()
        if sign_dofs is not None and model.has_dofs:
            for i, ref in enumerate(sign_dofs):
                model.full_dof(ref.lstrip("+-"), f"modes.sign_dofs[{i}]")

    actuators = _actuators(top.table("actuators", None), model)
    ct = top.table("control", None)
    control, _ = _control(ct, model, ControlSettings())
    if ct is not None:
        ct.finish(set(CONTROL_KEYS))
    cases = _cases(top.get("cases", "list", []), actuators, control, model)
    names = {c.name for c in cases}
    search = _search(top.table("search", None), model, names)
    maneuver = _maneuver(top.table("maneuver", None), model, names)
    verification = _verification(top.table("verification", None), model, names)
    top.finish()

    needed = [count or 0] + [c.modes for c in cases]
    if search is not None:
        needed += list(search.modes)
    if verification is not None and verification.modes is not None:
        needed.append(verification.modes)
    mode_count = max(needed) or 6
    if model.max_modes is not None:
        mode_count = min(mode_count, model.max_modes)
    return Study(path=path, title=title, model=model, mode_count=mode_count, sign_dofs=sign_dofs,
                 actuators=actuators, control=control, cases=tuple(cases), search=search, maneuver=maneuver,
                 verification=verification)


# -- frames -----------------------------------------------------------------
def _frame(kind: str, top: Table, title: str) -> FEModel:
    dim = 2 if kind == "frame2d" else 3
    materials = {}
    mats = top.table("materials")
    for name in mats.data:
        t = Table(mats.get(name, "table"), f"materials.{name}")
        E = t.get("E", "positive")
        rho = t.get("density", "positive")
        G = t.get("G", "positive", None)
        nu = t.get("nu", "number", None)
        if G is None and nu is not None:
            if not -1 < nu < 0.5:
                raise InputError(t.field("nu"), f"Poisson's ratio must lie in (-1, 0.5), got {nu}")
            G = E / (2 * (1 + nu))
        t.finish()
        materials[name] = (E, rho, G)
    mats.finish()

    sections = {}
    secs = top.table("sections")
    for name in secs.data:
        t = Table(secs.get(name, "table"), f"sections.{name}")
        mat = t.get("material", "str")
        if mat not in materials:
            raise InputError(t.field("material"), f"unknown material {mat!r}")
        E, rho, G = materials[mat]
        d = t.get("diameter", "positive", None)
        circle = {} if d is None else {"area": np.pi * d**2 / 4, "Iz": np.pi * d**4 / 64,
                                        "Iy": np.pi * d**4 / 64, "J": np.pi * d**4 / 32}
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
        t.finish()
        sections[name] = Section(E=E, density=rho, area=area, Iz=Iz, Iy=Iy, J=J, G=G or 0.0, orientation=orient)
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
        t.finish()
        masses.append(PointMass(node, m, tuple(inertia)))

    bodies = []
    for i, rb in enumerate(top.get("rigid_bodies", "list", [])):
        t = Table(rb, f"rigid_bodies[{i}]")
        master = mesh.node_id(t.get("master", "any"), t.field("master"))
        slaves = [mesh.node_id(r, f"rigid_bodies[{i}].nodes[{j}]") for j, r in enumerate(t.get("nodes", "list"))]
        t.finish()
        bodies.append(RigidBody(master, tuple(slaves)))
    return build_frame(kind, mesh, sections, supports, masses, bodies, title=title)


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


# -- actuators, control, cases -------------------------------------------------
def _actuators(t: Table | None, model) -> dict[str, act.Actuator]:
    out: dict[str, act.Actuator] = {}
    if t is None:
        return out
    for name in t.data:
        a = Table(t.get(name, "table"), f"actuators.{name}")
        if not model.has_dofs:          # the analytic beam: actuators at positions x
            out[name] = act.beam_position(model, name, a.get("position", "any"), a.field("position"))
        elif a.has("between"):
            pair = a.get("between", "list")
            if len(pair) != 2:
                raise InputError(a.field("between"), f"must name two nodes, got {pair!r}")
            if model.mesh is None:
                raise InputError(a.field("between"), f"a {model.kind} model has no nodes; use vector = {{...}}")
            out[name] = act.between(model, name, pair[0], pair[1], a.field("between"))
        elif a.has("node"):
            if model.mesh is None:
                raise InputError(a.field("node"), f"a {model.kind} model has no nodes; use vector = {{...}}")
            out[name] = act.point_force(model, name, a.get("node", "any"), a.get("direction", "list"), a.path)
        elif a.has("vector"):
            out[name] = act.dof_vector(model, name, a.get("vector", "table"), a.field("vector"))
        else:
            raise InputError(a.path, "give one of: between = [n1, n2], node = n with direction = [...], "
                                     "vector = {dof = weight}, position = x (ss_beam)")
        a.finish()
    t.finish()
    return out


_WEIGHT_KEYS = ("weights", "Qd", "Qv", "R")
_DAMPING_KEYS = ("damping_ratio", "rayleigh")
CONTROL_KEYS = frozenset(_WEIGHT_KEYS + _DAMPING_KEYS + ("outputs", "t_end"))


def _control(t: Table | None, model, base: ControlSettings) -> tuple[ControlSettings, set[str]]:
    """Control keys of table ``t`` over ``base``: a weight form or a damping form given
    replaces the base's whole form; ``outputs`` and ``t_end`` replace one by one."""
    if t is None:
        return base, set()
    given = {k for k in t.data if k in CONTROL_KEYS}
    explicit = [k for k in ("Qd", "Qv", "R") if k in given]
    if "weights" in given and explicit:
        raise InputError(t.field(explicit[0]), "give either weights = {...} (energy form) or Qd, Qv, R, not both")
    if explicit and len(explicit) != 3:
        missing = [k for k in ("Qd", "Qv", "R") if k not in given]
        raise InputError(t.field(missing[0]), "explicit weights need all of Qd, Qv and R")
    if "damping_ratio" in given and "rayleigh" in given:
        raise InputError(t.field("rayleigh"), "give either damping_ratio or rayleigh, not both")
    new: dict[str, Any] = {}
    if given & set(_WEIGHT_KEYS):
        new.update(weights=Weights(), Qd=None, Qv=None, R=None)
        if "weights" in given:
            w = t.table("weights")
            new["weights"] = Weights(**{k: w.get(k, "nonnegative", d) for k, d in _defaults(Weights).items()})
            w.finish()
            if new["weights"].effort <= 0:
                raise InputError(w.field("effort"), "must be positive (R must be positive definite)")
        for key in explicit:
            vals = t.get(key, "numbers")
            if key == "R" and min(vals, default=1.0) <= 0:
                raise InputError(t.field(key), f"R must be positive (one value per mode), got {vals}")
            if key != "R" and min(vals, default=0.0) < 0:
                raise InputError(t.field(key), f"{key} must not be negative, got {vals}")
            new[key] = tuple(vals)
    if given & set(_DAMPING_KEYS):
        new.update(damping_ratio=None, rayleigh=None)
        if "damping_ratio" in given:
            v = t.get("damping_ratio", "any")
            if isinstance(v, list):
                vals = check(v, "numbers", t.field("damping_ratio"))
                if min(vals, default=0.0) < 0:
                    raise InputError(t.field("damping_ratio"), f"damping ratios must not be negative, got {vals}")
                new["damping_ratio"] = tuple(vals)
            else:
                new["damping_ratio"] = check(v, "nonnegative", t.field("damping_ratio"))
        if "rayleigh" in given:
            r = t.table("rayleigh")
            new["rayleigh"] = Rayleigh(**{k: r.get(k, "nonnegative", d) for k, d in _defaults(Rayleigh).items()})
            r.finish()
    if "outputs" in given:
        refs = t.get("outputs", "strings")
        if refs and not model.has_dofs:
            raise InputError(t.field("outputs"), f"an {model.kind} model has no DOFs to output")
        for i, ref in enumerate(refs):
            model.full_dof(ref, f"{t.field('outputs')}[{i}]")
        new["outputs"] = tuple(refs)
    if "t_end" in given:
        new["t_end"] = t.get("t_end", "positive")
    return replace(base, **new), given


def _dof_values(t: Table, key: str, model, free_only: bool = False) -> dict[str, float] | None:
    """A table ``{dof = number}`` with every DOF checked against the model."""
    d = t.get(key, "table", None)
    if d is None:
        return None
    if not model.has_dofs:
        raise InputError(t.field(key), f"an {model.kind} model has no DOFs: give modal values instead")
    owned = set(model.dof_owner.tolist()) if free_only else None
    out = {}
    for ref, val in d.items():
        where = f"{t.field(key)}.{ref}"
        j = model.full_dof(ref, where)
        out[ref] = check(val, "number", where)
        if owned is not None and j not in owned:
            raise InputError(where, "this DOF is supported or follows a rigid body: "
                                    "give the initial state on free (master) DOFs")
    return out


def _dof_list(t: Table, key: str, model) -> tuple[str, ...]:
    refs = t.get(key, "strings", [])
    if refs and not model.has_dofs:
        raise InputError(t.field(key), f"an {model.kind} model has no DOFs")
    for i, ref in enumerate(refs):
        model.full_dof(ref, f"{t.field(key)}[{i}]")
    return tuple(refs)


CASE_KEYS = frozenset({"name", "actuators", "modes", "initial_modal", "initial_modal_velocity",
                       "initial_displacement", "initial_velocity", "sensors", "horizon"}) | CONTROL_KEYS


def _cases(items: list, actuators: dict, control: ControlSettings, model) -> list[Case]:
    cases: list[Case] = []
    for i, c in enumerate(items):
        t = Table(c, f"cases[{i}]")
        name = t.get("name", "str")
        if name in {x.name for x in cases}:
            raise InputError(t.field("name"), f"duplicate case name {name!r}")
        names = t.get("actuators", "strings")
        for j, a in enumerate(names):
            if a not in actuators:
                raise InputError(f"cases[{i}].actuators[{j}]", f"unknown actuator {a!r} "
                                 f"(actuators: {', '.join(actuators) or 'none'})")
        if len(set(names)) != len(names):
            raise InputError(t.field("actuators"), "an actuator is listed twice")
        n_m = t.get("modes", "posint")
        merged, own = _control(t, model, control)
        for key in ("Qd", "Qv", "R", "damping_ratio"):
            v = getattr(merged, key)
            if isinstance(v, tuple) and len(v) < n_m:
                where = t.field(key) if key in own else f"control.{key}"
                raise InputError(where, f"needs one value per mode: {len(v)} given, case {name!r} has {n_m} modes")
        modal = {}
        for key in ("initial_modal", "initial_modal_velocity"):
            if t.has(key):
                vals = t.get(key, "numbers")
                if len(vals) != n_m:
                    raise InputError(t.field(key), f"needs {n_m} values (one per mode of the case), got {len(vals)}")
                modal[key] = tuple(vals)
        if t.has("initial_modal") and t.has("initial_displacement"):
            raise InputError(t.field("initial_displacement"), "give either initial_modal or initial_displacement")
        if t.has("initial_modal_velocity") and t.has("initial_velocity"):
            raise InputError(t.field("initial_velocity"), "give either initial_modal_velocity or initial_velocity")
        init_q = _dof_values(t, "initial_displacement", model, free_only=True)
        init_v = _dof_values(t, "initial_velocity", model, free_only=True)
        sensors = None
        st = t.table("sensors", None)
        if st is not None:
            if not model.has_dofs:
                raise InputError(t.field("sensors"), f"an {model.kind} model has no DOFs to place sensors on")
            sensors = Sensors(position=_dof_list(st, "position", model), velocity=_dof_list(st, "velocity", model))
            st.finish()
        horizon = t.get("horizon", "positive", None)
        t.finish(CASE_KEYS)
        cases.append(Case(name=name, actuators=tuple(names), modes=n_m, control=merged, initial_displacement=init_q,
                          initial_velocity=init_v, sensors=sensors, horizon=horizon, field=t.path, **modal))
    return cases


# -- stage sections --------------------------------------------------------------------
def _case_ref(t: Table, cases: set[str]) -> str | None:
    name = t.get("case", "str", None)
    if name is not None and name not in cases:
        raise InputError(t.field("case"), f"unknown case {name!r}")
    return name


def _int_list(t: Table, key: str, default: int) -> tuple[int, ...]:
    v = t.get(key, "any", default)
    vals = v if isinstance(v, list) else [v]
    if not vals:
        raise InputError(t.field(key), "must be a positive integer or a non-empty list of them")
    for x in vals:
        check(x, "posint", t.field(key))
    return tuple(sorted(set(vals)))


def _defaults(cls) -> dict:
    """The field defaults of a settings class: the one place each default is written."""
    from dataclasses import MISSING, fields
    return {f.name: f.default for f in fields(cls) if f.default is not MISSING}


def _search(t: Table | None, model, cases: set[str]) -> SearchSettings | None:
    if t is None:
        return None
    D = _defaults(SearchSettings)
    cand = t.get("candidates", "any", D["candidates"])
    if isinstance(cand, list):
        cand = tuple(check(cand, "strings", t.field("candidates")))
    elif not isinstance(cand, str):
        raise InputError(t.field("candidates"), "must be a kind or a list of actuator names")
    elif cand not in CANDIDATE_KINDS:
        raise InputError(t.field("candidates"), f"unknown candidates {cand!r} (members, node_pairs, keypoint_pairs, "
                                                "positions, or a list of actuator names)")
    kind = cand if isinstance(cand, str) else "list"
    for key, kinds in (("max_length", ("members", "node_pairs", "keypoint_pairs")), ("sections", ("members",)),
                       ("positions", ("positions",))):
        if t.has(key) and kind not in kinds:
            raise InputError(t.field(key), f"applies to candidates = {' or '.join(kinds)}, not {kind!r}")
    if kind == "positions" and model.has_dofs:
        raise InputError(t.field("candidates"), "positions are candidates of an ss_beam model only")
    if kind in ("members", "node_pairs", "keypoint_pairs") and model.mesh is None:
        raise InputError(t.field("candidates"), f"{kind} needs a model with nodes (frame2d, frame3d, "
                                                "or matrices with nodes = ...)")
    sections = t.get("sections", "strings", None)
    symmetry = None
    sym = t.get("symmetry", "any", None)
    if sym is not None:
        axes = ("x", "y", "z")
        if not isinstance(sym, dict) or set(sym) != {"axis", "at"} or sym["axis"] not in axes \
                or isinstance(sym["at"], bool) or not isinstance(sym["at"], (int, float)):
            raise InputError(t.field("symmetry"), 'must be a table { axis = "x" | "y" | "z", at = coordinate }')
        if model.mesh is not None and axes.index(sym["axis"]) >= model.mesh.dim:
            raise InputError(t.field("symmetry"), f"a {model.kind} model has no {sym['axis']} axis")
        symmetry = Symmetry(axis=sym["axis"], at=float(sym["at"]))
    merge = t.get("merge_equivalent", "any", D["merge_equivalent"])
    if not isinstance(merge, bool):
        raise InputError(t.field("merge_equivalent"), "must be true or false")
    method = t.get("method", "str", D["method"])
    method = SEARCH_METHOD_ALIASES.get(method, method)
    exclude = tuple(t.get("exclude", "strings", []))
    require = tuple(t.get("require", "strings", []))
    for key, names in (("exclude", exclude), ("require", require)):
        if len(set(names)) != len(names):
            raise InputError(t.field(key), "a candidate is listed twice")
    both = sorted(set(exclude) & set(require))
    if both:
        raise InputError(t.field("require"), f"{both[0]!r} is both required and excluded")
    n_a_values = _int_list(t, "actuators", D["actuators"][0])
    if require and len(require) > min(n_a_values):
        raise InputError(t.field("require"), f"{len(require)} required candidates, but a group has only "
                                             f"n_a = {min(n_a_values)} actuators")
    scheduler = t.get("scheduler", "str", None)
    if scheduler is not None and "://" not in scheduler:
        raise InputError(t.field("scheduler"), f"must be an address like tcp://host:8786, got {scheduler!r}")
    positions = t.get("positions", "posint", D["positions"])
    if positions > MAX_CANDIDATES:
        raise InputError(t.field("positions"), f"{positions:,} positions exceed the limit of {MAX_CANDIDATES:,} "
                                               "candidates (their participation alone would take "
                                               f"{positions * 8 * 8 / 2**30:.2g} GiB per 8 modes)")
    out = SearchSettings(
        modes=_int_list(t, "modes", D["modes"][0]), actuators=n_a_values, candidates=cand,
        max_length=t.get("max_length", "positive", None),
        sections=tuple(sections) if sections is not None else None,
        positions=positions, top=t.get("top", "posint", D["top"]), case=_case_ref(t, cases),
        exhaustive_limit=t.get("exhaustive_limit", "posint", D["exhaustive_limit"]), seed=t.get("seed", "int", D["seed"]),
        chunk_size=t.get("chunk_size", "posint", D["chunk_size"]), symmetry=symmetry, method=method, merge_equivalent=merge,
        objective=t.get("objective", "str", D["objective"]), time_limit=t.get("time_limit", "positive", None),
        exclude=exclude, require=require, force_limit=t.get("force_limit", "positive", None), scheduler=scheduler,
        workers=t.get("workers", "posint", D["workers"]))
    t.finish()
    return out


def _maneuver(t: Table | None, model, cases: set[str]) -> ManeuverSettings | None:
    if t is None:
        return None
    limits = None
    if t.has("output_limits"):
        lt = t.table("output_limits")
        if lt.data and not model.has_dofs:
            raise InputError(t.field("output_limits"), f"an {model.kind} model has no DOFs to bound")
        limits = {}
        for ref in lt.data:
            limits[ref] = lt.get(ref, "positive")
            model.full_dof(ref, lt.field(ref))
    out = ManeuverSettings(horizon=t.get("horizon", "positive", None), case=_case_ref(t, cases),
                           method=t.get("method", "str", _defaults(ManeuverSettings)["method"]),
                           force_limit=t.get("force_limit", "positive", None), output_limits=limits,
                           nodes=t.get("nodes", "posint", None))
    t.finish()
    return out


def _verification(t: Table | None, model, cases: set[str]) -> VerificationSettings | None:
    if t is None:
        return None
    V = _defaults(VerificationSettings)
    alpha = t.get("hht_alpha", "number", V["hht_alpha"])
    if not -1 / 3 <= alpha <= 0:
        raise InputError(t.field("hht_alpha"), f"must lie in [-1/3, 0], got {alpha}")
    ls = t.get("load_step", "any", None)
    if isinstance(ls, list):        # a schedule [[h, until], ...] (Appendix C.4)
        pairs = []
        for i, item in enumerate(ls):
            pair = check(item, "numbers", f"{t.field('load_step')}[{i}]")
            if len(pair) != 2 or pair[0] <= 0:
                raise InputError(f"{t.field('load_step')}[{i}]", "must be [step, until] with step > 0")
            pairs.append((pair[0], pair[1]))
        ls = tuple(pairs)
    elif ls is not None:
        ls = check(ls, "positive", t.field("load_step"))
    out = VerificationSettings(modes=t.get("modes", "posint", None), case=_case_ref(t, cases),
                               method=t.get("method", "str", V["method"]),
                               dt=t.get("dt", "positive", V["dt"]), t_end=t.get("t_end", "positive", None),
                               load_step=ls, hht_alpha=alpha,
                               initial_loads=_dof_values(t, "initial_loads", model) if model.has_dofs or
                               t.has("initial_loads") else None,
                               outputs=_dof_list(t, "outputs", model))
    t.finish()
    return out
