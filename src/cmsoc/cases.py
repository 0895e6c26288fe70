"""Running a configured case through the stages: the glue between a
:class:`~cmsoc.config.Study` and the numerical modules.  Notebooks and the
command line both call these functions.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from functools import cached_property

import numpy as np
from scipy.sparse.linalg import spsolve

from . import control as ctl
from .actuators import input_matrix, modal_input_matrix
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

    @cached_property
    def flow(self) -> ctl.Flow:
        """The closed-loop flow, decomposed once (states, forces and peaks all use it)."""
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
    peaks, times = ctl.peak_abs(ctl.Flow(law.closed_loop, x0), -law.gains)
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


def _sensor_matrix(study: Study, case: Case, phi: np.ndarray | None = None) -> np.ndarray:
    """C̃ = [C_dΦ  C_vΦ] of (A.1): one row per position sensor, then one per velocity sensor.

    ``phi`` defaults to the case's n_m modes; the verification stage passes n_v modes.
    """
    model = study.model
    phi = study.modes.shapes[:, :case.modes] if phi is None else phi
    rows = []
    for kind in ("position", "velocity"):
        for ref in case.sensors.get(kind, []):
            r = model.dof_vector(ref, ref) @ phi
            z = np.zeros_like(r)
            rows.append(np.concatenate([r, z]) if kind == "position" else np.concatenate([z, r]))
    return np.array(rows).reshape(-1, 2 * phi.shape[1])


def output_matrix(study: Study, case: Case, outputs=None) -> tuple[list[str], np.ndarray]:
    """Rows mapping x = (η, η̇) to the displacements at the output DOFs (q = Φη)."""
    outputs = outputs if outputs is not None else case.control.get("outputs", [])
    model = study.model
    if not isinstance(model, FEModel):
        return [], np.zeros((0, 2 * case.modes))
    phi = study.modes.shapes[:, :case.modes]
    C = np.array([np.concatenate([model.dof_vector(o, o) @ phi, np.zeros(case.modes)]) for o in outputs])
    return list(outputs), C.reshape(-1, 2 * case.modes)


# -- verification stage ---------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class VerificationCase:
    """The verification stage of one case: the control forces on the n_v-mode or full model."""

    name: str
    method: str
    n_modes_model: int
    outputs: tuple[str, ...]
    times: np.ndarray
    control_response: np.ndarray        # (n_t, n_out): the control stage, q = Φ_nm η
    response: np.ndarray                # (n_t, n_out): the verification model under the control forces
    passive_response: np.ndarray | None  # same initial state, no control (Figure 5-11's thin line)
    max_abs_error: float | None
    max_rel_error: float | None
    residual_modes: tuple[tuple[int, float, float], ...]   # (mode, f [Hz], free-vibration amplitude of η)
    closed_loop: object | None          # verify.ClosedLoop on the n_v-mode model
    closed_loop_full: object | None     # on the full model (small models with sensors)
    control: ControlCase | None
    diagnostics: tuple[str, ...] = ()

    @property
    def diagnostic(self) -> str | None:
        return "; ".join(self.diagnostics) or None


def verify_case(study: Study, case: Case, n_modes: int | None = None, method: str | None = None,
                dt: float | None = None, t_end: float | None = None, load_step=None,
                hht_alpha: float | None = None, outputs=None) -> VerificationCase:
    """Apply the control stage's forces F_a(t) to the model with n_v ≥ n_m modes
    (``method = "modal"``, exact integration) or to the full model (``"newmark"``)."""
    from . import verify as vf

    settings = study.verification or {}
    fname = study.path.name
    given = method
    method = method or settings.get("method", "modal")
    if method not in ("modal", "newmark"):
        raise InputError("--method" if given else "verification.method",
                         f"must be modal or newmark, got {method!r}", file=fname)
    model = study.model
    if not isinstance(model, FEModel):
        raise InputError("model.type", "the verification stage needs a finite-element model", file=fname)
    n_m = case.modes
    n_v = n_modes if n_modes is not None else settings.get("modes", n_m)
    if not isinstance(n_v, int) or isinstance(n_v, bool) or not n_m <= n_v <= model.n_dof:
        raise InputError("--modes" if n_modes is not None else "verification.modes",
                         f"n_v must be an integer with n_m = {n_m} ≤ n_v ≤ {model.n_dof}, got {n_v!r}", file=fname)
    dt = dt or settings.get("dt", 1e-4)
    t_end = t_end or settings.get("t_end") or case.control.get("t_end") or 0.4
    if t_end < 10 * dt:
        raise InputError("--dt", f"the time step {dt:g} s leaves fewer than 10 steps in t_end = {t_end:g} s",
                         file=fname)
    load_step = load_step if load_step is not None else settings.get("load_step")
    alpha = hht_alpha if hht_alpha is not None else settings.get("hht_alpha", 0.0)
    source = "verification.outputs" if settings.get("outputs") and not outputs else "control.outputs"
    outputs = tuple(outputs or settings.get("outputs") or case.control.get("outputs") or ())
    try:
        for i, o in enumerate(outputs):
            model.full_dof(o, f"{source}[{i}]")
    except InputError as err:
        raise err.with_file(fname) from None
    if not outputs:
        raise InputError("control.outputs", "the verification stage compares output DOFs: give outputs", file=fname)
    diag: list[str] = []

    loads = settings.get("initial_loads")
    q_static = None
    if loads:
        f = np.zeros(model.n_full)
        for ref, val in loads.items():
            f[model.full_dof(ref, f"verification.initial_loads.{ref}")] = float(val)
        q_static = spsolve(model.stiffness.tocsc(), model.to_independent(f))
        eta0 = study.modes.shapes[:, :n_m].T @ (model.mass @ q_static)
        case = dataclasses.replace(case, initial_modal=tuple(eta0), initial_displacement=None)
        diag.append("initial state: static deformation under verification.initial_loads (F_dist); its "
                    "components in modes beyond n_m are kept in the verification model")

    cc = control_case(study, case)
    diag += [d for d in cc.diagnostics if d not in diag]
    empty = np.zeros((0, len(outputs)))
    if cc.law is None:
        return VerificationCase(case.name, method, n_v, outputs, np.zeros(0), empty, empty, None, None, None, (),
                                None, None, cc, tuple(diag or ["no control-stage solution"]))
    modes_v = study.modes if study.modes.count >= n_v else study.compute_modes(n_v)
    phi_v = modes_v.shapes[:, :n_v]
    omega_v = modes_v.omega[:n_v]
    B = input_matrix(model, study.actuator_list(case.actuators))
    phiB = phi_v.T @ B
    rows = np.array([model.dof_vector(o, o) for o in outputs])
    delta_v, C = _verification_damping(study, case, omega_v, method, diag)

    if q_static is not None:
        x0_v = np.concatenate([phi_v.T @ (model.mass @ q_static), np.zeros(n_v)])
        diag.append("the modal model starts from the projection of the static deformation on its n_v modes; "
                    "Newmark from the static deformation itself")
    else:
        x0_v = np.zeros(2 * n_v)
        x0_v[:n_m], x0_v[n_v:n_v + n_m] = cc.x0[:n_m], cc.x0[n_m:]
    exact_force = None
    if cc.flow.diagonal:
        exact_force = vf.control_force(cc.flow, cc.law.gains)
    elif load_step is None:
        load_step = min(dt, 1e-4)
        diag.append(f"closed loop has repeated roots: the force is sampled at load step {load_step:g} s")
    force = exact_force if load_step is None else vf.sample(lambda t: cc.forces(t), t_end, load_step)

    if method == "modal":
        times = np.arange(0.0, t_end + 0.5 * dt, dt) if isinstance(force, vf.ExponentialForce) else None
        resp = vf.modal_transient(omega_v, delta_v, phiB, x0_v, force, times)
        times = resp.times
        response = resp.eta @ (rows @ phi_v).T
        final = resp
    else:
        u0 = q_static if q_static is not None else phi_v @ x0_v[:n_v]
        v0 = phi_v @ x0_v[n_v:]
        nm = vf.newmark(model.mass, model.stiffness, C, B, force, u0, v0, dt, t_end, rows, alpha)
        times, response = nm.times, nm.outputs
        u, v = nm.final
        final = vf.ModalResponse(times[-1:], np.concatenate([phi_v.T @ (model.mass @ u),
                                                             phi_v.T @ (model.mass @ v)])[None])
    x_c = cc.states(times)
    control_resp = x_c[:, :n_m] @ (rows @ study.modes.shapes[:, :n_m]).T
    eta_free, _ = vf.free_response(omega_v, delta_v, x0_v, times)
    passive = eta_free @ (rows @ phi_v).T
    err = np.abs(response - control_resp)
    peak = np.abs(control_resp).max()
    residual = tuple(vf.residual_amplitudes(final, omega_v, n_m))

    loop, loop_full = _spillover(study, case, cc, modes_v, n_v, omega_v, delta_v, phiB, diag)
    n_model = n_v if method == "modal" else model.n_dof       # Newmark integrates every DOF
    return VerificationCase(case.name, method, n_model, outputs, times, control_resp, response, passive,
                            float(err.max()), float(err.max() / peak) if peak > 0 else None, residual,
                            loop, loop_full, cc, tuple(diag))


def _verification_damping(study, case, omega_v, method, diag):
    """Δ for the n_v modes and, for Newmark, a damping matrix C.

    The same precedence as the control stage (:func:`modal_problem`): the case's
    ``rayleigh`` or ``damping_ratio`` first, then the model's damping matrix.
    """
    c = case.control
    model = study.model
    n_v = len(omega_v)
    if "rayleigh" in c:
        r = c["rayleigh"]
        C = r.get("alpha", 0.0) * model.mass + r.get("beta", 0.0) * model.stiffness
        return r.get("alpha", 0.0) + r.get("beta", 0.0) * omega_v**2, C
    if "damping_ratio" not in c and model.damping is not None:
        phi = study.compute_modes(n_v).shapes if study.modes.count < n_v else study.modes.shapes
        d = phi[:, :n_v].T @ (model.damping @ phi[:, :n_v])
        if np.abs(d - np.diag(np.diag(d))).max() > 1e-9 * max(np.abs(d).max(), 1e-300):
            diag.append("the damping matrix couples the modes; modal superposition keeps its diagonal only")
        return np.diag(d).copy(), model.damping
    zeta = c.get("damping_ratio", 0.0)
    if np.ndim(zeta) == 0:
        zeta = np.full(n_v, float(zeta))
    else:
        z = np.zeros(n_v)
        z[: min(len(zeta), n_v)] = zeta[:n_v]
        if len(zeta) < n_v:
            diag.append(f"damping_ratio has {len(zeta)} values: modes beyond get zero damping")
        zeta = z
    if method == "newmark" and np.any(zeta > 0):
        raise InputError("control.damping_ratio", "Newmark integrates the full model and needs a damping matrix: "
                                                  "give rayleigh = {alpha, beta} instead", file=study.path.name)
    return 2 * zeta * omega_v, None


def _spillover(study, case, cc, modes_v, n_v, omega_v, delta_v, phiB, diag):
    from . import verify as vf

    n_m = case.modes
    if case.sensors is not None and cc.sensor_gains is not None:
        C_v = _sensor_matrix(study, case, modes_v.shapes[:, :n_v])
        G = cc.sensor_gains
        loop = vf.closed_loop_spillover(omega_v, delta_v, phiB, C_v, G, n_m)
        full = None
        model = study.model
        if model.n_dof <= 2000:
            n = model.n_dof
            all_modes = modes_v if modes_v.count == n else study.compute_modes(n)
            d_all, _ = _verification_damping(study, case, all_modes.omega, "modal", [])
            C_all = _sensor_matrix(study, case, all_modes.shapes)
            full = vf.closed_loop_spillover(all_modes.omega, d_all, all_modes.shapes.T @ input_matrix(
                model, study.actuator_list(case.actuators)), C_all, G, n_m)
        if not loop.stable and not loop.marginal:
            diag.append("closed loop with the sensors is unstable on the "
                        f"{n_v}-mode model: spillover (max Re λ = {loop.max_real_part:.3g})")
        return loop, full
    # ideal modal-state feedback: the controlled modes' states measured exactly
    sel = np.zeros((2 * n_m, 2 * n_v))
    sel[:n_m, :n_m] = np.eye(n_m)
    sel[n_m:, n_v:n_v + n_m] = np.eye(n_m)
    loop = vf.closed_loop_spillover(omega_v, delta_v, phiB, sel, cc.law.gains, n_m)
    if n_v > n_m:
        why = ("the sensors cannot observe the modal state (see the control stage's diagnostic)"
               if case.sensors is not None else "no sensors given")
        diag.append(f"{why}: closed loop with ideal feedback of the controlled modal states (no observation "
                    "spillover); residual modes keep their passive damping")
    return loop, None


# -- finite-horizon maneuvers ------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ManeuverCase:
    name: str
    horizon: float
    method: str
    solution: object                      # maneuver.ManeuverSolution
    exact: object | None                  # the exact solution (reference for the checks)
    outputs: tuple[str, ...]
    output_rows: np.ndarray
    actuators: tuple[str, ...]
    peak_forces: np.ndarray | None
    max_abs_outputs: np.ndarray | None
    cost: float | None
    agreement: dict
    feasible: bool = True
    shortest_horizon: float | None = None
    sweep: dict | None = None
    diagnostics: tuple[str, ...] = ()
    solution_problem: object = None       # the ModalProblem solved

    @property
    def diagnostic(self) -> str | None:
        return "; ".join(self.diagnostics) or None


def maneuver_case(study: Study, case: Case | None = None, horizon: float | None = None, method: str | None = None,
                  sweep: bool = False) -> ManeuverCase:
    """The finite-horizon maneuver of ``[maneuver]`` (or of ``case`` with its ``horizon``)."""
    from . import maneuver as mv

    settings = study.maneuver or {}
    fname = study.path.name
    if case is None:
        if "case" not in settings:
            raise InputError("maneuver.case", "missing: name the case that gives actuators, modes and x(0)",
                             file=fname)
        case = study.case(settings["case"])
    method = method or settings.get("method", "exact")
    if method not in ("exact", "collocation", "qp"):
        raise InputError("--method", f"must be exact, collocation or qp, got {method!r}", file=fname)
    horizon = horizon or case.horizon or settings.get("horizon")
    if horizon is None or not horizon > 0:
        raise InputError("maneuver.horizon", "give a positive horizon t_f (or --horizon)", file=fname)
    st = structural_case(study, case)
    if st.B_hat is None or _rank(st.B_hat) < st.n_actuators:
        raise InputError(f"cases[{study.cases.index(case)}].actuators",
                         f"the maneuver needs independent actuators: {st.diagnostic}", file=fname)
    problem = modal_problem(study, case)
    x0, note = initial_state(study, case)
    diag = [note] if note else []
    names, rows = output_matrix(study, case)
    acts = tuple(case.actuators)
    f_max = settings.get("force_limit")
    limits = settings.get("output_limits") or {}
    lim_rows = lim_vals = None
    if limits:
        lim_names, lim_rows = output_matrix(study, case, list(limits))
        lim_vals = np.array([float(v) for v in limits.values()])
    try:
        exact = mv.exact_maneuver(problem, x0, horizon)
        if exact.info["terminal_error"] > 1e-8:
            diag.append(f"the exact solution misses rest at t_f by {exact.info['terminal_error']:.1e} (relative): "
                        "badly conditioned horizon, results inaccurate")
    except (np.linalg.LinAlgError, ValueError) as err:
        exact = None
        diag.append(f"exact solution failed: {err}")
    if method != "qp" and (f_max is not None or limits):
        diag.append("force_limit and output_limits apply to --method qp only")
    w_max = float(problem.omega.max()) if problem.n_modes else 1.0
    intervals = int(settings.get("nodes") or max(100, np.ceil(20 * horizon * w_max / (2 * np.pi))))
    check_intervals = min(intervals, 400)      # the collocation cross-check stays affordable
    agreement: dict = {}
    feasible, shortest = True, None
    if method == "exact":
        sol = exact
        try:
            co = mv.collocation_maneuver(problem, x0, horizon, check_intervals)
            agreement["collocation"] = _agreement(exact, co, check_intervals)
            if agreement["collocation"]["peak_force_rel"] > 1e-3:
                diag.append(f"collocation check on {check_intervals} intervals differs by "
                            f"{agreement['collocation']['peak_force_rel']:.1e} in peak force (mesh too coarse "
                            "for the horizon; --method collocation with [maneuver] nodes refines it)")
        except Exception as err:          # the check is optional; report, do not fail
            diag.append(f"collocation check failed: {type(err).__name__}: {err}")
    elif method == "collocation":
        sol = mv.collocation_maneuver(problem, x0, horizon, intervals)
        if exact is not None:
            agreement["exact"] = _agreement(exact, sol, intervals)
    else:
        sol = mv.qp_maneuver(problem, x0, horizon, intervals, f_max, lim_rows, lim_vals)
        feasible = sol.status in ("optimal", "optimal_inaccurate")
        if not feasible:
            diag.append(f"infeasible: no maneuver within the limits reaches rest at t_f = {horizon:g} s ({sol.status})")
        if f_max is not None or limits:
            try:
                shortest, _ = mv.shortest_horizon(problem, x0, 0.01 * horizon, horizon if feasible else 2 * horizon,
                                                  intervals=intervals, force_limit=f_max, output_rows=lim_rows,
                                                  output_limits=lim_vals)
                if shortest <= 0.01 * horizon * (1 + 1e-9):
                    diag.append(f"the limits do not bind down to t_f = {shortest:.4g} s (the search's lower end)")
            except ValueError as err:
                diag.append(f"shortest feasible horizon not found: {err}")
        elif exact is not None:
            agreement["exact"] = _agreement(exact, sol, intervals)
    if feasible and sol is not None:
        peaks = mv.peak_abs_exact(sol) if sol.method == "exact" else sol.peak_forces
        outs = (mv.peak_abs_exact(sol, rows) if sol.method == "exact" else np.abs(sol.states @ rows.T).max(axis=0)) \
            if len(names) else np.zeros(0)
        cost = sol.cost
    else:
        peaks = outs = cost = None
    sweep_data = _sweep(problem, x0, horizon, rows) if sweep and exact is not None else None
    return ManeuverCase(case.name, horizon, method, sol, exact, tuple(names), rows, acts, peaks, outs, cost,
                        agreement, feasible, shortest, sweep_data, tuple(diag), problem)


def _agreement(exact, other, intervals) -> dict:
    from . import maneuver as mv
    pk = mv.peak_abs_exact(exact)
    return {"peak_force_rel": float(np.max(np.abs(other.peak_forces - pk) / pk)),
            "cost_rel": float(abs(other.cost - exact.cost) / abs(exact.cost)) if exact.cost else None,
            "intervals": intervals, "method": other.method}


def _sweep(problem, x0, horizon, rows) -> dict:
    """Peak force and largest output for t_f from horizon/2 to 2·horizon; log–log slopes."""
    from . import maneuver as mv
    Ts = horizon * np.geomspace(0.5, 2.0, 9)
    peaks, outs = [], []
    for T in Ts:
        s = mv.exact_maneuver(problem, x0, T, n_points=801)
        peaks.append(float(np.max(mv.peak_abs_exact(s, n_grid=801))))
        outs.append(np.abs(s.states @ rows.T).max(axis=0).tolist())
    outs = np.array(outs).reshape(len(Ts), -1)
    slope = lambda y: float(np.polyfit(np.log(Ts), np.log(y), 1)[0]) if np.all(y > 0) and np.ptp(y) > 1e-9 * y.max() else None
    return {"horizons": Ts.tolist(), "peak_force": peaks, "max_outputs": outs.T.tolist(),
            "slope_force": slope(np.array(peaks)), "slope_outputs": [slope(outs[:, j]) for j in range(outs.shape[1])]}
