"""The checked sets of a search group: each through the control stage under the stated load.

For a candidate set the control stage (:func:`cmsoc.cases.control_case`, the
reference case's weights and damping) gives the closed loop ẋ = A_cl x on
x = (η, η̇) and the forces F_a = −G x.  Under the search's load:

* ``case`` — the reference case's initial state x0: peak forces
  max_t |F_a,j(t)|, peak strokes max_t |b_jᵀ q(t)| = max_t |B̂_jᵀ η(t)| and the
  cost J = ½ x0ᵀ P x0 (3.7);
* ``envelope`` — every x0 of energy ½ x0ᵀ W x0 = E, W = diag(ω², 1): the worst
  peak of each force and stroke (:func:`cmsoc.envelope.energy_envelope`) and the
  worst cost  max J = E · λ_max(W^{-1/2} P W^{-1/2}).

Each actuator's member capacity (:mod:`cmsoc.capacity`), and — where the
reference case has sensors — the sensor-feedback loop closed on the residual
modes (:func:`cmsoc.cases.sensor_spillover`) complete the figures the limits
are checked against (:func:`cmsoc.placement.decision.check_limits`).
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

import numpy as np

from ..analysis import analysis
from ..capacity import AxialCheck, MemberCapacity, member_capacity
from ..errors import InputError
from .decision import Limits, Spillover, check_limits


@dataclass(frozen=True)
class Load:
    """Which initial state the checked sets' forces and strokes belong to."""

    kind: str                       # "case" | "envelope" | "none"
    case: str | None = None         # the reference case
    energy: float | None = None     # J, envelope
    source: str = ""                # case: "initial_modal" | "initial_displacement" | "initial_velocity"

    def words(self) -> str:
        if self.kind == "none":
            return NO_LOAD_WORDS
        if self.kind == "envelope":
            return (f"envelope: the worst initial modal state of energy {self.energy:g} J "
                    "(½Σ(ω_k²η_k² + η̇_k²); every force and stroke at its own worst state)")
        what = {"initial_modal": "η(0)", "initial_displacement": "initial displacement",
                "initial_velocity": "initial velocity"}.get(self.source, "initial state")
        return f"case {self.case}: its {what}"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "case": self.case, "energy": self.energy, "text": self.words()}


NO_LOAD_WORDS = ('no load was stated: objective only (λ, κ, score), no control stage, no forces; to check '
                 'forces, strokes and limits give [search] case = "<name>" (a case with an initial state) or '
                 'load = "envelope" with energy = <J>')


def stated_load(study, settings) -> Load:
    """The load of ``[search]`` (checked before any work: a case must give an initial state).

    ``load = "none"``, and ``load = "case"`` without a case in a study that has none: no load (the
    objective only; :data:`NO_LOAD_WORDS` in every output)."""
    if settings.load == "none":
        return Load("none")
    if settings.load == "envelope":
        return Load("envelope", settings.case, settings.energy)
    if settings.case is None and not study.cases:
        try:                                  # the limits need a load: refused naming the field
            dataclasses.replace(settings, load="none")
        except InputError as err:
            raise err.with_file(study.name) from None
        return Load("none")
    if settings.case is None:
        raise InputError("search.case", 'load = "case" needs a reference case with an initial state: give '
                                        'case = "<name>", load = "envelope" with energy = <J>, or load = "none" '
                                        "(the objective only)", file=study.name)
    base = study.case(settings.case)
    source = ("initial_modal" if base.initial_modal is not None else
              "initial_displacement" if base.initial_displacement is not None else
              "initial_velocity" if base.initial_velocity is not None or base.initial_modal_velocity else None)
    if source is None:
        raise InputError("search.case", f"case {base.name!r} gives no initial state (initial_modal, "
                                        'initial_displacement): the forces would belong to no stated load; give '
                                        'one, or load = "envelope" with energy = <J>', file=study.name)
    return Load("case", base.name, None, source)


def check_coverage(study, settings, load: Load, n_m: int) -> None:
    """A case load must give a value for every controlled mode of the group (no silent fill)."""
    if load.kind != "case":
        return
    base = study.case(load.case)
    for key in ("initial_modal", "initial_modal_velocity"):
        vals = getattr(base, key)
        if vals is not None and len(vals) < n_m:
            raise InputError("search.case", f"case {base.name!r} gives {key} for {len(vals)} modes, but the "
                                            f"groups with n_m = {n_m} control {n_m}: give {n_m} values, an "
                                            'initial_displacement, or load = "envelope" with energy = <J>',
                             file=study.name)


def candidate_capacities(model, c, settings) -> tuple[list[MemberCapacity | None], list[float | None]]:
    """Each candidate's member capacity (None where it has none) and the force it is checked against."""
    caps = [member_capacity(model, a, settings.capacity_code, settings.gamma_m) for a in c.actuators]
    f = settings.force_limit
    if f == "capacity":
        missing = [c.names[i] for i, cap in enumerate(caps) if cap is None]
        if missing:
            shown = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
            raise InputError("search.force_limit", f'"capacity" needs a member capacity for every candidate; '
                                                   f"{len(missing)} have none ({shown}): give the material a "
                                                   "yield_stress, use member actuators, or a force limit in N")
        limits = [cap.capacity for cap in caps]     # euler: the symmetric figure; a code: see AxialCheck
    else:
        limits = [None if f is None else float(f)] * len(caps)
    return caps, limits


@dataclass(frozen=True)
class CheckSetup:
    """What every checked set of one group shares."""

    load: Load
    limits: Limits
    capacities: tuple                 # per candidate: MemberCapacity or None
    force_limits: tuple               # per candidate: N or None
    sensors: bool                     # the reference case has sensors: close the sensor loop
    code: str = "euler"               # capacity_code
    types: tuple = ()                 # ActuatorType, in the order tried (search.actuator)
    tune: str = "none"                # none | effort
    models: tuple = ()                # robust = "worst": ((label, Study), ...), the nominal first; () nominal only

    @property
    def robust(self) -> bool:
        return len(self.models) > 1


def setup_for(study, settings, load: Load, c, base) -> CheckSetup:
    """The :class:`CheckSetup` of one group's candidates (capacities by the code, the actuator types)."""
    caps, limits = candidate_capacities(study.model, c, settings)
    types = tuple(settings.actuator_types[name] for name in settings.actuator)
    return CheckSetup(load, Limits.of(settings), tuple(caps), tuple(limits), base.sensors is not None,
                      settings.capacity_code, types, settings.tune, robust_models(study, settings))


def robust_models(study, settings) -> tuple:
    """With ``robust = "worst"``: (("nominal", study), (scenario name, the study on the scenario's model), ...),
    each scenario study built once (its modes solved once, shared by every group); otherwise ()."""
    if getattr(settings, "robust", None) != "worst" or not study.scenarios:
        return ()
    from .scenarios import scenario_model

    out = [("nominal", study)]
    an = analysis(study)
    for sc in study.scenarios:
        out.append((sc.name, an.remember(("study", sc.name, tuple(sc.scale.items())),
                                         lambda sc=sc: dataclasses.replace(study, model=scenario_model(study, sc)))))
    return tuple(out)


def check_sensors(study, base, settings, n_m: int) -> None:
    """With ``require_stable``: the reference case's sensors must observe every modal state of the
    n_m controlled modes (C̃ = [C_dΦ 0; 0 C_vΦ] of rank 2n_m, (A.6)): too few sensors, or sensors that
    see a mode nowhere, are refused before any work (the gains G of (A.7) would exist for no set)."""
    if not settings.require_stable or base.sensors is None or not study.model.has_dofs:
        return
    from ..control import modal_sensor_matrix
    from ..cases import sensor_rows
    from ..tolerances import relative_rank

    s = base.sensors
    field = f"{base.field}.sensors" if getattr(base, "field", None) else "search.require_stable"
    if len(s.position) < n_m or len(s.velocity) < n_m:
        raise InputError(field, f"{len(s.position)} position and {len(s.velocity)} velocity sensors cannot "
                                f"observe the {n_m} controlled modes of the group (each needs at least n_m = {n_m}, "
                                "(A.6)): add sensors, or drop require_stable", file=study.name)
    rows = sensor_rows(study, base)
    C = modal_sensor_matrix(*rows, analysis(study).modes_upto(n_m).shapes[:, :n_m])
    rank = relative_rank(C, normalise_columns=False)
    if rank < 2 * n_m:
        raise InputError(field, f"the sensors observe rank {rank} of the {2 * n_m} modal states of the {n_m} "
                                "controlled modes (a mode they do not see): add or move sensors, or drop "
                                "require_stable", file=study.name)


def case_for(base, row, n_m: int, load: Load):
    """The reference case with the set's actuators and the group's n_m (its initial state cut to n_m)."""
    init = vel = None
    if load.kind == "case":
        init = tuple(base.initial_modal[:n_m]) if base.initial_modal is not None else None
        vel = tuple(base.initial_modal_velocity[:n_m]) if base.initial_modal_velocity is not None else None
        return dataclasses.replace(base, name="+".join(row.actuators), actuators=row.actuators, modes=n_m,
                                   initial_modal=init, initial_modal_velocity=vel)
    # envelope: the forces come from the energy ellipsoid; the case's own state is not used
    return dataclasses.replace(base, name="+".join(row.actuators), actuators=row.actuators, modes=n_m,
                               initial_modal=(1.0,) * n_m, initial_modal_velocity=None, initial_displacement=None,
                               initial_velocity=None)


def check_set(study, base, c, row, setup: CheckSetup):
    """The set of ``row`` through the control stage under the load: (ControlCase, Check).

    With actuator types, the first type (in ``search.actuator`` order) whose rating and stroke every
    limit admits is the set's; none: the one closest to its limits.  With ``tune = "effort"`` the
    effort weight is scaled per type so that the largest utilisation is 1 (:func:`tune_effort`)."""
    n_m = c.participation.shape[1]
    acts = [c.actuators[i] for i in row.indices]
    case = case_for(base, row, n_m, setup.load)
    types = setup.types or (None,)
    if setup.tune == "effort":
        tried = [tune_effort(study, case, c, row, acts, setup, t) for t in types]
    else:
        ccs = _controls(study, case, acts, setup)
        tried = [(ccs[0][2], _figures(study, case, c, row, acts, setup, ccs, t)) for t in types]
    for cc, chk in tried:
        if chk.feasible:
            return cc, chk
    solved = [(cc, chk) for cc, chk in tried if chk.solved]
    if not solved:
        return tried[0]
    return min(solved, key=lambda p: p[1].worst)


def _control(study, case, acts):
    from ..cases import control_case

    return control_case(study, case, cross_check=False, actuators=acts)


def _controls(study, case, acts, setup: CheckSetup) -> list:
    """The control stage of the set in every model: [(label, study, ControlCase)], the nominal first
    (robust = "worst": the nominal and every scenario model; otherwise the nominal only)."""
    models = setup.models or (("nominal", study),)
    return [(label, st, _control(st, case, acts)) for label, st in models]


def _raw_figures(study, case, acts, setup: CheckSetup, cc, n_m: int) -> dict:
    """One model's figures of a solved control case: peaks, strokes, cost, push/pull, t_ef, spillover."""
    from ..cases import sensor_spillover

    if setup.load.kind == "envelope":
        peaks, strokes, cost = envelope_figures(cc, analysis(study).modes_upto(n_m).omega[:n_m], setup.load.energy)
        push = pull = np.asarray(peaks, float)          # the ellipsoid is symmetric: both senses reach the peak
    else:
        peaks, strokes, cost = cc.peak_forces, cc.peak_strokes, cc.cost
        push, pull = cc.signed_peak_forces
    spill = None
    if setup.sensors:
        loop, n_v, note = sensor_spillover(study, case, cc, acts)
        spill = Spillover(None if loop is None else bool(loop.stable),
                          None if loop is None else float(loop.max_real_part), n_v, note)
    return {"peaks": np.asarray(peaks, float), "strokes": np.asarray(strokes, float), "cost": float(cost),
            "push": np.asarray(push, float), "pull": np.asarray(pull, float), "t_ef": cc.t_ef, "spill": spill}


def _worst_spillover(spills: list) -> Spillover | None:
    """The worst sensor loop over the models: one that cannot be closed, else the largest max Re λ."""
    labelled = [(lab, sp) for lab, sp in spills if sp is not None]
    if not labelled:
        return None
    bad = [(lab, sp) for lab, sp in labelled if sp.stable is None or sp.max_real is None]
    lab, sp = bad[0] if bad else max(labelled, key=lambda p: p[1].max_real)
    note = f"the worst of {len(spills)} models: {lab}" + (f"; {sp.note}" if sp.note else "")
    return dataclasses.replace(sp, note=note)


def _worst_figures(raws: list) -> dict:
    """The worst over the models [(label, raw)]: per actuator the largest peak, stroke, push and pull; the
    largest t_ef and cost; the worst spillover."""
    out = {k: np.max(np.vstack([r[k] for _, r in raws]), axis=0) for k in ("peaks", "strokes", "push", "pull")}
    out["cost"] = max(r["cost"] for _, r in raws)
    tefs = [r["t_ef"] for _, r in raws]
    out["t_ef"] = None if any(t is None for t in tefs) else max(tefs)
    out["spill"] = _worst_spillover([(lab, r["spill"]) for lab, r in raws])
    return out


def _robust_dict(raws: list, nominal_check) -> dict:
    """The robust_check field: K, the labels, the nominal figures, and each model's largest figures."""
    r0 = raws[0][1]
    acts = nominal_check.actuators
    per = lambda v: {a: float(x) for a, x in zip(acts, v)}
    nominal = {"peak_forces": per(r0["peaks"]), "strokes": per(r0["strokes"]), "t_ef": r0["t_ef"],
               "cost": r0["cost"], "utilisation": dict(nominal_check.utilisation) or None,
               "feasible": nominal_check.feasible, "violations": list(nominal_check.violations),
               "spillover": None if r0["spill"] is None else r0["spill"].to_dict()}
    models = [{"label": lab, "peak_force": float(np.max(r["peaks"])), "stroke": float(np.max(r["strokes"])),
               "t_ef": r["t_ef"], "cost": r["cost"],
               "max_real": None if r["spill"] is None else r["spill"].max_real} for lab, r in raws]
    return {"models": len(raws), "labels": [lab for lab, _ in raws], "words": robust_words(len(raws)),
            "nominal": nominal, "per_model": models}


def robust_words(k: int) -> str:
    return (f"worst over {k} models (the nominal and {k - 1} scenario{'s' if k > 2 else ''}): forces, strokes, "
            "utilisations, t_ef, cost and spillover")


def _figures(study, case, c, row, acts, setup: CheckSetup, ccs, atype=None, tuned=None):
    """The Check of one set (its control cases ``ccs`` = [(label, study, ControlCase)], the nominal first)
    with actuator type ``atype`` (or none).  Several models: every figure is the worst over them, the
    nominal's kept in ``robust``."""
    n_m = c.participation.shape[1]
    caps = [setup.capacities[i] for i in row.indices]
    cap_values = [cap.capacity if cap is not None else None for cap in caps]
    flim = [setup.force_limits[i] for i in row.indices]
    limits = setup.limits
    if atype is not None and atype.stroke is not None:
        limits = dataclasses.replace(limits, stroke=atype.stroke if limits.stroke is None
                                     else min(limits.stroke, atype.stroke))
    extra = dict(actuator_type=None if atype is None else atype.name,
                 type_cost=None if atype is None or atype.cost is None else atype.cost * len(acts), tuned=tuned)
    unsolved = [(lab, cc) for lab, _, cc in ccs if cc.law is None]
    if unsolved:
        lab, cc = unsolved[0]
        diag = cc.diagnostic if len(ccs) == 1 else f"in model {lab}: {cc.diagnostic or 'no solution'}"
        return check_limits(row.actuators, limits, solved=False, capacities=cap_values, force_limits=flim,
                            diagnostic=diag, **extra)
    raws = [(lab, _raw_figures(st, case, acts, setup, cc, n_m)) for lab, st, cc in ccs]
    diagnostic = ccs[0][2].diagnostic

    def build(f, robust=None):
        axial = tuple(AxialCheck(a, float(p), float(q), member=cap, member_limit=limits.force_capacity,
                                 rating=None if atype is None else atype.force,
                                 actuator_type=None if atype is None else atype.name,
                                 force_limit=limits.force, code=setup.code)
                      for a, p, q, cap in zip(row.actuators, f["push"], f["pull"], caps))
        directional = setup.code != "euler" or atype is not None
        return check_limits(row.actuators, limits, solved=True, peak_forces=f["peaks"], strokes=f["strokes"],
                            capacities=cap_values, force_limits=flim, t_ef=f["t_ef"], cost=f["cost"],
                            spillover=f["spill"], diagnostic=diagnostic, axial=axial, directional=directional,
                            robust=robust, **extra)

    if len(raws) == 1:
        return build(raws[0][1])
    nominal = build(raws[0][1])
    return build(_worst_figures(raws), _robust_dict(raws, nominal))


# -- design to the limit ---------------------------------------------------------------------------
TUNE_SCALE_RANGE = (1e-8, 1e8)        # the effort weight's scale is sought in this range (relative to the case's)
TUNE_RTOL = 1e-3                      # the tuned largest utilisation lies in [1 − TUNE_RTOL, 1] (the safe side)
TUNE_MAX_STEPS = 80


def scaled_case(case, scale: float):
    """The case with its effort weight multiplied by ``scale`` (R → scale·R, or weights.effort)."""
    ctl = case.control
    if ctl.explicit_weights:
        ctl = dataclasses.replace(ctl, R=tuple(scale * r for r in ctl.R))
    else:
        ctl = dataclasses.replace(ctl, weights=dataclasses.replace(ctl.weights, effort=scale * ctl.weights.effort))
    return dataclasses.replace(case, control=ctl)


def design_utilisation(chk) -> float:
    """The largest utilisation that tuning drives to 1: force (member, rating, force limit) and stroke."""
    if not chk.solved:
        return math.inf
    return max((v for k, v in chk.utilisation.items() if k in ("force", "stroke")), default=0.0)


def tune_effort(study, case, c, row, acts, setup: CheckSetup, atype=None):
    """Scale the effort weight so that the set's largest utilisation is 1 (to TUNE_RTOL): a bracket in
    log(scale) from 1 outwards by decades, then bisection in log(scale), one control stage (one Riccati
    solution) per step.  Returns (ControlCase, Check) at the tuned scale, its ``tuned`` {effort_scale,
    t_ef, cost, steps, reason}; a set that cannot reach 1 keeps the scale at the end of the range and
    says why."""
    lo_s, hi_s = TUNE_SCALE_RANGE
    steps = 0

    def at(scale):
        nonlocal steps
        steps += 1
        sc = scaled_case(case, scale)
        ccs = _controls(study, sc, acts, setup)
        return ccs[0][2], _figures(study, sc, c, row, acts, setup, ccs, atype), sc

    def done(cc, chk, sc, scale, reason=None):
        u = design_utilisation(chk)
        tuned = {"effort_scale": scale, "t_ef": chk.t_ef, "cost": chk.cost, "actuator_cost": chk.type_cost,
                 "utilisation": u if math.isfinite(u) else None, "steps": steps, "reached": reason is None,
                 "reason": reason}
        return cc, dataclasses.replace(chk, tuned=tuned)

    s = 1.0
    cc, chk, sc = at(s)
    u = design_utilisation(chk)
    if 1.0 - TUNE_RTOL <= u <= 1.0:
        return done(cc, chk, sc, s)
    # bracket: u decreases as the effort weight grows (smaller gains, smaller forces and strokes)
    start = (s, cc, chk, sc)
    if u > 1.0:                      # lo: a scale with u > 1; hi: a scale with u < 1
        lo, hi = _decades(at, start, hi_s, lambda v: v <= 1.0)
        if hi is None:
            return done(*lo[1:], lo[0], f"never within its limits: at {hi_s:g} × the effort weight the largest "
                                        f"utilisation is still {design_utilisation(lo[2]):.3g}")
    else:
        hi, lo = _decades(at, start, lo_s, lambda v: v > 1.0)
        if lo is None:
            return done(*hi[1:], hi[0], f"within its limits even at {lo_s:g} × the effort weight (largest "
                                        f"utilisation {design_utilisation(hi[2]):.3g}): the limits do not bind")
    return _bisect(at, done, lo, hi)


def _decades(at, start, end: float, crossed):
    """From ``start`` (scale, ControlCase, Check, case) a decade at a time towards ``end`` (up or down), until
    the utilisation has ``crossed`` 1: (the last point before, the first after — None when ``end`` is reached
    first)."""
    last, s = start, start[0]
    while s != end:
        s = min(s * 10.0, end) if end > s else max(s / 10.0, end)
        point = (s, *at(s))
        if crossed(design_utilisation(point[2])):
            return last, point
        last = point
    return last, None


def _bisect(at, done, lo, hi):
    """tune_effort's bisection in log(scale) between ``lo`` (u > 1) and ``hi`` (u < 1), each (scale,
    ControlCase, Check, case): at most TUNE_MAX_STEPS control stages."""
    for _ in range(TUNE_MAX_STEPS):
        mid = math.sqrt(lo[0] * hi[0])
        cc, chk, sc = at(mid)
        u = design_utilisation(chk)
        if 1.0 - TUNE_RTOL <= u <= 1.0:
            return done(cc, chk, sc, mid)
        if u > 1.0:
            lo = (mid, cc, chk, sc)
        else:
            hi = (mid, cc, chk, sc)
    s, cc, chk, sc = hi                 # the utilisation jumps across 1 (not continuous in the scale)
    return done(cc, chk, sc, s, f"the largest utilisation jumps across 1 near {s:.6g} × the effort weight "
                                f"({design_utilisation(chk):.4g} there): kept on the safe side")


def envelope_figures(cc, omega: np.ndarray, energy: float):
    """Worst peak forces, worst peak strokes and the worst cost over the energy ellipsoid."""
    from ..control import lyapunov_cost_matrix
    from ..cases import stroke_rows
    from ..envelope import energy_envelope

    law = cc.law
    n_a = law.gains.shape[0]
    rows = np.vstack([-law.gains, stroke_rows(cc.structural.B_hat)])
    env = energy_envelope(law.closed_loop, rows, omega, energy)
    P = law.riccati if law.riccati is not None else lyapunov_cost_matrix(cc.problem, law)
    w = np.concatenate([1.0 / omega, np.ones_like(omega)])          # W^{-1/2}
    cost = float(energy * np.linalg.eigvalsh((w[:, None] * P) * w[None, :]).max())   # max ½x0ᵀPx0 over ½x0ᵀWx0 = E
    return env.peaks[:n_a], env.peaks[n_a:], cost
