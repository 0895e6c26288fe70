"""TOML configuration -> a :class:`Study` of frozen, typed settings.

The format is the interface spec (``docs/config.md`` documents every key).
This module is the reader: it reads the keys and their types, reports
unknown keys and sections (a typo never passes silently), checks what needs
the model (that a DOF, node or section exists), and builds the settings
objects of :mod:`cmsoc.settings`, which check their own values.  The model
itself is built by :mod:`cmsoc.model.build`.  Every problem with the input
raises :class:`~cmsoc.errors.InputError` naming the file and the field, e.g.
``frame.toml: lines[2].divisions: must be a positive integer``.

A :class:`Study` can also be built in Python: :func:`study_from_dict` takes
the same tables as the TOML file, and every settings class can be made
directly (``ControlSettings(weights=Weights(effort=10.0))``); they live in
:mod:`cmsoc.settings`.
"""

from __future__ import annotations

import tomllib
from dataclasses import MISSING, fields, replace
from pathlib import Path
from typing import Any, Mapping

from . import actuators as act
from .errors import InputError
from .tolerances import MAGNITUDE_LIMIT
from .settings import (SEARCH_METHOD_ALIASES, SYMMETRY_AXES, Case, ControlSettings, ManeuverSettings,
                       Rayleigh, Scenario, SearchSettings, Sensors, Study, Symmetry, VerificationSettings, Weights)

from .tables import Table, check  # noqa: E402  (the TOML table reader, shared with config_model)


def _built(make, path: str | None = None, rename: Mapping[str, str] | None = None):
    """``make()`` (a settings object); its InputError's ``control.*`` field moves under ``path``
    (a case's own control keys: ``cases[2].R``), and a field in ``rename`` is renamed."""
    try:
        return make()
    except InputError as err:
        name = err.field or ""
        if rename and name in rename:
            name = rename[name]
        elif path and path != "control" and (name == "control" or name.startswith("control.")):
            name = path + name[len("control"):]
        if name == (err.field or ""):
            raise
        raise InputError(name, err.message, file=err.file) from None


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
        decoded = text.decode("utf-8")
    except UnicodeDecodeError as err:   # a ValueError too: before the number's branch below
        raise InputError(None, _not_utf8(text, err), file=label) from None
    try:
        raw = tomllib.loads(decoded)
    except tomllib.TOMLDecodeError as err:
        raise InputError(None, f"malformed TOML: {err}", file=label) from None
    except ValueError as err:           # tomllib's int() of a number of more than 4,300 digits
        field, where = _long_number(decoded)
        raise InputError(field, f"a number the TOML reader cannot convert{where} "
                                f"({str(err).split(';')[0]})", file=label) from None
    except RecursionError:
        raise InputError(None, "malformed TOML: nested too deeply", file=label) from None
    empty = _empty_key(raw)
    if empty is not None:
        raise InputError(empty or None, ("" if empty else "the top level ") + 'holds an empty key ("" = ...): a quoted key with nothing between the quotes; '
                                        "remove it or give the key its name", file=label)
    return study_from_dict(raw, path)


def _empty_key(table, where: str = "", depth: int = 0) -> str | None:
    """The table (dotted, "" for the top level) holding an empty key, or None (arrays of tables included)."""
    if depth > 50:
        return None
    if isinstance(table, dict):
        if "" in table:
            return where
        for k, v in table.items():
            found = _empty_key(v, f"{where}.{k}" if where else str(k), depth + 1)
            if found is not None:
                return found
    elif isinstance(table, list):
        for i, v in enumerate(table):
            found = _empty_key(v, f"{where}[{i}]", depth + 1)
            if found is not None:
                return found
    return None


def _not_utf8(text: bytes, err: UnicodeDecodeError) -> str:
    """What a file that does not decode as UTF-8 is: binary (NUL bytes) or text in another encoding, and where."""
    line = text.count(b"\n", 0, err.start) + 1
    column = err.start - (text.rfind(b"\n", 0, err.start) + 1) + 1
    byte = text[err.start:err.start + 1].hex()
    kind = ("a binary file, not a TOML configuration" if b"\x00" in text[:4096] else
            "text in another encoding than UTF-8: save it as UTF-8")
    return f"not a UTF-8 text file (byte 0x{byte} at line {line}, column {column}): {kind}"


def _long_number(text: str) -> tuple[str | None, str]:
    """The key (``table.key``) and line of the first value with more digits than Python converts, for the
    message of tomllib's ValueError; (None, "") when it cannot be found."""
    import re

    table = ""
    for n, line in enumerate(text.splitlines(), 1):
        head = re.match(r"\s*\[\[?\s*([^\]]+?)\s*\]\]?", line)
        if head:
            table = head.group(1).replace('"', "")
        if re.search(r"\d{4000,}", line.replace("_", "")):
            key = line.split("=", 1)[0].strip().strip('"') if "=" in line else ""
            name = ".".join(x for x in (table, key) if x) or None
            return name, f" at line {n}"
    return None, ""


def study_from_dict(raw: Mapping[str, Any], path: str | Path = "study") -> Study:
    """Build a :class:`Study` from the tables of a configuration (as :func:`tomllib.loads` gives them).

    Values no real material or member has (E in MPa, an area in cm²) are reported as
    :class:`~cmsoc.model.plausibility.ImplausibleInputWarning` naming the
    file and the field (never an error; :mod:`cmsoc.model.plausibility`).

    Parameters
    ----------
    raw : mapping
        The configuration's tables, in the format of ``docs/config.md``.
    path : str or Path
        Names the study in messages; relative file names of an imported model (``matrices``,
        ``nastran``, ``ansys``) are resolved against its folder.

    Returns
    -------
    Study

    Raises
    ------
    InputError
        Naming the file and the field of the first problem found.
    """
    from .model import plausibility

    path = Path(path)
    try:
        _check_integers(raw, "")
        with plausibility.collected() as found:      # the model's implausible values, told with the file
            study = _build(dict(raw), path)
    except InputError as err:
        raise err.with_file(path.name) from None
    except RecursionError:
        raise InputError(None, "a value is nested too deeply", file=path.name) from None
    plausibility.report(f.with_file(path.name) for f in found)
    return study


def _check_integers(value, where: str) -> None:
    """Refuse an integer beyond the range cmsoc computes with anywhere in the tables, before anything
    formats it (Python refuses to print integers of more than 4,300 digits)."""
    if isinstance(value, Mapping):
        for key, v in value.items():
            _check_integers(v, f"{where}.{key}" if where else str(key))
    elif isinstance(value, (list, tuple)):
        for i, v in enumerate(value):
            _check_integers(v, f"{where}[{i}]")
    elif isinstance(value, int) and not isinstance(value, bool) and abs(value) > MAGNITUDE_LIMIT:
        digits = int(value.bit_length() * 0.30103) + 1
        raise InputError(where, f"an integer of about {digits:,} digits, beyond the range cmsoc computes with "
                                f"({MAGNITUDE_LIMIT:.0e})")


def _build(raw: dict, path: Path) -> Study:
    from .config_model import model_spec
    from .model.build import build_model

    top = Table(raw, "")
    title = top.get("title", "str", "")
    model = build_model(model_spec(top, path, title))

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
    search = _search(top.table("search", None), model, names, _actuator_types(top.table("actuator_types", None)))
    maneuver = _maneuver(top.table("maneuver", None), model, names)
    verification = _verification(top.table("verification", None), model, names)
    scenarios = _scenarios(top.get("scenarios", "list", []))
    top.finish()

    needed = [count or 0] + [c.modes for c in cases]
    if search is not None:
        needed += list(search.modes)
    if verification is not None and verification.modes is not None:
        needed.append(verification.modes)
    mode_count = max(needed) or 6
    if model.max_modes is not None:
        mode_count = min(mode_count, model.max_modes)
    study = Study(path=path, title=title, model=model, mode_count=mode_count, sign_dofs=sign_dofs,
                  actuators=actuators, control=control, cases=tuple(cases), search=search, maneuver=maneuver,
                  verification=verification, scenarios=scenarios, tables=raw)
    if scenarios:                     # each scenario's model built once now, so a key the model lacks is refused here
        from .analysis import analysis
        for sc in scenarios:
            analysis(study).scenario_model(sc)
    return study


# -- scenarios -------------------------------------------------------------------------
def _flat(table: Mapping, prefix: str = "") -> dict[str, Any]:
    """A scale table with its nested tables joined by dots: ``{ sections.top.area = 1.2 }`` (TOML nests the
    unquoted dotted key) reads as ``{ "sections.top.area" = 1.2 }``."""
    out: dict[str, Any] = {}
    for key, v in table.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(v, dict) and v:
            out.update(_flat(v, name))
        else:
            out[name] = v
    return out


def _scenarios(items: list) -> tuple[Scenario, ...]:
    """``[[scenarios]]``: a name and a scale table each (the model's keys are checked by the scenario's model)."""
    out: list[Scenario] = []
    for t, name in _named(items, "scenarios", "scenario"):
        scale = _flat(t.get("scale", "table"))
        t.finish()
        out.append(Scenario(name=name, scale=scale, field=t.path))
    return tuple(out)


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
    replaces the base's whole form; ``outputs`` and ``t_end`` replace one by one.
    The values are checked by :class:`ControlSettings` (errors named after ``t``)."""
    if t is None:
        return base, set()
    given = {k for k in t.data if k in CONTROL_KEYS}
    explicit = [k for k in ("Qd", "Qv", "R") if k in given]
    if "weights" in given and explicit:
        raise InputError(t.field(explicit[0]), "give either weights = {...} (energy form) or Qd, Qv, R, not both")
    new: dict[str, Any] = {}
    if given & set(_WEIGHT_KEYS):
        new.update(weights=Weights(), Qd=None, Qv=None, R=None)
        if "weights" in given:
            w = t.table("weights")
            values = {k: w.get(k, "number", d) for k, d in _defaults(Weights).items()}
            w.finish()
            new["weights"] = _built(lambda: Weights(**values), t.path)
        for key in explicit:
            new[key] = tuple(t.get(key, "numbers"))
    if given & set(_DAMPING_KEYS):
        new.update(damping_ratio=None, rayleigh=None)
        if "damping_ratio" in given:
            v = t.get("damping_ratio", "any")
            new["damping_ratio"] = tuple(check(v, "numbers", t.field("damping_ratio"))) if isinstance(v, list) \
                else check(v, "number", t.field("damping_ratio"))
        if "rayleigh" in given:
            r = t.table("rayleigh")
            values = {k: r.get(k, "number", d) for k, d in _defaults(Rayleigh).items()}
            r.finish()
            new["rayleigh"] = _built(lambda: Rayleigh(**values), t.path)
    if "outputs" in given:
        refs = t.get("outputs", "strings")
        if refs and not model.has_dofs:
            raise InputError(t.field("outputs"), f"an {model.kind} model has no DOFs to output")
        for i, ref in enumerate(refs):
            model.full_dof(ref, f"{t.field('outputs')}[{i}]")
        new["outputs"] = tuple(refs)
    if "t_end" in given:
        new["t_end"] = t.get("t_end", "number")
    return _built(lambda: replace(base, **new), t.path), given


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


def _named(items: list, prefix: str, what: str):
    """Each entry of a list of named tables (``[[cases]]``, ``[[scenarios]]``) as (table, name); a name given
    twice is refused."""
    seen: set[str] = set()
    for i, item in enumerate(items):
        t = Table(item, f"{prefix}[{i}]")
        name = t.get("name", "str")
        if name in seen:
            raise InputError(t.field("name"), f"duplicate {what} name {name!r}")
        seen.add(name)
        yield t, name


CASE_KEYS = frozenset({"name", "actuators", "modes", "initial_modal", "initial_modal_velocity",
                       "initial_displacement", "initial_velocity", "sensors", "horizon"}) | CONTROL_KEYS


def _cases(items: list, actuators: dict, control: ControlSettings, model) -> list[Case]:
    cases: list[Case] = []
    for t, name in _named(items, "cases", "case"):
        names = t.get("actuators", "strings")
        for j, a in enumerate(names):
            if a not in actuators:
                raise InputError(f"{t.path}.actuators[{j}]", f"unknown actuator {a!r} "
                                 f"(actuators: {', '.join(actuators) or 'none'})")
        n_m = t.get("modes", "int")
        merged, own = _control(t, model, control)
        modal = {key: tuple(t.get(key, "numbers")) for key in ("initial_modal", "initial_modal_velocity") if t.has(key)}
        init_q = _dof_values(t, "initial_displacement", model, free_only=True)
        init_v = _dof_values(t, "initial_velocity", model, free_only=True)
        sensors = None
        st = t.table("sensors", None)
        if st is not None:
            if not model.has_dofs:
                raise InputError(t.field("sensors"), f"an {model.kind} model has no DOFs to place sensors on")
            sensors = Sensors(position=_dof_list(st, "position", model), velocity=_dof_list(st, "velocity", model))
            st.finish()
        horizon = t.get("horizon", "number", None)
        t.finish(CASE_KEYS)
        # a per-mode list too short for the case: named where it was given (the case or [control])
        inherited = {f"{t.path}.{k}": f"control.{k}" for k in ("Qd", "Qv", "R", "damping_ratio") if k not in own}
        cases.append(_built(lambda: Case(name=name, actuators=tuple(names), modes=n_m, control=merged,
                                         initial_displacement=init_q, initial_velocity=init_v, sensors=sensors,
                                         horizon=horizon, field=t.path, **modal), rename=inherited))
    return cases


# -- stage sections --------------------------------------------------------------------
def _case_ref(t: Table, cases: set[str]) -> str | None:
    name = t.get("case", "str", None)
    if name is not None and name not in cases:
        raise InputError(t.field("case"), f"unknown case {name!r}")
    return name


def _int_list(t: Table, key: str, default: int) -> tuple[int, ...]:
    """An integer or a list of them, sorted without repeats (:class:`SearchSettings` checks the values)."""
    v = t.get(key, "any", default)
    vals = v if isinstance(v, list) else [v]
    for x in vals:
        check(x, "int", t.field(key))
    return tuple(sorted(set(vals)))


def _defaults(cls) -> dict:
    """The field defaults of a settings class: the one place each default is written."""
    return {f.name: f.default for f in fields(cls) if f.default is not MISSING}


def _actuator_types(t: Table | None) -> dict:
    """``[actuator_types.<name>]``: force [N], stroke [m], cost (:class:`~cmsoc.settings.ActuatorType`)."""
    from .settings import ActuatorType

    if t is None:
        return {}
    out = {}
    for name in list(t.data):
        e = t.table(name)
        out[name] = ActuatorType(name=name, force=e.get("force", "positive", None),
                                 stroke=e.get("stroke", "positive", None), cost=e.get("cost", "nonnegative", None))
        e.finish()
    t.finish()
    return out


def _search_regions(t: Table) -> tuple:
    """``[[search.regions]]``: name, candidates, max or exact (:class:`~cmsoc.settings.SearchRegion`)."""
    from .settings import SearchRegion

    items = t.get("regions", "any", [])
    if not isinstance(items, list) or not all(isinstance(x, dict) for x in items):
        raise InputError(t.field("regions"), "must be a list of tables [[search.regions]] with name, candidates "
                                             "and max or exact")
    out = []
    for r, name in _named(items, f"{t.path}.regions", "region"):
        region = _built(lambda: SearchRegion(name=name, candidates=tuple(r.get("candidates", "strings")),
                                             max=r.get("max", "int", None), exact=r.get("exact", "int", None),
                                             field=r.path))
        r.finish()
        out.append(region)
    return tuple(out)


def _search(t: Table | None, model, cases: set[str], actuator_types: dict | None = None) -> SearchSettings | None:
    if t is None:
        return None
    D = _defaults(SearchSettings)
    cand = t.get("candidates", "any", D["candidates"])
    if isinstance(cand, list):
        cand = tuple(check(cand, "strings", t.field("candidates")))
    elif not isinstance(cand, str):
        raise InputError(t.field("candidates"), "must be a kind or a list of actuator names")
    symmetry = None
    sym = t.get("symmetry", "any", None)
    if sym is not None:
        if not isinstance(sym, dict) or set(sym) != {"axis", "at"}:
            raise InputError(t.field("symmetry"), 'must be a table { axis = "x" | "y" | "z", at = coordinate }')
        symmetry = Symmetry(axis=sym["axis"], at=sym["at"])
    method = t.get("method", "str", D["method"])
    sections = t.get("sections", "strings", None)
    given = dict(
        modes=_int_list(t, "modes", D["modes"][0]), actuators=_int_list(t, "actuators", D["actuators"][0]),
        candidates=cand, max_length=t.get("max_length", "number", None),
        sections=tuple(sections) if sections is not None else None,
        positions=t.get("positions", "int", D["positions"]), top=t.get("top", "int", D["top"]),
        case=_case_ref(t, cases), exhaustive_limit=t.get("exhaustive_limit", "int", D["exhaustive_limit"]),
        seed=t.get("seed", "int", D["seed"]), chunk_size=t.get("chunk_size", "int", D["chunk_size"]),
        symmetry=symmetry, method=SEARCH_METHOD_ALIASES.get(method, method),
        merge_equivalent=t.get("merge_equivalent", "any", D["merge_equivalent"]),
        objective=t.get("objective", "str", D["objective"]), time_limit=t.get("time_limit", "number", None),
        exclude=tuple(t.get("exclude", "strings", [])), require=tuple(t.get("require", "strings", [])),
        force_limit=t.get("force_limit", "any", None), scheduler=t.get("scheduler", "str", None),
        workers=t.get("workers", "int", D["workers"]), load=t.get("load", "str", D["load"]),
        energy=t.get("energy", "number", None), stroke_limit=t.get("stroke_limit", "number", None),
        settling_time_max=t.get("settling_time_max", "number", None),
        require_stable=t.get("require_stable", "any", D["require_stable"]), decide=t.get("decide", "str", D["decide"]),
        check_top=t.get("check_top", "int", None), robust=t.get("robust", "str", D["robust"]),
        near_optimal=t.get("near_optimal", "number", None),
        near_optimal_max=t.get("near_optimal_max", "int", D["near_optimal_max"]),
        capacity_code=t.get("capacity_code", "str", D["capacity_code"]), gamma_m=t.get("gamma_m", "any", D["gamma_m"]),
        actuator=t.get("actuator", "any", ()), actuator_types=actuator_types or {}, tune=t.get("tune", "str", D["tune"]),
        bundles=t.get("bundles", "str", D["bundles"]), regions=_search_regions(t),
        min_distance=t.get("min_distance", "number", None))
    if not t.has("load") and given["case"] is None and not cases:
        given["load"] = "none"        # a study without a case: objective only, said in every output
    if isinstance(given["actuator"], list):
        given["actuator"] = tuple(check(given["actuator"], "strings", t.field("actuator")))
    elif not isinstance(given["actuator"], (str, tuple)):
        raise InputError(t.field("actuator"), "must be an actuator type's name or a list of them")
    out = SearchSettings(**given)
    if t.has("near_optimal_max") and out.near_optimal is None:
        raise InputError(t.field("near_optimal_max"), "applies with near_optimal = ε (the catalogue it caps)")
    # what needs the model, or whether a key was given at all
    kind = out.candidates_kind
    if t.has("positions") and kind != "positions":
        raise InputError(t.field("positions"), f"applies to candidates = positions, not {kind!r}")
    if kind == "positions" and model.has_dofs:
        raise InputError(t.field("candidates"), "positions are candidates of an ss_beam model only")
    if kind in ("members", "node_pairs", "keypoint_pairs", "translations") and model.mesh is None:
        raise InputError(t.field("candidates"), f"{kind} needs a model with nodes (frame2d, frame3d, "
                                                "or matrices with nodes = ...)")
    if symmetry is not None and model.mesh is not None and SYMMETRY_AXES.index(symmetry.axis) >= model.mesh.dim:
        raise InputError(t.field("symmetry"), f"a {model.kind} model has no {symmetry.axis} axis")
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
            limits[ref] = lt.get(ref, "number")
            model.full_dof(ref, lt.field(ref))
    out = ManeuverSettings(horizon=t.get("horizon", "number", None), case=_case_ref(t, cases),
                           method=t.get("method", "str", _defaults(ManeuverSettings)["method"]),
                           force_limit=t.get("force_limit", "number", None), output_limits=limits,
                           nodes=t.get("nodes", "int", None))
    t.finish()
    return out


def _verification(t: Table | None, model, cases: set[str]) -> VerificationSettings | None:
    if t is None:
        return None
    V = _defaults(VerificationSettings)
    ls = t.get("load_step", "any", None)            # a step, or a schedule [[h, until], ...] (Appendix C.4)
    out = VerificationSettings(modes=t.get("modes", "int", None), case=_case_ref(t, cases),
                               method=t.get("method", "str", V["method"]),
                               dt=t.get("dt", "number", V["dt"]), t_end=t.get("t_end", "number", None),
                               load_step=ls if isinstance(ls, list) or ls is None else
                               check(ls, "number", t.field("load_step")),
                               hht_alpha=t.get("hht_alpha", "number", V["hht_alpha"]),
                               initial_loads=_dof_values(t, "initial_loads", model) if model.has_dofs or
                               t.has("initial_loads") else None,
                               outputs=_dof_list(t, "outputs", model))
    t.finish()
    return out
