"""The frozen, typed settings of a study, and their validation.

Every setting is checked **here**, in the classes themselves, whichever way the
object was made: read from a TOML file (:mod:`cmsoc.config`, which reads keys
and types and builds these objects), built in Python, or changed with
:func:`dataclasses.replace` (as the command line does with its flags).  A bad
value raises :class:`~cmsoc.errors.InputError` naming the field as the TOML
file spells it (``search.top``, ``verification.dt``,
``control.weights.effort``); the reader adds the file, the command line renames
a field the user gave as a flag to the flag (``--top``).

Only checks of the settings themselves live here (values, ranges, and the
consistency of one object's fields).  Checks that need the model (that a DOF,
a node or a section exists) stay in the reader.  This module imports neither
the modal analysis nor any model builder (:meth:`Study.compute_modes` imports
the modal analysis when it first runs).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any, ClassVar, Mapping

from .choices import (CANDIDATE_KINDS, CONTROL_ROUTES, DECISION_CRITERIA, FORCE_LIMIT_WORDS,  # noqa: F401
                      MANEUVER_METHODS, MODEL_TYPES, ROBUST_KINDS, SCENARIO_MATRIX_KEYS, SEARCH_LOADS,
                      SEARCH_METHOD_ALIASES, SEARCH_METHODS, SEARCH_OBJECTIVES, SYMMETRY_AXES, VERIFICATION_METHODS)
from .errors import InputError
from .tolerances import MAGNITUDE_LIMIT, MAX_CANDIDATES, magnitude_ok

if TYPE_CHECKING:
    from .actuators import Actuator
    from .modal import Modes
    from .model.base import StructureModel

__all__ = ["Weights", "Rayleigh", "ControlSettings", "Sensors", "Case", "VerificationSettings", "ManeuverSettings",
           "Symmetry", "SearchSettings", "Scenario", "Study", "MODEL_TYPES", "MANEUVER_METHODS", "VERIFICATION_METHODS",
           "SEARCH_METHODS", "SEARCH_METHOD_ALIASES", "SEARCH_OBJECTIVES", "SEARCH_LOADS", "DECISION_CRITERIA",
           "CANDIDATE_KINDS", "CONTROL_ROUTES", "ROBUST_KINDS", "NEAR_OPTIMAL_LIMIT", "SCENARIO_TABLES"]

# The largest near-optimal catalogue a search may be asked to keep (search.near_optimal_max): each set is
# n_a indices and its scores, and the JSON lists every one, so a million sets (~100 MB of JSON) is the most
# a report can still carry.
NEAR_OPTIMAL_LIMIT = 1_000_000
# The tables of a configuration whose numeric entries a scenario may scale ("sections.top.area", ...).
SCENARIO_TABLES = ("materials", "sections", "point_masses")


# -- validators: one wording per kind of value, shared with the reader ----------------
def short(v: Any, limit: int = 80) -> str:
    """``repr(v)`` cut to ``limit`` characters (a message is one short line)."""
    text = repr(v)
    return text if len(text) <= limit else text[:limit - 3] + "..."


def _finite(x) -> bool:
    try:
        return math.isfinite(float(x))
    except (OverflowError, TypeError, ValueError):      # an integer beyond the float range
        return False


def number(v: Any, where: str, kind: str = "number") -> float:
    """``v`` as a float: a finite number within the magnitude cmsoc computes with; ``kind``
    ``positive`` (> 0) or ``nonnegative`` (≥ 0) also bounds it.  Bools are not numbers."""
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not _finite(v):
        raise InputError(where, f"must be a number, got {short(v)}")
    if kind == "positive" and not v > 0:
        raise InputError(where, f"must be positive, got {short(v)}")
    if kind == "nonnegative" and v < 0:
        raise InputError(where, f"must not be negative, got {short(v)}")
    if not magnitude_ok(v):
        raise InputError(where, f"{v!r} is outside the range cmsoc computes with (0 or 1e-150 ≤ |x| ≤ "
                                f"{MAGNITUDE_LIMIT:.0e}): check the units")
    return float(v)


def integer(v: Any, where: str, kind: str = "int") -> int:
    """``v`` as an int; ``kind`` ``posint`` also requires v ≥ 1.  Bools are not integers."""
    if isinstance(v, bool) or not isinstance(v, numbers.Integral):
        raise InputError(where, f"must be an integer, got {short(v)}")
    if kind == "posint" and v < 1:
        raise InputError(where, f"must be a positive integer, got {short(v)}")
    return int(v)


def flag(v: Any, where: str) -> bool:
    if not isinstance(v, bool):
        raise InputError(where, f"must be true or false, got {short(v)}")
    return v


def text(v: Any, where: str) -> str:
    if not isinstance(v, str) or not v:
        raise InputError(where, f"must be a non-empty string, got {short(v)}")
    return v


def one_of(value: Any, choices: tuple[str, ...], where: str) -> str:
    """The one check of a setting with a fixed set of values (parsed or given in Python)."""
    if not isinstance(value, str) or value not in choices:
        raise InputError(where, f"must be one of {', '.join(choices)}, got {value!r}")
    return value


def _items(v: Any, where: str, what: str) -> list:
    if isinstance(v, (str, bytes, Mapping)) or not hasattr(v, "__iter__"):
        raise InputError(where, f"must be a list of {what}, got {short(v)}")
    return list(v)


def numbers_(v: Any, where: str, kind: str = "number") -> tuple[float, ...]:
    """A sequence of numbers as a tuple of floats (each checked as :func:`number`)."""
    items = _items(v, where, "numbers")
    if not all(isinstance(x, numbers.Real) and not isinstance(x, bool) and _finite(x) for x in items):
        raise InputError(where, f"must be a list of numbers, got {short(v)}")
    return tuple(number(x, where, kind) for x in items)


def strings(v: Any, where: str) -> tuple[str, ...]:
    items = _items(v, where, "strings")
    if not all(isinstance(x, str) for x in items):
        raise InputError(where, f"must be a list of strings, got {short(v)}")
    return tuple(items)


def _dof_numbers(v: Any, where: str, kind: str = "number") -> dict[str, float]:
    """A mapping ``{dof: number}`` (the DOFs themselves are the reader's to check)."""
    if not isinstance(v, Mapping):
        raise InputError(where, f"must be a table, got {short(v)}")
    out = {}
    for ref, x in v.items():
        if not isinstance(ref, str):
            raise InputError(where, f"the keys must be DOF names, got {short(ref)}")
        out[ref] = number(x, f"{where}.{ref}", kind)
    return out


def _set(obj, name: str, value) -> None:
    """Store a normalised value on a frozen dataclass (in ``__post_init__`` only)."""
    object.__setattr__(obj, name, value)


def _optional(obj, name: str, check, where: str, *args) -> None:
    """``obj.name`` is None or passes ``check(value, where, *args)`` (and is stored normalised)."""
    v = getattr(obj, name)
    if v is not None:
        _set(obj, name, check(v, where, *args))


def _instance(v: Any, cls, where: str, optional: bool = False) -> None:
    if not (isinstance(v, cls) or optional and v is None):
        raise InputError(where, f"must be a {cls.__name__}, got {short(v)}")


# -- settings ---------------------------------------------------------------------------
@dataclass(frozen=True, kw_only=True)
class Weights:
    """Energy-form weights (2.8): Qd = a·Ω, Qv = b·I, R = c·Ω⁻¹."""

    potential: float = 1.0
    kinetic: float = 1.0
    effort: float = 1.0

    def __post_init__(self):
        _set(self, "potential", number(self.potential, "control.weights.potential", "nonnegative"))
        _set(self, "kinetic", number(self.kinetic, "control.weights.kinetic", "nonnegative"))
        effort = number(self.effort, "control.weights.effort")
        if not effort > 0:
            raise InputError("control.weights.effort", "must be positive (R must be positive definite)")
        _set(self, "effort", effort)


@dataclass(frozen=True, kw_only=True)
class Rayleigh:
    """Rayleigh damping C = α M + β K, i.e. Δ_ii = α + β ω_i²."""

    alpha: float = 0.0
    beta: float = 0.0

    def __post_init__(self):
        _set(self, "alpha", number(self.alpha, "control.rayleigh.alpha", "nonnegative"))
        _set(self, "beta", number(self.beta, "control.rayleigh.beta", "nonnegative"))


@dataclass(frozen=True, kw_only=True)
class ControlSettings:
    """``[control]`` merged with a case's own control keys.

    Weights are either the energy form (``weights``) or explicit ``Qd``, ``Qv``,
    ``R`` (one value per mode).  Damping precedence (used by the control and
    the verification stage alike, :func:`cmsoc.cases.damping`): ``rayleigh``,
    then ``damping_ratio``, then the model's own damping matrix, else none.

    Errors name ``control.<key>``; the reader renames them to the case
    (``cases[2].R``) when the case gave the key.
    """

    weights: Weights = Weights()
    Qd: tuple[float, ...] | None = None
    Qv: tuple[float, ...] | None = None
    R: tuple[float, ...] | None = None
    damping_ratio: float | tuple[float, ...] | None = None
    rayleigh: Rayleigh | None = None
    outputs: tuple[str, ...] = ()
    t_end: float | None = None

    def __post_init__(self):
        _instance(self.weights, Weights, "control.weights")
        explicit = [k for k in ("Qd", "Qv", "R") if getattr(self, k) is not None]
        if explicit and len(explicit) != 3:
            missing = [k for k in ("Qd", "Qv", "R") if k not in explicit]
            raise InputError(f"control.{missing[0]}", "explicit weights need all of Qd, Qv and R")
        for key in explicit:
            vals = numbers_(getattr(self, key), f"control.{key}")
            if key == "R" and min(vals, default=1.0) <= 0:
                raise InputError("control.R", f"R must be positive (one value per mode), got {list(vals)}")
            if key != "R" and min(vals, default=0.0) < 0:
                raise InputError(f"control.{key}", f"{key} must not be negative, got {list(vals)}")
            _set(self, key, vals)
        zeta = self.damping_ratio
        if zeta is not None:
            if isinstance(zeta, numbers.Real) and not isinstance(zeta, bool):
                _set(self, "damping_ratio", number(zeta, "control.damping_ratio", "nonnegative"))
            else:
                vals = numbers_(zeta, "control.damping_ratio")
                if min(vals, default=0.0) < 0:
                    raise InputError("control.damping_ratio", f"damping ratios must not be negative, got {list(vals)}")
                _set(self, "damping_ratio", vals)
        _instance(self.rayleigh, Rayleigh, "control.rayleigh", optional=True)
        if self.damping_ratio is not None and self.rayleigh is not None:
            raise InputError("control.rayleigh", "give either damping_ratio or rayleigh, not both")
        _set(self, "outputs", strings(self.outputs, "control.outputs"))
        _optional(self, "t_end", number, "control.t_end", "positive")

    @property
    def explicit_weights(self) -> bool:
        return self.Qd is not None


@dataclass(frozen=True, kw_only=True)
class Sensors:
    """Sensor DOFs of a case (Appendix A): displacement and velocity sensors."""

    position: tuple[str, ...] = ()
    velocity: tuple[str, ...] = ()

    def __post_init__(self):
        _set(self, "position", strings(self.position, "sensors.position"))
        _set(self, "velocity", strings(self.velocity, "sensors.velocity"))


@dataclass(frozen=True, kw_only=True)
class Case:
    """One ``[[cases]]`` entry: an actuator set, n_m, initial state, control settings.

    Errors name ``<field>.<key>`` (``cases[2].modes``)."""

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

    def __post_init__(self):
        at = lambda key: f"{self.field}.{key}"
        text(self.name, at("name"))
        names = strings(self.actuators, at("actuators"))
        if len(set(names)) != len(names):
            raise InputError(at("actuators"), "an actuator is listed twice")
        _set(self, "actuators", names)
        n_m = integer(self.modes, at("modes"), "posint")
        _set(self, "modes", n_m)
        _instance(self.control, ControlSettings, at("control"))
        for key in ("Qd", "Qv", "R", "damping_ratio"):
            v = getattr(self.control, key)
            if isinstance(v, tuple) and len(v) < n_m:
                raise InputError(at(key), f"needs one value per mode: {len(v)} given, case {self.name!r} has "
                                          f"{n_m} modes")
        for key in ("initial_modal", "initial_modal_velocity"):
            v = getattr(self, key)
            if v is not None:
                vals = numbers_(v, at(key))
                if len(vals) != n_m:
                    raise InputError(at(key), f"needs {n_m} values (one per mode of the case), got {len(vals)}")
                _set(self, key, vals)
        if self.initial_modal is not None and self.initial_displacement is not None:
            raise InputError(at("initial_displacement"), "give either initial_modal or initial_displacement")
        if self.initial_modal_velocity is not None and self.initial_velocity is not None:
            raise InputError(at("initial_velocity"), "give either initial_modal_velocity or initial_velocity")
        _optional(self, "initial_displacement", _dof_numbers, at("initial_displacement"))
        _optional(self, "initial_velocity", _dof_numbers, at("initial_velocity"))
        _instance(self.sensors, Sensors, at("sensors"), optional=True)
        _optional(self, "horizon", number, at("horizon"), "positive")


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
        _optional(self, "modes", integer, "verification.modes", "posint")
        one_of(self.method, VERIFICATION_METHODS, "verification.method")
        _set(self, "dt", number(self.dt, "verification.dt", "positive"))
        _optional(self, "t_end", number, "verification.t_end", "positive")
        _optional(self, "case", text, "verification.case")
        ls = self.load_step
        if isinstance(ls, numbers.Real) and not isinstance(ls, bool):
            _set(self, "load_step", number(ls, "verification.load_step", "positive"))
        elif ls is not None and not isinstance(ls, (str, bytes, Mapping)) and hasattr(ls, "__iter__"):
            pairs = []                # a schedule [[h, until], ...] (Appendix C.4)
            for i, item in enumerate(ls):
                pair = numbers_(item, f"verification.load_step[{i}]")
                if len(pair) != 2 or pair[0] <= 0:
                    raise InputError(f"verification.load_step[{i}]", "must be [step, until] with step > 0")
                pairs.append((pair[0], pair[1]))
            _set(self, "load_step", tuple(pairs))
        elif ls is not None:
            raise InputError("verification.load_step", f"must be a positive number or a list of [step, until], "
                                                       f"got {short(ls)}")
        alpha = number(self.hht_alpha, "verification.hht_alpha")
        if not -1 / 3 <= alpha <= 0:
            raise InputError("verification.hht_alpha", f"must lie in [-1/3, 0], got {alpha}")
        _set(self, "hht_alpha", alpha)
        _optional(self, "initial_loads", _dof_numbers, "verification.initial_loads")
        _set(self, "outputs", strings(self.outputs, "verification.outputs"))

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
        _optional(self, "horizon", number, "maneuver.horizon", "positive")
        _optional(self, "case", text, "maneuver.case")
        one_of(self.method, MANEUVER_METHODS, "maneuver.method")
        _optional(self, "force_limit", number, "maneuver.force_limit", "positive")
        _optional(self, "output_limits", _dof_numbers, "maneuver.output_limits", "positive")
        _optional(self, "nodes", integer, "maneuver.nodes", "posint")


@dataclass(frozen=True, kw_only=True)
class Symmetry:
    """A mirror plane ``axis = at`` for the search's mirror-image skipping."""

    axis: str
    at: float

    def __post_init__(self):
        if self.axis not in SYMMETRY_AXES or isinstance(self.at, bool) or not isinstance(self.at, numbers.Real):
            raise InputError("search.symmetry", 'must be a table { axis = "x" | "y" | "z", at = coordinate }')
        _set(self, "at", number(self.at, "search.symmetry.at"))


def _positive_ints(v: Any, where: str) -> tuple[int, ...]:
    """``search.modes`` / ``search.actuators``: a non-empty tuple of positive integers."""
    if isinstance(v, numbers.Integral) and not isinstance(v, bool):
        v = (v,)
    if isinstance(v, (str, bytes, Mapping)) or not hasattr(v, "__iter__") or not list(v):
        raise InputError(where, "must be a positive integer or a non-empty list of them")
    return tuple(integer(x, where, "posint") for x in v)


def _force_limit(v: Any, where: str) -> float | str:
    """A positive number [N] or one of FORCE_LIMIT_WORDS (``"capacity"``: each actuator's own capacity)."""
    if isinstance(v, str) and v in FORCE_LIMIT_WORDS:
        return v
    if isinstance(v, bool) or not isinstance(v, numbers.Real) or not _finite(v) or not v > 0:
        words = " or ".join(f'"{w}"' for w in FORCE_LIMIT_WORDS)
        raise InputError(where, f"must be a positive number [N] or {words}, got {short(v)}")
    return number(v, where, "positive")


def scheduler_address(v: Any, where: str = "search.scheduler") -> str:
    """A Dask scheduler's address ``tcp://host:port``, checked without connecting: Dask's other schemes
    are refused by name (``tls://`` needs certificates cmsoc does not pass; ``ucx://``, ``inproc://``, ``ws://``
    are not for a scheduler elsewhere), and so is a malformed host or port."""
    if not isinstance(v, str) or "://" not in v:
        raise InputError(where, f"must be an address like tcp://host:8786, got {short(v)}")
    scheme = v.split("://", 1)[0]
    if scheme == "tls":
        raise InputError(where, f"{short(v)}: tls:// needs a security configuration (certificates and keys), which "
                                "cmsoc does not pass to Dask; use tcp://host:port (e.g. through an SSH tunnel)")
    if scheme != "tcp":
        raise InputError(where, f"{short(v)}: the scheme {short(scheme)} is not supported; supported: tcp://host:port")
    from urllib.parse import urlsplit

    try:
        parts = urlsplit(v)
        port = parts.port
    except ValueError:                         # a port that is not a number in 0..65535, a broken [IPv6]
        port = parts = None
    host = parts.hostname if parts is not None else None
    if (parts is None or not host or port is None or not 0 < port < 65536 or parts.path not in ("", "/")
            or parts.query or parts.fragment or parts.username or parts.password or not _host_name(host)):
        raise InputError(where, f"must be tcp://host:port with a host name or IP address and a port 1-65535, "
                                f"e.g. tcp://head:8786; got {short(v)}")
    return v


def _host_name(host: str) -> bool:
    """``host`` is an IP address or a host name (labels of letters, digits, hyphens, underscores)."""
    import ipaddress
    import re

    try:
        ipaddress.ip_address(host)
        return True
    except ValueError:
        return re.fullmatch(r"(?!-)[A-Za-z0-9_-]{1,63}(?<!-)(\.(?!-)[A-Za-z0-9_-]{1,63}(?<!-))*\.?", host) is not None


@dataclass(frozen=True, kw_only=True)
class ActuatorType:
    """``[actuator_types.<name>]``: one actuator of a catalogue: its peak force [N] (push and pull), its
    stroke [m] (optional) and its cost (optional, for ``decide = "cost"``)."""

    name: str
    force: float | None = None
    stroke: float | None = None
    cost: float | None = None

    def __post_init__(self):
        where = f"actuator_types.{self.name}"
        if self.force is None:
            raise InputError(f"{where}.force", "missing: an actuator type needs its peak force [N]")
        _set(self, "force", number(self.force, f"{where}.force", "positive"))
        _optional(self, "stroke", number, f"{where}.stroke", "positive")
        _optional(self, "cost", number, f"{where}.cost", "nonnegative")


def _gamma_m(v: Any, where: str = "search.gamma_m") -> tuple[float, float]:
    """[γ_M0, γ_M1]: two positive numbers."""
    vals = numbers_(v, where) if isinstance(v, (list, tuple)) else ()
    if len(vals) != 2:
        raise InputError(where, f"must be two numbers [γ_M0, γ_M1], got {short(v)}")
    if not all(x > 0 for x in vals):
        raise InputError(where, f"the partial factors must be positive, got {short(v)}")
    return (float(vals[0]), float(vals[1]))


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
    force_limit: float | str | None = None  # [N] per actuator on the control stage's peak forces, or "capacity"
    scheduler: str | None = None      # Dask scheduler address for the exhaustive route
    workers: int = 1                  # local Dask worker processes (1: in-process)
    load: str = "case"                # case (the reference case's initial state) | envelope (an impact energy)
    energy: float | None = None       # [J] the envelope's impact energy (load = "envelope" only)
    stroke_limit: float | None = None         # [m] per actuator
    settling_time_max: float | None = None    # [s]
    require_stable: bool = False      # drop sets whose verification closed loop is not stable
    decide: str = "score"             # the decision criterion among the checked sets
    check_top: int | None = None      # sets checked by the decision; None: chosen by the search
    robust: str = "nominal"           # nominal | worst (a set's κ, score: its worst over the model and [[scenarios]])
    near_optimal: float | None = None  # ε: list every set with κ ≤ (1+ε)κ* (objective kappa) or score ≤ score* + ε
    near_optimal_max: int = 10_000    # at most this many sets in the near-optimal catalogue
    capacity_code: str = "euler"      # euler | en1993 | aisc360: how a member's axial resistance is found
    gamma_m: tuple[float, float] = (1.0, 1.0)    # γ_M0, γ_M1 (en1993)
    actuator: tuple[str, ...] = ()    # actuator types every candidate may get, first (cheapest) first
    actuator_types: Mapping[str, ActuatorType] = field(default_factory=dict)   # [actuator_types] catalogue
    tune: str = "none"                # none | effort: scale the effort weight to the largest utilisation 1

    def __post_init__(self):
        self._check_design()
        cand = self.candidates
        if isinstance(cand, str):
            if cand not in CANDIDATE_KINDS:
                raise InputError("search.candidates", f"unknown candidates {cand!r} ({', '.join(CANDIDATE_KINDS)}, "
                                                      "or a list of actuator names)")
        elif isinstance(cand, (bytes, Mapping)) or not hasattr(cand, "__iter__"):
            raise InputError("search.candidates", "must be a kind or a list of actuator names")
        else:
            _set(self, "candidates", strings(cand, "search.candidates"))
        kind = self.candidates_kind
        for key, kinds in (("max_length", ("members", "node_pairs", "keypoint_pairs")), ("sections", ("members",))):
            if getattr(self, key) is not None and kind not in kinds:
                raise InputError(f"search.{key}", f"applies to candidates = {' or '.join(kinds)}, not {kind!r}")
        _optional(self, "max_length", number, "search.max_length", "positive")
        _optional(self, "sections", strings, "search.sections")
        _instance(self.symmetry, Symmetry, "search.symmetry", optional=True)
        _set(self, "merge_equivalent", flag(self.merge_equivalent, "search.merge_equivalent"))
        one_of(self.method, SEARCH_METHODS, "search.method")
        one_of(self.objective, SEARCH_OBJECTIVES, "search.objective")
        _set(self, "modes", _positive_ints(self.modes, "search.modes"))
        _set(self, "actuators", _positive_ints(self.actuators, "search.actuators"))
        for key in ("exclude", "require"):
            names = strings(getattr(self, key), f"search.{key}")
            if len(set(names)) != len(names):
                raise InputError(f"search.{key}", "a candidate is listed twice")
            _set(self, key, names)
        both = sorted(set(self.exclude) & set(self.require))
        if both:
            raise InputError("search.require", f"{both[0]!r} is both required and excluded")
        if self.require and len(self.require) > min(self.actuators):
            raise InputError("search.require", f"{len(self.require)} required candidates, but a group has only "
                                               f"n_a = {min(self.actuators)} actuators")
        _optional(self, "scheduler", scheduler_address, "search.scheduler")
        positions = integer(self.positions, "search.positions", "posint")
        if positions > MAX_CANDIDATES:
            raise InputError("search.positions", f"{positions:,} positions exceed the limit of {MAX_CANDIDATES:,} "
                                                 "candidates (their participation alone would take "
                                                 f"{positions * 8 * 8 / 2**30:.2g} GiB per 8 modes)")
        _set(self, "positions", positions)
        for key in ("top", "exhaustive_limit", "chunk_size", "workers"):
            _set(self, key, integer(getattr(self, key), f"search.{key}", "posint"))
        seed = integer(self.seed, "search.seed")
        if seed < 0:
            raise InputError("search.seed", f"must not be negative, got {seed} (random seeds are ≥ 0)")
        _set(self, "seed", seed)
        _optional(self, "case", text, "search.case")
        _optional(self, "time_limit", number, "search.time_limit", "positive")
        _optional(self, "force_limit", _force_limit, "search.force_limit")
        one_of(self.load, SEARCH_LOADS, "search.load")
        _optional(self, "energy", number, "search.energy", "positive")
        if self.load == "envelope" and self.energy is None:
            raise InputError("search.energy", 'missing: load = "envelope" needs the impact energy [J]')
        if self.load != "envelope" and self.energy is not None:
            raise InputError("search.energy", f'applies to load = "envelope", not {self.load!r}')
        _optional(self, "stroke_limit", number, "search.stroke_limit", "positive")
        _optional(self, "settling_time_max", number, "search.settling_time_max", "positive")
        _set(self, "require_stable", flag(self.require_stable, "search.require_stable"))
        one_of(self.decide, DECISION_CRITERIA, "search.decide")
        _optional(self, "check_top", integer, "search.check_top", "posint")
        one_of(self.robust, ROBUST_KINDS, "search.robust")
        _optional(self, "near_optimal", number, "search.near_optimal", "nonnegative")
        cap = integer(self.near_optimal_max, "search.near_optimal_max", "posint")
        if cap > NEAR_OPTIMAL_LIMIT:
            raise InputError("search.near_optimal_max", f"{cap:,} sets exceed the limit of {NEAR_OPTIMAL_LIMIT:,} "
                                                        "a near-optimal catalogue may hold")
        _set(self, "near_optimal_max", cap)
        self._check_load_none()

    def _check_design(self) -> None:
        """capacity_code, gamma_m, actuator types and tune (issue 30)."""
        from .choices import CAPACITY_CODES, TUNE_KINDS

        one_of(self.capacity_code, CAPACITY_CODES, "search.capacity_code")
        _set(self, "gamma_m", _gamma_m(self.gamma_m))
        types = self.actuator_types
        if not isinstance(types, Mapping):
            raise InputError("actuator_types", "must be a table of actuator types")
        for key, t in types.items():
            _instance(t, ActuatorType, f"actuator_types.{key}")
        _set(self, "actuator_types", dict(types))
        act = (self.actuator,) if isinstance(self.actuator, str) else self.actuator
        act = strings(act, "search.actuator")
        for j, name in enumerate(act):
            if name not in types:
                known = ", ".join(types) or "none defined"
                raise InputError("search.actuator" + (f"[{j}]" if len(act) > 1 else ""),
                                 f"unknown actuator type {name!r} (the [actuator_types] are: {known})")
        if len(set(act)) != len(act):
            raise InputError("search.actuator", "a type is listed twice")
        _set(self, "actuator", act)
        one_of(self.tune, TUNE_KINDS, "search.tune")

    def _check_load_none(self) -> None:
        if self.tune == "effort":
            if self.load == "none":
                raise InputError("search.tune", 'tune = "effort" scales the forces to their limits, but load = '
                                                '"none" states no load: give case = "<name>" or load = "envelope" '
                                                "with energy = <J>")
            if self.force_limit is None and self.stroke_limit is None and not self.actuator:
                raise InputError("search.tune", 'tune = "effort" needs a limit to design to: force_limit, '
                                                'stroke_limit, or actuator = "<type>"')
        if self.load == "none":
            given = [k for k in ("force_limit", "stroke_limit", "settling_time_max", "check_top")
                     if getattr(self, k) is not None] + (["require_stable"] if self.require_stable else []) \
                + (["actuator"] if self.actuator else []) + (["decide"] if self.decide != "score" else [])
            if given:
                raise InputError(f"search.{given[0]}", f'needs the control stage, but load = "none" (the default '
                                                       "for a study without a case) states no load: give "
                                                       'case = "<name>" (a case with an initial state) or '
                                                       'load = "envelope" with energy = <J>')

    @property
    def candidates_kind(self) -> str:
        return self.candidates if isinstance(self.candidates, str) else "list"


def scale_key(key: Any, where: str) -> tuple[str, str, str]:
    """A scenario's scale key split into (table, name, property): ``"sections.top.area"`` ->
    ("sections", "top", "area"), ``"point_masses.0.mass"`` -> ("point_masses", "0", "mass"), and a whole
    matrix ``"stiffness"`` / ``"mass"`` -> ("", "", "stiffness").  The name may hold dots (a quoted TOML
    key); the property is the last part.  Whether the name and property exist is the model's to say."""
    if not isinstance(key, str) or not key:
        raise InputError(where, f"the keys must be property names like \"sections.top.area\", got {short(key)}")
    if key in SCENARIO_MATRIX_KEYS:
        return "", "", key
    table, _, rest = key.partition(".")
    name, _, prop = rest.rpartition(".")
    if table not in SCENARIO_TABLES or not name or not prop:
        raise InputError(f'{where}."{key}"', 'not a property a scenario scales: give "materials.<name>.<entry>", '
                                             '"sections.<name>.<entry>", "point_masses.<i>.mass" or '
                                             f"{' / '.join(SCENARIO_MATRIX_KEYS)} (matrices, lumped, ss_beam)")
    return table, name, prop


@dataclass(frozen=True, kw_only=True)
class Scenario:
    """One ``[[scenarios]]`` entry: a perturbed model, the study's model with named properties scaled.

    ``scale`` maps a property (``"sections.top.area"``, ``"materials.al.density"``,
    ``"point_masses.0.mass"``, or ``"stiffness"`` / ``"mass"`` of a matrices, lumped or ss_beam model) to
    its factor (positive, finite).  Errors name ``<field>.scale."<key>"`` (``scenarios[1].scale."sections.top.area"``);
    that the property exists in the model is checked where the scenario's model is built
    (:func:`cmsoc.model.build.scenario_model`)."""

    name: str
    scale: Mapping[str, float]
    field: str = "scenarios"          # where the scenario came from, for messages ("scenarios[1]")

    def __post_init__(self):
        text(self.field, "scenarios")
        text(self.name, f"{self.field}.name")
        where = f"{self.field}.scale"
        if not isinstance(self.scale, Mapping):
            raise InputError(where, f"must be a table {{ \"sections.<name>.area\" = factor, ... }}, got {short(self.scale)}")
        if not self.scale:
            raise InputError(where, "is empty: a scenario scales at least one property")
        out = {}
        for key, factor in self.scale.items():
            scale_key(key, where)
            out[key] = number(factor, f'{where}."{key}"', "positive")
        _set(self, "scale", out)


@dataclass(frozen=True, eq=False, kw_only=True)
class Study:
    """Everything one configuration describes: a model, actuators, cases and settings.

    Build it with :func:`~cmsoc.config.load_study` (a TOML file),
    :func:`~cmsoc.config.study_from_dict` (the same tables in Python), or
    directly.  Modes are computed once, on first use, for the largest count
    any stage asks for (:meth:`modes_upto`).
    """

    model: StructureModel
    actuators: Mapping[str, Actuator] = field(default_factory=dict)
    cases: tuple[Case, ...] = ()
    control: ControlSettings = ControlSettings()
    search: SearchSettings | None = None
    maneuver: ManeuverSettings | None = None
    verification: VerificationSettings | None = None
    title: str = ""
    path: Path = Path("study")
    mode_count: int = 6
    sign_dofs: tuple[str, ...] | None = None
    scenarios: tuple[Scenario, ...] = ()
    tables: Mapping[str, Any] | None = None   # the configuration's tables as read (read-only: a scenario rebuilds
                                              # the model from a copy); None: a model built in Python

    def __post_init__(self):
        for key, cls in (("control", ControlSettings), ("search", SearchSettings), ("maneuver", ManeuverSettings),
                         ("verification", VerificationSettings)):
            _instance(getattr(self, key), cls, key, optional=key != "control")
        for i, c in enumerate(self.cases):
            _instance(c, Case, f"cases[{i}]")
        _set(self, "mode_count", integer(self.mode_count, "modes.count", "posint"))
        scenarios = tuple(_items(self.scenarios, "scenarios", "scenarios"))
        seen: set[str] = set()
        for i, sc in enumerate(scenarios):
            _instance(sc, Scenario, f"scenarios[{i}]")
            if sc.name in seen:
                raise InputError(f"{sc.field}.name", f"duplicate scenario name {sc.name!r}")
            seen.add(sc.name)
        _set(self, "scenarios", scenarios)
        if self.search is not None and self.search.robust == "worst" and not scenarios:
            raise InputError("search.robust", 'robust = "worst" needs [[scenarios]] (the perturbed models to take '
                                              "the worst over)")

    @property
    def name(self) -> str:
        """The file name errors are reported against."""
        return self.path.name

    @cached_property
    def _mode_cache(self) -> dict:
        return {}

    @cached_property
    def _scenario_cache(self) -> dict:
        """Each scenario's model and modes, built once (:mod:`cmsoc.scenarios`)."""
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
        from .modal import modal_analysis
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

    def actuator_list(self, names) -> list[Actuator]:
        return [self.actuators[n] for n in names]
