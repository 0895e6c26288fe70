"""Verification stage (§3.4, §5.4, Appendix C): the control forces applied to the FE
model in a transient analysis, compared with the control stage, and spillover.

* :func:`modal_transient` — modal superposition with n_v ≥ n_m modes, each modal
  equation η̈_i + Δ_ii η̇_i + ω_i² η_i = φ_iᵀ B F_a(t) integrated *exactly*: for
  the control stage's closed-form force (a sum of exponentials e^{λ_k t}) in closed
  form, for a piecewise-linear force sampled at a load step by the exact
  step propagator of a linear load (van Loan's block exponential).  No time-step
  error is added, so what differs from the control stage is spillover or the
  load-step sampling (Figure C-4), nothing else.
* :func:`newmark` — direct integration of the full model M ü + C u̇ + K u = B F_a(t):
  Newmark average acceleration (HHT-α optional), the sparse factorisation done
  once, output DOFs stored per step.
* :func:`transient_bytes`, :func:`check_transient_size` — the memory a transient will hold (results,
  the control stage's response on the same grid, a sampled force's states), estimated and refused
  with the numbers before anything is allocated; :func:`stored_bytes` what a finished case keeps.
* :func:`closed_loop_spillover` — the control stage's gains fed back through
  sensors on the n_v-mode model (or the full model): eigenvalues, stability,
  the least damped residual pole; :func:`spillover` chooses the feedback
  (sensors, or ideal modal-state feedback) and says what it found.

Initial state: q0 = Φ_nm η(0) exactly (no ANSYS-style initialising load step),
or the static deformation q0 = K⁻¹ F_dist under given nodal loads; its modal
coordinates over all n_v modes are Φ_vᵀ M q0.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse as sp
import scipy.sparse.linalg as sla

from .control import modal_sensor_matrix
from .errors import InputError, SolverError
from .tolerances import (COUPLING_RTOL, DEFECTIVE_LOAD_STEP, PROPAGATOR_MEMORY, TINY, TRANSIENT_BLOCK,
                         TRANSIENT_MEMORY_LIMIT, NEWMARK_PROBE_STEPS, NEWMARK_TIME_LIMIT, gib)

# Steps (or sample offsets) count as equal when they differ by at most UNIFORM_RTOL of the step plus
# UNIFORM_ULPS roundings of the time reached: a grid t_j = j·Δt or t + h·(1, 2, …) differs from uniform by
# the rounding of its products only (~1e-16·t, i.e. 2e-9·h after 1e7 steps), which the propagator of the
# exact step does not add to.
UNIFORM_RTOL = 1e-9
UNIFORM_ULPS = 64
# Runs of fewer equal steps than RUN_MIN are stepped one by one (an irregular grid: a maneuver's times).
RUN_MIN = 16
# Newmark evaluates the force for this many bytes of f_k = B F_a(t_k) at a time.
FORCE_BLOCK_BYTES = 8 * 2**20


# -- forces ---------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ExponentialForce:
    """F_a(t) = Re Σ_k a[:, k] e^{λ_k t}: the control stage's closed form."""

    amplitudes: np.ndarray      # (n_a, K) complex
    rates: np.ndarray           # (K,) complex

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        return np.real(np.exp(np.outer(t, self.rates)) @ self.amplitudes.T)


@dataclass(frozen=True, eq=False)
class SampledForce:
    """Piecewise-linear through samples F(t_j) (what ANSYS does between load steps)."""

    times: np.ndarray           # (n_s,) increasing, from 0
    values: np.ndarray          # (n_s, n_a)

    def __call__(self, t) -> np.ndarray:
        t = np.atleast_1d(np.asarray(t, float))
        return np.stack([np.interp(t, self.times, self.values[:, j]) for j in range(self.values.shape[1])], axis=1)


def control_force(law_flow, gains: np.ndarray) -> ExponentialForce:
    """F_a(t) = −g x(t) of a diagonalisable closed-loop flow as an :class:`ExponentialForce`.

    The actuator forces of the control stage in the closed form (A.4): a sum of
    decaying exponentials e^{λ_k t} over the closed-loop poles.

    Parameters
    ----------
    law_flow : cmsoc.control.Flow
        Closed-loop trajectory x(t), x = (η, η̇).
    gains : (n_a, 2n_m) array
        [g_d g_v], F_a = −gains·x (A.2).

    Returns
    -------
    ExponentialForce

    Raises
    ------
    SolverError
        The closed loop is defective (no closed form; sample the force instead).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), Appendix B, eqs. (A.2), (A.4)
    """
    lin = law_flow.linear(-gains)
    if lin is None:
        raise SolverError("the closed loop is defective: sample the force instead")
    a, lam = lin
    return ExponentialForce(a, lam)


def load_step_grid(t_end: float, steps) -> np.ndarray:
    """Sample times for a load step ``h`` or a schedule [(h, until), ...] (Appendix C.4).

    Parameters
    ----------
    t_end : float
        Last time [s]; always included.
    steps : float or sequence of (float, float)
        One load step h [s], or (h, until) pairs: step h up to time ``until``
        (e.g. [(1e-4, 0.01), (5e-4, 0.4)] as in Appendix C.4).

    Returns
    -------
    (n_s,) array
        Increasing times from 0 to ``t_end``.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), Appendix C, §C.4
    """
    if np.isscalar(steps):
        steps = [(float(steps), t_end)]
    times, t = [0.0], 0.0
    for h, until in steps:
        n = int(round((min(until, t_end) - t) / h))
        times += list(t + h * np.arange(1, n + 1))
        t = times[-1]
    if t < t_end - 1e-12:
        times.append(t_end)
    return np.array(times)


def load_step_samples(t_end: float, steps) -> int:
    """The number of times :func:`load_step_grid` gives for ``t_end`` and ``steps``, counted without
    building the grid (the size estimate before work must not allocate what it estimates)."""
    if np.isscalar(steps):
        steps = [(float(steps), t_end)]
    count, t = 1, 0.0
    for h, until in steps:
        n = int(round((min(until, t_end) - t) / h))
        if n >= 1:
            count, t = count + n, t + h * n               # the grid's last time, as load_step_grid forms it
    return count + 1 if t < t_end - 1e-12 else count


def force_load_step(diagonal: bool, dt: float, load_step=None):
    """The load step the control stage's force is sampled at: ``load_step`` when one is given, else for a
    defective closed loop (``diagonal`` False: repeated roots, no closed form) min(Δt, DEFECTIVE_LOAD_STEP),
    else None (the closed form)."""
    if load_step is None and not diagonal:
        return min(dt, DEFECTIVE_LOAD_STEP)
    return load_step


def sample(force, t_end: float, steps) -> SampledForce:
    times = load_step_grid(t_end, steps)
    return SampledForce(times, force(times))


def applied_force(flow, gains: np.ndarray, t_end: float, dt: float, load_step=None):
    """The control stage's F_a(t) = −g x(t) as the verification applies it.

    In closed form (:func:`control_force`), or sampled at ``load_step`` (one step or
    a schedule, :func:`load_step_grid`) and linear in between; a defective closed
    loop (repeated roots: no closed form) is sampled at min(Δt, DEFECTIVE_LOAD_STEP).

    Returns
    -------
    force : ExponentialForce or SampledForce
    notes : list of str
        Why the force was sampled, when it was not asked for.
    """
    notes = []
    if load_step is None and not flow.diagonal:
        load_step = force_load_step(False, dt)
        notes.append(f"closed loop has repeated roots: the force is sampled at load step {load_step:g} s")
    if load_step is None:
        return control_force(flow, gains), notes
    return sample(lambda t: -flow.states(t) @ gains.T, t_end, load_step), notes


# -- exact modal superposition -------------------------------------------------------
@dataclass(frozen=True, eq=False)
class ModalResponse:
    times: np.ndarray
    states: np.ndarray          # (n_t, 2 n_v): (η, η̇)

    @property
    def eta(self) -> np.ndarray:
        return self.states[:, : self.states.shape[1] // 2]


def modal_transient(omega: np.ndarray, delta: np.ndarray, phiB: np.ndarray, x0: np.ndarray, force,
                    times: np.ndarray | None = None) -> ModalResponse:
    """Exact response of n_v uncoupled modal equations to F_a(t).

    Each mode obeys η̈_i + Δ_ii η̇_i + ω_i² η_i = φ_iᵀB F_a(t) ((2.12) with
    U = Φ_vᵀB F_a, (2.9b)).  An :class:`ExponentialForce` is integrated in closed
    form on ``times`` (particular + free solution); a :class:`SampledForce`
    exactly for its piecewise-linear shape, reported at its sample times.

    The closed form is a sum of exponentials Re Σ_k w_k e^{μ_k t} (the forcing rates λ_k and each mode's
    free roots; a repeated root's e^{st}(A + Bt) on its own), evaluated on a uniform grid through one
    propagator: e^{μ(t₀ + jΔt)} = e^{μt₀}·e^{μjΔt}, the factors e^{μjΔt} of a block formed once, so a
    block of samples is one matrix product (:class:`ExponentialSum`).  A piecewise-linear force is
    stepped by the exact propagator of each run of equal steps, in the complex Schur form of each
    mode's 2×2 step, as first-order recurrences (``scipy.signal.lfilter``) rather than a Python loop
    over the steps.

    Parameters
    ----------
    omega : (n_v,) array
        Frequencies ω_i [rad/s] of the n_v ≥ n_m verification modes.
    delta : (n_v,) array
        Diagonal modal damping Δ_ii.
    phiB : (n_v, n_a) array
        Φ_vᵀB.
    x0 : (2n_v,) array
        (η(0), η̇(0)).
    force : ExponentialForce or SampledForce
        F_a(t).
    times : (n_t,) array, optional
        Output times [s]; required for an ExponentialForce.

    Returns
    -------
    ModalResponse

    Raises
    ------
    SolverError
        A forcing exponent λ_k coincides with an open-loop pole of a mode (resonance).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eqs. (2.9b), (2.12); §3.4
    """
    if isinstance(force, SampledForce):
        return _piecewise_linear(omega, delta, phiB, x0, force)
    t = np.atleast_1d(np.asarray(times, float))
    response = forced_response(omega, delta, phiB, x0, force)
    return ModalResponse(t, response.evaluate(t))


@dataclass(frozen=True, eq=False)
class ExponentialSum:
    """y(t) = Re Σ_k w[k] e^{μ_k t} (rows of ``weights``, one column per output), plus the modes with a
    repeated root, e^{st}(A + Bt), mapped by ``repeated_rows``: a modal response in closed form.

    :meth:`evaluate` works in blocks of samples: on a uniform grid each block is
    Re(P · diag(e^{μt₀}) · w) with P = e^{μ·jΔt} (block × K) formed once, two real matrix products and
    no transcendental function per sample; other grids take e^{μt} per sample.  Only the result grows
    with the samples.
    """

    rates: np.ndarray                   # (K,) complex μ_k
    weights: np.ndarray                 # (K, r) complex
    omega_repeated: np.ndarray          # (n_r,) the modes with a repeated root
    delta_repeated: np.ndarray
    x0_repeated: np.ndarray             # (2 n_r,) their free (η, η̇) at t = 0
    repeated_rows: np.ndarray           # (2 n_r, r): their (η, η̇) -> the outputs

    def rows(self, R: np.ndarray) -> ExponentialSum:
        """The same response seen through ``R`` (r → R.shape[1] outputs: y ↦ y @ R)."""
        return ExponentialSum(self.rates, self.weights @ R, self.omega_repeated, self.delta_repeated,
                              self.x0_repeated, self.repeated_rows @ R)

    def evaluate(self, t: np.ndarray) -> np.ndarray:
        """y at the times ``t``: (len t, r)."""
        t = np.atleast_1d(np.asarray(t, float))
        out = np.empty((len(t), self.weights.shape[1]))
        K = len(self.rates)
        block = int(min(TRANSIENT_BLOCK, max(256, PROPAGATOR_MEMORY // (16 * max(K, 1)))))
        step = float(t[1] - t[0]) if len(t) > 1 else 0.0
        offsets = step * np.arange(min(block, len(t)))
        P = np.exp(np.outer(offsets, self.rates)) if K and step > 0 else None
        Pr, Pi = (np.ascontiguousarray(P.real), np.ascontiguousarray(P.imag)) if P is not None else (None, None)
        for lo in range(0, len(t), block):
            tb = t[lo:lo + block]
            L = len(tb)
            if K == 0:
                out[lo:lo + L] = 0.0
            elif Pr is not None and np.all(np.abs((tb - tb[0]) - offsets[:L]) <= _slack(step, tb[-1])):
                w = np.exp(self.rates * tb[0])[:, None] * self.weights          # the block's phase
                np.matmul(Pr[:L], w.real, out=out[lo:lo + L])
                out[lo:lo + L] -= Pi[:L] @ w.imag
            else:                                                            # not a uniform grid
                out[lo:lo + L] = np.real(np.exp(np.outer(tb, self.rates)) @ self.weights)
            if len(self.omega_repeated):
                eta, vel = free_response(self.omega_repeated, self.delta_repeated, self.x0_repeated, tb)
                out[lo:lo + L] += np.hstack([eta, vel]) @ self.repeated_rows
        return out


def _slack(step: float, t: float) -> float:
    """How far a sample may lie from the uniform grid of ``step`` around time ``t`` (rounding only)."""
    return UNIFORM_RTOL * abs(step) + UNIFORM_ULPS * np.finfo(float).eps * abs(t)


def free_exponentials(omega: np.ndarray, delta: np.ndarray, x0: np.ndarray) -> ExponentialSum:
    """The free response η̈ + Δη̇ + ω²η = 0 from x0 = (η(0), η̇(0)) as an :class:`ExponentialSum` of the
    states (η, η̇) (2n columns): per mode the roots s = −Δ/2 ± √((Δ/2)² − ω²) of :func:`free_response`,
    under-damped 2·Re(c e^{st}), c = (η̇₀ − s̄η₀)/(s − s̄), over-damped c₁e^{s₁t} + c₂e^{s₂t}; repeated
    roots (critical damping, undamped rigid modes) keep free_response's e^{st}(A + Bt)."""
    omega, delta = np.asarray(omega, float), np.asarray(delta, float)
    n = len(omega)
    e0, v0 = x0[:n].astype(float), x0[n:].astype(float)
    disc = (delta / 2) ** 2 - omega**2
    sig = -delta / 2
    scale = np.maximum(omega**2, (delta / 2) ** 2)
    rep = np.abs(disc) <= 1e-12 * np.maximum(scale, 1e-300)           # as free_response
    under = np.flatnonzero((disc < 0) & ~rep)
    over = np.flatnonzero((disc > 0) & ~rep)
    rates, cols, coef = [], [], []
    if len(under):
        s = sig[under] + 1j * np.sqrt(-disc[under])
        c = (v0[under] - np.conj(s) * e0[under]) / (s - np.conj(s))
        rates.append(s), cols.append(under), coef.append(2.0 * c)
    if len(over):
        r = np.sqrt(disc[over])
        s1, s2 = sig[over] + r, sig[over] - r
        c1 = (v0[over] - s2 * e0[over]) / (s1 - s2)
        rates += [s1 + 0j, s2 + 0j]
        cols += [over, over]
        coef += [c1 + 0j, (e0[over] - c1) + 0j]
    mu = np.concatenate(rates) if rates else np.zeros(0, complex)
    col = np.concatenate(cols) if cols else np.zeros(0, int)
    c = np.concatenate(coef) if coef else np.zeros(0, complex)
    W = np.zeros((len(mu), 2 * n), complex)
    W[np.arange(len(mu)), col] = c                   # η_i = Re Σ c e^{st}
    W[np.arange(len(mu)), n + col] = c * mu          # η̇_i = Re Σ c s e^{st}
    rp = np.flatnonzero(rep)
    rows = np.zeros((2 * len(rp), 2 * n))
    rows[np.arange(len(rp)), rp] = 1.0
    rows[len(rp) + np.arange(len(rp)), n + rp] = 1.0
    return ExponentialSum(mu, W, omega[rp], delta[rp], np.concatenate([e0[rp], v0[rp]]), rows)


def forced_response(omega: np.ndarray, delta: np.ndarray, phiB: np.ndarray, x0: np.ndarray,
                    force: ExponentialForce) -> ExponentialSum:
    """The modal states (η, η̇) under the closed-form force F_a = Re Σ_k a_k e^{λ_k t} from x0, as an
    :class:`ExponentialSum`: the particular solution η_p = Re Σ_k f_k/(λ_k² + Δλ_k + ω²) e^{λ_k t}
    (f = Φᵀ B a) plus the free response from x0 − x_p(0).

    Raises
    ------
    SolverError
        A forcing exponent λ_k coincides with an open-loop pole of a mode (resonance).
    """
    omega, delta = np.asarray(omega, float), np.asarray(delta, float)
    n = len(omega)
    f_amp = phiB @ force.amplitudes                     # (n_v, K): modal force amplitudes
    lam = force.rates
    den = lam[None, :] ** 2 + delta[:, None] * lam[None, :] + (omega**2)[:, None]
    if np.any(np.abs(den) <= 1e-12 * np.maximum(np.abs(lam) ** 2, omega[:, None] ** 2)):
        raise SolverError("a forcing exponent coincides with an open-loop modal pole (resonance)")
    coef = f_amp / den                                   # particular: η_p = Re Σ coef e^{λt}
    xp0 = np.concatenate([np.real(coef.sum(axis=1)), np.real((coef * lam).sum(axis=1))])
    particular = ExponentialSum(np.asarray(lam, complex), np.hstack([coef.T, (coef * lam).T]),
                                np.zeros(0), np.zeros(0), np.zeros(0), np.zeros((0, 2 * n)))
    free = free_exponentials(omega, delta, x0 - xp0)
    return ExponentialSum(np.concatenate([particular.rates, free.rates]),
                          np.vstack([particular.weights, free.weights]), free.omega_repeated,
                          free.delta_repeated, free.x0_repeated, free.repeated_rows)


def free_response(omega: np.ndarray, delta: np.ndarray, x0: np.ndarray, t: np.ndarray):
    """η(t), η̇(t) of η̈ + Δη̇ + ω²η = 0 for each mode in closed form (any damping, rigid modes too).

    The uncontrolled (U = 0) modal equations (2.12), solved per mode for
    under-, over- and critically damped (repeated-root) cases.

    Parameters
    ----------
    omega : (n,) array
        ω_i [rad/s] (0 for rigid-body modes).
    delta : (n,) array
        Diagonal modal damping Δ_ii.
    x0 : (2n,) array
        (η(0), η̇(0)).
    t : (n_t,) array
        Times [s].

    Returns
    -------
    eta, vel : (n_t, n) arrays
        η(t) and η̇(t).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.12)
    """
    n = len(omega)
    e0, v0 = x0[:n], x0[n:]
    t = t[:, None]
    disc = (delta / 2) ** 2 - omega**2                   # roots s = −Δ/2 ± sqrt(disc)
    sig = -delta / 2
    eta = np.empty((len(t), n))
    vel = np.empty((len(t), n))
    scale = np.maximum(omega**2, (delta / 2) ** 2)
    rep = np.abs(disc) <= 1e-12 * np.maximum(scale, 1e-300)           # repeated root: e^{st}(A + Bt)
    under = (disc < 0) & ~rep
    over = (disc > 0) & ~rep
    if rep.any():
        s = sig[rep]
        A, B = e0[rep], v0[rep] - s * e0[rep]
        ex = np.exp(s * t)
        eta[:, rep] = ex * (A + B * t)
        vel[:, rep] = ex * (s * (A + B * t) + B)
    if under.any():
        wd = np.sqrt(-disc[under])
        s = sig[under]
        A, B = e0[under], (v0[under] - s * e0[under]) / wd
        ex, c, sn = np.exp(s * t), np.cos(wd * t), np.sin(wd * t)
        eta[:, under] = ex * (A * c + B * sn)
        vel[:, under] = ex * ((s * A + wd * B) * c + (s * B - wd * A) * sn)
    if over.any():
        r = np.sqrt(disc[over])
        s1, s2 = sig[over] + r, sig[over] - r
        c1 = (v0[over] - s2 * e0[over]) / (s1 - s2)
        c2 = e0[over] - c1
        eta[:, over] = c1 * np.exp(s1 * t) + c2 * np.exp(s2 * t)
        vel[:, over] = c1 * s1 * np.exp(s1 * t) + c2 * s2 * np.exp(s2 * t)
    return eta, vel


def _piecewise_linear(omega, delta, phiB, x0, force: SampledForce) -> ModalResponse:
    """x_{j+1} = E x_j + Γ0 f_j + Γ1 f_{j+1}, exact for a force linear within each step.

    The steps are taken in runs of equal length h (a load step, each part of a schedule), one
    propagator E, Γ0, Γ1 per run (:func:`_propagators`).  A run of at least ``RUN_MIN`` steps is stepped
    mode by mode in the complex Schur form E = U T Uᴴ (T = [[μ₁, τ], [0, μ₂]], U unitary, so nothing is
    amplified): y = Uᴴx obeys y₂' = μ₂y₂ + w₂, y₁' = μ₁y₁ + τy₂ + w₁, two first-order recurrences that
    ``scipy.signal.lfilter`` runs in compiled code, TRANSIENT_BLOCK samples at a time; shorter runs (an
    irregular grid) step one by one.
    """
    n = len(omega)
    times = np.asarray(force.times, float)
    n_s = len(times)
    states = np.empty((n_s, 2 * n))
    states[0] = x0
    h_all = np.diff(times)
    j = 0
    while j < len(h_all):
        h = h_all[j]
        end = j + 1
        while end < len(h_all) and abs(h_all[end] - h) <= _slack(h, times[end + 1]):
            end += 1
        span = float(times[end] - times[j])             # the run's exact span: h as the mean of its steps
        steps = end - j
        E, G0, G1 = _propagators(omega, delta, span / steps)
        if steps >= RUN_MIN:
            _run_filtered(E, G0, G1, phiB, force.values, states, j, end)
        else:
            for k in range(j, end):
                x = np.stack([states[k, :n], states[k, n:]], axis=1)                # (n, 2)
                f0, f1 = phiB @ force.values[k], phiB @ force.values[k + 1]
                nxt = np.einsum("nij,nj->ni", E, x) + G0 * f0[:, None] + G1 * f1[:, None]
                states[k + 1, :n], states[k + 1, n:] = nxt[:, 0], nxt[:, 1]
        j = end
    return ModalResponse(times, states)


def _run_filtered(E, G0, G1, phiB, values, states, start: int, end: int) -> None:
    """States start+1 … end of a run of equal steps (propagator E, Γ0, Γ1 per mode), into ``states``."""
    from scipy.signal import lfilter

    n = E.shape[0]
    for i in range(n):
        T, U = la.schur(E[i], output="complex")
        mu1, mu2, tau = T[0, 0], T[1, 1], T[0, 1]
        Uh = U.conj().T
        g0, g1 = Uh @ G0[i], Uh @ G1[i]
        y = Uh @ np.array([states[start, i], states[start, n + i]], complex)
        b = phiB[i]
        for lo in range(start, end, TRANSIENT_BLOCK):
            hi = min(lo + TRANSIENT_BLOCK, end)
            f = values[lo:hi + 1] @ b                                  # modal force at the samples lo … hi
            w1 = g0[0] * f[:-1] + g1[0] * f[1:]
            w2 = g0[1] * f[:-1] + g1[1] * f[1:]
            y2 = lfilter([1.0], [1.0, -mu2], w2, zi=[mu2 * y[1]])[0]         # y₂ at lo+1 … hi
            y2_prev = np.concatenate([[y[1]], y2[:-1]])                       # y₂ at lo … hi−1
            y1 = lfilter([1.0], [1.0, -mu1], w1 + tau * y2_prev, zi=[mu1 * y[0]])[0]
            states[lo + 1:hi + 1, i] = np.real(U[0, 0] * y1 + U[0, 1] * y2)
            states[lo + 1:hi + 1, n + i] = np.real(U[1, 0] * y1 + U[1, 1] * y2)
            y = np.array([y1[-1], y2[-1]])


def _propagators(omega, delta, h):
    """Per mode, E = e^{Ah}, Γ0, Γ1 for ẋ = Ax + b f(t), f linear on [0, h] (van Loan)."""
    n = len(omega)
    M = np.zeros((n, 4, 4))
    M[:, 0, 1] = 1.0
    M[:, 1, 0] = -omega**2
    M[:, 1, 1] = -delta
    M[:, 1, 2] = 1.0             # b = (0, 1) times the force state f
    M[:, 2, 3] = 1.0 / h          # ḟ = (f_{j+1} − f_j)/h
    X = la.expm(M * h)
    E = X[:, :2, :2]
    g_f = X[:, :2, 2]             # response to f = f_j held (with the ramp state)
    g_r = X[:, :2, 3]             # response to the ramp term (f_{j+1} − f_j)
    return E, g_f - g_r, g_r


# -- direct integration ------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class NewmarkResponse:
    times: np.ndarray
    outputs: np.ndarray          # (n_t, n_out)
    final: tuple[np.ndarray, np.ndarray]     # u, v at t_end (independent DOFs)
    seconds_factorise: float
    seconds_steps: float


@dataclass(frozen=True, eq=False, kw_only=True)
class SecondOrderSystem:
    """M ü + C u̇ + K u = B F_a(t) over the independent DOFs, outputs y = rows · u,
    sensors y_s = (C_d u, C_v u̇) (A.1)."""

    M: sp.spmatrix
    K: sp.spmatrix
    C: sp.spmatrix | None = None
    B: np.ndarray                       # (n_dof, n_a)
    rows: np.ndarray                    # (n_out, n_dof)
    sensors: tuple[np.ndarray, np.ndarray] | None = None   # (C_d, C_v): position and velocity sensor rows


def _initial_acceleration(M, K):
    """r ↦ a₀ with M a₀ = r on the DOFs that carry mass.  DOFs without mass (M's row zero: massless
    members, directional masses) obey statics, K_ss u_s = −K_sm u_m (their rows of r vanish for a
    consistent state), so their acceleration is the statics differentiated twice: a_s = −K_ss⁻¹K_sm a_m."""
    massless = np.flatnonzero(M.diagonal() == 0)
    if not massless.size:
        return sla.factorized(M.tocsc())
    massive = np.setdiff1d(np.arange(M.shape[0]), massless)
    solve_mm = sla.factorized(M[massive][:, massive].tocsc())
    solve_ss = sla.factorized(K[massless][:, massless].tocsc())
    K_sm = K[massless][:, massive]

    def accel(r):
        a = np.empty(M.shape[0])
        a[massive] = solve_mm(r[massive])
        a[massless] = -solve_ss(K_sm @ a[massive])
        return a
    return accel


def newmark(system: SecondOrderSystem, force, u0: np.ndarray, v0: np.ndarray, dt: float, t_end: float,
            alpha: float = 0.0, progress=None) -> NewmarkResponse:
    """Newmark average acceleration (α = 0) or HHT-α (−1/3 ≤ α ≤ 0) on the full model.

    M a_{n+1} + (1+α)(C v + K u)_{n+1} − α(C v + K u)_n = (1+α) f_{n+1} − α f_n,
    f = B F_a(t), γ = ½ − α, β = ¼(1 − α)².  The matrix M + (1+α)(γΔt C + βΔt² K)
    is factorised once (SuperLU); each step costs two sparse products and a solve (the force is
    evaluated for a block of steps at once, :class:`_ForceBlocks`).  This is the direct integration
    of (2.1) that the thesis' verification stage does in ANSYS.

    Parameters
    ----------
    system : SecondOrderSystem
        M, C, K, B and the output rows over the independent DOFs.
    force : callable
        t -> F_a(t) as (1, n_a), e.g. ExponentialForce or SampledForce.
    u0, v0 : (n_dof,) arrays
        Initial displacements and velocities.
    dt : float
        Time step Δt [s].
    t_end : float
        Duration [s]; round(t_end/dt) steps.
    alpha : float
        HHT α in [−1/3, 0]; 0 is the average-acceleration Newmark method.
    progress : callable, optional
        ``progress(steps_done, n_steps)``, about 200 times over the run and at its end.

    Returns
    -------
    NewmarkResponse
        Outputs at every step, the final (u, v), and the timings.

    Raises
    ------
    InputError
        ``alpha`` outside [−1/3, 0].

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.1, eq. (2.1); §3.4; Appendix C, §C.4
    """
    import time

    M, K, C, B, output_rows = system.M, system.K, system.C, system.B, system.rows
    if not -1 / 3 <= alpha <= 0:
        raise InputError("verification.hht_alpha", "must lie in [-1/3, 0]")
    gamma, beta = 0.5 - alpha, 0.25 * (1 - alpha) ** 2
    n_steps = int(round(t_end / dt))
    damped = C is not None and C.nnz > 0
    C = C if C is not None else sp.csr_matrix(M.shape)
    t0 = time.perf_counter()
    S = (M + (1 + alpha) * (gamma * dt * C + beta * dt**2 * K)).tocsc()
    solve = sla.factorized(S)
    initial_acceleration = _initial_acceleration(M, K)
    t1 = time.perf_counter()
    times = dt * np.arange(n_steps + 1)
    blocks = _ForceBlocks(force, times, B)
    f = blocks.at                                   # f_k = B F_a(t_k), a block of steps at a time
    u, v = u0.astype(float).copy(), v0.astype(float).copy()
    fn = f(0)
    a = initial_acceleration(fn - C @ v - K @ u)
    out = np.empty((n_steps + 1, output_rows.shape[0]))
    out[0] = output_rows @ u
    internal = lambda uu, vv: K @ uu + C @ vv if damped else K @ uu
    r_old = internal(u, v) if alpha else None
    every = max(1, n_steps // 200)
    probe, t_first = min(NEWMARK_PROBE_STEPS, n_steps), None
    for k in range(n_steps):
        if progress is not None and k % every == 0:
            progress(k, n_steps)
        if k == 1:
            t_first = time.perf_counter()           # step 0 evaluated the first block of forces
        elif k == probe:
            now = time.perf_counter()
            _check_newmark_time((now - t_first) / (k - 1), t_first - t1, -(-n_steps // blocks.size), n_steps,
                                M.shape[0])
        fn1 = f(k + 1)
        u_t = u + dt * v + dt**2 * (0.5 - beta) * a
        v_t = v + dt * (1 - gamma) * a
        rhs = (1 + alpha) * (fn1 - internal(u_t, v_t))
        if alpha:
            rhs -= alpha * (fn - r_old)
        a = solve(rhs)
        u, v = u_t + beta * dt**2 * a, v_t + gamma * dt * a
        fn = fn1
        if alpha:
            r_old = internal(u, v)
        out[k + 1] = output_rows @ u
    if progress is not None:
        progress(n_steps, n_steps)
    t2 = time.perf_counter()
    return NewmarkResponse(times, out, (u, v), t1 - t0, t2 - t1)


def _check_newmark_time(per_step: float, per_block: float, n_blocks: int, n_steps: int, n_dof: int) -> None:
    """Refuse a Newmark/HHT run estimated, from its first steps timed (``per_step`` s a step, ``per_block`` s for
    a block of forces), above NEWMARK_TIME_LIMIT: an InputError naming verification.dt with the estimate."""
    seconds = per_step * n_steps + per_block * n_blocks
    if seconds > NEWMARK_TIME_LIMIT:
        raise InputError("verification.dt", f"Newmark/HHT over {n_steps:,} steps of {n_dof:,} DOFs would take about "
                                            f"{seconds:,.0f} s ({per_step * 1e6:,.0f} µs a step, measured on its first "
                                            f"steps), more than the limit of {NEWMARK_TIME_LIMIT:g} s: give a larger "
                                            "dt or a shorter t_end, or method = \"modal\" (exact, no time step)")


class _ForceBlocks:
    """f_k = B F_a(t_k) of Newmark's steps, evaluated for FORCE_BLOCK_BYTES of them at a time: the force
    (a closed form, or samples) costs one vectorised call per block instead of one per step (10–20 µs a
    step, a third of a small model's step)."""

    def __init__(self, force, times: np.ndarray, B: np.ndarray):
        self.force, self.times, self.B = force, times, np.asarray(B)
        self.size = int(max(1, min(len(times), FORCE_BLOCK_BYTES // (8 * max(self.B.shape[0], 1)))))
        self.lo, self.block = 0, np.zeros((0, self.B.shape[0]))

    def at(self, k: int) -> np.ndarray:
        if not self.lo <= k < self.lo + len(self.block):
            self.lo = k
            tb = self.times[k:k + self.size]
            try:
                F = np.asarray(self.force(tb), float)
            except (TypeError, ValueError):
                F = None
            if F is None or F.shape != (len(tb), self.B.shape[1]):   # a callable of one time: a step at a time
                self.size, tb = 1, tb[:1]
                F = np.asarray(self.force(float(tb[0])), float).reshape(1, self.B.shape[1])
            self.block = F @ self.B.T                   # (steps, n_dof)
        return self.block[k - self.lo]


# -- the verification run --------------------------------------------------------------
@dataclass(frozen=True, eq=False, kw_only=True)
class ModalModel:
    """The n_v-mode verification model of a :class:`SecondOrderSystem`: ω, diagonal Δ, Φ_v."""

    system: SecondOrderSystem
    omega: np.ndarray                   # (n_v,)
    delta: np.ndarray                   # (n_v,) diagonal modal damping
    shapes: np.ndarray                  # (n_dof, n_v)

    @property
    def phiB(self) -> np.ndarray:
        return self.shapes.T @ self.system.B

    def coordinates(self, u: np.ndarray) -> np.ndarray:
        """η = Φ_vᵀ M u (3.6a)."""
        return self.shapes.T @ (self.system.M @ u)

    @property
    def sensor_matrix(self) -> np.ndarray | None:
        """C̃_v = [C_dΦ_v 0; 0 C_vΦ_v] (A.1) on x_v = (η, η̇): the sensors see all n_v modes."""
        return None if self.system.sensors is None else modal_sensor_matrix(*self.system.sensors, self.shapes)


def modal_model(system: SecondOrderSystem, omega: np.ndarray, shapes: np.ndarray, damping) -> tuple[ModalModel, list[str]]:
    """The n-mode model of ``system`` from its first n modes (ω, Φ) and their
    :class:`~cmsoc.modal.ModalDamping`; modal superposition keeps the diagonal of Δ.

    Returns the model and its notes (coupled damping dropped, missing damping ratios).
    """
    delta = np.diag(damping.delta).copy()
    notes = [damping.note] if damping.note else []
    if np.abs(damping.delta - np.diag(delta)).max() > COUPLING_RTOL * max(np.abs(damping.delta).max(), TINY):
        notes.append("the damping matrix couples the modes; modal superposition keeps its diagonal only")
    return ModalModel(system=system, omega=omega, delta=delta, shapes=shapes), notes


@dataclass(frozen=True, kw_only=True)
class Integration:
    """How :func:`transient` integrates: the method, the step Δt [s], the duration [s], HHT's α."""

    method: str                         # modal (exact superposition) | newmark (full model)
    dt: float
    t_end: float
    hht_alpha: float = 0.0


@dataclass(frozen=True, eq=False)
class Transient:
    times: np.ndarray
    outputs: np.ndarray                 # (n_t, n_out)
    passive: np.ndarray                 # (n_t, n_out): the same initial state without control
    final: ModalResponse                # modal state at t_end (residual amplitudes)


def transient(model: ModalModel, x0: np.ndarray, force, run: Integration, u0: np.ndarray | None = None,
              progress=None, controlled: int | None = None) -> Transient:
    """The response of ``model`` to ``force`` from the modal state ``x0`` (2 n_v).

    ``"modal"``: the exact modal superposition of :func:`modal_transient`, evaluated at the outputs only
    (the closed form's :class:`ExponentialSum` seen through the output rows; a sampled force's states
    are stepped, then reduced to the outputs), so what grows with the samples is the times, the outputs
    and the passive outputs.  ``"newmark"``: :func:`newmark` on the full system from u0 (default Φ_v η(0))
    and Φ_v η̇(0); its final state is projected on the n_v modes by η = Φ_vᵀ M u (3.6a).  The passive
    response (same x0, no control) is returned alongside.  The memory of the run (and of the
    control-stage response the caller forms on the same grid) is estimated before anything is allocated
    (:func:`check_transient_size`).

    Parameters
    ----------
    model : ModalModel
        The n_v-mode verification model.
    x0 : (2n_v,) array
        Initial modal state (η(0), η̇(0)).
    force : ExponentialForce or SampledForce
        The control stage's F_a(t).
    run : Integration
        Method, Δt [s], duration [s], HHT α.
    u0 : (n_dof,) array, optional
        Initial displacement for ``"newmark"`` (e.g. a static K⁻¹F_dist).
    progress : callable, optional
        ``progress(steps_done, n_steps)`` of :func:`newmark` (the modal route is one vectorised step).
    controlled : int, optional
        n_m, for the estimate of the control stage's response on the grid (default n_v, an upper bound).

    Returns
    -------
    Transient
        ``final`` holds the modal state at t_end only.

    Raises
    ------
    SolverError
        Resonance in :func:`modal_transient`.
    InputError
        Invalid HHT α in :func:`newmark`; the estimated memory above ``TRANSIENT_MEMORY_LIMIT``
        (``verification.dt``, ``verification.t_end`` or ``verification.load_step``).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.3.1, eq. (3.6a); §3.4; §5.4
    """
    n = len(model.omega)
    out_rows = model.system.rows @ model.shapes
    n_out = out_rows.shape[0]
    sampled = run.method == "modal" and isinstance(force, SampledForce)
    samples = len(force.times) if sampled else int(round(run.t_end / run.dt)) + 1
    n_a = force.values.shape[1] if isinstance(force, SampledForce) else len(force.amplitudes)
    check_transient_size(samples, n, n if controlled is None else controlled, n_out, n_a, sampled=sampled,
                         dt=run.dt, t_end=run.t_end)
    R = np.vstack([out_rows.T, np.zeros((n, n_out))])            # (η, η̇) -> the outputs
    if run.method == "modal" and not sampled:
        times = np.arange(0.0, run.t_end + 0.5 * run.dt, run.dt)
        response = forced_response(model.omega, model.delta, model.phiB, x0, force)
        outputs = response.rows(R).evaluate(times)
        final = ModalResponse(times[-1:], response.evaluate(times[-1:]))
    elif run.method == "modal":
        stepped = _piecewise_linear(model.omega, model.delta, model.phiB, x0, force)
        times, outputs = stepped.times, np.empty((len(stepped.times), n_out))
        for lo in range(0, len(times), TRANSIENT_BLOCK):
            outputs[lo:lo + TRANSIENT_BLOCK] = stepped.eta[lo:lo + TRANSIENT_BLOCK] @ out_rows.T
        final = ModalResponse(times[-1:], stepped.states[-1:].copy())
        del stepped                                              # the states of every sample: not kept
    else:
        u0 = model.shapes @ x0[:n] if u0 is None else u0
        nm = newmark(model.system, force, u0, model.shapes @ x0[n:], run.dt, run.t_end, run.hht_alpha, progress)
        times, outputs = nm.times, nm.outputs
        u, v = nm.final
        final = ModalResponse(times[-1:], np.concatenate([model.coordinates(u), model.coordinates(v)])[None])
    passive = free_exponentials(model.omega, model.delta, x0).rows(R).evaluate(times)
    return Transient(times, outputs, passive, final)


def transient_bytes(samples: float, n_v: int, n_m: int, n_out: int, n_a: int = 0, sampled: bool = False) -> float:
    """The peak memory [bytes] of one case's verification transient on ``samples`` samples, estimated
    before anything is allocated: float64 words per sample, counted from what the stage holds at once.

    * the results: the times (1), the response and the passive response (n_out each);
    * the control stage's response on the same grid, which the caller forms: its states (2·n_m, a
      temporary) and the outputs they give (n_out), and the error |response − control| (n_out, with
      one temporary: 2·n_out);
    * a sampled force (``load_step``): its samples (n_a) and the n_v modal states stepped at every
      sample (2·n_v), reduced to the outputs afterwards.

    The modal route's closed form is evaluated in blocks (its temporaries do not grow with the samples);
    Newmark's factorisation grows with the model, not the samples, and is not counted.
    """
    words = 1 + 5 * n_out + 2 * n_m + ((n_a + 2 * n_v) if sampled else 0)
    return 8.0 * float(samples) * words


def stored_bytes(samples: float, n_out: int) -> float:
    """What a finished case keeps [bytes] (a VerificationCase): its times, response, control-stage response
    and passive response — 1 + 3·n_out float64 words per sample.  A command that keeps every case before
    it prints or plots them holds the sum of these beside the running case's :func:`transient_bytes`."""
    return 8.0 * float(samples) * (1 + 3 * n_out)


def check_transient_size(samples: float, n_v: int, n_m: int, n_out: int, n_a: int = 0, *, sampled: bool = False,
                         dt: float, t_end: float, kept: float = 0.0, kept_cases: int = 0,
                         step_given: bool = True) -> float:
    """Refuse, with the numbers, a verification transient whose :func:`transient_bytes` (plus ``kept``
    bytes of ``kept_cases`` earlier cases still held, :func:`stored_bytes`) exceed
    ``TRANSIENT_MEMORY_LIMIT``.  The field named is ``verification.load_step`` for a force sampled at a
    load step the user gave, else ``verification.dt`` when dt is below its default, else
    ``verification.t_end`` (``step_given`` False: a defective closed loop's force, sampled at
    :func:`force_load_step`, min(Δt, DEFECTIVE_LOAD_STEP)).

    Returns
    -------
    float
        The estimate [bytes] of this case.

    Raises
    ------
    InputError
        The estimate above the limit.
    """
    need = transient_bytes(samples, n_v, n_m, n_out, n_a, sampled)
    if need + kept <= TRANSIENT_MEMORY_LIMIT:
        return need
    from .config import VerificationSettings

    count = f"{samples:,.0f}" if samples < 1e15 else f"{samples:.3g}"
    size = gib(need + kept) if need + kept < 2.0**30 * 1e12 else f"{(need + kept) / 2**30:.3g} GiB"
    others = f" with the {kept_cases} case(s) before it ({gib(kept)})" if kept_cases and kept > 0 else ""
    if sampled and step_given:
        field, grid, fix = "verification.load_step", "in load steps", "give a larger load_step"
    elif sampled:
        field = "verification.dt" if dt < VerificationSettings().dt else "verification.t_end"
        grid = f"in load steps of {force_load_step(False, dt):g} s"
        fix = "the closed loop has repeated roots, so its force is sampled: give a larger dt or a shorter t_end"
    else:
        field = "verification.dt" if dt < VerificationSettings().dt else "verification.t_end"
        grid, fix = f"at dt = {dt:g} s", "give a larger dt or a shorter t_end"
    raise InputError(field, f"t_end = {t_end:g} s {grid} is {count} samples of {n_v} modes and {n_out} output(s): "
                            f"about {size}{others}, more than the limit of {gib(TRANSIENT_MEMORY_LIMIT)}; {fix}")


def ideal_feedback(n_controlled: int, n_v: int) -> np.ndarray:
    """C̃ of ideal modal-state feedback: the controlled modes' (η, η̇) measured exactly, no observation spillover."""
    sel = np.zeros((2 * n_controlled, 2 * n_v))
    sel[:n_controlled, :n_controlled] = np.eye(n_controlled)
    sel[n_controlled:, n_v:n_v + n_controlled] = np.eye(n_controlled)
    return sel


# -- closed-loop spillover -----------------------------------------------------------
@dataclass(frozen=True)
class ClosedLoop:
    eigenvalues: np.ndarray
    stable: bool                         # all Re < 0 (asymptotic stability)
    max_real_part: float
    marginal: bool                       # not asymptotically stable, but no pole in the right half-plane
    least_damped_residual: tuple[int, float, float] | None = None   # (mode, α, β) of the weakest residual pole


def closed_loop_spillover(omega: np.ndarray, delta: np.ndarray, phiB: np.ndarray, C_tilde: np.ndarray,
                          G: np.ndarray, n_controlled: int) -> ClosedLoop:
    """Eigenvalues of the n_v-mode model under F_a = −G y, y = C̃_v x_v.

    C̃_v (n_s × 2n_v) are the sensors seeing *all* n_v modes (observation
    spillover) and Φ_vᵀB drives all of them (control spillover).  Residual
    poles are assigned to modes n_m+1..n_v by eigenvector participation.
    This is (A.3) on the n_v-mode model: ẋ = (A − [0; Φ_vᵀB] G C̃_v) x.

    Parameters
    ----------
    omega : (n_v,) array
        ω_i [rad/s].
    delta : (n_v,) array
        Diagonal modal damping Δ_ii.
    phiB : (n_v, n_a) array
        Φ_vᵀB.
    C_tilde : (n_s, 2n_v) array
        Sensor matrix C̃_v on x_v = (η, η̇) (A.1).
    G : (n_a, n_s) array
        Sensor gains (A.7).
    n_controlled : int
        n_m, the modes of the control stage.

    Returns
    -------
    ClosedLoop
        Eigenvalues, stability and the least damped residual pole (mode, α, β).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.4; §3.3.4, eq. (3.22); Appendix B, eqs. (A.1), (A.3), (A.7)
    """
    n = len(omega)
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(omega**2), -np.diag(delta)]])
    Bx = np.vstack([np.zeros_like(phiB), phiB])
    Acl = A - Bx @ G @ C_tilde
    lam, V = la.eig(Acl)
    part = np.abs(V[:n]) + np.abs(V[n:]) / np.maximum(np.abs(lam), 1e-300)
    mode = np.argmax(part, axis=0)
    residual = [(int(m) + 1, float(-l.real), float(abs(l.imag))) for m, l in zip(mode, lam)
                if m >= n_controlled and l.imag >= 0]
    weakest = min(residual, key=lambda r: r[1]) if residual else None
    scale = max(np.abs(lam).max(), 1.0)
    tol = 1e-12 * scale
    stable = bool(np.all(lam.real < -tol))
    return ClosedLoop(lam, stable, float(lam.real.max()), not stable and bool(np.all(lam.real <= tol)), weakest)


def spillover(model: ModalModel, gains: np.ndarray, n_controlled: int, sensor_gains: np.ndarray | None = None,
              full: ModalModel | None = None) -> tuple[ClosedLoop, ClosedLoop | None, list[str]]:
    """The control stage's law closed on the verification model (§3.4).

    With sensor gains G (A.7), F_a = −G C̃_v x_v through the model's sensors
    (observation and control spillover), also on ``full`` (the model with every
    mode) when given; otherwise ideal feedback of the controlled modal states,
    F_a = −[g_d g_v] x_nm (control spillover only).

    Parameters
    ----------
    model : ModalModel
        The n_v-mode verification model.
    gains : (n_a, 2n_m) array
        [g_d g_v] of the control law (A.2).
    n_controlled : int
        n_m.
    sensor_gains : (n_a, n_s) array, optional
        G of (A.7); None when there are no sensors or they do not observe the state.
    full : ModalModel, optional
        The all-mode model, closed through the sensors as well.

    Returns
    -------
    loop : ClosedLoop
    loop_full : ClosedLoop or None
    notes : list of str
        What was closed and what it found.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.4; Appendix B, eqs. (A.2), (A.3), (A.7)
    """
    def close(m: ModalModel, C: np.ndarray, G: np.ndarray) -> ClosedLoop:
        return closed_loop_spillover(m.omega, m.delta, m.phiB, C, G, n_controlled)

    n_v = len(model.omega)
    if sensor_gains is not None:
        loop = close(model, model.sensor_matrix, sensor_gains)
        whole = None if full is None else loop if _same_modes(full, model) else close(full, full.sensor_matrix,
                                                                                        sensor_gains)
        unstable = not loop.stable and not loop.marginal
        return loop, whole, [f"closed loop with the sensors is unstable on the {n_v}-mode model: spillover "
                             f"(max Re λ = {loop.max_real_part:.3g} s⁻¹)"] if unstable else []
    loop = close(model, ideal_feedback(n_controlled, n_v), gains)
    if n_v == n_controlled:
        return loop, None, []
    why = ("the sensors cannot observe the modal state (see the control stage's diagnostic)"
           if model.system.sensors is not None else "no sensors given")
    return loop, None, [f"{why}: closed loop with ideal feedback of the controlled modal states (no observation "
                        "spillover); residual modes keep their passive damping"]


def _same_modes(a: ModalModel, b: ModalModel) -> bool:
    """The two modal models are the same (n_v = every mode): the full model's loop is then the n_v-mode
    loop, not decomposed twice (an eigen-decomposition of order 2·n_dof: 5.8 s at 600 DOFs)."""
    return (a.system is b.system and a.omega.shape == b.omega.shape and a.shapes.shape == b.shapes.shape
            and np.array_equal(a.omega, b.omega) and np.array_equal(a.delta, b.delta)
            and np.array_equal(a.shapes, b.shapes))


def residual_amplitudes(response: ModalResponse, omega: np.ndarray, n_controlled: int):
    """Free-vibration amplitude sqrt(η² + (η̇/ω)²) of each residual mode at the end.

    The spillover left in the uncontrolled modes n_m+1..n_v (|η| for a rigid mode).

    Parameters
    ----------
    response : ModalResponse
        Its last state is used.
    omega : (n_v,) array
        ω_i [rad/s].
    n_controlled : int
        n_m.

    Returns
    -------
    list of (int, float, float)
        (1-based mode, frequency [Hz], modal amplitude) per residual mode.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.4; §5.4
    """
    n = len(omega)
    eta, vel = response.states[-1, :n], response.states[-1, n:]
    out = []
    for i in range(n_controlled, n):
        amp = np.hypot(eta[i], vel[i] / omega[i]) if omega[i] > 0 else abs(eta[i])
        out.append((i + 1, float(omega[i] / (2 * np.pi)), float(amp)))
    return out
