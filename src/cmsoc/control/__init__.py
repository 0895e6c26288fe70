"""Control stage (§3.3): the exact time-invariant CMSOC solution.

The problem: minimise J = ½∫₀^∞ (ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt (3.7) subject to
η̈ + Δη̇ + Ωη = U (2.12) and the under-actuation constraints ĀU = 0 (3.2),
i.e. U = B̂F_a.  Two independent routes solve it:

(a) :func:`operator_route`, the thesis' route: the matrix differential
    operator E_p(D) of (3.15)–(3.16), its characteristic roots (3.17) and the
    integration constants fixed by the initial conditions.  Here E_p(r) is
    linearised as a block-companion pencil and its stable deflating subspace
    is computed by an ordered QZ decomposition, which covers repeated and real
    roots where the form (3.19) does not apply.  The roots are never taken
    from an expanded scalar polynomial.
(b) :func:`riccati_route`: with U = B̂F_a the problem is an LQR with state
    x = (η, η̇) and input F_a.  It is solved for w = R_b F_a with B̂ = Q_b R_b
    (QR), so the Riccati equation only sees the orthonormal basis Q_b of
    range(B̂) and the weight Q_bᵀRQ_b; an ill-conditioned actuator set (huge κ)
    stays in the triangular R_b, applied at the end by back-substitution.

Both give a :class:`ControlLaw`, the closed loop ẋ = A_cl x with
F_a = −[g_d g_v] x (A.2); :func:`solve_case` evaluates trajectories, forces,
settling times, peaks and the cost from it in closed form.

The package, one module per seam (every name is re-exported here):

* :mod:`~cmsoc.control.problem` — the modal problem (2.12), (3.7), its energy
  weights (2.8) and damping Δ, the orthonormal input basis, the Hamiltonian
  (3.17) with the solvability check, and the :class:`ControlLaw` both routes return;
* :mod:`~cmsoc.control.riccati` — route (b);
* :mod:`~cmsoc.control.pencil` — route (a), the operator E_p(D) (3.15)–(3.16) and
  the note on the sign of Δ in (3.16b)/(3.16c);
* :mod:`~cmsoc.control.routes` — :func:`solve` by either route, :func:`solve_checked`
  (the routes' cross-check) and :func:`check_stable`;
* :mod:`~cmsoc.control.response` — evaluating a law: poles (3.18), the flow (3.20),
  settling times, peaks and the cost (3.7);
* :mod:`~cmsoc.control.sensors` — output feedback: C̃ (A.1) and the sensor gains G (A.7).
"""

from __future__ import annotations

from ..errors import ControlError
from .problem import ControlLaw, ModalProblem, check_solvable, energy_weights, hamiltonian, modal_damping
from .problem import _orthonormal_input
from .riccati import riccati_route
from .pencil import characteristic_roots, operator_coefficients, operator_route
from .routes import ROUTES, check_stable, solve, solve_checked
from .response import (Flow, Pole, assign_poles, cost, damped_sinusoids, lyapunov_cost_matrix, output_settling_time,
                       peak_abs, pole_mismatch)
from .sensors import modal_sensor_matrix, observability

__all__ = [
    "ControlError",
    "ModalProblem", "energy_weights", "modal_damping", "ControlLaw", "hamiltonian", "check_solvable",
    "riccati_route",
    "operator_coefficients", "characteristic_roots", "operator_route",
    "ROUTES", "solve", "solve_checked", "check_stable",
    "Pole", "assign_poles", "Flow", "output_settling_time", "damped_sinusoids", "peak_abs", "pole_mismatch",
    "cost", "lyapunov_cost_matrix",
    "modal_sensor_matrix", "observability",
    "_orthonormal_input",           # private, but imported from here by the tests and by older maneuver modules
]
