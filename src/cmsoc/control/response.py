r"""Evaluating a control law (§3.3.3): poles, the closed-loop flow, settling times, peaks and the cost.

Each closed-loop pole λ = −α ± iβ is the root (3.18) of one controlled mode
(:func:`assign_poles`): β its frequency, α its active damping, 3.5/α its
3 %-settling time.  For a diagonalisable closed loop the trajectory is the
decaying solution (3.20) fixed by the initial conditions (3.6a),

.. math:: x(t) = e^{A_{cl} t} x_0 = \sum_k V_k c_k e^{λ_k t},   c = V^{-1} x_0

(:class:`Flow`), so an output y(t) = C x(t) = Re Σ_k a_k e^{λ_k t} is a sum of
damped sinusoids e^{−α_k t}(c¹_k sin β_k t + c²_k cos β_k t)
(:func:`damped_sinusoids`); its settling time (:func:`output_settling_time`) and
its peak (:func:`peak_abs`) are read off this closed form.  The cost (3.7) is

.. math:: J = ½ x_0ᵀ P x_0

with the Riccati solution P (route b), or with the solution X of the closed-loop
Lyapunov equation A_clᵀX + XA_cl + Q + U_gᵀRU_g = 0 (route a), U = −U_g x
(:func:`cost`, :func:`lyapunov_cost_matrix`).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as la

from ..errors import ControlError
from ..tolerances import PEAK_SEARCH_SAMPLES, STILL_RTOL, TRANSIENT_BLOCK
from .problem import ControlLaw, ModalProblem


@dataclass(frozen=True)
class Pole:
    mode: int          # 1-based index of the mode it belongs to (eigenvector participation)
    alpha: float       # −Re > 0
    beta: float        # |Im|

    @property
    def settling_time(self) -> float:
        """3 %-settling time 3.5/α (e^−3.5 ≈ 0.03, §3.3.3); inf for a pole that does not decay."""
        return 3.5 / self.alpha if self.alpha > 0 else float("inf")


def assign_poles(A_cl: np.ndarray) -> list[Pole]:
    """One entry per conjugate pair or real pole, assigned to modes, in mode order.

    Each closed-loop pole λ = −α ± iβ is the root (3.18) of the k-th controlled
    mode: β its frequency, α its active damping, 3.5/α its 3 %-settling time.
    Participation of mode i in an eigenvector v: |η_i| (η̇_i = λη_i carries the
    same information).  With exactly one entry per mode the assignment is
    one-to-one (Hungarian method), otherwise each entry takes its largest.

    Parameters
    ----------
    A_cl : (2n_m, 2n_m) array
        Closed-loop matrix for x = (η, η̇).

    Returns
    -------
    list of Pole
        Sorted by (mode, α).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eqs. (3.18), (3.20)
    """
    from scipy.optimize import linear_sum_assignment

    n = A_cl.shape[0] // 2
    lam, V = la.eig(A_cl)
    tol = 1e-9 * max(np.abs(lam).max(), 1.0)
    keep = [k for k in range(2 * n) if lam[k].imag > tol or abs(lam[k].imag) <= tol]
    lam, V = lam[keep], V[:n, keep]
    part = np.abs(V) / np.maximum(np.abs(V).sum(axis=0), 1e-300)       # (n, entries)
    if len(keep) == n:
        rows, cols = linear_sum_assignment(-part.T)
        mode = np.empty(n, int)
        mode[rows] = cols
    else:
        mode = np.argmax(part, axis=0)
    poles = [Pole(int(m) + 1, float(-l.real), float(abs(l.imag))) for m, l in zip(mode, lam)]
    return sorted(poles, key=lambda p: (p.mode, p.alpha))


@dataclass(frozen=True, eq=False)
class Flow:
    """x(t) = exp(A_cl t) x0 in closed form: Σ_k V_k c_k e^{λ_k t}, or expm if A_cl is defective.

    For a diagonalisable closed loop this is the decaying solution (3.20) of
    the control stage, with V the eigenvectors of A_cl and c = V⁻¹x0 fixed by
    the initial conditions (3.6a); ``diagonal`` is False (and ``states`` uses
    expm) when cond(V) ≥ 1e8.

    Parameters
    ----------
    A : (2n_m, 2n_m) array
        Closed-loop matrix A_cl for x = (η, η̇).
    x0 : (2n_m,) array
        Initial state (η(0), η̇(0)).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.1, eq. (3.6a); §3.3.3, eq. (3.20)
    """

    A: np.ndarray
    x0: np.ndarray
    lam: np.ndarray = field(init=False)
    V: np.ndarray = field(init=False)
    c: np.ndarray = field(init=False)
    diagonal: bool = field(init=False)

    def __post_init__(self):
        lam, V = la.eig(self.A)
        ok = np.linalg.cond(V) < 1e8
        object.__setattr__(self, "lam", lam)
        object.__setattr__(self, "V", V)
        object.__setattr__(self, "c", la.solve(V, self.x0.astype(complex)) if ok else None)
        object.__setattr__(self, "diagonal", bool(ok))

    def states(self, t) -> np.ndarray:
        """(len(t), 2n_m)"""
        t = np.atleast_1d(np.asarray(t, float))
        out = np.empty((len(t), len(self.x0)))
        step = TRANSIENT_BLOCK if self.diagonal else max(1, TRANSIENT_BLOCK // max(1, len(self.x0)) ** 2)
        for lo in range(0, len(t), step):                # blocks of samples: the temporaries stay small
            tb = t[lo:lo + step]
            if self.diagonal:
                out[lo:lo + len(tb)] = np.real(np.exp(np.outer(tb, self.lam)) * self.c @ self.V.T)
            else:
                out[lo:lo + len(tb)] = np.einsum("tij,j->ti", la.expm(tb[:, None, None] * self.A[None]), self.x0)
        return out

    def linear(self, C: np.ndarray):
        """Coefficients a (rows of C·x) and rates: (C x)(t) = Re Σ_k a_k e^{λ_k t}; None if defective."""
        if not self.diagonal:
            return None
        return (C @ self.V) * self.c, self.lam


def output_settling_time(flow: Flow, row: np.ndarray, level: float = 0.03) -> float | None:
    """The last time the output y(t) = row · x(t) leaves the band |y| ≤ level · max|y|.

    This is how a settling time is read off a trajectory plot ("x reaches 3 %"), as the
    thesis does for the gantry's trolley (§4.4: 3.5 s printed, 3.51 s here) — the other
    convention is the slowest pole's 3.5/α (:attr:`Pole.settling_time`).  Both are
    reported where they differ.  y(t) = Re Σ_k a_k e^{λ_k t} in closed form, sampled over
    ten slowest time constants at 20 points per period of the fastest pole; the last
    crossing is refined by bisection.

    An output whose peak is within ``STILL_RTOL`` of the size it could have, ‖row‖·‖x(0)‖, does not
    move: its "trajectory" is the rounding of the modal coordinates (the gantry's caseD starts with
    η₂(0) = −1.3e-15, and the 3 % settling of that noise changed with the library versions).

    Returns
    -------
    float or None
        None for an output that does not move.
    """
    lam = flow.lam
    alpha_min = max(-float(lam.real.max()), 1e-12)
    t_max = min(10.0 * 3.5 / alpha_min, 1e6)
    lin = flow.linear(np.atleast_2d(row))
    if lin is None:                                           # defective: sample the states
        y_of = lambda t: flow.states(t) @ row
    else:
        a, rates = lin[0][0], lin[1]
        y_of = lambda t: np.real(np.exp(np.outer(np.atleast_1d(t), rates)) @ a)
    n = int(min(200_001, max(2001, 20 * float(np.abs(lam.imag).max(initial=0.0)) * t_max / (2 * np.pi))))
    t = np.linspace(0.0, t_max, n)
    y = y_of(t)
    peak = float(np.abs(y).max())
    if not peak > STILL_RTOL * float(np.linalg.norm(row) * np.linalg.norm(flow.x0)):
        return None
    band = level * peak
    out = np.flatnonzero(np.abs(y) > band)
    if not len(out) or out[-1] == len(t) - 1:
        return 0.0 if not len(out) else float(t_max)
    lo, hi = t[out[-1]], t[out[-1] + 1]
    for _ in range(50):                          # bisection to the last crossing
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if abs(float(y_of(mid)[0])) > band else (lo, mid)
    return 0.5 * (lo + hi)


def damped_sinusoids(flow: Flow, C: np.ndarray, poles: list[Pole]):
    """Coefficients of the form (3.20): row j of C·x(t) = Σ_k e^{−α_k t}(c¹_kj sin β_k t + c²_kj cos β_k t).

    Returns an array (rows, len(poles), 2) of (c¹, c²), in the order of ``poles``
    (real poles have c¹ = 0).  Only for a diagonalisable closed loop.
    """
    lin = flow.linear(C)
    if lin is None:
        raise ControlError("the closed loop has repeated (defective) roots: the form (3.20) does not apply")
    a, lam = lin
    out = np.zeros((C.shape[0], len(poles), 2))
    for k, p in enumerate(poles):
        target = complex(-p.alpha, p.beta)
        j = int(np.argmin(np.abs(lam - target)))
        if p.beta > 0:
            out[:, k] = np.stack([-2 * a[:, j].imag, 2 * a[:, j].real], axis=-1)
        else:
            out[:, k, 1] = a[:, j].real
    return out


def peak_abs(flow: Flow, C: np.ndarray, t_min_span: float = 0.0):
    """max_t≥0 |(C x)(t)| per row of C, and where: sampled until the decay envelope
    falls below the peak found, then refined by a bounded scalar search.

    Used for the peak actuator forces (C = −gains, F_a = −gains·x) and peak
    responses of the closed-loop solution (3.20).

    Parameters
    ----------
    flow : Flow
        The closed-loop trajectory x(t).
    C : (n_rows, 2n_m) array
        Output rows on x = (η, η̇).
    t_min_span : float
        Sample at least up to this time [s] (still capped at PEAK_SEARCH_SAMPLES steps).

    Returns
    -------
    peaks, times : (n_rows,) arrays
        max |(C x)(t)| and the time [s] where it occurs.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.3, eq. (3.20)
    """
    from scipy.optimize import minimize_scalar

    lam = flow.lam
    rate = max(np.abs(lam).max(), 1e-12)
    dt = 0.1 / rate
    alpha_min = max(-lam.real.max(), 1e-12)
    t_cap = min(max(50.0 / alpha_min, t_min_span), dt * PEAK_SEARCH_SAMPLES)
    lin = flow.linear(C)
    best = np.zeros(C.shape[0])
    when = np.zeros(C.shape[0])
    t0, chunk = 0.0, 8192
    while t0 <= t_cap:
        t = t0 + dt * np.arange(chunk)
        y = np.abs(flow.states(t) @ C.T)                          # (chunk, rows)
        i = np.argmax(y, axis=0)
        better = y[i, np.arange(C.shape[0])] > best
        best = np.where(better, y[i, np.arange(C.shape[0])], best)
        when = np.where(better, t[i], when)
        t0 = t[-1] + dt
        if lin is not None:
            a, _ = lin
            envelope = (np.abs(a) * np.exp(lam.real * t0)).sum(axis=1)
            if np.all(envelope < best):
                break
    for j in range(C.shape[0]):
        lo, hi = max(when[j] - dt, 0.0), when[j] + dt
        f = lambda tt: -abs(float(flow.states([tt])[0] @ C[j]))
        r = minimize_scalar(f, bounds=(lo, hi), method="bounded", options={"xatol": 1e-12 * max(hi, 1.0)})
        if -r.fun > best[j]:
            best[j], when[j] = -r.fun, r.x
    return best, when


def pole_mismatch(a: np.ndarray, b: np.ndarray) -> float:
    """Largest relative distance between two pole sets, matched one-to-one."""
    from scipy.optimize import linear_sum_assignment

    d = np.abs(a[:, None] - b[None, :]) / np.maximum(np.abs(b)[None, :], 1e-300)
    rows, cols = linear_sum_assignment(d)
    return float(d[rows, cols].max())


def cost(problem: ModalProblem, law: ControlLaw, x0: np.ndarray) -> float:
    """J of (3.7) = ½ x0ᵀ P x0 with the Riccati solution P (route b), or with the solution X of
    the closed-loop Lyapunov equation A_clᵀX + XA_cl + Q + U_gᵀ R U_g = 0 (route a), where
    U = −U_g x is formed without the (possibly huge) actuator gains.

    Parameters
    ----------
    problem : ModalProblem
    law : ControlLaw
    x0 : (2n_m,) array
        Initial state (η(0), η̇(0)) of (3.6a).

    Returns
    -------
    float
        J = ½∫₀^∞ (ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.1, eqs. (3.6a), (3.7)
    """
    if law.riccati is not None:
        return float(0.5 * x0 @ law.riccati @ x0)
    return float(0.5 * x0 @ lyapunov_cost_matrix(problem, law) @ x0)


def lyapunov_cost_matrix(problem: ModalProblem, law: ControlLaw) -> np.ndarray:
    Ug = law.modal_gains
    Qcl = problem.state_weight + Ug.T @ (problem.R[:, None] * Ug)
    X = la.solve_continuous_lyapunov(law.closed_loop.T, -Qcl)
    return 0.5 * (X + X.T)
