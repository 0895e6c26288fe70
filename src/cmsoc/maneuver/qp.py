r"""The maneuver with limits as a sparse convex QP (§4.2).

On the grid t_k = kh, h = t_f/N, the control is piecewise linear and the dynamics
ẋ = Ax + [0; B̂]F_a are discretised exactly by first-order hold (van Loan),

.. math:: x_{k+1} = A_d x_k + G_0 u_k + G_1 u_{k+1}

(:func:`foh_discretisation`).  The QP, with trapezoid weights w_k and R_f = B̂ᵀRB̂,

.. math:: \min ½ \sum_k w_k (x_kᵀQx_k + u_kᵀR_f u_k)  \text{ s.t. }  x_0 = x0,\ x_N = 0,\
          |u_k| ≤ F,\ |C x_k| ≤ y,

is solved by Clarabel on its assembled sparse matrices (the same QP in cvxpy is the
tests' reference route) (:func:`qp_maneuver`).  F_a being piecewise linear, the force
limit holds between grid points too; the output bounds are imposed at the grid points.
Infeasibility is reported in the solution's status, not raised.
"""

from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from ..control.problem import ModalProblem, normalised_weights
from ..errors import InputError
from .solution import ManeuverSolution


def foh_discretisation(A: np.ndarray, B: np.ndarray, h: float):
    """x_{k+1} = Ad x_k + G0 u_k + G1 u_{k+1}, exact for u linear on each step (van Loan).

    First-order-hold discretisation of ẋ = Ax + Bu, from one matrix exponential
    of [[A, B, 0], [0, 0, I/h], [0, 0, 0]]·h.

    Parameters
    ----------
    A : (n, n) array
    B : (n, m) array
    h : float
        Step [s].

    Returns
    -------
    Ad : (n, n) array
        e^{Ah}.
    G0, G1 : (n, m) arrays
        Input matrices of u_k and u_{k+1}.
    """
    n, m = B.shape
    M = np.zeros((n + 2 * m, n + 2 * m))
    M[:n, :n], M[:n, n:n + m] = A, B
    M[n:n + m, n + m:] = np.eye(m) / h
    X = la.expm(M * h)
    Ad, Gf, Gr = X[:n, :n], X[:n, n:n + m], X[:n, n + m:]
    return Ad, Gf - Gr, Gr


def qp_maneuver(problem: ModalProblem, x0: np.ndarray, horizon: float, intervals: int = 200,
                force_limit=None, output_rows: np.ndarray | None = None, output_limits=None,
                solver: str = "clarabel") -> ManeuverSolution:
    """The maneuver on a grid as a sparse QP (Clarabel), with optional |F_a| ≤ F_max and
    |rows·x| ≤ limits at the grid points; infeasibility is reported in ``status``.

    Minimises ½∫₀^{t_f}(xᵀQx + F_aᵀB̂ᵀRB̂F_a) dt (3.7) with U = B̂F_a (so ĀU = 0
    (3.2) holds), trapezoid rule on the grid, subject to x(0) = x0, x(t_f) = 0
    (3.6a), (3.6b) and the exact first-order-hold dynamics (:func:`foh_discretisation`);
    F_a is piecewise linear, so |F_a| ≤ F_max holds between grid points too.

    Parameters
    ----------
    problem, x0
        The modal problem and the initial modal state (η, η̇), as for :func:`exact_maneuver`.
    horizon : float
        t_f [s].
    intervals : int
        Number of grid intervals.
    force_limit : float or (n_a,) array, optional
        F_max per actuator.
    output_rows : (n_out, 2n_m) array, optional
        Rows of the bounded outputs y = rows·x.
    output_limits : (n_out,) array, optional
        Bounds on |y|, imposed at the grid points (with ``output_rows``).
    solver : {"clarabel", "cvxpy"}
        Clarabel on the assembled sparse QP (default), or the same QP stated in cvxpy
        (also solved by Clarabel; the reference route, 1.3 s to import).

    Returns
    -------
    ManeuverSolution
        ``method="qp"``; states and forces NaN and cost NaN unless ``status`` is
        "optimal" or "optimal_inaccurate" (e.g. "infeasible", "solver_error: ...").

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.1, eqs. (3.6a), (3.6b), (3.7); §4.2
    """
    problem, scale = normalised_weights(problem)      # (Q/c, R/c): the same maneuver, the cost × c
    n, n_a = problem.n_modes, problem.n_actuators
    A = problem.state_matrix
    Bx = np.vstack([np.zeros((n, n_a)), problem.B_hat])
    h = horizon / intervals
    Ad, G0, G1 = foh_discretisation(A, Bx, h)
    Rf = problem.B_hat.T @ (problem.R[:, None] * problem.B_hat)
    w = np.full(intervals + 1, h)
    w[[0, -1]] = h / 2                                    # trapezoid weights
    F = None if force_limit is None else np.broadcast_to(np.asarray(force_limit, float), (n_a,))
    y = None if output_rows is None or output_limits is None else np.asarray(output_limits, float)
    qp = _QP(problem.state_weight, Rf, w, Ad, G0, G1, np.asarray(x0, float), F, output_rows if y is not None else None, y)
    if solver not in ("clarabel", "cvxpy"):
        raise InputError("solver", f"unknown QP route {solver!r} (clarabel, cvxpy)")
    times = np.linspace(0, horizon, intervals + 1)
    X, U, value, status = qp.solve_cvxpy() if solver == "cvxpy" else qp.solve()
    if status not in ("optimal", "optimal_inaccurate"):
        return ManeuverSolution("qp", horizon, times, np.full((intervals + 1, 2 * n), np.nan),
                                np.full((intervals + 1, n_a), np.nan), float("nan"), status=status)
    return ManeuverSolution("qp", horizon, times, X, U, value * scale, status=status, info={"intervals": intervals})


@dataclass(frozen=True, eq=False)
class _QP:
    """min ½ Σ_k w_k (x_kᵀQx_k + u_kᵀR_f u_k)  s.t.  x_0 = x0, x_N = 0,
    x_{k+1} = Ad x_k + G0 u_k + G1 u_{k+1},  |u_k| ≤ F,  |C x_k| ≤ y  (the QP of :func:`qp_maneuver`)."""

    Q: np.ndarray
    Rf: np.ndarray
    w: np.ndarray                  # (N+1,) trapezoid weights
    Ad: np.ndarray
    G0: np.ndarray
    G1: np.ndarray
    x0: np.ndarray
    F: np.ndarray | None           # (n_a,) force limits
    C: np.ndarray | None           # (n_out, 2n) bounded output rows
    y: np.ndarray | None           # (n_out,) output limits

    _STATUS = {"Solved": "optimal", "AlmostSolved": "optimal_inaccurate", "PrimalInfeasible": "infeasible",
               "AlmostPrimalInfeasible": "infeasible_inaccurate", "DualInfeasible": "unbounded",
               "AlmostDualInfeasible": "unbounded_inaccurate"}

    def solve(self):
        """Clarabel on the sparse QP directly: v = (x_0 … x_N, u_0 … u_N), A v + s = b, s ∈ {0}ᵉ × R₊ⁱ."""
        import clarabel
        import scipy.sparse as sp

        N1, nx, m = len(self.w), len(self.x0), self.G0.shape[1]
        N = N1 - 1
        nX = N1 * nx
        W = sp.diags(self.w)
        P = sp.block_diag([sp.kron(W, sp.csc_matrix(self.Q)), sp.kron(W, sp.csc_matrix(self.Rf))], format="csc")
        first, last = sp.eye(1, N1, 0), sp.eye(1, N1, N)
        nxt, cur = sp.eye(N, N1, 1), sp.eye(N, N1, 0)
        zero_u = sp.csr_matrix((nx, N1 * m))
        eq = sp.vstack([sp.hstack([sp.kron(first, sp.eye(nx)), zero_u]),
                        sp.hstack([sp.kron(last, sp.eye(nx)), zero_u]),
                        sp.hstack([sp.kron(nxt, sp.eye(nx)) - sp.kron(cur, sp.csr_matrix(self.Ad)),
                                   -sp.kron(cur, sp.csr_matrix(self.G0)) - sp.kron(nxt, sp.csr_matrix(self.G1))])])
        b = [self.x0, np.zeros(nx), np.zeros(N * nx)]
        rows = [eq]
        if self.F is not None:                 # ±u ≤ F
            Iu = sp.hstack([sp.csr_matrix((N1 * m, nX)), sp.eye(N1 * m)])
            rows += [Iu, -Iu]
            b += [np.tile(self.F, N1)] * 2
        if self.C is not None:                 # ±C x ≤ y
            Cx = sp.hstack([sp.kron(sp.eye(N1), sp.csr_matrix(self.C)), sp.csr_matrix((N1 * len(self.y), N1 * m))])
            rows += [Cx, -Cx]
            b += [np.tile(self.y, N1)] * 2
        A = sp.vstack(rows, format="csc")
        settings = clarabel.DefaultSettings()
        settings.verbose = False
        cones = [clarabel.ZeroConeT(eq.shape[0])] + ([clarabel.NonnegativeConeT(A.shape[0] - eq.shape[0])]
                                                     if A.shape[0] > eq.shape[0] else [])
        sol = clarabel.DefaultSolver(sp.triu(P, format="csc"), np.zeros(P.shape[0]), A, np.concatenate(b),
                                     cones, settings).solve()
        status = self._STATUS.get(str(sol.status).split(".")[-1], f"solver_error: {sol.status}")
        v = np.asarray(sol.x)
        return v[:nX].reshape(N1, nx), v[nX:].reshape(N1, m), float(sol.obj_val), status

    def solve_cvxpy(self):
        """The same QP through cvxpy + Clarabel (the reference route of the tests)."""
        import cvxpy as cp

        N1, nx, m = len(self.w), len(self.x0), self.G0.shape[1]
        X, U = cp.Variable((N1, nx)), cp.Variable((N1, m))
        cons = [X[0] == self.x0, X[-1] == 0, X[1:].T == self.Ad @ X[:-1].T + self.G0 @ U[:-1].T + self.G1 @ U[1:].T]
        if self.F is not None:
            cons.append(cp.abs(U) <= self.F[None, :])
        if self.C is not None:
            cons.append(cp.abs(X @ self.C.T) <= self.y[None, :])
        sw = np.sqrt(self.w)[:, None]
        terms = [cp.sum_squares(cp.multiply(sw, U @ la.cholesky(self.Rf, lower=False).T))]
        if np.any(self.Q):
            terms.append(cp.sum_squares(cp.multiply(sw, X @ la.cholesky(self.Q + 1e-300 * np.eye(len(self.Q)),
                                                                        lower=False).T)))
        prob = cp.Problem(cp.Minimize(0.5 * sum(terms)), cons)
        try:
            with warnings.catch_warnings():       # "may be inaccurate" is reported through the status instead
                warnings.simplefilter("ignore", UserWarning)
                prob.solve(solver=cp.CLARABEL)
        except cp.error.SolverError as err:
            return None, None, float("nan"), f"solver_error: {err}"
        if prob.value is None or X.value is None:
            return None, None, float("nan"), prob.status
        return X.value, U.value, float(prob.value), prob.status
