"""One maneuver by one method, with its cross-checks (§4.2, eqs. (4.15)–(4.17)).

:func:`plan` always computes the exact solution (:mod:`~cmsoc.maneuver.exact`) as the
reference: an exact maneuver is checked by collocation on the mesh
:func:`~cmsoc.maneuver.collocation.collocation_check` chooses, a collocation or an
unlimited QP maneuver is compared with it (:func:`~cmsoc.maneuver.solution.agreement`),
and a QP with limits also brackets the shortest feasible horizon
(:mod:`~cmsoc.maneuver.horizon`).  The default grid has 20 intervals per period of the
fastest mode, at least 100.  Failures become diagnostics of the :class:`ManeuverPlan`,
never errors.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..control.problem import ModalProblem
from ..errors import InputError, SolverError
from ..tolerances import (COLLOCATION_BYTES_PER_VARIABLE, COLLOCATION_CHECK_PERIODS, COLLOCATION_CHECK_SECONDS,
                          MANEUVER_MEMORY_LIMIT, MANEUVER_TERMINAL_LIMIT, QP_BYTES_PER_VARIABLE, RESIDUAL_WARN, gib)
from .collocation import collocation_check, collocation_maneuver
from ..control.problem import check_spread
from .exact import exact_maneuver, horizon_sweep
from .horizon import shortest_horizon
from .qp import qp_maneuver
from .solution import ManeuverSolution, agreement, peak_abs_exact


@dataclass(frozen=True, eq=False, kw_only=True)
class ManeuverPlan:
    """A maneuver by one method with its cross-checks (:func:`plan`)."""

    solution: ManeuverSolution | None        # None when infeasible
    exact: ManeuverSolution | None           # the exact solution, the reference of the checks
    peak_forces: np.ndarray | None
    max_abs_outputs: np.ndarray | None
    cost: float | None
    agreement: dict
    feasible: bool
    shortest_horizon: float | None
    sweep: dict | None
    diagnostics: tuple[str, ...]


@dataclass(frozen=True, kw_only=True)
class Request:
    """What :func:`plan` is asked: t_f, the method, the grid and the limits."""

    horizon: float                            # t_f [s]
    method: str = "exact"                     # exact | collocation | qp
    intervals: int | None = None              # collocation / QP grid; None: 20 per fastest period, ≥ 100
    force_limit: float | None = None          # |F_a| ≤ force_limit (qp)
    limit_rows: np.ndarray | None = None      # |limit_rows · x| ≤ limit_values (qp)
    limit_values: np.ndarray | None = None
    sweep: bool = False                       # add horizon_sweep of the exact solution


def plan(problem: ModalProblem, x0: np.ndarray, request: Request, output_rows: np.ndarray | None = None) -> ManeuverPlan:
    """The maneuver to rest at t_f by ``request.method`` ("exact", "collocation" or "qp"), checked.

    The exact solution is always computed as the reference: ``"exact"`` is checked by
    collocation on the mesh :func:`collocation_check` chooses, ``"collocation"`` and an
    unlimited ``"qp"`` are compared with it.  With limits, ``"qp"`` also brackets the
    shortest feasible horizon.

    Parameters
    ----------
    problem, x0
        The modal problem and the initial modal state (η, η̇), as for :func:`exact_maneuver`.
    request : Request
        t_f, method, grid, limits, sweep.
    output_rows : (n_out, 2 n_m) array, optional
        Output map y = C x for the largest outputs.

    Returns
    -------
    ManeuverPlan
        Failures of the exact solution, of the checks and of the horizon search
        are reported in ``diagnostics`` (never raised); ``solution`` is None
        when the QP is infeasible, and for every method when the weights make the
        Hamiltonian's roots span more than float64 resolves
        (:func:`~cmsoc.maneuver.exact.check_spread`: a tiny effort weight).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §4.2, eqs. (4.15)–(4.17)
    """
    horizon, method, intervals, sweep = request.horizon, request.method, request.intervals, request.sweep
    force_limit, limit_rows, limit_values = request.force_limit, request.limit_rows, request.limit_values
    rows = np.zeros((0, 2 * problem.n_modes)) if output_rows is None else output_rows
    try:
        roots = check_spread(problem)   # weights float64 cannot resolve: no method has an answer (IPOPT and
    except SolverError as err:          # the QP fail on them as well, in their own words)
        return ManeuverPlan(solution=None, exact=None, peak_forces=None, max_abs_outputs=None, cost=None,
                            agreement={}, feasible=True, shortest_horizon=None, sweep=None,
                            diagnostics=(f"no {method} maneuver: {err}",))
    diag: list[str] = []
    try:
        exact = exact_maneuver(problem, x0, horizon, eigenvalues=roots)
        miss = exact.info["terminal_error"]
        if not miss <= MANEUVER_TERMINAL_LIMIT or not np.isfinite(exact.cost) or exact.cost < 0:
            if method == "exact":            # the answer itself would be wrong: refused
                raise InputError("maneuver.horizon", _too_short(problem, horizon, miss, exact.cost))
            diag.append(f"no exact reference: {_too_short(problem, horizon, miss, exact.cost)}")
            exact = None                     # only the reference of the checks: dropped, and said
        elif miss > RESIDUAL_WARN:
            diag.append(f"the exact solution misses rest at t_f by {miss:.1e} (relative): "
                        "badly conditioned horizon, results inaccurate")
    except (np.linalg.LinAlgError, SolverError) as err:
        exact = None
        diag.append(f"exact solution failed: {err}")
    limited = force_limit is not None or limit_rows is not None
    if method != "qp" and limited:
        diag.append("force_limit and output_limits apply to --method qp only")
    w_max = float(problem.omega.max()) if problem.n_modes else 1.0
    given = intervals is not None
    intervals = int(intervals or max(100, np.ceil(20 * horizon * w_max / (2 * np.pi))))
    if method in ("collocation", "qp"):
        _check_grid_size(method, intervals, problem, given)
    checks: dict = {}
    feasible, shortest, sol = True, None, exact
    if method == "exact":
        periods = horizon * w_max / (2 * np.pi)
        if exact is not None and periods > COLLOCATION_CHECK_PERIODS:
            diag.append(f"collocation check skipped: t_f spans {periods:,.0f} periods of the fastest mode, more than "
                        f"its 400 intervals resolve (--method collocation with [maneuver] nodes runs one)")
        elif exact is not None:
            try:
                a = checks["collocation"] = collocation_check(problem, x0, exact, max_intervals=min(intervals, 400),
                                                              max_seconds=COLLOCATION_CHECK_SECONDS)
                if a["peak_force_rel"] > 1e-3:
                    diag.append(f"collocation check on {a['intervals']} intervals differs by {a['peak_force_rel']:.1e} "
                                "in peak force (mesh too coarse for the horizon; --method collocation with "
                                "[maneuver] nodes refines it)")
            except SolverError as err:          # the check is optional; report, do not fail
                diag.append(f"collocation check failed: {err}")
    elif method == "collocation":
        sol = collocation_maneuver(problem, x0, horizon, intervals)
        if exact is not None:
            checks["exact"] = agreement(exact, sol)
    else:
        sol = qp_maneuver(problem, x0, horizon, intervals, force_limit, limit_rows, limit_values)
        feasible = sol.status in ("optimal", "optimal_inaccurate")
        if not feasible and limited:
            diag.append(f"infeasible: no maneuver within the limits reaches rest at t_f = {horizon:g} s ({sol.status})")
        elif not feasible:
            period = 2 * np.pi / w_max
            diag.append(f"the QP solver failed ({sol.status}) although without limits every horizon is feasible: "
                        f"t_f = {horizon:g} s is {period / horizon:.3g} times shorter than the fastest period "
                        f"({period:.3g} s), too short to solve numerically")
        if limited:
            try:
                shortest, _ = shortest_horizon(problem, x0, 0.01 * horizon, horizon if feasible else 2 * horizon,
                                               intervals=intervals, force_limit=force_limit, output_rows=limit_rows,
                                               output_limits=limit_values)
                if shortest <= 0.01 * horizon * (1 + 1e-9):
                    diag.append(f"the limits do not bind down to t_f = {shortest:.4g} s (the search's lower end)")
            except SolverError as err:
                diag.append(f"shortest feasible horizon not found: {err}")
        elif exact is not None and feasible:
            checks["exact"] = agreement(exact, sol)
    peaks = outs = cost = None
    if feasible and sol is not None:
        exact_route = sol.method == "exact"
        peaks = peak_abs_exact(sol) if exact_route else sol.peak_forces
        outs = np.zeros(0) if not len(rows) else (peak_abs_exact(sol, rows) if exact_route
                                                  else np.abs(sol.states @ rows.T).max(axis=0))
        cost = sol.cost
    return ManeuverPlan(solution=sol if feasible else None, exact=exact, peak_forces=peaks, max_abs_outputs=outs,
                        cost=cost, agreement=checks, feasible=feasible, shortest_horizon=shortest,
                        sweep=horizon_sweep(problem, x0, horizon, rows) if sweep and exact is not None else None,
                        diagnostics=tuple(diag))


def _too_short(problem, horizon: float, miss: float, cost: float) -> str:
    """Why an exact maneuver that misses rest (or has a negative cost) is refused: the horizon, named."""
    w_max = float(problem.omega.max()) if problem.n_modes else 0.0
    ratio = ""
    if w_max > 0:
        period = 2 * np.pi / w_max
        ratio = f", {period / horizon:.3g} times shorter than the fastest period ({period:.3g} s)"
    what = (f"misses rest at t_f by {miss:.1e} (relative)" if not miss <= MANEUVER_TERMINAL_LIMIT
            else f"has the cost {cost:.3g}, which cannot be below 0")
    return (f"t_f = {horizon:g} s is too short to compute the maneuver to rest{ratio}: the boundary-value problem "
            f"is singular to rounding and its exact solution {what}; give a longer horizon")


def _check_grid_size(method: str, intervals: int, problem, given: bool) -> None:
    """Refuse a collocation or QP grid whose estimated memory exceeds MANEUVER_MEMORY_LIMIT, with the
    numbers: decision variables per interval × intervals × the measured bytes per variable."""
    n, n_a = 2 * problem.n_modes, problem.n_actuators
    per_interval = (4 * n + 3 * n_a) if method == "collocation" else (n + n_a)       # degree 3; FOH grid
    per_variable = COLLOCATION_BYTES_PER_VARIABLE if method == "collocation" else QP_BYTES_PER_VARIABLE
    need = float(intervals) * per_interval * per_variable
    if need > MANEUVER_MEMORY_LIMIT:
        field = "maneuver.nodes" if given else "maneuver.horizon"
        why = "" if given else " (20 per period of the fastest mode over the horizon)"
        raise InputError(field, f"the {method} grid of {intervals:,} intervals{why} needs about {gib(need)}, more than "
                                f"the limit of {gib(MANEUVER_MEMORY_LIMIT)}: give fewer [maneuver] nodes or a shorter "
                                "horizon (the exact method needs no grid)")
