r"""The exact finite-horizon maneuver (§4.2): the Hamiltonian two-point boundary value problem.

The state x = (η, η̇) goes from x(0) = x0 to rest at t_f with minimum
½∫₀^{t_f}(xᵀQx + UᵀRU) dt, U = B̂F_a, in the orthonormal input basis w = R_b F_a of
:mod:`cmsoc.control`'s route (b).  With the costate p, z = (x, p) obeys ż = Hz (H of
:func:`~cmsoc.control.hamiltonian`) and the control is w = −R_w⁻¹B_wᵀp.

When H has no roots on the imaginary axis the solution is split into the stable and
the anti-stable invariant manifolds,

.. math:: z(t) = [I; P_+] e^{A_+ t} a + [I; P_-] e^{A_-(t - t_f)} b,

with P₊ the stabilising and P₋ the anti-stabilising Riccati solutions: both
exponentials decay, so long horizons stay well conditioned.  Otherwise (rigid-body
modes, Q = 0, unweighted modes: the gantry's roots 0⁴, ±iω₂²) H is split into its
stable, centre and anti-stable parts by an ordered Schur form and Sylvester equations
(:func:`_block_diagonal`),

.. math:: z(t) = V_s e^{S_s t} c_s + V_c e^{S_c t} c_c + V_u e^{S_u (t - t_f)} c_u;

each hyperbolic part is propagated from the end where it decays and only the centre
part (polynomial growth at most) across the horizon (:class:`_Propagator`).  The
coefficients follow from x(0) = x0, x(t_f) = 0; the cost is J = ½ x0ᵀp(0) and the
terminal error ‖x(t_f)‖/‖x0‖ is reported.  The split (:func:`_split`) does not depend
on t_f, so :func:`horizon_sweep` makes it once for all its horizons.

Weights whose Hamiltonian roots span more than float64 resolves (a tiny effort weight
against the state weights: :data:`~cmsoc.tolerances.SPREAD_LIMIT`) are refused first, by
:func:`~cmsoc.control.problem.check_spread`,
with a :class:`~cmsoc.errors.SolverError` that names the ratio and the factor R lacks.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import scipy.linalg as la

from ..control.problem import ModalProblem, _orthonormal_input, _spread_checked, hamiltonian, normalised_weights
from ..errors import SolverError
from ..tolerances import PROPAGATOR_BATCH, PROPAGATOR_MAX_STEPS, PROPAGATOR_MEMORY
from .solution import ManeuverSolution, peak_abs_exact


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
        Above this many steps, or when the √N powers of E would take more than PROPAGATOR_MEMORY (an
        extremely stiff block), every sample takes its own expm.
    """

    def __init__(self, M, c, span: float, theta: float = 0.5, order: int = 12,
                 max_steps: int = PROPAGATOR_MAX_STEPS):
        M = np.asarray(M)
        c = np.asarray(c)
        self.M, self.c, self.span = M, c, float(span)
        self.k = k = M.shape[0]
        self.dtype = np.result_type(M, c, float)
        self.order = order
        if k == 0:
            return
        Mb, (s, _) = la.matrix_balance(M, permute=False, separate=True)
        self.scale = s.astype(float)
        self.Mb = Mb
        norm = float(np.abs(Mb).sum(axis=0).max())
        want = max(1.0, float(np.ceil(self.span * norm / theta)))     # a float: span·‖M_b‖ may exceed any int
        m_want = float(np.ceil(np.sqrt(want + 1.0)))
        self.dense = bool(want <= max_steps and self.span > 0
                          and m_want * k * k * np.dtype(self.dtype).itemsize <= PROPAGATOR_MEMORY)
        if not self.dense:
            return
        steps, m = int(want), int(m_want)
        self.steps, self.h = steps, self.span / steps
        n_anchor = steps + 1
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
        # the anchors y_b(iΔ) = P[i mod m] big[i div m] are formed for the samples that need them only:
        # memory ~ √N (k² + k), not N (K + 1) k (a horizon of 10⁴ s on 10 modes: 6·10⁶ anchors)
        self.P, self.big, self.m = P, big, m

    def __call__(self, s) -> np.ndarray:
        """y(s) for an array of s, shape (len s, k)."""
        s = np.atleast_1d(np.asarray(s, float))
        out = np.zeros((len(s), self.k), self.dtype)
        if self.k == 0:
            return out
        inside = (s >= -1e-12 * self.span) & (s <= self.span * (1 + 1e-12)) if self.dense else np.zeros(len(s), bool)
        if np.any(inside):
            si = np.clip(s[inside], 0.0, self.span)
            i = np.clip(np.rint(si / self.h).astype(np.int64), 0, self.steps)
            tau = (si - i * self.h)[:, None]
            MbT = self.Mb.T
            for lo in range(0, len(i), PROPAGATOR_BATCH):          # batches: (batch, k, k) gathered at a time
                ii, tt = i[lo:lo + PROPAGATOR_BATCH], tau[lo:lo + PROPAGATOR_BATCH]
                anchor = np.einsum("tab,tb->ta", self.P[ii % self.m], self.big[ii // self.m])
                terms = [anchor]
                for j in range(1, self.order + 1):                    # Taylor coefficients M_b^j y_b / j!
                    terms.append(terms[-1] @ MbT / j)
                y = terms[-1]
                for j in range(self.order - 1, -1, -1):
                    y = y * tt + terms[j]
                out[np.flatnonzero(inside)[lo:lo + PROPAGATOR_BATCH]] = y * self.scale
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
    weight_scale: float = 1.0        # c of :func:`normalised_weights`: the split is of (Q/c, R/c), the cost × c


def _split(problem: ModalProblem, eigenvalues: np.ndarray | None = None) -> _Split:
    """Riccati solutions P₊, P₋ (no imaginary-axis roots) or the stable/centre/anti-stable Schur split
    (of the problem with its weights normalised, :func:`normalised_weights`); ``eigenvalues``: the
    Hamiltonian's, from :func:`~cmsoc.control.problem.check_spread`, not computed (and checked) again."""
    problem, c = normalised_weights(problem)
    n = problem.n_modes
    _, Rb, Bw, Rw = _orthonormal_input(problem)
    A, Q = problem.state_matrix, problem.state_weight
    H = hamiltonian(problem)
    ev = _spread_checked(problem, H) if eigenvalues is None else np.asarray(eigenvalues)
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
    return _Split(n, Rb, Bw, Rw, hyperbolic, parts, c)


def exact_maneuver(problem: ModalProblem, x0: np.ndarray, horizon: float, n_points: int = 2001, *,
                   eigenvalues: np.ndarray | None = None) -> ManeuverSolution:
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
    eigenvalues : array, optional
        The Hamiltonian's eigenvalues as :func:`~cmsoc.control.problem.check_spread` returned them (not computed again).

    Returns
    -------
    ManeuverSolution
        ``evaluate(t) -> (states, forces)`` anywhere in [0, t_f]; ``cost`` J = ½x0ᵀp(0);
        ``info`` has the route, the terminal error ‖x(t_f)‖/‖x0‖ and (Schur route) the
        condition number of the boundary-condition matrix.

    Raises
    ------
    SolverError
        The weights make the Hamiltonian's roots span more than float64 resolves
        (:func:`~cmsoc.control.problem.check_spread`: a tiny effort weight), the split fails, or the boundary
        conditions cannot be met.
    """
    return _exact(_split(problem, eigenvalues), np.asarray(x0, float), float(horizon), n_points)


def _exact(sp: _Split, x0: np.ndarray, T: float, n_points: int) -> ManeuverSolution:
    top = 2 * sp.n
    info = {}
    try:
        if sp.hyperbolic:
            Pp, Pm, Ap, Am = sp.parts
            I = np.eye(top)
            E1, E2 = la.expm(Ap * T), la.expm(-Am * T)
            ab = la.solve(_finite(np.block([[I, E2], [E1, I]]), T), np.concatenate([x0, np.zeros(top)]))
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
            coef = la.solve(_finite(Mbc, T), np.concatenate([x0, np.zeros(top)]).astype(complex))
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
    cost = float(0.5 * x0 @ p_start) * sp.weight_scale
    return ManeuverSolution("exact", T, times, xs, fs_, cost, info=info, evaluate=evaluate)


def _finite(Mbc: np.ndarray, T: float) -> np.ndarray:
    """The boundary-condition matrix, refused (SolverError) when an exponential overflowed in it."""
    if not np.all(np.isfinite(Mbc)):
        raise SolverError(f"the maneuver's boundary conditions overflow float64 over t_f = {T:g} s (a part of "
                          "the solution that grows across the horizon): no exact solution")
    return Mbc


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
