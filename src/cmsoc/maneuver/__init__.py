"""Finite-horizon maneuvers (§4.2): bring the modal state from x(0) = x0 to rest at t_f
with minimum ½∫₀^{t_f}(ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt, U = B̂F_a (the constraints ĀU = 0).

* :func:`exact_maneuver` (:mod:`~cmsoc.maneuver.exact`) — the Hamiltonian two-point
  boundary value problem in the orthonormal input basis (as :mod:`cmsoc.control`'s
  route (b)), split into invariant subspaces so that long horizons stay well
  conditioned; :func:`horizon_sweep` reuses the split for a range of t_f.
* :func:`closed_form_basis` (:mod:`~cmsoc.maneuver.basis`) — the coefficients of the
  solution in the polynomial–trigonometric basis of (4.17) (t^j e^{rt} for each root r of
  multiplicity > j), fitted to the exact solution and checked by its residual.
* :func:`collocation_maneuver` (:mod:`~cmsoc.maneuver.collocation`) — an independent
  check by CasADi direct collocation (Opti stack, IPOPT): Legendre–Gauss collocation of
  degree d on N intervals; :func:`collocation_check` chooses the mesh.
* :func:`qp_maneuver` (:mod:`~cmsoc.maneuver.qp`) — the same problem on a time grid with
  |F_a| ≤ F_max and bounds on output DOFs, as a sparse convex QP (Clarabel; the same QP in
  cvxpy is the tests' reference route); piecewise-linear control and the
  exact first-order-hold discretisation, so the force limit holds between grid points
  too (the output bounds are imposed at the grid points).
* :func:`shortest_horizon` (:mod:`~cmsoc.maneuver.horizon`) — bisection on t_f for the
  smallest feasible horizon.
* :func:`plan` (:mod:`~cmsoc.maneuver.planning`) — one maneuver by one method with its
  cross-checks.

:class:`ManeuverSolution`, its peaks (:func:`peak_abs_exact`) and the comparison of two
solutions (:func:`agreement`) are in :mod:`~cmsoc.maneuver.solution`.  Every name is
re-exported here.
"""

from __future__ import annotations

from ..control import ModalProblem, hamiltonian
from .solution import ManeuverSolution, agreement, peak_abs_exact
from .exact import exact_maneuver, horizon_sweep
from .basis import closed_form_basis
from .collocation import collocation_check, collocation_maneuver
from .qp import foh_discretisation, qp_maneuver
from .horizon import shortest_horizon
from .planning import ManeuverPlan, Request, plan

__all__ = [
    "ModalProblem", "hamiltonian",
    "ManeuverSolution", "peak_abs_exact", "agreement",
    "exact_maneuver", "horizon_sweep",
    "closed_form_basis",
    "collocation_maneuver", "collocation_check",
    "foh_discretisation", "qp_maneuver",
    "shortest_horizon",
    "ManeuverPlan", "Request", "plan",
]
