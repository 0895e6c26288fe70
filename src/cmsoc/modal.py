"""Modal analysis: mass-normalised modes Φ with Φᵀ M Φ = I, Φᵀ K Φ = Ω (2.10).

Small models are solved densely (LAPACK ``eigh``), accurately over the whole
computed spectrum: the shift-inverted problem M φ = μ (K − σM) φ (σ < 0, so
K − σM is positive definite even when K is singular) resolves the low modes,
the direct problem K φ = ω² M φ the top ones, and each mode comes from the
route whose a-priori error is the smaller (:func:`_dense`).  Large models are
solved by shift-invert Lanczos (``scipy.sparse.linalg.eigsh``).  DOFs without
mass are condensed statically (exact for the modes of the DOFs that carry
mass).  A mode is rigid when its |ω²| is within what the matrices as given can
tell from zero (:func:`rigid_tolerance`): the rounding of their entries times
the stiffness the shape engages, ε_K·|φ|ᵀ|K||φ| (ε_K = ``RIGID_RTOL`` for a
model cmsoc builds, the rounding of the file for an imported one: 10 digits
for a DMIG punch), plus the backward error of the eigen-solution itself,
ε·‖K‖·‖φ‖² — a test that depends neither on the smallest mass nor on the
mesh size.  With supports present rigid modes mean a mechanism; a negative
ω² beyond the tolerance is a stiffness that is not positive semi-definite.  Each mode's residual ‖Kφ − ω²Mφ‖/((‖K‖ + ω²‖M‖)‖φ‖) is reported.

Sign rule (interface spec): mode i's component at ``sign_dofs[i]`` is made
positive ("-" prefix: negative); without it, the largest translational
component of the mode (over the full DOF vector) is made positive, ties
(within 1e-6 relative) going to the lowest DOF index.  A mode without
translations (below 1e-6 of its largest component, e.g. torsion of a straight
shaft) uses its largest component of any kind instead.
"""

from __future__ import annotations

from contextlib import nullcontext
from dataclasses import dataclass

import numpy as np
import scipy.linalg as la
import scipy.sparse.linalg as sla

from .errors import InputError
from .model.base import FEModel
from .threads import blas_threads
from .tolerances import (EIG_RTOL, MODES_MEMORY_LIMIT, RIGID_RTOL, SHIFT_RATIO,
                         THREADED_FROM_DOFS, TINY, VERIFY_FREQUENCY_FACTOR, gib)

DENSE_LIMIT = 1500        # DOFs up to which the dense solver is used
MAX_ANALYTIC_MODES = 100_000   # an analytic model's modes are (count,) arrays: keep them to memory
TIE_TOL = 1e-6


@dataclass(frozen=True, eq=False)
class Modes:
    """The first ``count`` modes of a model."""

    omega: np.ndarray            # (n,) rad/s, ascending
    shapes: np.ndarray | None    # (n_dof, n) over the independent DOFs; None for ss_beam
    n_rigid: int = 0
    solver: str = "dense"
    residual: float = 0.0        # max_i ‖Kφ − ω²Mφ‖ / ((‖K‖ + ω²‖M‖)‖φ‖)
    orthogonality: float = 0.0   # ‖ΦᵀMΦ − I‖_max
    residuals: np.ndarray | None = None     # (n,) the residual of each mode
    route: tuple[str, ...] = ()  # per mode: "inverse" (shift-inverted problem) or "direct" (K φ = ω² M φ)
    n_condensed: int = 0         # DOFs without mass, condensed statically
    rigid_omega2: np.ndarray | None = None   # (n_rigid,) the rigid modes' ω² as solved (set to 0 in omega)
    rigid_tol: float = 0.0       # the largest |ω²| tolerance a rigid mode was held to (rigid_tolerance)
    matrix_rtol: float = 0.0     # the relative rounding of the matrix entries the tolerance assumed

    @property
    def count(self) -> int:
        return len(self.omega)

    def head(self, n: int) -> "Modes":
        """The first ``n`` modes (the same object when there are no more)."""
        if n >= self.count:
            return self
        res = None if self.residuals is None else self.residuals[:n]
        return Modes(omega=self.omega[:n], shapes=None if self.shapes is None else self.shapes[:, :n],
                     n_rigid=min(self.n_rigid, n), solver=self.solver,
                     residual=self.residual if res is None else float(res.max()),
                     orthogonality=self.orthogonality, residuals=res, route=self.route[:n],
                     n_condensed=self.n_condensed,
                     rigid_omega2=None if self.rigid_omega2 is None else self.rigid_omega2[:n],
                     rigid_tol=self.rigid_tol, matrix_rtol=self.matrix_rtol)

    def to_frame(self):
        """One row per mode: index, ω [rad/s], f [Hz]."""
        import pandas as pd
        data = {"mode": np.arange(1, self.count + 1), "omega": self.omega, "frequency_hz": self.frequency_hz}
        if self.residuals is not None:
            data["residual"] = self.residuals
        return pd.DataFrame(data)

    def _repr_html_(self) -> str:
        from .notebook import frame_html
        return frame_html(self.to_frame(), f"{self.count} modes ({self.solver}; {self.n_rigid} rigid; max residual "
                                           f"{self.residual:.1e})")

    @property
    def frequency_hz(self) -> np.ndarray:
        return self.omega / (2 * np.pi)

    def repeated_groups(self, n: int | None = None, rtol: float = 1e-6) -> list[tuple[int, ...]]:
        """Groups (0-based) of consecutive modes among the first ``n`` whose ω agree within ``rtol``.

        Rigid-body modes (ω = 0) form a group too.  Within a group the shapes
        are any orthonormal basis of the eigenspace, so B̂ is not unique.
        """
        w = self.omega[: self.count if n is None else n]
        groups, current = [], [0]
        for i in range(1, len(w)):
            if abs(w[i] - w[i - 1]) <= rtol * max(w[i], w[i - 1]):
                current.append(i)
            else:
                groups.append(current)
                current = [i]
        groups.append(current)
        return [tuple(g) for g in groups if len(g) > 1]


def modal_analysis(model, count: int, sign_dofs=None, solver: str = "auto", field: str = "modes.count") -> Modes:
    """Mass-normalised modes of ``model`` with the spec's sign rule.

    DOFs without mass (M's row zero: massless elements, directional point
    masses) are condensed statically, K_c = K_mm − K_ms K_ss⁻¹ K_sm, which is
    exact for the modes of the DOFs that carry mass; their shapes on the
    massless DOFs follow from φ_s = −K_ss⁻¹ K_sm φ_m.  At most as many modes
    as DOFs carry mass exist.

    A mode is rigid when |ω²| is within :func:`rigid_tolerance` (its ω² cannot
    be told from the rounding of the matrices as given and of the solution);
    with supports present rigid modes mean a mechanism.

    Parameters
    ----------
    model : StructureModel
        A finite-element model, or an analytic one without DOFs (``has_dofs``
        false), whose ``omega(count)`` gives the frequencies in closed form.
    count : int
        Number of modes, 1 ≤ count ≤ the DOFs that carry mass.
    sign_dofs : sequence of str, optional
        Mode i is made positive at ``sign_dofs[i]`` ("-" prefix: negative).
    solver : {"auto", "dense", "lanczos"}
    field : str
        Where ``count`` came from, for the error message.

    Returns
    -------
    Modes
        ω ascending and Φ with ΦᵀMΦ = I, ΦᵀKΦ = Ω (2.10); per-mode residuals.

    Raises
    ------
    InputError
        ``count`` out of range, K not positive semi-definite, a mechanism.
    """
    if not model.has_dofs:
        if not isinstance(count, (int, np.integer)) or count < 1 or count > MAX_ANALYTIC_MODES:
            raise InputError(field, f"must be an integer between 1 and {MAX_ANALYTIC_MODES:,}, got {count!r}")
        return Modes(omega=model.omega(count), shapes=None, solver="analytic")
    n, n_mass = model.n_dof, model.max_modes
    if not 1 <= count <= n_mass:
        where = (f"the number of free DOFs ({n})" if n_mass == n else
                 f"the number of DOFs that carry mass ({n_mass} of the {n} free DOFs)")
        raise InputError(field, f"must be between 1 and {where}, got {count}")
    need = 8.0 * n * count * 4          # Φ (float64) and the stages' working copies of it
    if solver == "auto":
        solver = "dense" if n <= DENSE_LIMIT or count >= n_mass - 1 else "lanczos"
    if solver == "dense":
        need = max(need, 8.0 * n * n * 4)            # M, K − σM, the eigenvectors, LAPACK's workspace
    if need > MODES_MEMORY_LIMIT:
        raise InputError(field, f"{count:,} modes of {n:,} DOFs need about {gib(need)}, more than the limit of "
                                f"{gib(MODES_MEMORY_LIMIT)}: ask for fewer modes")
    K, M = model.stiffness, model.mass
    tolerance = rigid_tolerance(K, getattr(model, "matrix_rtol", 0.0))
    try:
        threads = blas_threads(None) if n >= THREADED_FROM_DOFS else nullcontext()   # threads pay from here on
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"), threads:
            if solver == "dense":
                w2, phi, n_rigid, route, noise = _dense(model, count, tolerance)
            elif solver == "lanczos":
                w2, phi, sigma = _lanczos(K, M, count, model.supported, n_mass)
                route = np.zeros(count, dtype=np.int8)
                n_rigid, noise = None, NOISE * EPS * abs(sigma)
            else:
                raise InputError("modes.solver", f"unknown solver {solver!r} (auto, dense, lanczos)")
    except (la.LinAlgError, RuntimeError, ValueError) as err:   # K − σM not positive definite, ARPACK failure
        if isinstance(err, InputError):
            raise
        raise InputError("model.stiffness", f"the eigenvalue problem could not be solved ({err}); is the "
                                            "stiffness matrix positive semi-definite?") from None
    if len(w2) < count or not (np.all(np.isfinite(w2)) and np.all(np.isfinite(phi))):
        raise InputError("model", f"the eigenvalue problem gave {int(np.isfinite(w2).sum())} usable of {count} "
                                  "eigenvalues: M and K are too badly scaled (check the units and magnitudes)")

    # re-normalise against M (Lanczos returns M-orthonormal vectors only approximately)
    phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, M @ phi))
    tol = tolerance(phi) + noise
    if w2[0] < -tol[0]:
        raise InputError("model.stiffness", f"the stiffness matrix is not positive semi-definite: mode 1 has "
                                            f"ω² = {w2[0]:.3g}, beyond the tolerance {tol[0]:.2g} of the matrices "
                                            f"as given ({_rounding_words(model)})")
    if n_rigid is None:
        n_rigid = int(np.sum(w2 <= tol))
    _check_rigid_modes(model, n_rigid)
    rigid_w2, rigid_tol = w2[:n_rigid].copy(), float(tol[:n_rigid].max()) if n_rigid else 0.0
    w2 = np.where(np.arange(count) < n_rigid, 0.0, w2)
    phi = _apply_signs(model, phi, sign_dofs)
    omega = np.sqrt(w2)

    Kphi, Mphi = K @ phi, M @ phi
    # backward-error style residual: ‖Kφ − ω²Mφ‖ / ((‖K‖ + ω²‖M‖)‖φ‖), ‖·‖ the ∞-norm
    norm_k, norm_m = abs(K).sum(axis=1).max(), abs(M).sum(axis=1).max()
    norm_k = norm_k if norm_k > 0 else norm_m          # K = 0: every mode is rigid
    res = (np.linalg.norm(Kphi - Mphi * w2, axis=0)
           / ((norm_k + w2 * norm_m) * np.linalg.norm(phi, axis=0)))
    ortho = float(np.abs(phi.T @ Mphi - np.eye(count)).max())
    return Modes(omega=omega, shapes=phi, n_rigid=n_rigid, solver=solver,
                 residual=float(res.max()), orthogonality=ortho, residuals=res,
                 route=tuple(ROUTES[r] for r in route), n_condensed=model.n_dof - n_mass,
                 rigid_omega2=rigid_w2, rigid_tol=rigid_tol, matrix_rtol=getattr(model, "matrix_rtol", 0.0))


def rigid_tolerance(K, matrix_rtol: float = 0.0):
    """The |ω²| below which a mode of K (mass-normalised shapes φ) cannot be told from a rigid-body mode.

    τ(φ) = ε_K · |φ|ᵀ|K||φ|  (+ ε · ‖K‖_∞ · ‖φ‖²  for matrices computed elsewhere)

    The first term is what rounding the entries of K by ε_K relative (|δK_ij| ≤ ε_K |K_ij|) can move
    ω² = φᵀKφ by: the stiffness the shape engages times ε_K, with ε_K = max(``RIGID_RTOL``,
    ``matrix_rtol``) — the rounding of the matrices as given (a DMIG punch keeps 10 digits: ε_K = 5e-10;
    an OP4 or Matrix Market file 16–17).  A model cmsoc assembles has exactly that rounding.  Matrices
    read from a file (``matrix_rtol`` > 0) were computed by another program — a Craig–Bampton reduction
    K_bb − K_bi K_ii⁻¹ K_ib, an assembly — whose rounding is absolute, about ε‖K‖ in every entry, small
    ones included; it moves ω² by up to ε‖K‖‖φ‖², the second term.  On pyyeti's NX Nastran
    Craig–Bampton system (54 DOFs, ‖K‖ = 5.6e9, stored with 16 digits) the six rigid ω² (±2.4e-8) are
    within 0.04 of it, the first elastic one (113.9) 1e8 above it; its 10-digit punch has rigid ω² up
    to 2.2e-3 against a first term of 0.03.

    Parameters
    ----------
    K : sparse matrix
        The stiffness over the independent DOFs.
    matrix_rtol : float
        The relative rounding of the entries of K as given (0: built by cmsoc).

    Returns
    -------
    callable
        φ (n_dof, k) -> τ (k,).
    """
    absK = abs(K)
    eps_k = max(RIGID_RTOL, float(matrix_rtol))
    norm_k = float(absK.sum(axis=1).max()) if K.nnz and matrix_rtol > 0 else 0.0
    return lambda phi: (eps_k * np.einsum("ij,ij->j", np.abs(phi), absK @ np.abs(phi))
                        + EPS * norm_k * np.einsum("ij,ij->j", phi, phi))


def _rounding_words(model) -> str:
    rtol = getattr(model, "matrix_rtol", 0.0)
    return (f"entries rounded to {rtol:.1g} relative" if rtol > RIGID_RTOL else "built at machine precision")


ROUTES = ("inverse", "direct")      # Modes.route: which dense problem gave each mode (Lanczos: "inverse")
EPS = float(np.finfo(float).eps)
SHIFT_RETRIES = 4   # the shift moved down by SHIFT_RATIO when K − σM turns out indefinite (a rounded free K)
NOISE = 1e3     # a rigid mode's ω² from the shift-inverted problem is within NOISE·ε·|σ| of 0 (p·ε·|σ|, p ≲ 1e3)


def _lanczos(K, M, count: int, supported: bool, n_mass: int):
    """The ``count`` smallest ω² and their vectors by shift-invert Lanczos (ARPACK mode 3: M may be
    semi-definite, the Ritz vectors then satisfy the massless rows' statics).

    A supported model is shifted at σ = 0 (K itself is factorised): the transformed eigenvalues
    1/ω² are then as far apart as they can be.  A negative shift far below ω₁² bunches them near 1/|σ|
    and ARPACK needs minutes (a frame with 400 elements per member: 144 s against 1.6 s at σ = 0).
    Models without supports, or a K that cannot be factorised (a mechanism), use :func:`_shift`; when
    that first shift turns out far from the lowest elastic ω₁² found (|σ|/ω₁² outside
    [1/SHIFT_RATIO, SHIFT_RATIO]) the problem is solved again at σ = −ω₁², where the rigid modes'
    1/(0 − σ) and the elastic ones' 1/(ω² − σ) are well apart (as the dense route re-places its shift).
    With massless DOFs the Krylov space has at most ``n_mass`` dimensions (the rank of M), which bounds
    the Lanczos basis.
    """
    ncv = min(max(2 * count + 1, 20), n_mass, K.shape[0])
    if supported:
        try:
            w2, phi = sla.eigsh(K.tocsc(), k=count, M=M.tocsc(), sigma=0.0, which="LM", ncv=ncv)
            order = np.argsort(w2)
            return w2[order], phi[:, order], 0.0
        except RuntimeError:            # K singular: a mechanism, found by the rigid-mode test below
            pass
    sigma = _shift(K, M)
    w2, phi = sla.eigsh(K.tocsc(), k=count, M=M.tocsc(), sigma=sigma, which="LM", ncv=ncv)
    elastic = w2[w2 > 1e3 * NOISE * EPS * abs(sigma)]        # well above a rigid mode's rounding noise
    if len(elastic) and not 1 / SHIFT_RATIO <= abs(sigma) / elastic.min() <= SHIFT_RATIO:
        sigma = -float(elastic.min())
        w2, phi = sla.eigsh(K.tocsc(), k=count, M=M.tocsc(), sigma=sigma, which="LM", ncv=ncv)
    order = np.argsort(w2)
    return w2[order], phi[:, order], sigma


def _dense(model, count: int, tolerance):
    """The ``count`` smallest ω², their vectors over every independent DOF, the number of rigid modes,
    the route of each mode (0 inverse, 1 direct) and the rounding noise of a rigid mode's ω² (NOISE·ε·|σ|),
    accurate over the whole computed spectrum.

    1. Massless DOFs are condensed statically (:class:`Condensation`).
    2. The shift-inverted problem M φ = μ (K − σM) φ, σ < 0, gives the largest μ = 1/(ω² − σ) to
       ε·μ_max, so the relative error in ω² is about ε·(ω² − σ)²/((ω₀² − σ)·ω²), ω₀ the lowest mode.
       Rigid modes are told apart there (|ω²| within :func:`rigid_tolerance`).  A first shift far from the lowest
       elastic ω₁² (|σ|/ω₁² outside [1/SHIFT_RATIO, SHIFT_RATIO]) that costs the low modes more than
       EIG_RTOL is replaced by σ = −ω₁² and the problem solved again.
    3. The direct problem K φ = ω² M φ errs by about ε·ω_max²/ω².  Modes whose inverse-route estimate
       exceeds EIG_RTOL are taken from it from the first mode on where its estimate is the smaller (moved
       down to the start of a cluster of repeated ω, so no eigenspace mixes the routes).
    """
    cond = Condensation(model)
    Kc, Mc = cond.K, cond.M
    p = Kc.shape[0]
    sigma = _shift(Kc, Mc)

    def inverse(sigma):
        mu, V = la.eigh(Mc, Kc - sigma * Mc, subset_by_index=[p - count, p - 1])
        V = V[:, ::-1]
        return sigma + 1.0 / mu[::-1], V / np.sqrt(np.einsum("ij,ij->j", V, Mc @ V))

    for _ in range(SHIFT_RETRIES):      # K − σM indefinite: K has an eigenvalue below σ (rounding, or worse)
        try:
            w2, V = inverse(sigma)
            break
        except la.LinAlgError:
            sigma *= SHIFT_RATIO
    else:
        raise InputError("model.stiffness", f"K − σM is not positive definite even at σ = {sigma / SHIFT_RATIO:.3g}: "
                                            "the stiffness matrix has a large negative eigenvalue (or the mass "
                                            "matrix is indefinite)")
    n_rigid = int(np.sum(w2 <= tolerance(cond.expand(V)) + NOISE * EPS * abs(sigma)))
    route = np.zeros(count, dtype=np.int8)
    if n_rigid == count:
        return w2, cond.expand(V), n_rigid, route, NOISE * EPS * abs(sigma)
    w1 = float(w2[n_rigid])
    estimate = lambda w2, sigma: EPS * (w2 - sigma) ** 2 / ((w2[0] - sigma) * np.maximum(w2, TINY))
    ratio = abs(sigma) / max(w1, TINY)
    if w1 > 0 and not 1 / SHIFT_RATIO <= ratio <= SHIFT_RATIO and estimate(w2, sigma)[n_rigid] > EIG_RTOL:
        try:
            w2, V, sigma = *inverse(-w1), -w1
        except la.LinAlgError:          # keep the first shift's solution
            pass
    est_inv = estimate(w2, sigma)
    if est_inv[n_rigid:].max() > EIG_RTOL:
        diag_m = np.diag(Mc)
        top = float(np.max(np.diag(Kc) / np.where(diag_m > 0, diag_m, np.inf)))     # ≤ ω_max²
        est_dir = EPS * top / np.maximum(w2, TINY)
        better = np.flatnonzero((est_dir < est_inv) & (np.arange(count) >= n_rigid))
        if better.size:
            s = int(better[0])
            while s > n_rigid and w2[s] - w2[s - 1] <= 1e-6 * w2[s]:
                s -= 1
            try:
                wd, Vd = la.eigh(Kc, Mc, subset_by_index=[s, count - 1])
            except la.LinAlgError:          # M numerically singular on the massive DOFs: keep the inverse route
                wd = None
            if wd is not None:
                w2 = np.concatenate([w2[:s], wd])
                V = np.concatenate([V[:, :s], Vd], axis=1)
                route[s:] = 1
    return w2, cond.expand(V), n_rigid, route, NOISE * EPS * abs(sigma)


class Condensation:
    """K and M of the DOFs that carry mass, dense, with the massless DOFs condensed statically:
    K_c = K_mm − K_ms K_ss⁻¹ K_sm, M_c = M_mm (M_ms = 0 by definition of a massless DOF), and
    :meth:`expand` φ_m → φ = (φ_m, −K_ss⁻¹ K_sm φ_m) over every independent DOF; :meth:`static`
    K_ss⁻¹ f_s, the massless DOFs' deflection under loads on them (the state space's feed-through)."""

    def __init__(self, model):
        K, M = model.stiffness.toarray(), model.mass.toarray()
        self.n = K.shape[0]
        s = model.massless
        self.s, self.m = s, np.setdiff1d(np.arange(self.n), s)
        self.factor = None
        if s.size == 0:
            self.K, self.M, self.X = K, M, None
            return
        m = self.m
        Kss, Ksm = K[np.ix_(s, s)], K[np.ix_(s, m)]
        try:
            factor = la.cho_factor(Kss)
        except la.LinAlgError:
            raise InputError("model", f"mechanism: the DOFs without mass (e.g. {model.dof_labels[s[0]]}) are not "
                                      "held by any stiffness among themselves (a massless DOF on no element, or a "
                                      "free hinge)") from None
        self.factor = factor
        self.X = la.cho_solve(factor, Ksm)                  # K_ss⁻¹ K_sm
        Kc = K[np.ix_(m, m)] - Ksm.T @ self.X
        self.K = 0.5 * (Kc + Kc.T)
        self.M = M[np.ix_(m, m)]

    def static(self, F: np.ndarray) -> np.ndarray:
        """K_ss⁻¹ F for loads F on the massless DOFs (rows as ``self.s``)."""
        return la.cho_solve(self.factor, F)

    def expand(self, V: np.ndarray) -> np.ndarray:
        if self.X is None:
            return V
        out = np.empty((self.n, V.shape[1]))
        out[self.m] = V
        out[self.s] = -self.X @ V
        return out


def _shift(K, M) -> float:
    """σ < 0 for shift-invert: K − σM is positive definite even with rigid-body modes.

    Each K_ii/M_ii is a Rayleigh quotient, so their minimum bounds ω₁² from
    above; 1e-4 of it is the first shift (the dense route re-places it at −ω₁²
    when it turns out far off).  DOFs without mass do not count.
    """
    kd, md = K.diagonal(), M.diagonal()
    ratio = kd[md > 0] / md[md > 0]
    positive = ratio[ratio > 0]
    return -1e-4 * float(positive.min()) if positive.size else -1.0


def _check_rigid_modes(model: FEModel, n_rigid: int) -> None:
    if n_rigid == 0 or model.rigid_body_limit is None:
        return
    if model.supported:
        raise InputError("supports", f"the model is a mechanism: {n_rigid} zero-frequency mode(s) although it is "
                                     "supported (add supports or connect the loose parts)")
    if n_rigid > model.rigid_body_limit:
        raise InputError("model", f"the model is a mechanism: {n_rigid} zero-frequency modes, more than the "
                                  f"{model.rigid_body_limit} rigid-body modes of a free body")


def _apply_signs(model: FEModel, phi: np.ndarray, sign_dofs) -> np.ndarray:
    full = model.to_full(phi)
    signs = np.ones(phi.shape[1])
    trans = model.translational
    for i in range(phi.shape[1]):
        if sign_dofs is not None and i < len(sign_dofs):
            ref = sign_dofs[i]
            want = -1.0 if ref.startswith("-") else 1.0
            j = model.full_dof(ref.lstrip("+-"), f"modes.sign_dofs[{i}]")
            v = full[j, i]
            if abs(v) <= 1e-9 * np.abs(full[:, i]).max():
                raise InputError(f"modes.sign_dofs[{i}]", f"mode {i + 1} has no component at {ref.lstrip('+-')}; "
                                                          "choose a DOF that moves in this mode")
            signs[i] = want * np.sign(v)
        else:
            a = np.abs(np.where(trans, full[:, i], 0.0))
            if a.max() <= 1e-6 * np.abs(full[:, i]).max():
                a = np.abs(full[:, i])       # a pure rotation mode (torsion of a shaft): use every DOF
            j = int(np.flatnonzero(a >= a.max() * (1 - TIE_TOL))[0])
            signs[i] = np.sign(full[j, i]) or 1.0
    return phi * signs


def strain_energy_percent(model: FEModel, modes: Modes, elements: dict[str, tuple[int, ...]]) -> dict[str, np.ndarray]:
    """Percentage of each mode's strain energy ½φᵀKφ = ½ω² held by groups of elements.

    ``elements`` maps a name (a member actuator) to element indices.  Rigid
    modes (no strain energy) give 0.  With mass-normalised modes the total is
    ½φ_iᵀKφ_i = ½ω_i² (2.10b); a member holding a large share is a good actuator
    position for that mode (Table 6-2).

    Parameters
    ----------
    model : FEModel
    modes : Modes
        Mass-normalised modes (Φᵀ M Φ = I).
    elements : dict of str to tuple of int
        Element indices of each group.

    Returns
    -------
    dict of str to (n,) array
        Percentage of each mode's strain energy in each group.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.10b); §6.2, Table 6-2
    """
    full = model.to_full(modes.shapes)                    # (n_full, n)
    ue = full[model.element_dofs]                          # (n_e, d, n)
    energy = 0.5 * np.einsum("edn,edf,efn->en", ue, model.element_stiffness, ue)
    total = energy.sum(axis=0)
    # rigid modes hold no strain energy: their element energies are rounding noise (of either sign)
    total = np.where((np.arange(modes.count) >= modes.n_rigid) & (total > 0), total, np.inf)
    return {name: 100.0 * energy[list(idx)].sum(axis=0) / total for name, idx in elements.items()}


def member_strain_energy(model, modes: Modes, actuators) -> tuple[dict[str, np.ndarray], list[str]]:
    """Strain-energy percentages of each mode held by the member each actuator replaces.

    An actuator ``between`` the end nodes of a line (a member) of a frame gets that
    line's share (:func:`strain_energy_percent`); the names of the others are
    returned as the second item.

    Parameters
    ----------
    model : FEModel or analytic model
        Models without a mesh or DOFs give ({}, []).
    modes : Modes
    actuators : dict of str to Actuator

    Returns
    -------
    shares : dict of str to (n,) array
        Percentage per mode, for each actuator that replaces a member.
    skipped : list of str
        Actuators that do not lie along one line of the mesh.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §6.2, Table 6-2
    """
    if model.mesh is None or not model.has_dofs or model.element_stiffness is None:
        return {}, []           # no members, or (an imported model) no element matrices to share the energy
    groups, skipped = {}, []
    for name, a in actuators.items():
        line = model.mesh.line_between(*a.nodes) if a.kind == "between" else None
        if line is None:
            skipped.append(name)
        else:
            groups[name] = line.elements
    return strain_energy_percent(model, modes, groups), skipped


@dataclass(frozen=True, eq=False)
class ModalDamping:
    """Modal damping Δ (n × n) of the first n modes, and the damping matrix C of the model (or None)."""

    delta: np.ndarray
    matrix: object | None
    source: str                  # rayleigh | damping_ratio | model | none
    note: str | None = None      # e.g. fewer damping ratios than modes


def modal_damping_of(model, modes: Modes, n: int, rayleigh: tuple[float, float] | None = None,
                     damping_ratio=None) -> ModalDamping:
    """Damping of the first ``n`` modes, by the one precedence every stage uses:

    1. ``rayleigh`` (α, β): Δ = αI + βΩ², C = αM + βK;
    2. ``damping_ratio`` (one ζ, or one per mode; modes beyond the values given: ζ = 0):
       Δ = diag(2ζ_i ω_i) (2.12), and no damping matrix exists for it;
    3. the model's own damping matrix C: Δ = ΦᵀCΦ;
    4. none.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.3, eq. (2.12)
    """
    from .control import modal_damping
    omega = modes.omega[:n]
    if rayleigh is not None:
        alpha, beta = rayleigh
        C = alpha * model.mass + beta * model.stiffness if model.has_dofs else None
        return ModalDamping(modal_damping(omega, rayleigh=(alpha, beta)), C, "rayleigh")
    if damping_ratio is not None:
        zeta, note = damping_ratio, None
        if np.ndim(zeta):
            if len(zeta) < n:
                note = f"damping_ratio has {len(zeta)} values: modes beyond get zero damping"
            zeta = np.concatenate([np.asarray(zeta[:n], float), np.zeros(max(n - len(zeta), 0))])
        return ModalDamping(modal_damping(omega, zeta), None, "damping_ratio", note)
    if model.damping is not None:
        phi = modes.shapes[:, :n]
        return ModalDamping(phi.T @ (model.damping @ phi), model.damping, "model")
    return ModalDamping(np.zeros((n, n)), None, "none")


def modes_within(modes_upto, n_m: int, cap: int, start: int, factor: float = VERIFY_FREQUENCY_FACTOR) -> int:
    """The number of modes with ω ≤ ``factor`` × ω_{n_m}, at least n_m + 2, at most ``cap``.

    The verification stage's default n_v (§3.4): enough residual modes to show spillover.
    ``modes_upto(count)`` returns at least ``count`` modes, computed once and kept
    (:meth:`cmsoc.config.Study.modes_upto`); the count asked for starts at ``start``
    and doubles until a mode beyond the limit appears or ``cap`` is reached, so the
    eigenproblem is solved once in the usual case.
    """
    count = min(cap, max(n_m + 2, start))
    while True:
        modes = modes_upto(count)
        n_below = int(np.sum(modes.omega <= factor * modes.omega[n_m - 1]))
        if n_below < modes.count or modes.count >= cap:
            return int(min(cap, max(n_m + 2, n_below)))
        count = min(cap, 2 * count)
