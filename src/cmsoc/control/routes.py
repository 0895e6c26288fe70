"""The control law by either route, and the two routes' cross-check (§3.3).

:func:`solve` minimises J of (3.7) subject to (2.12) and ĀU = 0 (3.2) for
t_f → ∞ by route (b) (``"riccati"``, :func:`~cmsoc.control.riccati.riccati_route`)
or the thesis' route (a) (``"operator"``, :func:`~cmsoc.control.pencil.operator_route`),
and checks that every closed-loop pole decays, Re λ < −IMAG_AXIS_RTOL·|λ|max
(:func:`check_stable`).  :func:`solve_checked` solves by the other route too and
compares the closed-loop poles, matched one-to-one
(:func:`~cmsoc.control.response.pole_mismatch`); a disagreement beyond
``ROUTE_AGREEMENT``, a failed cross-check or a residual beyond ``RESIDUAL_WARN``
becomes a note, never an error.
"""

from __future__ import annotations

import numpy as np

from ..choices import CONTROL_ROUTES as ROUTES  # the one list of the routes
from ..errors import ControlError, InputError
from ..tolerances import (CROSS_CHECK_MAX_MODES, IMAG_AXIS_RTOL, RESIDUAL_WARN, RICCATI_NOTE_SECONDS,
                          ROUTE_AGREEMENT)
from .pencil import operator_route
from .problem import ControlLaw, ModalProblem, check_size
from .response import pole_mismatch
from .riccati import riccati_route


def solve(problem: ModalProblem, route: str = "riccati", A_bar: np.ndarray | None = None,
          B_a_bar: np.ndarray | None = None) -> ControlLaw:
    """The time-invariant optimal control law by route (b) ``"riccati"`` or (a) ``"operator"``.

    Minimises J of (3.7) subject to (2.12) and ĀU = 0 (3.2) for t_f → ∞; the
    result is the feedback F_a = −[g_d g_v] x, x = (η, η̇) (A.2), checked to be
    stable (:func:`check_stable`).

    Parameters
    ----------
    problem : ModalProblem
    route : {"riccati", "operator"}
        Route (b) (:func:`riccati_route`) or the thesis' route (a) (:func:`operator_route`).
    A_bar : (n_c, n_m) array, optional
        Route (a) only: the structural stage's normalised constraints Ā (3.3);
        default (and for n_m = n_a) empty.
    B_a_bar : (n_a, n_a) array, optional
        Route (a) only: the pseudo-transfer matrix B̄a (3.4).

    Returns
    -------
    ControlLaw

    Raises
    ------
    ControlError
        The problem has no stabilising optimal control (see :func:`check_solvable`).
    InputError
        Unknown ``route``, or a dense solution estimated above ``RICCATI_TIME_LIMIT``
        (:func:`~cmsoc.control.problem.check_size`, field ``modes``): refused before it starts.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3, eqs. (3.7), (3.15)–(3.20); Appendix B, eq. (A.2)
    """
    if route in ROUTES:
        check_size(problem)
    if route == "riccati":
        return check_stable(riccati_route(problem))
    if route == "operator":
        return check_stable(operator_route(problem, A_bar if A_bar is not None else np.zeros((0, problem.n_modes)),
                                          B_a_bar))
    raise InputError("route", f"unknown route {route!r} ({', '.join(ROUTES)})")


def solve_checked(problem: ModalProblem, route: str = "riccati", A_bar: np.ndarray | None = None,
                  B_a_bar: np.ndarray | None = None, cross_check: bool = True) -> tuple[ControlLaw, float | None, list[str]]:
    """:func:`solve` by ``route``, its poles cross-checked by the other route.

    Route (a) needs the structural stage's B̄a, and Ā unless n_m = n_a; without
    them it is skipped (and refused as the main route).  A failing cross-check
    never takes the main result down: it becomes a note.

    Parameters
    ----------
    problem : ModalProblem
    route : {"riccati", "operator"}
    A_bar, B_a_bar : arrays, optional
        Ā (3.3) and B̄a (3.4) of the structural stage (None where undefined).
    cross_check : bool
        Solve by the other route too and compare the closed-loop poles.

    Returns
    -------
    law : ControlLaw
    agreement : float or None
        Largest relative pole mismatch of the two routes (None without a cross-check).
    notes : list of str
        Disagreement beyond ``ROUTE_AGREEMENT``, a skipped or failed cross-check,
        a residual beyond ``RESIDUAL_WARN``.

    Raises
    ------
    ControlError
        No stabilising optimal control, or route (a) asked for without Ā, B̄a.
    InputError
        The dense solution is estimated above ``RICCATI_TIME_LIMIT`` (field ``modes``).
    """
    operator_ok = B_a_bar is not None and (problem.n_modes == problem.n_actuators or A_bar is not None)
    if route == "operator" and not operator_ok:
        raise ControlError("route (a) needs a normalisable Ā and B̄a (see the structural diagnostics); "
                           "route riccati does not")
    seconds = check_size(problem)
    law = solve(problem, route, A_bar, B_a_bar)
    agreement, notes = None, []
    if seconds > RICCATI_NOTE_SECONDS:
        notes.append(f"n_m = {problem.n_modes} modes: the dense solution (a pencil of order "
                     f"{4 * problem.n_modes + problem.n_actuators:,}) was estimated at {seconds:.0f} s before it "
                     "started")
    if cross_check and operator_ok and problem.n_modes > CROSS_CHECK_MAX_MODES:
        notes.append(f"cross-check by the other route skipped: n_m = {problem.n_modes} > {CROSS_CHECK_MAX_MODES} "
                     "(route (a)'s pencil of order 4·n_m costs (4·n_m)³ and its QZ sort dominates); poles from "
                     f"route {'(b)' if route == 'riccati' else '(a)'} only")
    elif cross_check and operator_ok:
        try:
            other = solve(problem, "operator" if route == "riccati" else "riccati", A_bar, B_a_bar)
            agreement = pole_mismatch(law.poles, other.poles)
            if agreement > ROUTE_AGREEMENT:
                notes.append(f"routes (a) and (b) disagree on the poles by {agreement:.1e} (relative): "
                             "the problem is badly conditioned, trust route (b)")
        except (ControlError, np.linalg.LinAlgError) as err:
            notes.append(f"cross-check by the other route failed: {err}")
    elif cross_check:
        notes.append("route (a) skipped (Ā or B̄a undefined): poles from route (b) only")
    if law.accuracy > RESIDUAL_WARN:
        notes.append(f"route {law.route}: relative residual {law.accuracy:.1e}, results may be inaccurate")
    return law, agreement, notes


def check_stable(law: ControlLaw) -> ControlLaw:
    """Raise ControlError unless every closed-loop pole decays (Re λ < −IMAG_AXIS_RTOL·|λ|max).

    A mode the actuators cannot reach (e.g. one of two equal-frequency modes seen
    by a single actuator in one combination only) keeps an undamped pole even
    when the Hamiltonian test of :func:`check_solvable` is blurred by rounding.
    """
    lam = np.asarray(law.poles)
    scale = max(float(np.abs(lam).max()), 1e-300) if lam.size else 1.0
    slow = lam.real >= -IMAG_AXIS_RTOL * scale
    if np.any(slow):
        worst = lam[slow][np.argmax(lam[slow].real)]
        raise ControlError(f"the closed loop keeps {int(slow.sum())} pole(s) that do not decay (e.g. "
                           f"{worst:.4g}): a mode is not reachable by the actuators, no stabilising optimal "
                           "control exists")
    return law
