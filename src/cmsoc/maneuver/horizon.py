"""The shortest feasible horizon for the limits (§4.2): bisection on t_f over the QP's feasibility.

A horizon is feasible when :func:`~cmsoc.maneuver.qp.qp_maneuver` finds a maneuver within
the limits ("optimal" or "optimal_inaccurate"); a numerical failure counts as not
feasible.  A feasible upper end t_hi is first halved until infeasible (at most eight
times, not below t_lo: a feasible t_lo is returned, the limits do not bind), an
infeasible one doubled (at most 20 times); then [t_lo, t_hi], t_lo infeasible and t_hi
feasible, is bisected until t_hi − t_lo ≤ rtol·t_hi (:func:`shortest_horizon`).
"""

from __future__ import annotations

import numpy as np

from ..control.problem import ModalProblem
from ..errors import SolverError
from .qp import qp_maneuver
from .solution import ManeuverSolution


def shortest_horizon(problem: ModalProblem, x0: np.ndarray, t_lo: float, t_hi: float, rtol: float = 1e-3,
                     **limits) -> tuple[float, ManeuverSolution]:
    """Smallest feasible t_f in [t_lo, t_hi] for the limits (bisection on QP feasibility).

    A horizon where the solver fails numerically counts as not feasible (nothing is
    certified there).  If t_lo itself is feasible it is returned: the limits do not bind.
    An infeasible t_hi is doubled (up to 20 times) until feasible.

    Parameters
    ----------
    problem, x0
        The modal problem and the initial modal state (η, η̇), as for :func:`exact_maneuver`.
    t_lo, t_hi : float
        Search bracket [s].
    rtol : float
        Relative width at which bisection stops.
    **limits
        Passed to :func:`qp_maneuver` (intervals, force_limit, output_rows, output_limits).

    Returns
    -------
    horizon : float
        The shortest feasible t_f found [s] (feasible, within rtol of infeasible).
    solution : ManeuverSolution
        The QP solution at that horizon.

    Raises
    ------
    SolverError
        No feasible horizon up to 2²⁰ t_hi.
    """
    feasible = lambda T: qp_maneuver(problem, x0, T, **limits)
    ok = lambda sol: sol.status in ("optimal", "optimal_inaccurate")
    hi = feasible(t_hi)
    if ok(hi):
        # bracket from below: halve until infeasible (or the limits do not bind at all)
        lo_t = t_hi
        for _ in range(8):
            lo_t /= 2
            if lo_t < t_lo:
                break
            lo_sol = feasible(lo_t)
            if not ok(lo_sol):
                t_lo = lo_t
                break
            t_hi, hi = lo_t, lo_sol
        else:
            return t_hi, hi
        if lo_t < t_lo:
            lo_sol = feasible(t_lo)
            if ok(lo_sol):
                return t_lo, lo_sol
    grow = 0
    while hi.status not in ("optimal", "optimal_inaccurate"):
        t_lo, t_hi = t_hi, 2 * t_hi
        hi = feasible(t_hi)
        grow += 1
        if grow > 20:
            raise SolverError("no feasible horizon found")
    while t_hi - t_lo > rtol * t_hi:
        mid = 0.5 * (t_lo + t_hi)
        s = feasible(mid)
        if s.status in ("optimal", "optimal_inaccurate"):
            t_hi, hi = mid, s
        else:
            t_lo = mid
    return t_hi, hi
