"""TOML configuration -> a :class:`Study` (model, actuators, cases, settings).

The format is the interface spec (``docs/config.md`` documents every key).
Every problem with the input raises :class:`~cmsoc.errors.InputError` naming
the file and the field, e.g. ``frame.toml: lines[2].divisions: must be a
positive integer``.  Unknown keys and sections are errors too, so a typo
never passes silently.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any

import numpy as np

from . import actuators as act
from .errors import InputError
from .modal import Modes, modal_analysis
from .model.base import FEModel
from .model.beam import SimplySupportedBeam
from .model.frame import PointMass, RigidBody, Section, Support, build_frame, element_module
from .model.lumped import build_lumped
from .model.matrices import build_matrices
from .model.mesh import LineSpec, mesh_lines

MODEL_TYPES = ("frame2d", "frame3d", "lumped", "matrices", "ss_beam")
CONTROL_KEYS = {"weights", "Qd", "Qv", "R", "damping_ratio", "rayleigh", "outputs", "t_end"}
CASE_KEYS = {"name", "actuators", "modes", "initial_modal", "initial_modal_velocity", "initial_displacement",
             "initial_velocity", "sensors", "horizon"} | CONTROL_KEYS
SEARCH_KEYS = {"modes", "actuators", "candidates", "max_length", "positions", "top", "case", "sections",
               "exhaustive_limit", "seed", "chunk_size", "symmetry", "method", "merge_equivalent"}
MANEUVER_KEYS = {"horizon", "case", "method", "force_limit", "output_limits", "nodes"}
VERIFICATION_KEYS = {"modes", "method", "dt", "t_end", "case", "load_step", "hht_alpha", "initial_loads", "outputs"}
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
        return isinstance(x, (int, float)) and not isinstance(x, bool) and np.isfinite(x)
    if kind == "any":
        return v
    if kind == "str":
        if not isinstance(v, str) or not v:
            raise InputError(where, f"must be a non-empty string, got {v!r}")
        return v
    if kind in ("number", "positive", "nonnegative"):
        if not num(v):
            raise InputError(where, f"must be a number, got {v!r}")
        if kind == "positive" and not v > 0:
            raise InputError(where, f"must be positive, got {v!r}")
        if kind == "nonnegative" and v < 0:
            raise InputError(where, f"must not be negative, got {v!r}")
        return float(v)
    if kind in ("int", "posint"):
        if not isinstance(v, int) or isinstance(v, bool):
            raise InputError(where, f"must be an integer, got {v!r}")
        if kind == "posint" and v < 1:
            raise InputError(where, f"must be a positive integer, got {v!r}")
        return v
    if kind == "numbers":
        if not isinstance(v, list) or not all(num(x) for x in v):
            raise InputError(where, f"must be a list of numbers, got {v!r}")
        return [float(x) for x in v]
    if kind == "strings":
        if not isinstance(v, list) or not all(isinstance(x, str) for x in v):
            raise InputError(where, f"must be a list of strings, got {v!r}")
        return v
    if kind == "list":
        if not isinstance(v, list):
            raise InputError(where, f"must be a list, got {v!r}")
        return v
    if kind == "table":
        if not isinstance(v, dict):
            raise InputError(where, f"must be a table, got {v!r}")
        return v
    raise AssertionError(kind)


@dataclass(frozen=True)
class Case:
    """One [[cases]] entry: an actuator set, n_m, initial state, control overrides."""

    name: str
    actuators: tuple[str, ...]
    modes: int
    control: dict = field(default_factory=dict)      # [control] merged with the case's overrides
    initial_modal: tuple[float, ...] | None = None
    initial_modal_velocity: tuple[float, ...] | None = None
    initial_displacement: dict | None = None
    initial_velocity: dict | None = None
    sensors: dict | None = None
    horizon: float | None = None


@dataclass(frozen=True, eq=False)
class Study:
    """Everything one configuration file describes."""

    path: Path
    title: str
    model: FEModel | SimplySupportedBeam
    mode_count: int
    sign_dofs: tuple[str, ...] | None
    actuators: dict[str, act.Actuator]
    control: dict
    cases: tuple[Case, ...]
    search: dict | None = None
    maneuver: dict | None = None
    verification: dict | None = None

    @cached_property
    def modes(self) -> Modes:
        return self.compute_modes(self.mode_count)

    def compute_modes(self, count: int, field: str = "modes.count") -> Modes:
        try:
            return modal_analysis(self.model, count, self.sign_dofs, field=field)
        except InputError as err:
            raise err.with_file(self.path.name) from None

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise InputError("--case", f"unknown case {name!r} (cases: {', '.join(c.name for c in self.cases) or 'none'})",
                         file=self.path.name)

    def actuator_list(self, names) -> list[act.Actuator]:
        return [self.actuators[n] for n in names]


def load_study(path: str | Path) -> Study:
    """Read and validate a configuration file."""
    path = Path(path)
    name = path.name
    if not path.is_file():
        raise InputError(None, "configuration file not found", file=str(path))
    try:
        raw = tomllib.loads(path.read_text(encoding="utf-8"))
    except tomllib.TOMLDecodeError as err:
        raise InputError(None, f"malformed TOML: {err}", file=name) from None
    except UnicodeDecodeError:
        raise InputError(None, "not a UTF-8 text file", file=name) from None
    try:
        return _build(raw, path)
    except InputError as err:
        raise err.with_file(name) from None


def _build(raw: dict, path: Path) -> Study:
    top = Table(raw, "")
    title = top.get("title", "str", "")
    mt = top.table("model")
    kind = mt.get("type", "str")
    if kind not in MODEL_TYPES:
        raise InputError("model.type", f"unknown model type {kind!r} (one of: {', '.join(MODEL_TYPES)})")
    if kind in ("frame2d", "frame3d"):
        model = _frame(kind, top, title)
        mt.finish()
    elif kind == "lumped":
        model = build_lumped(mt.get("mass", "list"), mt.get("stiffness", "list"), mt.get("damping", "list", None),
                             mt.get("dofs", "strings", None), title=title)
        mt.finish()
    elif kind == "matrices":
        base = path.parent
        rel = lambda key: (base / mt.get(key, "str")) if mt.has(key) else None
        model = build_matrices(rel("mass"), rel("stiffness"), rel("dofs"), rel("damping"), title=title)
        mt.finish()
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
        if sign_dofs is not None and isinstance(model, FEModel):
            for i, ref in enumerate(sign_dofs):
                model.full_dof(ref.lstrip("+-"), f"modes.sign_dofs[{i}]")

    actuators = _actuators(top.table("actuators", None), model)
    control = _control(top.table("control", None), model, "control")
    cases = _cases(top.get("cases", "list", []), actuators, control, model)
    search = _section(top, "search", SEARCH_KEYS)
    maneuver = _section(top, "maneuver", MANEUVER_KEYS)
    verification = _section(top, "verification", VERIFICATION_KEYS)
    if maneuver:
        _check_maneuver(maneuver, model)
    if verification:
        _check_verification(verification, model)
    for sec, key in ((maneuver, "maneuver"), (search, "search"), (verification, "verification")):
        if sec and "case" in sec:
            check(sec["case"], "str", f"{key}.case")
            if sec["case"] not in {c.name for c in cases}:
                raise InputError(f"{key}.case", f"unknown case {sec['case']!r}")
    top.finish()

    needed = [count or 0] + [c.modes for c in cases]
    if search is not None:
        m = search.get("modes", 3)
        needed += [v for v in (m if isinstance(m, list) else [m]) if isinstance(v, int) and not isinstance(v, bool)]
    if verification and isinstance(verification.get("modes"), int):
        needed.append(verification["modes"])
    mode_count = max(needed) or 6
    if isinstance(model, FEModel):
        mode_count = min(mode_count, model.n_dof)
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

    kps = top.table("keypoints")
    keypoints = {}
    for name in kps.data:
        xyz = kps.get(name, "numbers")
        if len(xyz) != dim:
            raise InputError(kps.field(name), f"a {kind} keypoint has {dim} coordinates, got {len(xyz)}")
        keypoints[name] = np.array(xyz)
    kps.finish()
    names = list(keypoints)
    pts = np.array([keypoints[n] for n in names])
    size = max(float(np.ptp(pts, axis=0).max()), 1e-300) if len(pts) else 1.0
    for i in range(len(pts)):
        close = np.flatnonzero(np.linalg.norm(pts[i + 1:] - pts[i], axis=1) <= 1e-9 * size)
        if close.size:
            raise InputError(f"keypoints.{names[i + 1 + close[0]]}", f"coincides with keypoint {names[i]!r}")

    specs, seen = [], {}
    for i, ln in enumerate(top.get("lines", "list")):
        t = Table(ln, f"lines[{i}]")
        a, b = t.get("from", "str"), t.get("to", "str")
        sec = t.get("section", "str")
        if sec not in sections:
            raise InputError(t.field("section"), f"unknown section {sec!r}")
        div = t.get("divisions", "any", 1)
        if isinstance(div, bool) or not isinstance(div, int) or div < 1:
            raise InputError(t.field("divisions"), f"must be a positive integer, got {div!r}")
        t.finish()
        pair = frozenset((a, b))
        if pair in seen and len(pair) == 2:
            raise InputError(f"lines[{i}]", f"duplicate line {a}–{b} (same as lines[{seen[pair]}])")
        seen[pair] = i
        specs.append(LineSpec(a, b, sec, div))
    mesh = mesh_lines(keypoints, specs)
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


# -- actuators, control, cases -------------------------------------------------
def _actuators(t: Table | None, model) -> dict[str, act.Actuator]:
    out: dict[str, act.Actuator] = {}
    if t is None:
        return out
    for name in t.data:
        a = Table(t.get(name, "table"), f"actuators.{name}")
        if isinstance(model, SimplySupportedBeam):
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


def _control(t: Table | None, model, path: str) -> dict:
    if t is None:
        return {}
    out = {}
    for key in t.data:
        if key not in CONTROL_KEYS:
            continue
        out[key] = _control_value(key, t.get(key, "any"), model, t.field(key))
    t.finish(CONTROL_KEYS)
    _check_weight_form(out, path)
    return out


def _check_weight_form(table: dict, path: str) -> None:
    """Weights are either the energy form (2.8) or explicit Qd, Qv, R — not both, and not half."""
    explicit = [k for k in ("Qd", "Qv", "R") if k in table]
    if "weights" in table and explicit:
        raise InputError(f"{path}.{explicit[0]}", "give either weights = {...} (energy form) or Qd, Qv, R, not both")
    if explicit and len(explicit) != 3:
        missing = [k for k in ("Qd", "Qv", "R") if k not in table]
        raise InputError(f"{path}.{missing[0]}", "explicit weights need all of Qd, Qv and R")
    if "damping_ratio" in table and "rayleigh" in table:
        raise InputError(f"{path}.rayleigh", "give either damping_ratio or rayleigh, not both")


def _control_value(key: str, v, model, where: str):
    if key == "weights":
        w = Table(v, where)
        out = {k: w.get(k, "nonnegative", d) for k, d in (("potential", 1.0), ("kinetic", 1.0), ("effort", 1.0))}
        w.finish()
        if out["effort"] <= 0:
            raise InputError(f"{where}.effort", "must be positive (R must be positive definite)")
        return out
    if key in ("Qd", "Qv", "R"):
        vals = check(v, "numbers", where)
        if key == "R" and min(vals, default=1.0) <= 0:
            raise InputError(where, f"R must be positive (one value per mode), got {vals}")
        if key != "R" and min(vals, default=0.0) < 0:
            raise InputError(where, f"{key} must not be negative, got {vals}")
        return vals
    if key == "damping_ratio":
        if isinstance(v, list):
            vals = check(v, "numbers", where)
            if min(vals, default=0.0) < 0:
                raise InputError(where, f"damping ratios must not be negative, got {vals}")
            return vals
        return check(v, "nonnegative", where)
    if key == "rayleigh":
        r = Table(v, where)
        out = {"alpha": r.get("alpha", "nonnegative", 0.0), "beta": r.get("beta", "nonnegative", 0.0)}
        r.finish()
        return out
    if key == "outputs":
        refs = check(v, "strings", where)
        if refs and not isinstance(model, FEModel):
            raise InputError(where, f"an {model.kind} model has no DOFs to output")
        for i, ref in enumerate(refs):
            model.full_dof(ref, f"{where}[{i}]")
        return refs
    if key == "t_end":
        return check(v, "positive", where)
    raise AssertionError(key)


def _cases(items: list, actuators: dict, control: dict, model) -> list[Case]:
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
        own = {key: _control_value(key, t.get(key, "any"), model, t.field(key)) for key in CONTROL_KEYS & set(t.data)}
        _check_weight_form(own, t.path)
        merged = dict(control)
        for group in (("weights", "Qd", "Qv", "R"), ("damping_ratio", "rayleigh")):
            if set(group) & set(own):                    # the case's own form replaces [control]'s
                for key in group:
                    merged.pop(key, None)
        merged.update(own)
        for key in ("Qd", "Qv", "R", "damping_ratio"):
            v = merged.get(key)
            if isinstance(v, list) and len(v) < n_m:
                where = t.field(key) if key in own else f"control.{key}"
                raise InputError(where, f"needs one value per mode: {len(v)} given, case {name!r} has {n_m} modes")
        for key in ("initial_modal", "initial_modal_velocity"):
            if t.has(key) and len(check(t.data[key], "numbers", t.field(key))) != n_m:
                raise InputError(t.field(key), f"needs {n_m} values (one per mode of the case), got "
                                               f"{len(t.data[key])}")
        if t.has("initial_modal") and t.has("initial_displacement"):
            raise InputError(t.field("initial_displacement"), "give either initial_modal or initial_displacement")
        if t.has("initial_modal_velocity") and t.has("initial_velocity"):
            raise InputError(t.field("initial_velocity"), "give either initial_modal_velocity or initial_velocity")
        tup = lambda key: tuple(t.get(key, "numbers")) if t.has(key) else None
        init_q = t.get("initial_displacement", "table", None)
        init_v = t.get("initial_velocity", "table", None)
        for key, d in (("initial_displacement", init_q), ("initial_velocity", init_v)):
            if d is not None and not isinstance(model, FEModel):
                raise InputError(t.field(key), f"an {model.kind} model has no DOFs: give initial_modal instead")
            if d is not None:
                owned = set(model.dof_owner.tolist())
                for ref, val in d.items():
                    j = model.full_dof(ref, f"cases[{i}].{key}.{ref}")
                    check(val, "number", f"cases[{i}].{key}.{ref}")
                    if j not in owned:
                        raise InputError(f"cases[{i}].{key}.{ref}", "this DOF is supported or follows a rigid body: "
                                                                    "give the initial state on free (master) DOFs")
        sensors = t.get("sensors", "table", None)
        if sensors is not None and not isinstance(model, FEModel):
            raise InputError(t.field("sensors"), f"an {model.kind} model has no DOFs to place sensors on")
        if sensors is not None:
            s = Table(sensors, t.field("sensors"))
            for key in ("position", "velocity"):
                refs = s.get(key, "strings", [])
                if isinstance(model, FEModel):
                    for j, ref in enumerate(refs):
                        model.full_dof(ref, f"{s.field(key)}[{j}]")
            s.finish()
        horizon = t.get("horizon", "positive", None)
        cases.append(Case(name, tuple(names), n_m, merged, tup("initial_modal"), tup("initial_modal_velocity"),
                          init_q, init_v, sensors, horizon))
        t.finish(CASE_KEYS)
    return cases


def _check_maneuver(m: dict, model) -> None:
    if "horizon" in m:
        check(m["horizon"], "positive", "maneuver.horizon")
    if "method" in m and m["method"] not in ("exact", "collocation", "qp"):
        raise InputError("maneuver.method", f"must be exact, collocation or qp, got {m['method']!r}")
    if "force_limit" in m:
        check(m["force_limit"], "positive", "maneuver.force_limit")
    if "nodes" in m:
        check(m["nodes"], "posint", "maneuver.nodes")
    if "output_limits" in m:
        lim = check(m["output_limits"], "table", "maneuver.output_limits")
        if lim and not isinstance(model, FEModel):
            raise InputError("maneuver.output_limits", f"an {model.kind} model has no DOFs to bound")
        for ref, v in lim.items():
            check(v, "positive", f"maneuver.output_limits.{ref}")
            if isinstance(model, FEModel):
                model.full_dof(ref, f"maneuver.output_limits.{ref}")


def _check_verification(v: dict, model) -> None:
    if "modes" in v:
        check(v["modes"], "posint", "verification.modes")
    if "method" in v and v["method"] not in ("modal", "newmark"):
        raise InputError("verification.method", f"must be modal or newmark, got {v['method']!r}")
    for key in ("dt", "t_end"):
        if key in v:
            check(v[key], "positive", f"verification.{key}")
    if "hht_alpha" in v:
        a = check(v["hht_alpha"], "number", "verification.hht_alpha")
        if not -1 / 3 <= a <= 0:
            raise InputError("verification.hht_alpha", f"must lie in [-1/3, 0], got {a}")
    if "load_step" in v:
        ls = v["load_step"]
        if isinstance(ls, list):        # a schedule [[h, until], ...] (Appendix C.4)
            for i, item in enumerate(ls):
                pair = check(item, "numbers", f"verification.load_step[{i}]")
                if len(pair) != 2 or pair[0] <= 0:
                    raise InputError(f"verification.load_step[{i}]", "must be [step, until] with step > 0")
        else:
            check(ls, "positive", "verification.load_step")
    if "initial_loads" in v:
        loads = check(v["initial_loads"], "table", "verification.initial_loads")
        for ref, val in loads.items():
            check(val, "number", f"verification.initial_loads.{ref}")
            if isinstance(model, FEModel):
                model.full_dof(ref, f"verification.initial_loads.{ref}")
    if "outputs" in v:
        refs = check(v["outputs"], "strings", "verification.outputs")
        if isinstance(model, FEModel):
            for i, ref in enumerate(refs):
                model.full_dof(ref, f"verification.outputs[{i}]")


def _section(top: Table, key: str, allowed: set[str]) -> dict | None:
    t = top.table(key, None)
    if t is None:
        return None
    t.finish(allowed)
    return dict(t.data)
