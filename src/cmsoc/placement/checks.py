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
from dataclasses import dataclass

import numpy as np

from ..capacity import MemberCapacity, member_capacity
from ..errors import InputError
from .decision import Limits, Spillover, check_limits


@dataclass(frozen=True)
class Load:
    """Which initial state the checked sets' forces and strokes belong to."""

    kind: str                       # "case" | "envelope"
    case: str | None = None         # the reference case
    energy: float | None = None     # J, envelope
    source: str = ""                # case: "initial_modal" | "initial_displacement" | "initial_velocity"

    def words(self) -> str:
        if self.kind == "envelope":
            return (f"envelope: the worst initial modal state of energy {self.energy:g} J "
                    "(½Σ(ω_k²η_k² + η̇_k²); every force and stroke at its own worst state)")
        what = {"initial_modal": "η(0)", "initial_displacement": "initial displacement",
                "initial_velocity": "initial velocity"}.get(self.source, "initial state")
        return f"case {self.case}: its {what}"

    def to_dict(self) -> dict:
        return {"kind": self.kind, "case": self.case, "energy": self.energy, "text": self.words()}


def stated_load(study, settings) -> Load:
    """The load of ``[search]`` (checked before any work: a case must give an initial state)."""
    if settings.load == "envelope":
        return Load("envelope", settings.case, settings.energy)
    if settings.case is None:
        raise InputError("search.case", 'load = "case" needs a reference case with an initial state: give '
                                        'case = "<name>", or load = "envelope" with energy = <J>', file=study.name)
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
    caps = [member_capacity(model, a) for a in c.actuators]
    f = settings.force_limit
    if f == "capacity":
        missing = [c.names[i] for i, cap in enumerate(caps) if cap is None]
        if missing:
            shown = ", ".join(missing[:3]) + (f" and {len(missing) - 3} more" if len(missing) > 3 else "")
            raise InputError("search.force_limit", f'"capacity" needs a member capacity for every candidate; '
                                                   f"{len(missing)} have none ({shown}): give the material a "
                                                   "yield_stress, use member actuators, or a force limit in N")
        limits = [cap.capacity for cap in caps]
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
    """The set of ``row`` through the control stage under the load: (ControlCase, Check)."""
    from ..cases import control_case, sensor_spillover

    n_m = c.participation.shape[1]
    acts = [c.actuators[i] for i in row.indices]
    case = case_for(base, row, n_m, setup.load)
    cc = control_case(study, case, cross_check=False, actuators=acts)
    caps = [setup.capacities[i].capacity if setup.capacities[i] is not None else None for i in row.indices]
    flim = [setup.force_limits[i] for i in row.indices]
    if cc.law is None:
        return cc, check_limits(row.actuators, setup.limits, solved=False, capacities=caps, force_limits=flim,
                                diagnostic=cc.diagnostic)
    if setup.load.kind == "envelope":
        peaks, strokes, cost = envelope_figures(cc, study.modes_upto(n_m).omega[:n_m], setup.load.energy)
    else:
        peaks, strokes, cost = cc.peak_forces, cc.peak_strokes, cc.cost
    spill = None
    if setup.sensors:
        loop, n_v, note = sensor_spillover(study, case, cc, acts)
        spill = Spillover(None if loop is None else bool(loop.stable),
                          None if loop is None else float(loop.max_real_part), n_v, note)
    return cc, check_limits(row.actuators, setup.limits, solved=True, peak_forces=peaks, strokes=strokes,
                            capacities=caps, force_limits=flim, t_ef=cc.t_ef, cost=cost, spillover=spill,
                            diagnostic=cc.diagnostic)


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
