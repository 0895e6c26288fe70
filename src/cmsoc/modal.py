"""Modal analysis: mass-normalised modes Φ with Φᵀ M Φ = I, Φᵀ K Φ = Ω (2.10).

Small models are solved densely (LAPACK ``eigh`` on the generalised problem);
large ones by shift-invert Lanczos (``scipy.sparse.linalg.eigsh``) with a
negative shift σ, so K − σM is positive definite even when K is singular
(rigid-body modes).  Zero-frequency modes are detected against the scale of
the problem and reported; with supports present they mean a mechanism.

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
from .tolerances import MODES_MEMORY_LIMIT, THREADED_FROM_DOFS, VERIFY_FREQUENCY_FACTOR, gib

DENSE_LIMIT = 1500        # DOFs up to which the dense solver is used
MAX_ANALYTIC_MODES = 100_000   # an analytic model's modes are (count,) arrays: keep them to memory
RIGID_TOL = 1e-13         # ω² below RIGID_TOL·max(diag K / diag M) counts as zero (≈ 500 ε)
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

    @property
    def count(self) -> int:
        return len(self.omega)

    def head(self, n: int) -> "Modes":
        """The first ``n`` modes (the same object when there are no more)."""
        if n >= self.count:
            return self
        return Modes(omega=self.omega[:n], shapes=None if self.shapes is None else self.shapes[:, :n],
                     n_rigid=min(self.n_rigid, n), solver=self.solver, residual=self.residual,
                     orthogonality=self.orthogonality)

    def to_frame(self):
        """One row per mode: index, ω [rad/s], f [Hz]."""
        import pandas as pd
        return pd.DataFrame({"mode": np.arange(1, self.count + 1), "omega": self.omega,
                             "frequency_hz": self.frequency_hz})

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

    Parameters
    ----------
    model : StructureModel
        A finite-element model, or an analytic one without DOFs (``has_dofs``
        false), whose ``omega(count)`` gives the frequencies in closed form.
    count : int
        Number of modes, 1 ≤ count ≤ n_dof.
    sign_dofs : sequence of str, optional
        Mode i is made positive at ``sign_dofs[i]`` ("-" prefix: negative).
    solver : {"auto", "dense", "lanczos"}
    field : str
        Where ``count`` came from, for the error message.

    Returns
    -------
    Modes
        ω ascending and Φ with ΦᵀMΦ = I, ΦᵀKΦ = Ω (2.10).

    Raises
    ------
    InputError
        ``count`` out of range, K not positive semi-definite, a mechanism.
    """
    if not model.has_dofs:
        if not isinstance(count, (int, np.integer)) or count < 1 or count > MAX_ANALYTIC_MODES:
            raise InputError(field, f"must be an integer between 1 and {MAX_ANALYTIC_MODES:,}, got {count!r}")
        return Modes(omega=model.omega(count), shapes=None, solver="analytic")
    n = model.n_dof
    if not 1 <= count <= n:
        raise InputError(field, f"must be between 1 and the number of free DOFs ({n}), got {count}")
    need = 8.0 * n * count * 4          # Φ (float64) and the stages' working copies of it
    if solver == "auto":
        solver = "dense" if n <= DENSE_LIMIT or count >= n - 1 else "lanczos"
    if solver == "dense":
        need = max(need, 8.0 * n * n * 4)            # M, K − σM, the eigenvectors, LAPACK's workspace
    if need > MODES_MEMORY_LIMIT:
        raise InputError(field, f"{count:,} modes of {n:,} DOFs need about {gib(need)}, more than the limit of "
                                f"{gib(MODES_MEMORY_LIMIT)}: ask for fewer modes")
    K, M = model.stiffness, model.mass
    try:
        threads = blas_threads(None) if n >= THREADED_FROM_DOFS else nullcontext()   # threads pay from here on
        with np.errstate(over="ignore", invalid="ignore", divide="ignore"), threads:
            w2, phi = _solve(K, M, count, _shift(K, M), solver)
    except (la.LinAlgError, RuntimeError, ValueError) as err:   # K − σM not positive definite, ARPACK failure
        if isinstance(err, InputError):
            raise
        raise InputError("model.stiffness", f"the eigenvalue problem could not be solved ({err}); is the "
                                            "stiffness matrix positive semi-definite?") from None
    if len(w2) < count or not (np.all(np.isfinite(w2)) and np.all(np.isfinite(phi))):
        raise InputError("model", f"the eigenvalue problem gave {int(np.isfinite(w2).sum())} usable of {count} "
                                  "eigenvalues: M and K are too badly scaled (check the units and magnitudes)")

    ratio = K.diagonal() / M.diagonal()
    scale = float(ratio.max()) if ratio.max() > 0 else 1.0
    if w2[0] < -RIGID_TOL * scale:
        raise InputError("model.stiffness", f"the stiffness matrix is not positive semi-definite "
                                            f"(eigenvalue ω² = {w2[0]:.3g} < 0)")
    rigid = w2 <= RIGID_TOL * scale
    n_rigid = int(rigid.sum())
    _check_rigid_modes(model, n_rigid)
    w2 = np.where(rigid, 0.0, w2)
    # re-normalise against M (Lanczos returns M-orthonormal vectors only approximately)
    phi = phi / np.sqrt(np.einsum("ij,ij->j", phi, M @ phi))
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
                 residual=float(res.max()), orthogonality=ortho)


def _solve(K, M, count: int, sigma: float, solver: str):
    """The ``count`` smallest ω² and their vectors, ascending."""
    n = K.shape[0]
    if solver == "dense":
        # the dense analogue of shift-invert: the largest μ = 1/(ω² − σ) of M φ = μ (K − σM) φ.
        # eigh(K, M) would resolve the low modes only to ε·ω_max², which for frames with short
        # elements is a relative error of 1e-6 or worse on ω_1.
        mu, phi = la.eigh(M.toarray(), (K - sigma * M).toarray(), subset_by_index=[n - count, n - 1])
        return sigma + 1.0 / mu[::-1], phi[:, ::-1]
    if solver == "lanczos":
        w2, phi = sla.eigsh(K.tocsc(), k=count, M=M.tocsc(), sigma=sigma, which="LM")
        order = np.argsort(w2)
        return w2[order], phi[:, order]
    raise InputError("modes.solver", f"unknown solver {solver!r} (auto, dense, lanczos)")


def _shift(K, M) -> float:
    """σ < 0 for shift-invert: K − σM is positive definite even with rigid-body modes.

    Low modes converge fastest for σ near 0; with rigid modes present the
    elastic ones lose about ε·ω²/|σ| relative accuracy, hence 1e-4 of the
    smallest DOF's ω² rather than something smaller.
    """
    ratio = K.diagonal() / M.diagonal()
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
    total = np.where(total > 0, total, np.inf)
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
    if model.mesh is None or not model.has_dofs:
        return {}, []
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
