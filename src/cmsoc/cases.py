"""Running a configured case through the stages: the glue between a
:class:`~cmsoc.config.Study` and the numerical modules.  Notebooks and the
command line both call these functions.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import control as ctl
from .actuators import modal_input_matrix
from .config import Case, Study
from .errors import InputError
from .model.base import FEModel
from .structural import StructuralResult, actuator_set


def _actuators(study: Study, case: Case, actuators):
    return list(actuators) if actuators is not None else study.actuator_list(case.actuators)


def structural_case(study: Study, case: Case, actuators=None) -> StructuralResult:
    """Structural stage of a case; ``actuators`` (resolved) replaces the case's named ones."""
    return actuator_set(study.model, study.modes, _actuators(study, case, actuators), case.modes)


def modal_problem(study: Study, case: Case, actuators=None) -> ctl.ModalProblem:
    """Weights (explicit or energy form (2.8)), damping and B̂ for a case."""
    n = case.modes
    omega = study.modes.omega[:n]
    c = case.control
    field = f"cases[{study.cases.index(case)}]" if case in study.cases else "control"
    if "Qd" in c:
        Qd, Qv, R = (np.asarray(c[k][:n], float) for k in ("Qd", "Qv", "R"))
    else:
        w = c.get("weights", {"potential": 1.0, "kinetic": 1.0, "effort": 1.0})
        try:
            Qd, Qv, R = ctl.energy_weights(omega, w["potential"], w["kinetic"], w["effort"])
        except InputError as err:
            raise InputError(f"{field}.weights", err.message, file=study.path.name) from None
    delta = ctl.modal_damping(omega, c.get("damping_ratio"), c.get("rayleigh"))
    if isinstance(study.model, FEModel) and study.model.damping is not None and "damping_ratio" not in c \
            and "rayleigh" not in c:
        phi = study.modes.shapes[:, :n]
        delta = phi.T @ (study.model.damping @ phi)
    B = modal_input_matrix(study.model, study.modes, _actuators(study, case, actuators), n)
    return ctl.ModalProblem(omega, B, Qd, Qv, R, delta)


def initial_state(study: Study, case: Case) -> tuple[np.ndarray, str | None]:
    """x0 = (η(0), η̇(0)); from q(0), q̇(0) by (3.6a) η = ΦᵀMq.  Default η(0) = 1, η̇(0) = 0."""
    n = case.modes
    note = None
    if case.initial_modal is not None:
        eta = np.asarray(case.initial_modal, float)
    elif case.initial_displacement is not None:
        eta = _project(study, case.initial_displacement, n)
    else:
        eta = np.ones(n)
        note = "no initial state given: η(0) = (1, ..., 1) assumed for trajectories, peaks and cost"
    if case.initial_modal_velocity is not None:
        vel = np.asarray(case.initial_modal_velocity, float)
    elif case.initial_velocity is not None:
        vel = _project(study, case.initial_velocity, n)
    else:
        vel = np.zeros(n)
    return np.concatenate([eta, vel]), note


def _project(study: Study, values: dict, n: int) -> np.ndarray:
    model = study.model
    q_full = np.zeros(model.n_full)
    for ref, v in values.items():
        q_full[model.full_dof(ref, ref)] = v
    # q over the independent DOFs: the DOFs named are independent ones (supports/slaves excluded)
    q = q_full[model.dof_owner]
    return study.modes.shapes[:, :n].T @ (model.mass @ q)


@dataclass(frozen=True, eq=False)
class ControlCase:
    """Everything the control stage reports for one case."""

    name: str
    structural: StructuralResult
    problem: ctl.ModalProblem | None
    law: ctl.ControlLaw | None
    x0: np.ndarray
    poles: tuple[ctl.Pole, ...] = ()
    peak_forces: np.ndarray | None = None
    peak_times: np.ndarray | None = None
    cost: float | None = None
    dof_gains: tuple[np.ndarray, np.ndarray] | None = None     # G_d, G_v (3.22), n_a × n_dof
    sensor_gains: np.ndarray | None = None                     # G (A.7)
    observability_rank: int | None = None
    observability_condition: float | None = None
    route_agreement: float | None = None                       # max relative pole difference (a) vs (b)
    diagnostics: tuple[str, ...] = ()

    @property
    def settling_times(self) -> list[float]:
        return [p.settling_time for p in self.poles]

    @property
    def t_ef(self) -> float | None:
        return max(self.settling_times) if self.poles else None

    @property
    def diagnostic(self) -> str | None:
        return "; ".join(self.diagnostics) or None

    @property
    def flow(self) -> ctl.Flow:
        return ctl.Flow(self.law.closed_loop, self.x0)

    # time histories, closed form on any grid
    def states(self, t) -> np.ndarray:
        return self.flow.states(t)

    def forces(self, t) -> np.ndarray:
        """F_a(t), (len t, n_a)."""
        return -self.states(t) @ self.law.gains.T

    def modal_controls(self, t) -> np.ndarray:
        """U(t) = B̂ F_a(t), (len t, n_m)."""
        return -self.states(t) @ self.law.modal_gains.T


def control_case(study: Study, case: Case, route: str = "riccati", cross_check: bool = True,
                 actuators=None) -> ControlCase:
    """Solve a case by route "riccati" (b) or "operator" (a); the other route cross-checks the poles.

    ``actuators`` (resolved :class:`~cmsoc.actuators.Actuator` objects) replaces the case's
    named actuators; the placement search uses it for candidate sets.
    """
    if route not in ("riccati", "operator"):
        raise InputError("--route", f"unknown route {route!r} (riccati, operator)", file=study.path.name)
    st = structural_case(study, case, actuators)
    x0, note = initial_state(study, case)
    diag = [note] if note else []
    diag += list(st.diagnostics)
    if st.B_hat is None or st.n_modes < st.n_actuators or _rank(st.B_hat) < st.n_actuators:
        return ControlCase(case.name, st, None, None, x0, diagnostics=tuple(diag or ["no solution"]))
    problem = modal_problem(study, case, actuators)
    operator_ok = st.B_a_bar is not None and (st.n_modes == st.n_actuators or st.A_bar is not None)
    try:
        if route == "operator" and not operator_ok:
            raise ctl.ControlError("route (a) needs a normalisable Ā and B̄a (see the structural diagnostics); "
                                   "route riccati does not")
        law = _solve(problem, st, route)
    except (ctl.ControlError, np.linalg.LinAlgError) as err:
        return ControlCase(case.name, st, problem, None, x0, diagnostics=tuple(diag + [str(err)]))
    agreement = None
    if cross_check and (route == "operator" or operator_ok):
        try:       # the cross-check never takes the main result down
            other = _solve(problem, st, "operator" if route == "riccati" else "riccati")
            agreement = ctl.pole_mismatch(law.poles, other.poles)
            if agreement > 1e-6:
                diag.append(f"routes (a) and (b) disagree on the poles by {agreement:.1e} (relative): "
                            "the problem is badly conditioned, trust route (b)")
        except (ctl.ControlError, np.linalg.LinAlgError) as err:
            diag.append(f"cross-check by the other route failed: {err}")
    elif cross_check:
        diag.append("route (a) skipped (Ā or B̄a undefined): poles from route (b) only")
    if law.accuracy > 1e-8:
        diag.append(f"route {law.route}: relative residual {law.accuracy:.1e}, results may be inaccurate")
    poles = tuple(ctl.assign_poles(law.closed_loop))
    flow = ctl.Flow(law.closed_loop, x0)
    peaks, times = ctl.peak_abs(flow, -law.gains)
    dof_gains = sensor = rank = cond = None
    model = study.model
    if not isinstance(model, FEModel):
        diag.append("an analytic beam has no DOF space: gains G_d, G_v are not defined (modal gains are)")
    if isinstance(model, FEModel):
        PhiTM = (model.mass @ study.modes.shapes[:, :case.modes]).T          # Φᵀ M
        dof_gains = (law.gd @ PhiTM, law.gv @ PhiTM)
        if case.sensors is not None:
            C = _sensor_matrix(study, case)
            sensor, rank, cond, why = ctl.observability(C, law.gains)
            if why:
                diag.append(why)
    return ControlCase(case.name, st, problem, law, x0, poles, peaks, times, ctl.cost(problem, law, x0),
                       dof_gains, sensor, rank, cond, agreement, tuple(diag))


def _rank(B: np.ndarray, rtol: float = 1e-10) -> int:
    s = np.linalg.svd(B / np.maximum(np.linalg.norm(B, axis=0), 1e-300), compute_uv=False)
    return int(np.sum(s > rtol * s[0])) if s.size and s[0] > 0 else 0


def _solve(problem, st, route):
    if route == "riccati":
        return ctl.riccati_route(problem)
    if route == "operator":
        return ctl.operator_route(problem, st.A_bar if st.A_bar is not None else np.zeros((0, problem.n_modes)),
                                  st.B_a_bar)
    raise InputError("--route", f"unknown route {route!r} (riccati, operator)")


def _sensor_matrix(study: Study, case: Case) -> np.ndarray:
    """C̃ = [C_dΦ  C_vΦ] of (A.1): one row per position sensor, then one per velocity sensor."""
    model, phi = study.model, study.modes.shapes[:, :case.modes]
    rows = []
    for kind in ("position", "velocity"):
        for ref in case.sensors.get(kind, []):
            r = model.dof_vector(ref, ref) @ phi
            rows.append(np.concatenate([r, np.zeros_like(r)]) if kind == "position" else
                        np.concatenate([np.zeros_like(r), r]))
    return np.array(rows).reshape(-1, 2 * case.modes)


def output_matrix(study: Study, case: Case, outputs=None) -> tuple[list[str], np.ndarray]:
    """Rows mapping x = (η, η̇) to the displacements at the output DOFs (q = Φη)."""
    outputs = outputs if outputs is not None else case.control.get("outputs", [])
    model = study.model
    if not isinstance(model, FEModel):
        return [], np.zeros((0, 2 * case.modes))
    phi = study.modes.shapes[:, :case.modes]
    C = np.array([np.concatenate([model.dof_vector(o, o) @ phi, np.zeros(case.modes)]) for o in outputs])
    return list(outputs), C.reshape(-1, 2 * case.modes)
