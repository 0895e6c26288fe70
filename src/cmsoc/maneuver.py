"""Finite-horizon maneuvers (§4.2): bring the modal state from x(0) = x0 to rest at t_f
with minimum ½∫₀^{t_f}(ηᵀQdη + η̇ᵀQvη̇ + UᵀRU) dt, U = B̂F_a (the constraints ĀU = 0).

* :func:`exact_maneuver` — the Hamiltonian two-point boundary value problem in the
  orthonormal input basis (as :mod:`cmsoc.control`'s route (b)).  When the Hamiltonian
  has no roots on the imaginary axis the solution is split into the stable and the
  anti-stable invariant manifolds, z(t) = [I; P₊] e^{A₊t} a + [I; P₋] e^{A₋(t−t_f)} b,
  with P₊ the stabilising and P₋ the anti-stabilising Riccati solutions: both
  exponentials decay, so long horizons stay well conditioned.  Otherwise (rigid-body
  modes, Q = 0, unweighted modes: the gantry's roots 0⁴, ±iω₂²) H is split into its
  stable, centre and anti-stable parts by an ordered Schur form and Sylvester
  equations; each hyperbolic part is propagated from the end where it decays and
  only the centre part (polynomial growth at most) across the horizon.  The cost
  is J = ½ x0ᵀp(0); the terminal error ‖x(t_f)‖/‖x0‖ is reported.
* :func:`closed_form_basis` — the coefficients of the solution in the
  polynomial–trigonometric basis of (4.17) (t^j e^{rt} for each root r of
  multiplicity > j), fitted to the exact solution and checked by its residual.
* :func:`collocation_maneuver` — an independent check by CasADi direct collocation
  (Opti stack, IPOPT): Legendre–Gauss collocation of degree d on N intervals.
* :func:`qp_maneuver` — the same problem on a time grid with |F_a| ≤ F_max and bounds
  on output DOFs, as a sparse convex QP (Clarabel; the same QP in cvxpy is the tests'
  reference route); piecewise-linear control and the
  exact first-order-hold discretisation, so the force limit holds between grid points
  too (the output bounds are imposed at the grid points).
* :func:`shortest_horizon` — bisection on t_f for the smallest feasible horizon.
"""

from __future__ import annotations

import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field

import numpy as np
import scipy.linalg as la

from .control import ModalProblem, _orthonormal_input, hamiltonian
from . import interrupts
from .errors import InputError, SolverError


@dataclass(frozen=True, eq=False)
class ManeuverSolution:
    """A maneuver sampled on a grid; exact solutions can also be evaluated anywhere."""

    method: str
    horizon: float
    times: np.ndarray
    states: np.ndarray          # (n_t, 2n_m) x = (η, η̇)
    forces: np.ndarray          # (n_t, n_a)
    cost: float
    status: str = "optimal"
    info: dict = field(default_factory=dict)
    evaluate: object = None     # exact: t -> (states, forces)

    @property
    def peak_forces(self) -> np.ndarray:
        return np.abs(self.forces).max(axis=0)


# -- exact -------------------------------------------------------------------------------
class _Propagator:
    r"""y(s) = e^{Ms} c on 0 ≤ s ≤ span, with two matrix exponentials in all.

    M is balanced first, M = D M_b D⁻¹ (D diagonal, LAPACK ``gebal`` without
    permutation), so that ‖M_b‖₁ measures the dynamics rather than the units of
    the state.  The span is cut into N steps Δ = span/N with ‖M_b‖₁Δ ≤ θ, and the
    anchors y_b(iΔ) are stepped in two levels,

    .. math:: y_b((qm + j)Δ) = E^j (E_m)^q D⁻¹c,  E = e^{M_bΔ},  E_m = e^{M_b mΔ},  m = ⌈√(N+1)⌉,

    so rounding accumulates over about 2√N products, not N.  A sample s is taken
    from its nearest anchor s_i by the Taylor polynomial of the exponential,

    .. math:: y(s_i + τ) = D \sum_{j=0}^{K} \frac{τ^j}{j!} M_b^j\, y_b(s_i),   |τ| ≤ Δ/2,

    whose truncation error is below (θ/2)^{K+1}/(K+1)! ≈ 2·10⁻¹⁸ (θ = ½, K = 12)
    relative to ‖y_b(s_i)‖: any time grid, uniform or not, is one vectorised
    Horner evaluation.  The caller orients M so that it decays (stable modes forward
    from s = 0, anti-stable ones backward from t_f) or grows at most polynomially
    (the centre part).  Samples outside [0, span] fall back to one batched expm.

    Parameters
    ----------
    M : (k, k) array
        The generator (real or complex).
    c : (k,) array
        The value at s = 0.
    span : float
        The interval of s on which samples are wanted.
    theta, order : float, int
        Step bound ‖M_b‖₁Δ ≤ θ and Taylor degree K.
    max_steps : int
        Above this many steps (an extremely stiff block) every sample takes its own expm.
    """

    def __init__(self, M, c, span: float, theta: float = 0.5, order: int = 12, max_steps: int = 200_000):
        M = np.asarray(M)
        c = np.asarray(c)
        self.M, self.c, self.span = M, c, float(span)
        self.k = k = M.shape[0]
        self.dtype = np.result_type(M, c, float)
        if k == 0:
            return
        Mb, (s, _) = la.matrix_balance(M, permute=False, separate=True)
        self.scale = s.astype(float)
        norm = float(np.abs(Mb).sum(axis=0).max())
        steps = max(1, int(np.ceil(self.span * norm / theta)))
        self.dense = steps <= max_steps and self.span > 0
        if not self.dense:
            return
        self.steps, self.h = steps, self.span / steps
        n_anchor = steps + 1
        m = max(1, int(np.ceil(np.sqrt(n_anchor))))
        n_big = int(np.ceil(n_anchor / m))
        E = la.expm(Mb * self.h)
        P = np.empty((m, k, k), self.dtype)
        P[0] = np.eye(k)
        for j in range(1, m):
            P[j] = E @ P[j - 1]
        big = np.empty((n_big, k), self.dtype)
        big[0] = c / s
        if n_big > 1:
            Em = la.expm(Mb * (m * self.h))
            for q in range(1, n_big):
                big[q] = Em @ big[q - 1]
        W = np.einsum("jab,qb->qja", P, big).reshape(-1, k)[:n_anchor]
        D = np.empty((n_anchor, order + 1, k), self.dtype)      # Taylor coefficients M_b^j y_b / j!
        D[:, 0] = W
        for j in range(1, order + 1):
            D[:, j] = D[:, j - 1] @ Mb.T / j
        self.D = D

    def __call__(self, s) -> np.ndarray:
        """y(s) for an array of s, shape (len s, k)."""
        s = np.atleast_1d(np.asarray(s, float))
        out = np.zeros((len(s), self.k), self.dtype)
        if self.k == 0:
            return out
        inside = (s >= -1e-12 * self.span) & (s <= self.span * (1 + 1e-12)) if self.dense else np.zeros(len(s), bool)
        if np.any(inside):
            si = np.clip(s[inside], 0.0, self.span)
            i = np.clip(np.rint(si / self.h).astype(int), 0, self.steps)
            tau = (si - i * self.h)[:, None]
            D = self.D
            y = D[i, -1]
            for j in range(D.shape[1] - 2, -1, -1):
                y = y * tau + D[i, j]
            out[inside] = y * self.scale
        if not np.all(inside):
            so = s[~inside]
            out[~inside] = np.einsum("tij,j->ti", la.expm(so[:, None, None] * self.M[None]), self.c)
        return out


@dataclass(frozen=True, eq=False)
class _Split:
    """The horizon-independent part of the TPBVP: input basis and the Hamiltonian's invariant subspaces."""

    n: int
    Rb: np.ndarray
    Bw: np.ndarray
    Rw: np.ndarray
    hyperbolic: bool
    parts: tuple


def _split(problem: ModalProblem) -> _Split:
    """Riccati solutions P₊, P₋ (no imaginary-axis roots) or the stable/centre/anti-stable Schur split."""
    n = problem.n_modes
    _, Rb, Bw, Rw = _orthonormal_input(problem)
    A, Q = problem.state_matrix, problem.state_weight
    H = hamiltonian(problem)
    ev = la.eigvals(H)
    scale = max(np.abs(ev).max(), 1.0)
    hyperbolic = bool(np.abs(ev.real).min() > 1e-8 * scale)
    try:
        if hyperbolic:
            S = Bw @ la.solve(Rw, Bw.T, assume_a="pos")
            Pp = la.solve_continuous_are(A, Bw, Q, Rw)
            Pm = -la.solve_continuous_are(-A, Bw, Q, Rw)
            parts = (Pp, Pm, A - S @ Pp, A - S @ Pm)
        else:
            parts = tuple(_block_diagonal(H, tol=1e-8 * scale)[1])
    except (np.linalg.LinAlgError, ValueError) as err:
        raise SolverError(f"splitting the Hamiltonian of the maneuver failed: {err}") from None
    return _Split(n, Rb, Bw, Rw, hyperbolic, parts)


def exact_maneuver(problem: ModalProblem, x0: np.ndarray, horizon: float, n_points: int = 2001) -> ManeuverSolution:
    r"""The minimum-effort maneuver from x(0) = x0 to x(t_f) = 0, solved exactly (the TPBVP).

    With z = (x, p), ż = Hz (H the Hamiltonian), the solution is split into the
    stable and anti-stable manifolds when H has no imaginary-axis roots,

    .. math:: z(t) = [I; P_+] e^{A_+ t} a + [I; P_-] e^{A_-(t - t_f)} b,

    or otherwise into the stable, centre and anti-stable invariant subspaces of
    an ordered Schur form, z(t) = V_s e^{S_s t}c_s + V_c e^{S_c t}c_c + V_u e^{S_u(t−t_f)}c_u.
    The coefficients follow from x(0) = x0, x(t_f) = 0; the control is
    w = R_b F_a = −R_w⁻¹B_wᵀp.  Each part is evaluated by a :class:`_Propagator`
    (two matrix exponentials per part, any time grid in one vectorised pass), the
    decaying parts from the end where they decay.

    Parameters
    ----------
    problem : ModalProblem
        The modal problem (Q = diag(Qd, Qv), R, B̂, Δ).
    x0 : (2n_m,) array
        Initial modal state (η, η̇).
    horizon : float
        t_f > 0.
    n_points : int
        Samples of the uniform grid stored in the solution.

    Returns
    -------
    ManeuverSolution
        ``evaluate(t) -> (states, forces)`` anywhere in [0, t_f]; ``cost`` J = ½x0ᵀp(0);
        ``info`` has the route, the terminal error ‖x(t_f)‖/‖x0‖ and (Schur route) the
        condition number of the boundary-condition matrix.
    """
    return _exact(_split(problem), np.asarray(x0, float), float(horizon), n_points)


def _exact(sp: _Split, x0: np.ndarray, T: float, n_points: int) -> ManeuverSolution:
    top = 2 * sp.n
    info = {}
    try:
        if sp.hyperbolic:
            Pp, Pm, Ap, Am = sp.parts
            I = np.eye(top)
            E1, E2 = la.expm(Ap * T), la.expm(-Am * T)
            ab = la.solve(np.block([[I, E2], [E1, I]]), np.concatenate([x0, np.zeros(top)]))
            a, b = ab[:top], ab[top:]
            info["route"] = "stable/anti-stable manifolds"
            fa, fb = _Propagator(Ap, a, T), _Propagator(-Am, b, T)      # e^{A₋(t−t_f)} = e^{−A₋(t_f−t)}

            def z(t):
                t = np.atleast_1d(np.asarray(t, float))
                xa, xb = fa(t), fb(T - t)
                return xa + xb, xa @ Pp.T + xb @ Pm.T
        else:
            # roots on the imaginary axis (rigid modes, unweighted modes): each hyperbolic part propagated
            # from the end where it decays; only the centre part (polynomial growth) across the horizon
            (Vs, Ss), (Vc, Sc), (Vu, Su) = sp.parts
            ks, kc = Ss.shape[0], Sc.shape[0]
            Es, Ec, Eu = la.expm(Ss * T), la.expm(Sc * T), la.expm(-Su * T)
            M0 = np.hstack([Vs[:top], Vc[:top], Vu[:top] @ Eu])          # x(0)
            MT = np.hstack([Vs[:top] @ Es, Vc[:top] @ Ec, Vu[:top]])       # x(T)
            Mbc = np.vstack([M0, MT])
            coef = la.solve(Mbc, np.concatenate([x0, np.zeros(top)]).astype(complex))
            cs, cc, cu = coef[:ks], coef[ks:ks + kc], coef[ks + kc:]
            info["route"] = "stable/centre/anti-stable split (ordered Schur)"
            info["condition"] = float(np.linalg.cond(Mbc))
            fs, fc, fu = _Propagator(Ss, cs, T), _Propagator(Sc, cc, T), _Propagator(-Su, cu, T)

            def z(t):
                t = np.atleast_1d(np.asarray(t, float))
                zz = (fs(t) @ Vs.T + fc(t) @ Vc.T + fu(T - t) @ Vu.T).real
                return zz[:, :top], zz[:, top:]
    except np.linalg.LinAlgError as err:
        raise SolverError(f"the maneuver's boundary conditions cannot be met (t_f = {T:g} s): {err}") from None

    Rb, Bw, Rw = sp.Rb, sp.Bw, sp.Rw

    def evaluate(t):
        x, p = z(t)
        w = -la.solve(Rw, Bw.T @ p.T, assume_a="pos").T       # w = R_b F_a
        return x, la.solve_triangular(Rb, w.T).T

    x_end, p_start = z(np.array([T]))[0][0], z(np.array([0.0]))[1][0]
    info["terminal_error"] = float(np.linalg.norm(x_end) / max(np.linalg.norm(x0), 1e-300))
    times = np.linspace(0.0, T, n_points)
    xs, fs_ = evaluate(times)
    return ManeuverSolution("exact", T, times, xs, fs_, float(0.5 * x0 @ p_start), info=info, evaluate=evaluate)


def _block_diagonal(H: np.ndarray, tol: float):
    """H = V diag(S_s, S_c, S_u) V⁻¹ with Re λ(S_s) < −tol, |Re λ(S_c)| ≤ tol, Re λ(S_u) > tol.

    Complex Schur form ordered twice, then the off-diagonal couplings removed by
    Sylvester equations (the three spectra are disjoint).  Returns V split by block.
    """
    T1, Z1, ks = la.schur(H.astype(complex), output="complex", sort=lambda z: z.real < -tol)
    T22 = T1[ks:, ks:]
    T2, Z2, kc = la.schur(T22, output="complex", sort=lambda z: abs(z.real) <= tol)
    Q = np.eye(H.shape[0], dtype=complex)
    Q[ks:, ks:] = Z2
    Z = Z1 @ Q
    Tm = Q.conj().T @ T1 @ Q
    idx = [slice(0, ks), slice(ks, ks + kc), slice(ks + kc, H.shape[0])]
    W = np.eye(H.shape[0], dtype=complex)           # Tm W = W diag(blocks)
    A, C, U = (Tm[i, i] for i in idx)
    # decouple [[A, B12, B13], [0, C, B23], [0, 0, U]] by W = [[I, X12, X13], [0, I, X23], [0, 0, I]]:
    # A X12 − X12 C = −B12, C X23 − X23 U = −B23, A X13 − X13 U = −(B13 + B12 X23)
    ku = U.shape[0]
    X12 = la.solve_sylvester(A, -C, -Tm[idx[0], idx[1]]) if ks and kc else np.zeros((ks, kc), complex)
    X23 = la.solve_sylvester(C, -U, -Tm[idx[1], idx[2]]) if kc and ku else np.zeros((kc, ku), complex)
    X13 = (la.solve_sylvester(A, -U, -(Tm[idx[0], idx[2]] + Tm[idx[0], idx[1]] @ X23)) if ks and ku
           else np.zeros((ks, ku), complex))
    W[idx[0], idx[1]], W[idx[1], idx[2]], W[idx[0], idx[2]] = X12, X23, X13
    V = Z @ W
    return V, [(V[:, i], Tm[i, i]) for i in idx]


def peak_abs_exact(sol: ManeuverSolution, rows: np.ndarray | None = None, n_grid: int = 4001):
    """Peak |F_a| (or |rows·x|) of an exact maneuver, refined between grid points.

    max_t |y_j(t)| on a uniform grid of ``n_grid`` points (one vectorised evaluation),
    then a bounded scalar search on the two grid intervals around each maximum.

    Parameters
    ----------
    sol : ManeuverSolution
        An exact solution (with ``evaluate``).
    rows : (k, 2n_m) array, optional
        Output rows; default the actuator forces.
    n_grid : int
        Points of the search grid.

    Returns
    -------
    (k,) or (n_a,) array
        The peaks.
    """
    from scipy.optimize import minimize_scalar

    t = np.linspace(0, sol.horizon, n_grid)
    x, f = sol.evaluate(t)
    y = np.abs(f if rows is None else x @ rows.T)
    out = np.empty(y.shape[1])
    for j in range(y.shape[1]):
        i = int(np.argmax(y[:, j]))
        lo, hi = t[max(i - 1, 0)], t[min(i + 1, len(t) - 1)]

        def g(tt, j=j):
            xx, ff = sol.evaluate([tt])
            return -abs(float((ff if rows is None else xx @ rows.T)[0, j]))
        r = minimize_scalar(g, bounds=(lo, hi), method="bounded", options={"xatol": 1e-10 * sol.horizon})
        out[j] = max(y[i, j], -r.fun)
    return out


def horizon_sweep(problem: ModalProblem, x0: np.ndarray, horizon: float, rows: np.ndarray,
                  factors=None, n_points: int = 801) -> dict:
    r"""Peak force and largest outputs of the exact maneuver for t_f from horizon/2 to 2·horizon.

    The Hamiltonian is split once (Riccati solutions or the ordered Schur form do not
    depend on t_f); each horizon then costs one boundary-condition solve and the
    propagators.  The log–log slopes k of peak ∝ t_f^k are least-squares fits
    (k = −2 for a rigid-body rest-to-rest move).

    Parameters
    ----------
    problem, x0
        As :func:`exact_maneuver`.
    horizon : float
        The reference t_f.
    rows : (k, 2n_m) array
        Output rows (may have no rows).
    factors : array, optional
        t_f / horizon; default ``geomspace(0.5, 2, 9)``.
    n_points : int
        Grid of each peak search.

    Returns
    -------
    dict
        ``horizons``, ``peak_force`` (largest over actuators), ``max_outputs`` (per row,
        per horizon), ``slope_force``, ``slope_outputs`` (None where the quantity is
        zero or constant).
    """
    rows = np.asarray(rows, float).reshape(-1, 2 * problem.n_modes)
    Ts = float(horizon) * (np.geomspace(0.5, 2.0, 9) if factors is None else np.asarray(factors, float))
    sp = _split(problem)
    x0 = np.asarray(x0, float)
    peaks, outs = [], []
    for T in Ts:
        s = _exact(sp, x0, float(T), n_points)
        peaks.append(float(np.max(peak_abs_exact(s, n_grid=n_points))))
        outs.append(np.abs(s.states @ rows.T).max(axis=0) if len(rows) else np.zeros(0))
    outs = np.array(outs).reshape(len(Ts), -1)

    def slope(y):
        ok = np.all(y > 0) and np.ptp(y) > 1e-9 * y.max()
        return float(np.polyfit(np.log(Ts), np.log(y), 1)[0]) if ok else None
    return {"horizons": Ts.tolist(), "peak_force": peaks, "max_outputs": outs.T.tolist(),
            "slope_force": slope(np.array(peaks)), "slope_outputs": [slope(outs[:, j]) for j in range(outs.shape[1])]}


def closed_form_basis(sol: ManeuverSolution, problem: ModalProblem, rows: np.ndarray, tol: float = 1e-6):
    """Coefficients of rows·x(t) (and of F_a) in the basis t^j e^{rt} of the roots of (3.17).

    Roots are the Hamiltonian's eigenvalues, clustered within ``tol`` (relative);
    a cluster of multiplicity m contributes t^j e^{rt}, j < m, in real form
    (e^{at}t^j cos bt and sin bt for a pair a ± ib).  Returns (labels, coefficients
    (rows, n_basis), relative fit residual).  For the gantry of §4.2 the basis is
    1, t, t², t³, sin ω2t, cos ω2t, t sin ω2t, t cos ω2t — (4.17).
    """
    ev = la.eigvals(hamiltonian(problem))
    scale = max(np.abs(ev).max(), 1.0)
    clusters: list[list[complex]] = []
    for r in sorted(ev, key=lambda z: (round(z.real, 6), round(abs(z.imag), 6), z.imag)):
        for c in clusters:
            if abs(r - c[0]) <= tol * scale:
                c.append(r)
                break
        else:
            clusters.append([r])
    funcs, labels = [], []
    for c in clusters:
        r = complex(np.mean(c))
        r = complex(0.0 if abs(r.real) <= tol * scale else r.real, 0.0 if abs(r.imag) <= tol * scale else r.imag)
        if r.imag < 0:
            continue
        for j in range(len(c)):
            if r.imag == 0:
                funcs.append(lambda t, j=j, a=r.real: t**j * np.exp(a * t))
                labels.append(_label(j, r.real, 0.0, ""))
            else:
                funcs.append(lambda t, j=j, a=r.real, b=r.imag: t**j * np.exp(a * t) * np.sin(b * t))
                labels.append(_label(j, r.real, r.imag, "sin"))
                funcs.append(lambda t, j=j, a=r.real, b=r.imag: t**j * np.exp(a * t) * np.cos(b * t))
                labels.append(_label(j, r.real, r.imag, "cos"))
    t = np.linspace(0, sol.horizon, 1201)
    x, f = sol.evaluate(t)
    Y = np.hstack([x @ rows.T, f])
    Phi = np.stack([fn(t) for fn in funcs], axis=1)
    coef, *_ = la.lstsq(Phi, Y)
    resid = float(np.abs(Phi @ coef - Y).max() / max(np.abs(Y).max(), 1e-300))
    return labels, coef.T, resid


def _label(j, a, b, trig):
    parts = [f"t^{j}" if j > 1 else ("t" if j == 1 else "")]
    if a:
        parts.append(f"exp({a:.4g}t)")
    if trig:
        parts.append(f"{trig}({b:.4g}t)")
    return "·".join(p for p in parts if p) or "1"


# -- CasADi direct collocation ---------------------------------------------------------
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
                         degree: int = 3) -> ManeuverSolution:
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

    Returns
    -------
    ManeuverSolution
        Sampled at 40 points per interval; ``info`` has intervals, degree, iterations.
    """
    import casadi as ca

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
                 "hessian_constant": "yes", "jac_c_constant": "yes", "jac_d_constant": "yes"})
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
    return ManeuverSolution("collocation", horizon, times, xs, fs, float(sol.value(J)),
                            info={"intervals": N, "degree": d, "iterations": int(sol.stats()["iter_count"])})


def agreement(exact: ManeuverSolution, other: ManeuverSolution, peak: np.ndarray | None = None) -> dict:
    """Relative differences of another method's solution from the exact one.

    peak_force_rel = max_a |F̂_a − F_a| / F_a over the actuators' peak forces,
    cost_rel = |Ĵ − J| / |J| (None if J = 0).

    Parameters
    ----------
    exact, other : ManeuverSolution
        The exact solution and the one checked.
    peak : array, optional
        The exact peak forces if already known (:func:`peak_abs_exact`).

    Returns
    -------
    dict
        ``peak_force_rel``, ``cost_rel``, ``intervals`` (of ``other``), ``method`` (of ``other``).
    """
    pk = peak_abs_exact(exact) if peak is None else peak
    return {"peak_force_rel": float(np.max(np.abs(other.peak_forces - pk) / pk)),
            "cost_rel": float(abs(other.cost - exact.cost) / abs(exact.cost)) if exact.cost else None,
            "intervals": other.info.get("intervals"), "method": other.method}


def collocation_check(problem: ModalProblem, x0: np.ndarray, exact: ManeuverSolution, tol: float = 1e-4,
                      degree: int = 3, max_intervals: int = 400, start: int | None = None) -> dict:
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
    for _ in range(3):
        co = collocation_maneuver(problem, x0, T, n, degree)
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


# -- convex QP with limits --------------------------------------------------------------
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
    return ManeuverSolution("qp", horizon, times, X, U, value, status=status, info={"intervals": intervals})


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


# -- one maneuver with its checks ---------------------------------------------------------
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
        when the QP is infeasible.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §4.2, eqs. (4.15)–(4.17)
    """
    horizon, method, intervals, sweep = request.horizon, request.method, request.intervals, request.sweep
    force_limit, limit_rows, limit_values = request.force_limit, request.limit_rows, request.limit_values
    rows = np.zeros((0, 2 * problem.n_modes)) if output_rows is None else output_rows
    diag: list[str] = []
    try:
        exact = exact_maneuver(problem, x0, horizon)
        if exact.info["terminal_error"] > 1e-8:
            diag.append(f"the exact solution misses rest at t_f by {exact.info['terminal_error']:.1e} (relative): "
                        "badly conditioned horizon, results inaccurate")
    except (np.linalg.LinAlgError, SolverError) as err:
        exact = None
        diag.append(f"exact solution failed: {err}")
    limited = force_limit is not None or limit_rows is not None
    if method != "qp" and limited:
        diag.append("force_limit and output_limits apply to --method qp only")
    w_max = float(problem.omega.max()) if problem.n_modes else 1.0
    intervals = int(intervals or max(100, np.ceil(20 * horizon * w_max / (2 * np.pi))))
    checks: dict = {}
    feasible, shortest, sol = True, None, exact
    if method == "exact":
        if exact is not None:
            try:
                a = checks["collocation"] = collocation_check(problem, x0, exact, max_intervals=min(intervals, 400))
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
        if not feasible:
            diag.append(f"infeasible: no maneuver within the limits reaches rest at t_f = {horizon:g} s ({sol.status})")
        if limited:
            try:
                shortest, _ = shortest_horizon(problem, x0, 0.01 * horizon, horizon if feasible else 2 * horizon,
                                               intervals=intervals, force_limit=force_limit, output_rows=limit_rows,
                                               output_limits=limit_values)
                if shortest <= 0.01 * horizon * (1 + 1e-9):
                    diag.append(f"the limits do not bind down to t_f = {shortest:.4g} s (the search's lower end)")
            except SolverError as err:
                diag.append(f"shortest feasible horizon not found: {err}")
        elif exact is not None:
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
