"""Worst peak of a closed-loop output over every initial state of a given energy.

The control stage gives a closed loop ẋ = A x on the modal state x = (η, η̇)
of n mass-normalised modes (natural frequencies ω_k > 0), and outputs
y_j(t) = c_jᵀ x(t) = c_jᵀ e^{At} x0 (actuator forces F_a = −G x: c_j = −G[j];
elongations; modal displacements).  Sizing an actuator asks for the largest
|y_j| any initial state of mechanical energy

    E(x0) = ½ Σ_k (ω_k² η_k(0)² + η̇_k(0)²) = ½ x0ᵀ W x0,   W = diag(ω², 1),

can produce (mass-normalised modes: ½η̇ᵀη̇ is the kinetic and ½ηᵀΩη the
potential energy of the structure).

Derivation.  With u = W^{1/2} x0 the energy sphere is ‖u‖ = √(2E), and

    y_j(t) = (e^{Aᵀt} c_j)ᵀ x0 = (W^{-1/2} e^{Aᵀt} c_j)ᵀ u,

so by Cauchy–Schwarz

    max_{E(x0)=E} |y_j(t)| = √(2E) g_j(t),   g_j(t) = ‖W^{-1/2} e^{Aᵀt} c_j‖₂,

attained at u ∥ W^{-1/2}e^{Aᵀt}c_j, i.e. x0 ∝ W^{-1}e^{Aᵀt}c_j.  The two
maxima commute (max_t max_x0 = max_x0 max_t), so the worst peak over the
ellipsoid is √(2E)·max_{t≥0} g_j(t), reached by the state of the worst time
t_j*; it scales exactly with √E.  In z_j(t) = W^{-1/2} e^{Aᵀt} c_j the
problem is a linear flow

    ż = Ã z,   Ã = W^{-1/2} Aᵀ W^{1/2},   z(0) = W^{-1/2} c_j,   g = ‖z‖,

and the worst state is x0_j = √(2E) W^{-1/2} z(t_j*)/‖z(t_j*)‖ (then
½x0ᵀWx0 = E and y_j(t_j*) = +√(2E) g_j(t_j*)).

Hand checks.  (i) The undamped oscillator η̈ + ω²η = 0 conserves E, so
|η(t)| ≤ √(2E)/ω and |η̇(t)| ≤ √(2E) for all t, with equality at t = 0 for the
pure displacement (pure velocity) start: g is constant (Ã is skew).  Its A
is not asymptotically stable, and :func:`energy_envelope` refuses it (no
finite search horizon).  (ii) On a loop that only removes energy, e.g.
η̈ + dη̇ + ω²η = 0 with d > 0 (rate feedback, real poles for d > 2ω),
E(x(t)) ≤ E(x0), hence |cᵀx(t)| ≤ √(2E(x(t)))·‖W^{-1/2}c‖ ≤ the t = 0 value
√(2E)·√(c_d²/ω² + c_v²) for every row c = (c_d, c_v): the worst peak is at
t = 0.  (iii) A loop that adds stiffness, η̈ + g_vη̇ + (ω² + g_d)η = 0, is
not dissipative in E.  Critically damped (g_v = 2ω', ω'² = ω² + g_d, a
defective double pole −ω'), the velocity row has, with u = ω't and k = ω'/ω,
g(t)² = e^{−2u}(k²u² + (1 − u)²), whose derivative 2e^{−2u}(1 − u)(k²u + u − 2)
makes the worst |η̇| = √(2E)·max(1, k/e): for ω' > eω at t = 1/ω', from the
pure displacement start η(0) = √(2E)/ω, above the t = 0 value √(2E).

Algorithm (vectorised over rows and time).
1. Grid: dt = ENVELOPE_STEP/max|λ(A)|; P = expm(Ã dt) once and its squares
   P², P⁴, … (log₂ of the chunk length).  A chunk of b = 2^q samples of all
   rows is built from the last (2n × r) state block Y₁ = P Z by doubling,
   Y_{2k} = [Y_k, P^k Y_k]: q matrix products per chunk, no matrix exponential
   per sample.  Chunks grow from 64 to ≤ 4096 samples (≤ 16 MB); each starts
   from unit vectors, so a row decaying by e^{−700} stays out of the slow
   subnormal range.
2. Tail: after each chunk a rigorous bound of g on [t, ∞) is compared with
   the best sample.  With Ã = V Λ V⁻¹ well conditioned (cond V <
   ENVELOPE_EIG_COND), z(t) = Σ_k V_k a_k e^{λ_k t}, ‖V_k‖ = 1, gives for s ≥ t
   g(s) ≤ min(Σ_k |a_k| e^{Re λ_k t}, ‖V‖₂ (Σ_k |a_k|² e^{2Re λ_k t})^{1/2})
   (non-increasing in t; a_k padded by the rounding of V⁻¹z(0)).  Else the
   Lyapunov solution X of ÃᵀX + XÃ = −I (checked: X ≻ 0, ÃᵀX + XÃ ≺ 0) makes
   zᵀXz non-increasing, so g(s)² ≤ z(t)ᵀXz(t)/λ_min(X).  Sampling stops when
   the bound is ≤ (1 + rtol)·best for every row; without any bound, at
   ENVELOPE_FALLBACK_DECAYS/α_min (α_min = −max Re λ); always after
   ENVELOPE_MAX_SAMPLES samples (rounded up to the chunk).
3. Between samples: with f = g², |d ln f/dt| ≤ 2μ, μ = ‖sym Ã‖₂, bounds f
   on [t_i, t_{i+1}] by F_i = √(f_i f_{i+1}) e^{μ dt}, and f'' = zᵀHz,
   H = 2ÃᵀÃ + Ã² + Ã²ᵀ, ≥ −h F_i (h = max(0, −λ_min H)) bounds it by
   max(f_i, f_{i+1}) + h F_i dt²/8.  Every interval whose bound exceeds
   (1 + rtol)·best is refined (highest bound first, at most
   ENVELOPE_MAX_REFINE per row) by a bounded scalar search on
   z(t_i + τ) = Σ_m τ^m/m! Ã^m z_i (expm(Ãτ) z_i if that series cancels),
   to a step δ with ½hδ² ≤ rtol: the value is then within rtol.
4. ``rtol`` of the result is the requested one unless the sample budget or
   the refinement cap stopped the search first; then it is the relative gap
   the bounds still leave (inf where no bound exists).  All of this holds up
   to rounding: a sample is ≲ 10⁴ chained products away from z(0) (chunks ×
   doublings), ≲ 10⁴·2n·u relative in the worst case, ~1e-13 in practice.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
from scipy.optimize import minimize_scalar

from .errors import InputError, SolverError
from .tolerances import (ENVELOPE_EIG_COND, ENVELOPE_FALLBACK_DECAYS, ENVELOPE_MAX_REFINE, ENVELOPE_MAX_SAMPLES,
                         ENVELOPE_RTOL, ENVELOPE_STEP, IMAG_AXIS_RTOL, TINY)

_EPS = np.finfo(float).eps
_TAYLOR_TERMS = 60                 # at most; the series for ‖Ã dt‖ ≈ 0.1 needs ~15


@dataclass(frozen=True, eq=False)
class EnvelopePeaks:
    """Worst peaks of r outputs over the energy ellipsoid E(x0) = energy."""

    peaks: np.ndarray          # (r,) max over t ≥ 0 and E(x0) = energy of |y_j(t)|
    times: np.ndarray          # (r,) [s] where (the worst time t_j*)
    states: np.ndarray         # (r, 2n) the worst initial state x0_j, E(x0_j) = energy, y_j(t_j*) = +peaks[j]
    energy: float              # [J]
    rtol: float                # the peaks are within this (relative) of the true maxima over t
    steps: int = 0             # propagator steps (grid samples after t = 0) taken


def energy_envelope(A, C, omega, energy: float, rtol: float = ENVELOPE_RTOL) -> EnvelopePeaks:
    """Worst peak of each output y_j = c_jᵀ e^{At} x0 over t ≥ 0 and all x0 of energy ``energy``.

    For W = diag(ω², 1) and E(x0) = ½ x0ᵀ W x0,

        max_{E(x0)=E} max_{t≥0} |c_jᵀ e^{At} x0| = √(2E) · max_{t≥0} ‖W^{-1/2} e^{Aᵀt} c_j‖₂,

    attained at x0_j = √(2E) W^{-1} e^{Aᵀt_j}c_j / ‖W^{-1/2} e^{Aᵀt_j}c_j‖₂ (module
    docstring: derivation, grid, tail bounds and refinement).

    Parameters
    ----------
    A : (2n, 2n) array
        Closed-loop matrix for x = (η, η̇), e.g. ``ControlLaw.closed_loop``; asymptotically stable.
    C : (r, 2n) or (2n,) array
        Output rows on x, e.g. ``-law.gains`` for the actuator forces.
    omega : (n,) array
        Natural frequencies ω_k [rad/s] of the (mass-normalised) modes, all > 0.
    energy : float
        E [J] of the initial states, > 0.
    rtol : float
        Relative tolerance of the maximum over t.

    Returns
    -------
    EnvelopePeaks
        ``rtol`` is the requested tolerance unless the sample budget (ENVELOPE_MAX_SAMPLES) or the
        refinement cap (ENVELOPE_MAX_REFINE) ended the search first: then it is the relative gap the
        bounds leave, inf when none is known.  A zero row has peak 0 at t = 0 (every state is worst;
        the first mode's pure displacement is returned).

    Raises
    ------
    SolverError
        A frequency is not > 0 (a rigid-body mode's displacement has no energy bound), or the closed
        loop is not asymptotically stable (max Re λ ≥ −IMAG_AXIS_RTOL·max|λ|: no finite peak).
    InputError
        ``energy`` is not a positive number (field ``search.energy``).
    ValueError
        Inconsistent shapes, non-finite entries or ``rtol`` outside (0, 1).
    """
    A = np.asarray(A, dtype=float)
    C = np.atleast_2d(np.asarray(C, dtype=float))
    omega = np.atleast_1d(np.asarray(omega, dtype=float))
    n = omega.size
    m = 2 * n
    if n == 0 or A.shape != (m, m) or C.ndim != 2 or C.shape[1] != m:
        raise ValueError(f"A must be (2n, 2n) and C (r, 2n) for n = len(omega) = {n}: got A {A.shape}, C {C.shape}")
    if not (np.all(np.isfinite(A)) and np.all(np.isfinite(C))):
        raise ValueError("A and C must be finite")
    if not 0.0 < rtol < 1.0:
        raise ValueError(f"rtol must lie in (0, 1), got {rtol!r}")
    try:
        energy = float(energy)
    except (TypeError, ValueError):
        energy = float("nan")
    if not (np.isfinite(energy) and energy > 0):
        raise InputError("search.energy", "the energy of the initial states must be a positive number of joules")
    bad = np.flatnonzero(~(np.isfinite(omega) & (omega > 0)))
    if bad.size:
        k = int(bad[0])
        raise SolverError(f"mode {k + 1} has ω = {omega[k]:.4g} rad/s: a rigid-body (zero-frequency) mode stores no "
                          "potential energy, so its displacement has no energy bound and no worst peak exists "
                          "(ω must be > 0)")
    s = np.concatenate([1.0 / omega, np.ones(n)])            # W^{-1/2}
    At = s[:, None] * A.T / s[None, :]                        # Ã = W^{-1/2} Aᵀ W^{1/2}
    lam, V = la.eig(At)
    lam_max = max(float(np.abs(lam).max()), TINY)
    if lam.real.max() >= -IMAG_AXIS_RTOL * lam_max:
        raise SolverError(f"no finite peak: the closed loop is not asymptotically stable (max Re λ = "
                          f"{lam.real.max():.3g}, max |λ| = {lam_max:.3g})")

    Z0 = s[:, None] * C.T                                     # z_j(0), (m, r)
    g0 = np.linalg.norm(Z0, axis=0)
    r = C.shape[0]
    peaks, times = np.zeros(r), np.zeros(r)
    zbest = np.zeros((m, r))
    zbest[0] = 1.0                                            # zero rows: mode 1's displacement
    rtol_out = np.full(r, float(rtol))
    active = np.flatnonzero(g0 > 0)
    steps = 0
    if active.size:
        scale = g0[active]                                    # rows searched at unit ‖z(0)‖ (any units of C)
        res = _search(At, lam, V, Z0[:, active] / scale, lam_max, rtol)
        peaks[active], times[active], zbest[:, active], rtol_out[active], steps = res
        peaks[active] *= scale
    norms = np.linalg.norm(zbest, axis=0)
    states = (np.sqrt(2.0 * energy) * s[:, None] * zbest / norms).T
    return EnvelopePeaks(np.sqrt(2.0 * energy) * peaks, times, states, energy, float(rtol_out.max()), steps)


def _tail_bounds(At, lam, V, Z0):
    """The rigorous bounds of g on [t, ∞) available for Ã: functions of (t, z(t)) → (r,) or None each."""
    m, r = Z0.shape
    eig_bound = lyap_bound = None
    V = V / np.linalg.norm(V, axis=0)
    sv = la.svdvals(V)
    cond = sv[0] / sv[-1] if sv[-1] > 0 else np.inf
    if cond < ENVELOPE_EIG_COND:
        a = np.abs(la.solve(V, Z0.astype(complex)))           # (m, r): z(t) = Σ_k V_k a_k e^{λ_k t}
        a += 4 * m * _EPS * cond * np.linalg.norm(Z0, axis=0)  # rounding of the solve
        a2 = a**2

        def eig_bound(t, Z):                      # min(Σ_k |a_k| e^{Re λ_k t}, ‖V‖₂ ‖a e^{λt}‖₂)
            decay = np.exp(lam.real * t)
            return np.minimum(decay @ a, sv[0] * np.sqrt(decay**2 @ a2))
        return eig_bound, None
    try:
        X = la.solve_continuous_lyapunov(At.T, -np.eye(m))
        X = 0.5 * (X + X.T)
        x_min = float(la.eigvalsh(X)[0])
        decay = float(la.eigvalsh(0.5 * ((At.T @ X + X @ At) + (At.T @ X + X @ At).T))[-1])
        if np.isfinite(x_min) and x_min > 0 and decay < 0:
            def lyap_bound(t, Z):                             # √(zᵀXz/λ_min(X)), scaled against underflow
                nz = np.linalg.norm(Z, axis=0)
                U = Z / np.where(nz > 0, nz, 1.0)
                return nz * np.sqrt(np.maximum(np.sum(U * (X @ U), axis=0), 0.0) / x_min)
    except (np.linalg.LinAlgError, ValueError):
        pass
    return eig_bound, lyap_bound


def _chunk(squares, Z, b):
    """Samples P Z, P² Z, …, P^b Z as (b, m, r), b a power of 2, by doubling the block: with the first k
    samples Y_k known, the next k are P^k Y_k, one product with ``squares[log2 k]`` = P^k."""
    m, r = Z.shape
    Y = np.empty((m, b * r))
    Y[:, :r] = squares[0] @ Z
    k, q = 1, 0
    while k < b:
        Y[:, k * r:2 * k * r] = squares[q] @ Y[:, :k * r]
        k, q = 2 * k, q + 1
    return Y.reshape(m, b, r).transpose(1, 0, 2)


def _search(At, lam, V, Z0, lam_max, rtol):
    """Grid, tail bounds and refinement for the rows z_j(0) = columns of Z0 (all non-zero)."""
    m, r = Z0.shape
    dt = ENVELOPE_STEP / lam_max
    b_max = 1 << int(np.clip(np.log2(2**21 / (m * r)), 6, 12))   # chunk: 64 … 4096 samples, ≤ 16 MB
    squares = [la.expm(At * dt)]                                  # P, P², P⁴, …, P^(b_max/2)
    while len(squares) < int(np.log2(b_max)):
        squares.append(squares[-1] @ squares[-1])
    b = 32
    sym = 0.5 * (At + At.T)
    mu = float(np.abs(la.eigvalsh(sym)).max())                   # |d ln g/dt| ≤ μ
    H = At.T @ At + At @ At                                       # f'' = 2 zᵀ(ÃᵀÃ + Ã²)z
    h = max(0.0, -2.0 * float(la.eigvalsh(0.5 * (H + H.T))[0]))   # f'' ≥ −h·f
    eig_bound, lyap_bound = _tail_bounds(At, lam, V, Z0)
    alpha_min = -float(lam.real.max())
    horizon = ENVELOPE_FALLBACK_DECAYS / alpha_min

    f_last = np.sum(Z0**2, axis=0)
    Z_last = Z0
    best, when, zbest = f_last.copy(), np.zeros(r), Z0.copy()     # in f = g²
    cand = _Candidates(m, r)
    steps, tail = 0, np.full(r, np.inf)
    slack = (1.0 + rtol) ** 2
    while True:
        b = min(2 * b, b_max)
        norm = np.sqrt(f_last)                                    # each chunk from unit vectors: a row
        unit = Z_last / np.where(norm > 0, norm, 1.0)             # decaying by e^-700 stays clear of the
        Zc = _chunk(squares, unit, b) * norm                      # (slow) subnormal range inside the products
        fc = np.sum(Zc**2, axis=1)                                # (b, r)
        i = np.argmax(fc, axis=0)
        top = fc[i, np.arange(r)]
        better = top > best
        best = np.where(better, top, best)
        when = np.where(better, (steps + 1 + i) * dt, when)
        zbest = np.where(better[None], Zc[i, :, np.arange(r)].T, zbest)
        f_left = np.vstack([f_last[None], fc[:-1]])
        F = np.maximum(np.sqrt(f_left * fc) * np.exp(mu * dt), np.maximum(f_left, fc))
        U = np.minimum(F, np.maximum(f_left, fc) + h * F * dt**2 / 8)  # bound of f on each interval
        k, j = np.nonzero(U > best * slack)
        if k.size:
            Z_left = np.concatenate([Z_last[None], Zc[:-1]])
            cand.add(j, (steps + k) * dt, Z_left[k, :, j], U[k, j], best * slack)
        steps += b
        Z_last, f_last = Zc[-1], fc[-1]
        t = steps * dt
        bounds = [fn(t, Z_last) for fn in (eig_bound, lyap_bound) if fn is not None]
        if bounds:
            tail = np.minimum.reduce(bounds) ** 2
            if np.all(tail <= best * slack):
                tail = np.zeros(r)
                break
        elif t >= horizon:
            tail = np.zeros(r)                                    # assumed: the transient is over
            break
        if steps >= ENVELOPE_MAX_SAMPLES:
            break
    best, when, zbest, dropped = _refine(At, cand, best, when, zbest, dt, h, rtol)
    gap = np.sqrt(np.maximum(np.maximum(tail, dropped) / best, 1.0)) - 1.0
    return np.sqrt(best), when, zbest, np.maximum(gap, rtol), steps


class _Candidates:
    """Intervals [t, t + dt] of each row whose bound exceeds the best sample, at most ENVELOPE_MAX_REFINE a row."""

    def __init__(self, m, r):
        self.row = np.zeros(0, int)
        self.t = np.zeros(0)
        self.z = np.zeros((0, m))
        self.U = np.zeros(0)
        self.dropped = np.zeros(r)          # the highest bound (in f) given up per row

    def add(self, row, t, z, U, floor):
        row, t, z, U = (np.concatenate([a, b]) for a, b in ((self.row, row), (self.t, t), (self.z, z), (self.U, U)))
        keep = U > floor[row]
        row, t, z, U = row[keep], t[keep], z[keep], U[keep]
        order = np.lexsort((-U, row))
        row, t, z, U = row[order], t[order], z[order], U[order]
        first = np.searchsorted(row, row)                        # rank within the row
        rank = np.arange(len(row)) - first
        over = rank >= ENVELOPE_MAX_REFINE
        if np.any(over):
            np.maximum.at(self.dropped, row[over], U[over])
        keep = ~over
        self.row, self.t, self.z, self.U = row[keep], t[keep], z[keep], U[keep]


def _refine(At, cand, best, when, zbest, dt, h, rtol):
    """Bounded scalar search of f = ‖z‖² on each candidate interval still above the final best, highest first."""
    best, when, zbest = best.copy(), when.copy(), zbest.copy()
    slack = (1.0 + rtol) ** 2
    live = np.flatnonzero(cand.U > best[cand.row] * slack)
    if not live.size:
        return best, when, zbest, cand.dropped
    row, t0, Zi, U = cand.row[live], cand.t[live], cand.z[live].T, cand.U[live]
    # Taylor coefficients dt^q/q!·Ã^q z_i of every candidate at once; a series that cancels falls back to expm
    K, size = [Zi], [np.linalg.norm(Zi, axis=0)]
    for q in range(1, _TAYLOR_TERMS + 1):
        K.append(At @ K[-1] * (dt / q))
        size.append(np.linalg.norm(K[-1], axis=0))
        if np.all(size[-1] <= 1e-3 * _EPS * size[0]):
            break
    K = np.stack(K, axis=-1)                                      # (m, candidates, terms)
    size = np.stack(size, axis=-1)
    converged = size[:, -1] <= 1e-3 * _EPS * size[:, 0]
    cancels = size.max(axis=1) * _EPS * K.shape[-1] > 1e-2 * rtol * size[:, 0]
    exact = ~converged | cancels
    q_pow = np.arange(K.shape[-1])
    xatol = min(np.sqrt(rtol / h), 0.25 * dt) if h > 0 else 0.25 * dt
    for c in np.argsort(-U, kind="stable"):
        j = row[c]
        if U[c] <= best[j] * slack:
            continue
        if exact[c]:
            z_of = lambda tau, c=c: la.expm(At * tau) @ Zi[:, c]                     # noqa: E731
        else:
            z_of = lambda tau, c=c: K[:, c] @ ((tau / dt) ** q_pow)                  # noqa: E731
        res = minimize_scalar(lambda tau: -float(np.sum(z_of(tau) ** 2)), bounds=(0.0, dt), method="bounded",
                              options={"xatol": xatol})
        if -res.fun > best[j]:
            best[j], when[j] = -res.fun, t0[c] + res.x
            zbest[:, j] = z_of(res.x)
    return best, when, zbest, cand.dropped
