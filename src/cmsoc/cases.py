"""A configured case through the stages: orchestration between a
:class:`~cmsoc.config.Study` (typed settings) and the numerical modules.

Notebooks and the command line call these functions; they read settings
objects only (never raw configuration tables) and return the result types of
:mod:`cmsoc.stage_results`.  Damping precedence has its one home in :func:`damping`.
"""

from __future__ import annotations

import dataclasses

import numpy as np

from . import control as ctl
from .analysis import analysis
from .settings import Case, ManeuverSettings, Study, VerificationSettings
from .errors import ControlError, InputError, SolverError
from .modal import modal_damping_of, modes_within
from .stage_results import ControlCase, ManeuverCase, VerificationCase
from .structural import StructuralResult, actuator_set
from .tolerances import FULL_SPILLOVER_LIMIT, VERIFY_FREQUENCY_FACTOR, relative_rank

__all__ = ["structural_case", "modal_problem", "initial_state", "damping", "control_case", "verify_case",
           "maneuver_case", "output_matrix", "sensor_matrix", "sensor_rows", "stroke_rows", "sensor_spillover"]


def _actuators(study: Study, case: Case, actuators):
    return list(actuators) if actuators is not None else study.actuator_list(case.actuators)


def structural_case(study: Study, case: Case, actuators=None) -> StructuralResult:
    """Structural stage of a case (:func:`cmsoc.structural.actuator_set` over its n_m modes).

    Parameters
    ----------
    study : Study
        The study (its model and modes: :func:`cmsoc.analysis.analysis`).
    case : Case
        The case (one of ``study.cases``, or made for the purpose).
    actuators : sequence of Actuator, optional
        Resolved actuators (:mod:`cmsoc.actuators`) that replace the case's named ones (the
        placement search's candidate sets); None: ``case.actuators``.

    Returns
    -------
    StructuralResult
    """
    return actuator_set(study.model, analysis(study).modes_upto(case.modes), _actuators(study, case, actuators), case.modes)


def damping(study: Study, case: Case, n: int):
    """Damping of the first ``n`` modes of a case (:func:`cmsoc.modal.modal_damping_of`: the one precedence
    of the stages — rayleigh, damping_ratio, the model's C, none)."""
    r = case.control.rayleigh
    return modal_damping_of(study.model, analysis(study).modes_upto(n), n, (r.alpha, r.beta) if r is not None else None,
                            case.control.damping_ratio)


def modal_problem(study: Study, case: Case, actuators=None) -> ctl.ModalProblem:
    """Weights (explicit or energy form (2.8)), damping and B̂ for a case.

    Parameters
    ----------
    study : Study
        The study (its model and modes: :func:`cmsoc.analysis.analysis`).
    case : Case
        The case (one of ``study.cases``, or made for the purpose).
    actuators : sequence of Actuator, optional
        Resolved actuators (:mod:`cmsoc.actuators`) that replace the case's named ones (the
        placement search's candidate sets); None: ``case.actuators``.

    Returns
    -------
    ModalProblem
        ω, B̂, Qd, Qv, R and Δ of the case's first n_m modes.

    Raises
    ------
    InputError
        Naming ``<case>.weights`` when the energy form meets a rigid-body mode.
    """
    n = case.modes
    modes = analysis(study).modes_upto(n)
    omega = modes.omega[:n]
    c = case.control
    if c.explicit_weights:
        Qd, Qv, R = (np.asarray(v[:n], float) for v in (c.Qd, c.Qv, c.R))
    else:
        try:
            Qd, Qv, R = ctl.energy_weights(omega, c.weights.potential, c.weights.kinetic, c.weights.effort)
        except InputError as err:
            raise InputError(f"{case.field}.weights", err.message, file=study.name) from None
    B = study.model.modal_input_matrix(modes, _actuators(study, case, actuators), n)
    return ctl.ModalProblem(omega, B, Qd, Qv, R, damping(study, case, n).delta)


def initial_state(study: Study, case: Case) -> tuple[np.ndarray, str | None]:
    """x0 = (η(0), η̇(0)); from q(0), q̇(0) by (3.6a) η = ΦᵀMq.  Default η(0) = 1, η̇(0) = 0.

    Parameters
    ----------
    study : Study
        The study (its model and modes: :func:`cmsoc.analysis.analysis`).
    case : Case
        The case (one of ``study.cases``, or made for the purpose).

    Returns
    -------
    x0 : (2 n_m,) ndarray
        The initial modal state.
    note : str or None
        Says that η(0) = (1, …, 1) was assumed when the case gives no initial displacement.
    """
    n = case.modes

    def coordinates(modal, nodal):
        if modal is not None:
            return np.asarray(modal, float)
        return None if nodal is None else study.model.modal_coordinates(nodal, analysis(study).modes_upto(n).shapes[:, :n])

    eta = coordinates(case.initial_modal, case.initial_displacement)
    vel = coordinates(case.initial_modal_velocity, case.initial_velocity)
    note = "no initial state given: η(0) = (1, ..., 1) assumed for trajectories, peaks and cost" if eta is None else None
    return np.concatenate([np.ones(n) if eta is None else eta, np.zeros(n) if vel is None else vel]), note


def control_case(study: Study, case: Case, route: str = "riccati", cross_check: bool = True,
                 actuators=None) -> ControlCase:
    """Solve a case by route ``"riccati"`` (b) or ``"operator"`` (a); the other route cross-checks the poles.

    A problem without a solution returns a result with ``law = None`` and a diagnostic, never raises.

    Parameters
    ----------
    study : Study
        The study (its model and modes: :func:`cmsoc.analysis.analysis`).
    case : Case
        The case (one of ``study.cases``, or made for the purpose).
    route : {"riccati", "operator"}
        Route (b), the algebraic Riccati equation, or the thesis' route (a).
    cross_check : bool
        Solve by the other route too and compare the closed-loop poles (``route_agreement``).
    actuators : sequence of Actuator, optional
        Resolved actuators (:mod:`cmsoc.actuators`) that replace the case's named ones (the
        placement search's candidate sets); None: ``case.actuators``.

    Returns
    -------
    ControlCase

    Raises
    ------
    InputError
        Naming ``route`` when it is neither route, and ``<case>.modes`` (with the file) when the dense
        solution is estimated beyond ``RICCATI_TIME_LIMIT`` (:func:`cmsoc.control.problem.check_size`).
    """
    if route not in ctl.ROUTES:
        raise InputError("route", f"unknown route {route!r} ({', '.join(ctl.ROUTES)})", file=study.name)
    st = structural_case(study, case, actuators)
    x0, note = initial_state(study, case)
    diag = ([note] if note else []) + list(st.diagnostics)
    if st.B_hat is None or st.n_modes < st.n_actuators or relative_rank(st.B_hat) < st.n_actuators:
        return ControlCase(name=case.name, structural=st, x0=x0, diagnostics=tuple(diag or ["no solution"]))
    problem = modal_problem(study, case, actuators)
    try:
        law, agreement, notes = ctl.solve_checked(problem, route, st.A_bar, st.B_a_bar, cross_check)
    except InputError as err:           # a solution too large to start (control.problem.check_size): the case's n_m
        field = f"{case.field}.modes" if err.field == "modes" else err.field
        raise InputError(field, err.message, file=err.file or study.name) from None
    except (ControlError, np.linalg.LinAlgError) as err:
        return ControlCase(name=case.name, structural=st, problem=problem, x0=x0, diagnostics=tuple(diag + [str(err)]))
    diag += notes
    flow = ctl.Flow(law.closed_loop, x0)
    peaks, times = ctl.peak_abs(flow, -law.gains)
    strokes, _ = ctl.peak_abs(flow, stroke_rows(st.B_hat))
    model = study.model
    extra = {"closed_loop_flow": flow}
    if not model.has_dofs:
        diag.append(f"an {model.kind} model has no DOF space: gains G_d, G_v are not defined (modal gains are)")
    else:
        PhiTM = (model.mass @ analysis(study).modes_upto(case.modes).shapes[:, :case.modes]).T          # Φᵀ M
        extra["dof_gains"] = (law.gd @ PhiTM, law.gv @ PhiTM)
        extra["dof_labels"] = tuple(model.dof_labels)
        if case.sensors is not None:
            G, rank, cond, why = ctl.observability(sensor_matrix(study, case), law.gains)
            extra.update(sensor_gains=G, observability_rank=rank, observability_condition=cond)
            diag += [why] if why else []
    names, rows = output_matrix(study, case)
    extra.update(outputs=tuple(names), output_rows=rows)
    return ControlCase(name=case.name, structural=st, problem=problem, law=law, x0=x0,
                       poles=tuple(ctl.assign_poles(law.closed_loop)), peak_forces=peaks, peak_times=times,
                       peak_strokes=strokes,
                       cost=ctl.cost(problem, law, x0), route_agreement=agreement, diagnostics=tuple(diag), **extra)


def stroke_rows(B_hat: np.ndarray) -> np.ndarray:
    """Rows giving each actuator's elongation e_j = b_jᵀq = (Φᵀb_j)ᵀη = B̂[:, j]ᵀη from x = (η, η̇).

    For an axial actuator b_j holds +e at one end and −e at the other, so b_jᵀq is the relative
    displacement of its ends along its axis; for a point force or a DOF vector it is b_jᵀq."""
    return np.hstack([B_hat.T, np.zeros_like(B_hat.T)])


def sensor_rows(study: Study, case: Case) -> tuple[np.ndarray, np.ndarray] | None:
    """(C_d, C_v): the case's position and velocity sensors as rows over the DOFs (None without sensors)."""
    s = case.sensors
    return None if s is None else (study.model.dof_rows(s.position), study.model.dof_rows(s.velocity))


def sensor_matrix(study: Study, case: Case) -> np.ndarray:
    """C̃ of (A.1) on the case's n_m modes (:func:`cmsoc.control.modal_sensor_matrix`)."""
    return ctl.modal_sensor_matrix(*sensor_rows(study, case), analysis(study).modes_upto(case.modes).shapes[:, :case.modes])


def output_matrix(study: Study, case: Case, outputs=None) -> tuple[list[str], np.ndarray]:
    """Rows mapping x = (η, η̇) to the displacements at the output DOFs (q = Φη)."""
    outputs = list(outputs if outputs is not None else case.control.outputs)
    if not study.model.has_dofs:
        return [], np.zeros((0, 2 * case.modes))
    return outputs, study.model.state_rows(outputs, analysis(study).modes_upto(case.modes).shapes[:, :case.modes])


# -- verification stage ---------------------------------------------------------------
def verify_case(study: Study, case: Case, settings: VerificationSettings | None = None, progress=None,
                **overrides) -> VerificationCase:
    """Apply the control stage's forces F_a(t) to the model with n_v ≥ n_m modes
    (``method = "modal"``, exact integration) or to the full model (``"newmark"``).

    Errors name the settings field (``verification.dt``).

    Parameters
    ----------
    study : Study
        The study (its model and modes: :func:`cmsoc.analysis.analysis`).
    case : Case
        The case (one of ``study.cases``, or made for the purpose).
    settings : VerificationSettings, optional
        None: the study's ``[verification]``, else the defaults.
    progress : callable, optional
        ``progress(steps_done, n_steps)``, called as a Newmark run advances.
    **overrides
        Fields of ``settings`` replaced (``verify_case(study, case, modes=4, method="newmark")``).

    Returns
    -------
    VerificationCase
    """
    s = settings if settings is not None else (study.verification or VerificationSettings())
    s = dataclasses.replace(s, **overrides) if overrides else s
    model = study.model
    if not model.has_dofs:
        raise InputError("model.type", "the verification stage needs a finite-element model", file=study.name)
    n_m = case.modes
    notes = []
    cap = model.max_modes                    # the DOFs that carry mass (massless ones are condensed)
    if n_m > cap:
        raise InputError(f"{case.field}.modes", f"the verification stage needs n_m ≤ the model's {cap} modes, "
                                                f"got {n_m}", file=study.name)
    if s.modes is None:
        n_v = default_verification_modes(study, n_m)
        notes.append(f"n_v = {n_v} modes (default: every mode up to {VERIFY_FREQUENCY_FACTOR:g} × ω_{n_m}, at least "
                     f"n_m + 2, at most the DOFs; [verification] modes or --modes chooses)")
    else:
        n_v = s.modes
    if not isinstance(n_v, int) or isinstance(n_v, bool) or not n_m <= n_v <= cap:
        raise InputError("verification.modes", f"n_v must be an integer with n_m = {n_m} ≤ n_v ≤ {cap}, "
                                               f"got {n_v!r}", file=study.name)
    if n_v == n_m:
        notes.append("n_v = n_m: the verification model holds the controlled modes only and checks no spillover")
    r = _verify(study, case, dataclasses.replace(s.for_case(case, study.name), modes=n_v), progress)
    return dataclasses.replace(r, diagnostics=tuple(notes) + r.diagnostics)


def sensor_spillover(study: Study, case: Case, cc: ControlCase, actuators=None, n_v: int | None = None):
    """The control stage's sensor feedback F_a = −G y (A.7) closed on the n_v-mode verification model
    (observation and control spillover, :func:`cmsoc.verify.spillover`); n_v defaults as in the
    verification stage.  Returns ``(loop, n_v, note)``: ``loop`` is None (with a note) when the case has no
    sensors, the control stage has no solution, or the sensors cannot observe the modal state."""
    from . import verify as vf

    model, n_m = study.model, case.modes
    if not model.has_dofs:
        return None, n_m, f"an {model.kind} model has no sensor DOFs"
    n_v = n_v or default_verification_modes(study, n_m)
    if case.sensors is None or cc.law is None:
        return None, n_v, "no sensors" if case.sensors is None else "no control-stage solution"
    if cc.sensor_gains is None:
        return None, n_v, "the sensors cannot observe the modal state"
    damp = damping(study, case, n_v)
    system = vf.SecondOrderSystem(M=model.mass, K=model.stiffness, C=damp.matrix, rows=np.zeros((0, model.n_dof)),
                                  B=model.input_matrix(_actuators(study, case, actuators)),
                                  sensors=sensor_rows(study, case))
    modes = analysis(study).modes_upto(n_v)
    mm, _ = vf.modal_model(system, modes.omega[:n_v], modes.shapes[:, :n_v], damp)
    loop, _, _ = vf.spillover(mm, cc.law.gains, n_m, cc.sensor_gains)
    return loop, n_v, None


def default_verification_modes(study: Study, n_m: int) -> int:
    """n_v when none is given (:func:`cmsoc.modal.modes_within`); the eigenproblem is solved for
    four times the study's largest n_m, so one solution serves every case."""
    largest = max([n_m] + [c.modes for c in study.cases])
    return modes_within(analysis(study).modes_upto, n_m, study.model.max_modes, 4 * largest)


def _check_transient_size(s: VerificationSettings, n_v: int, n_m: int, n_out: int, n_a: int, load_step,
                          file: str) -> None:
    """Refuse, with the numbers and before any of it is allocated, a transient whose memory
    (:func:`cmsoc.verify.check_transient_size`) exceeds TRANSIENT_MEMORY_LIMIT: the dt grid, t_end/dt + 1
    samples, unless the modal route reports at the load steps instead; and the grid of a force sampled at
    ``load_step`` (its samples and the modal states stepped at each, :func:`cmsoc.verify.load_step_samples`).
    For Newmark the load-step grid's words are an upper bound (it steps no modal states)."""
    from . import verify as vf

    try:
        if load_step is None or s.method != "modal":
            vf.check_transient_size(s.t_end / s.dt + 1.0, n_v, n_m, n_out, n_a, dt=s.dt, t_end=s.t_end)
        if load_step is not None:
            vf.check_transient_size(float(vf.load_step_samples(s.t_end, load_step)), n_v, n_m, n_out, n_a,
                                    sampled=True, dt=s.dt, t_end=s.t_end, step_given=load_step == s.load_step)
    except InputError as err:
        raise err.with_file(file) from None


def _verify(study: Study, case: Case, s: VerificationSettings, progress=None) -> VerificationCase:
    from . import verify as vf

    model, n_m, n_v = study.model, case.modes, s.modes
    diag: list[str] = []
    q_static = None
    if s.initial_loads:
        q_static = model.static_deflection(s.initial_loads, "verification.initial_loads")
        eta0 = analysis(study).modes_upto(n_m).shapes[:, :n_m].T @ (model.mass @ q_static)
        case = dataclasses.replace(case, initial_modal=tuple(eta0), initial_displacement=None)
        diag.append("initial state: static deformation under verification.initial_loads (F_dist); its components "
                    "in modes beyond n_m are kept in the verification model; Newmark starts from it exactly")
    n_out, n_a = len(s.outputs), len(case.actuators)
    _check_transient_size(s, n_v, n_m, n_out, n_a, s.load_step, study.name)
    cc = control_case(study, case)
    diag += [d for d in cc.diagnostics if d not in diag]
    if cc.law is None:
        return VerificationCase.failed(case.name, s.method, n_v, s.outputs, cc, diag or ["no control-stage solution"])
    step = vf.force_load_step(cc.flow.diagonal, s.dt, s.load_step)
    if step != s.load_step:                 # a defective closed loop: its force is sampled (at most Δt apart)
        _check_transient_size(s, n_v, n_m, n_out, n_a, step, study.name)
    damp = damping(study, case, n_v)
    if s.method == "newmark" and damp.source == "damping_ratio" and np.any(damp.delta > 0):
        raise InputError("control.damping_ratio", "Newmark integrates the full model and needs a damping matrix: "
                                                  "give rayleigh = {alpha, beta} instead", file=study.name)
    system = vf.SecondOrderSystem(M=model.mass, K=model.stiffness, C=damp.matrix, rows=model.dof_rows(s.outputs),
                                  B=model.input_matrix(study.actuator_list(case.actuators)),
                                  sensors=sensor_rows(study, case))
    modes = analysis(study).modes_upto(n_v)
    mm, notes = vf.modal_model(system, modes.omega[:n_v], modes.shapes[:, :n_v], damp)
    diag += notes
    if q_static is not None:
        x0 = np.concatenate([mm.coordinates(q_static), np.zeros(n_v)])
    else:
        x0 = np.zeros(2 * n_v)
        x0[:n_m], x0[n_v:n_v + n_m] = cc.x0[:n_m], cc.x0[n_m:]
    force, notes = vf.applied_force(cc.flow, cc.law.gains, s.t_end, s.dt, s.load_step)
    diag += notes
    try:
        run = vf.transient(mm, x0, force, vf.Integration(method=s.method, dt=s.dt, t_end=s.t_end,
                                                         hht_alpha=s.hht_alpha), q_static, progress,
                           controlled=n_m)
    except (SolverError, np.linalg.LinAlgError) as err:      # degenerate physics: a diagnostic, not a crash
        return VerificationCase.failed(case.name, s.method, n_v, s.outputs, cc,
                                       diag + [f"the transient could not be computed: {err}"])
    control_resp = cc.states(run.times)[:, :n_m] @ (system.rows @ mm.shapes[:, :n_m]).T
    err, peak = np.abs(run.outputs - control_resp), np.abs(control_resp).max()
    full = None
    if cc.sensor_gains is not None and model.n_dof <= FULL_SPILLOVER_LIMIT:     # every mode, when small
        every = analysis(study).modes_upto(model.max_modes)
        full, _ = vf.modal_model(system, every.omega, every.shapes, damping(study, case, model.max_modes))
    loop, loop_full, notes = vf.spillover(mm, cc.law.gains, n_m, cc.sensor_gains, full)
    return VerificationCase(name=case.name, method=s.method,
                            n_modes_model=n_v if s.method == "modal" else model.max_modes,
                            outputs=s.outputs, times=run.times, control_response=control_resp, response=run.outputs,
                            passive_response=run.passive, max_abs_error=float(err.max()),
                            max_rel_error=float(err.max() / peak) if peak > 0 else None,
                            residual_modes=tuple(vf.residual_amplitudes(run.final, mm.omega, n_m)),
                            closed_loop=loop, closed_loop_full=loop_full, control=cc, diagnostics=tuple(diag + notes))


# -- finite-horizon maneuvers ------------------------------------------------------------
def maneuver_case(study: Study, case: Case | None = None, settings: ManeuverSettings | None = None, *,
                  sweep: bool = False, **overrides) -> ManeuverCase:
    """The finite-horizon maneuver of ``[maneuver]`` (or of ``case`` with its ``horizon``).

    Parameters
    ----------
    study : Study
        The study.
    case : Case, optional
        The case maneuvered; None: the one ``settings.case`` names.
    settings : ManeuverSettings, optional
        None: the study's ``[maneuver]``, else the defaults.
    sweep : bool
        Also sweep the exact maneuver's peak force and outputs over t_f from horizon/2 to
        2·horizon (``ManeuverCase.sweep``).
    **overrides
        Fields of ``settings`` replaced (``maneuver_case(study, horizon=6.0, method="qp")``); the
        horizon is ``horizon`` given here, else the case's, else the settings'.

    Returns
    -------
    ManeuverCase
        A maneuver that cannot be computed is returned infeasible, with the reason.

    Raises
    ------
    InputError
        Naming ``maneuver.case`` or ``maneuver.horizon`` when either is missing, and
        ``<case>.actuators`` when the case's actuators are dependent.
    """
    from . import maneuver as mv

    s = settings if settings is not None else (study.maneuver or ManeuverSettings())
    s = dataclasses.replace(s, **overrides) if overrides else s
    if case is None:
        if s.case is None:
            raise InputError("maneuver.case", "missing: name the case that gives actuators, modes and x(0)",
                             file=study.name)
        case = study.case(s.case)
    horizon = overrides.get("horizon") or case.horizon or s.horizon
    if horizon is None or not horizon > 0:
        raise InputError("maneuver.horizon", "give a positive horizon t_f", file=study.name)
    st = structural_case(study, case)
    if st.B_hat is None or relative_rank(st.B_hat) < st.n_actuators:
        raise InputError(f"{case.field}.actuators", f"the maneuver needs independent actuators: {st.diagnostic}",
                         file=study.name)
    s = dataclasses.replace(s, horizon=horizon)
    x0, note = initial_state(study, case)
    names, rows = output_matrix(study, case)
    lim_rows = lim_vals = None
    if s.output_limits:
        _, lim_rows = output_matrix(study, case, list(s.output_limits))
        lim_vals = np.array(list(s.output_limits.values()), float)
    problem = modal_problem(study, case)
    common = dict(name=case.name, horizon=s.horizon, method=s.method, outputs=tuple(names), output_rows=rows,
                  actuators=tuple(case.actuators), problem=problem)
    notes = (note,) if note else ()
    try:
        p = mv.plan(problem, x0, mv.Request(horizon=s.horizon, method=s.method, intervals=s.nodes,
                                            force_limit=s.force_limit, limit_rows=lim_rows, limit_values=lim_vals,
                                            sweep=sweep), rows)
    except InputError as err:                  # a grid too large for the machine, estimated before it is built
        raise err.with_file(study.name) from None
    except (SolverError, np.linalg.LinAlgError) as err:      # degenerate physics: a diagnostic, not a crash
        return ManeuverCase(**common, solution=None, exact=None, feasible=False,
                            diagnostics=notes + (f"the maneuver could not be computed: {err}",))
    return ManeuverCase(**common, solution=p.solution, exact=p.exact, peak_forces=p.peak_forces,
                        max_abs_outputs=p.max_abs_outputs, cost=p.cost, agreement=p.agreement, feasible=p.feasible,
                        shortest_horizon=p.shortest_horizon, sweep=p.sweep, diagnostics=notes + p.diagnostics)
