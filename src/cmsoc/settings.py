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
the modal analysis nor any model builder, and a :class:`Study` holds no computed
state (its modes: :mod:`cmsoc.analysis`).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field, replace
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
           "CANDIDATE_KINDS", "CONTROL_ROUTES", "ROBUST_KINDS", "NEAR_OPTIMAL_LIMIT", "SCENARIO_TABLES", "CandidateRole", "SearchRegion", "MethodRole", "ExecutionRole", "DecisionRole", "SEARCH_ROLES"]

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
    """Energy-form weights (2.8): Qd = a·Ω, Qv = b·I, R = c·Ω⁻¹ (Ω = diag ωᵢ²); ``control.weights``.

    Parameters
    ----------
    potential : float
        a, the weight of the potential energy, ≥ 0 (``weights.potential``; default 1).
    kinetic : float
        b, the weight of the kinetic energy, ≥ 0 (``weights.kinetic``; default 1).
    effort : float
        c, the weight of the modal controls, > 0 so that R is positive definite
        (``weights.effort``; default 1).  The thesis' MAPLE worksheet uses Rᵢᵢ = 1/(c ωᵢ²)
        instead: ``effort = 1/c`` reproduces it (docs/config.md, "R convention").
    """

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
    """Rayleigh damping C = α M + β K, i.e. Δ_ii = α + β ω_i²; ``control.rayleigh``.

    Parameters
    ----------
    alpha : float
        α [1/s], the mass-proportional part, ≥ 0 (``rayleigh.alpha``; default 0).
    beta : float
        β [s], the stiffness-proportional part, ≥ 0 (``rayleigh.beta``; default 0).
    """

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

    Parameters
    ----------
    weights : Weights
        The energy form (2.8) (``control.weights``); used unless ``Qd``, ``Qv``, ``R`` are given.
    Qd, Qv, R : tuple of float, optional
        Explicit diagonal weights of (3.7), one per mode (a case uses the first n_m and needs at
        least n_m): Qd, Qv ≥ 0, R > 0 (R weights the modal controls U = B̂F_a, not the actuators).
        All three or none.
    damping_ratio : float or tuple of float, optional
        Passive modal damping ratio ζ ≥ 0, one for every mode or one per mode: Δᵢᵢ = 2ζᵢωᵢ
        (``control.damping_ratio``).  Excludes ``rayleigh``.
    rayleigh : Rayleigh, optional
        Passive Rayleigh damping (``control.rayleigh``).
    outputs : tuple of str
        Output DOFs (DOF references, ``"27.ux"``) drawn by ``control --plots`` and compared by the
        verification stage when ``[verification].outputs`` is not given (``control.outputs``).
    t_end : float, optional
        Time span [s], > 0, of the ``control --plots`` figures, and the verification's duration when
        ``[verification].t_end`` is not given (``control.t_end``); None: 1.5·t_ef for the figures.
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
    """Sensor DOFs of a case (Appendix A): displacement and velocity sensors; ``cases[i].sensors``.

    They give C̃ of (A.1), one row per position sensor then one per velocity sensor, in the listed
    order; the sensor gains G of (A.7) need at least n_m distinct DOFs in each list.

    Parameters
    ----------
    position : tuple of str
        DOF references measured as displacements (``sensors.position``).
    velocity : tuple of str
        DOF references measured as velocities (``sensors.velocity``).
    """

    position: tuple[str, ...] = ()
    velocity: tuple[str, ...] = ()

    def __post_init__(self):
        _set(self, "position", strings(self.position, "sensors.position"))
        _set(self, "velocity", strings(self.velocity, "sensors.velocity"))


@dataclass(frozen=True, kw_only=True)
class Case:
    """One ``[[cases]]`` entry: an actuator set, n_m, initial state, control settings.

    Errors name ``<field>.<key>`` (``cases[2].modes``).

    Parameters
    ----------
    name : str
        The case's name (non-empty), used by ``--case`` and the ``case`` keys of other sections.
    actuators : tuple of str
        The actuator set: names of the study's actuators, none listed twice.
    modes : int
        n_m ≥ 1: the first n_m modes are controlled.
    control : ControlSettings
        ``[control]`` merged with the case's own control keys.
    initial_modal : tuple of float, optional
        η(0), exactly n_m values.  Excludes ``initial_displacement``; without either,
        η(0) = (1, …, 1) is assumed (and said).
    initial_modal_velocity : tuple of float, optional
        η̇(0), exactly n_m values; default zero.  Excludes ``initial_velocity``.
    initial_displacement : mapping of str to float, optional
        q(0) as ``{DOF: value}`` [m, rad], projected on the case's modes by (3.6a), η(0) = ΦᵀM q(0).
    initial_velocity : mapping of str to float, optional
        q̇(0) as ``{DOF: value}`` [m/s, rad/s], projected as η̇(0) = ΦᵀM q̇(0).
    sensors : Sensors, optional
        The measured DOFs (at least n_m distinct DOFs in each list); None: no sensor gains.
    horizon : float, optional
        t_f [s], > 0, of this case's maneuver; it replaces ``[maneuver].horizon``.
    field : str
        Where the case came from, for messages (``"cases[2]"``).
    """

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
    field: str = "control"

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
        if self.sensors is not None:
            _enough_sensors(self.sensors, n_m, at("sensors"), f"case {short(self.name, 40)}")
        _optional(self, "horizon", number, at("horizon"), "positive")


def _enough_sensors(s: Sensors, n_m: int, where: str, whose: str) -> None:
    """The sensor gains G of (A.7) need C̃ = [C_dΦ 0; 0 C_vΦ] (A.1) of full column rank 2n_m
    (:func:`cmsoc.control.sensors.observability`): C_dΦ and C_vΦ each of rank n_m, so at least n_m
    position and n_m velocity sensors on distinct DOFs.  Fewer observe no model's modes: refused when
    the study is built, before any work (a set of enough sensors that still misses a mode is the control
    stage's diagnostic, which needs the modes)."""
    n_p, n_v = len(set(s.position)), len(set(s.velocity))
    if n_p >= n_m and n_v >= n_m:
        return
    distinct = " on distinct DOFs" if (n_p, n_v) != (len(s.position), len(s.velocity)) else ""
    raise InputError(where, f"{n_p} position and {n_v} velocity sensors{distinct} cannot observe the "
                            f"{n_m} controlled modes of {whose}: the observer (A.6) needs at least {n_m} of each "
                            f"(C̃ of rank 2n_m = {2 * n_m}); add sensors or control fewer modes")


@dataclass(frozen=True, kw_only=True)
class VerificationSettings:
    """``[verification]``: the transient check of the control stage (§3.4, Appendix C).

    Parameters
    ----------
    modes : int, optional
        n_v, the modes of the verification model, n_m ≤ n_v ≤ n_dof (checked by the stage);
        None: chosen by the stage (every mode up to 3·ω_{n_m}, at least n_m + 2, at most the
        model's modes).
    method : str
        ``"modal"`` (each modal equation integrated exactly) or ``"newmark"`` (Newmark average
        acceleration, or HHT-α, on the full model).
    dt : float
        Time step Δt [s], > 0: the output grid of ``modal``, the integration step of ``newmark``.
    t_end : float, optional
        Duration [s], > 0; None: the case's control ``t_end``, else ``FALLBACK_T_END`` (0.4 s).
    case : str, optional
        The case to verify; None: ``verify --case`` names it, else every case runs.
    load_step : float or tuple of (float, float), optional
        Sample the force at this step h [s] and interpolate linearly in between (Figure C-4), or a
        schedule of ``(h, until)`` pairs; None: the exact force.
    hht_alpha : float
        α of HHT-α, −⅓ ≤ α ≤ 0 (``newmark`` only; 0: plain Newmark).
    initial_loads : mapping of str to float, optional
        Nodal loads F_dist [N] by DOF reference: the initial state is then the static deformation
        q0 = K⁻¹F_dist at rest (replacing the case's initial state).
    outputs : tuple of str
        The DOFs whose displacements are compared; empty: the case's control ``outputs``.
    """

    modes: int | None = None
    method: str = "modal"
    dt: float = 1e-4
    t_end: float | None = None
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
    """``[maneuver]``: the finite-horizon maneuver of §4.2.

    Parameters
    ----------
    horizon : float, optional
        t_f [s], > 0; a case's own ``horizon`` replaces it.
    case : str, optional
        The case that gives the actuators, modes, weights, damping, x(0) and outputs.
    method : str
        ``"exact"`` (the two-point boundary value problem, with a collocation check),
        ``"collocation"`` (CasADi direct collocation) or ``"qp"`` (a QP on a grid, with the limits).
    force_limit : float, optional
        F_max [N], > 0: |F_a| ≤ F_max for every actuator (``qp`` only).
    output_limits : mapping of str to float, optional
        ``{DOF: limit}``, limits > 0 in the DOFs' units: |q| ≤ limit at the grid points (``qp`` only).
    nodes : int, optional
        N, the intervals of ``collocation``, ``qp`` and the collocation check; None: from the
        horizon, max(100, ⌈20·t_f·ω_max/2π⌉).
    """

    horizon: float | None = None
    case: str | None = None
    method: str = "exact"
    force_limit: float | None = None
    output_limits: Mapping[str, float] | None = None
    nodes: int | None = None

    def __post_init__(self):
        _optional(self, "horizon", number, "maneuver.horizon", "positive")
        _optional(self, "case", text, "maneuver.case")
        one_of(self.method, MANEUVER_METHODS, "maneuver.method")
        _optional(self, "force_limit", number, "maneuver.force_limit", "positive")
        _optional(self, "output_limits", _dof_numbers, "maneuver.output_limits", "positive")
        _optional(self, "nodes", integer, "maneuver.nodes", "posint")


@dataclass(frozen=True, kw_only=True)
class Symmetry:
    """A mirror plane ``axis = at`` for the search's mirror-image skipping (``search.symmetry``).

    Parameters
    ----------
    axis : str
        ``"x"``, ``"y"`` or ``"z"``: the coordinate the plane is normal to.
    at : float
        The plane's coordinate [m].
    """

    axis: str
    at: float

    def __post_init__(self):
        if self.axis not in SYMMETRY_AXES or isinstance(self.at, bool) or not isinstance(self.at, numbers.Real):
            raise InputError("search.symmetry", 'must be a table { axis = "x" | "y" | "z", at = coordinate }')
        _set(self, "at", number(self.at, "search.symmetry.at"))


@dataclass(frozen=True, kw_only=True)
class SearchRegion:
    """One ``[[search.regions]]`` table: at most ``max`` (or exactly ``exact``) of the chosen actuators
    among ``candidates`` (python-sensors' "at most / exactly k per region").

    Parameters
    ----------
    name : str
        The region's name (unique among the regions).
    candidates : tuple of str
        Candidate names (checked against the search's candidates when they are built).
    max : int, optional
        At most this many chosen in the region (≥ 0).
    exact : int, optional
        Exactly this many (≥ 0); exactly one of ``max`` and ``exact``.
    field : str
        The TOML path for messages (``search.regions[i]``).
    """

    name: str
    candidates: tuple[str, ...]
    max: int | None = None
    exact: int | None = None
    field: str = "search.regions"

    def __post_init__(self):
        _set(self, "name", text(self.name, f"{self.field}.name"))
        names = strings(self.candidates, f"{self.field}.candidates")
        if not names:
            raise InputError(f"{self.field}.candidates", "must list at least one candidate")
        if len(set(names)) != len(names):
            raise InputError(f"{self.field}.candidates", "a candidate is listed twice")
        _set(self, "candidates", names)
        if (self.max is None) == (self.exact is None):
            raise InputError(f"{self.field}", "give exactly one of max = n (at most n chosen here) and exact = n")
        key = "max" if self.exact is None else "exact"
        n = integer(getattr(self, key), f"{self.field}.{key}")
        if n < 0:
            raise InputError(f"{self.field}.{key}", f"must not be negative, got {n}")
        _set(self, key, n)

    @property
    def count(self) -> int:
        """The count: ``max`` or ``exact``."""
        return self.max if self.exact is None else self.exact


def _regions(v: Any) -> tuple[SearchRegion, ...]:
    """``search.regions``: SearchRegion objects (or mappings of their fields), names unique."""
    if isinstance(v, (str, bytes, Mapping)) or not hasattr(v, "__iter__"):
        raise InputError("search.regions", "must be a list of tables { name, candidates, max | exact }")
    out = []
    for i, item in enumerate(v):
        if isinstance(item, Mapping):
            unknown = sorted(set(item) - {"name", "candidates", "max", "exact"})
            if unknown:
                raise InputError(f"search.regions[{i}].{unknown[0]}", "unknown key (name, candidates, max, exact)")
            if "name" not in item or "candidates" not in item:
                raise InputError(f"search.regions[{i}]", "needs name and candidates")
            item = SearchRegion(**item, field=f"search.regions[{i}]")
        _instance(item, SearchRegion, f"search.regions[{i}]")
        out.append(item)
    names = [r.name for r in out]
    for i, name in enumerate(names):
        if name in names[:i]:
            raise InputError(f"search.regions[{i}].name", f"duplicate region name {name!r}")
    return tuple(out)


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
    stroke [m] (optional) and its cost (optional, for ``decide = "cost"``).

    Parameters
    ----------
    name : str
        The type's name (the table's key), as ``search.actuator`` names it.
    force : float
        Peak force [N], > 0, push and pull (required).
    stroke : float, optional
        Largest elongation [m], > 0.
    cost : float, optional
        The type's cost, ≥ 0 (``decide = "cost"`` ranks sets by their catalogue cost).
    """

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
    """``[search]``: the placement search (docs/config.md, ``[search]``; the method: docs/search.md).

    Each field is the TOML key of the same name (``search.<key>`` in messages).

    Parameters
    ----------
    modes : tuple of int
        n_m: the mode counts, each searched separately (positive integers; default (3,)).
    actuators : tuple of int
        n_a: the actuator counts; each (n_m, n_a) pair is a group, ranked and bounded on its own
        (default (1,)).
    candidates : str or tuple of str
        What can be an actuator: ``"members"``, ``"node_pairs"``, ``"keypoint_pairs"``,
        ``"positions"`` (ss_beam), or names of the study's actuators.
    max_length : float, optional
        ``members``, ``node_pairs``, ``keypoint_pairs`` only: members / pairs at most this long [m].
    sections : tuple of str, optional
        ``members`` only: the lines of these sections; None: every line.
    positions : int
        ``positions`` only: N equally spaced interior points x = iL/(N+1) (at most MAX_CANDIDATES).
    top : int
        K: the feasible checked sets per group ranked in the tables (the recommended set is always
        shown).
    case : str, optional
        The reference case: its control settings, sensors and (``load = "case"``) initial state
        serve every checked set.
    exhaustive_limit : int
        The most sets per group that ``method = "auto"`` enumerates (else branch and bound).
    seed : int
        Seed (≥ 0) of the local search and of the plot sample: the same seed, the same result.
    chunk_size : int
        Sets scored per chunk of the exhaustive search (bounds its memory).
    symmetry : Symmetry, optional
        A mirror plane of the structure: a set whose mirror image is a lexicographically smaller
        set is skipped (not checked: give it only for a symmetric structure).
    method : str
        ``"auto"``, ``"exhaustive"``, ``"branch_and_bound"`` or ``"local"`` (the multi-start swap
        heuristic; the reader also takes the first wave's ``"optimiser"``).
    merge_equivalent : bool
        Search one candidate of each class of equal (up to sign) participation rows.
    objective : str
        ``"score"`` (s = |ln λ| + ln κ) or ``"kappa"`` (least κ): what the best set and the bound
        refer to.
    time_limit : float, optional
        Seconds per group for branch and bound, > 0; reached, the group reports its proven bound
        and gap.
    exclude : tuple of str
        Candidate names never used.
    require : tuple of str
        Candidate names every set contains (at most min(n_a), none also in ``exclude``).
    force_limit : float or str, optional
        The largest peak force per actuator of the control stage [N], > 0, or ``"capacity"``: each
        actuator's member capacity (``capacity_code``).  Sets over it are infeasible.
    scheduler : str, optional
        A Dask scheduler's address ``tcp://host:port`` for the exhaustive route.
    workers : int
        Local Dask worker processes for the exhaustive route (1: in process).
    load : str
        The load the forces and strokes belong to: ``"case"`` (the reference case's initial state),
        ``"envelope"`` (the worst initial state of mechanical energy ``energy``) or ``"none"`` (the
        objective only, no control stage; the reader's default for a study without cases).
    energy : float, optional
        The envelope's impact energy [J], > 0; required with ``load = "envelope"``, refused otherwise.
    stroke_limit : float, optional
        The largest peak elongation of an actuator [m], > 0.
    settling_time_max : float, optional
        The largest slowest settling time t_ef = 3.5/α_min allowed [s], > 0.
    require_stable : bool
        Sets whose sensor feedback (the reference case's ``sensors``, (A.7)) is unstable on the
        residual modes of the verification model are infeasible.
    decide : str
        The criterion that picks the recommended set among the feasible checked sets:
        ``"score"``, ``"peak_force"``, ``"settling_time"``, ``"cost"`` or ``"stroke"``.
    check_top : int, optional
        How many of the best sets by the objective go through the control stage; None: ``top``
        without limits and with ``decide = "score"``, else min(max(5·top, top + 20), 200).
    robust : str
        ``"nominal"`` (the model as given) or ``"worst"``: a set's κ (and score) is its worst over
        the nominal model and every ``[[scenarios]]`` model.
    near_optimal : float, optional
        ε ≥ 0: also list every set with κ ≤ (1 + ε)·κ* (``objective = "kappa"``) or
        score ≤ score* + ε [nats] (``objective = "score"``).
    near_optimal_max : int
        The most sets the near-optimal catalogue keeps (at most NEAR_OPTIMAL_LIMIT).
    capacity_code : str
        How a member's axial resistance is found: ``"euler"``, ``"en1993"`` or ``"aisc360"``.
    gamma_m : tuple of (float, float)
        The partial factors (γ_M0, γ_M1) of ``en1993``, each > 0.
    actuator : tuple of str
        Actuator types (``actuator_types`` names) every candidate may get, first (cheapest) first:
        each set gets the first that satisfies every limit.
    actuator_types : mapping of str to ActuatorType
        The ``[actuator_types]`` catalogue.
    tune : str
        ``"none"``, or ``"effort"``: each checked set's effort weight is scaled so that its largest
        utilisation is 1 (needs a limit and a load).
    bundles : str
        ``"none"``, or ``"node"``: the candidates at one node (its translations) are chosen or dropped
        together, a bundle counting as many actuators as it has (:mod:`cmsoc.engine.rules`).
    regions : tuple of SearchRegion
        ``[[search.regions]]``: at most / exactly so many chosen among given candidates.
    min_distance : float, optional
        [m]: no two chosen candidates (of different bundles) closer than this (members and pairs
        by their midpoints, point actuators by their node, beam positions by x).
    """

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
    method: str = "auto"
    merge_equivalent: bool = False
    objective: str = "score"
    time_limit: float | None = None
    exclude: tuple[str, ...] = ()
    require: tuple[str, ...] = ()
    force_limit: float | str | None = None
    scheduler: str | None = None
    workers: int = 1
    load: str = "case"
    energy: float | None = None
    stroke_limit: float | None = None
    settling_time_max: float | None = None
    require_stable: bool = False
    decide: str = "score"
    check_top: int | None = None
    robust: str = "nominal"
    near_optimal: float | None = None
    near_optimal_max: int = 10_000
    capacity_code: str = "euler"
    gamma_m: tuple[float, float] = (1.0, 1.0)
    actuator: tuple[str, ...] = ()
    actuator_types: Mapping[str, ActuatorType] = field(default_factory=dict)
    tune: str = "none"
    bundles: str = "none"
    regions: tuple[SearchRegion, ...] = ()
    min_distance: float | None = None

    def __post_init__(self):
        self._check_design()
        self._check_rules()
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

    def _check_rules(self) -> None:
        """bundles, regions, min_distance (issue 32): the candidates' names are checked when built."""
        from .choices import BUNDLE_KINDS

        one_of(self.bundles, BUNDLE_KINDS, "search.bundles")
        if self.bundles == "node" and self.candidates_kind in ("members", "node_pairs", "keypoint_pairs", "positions"):
            raise InputError("search.bundles", "'node' bundles the translations of a node: candidates = \"translations\" "
                                               f"(or a list of point actuators), not {self.candidates_kind!r}")
        _set(self, "regions", _regions(self.regions))
        _optional(self, "min_distance", number, "search.min_distance", "positive")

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
                raise InputError(f"search.{given[0]}", 'needs the control stage, but load = "none" (the default '
                                                       "for a study without a case) states no load: give "
                                                       'case = "<name>" (a case with an initial state) or '
                                                       'load = "envelope" with energy = <J>')

    @property
    def candidates_kind(self) -> str:
        return self.candidates if isinstance(self.candidates, str) else "list"

    def role(self, cls):
        """This table's part for one role (:data:`SEARCH_ROLES`): the fields of ``cls``, as set here."""
        from dataclasses import fields

        return cls(**{f.name: getattr(self, f.name) for f in fields(cls)})

    @property
    def candidate_role(self) -> CandidateRole:
        return self.role(CandidateRole)

    @property
    def method_role(self) -> MethodRole:
        return self.role(MethodRole)

    @property
    def execution(self) -> ExecutionRole:
        return self.role(ExecutionRole)

    @property
    def decision(self) -> DecisionRole:
        return self.role(DecisionRole)


# -- [search] by role ---------------------------------------------------------------------------------
# The [search] table stays flat (its keys are the users'); the code that uses it takes only its role's part:
# the candidates, the search (method, limits, objective), its execution and the decision.

@dataclass(frozen=True, kw_only=True)
class _SearchRole:
    """A role's part of ``[search]``: its fields are the SearchSettings fields of the same names, checked by
    SearchSettings (the other keys at their defaults) however the role is built."""

    def __post_init__(self):
        from dataclasses import fields

        checked = SearchSettings(**{f.name: getattr(self, f.name) for f in fields(self)})
        for f in fields(self):
            _set(self, f.name, getattr(checked, f.name))


@dataclass(frozen=True, kw_only=True)
class CandidateRole(_SearchRole):
    """Which candidate actuators a search ranks (:mod:`cmsoc.placement.candidates`).

    Parameters
    ----------
    candidates : str or tuple of str
        ``search.candidates``: a kind or a list of actuator names.
    max_length : float or None
        ``search.max_length`` [m].
    sections : tuple of str or None
        ``search.sections``.
    positions : int
        ``search.positions`` (ss_beam).
    symmetry : Symmetry or None
        ``search.symmetry``.
    merge_equivalent : bool
        ``search.merge_equivalent``.
    exclude, require : tuple of str
        ``search.exclude``, ``search.require``.
    bundles : str
        ``search.bundles``.
    regions : tuple of SearchRegion
        ``search.regions``.
    min_distance : float or None
        ``search.min_distance`` [m].
    """

    candidates: str | tuple[str, ...] = "members"
    max_length: float | None = None
    sections: tuple[str, ...] | None = None
    positions: int = 99
    symmetry: Symmetry | None = None
    merge_equivalent: bool = False
    exclude: tuple[str, ...] = ()
    require: tuple[str, ...] = ()
    bundles: str = "none"
    regions: tuple[SearchRegion, ...] = ()
    min_distance: float | None = None


@dataclass(frozen=True, kw_only=True)
class MethodRole(_SearchRole):
    """How a search runs and what it proves: the groups, the method, its limits and the objective — all
    the search methods read (:class:`cmsoc.placement.methods.GroupProblem`).

    Parameters
    ----------
    modes, actuators : tuple of int
        ``search.modes`` (n_m) and ``search.actuators`` (n_a): the groups.
    method : str
        ``search.method``.
    objective : str
        ``search.objective`` (:mod:`cmsoc.placement.objective`).
    time_limit : float or None
        ``search.time_limit`` [s].
    exhaustive_limit, chunk_size, seed : int
        ``search.exhaustive_limit``, ``search.chunk_size``, ``search.seed``.
    near_optimal : float or None
        ``search.near_optimal``.
    near_optimal_max : int
        ``search.near_optimal_max``.
    top : int
        ``search.top``: the sets ranked.
    check_top : int or None
        ``search.check_top``: the sets kept for the control stage (the decision's), which the methods'
        tally must hold.
    robust : str
        ``search.robust``: the nominal model or the worst case over the scenarios.
    """

    modes: tuple[int, ...] = (3,)
    actuators: tuple[int, ...] = (1,)
    method: str = "auto"
    objective: str = "score"
    time_limit: float | None = None
    exhaustive_limit: int = 5_000_000
    chunk_size: int = 1 << 20
    seed: int = 0
    near_optimal: float | None = None
    near_optimal_max: int = 10_000
    top: int = 10
    check_top: int | None = None
    robust: str = "nominal"


@dataclass(frozen=True, kw_only=True)
class ExecutionRole(_SearchRole):
    """Where a search runs: in-process, on local Dask workers or on a scheduler.

    Parameters
    ----------
    scheduler : str or None
        ``search.scheduler``: a Dask scheduler's address.
    workers : int
        ``search.workers`` / ``--workers``: local worker processes (1: in-process).
    """

    scheduler: str | None = None
    workers: int = 1

    @property
    def distributed(self) -> bool:
        """A scheduler or more than one local worker: the Dask routes."""
        return self.scheduler is not None or self.workers > 1


@dataclass(frozen=True, kw_only=True)
class DecisionRole(_SearchRole):
    """What the best sets are checked against and how one is recommended (:mod:`cmsoc.placement.checks`,
    :mod:`cmsoc.placement.decision`).

    Parameters
    ----------
    case : str or None
        ``search.case``: the reference case (the load's initial state, weights, sensors).
    load : str
        ``search.load``.
    energy : float or None
        ``search.energy`` [J].
    force_limit : float or str or None
        ``search.force_limit`` [N] or ``"capacity"``.
    stroke_limit, settling_time_max : float or None
        ``search.stroke_limit`` [m], ``search.settling_time_max`` [s].
    require_stable : bool
        ``search.require_stable``.
    decide : str
        ``search.decide``.
    check_top : int or None
        ``search.check_top``.
    capacity_code : str
        ``search.capacity_code``.
    gamma_m : tuple of float
        ``search.gamma_m``.
    actuator : tuple of str
        ``search.actuator``.
    actuator_types : mapping of str to ActuatorType
        ``[actuator_types]``.
    tune : str
        ``search.tune``.
    robust : str
        ``search.robust`` (the robust check of the forces).
    """

    case: str | None = None
    load: str = "case"
    energy: float | None = None
    force_limit: float | str | None = None
    stroke_limit: float | None = None
    settling_time_max: float | None = None
    require_stable: bool = False
    decide: str = "score"
    check_top: int | None = None
    capacity_code: str = "euler"
    gamma_m: tuple[float, float] = (1.0, 1.0)
    actuator: tuple[str, ...] = ()
    actuator_types: Mapping[str, ActuatorType] = field(default_factory=dict)
    tune: str = "none"
    robust: str = "nominal"


SEARCH_ROLES = (CandidateRole, MethodRole, ExecutionRole, DecisionRole)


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
    (:func:`cmsoc.placement.scenarios.scenario_model`).

    Parameters
    ----------
    name : str
        The scenario's name (non-empty, unique in the study); reports and errors use it.
    scale : mapping of str to float
        Property -> factor (> 0, finite), at least one (``scenarios[i].scale``).
    field : str
        Where the scenario came from, for messages (``"scenarios[1]"``).
    """

    name: str
    scale: Mapping[str, float]
    field: str = "scenarios"

    def parts(self) -> dict:
        """Each scale key split as :func:`scale_key` does: {key: (table, name, property)}."""
        return {k: scale_key(k, f"{self.field}.scale") for k in self.scale}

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
    directly.  It is data only: its modes and its scenarios' models are its
    :func:`cmsoc.analysis.analysis` (computed once, shared by the stages).

    Parameters
    ----------
    model : StructureModel
        The structure (:func:`cmsoc.build_model`, :func:`cmsoc.frame_from_arrays`,
        :func:`cmsoc.model_from_matrices`).
    actuators : mapping of str to Actuator
        The named actuators (``[actuators]``).
    cases : tuple of Case
        The ``[[cases]]``.
    control : ControlSettings
        ``[control]``: the defaults every case starts from.
    search : SearchSettings, optional
        ``[search]``; None: no placement search.
    maneuver : ManeuverSettings, optional
        ``[maneuver]``.
    verification : VerificationSettings, optional
        ``[verification]``; None: the stage's defaults.
    title : str
        The configuration's ``title`` (empty: the file name is shown).
    path : Path
        The configuration file; its name is what errors are reported against (:attr:`name`).
    mode_count : int
        The modes computed, ≥ 1 (default 6): the reader takes the largest of ``modes.count``, every
        case's ``modes``, the search's and the verification's, capped at the model's modes.
    sign_dofs : tuple of str, optional
        ``modes.sign_dofs``: entry i makes mode i positive at that DOF (a leading ``-``: negative);
        None: the default sign rule.
    scenarios : tuple of Scenario
        The ``[[scenarios]]`` of robust placement (names unique).
    tables : mapping of str to Any, optional
        The configuration's tables as read, read-only (a scenario rebuilds the model from a copy);
        None: a model built in Python.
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
    tables: Mapping[str, Any] | None = None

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
        ref = next((c for c in self.cases if self.search is not None and c.name == self.search.case), None)
        if ref is not None and ref.sensors is not None:       # the search's groups close the loop on its sensors
            _enough_sensors(ref.sensors, max(self.search.modes), f"{ref.field}.sensors",
                            f"the search's groups (search.modes; reference case {short(ref.name, 40)})")
        if self.search is not None and self.search.robust == "worst" and not scenarios:
            raise InputError("search.robust", 'robust = "worst" needs [[scenarios]] (the perturbed models to take '
                                              "the worst over)")

    @property
    def name(self) -> str:
        """The file name errors are reported against."""
        return self.path.name

    @property
    def modes(self) -> Modes:
        """The first ``mode_count`` modes — a view of ``cmsoc.analysis.analysis(study).modes`` (computed once,
        kept by the analysis, not by the study)."""
        from .analysis import analysis

        return analysis(self).modes

    def case(self, name: str) -> Case:
        for c in self.cases:
            if c.name == name:
                return c
        raise InputError("--case", f"unknown case {name!r} (cases: {', '.join(c.name for c in self.cases) or 'none'})",
                         file=self.name)

    def actuator_list(self, names) -> list[Actuator]:
        return [self.actuators[n] for n in names]
