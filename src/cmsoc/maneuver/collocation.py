r"""An independent check of the exact maneuver: CasADi direct collocation (Opti stack, IPOPT).

Legendre–Gauss collocation of degree d on N intervals of length h = t_f/N: the state
is a polynomial of degree d through x_k and the collocation values x_{k,j} at the
Legendre roots τ_j, the control is interpolated through the same points, and

.. math:: \sum_r D_{rj} x_{k,r} = h (A x_{k,j} + B u_{k,j}),   x_{k+1} = \sum_r ℓ_r(1) x_{k,r}

(:func:`collocation_maneuver`).  With d = 3 the peak-force error is e(N) ≈ C N⁻³ (the
cost error ∝ N⁻⁶), so :func:`collocation_check` takes the mesh for a target tolerance
from a coarse one, N₂ = ⌈N₁ (e₁ / (tol/2))^{1/3}⌉, and reports the observed rate
log(e₁/e₂)/log(N₂/N₁) of the error.
"""

from __future__ import annotations

import time
from contextlib import contextmanager

import numpy as np

from .. import interrupts
from ..control.problem import ModalProblem, normalised_weights
from ..errors import SolverError
from .solution import ManeuverSolution, agreement, peak_abs_exact


@contextmanager
def _quiet_stderr():
    """Hold back what C code writes to file descriptor 2 during the block (CasADi/IPOPT warnings);
    it is written out again if the block fails for a reason other than an interrupt."""
    import os
    import tempfile
    try:
        saved = os.dup(2)
    except OSError:                          # no fd 2 (embedded interpreters): nothing to hold back
        yield
        return
    with tempfile.TemporaryFile() as tmp:
        os.dup2(tmp.fileno(), 2)
        ok = False
        try:
            yield
            ok = True
        finally:
            os.dup2(saved, 2)
            os.close(saved)
            if not ok and not interrupts.pending():
                tmp.seek(0)
                os.write(2, tmp.read())


def collocation_maneuver(problem: ModalProblem, x0: np.ndarray, horizon: float, intervals: int = 40,
                         degree: int = 3, max_seconds: float | None = None) -> ManeuverSolution:
    r"""Legendre–Gauss collocation with CasADi's Opti stack and IPOPT (an independent check).

    On N intervals of length h = t_f/N the state is a polynomial of degree d through
    x_k and the collocation values x_{k,j} at τ_j (Legendre roots), the control u_{k,j}
    is interpolated through the same points, and

    .. math:: \sum_r D_{rj} x_{k,r} = h (A x_{k,j} + B u_{k,j}),  x_{k+1} = \sum_r ℓ_r(1) x_{k,r},
              J = ½ \sum_{k,j} w_j h (x_{k,j}ᵀQx_{k,j} + u_{k,j}ᵀ B̂ᵀRB̂ u_{k,j}).

    The constraints are built for all intervals at once (one matrix constraint per
    collocation point).  Degree 3: the force converges as h³, the cost as h⁶.

    Parameters
    ----------
    problem, x0, horizon
        As :func:`exact_maneuver`.
    intervals, degree : int
        N and d.
    max_seconds : float, optional
        IPOPT's CPU-time budget (``max_cpu_time``); exceeded, a SolverError.

    Returns
    -------
    ManeuverSolution
        Sampled at 40 points per interval; ``info`` has intervals, degree, iterations.
    """
    import casadi as ca

    problem, scale = normalised_weights(problem)      # (Q/c, R/c): the same maneuver, the cost × c
    n, n_a = problem.n_modes, problem.n_actuators
    N, d = int(intervals), int(degree)
    A = problem.state_matrix
    Bx = np.vstack([np.zeros((n, n_a)), problem.B_hat])
    Q = problem.state_weight
    Rf = problem.B_hat.T @ (problem.R[:, None] * problem.B_hat)
    tau = np.append(0.0, ca.collocation_points(d, "legendre"))
    # Lagrange basis on tau: derivative matrix D, end-point coefficients Dend, quadrature weights W
    Dm = np.zeros((d + 1, d + 1))
    Dend = np.zeros(d + 1)
    W = np.zeros(d + 1)
    for j in range(d + 1):
        p = np.poly1d([1.0])
        for r in range(d + 1):
            if r != j:
                p *= np.poly1d([1.0, -tau[r]]) / (tau[j] - tau[r])
        Dend[j] = p(1.0)
        dp = np.polyder(p)
        Dm[j] = [dp(tau[r]) for r in range(d + 1)]
        W[j] = np.polyint(p)(1.0)
    h = horizon / N
    opti = ca.Opti()
    Xk = opti.variable(2 * n, N + 1)
    Xc = [opti.variable(2 * n, N) for _ in range(d)]          # collocation value j on every interval
    Uc = [opti.variable(n_a, N) for _ in range(d)]
    opti.subject_to(Xk[:, 0] == x0)
    opti.subject_to(Xk[:, -1] == 0)
    pts = [Xk[:, :-1]] + Xc
    Ad, Bd, Qd, Rd = (ca.DM(M) for M in (A, Bx, Q, Rf))
    J = 0
    for j in range(1, d + 1):
        xp = sum(float(Dm[r, j]) * pts[r] for r in range(d + 1))
        xj, uj = Xc[j - 1], Uc[j - 1]
        opti.subject_to(xp == h * (ca.mtimes(Ad, xj) + ca.mtimes(Bd, uj)))
        J += 0.5 * W[j] * h * (ca.dot(xj, ca.mtimes(Qd, xj)) + ca.dot(uj, ca.mtimes(Rd, uj)))
    opti.subject_to(Xk[:, 1:] == sum(float(Dend[r]) * pts[r] for r in range(d + 1)))
    opti.minimize(J)
    opti.solver("ipopt", {"print_time": 0, "expand": True},
                {"print_level": 0, "sb": "yes", "tol": 1e-12, "acceptable_tol": 1e-10, "max_iter": 500,
                 "hessian_constant": "yes", "jac_c_constant": "yes", "jac_d_constant": "yes",
                 **({} if max_seconds is None else {"max_cpu_time": float(max_seconds)})})
    try:
        with _quiet_stderr():               # CasADi's own warnings (e.g. an interrupt) go to fd 2 directly
            sol = opti.solve()
    except RuntimeError as err:
        interrupts.check()                  # Ctrl-C inside IPOPT reaches us as a solver failure
        raise SolverError(f"IPOPT failed on the collocation maneuver ({N} intervals): {err}") from None
    # dense evaluation: the control is the degree-(d−1) interpolant of the collocation values
    fine = np.linspace(0.0, 1.0, 41)
    tc = tau[1:]
    L = np.stack([np.prod([(fine - tc[r]) / (tc[j] - tc[r]) for r in range(d) if r != j], axis=0)
                  for j in range(d)], axis=1)
    Lx = np.stack([np.prod([(fine - tau[r]) / (tau[j] - tau[r]) for r in range(d + 1) if r != j], axis=0)
                   for j in range(d + 1)], axis=1)
    xk = np.asarray(sol.value(Xk)).reshape(2 * n, N + 1)
    xc = np.stack([xk[:, :-1]] + [np.asarray(sol.value(X)).reshape(2 * n, N) for X in Xc])     # (d+1, 2n, N)
    uc = np.stack([np.asarray(sol.value(U)).reshape(n_a, N) for U in Uc])                     # (d, n_a, N)
    xs = np.einsum("fr,rik->kfi", Lx[:-1], xc).reshape(-1, 2 * n)
    fs = np.einsum("fj,jak->kfa", L[:-1], uc).reshape(-1, n_a)
    times = (np.arange(N)[:, None] * h + h * fine[None, :-1]).ravel()
    times = np.append(times, horizon)
    xs = np.vstack([xs, xk[:, -1]])
    fs = np.vstack([fs, L[-1] @ uc[:, :, -1]])
    return ManeuverSolution("collocation", horizon, times, xs, fs, float(sol.value(J)) * scale,
                            info={"intervals": N, "degree": d, "iterations": int(sol.stats()["iter_count"])})


def collocation_check(problem: ModalProblem, x0: np.ndarray, exact: ManeuverSolution, tol: float = 1e-4,
                      degree: int = 3, max_intervals: int = 400, start: int | None = None,
                      max_seconds: float | None = None) -> dict:
    r"""Cross-check an exact maneuver by collocation on as few intervals as the error estimate allows.

    Degree-3 Legendre collocation has a peak-force error e(N) ≈ C N⁻³ (and a cost
    error ∝ N⁻⁶).  A coarse mesh N₁ (``start``, default two intervals per period of
    the fastest mode, at least 20) gives e₁; the mesh for the target is then

    .. math:: N_2 = \lceil N_1 (e_1 / (tol/2))^{1/3} \rceil,

    capped at ``max_intervals``, with one more such step if e₂ still exceeds ``tol``.
    The observed rate log(e₁/e₂)/log(N₂/N₁) is reported: close to 3 it says both
    solutions converge to the same maneuver; an error that stalls says the exact one
    (or the collocation) is wrong.

    Parameters
    ----------
    problem, x0
        As :func:`exact_maneuver`.
    exact : ManeuverSolution
        The exact solution being checked.
    tol : float
        Target relative peak-force agreement.
    degree, max_intervals, start : int
        Collocation degree, the largest mesh, the coarse mesh.
    max_seconds : float, optional
        IPOPT's CPU-time budget for the check's solves together (a SolverError when spent).

    Returns
    -------
    dict
        ``peak_force_rel``, ``cost_rel``, ``intervals`` (of the final mesh), ``method``
        ("collocation"), ``rate`` (observed order of the peak-force error, None after one solve)
        and ``meshes`` (every N solved).
    """
    T = exact.horizon
    w_max = float(np.max(problem.omega)) if problem.n_modes else 0.0
    n = int(start) if start is not None else max(20, int(np.ceil(2 * T * w_max / (2 * np.pi))))
    n = min(n, max_intervals)
    pk = peak_abs_exact(exact)
    history = []
    t0 = time.process_time()
    for _ in range(3):
        left = None if max_seconds is None else max_seconds - (time.process_time() - t0)
        if left is not None and left <= 0:
            if history:
                break
            raise SolverError(f"the collocation check ran out of its {max_seconds:g} s")
        co = collocation_maneuver(problem, x0, T, n, degree, max_seconds=left)
        a = agreement(exact, co, pk)
        history.append((n, a))
        e = a["peak_force_rel"]
        if e <= tol or n >= max_intervals:
            break
        n_next = int(np.ceil(n * (2.0 * e / tol) ** (1.0 / 3.0)))
        n = min(max(n_next, n + 1), max_intervals)
    rate = None
    if len(history) > 1:
        (n1, a1), (n2, a2) = history[-2], history[-1]
        if a1["peak_force_rel"] > 0 and a2["peak_force_rel"] > 0:
            rate = float(np.log(a1["peak_force_rel"] / a2["peak_force_rel"]) / np.log(n2 / n1))
    out = dict(history[-1][1])
    out.update(rate=rate, meshes=[h[0] for h in history])
    return out
