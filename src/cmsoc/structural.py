"""Structural stage (§3.2): B̂, the normalised constraints Ā, B̄a, λ and κ.

For U = B̂ F_a (2.9b) with B̂ of size n_m × n_a, n_c = n_m − n_a:

* B̄a (3.4) maps U_a = (u_1..u_{n_a}) to F_a.  Since the first n_a rows give
  U_a = B̂[:n_a] F_a, B̄a = B̂[:n_a]⁻¹ and κ = |det B̄a| = 1/|det B̂[:n_a]| (3.5b).
* Ā (3.3) spans the left null space of B̂ (ĀB̂ = 0, i.e. ĀU = 0 (3.2)) in
  banded form: row k is non-zero only in columns k..k+n_a, with Ā[k,k] = 1.
  It is the left null vector of the (n_a+1) × n_a block B̂[k:k+n_a+1]
  scaled to a leading 1.
* λ = |det Ā_r| (3.5a), Ā_r = the last n_c columns, lower triangular, so λ is
  the product of Ā[k, k+n_a].  That product telescopes to
  λ = |det B̂[:n_a]| / |det B̂[n_c:]| (first and last n_a rows of B̂), which is
  what the placement search evaluates in bulk.

The dummy-actuator route of (3.1)–(3.4) is implemented too
(:func:`dummy_actuator_route`) and must agree for any non-singular dummy
placement.

Degenerate sets get ``None`` and a diagnostic, never inf or nan.  A minor
X = B̂[rows] counts as vanishing when |det X| / Π_j ‖B̂[:, j]‖ is below
``rtol`` (default 1e-10): the minor measured against the actuators' whole
columns, so that it is independent of force units and of how well the other
modes are seen.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np
import scipy.linalg as la

from .actuators import modal_input_matrix
from .tolerances import RANK_RTOL, relative_rank

RTOL = RANK_RTOL          # the one relative tolerance for ranks and minors (cmsoc.tolerances)


@dataclass(frozen=True, eq=False)
class StructuralResult:
    """Structural-stage quantities of one actuator set.

    Each quantity that is undefined for the set is None, with the reason in ``diagnostics``
    (never inf or nan).

    Attributes
    ----------
    actuators : tuple of str
        The actuators' names.
    B_hat : (n_m, n_a) ndarray or None
        B̂ = ΦᵀB (2.9b); None when it cannot be formed (n_m beyond the modes available).
    A_bar : (n_c, n_m) ndarray or None
        Ā, the normalised banded constraints (3.3), n_c = n_m − n_a (no rows when n_m = n_a).
    B_a_bar : (n_a, n_a) ndarray or None
        B̄a = B̂[:n_a]⁻¹, the pseudo-transfer matrix (3.4).
    rate_parameter : float or None
        λ = |det Ā_r| (3.5a); None when n_m = n_a, or when Ā is undefined (a vanishing minor, a
        mode no actuator sees).
    effort_parameter : float or None
        κ = |det B̄a| (3.5b), in the actuators' force units.
    diagnostics : tuple of str
        Why a quantity is None, and notes (rigid-body modes, repeated frequencies).
    n_modes : int
        n_m, the modes retained.
    n_actuators : int
        n_a, the actuators of the set.
    """

    actuators: tuple[str, ...]
    B_hat: np.ndarray | None
    A_bar: np.ndarray | None
    B_a_bar: np.ndarray | None
    rate_parameter: float | None
    effort_parameter: float | None
    diagnostics: tuple[str, ...] = ()

    n_modes: int = 0
    n_actuators: int = 0

    @property
    def n_constraints(self) -> int:
        return self.n_modes - self.n_actuators

    @property
    def diagnostic(self) -> str | None:
        return "; ".join(self.diagnostics) or None

    def to_frame(self):
        """One row: the actuators, n_m, n_a, λ (3.5a), κ (3.5b)."""
        import pandas as pd
        return pd.DataFrame([{"actuators": list(self.actuators), "n_modes": self.n_modes,
                              "n_actuators": self.n_actuators, "lambda": self.rate_parameter,
                              "kappa": self.effort_parameter}])

    def _repr_html_(self) -> str:
        from .notebook import frame_html
        return frame_html(self.to_frame(), f"structural stage of {' '.join(self.actuators)}", [self.diagnostic])


def hadamard_ratio(X: np.ndarray) -> np.ndarray:
    """|det X| / Π‖x_j‖ for stacks (..., n, n): 0 singular, 1 orthogonal columns."""
    norms = np.prod(np.linalg.norm(X, axis=-2), axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(norms > 0, np.abs(np.linalg.det(X)) / np.where(norms > 0, norms, 1.0), 0.0)


def relative_minor(B_hat: np.ndarray, rows: slice) -> float:
    """|det B̂[rows]| / Π_j ‖B̂[:, j]‖: in [0, 1], invariant to scaling the actuators.

    The test for a vanishing minor (Hadamard's inequality bounds it by 1); the
    minors of B̂ (2.9b) are what κ (3.5b) and λ (3.5a) are made of.

    Parameters
    ----------
    B_hat : (n_m, n_a) array
        Modal input matrix B̂ = ΦᵀB.
    rows : slice
        n_a rows (modes) of B̂.

    Returns
    -------
    float
        0 when an actuator column of B̂ vanishes.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.2, eqs. (3.5a), (3.5b)
    """
    norms = np.prod(np.linalg.norm(B_hat, axis=0))
    return float(abs(np.linalg.det(B_hat[rows])) / norms) if norms > 0 else 0.0


def effort_parameter(B_hat: np.ndarray) -> np.ndarray:
    """κ = 1/|det B̂[:n_a]| for stacks (..., n_m, n_a); inf where the minor vanishes.

    κ = |det B̄a| (3.5b) with B̄a = B̂[:n_a]⁻¹ (3.4): the first n_a rows of
    U = B̂F_a (2.9b) give U_a = B̂[:n_a] F_a.  Small κ means small forces.

    Parameters
    ----------
    B_hat : (..., n_m, n_a) array
        Modal input matrices B̂ = ΦᵀB.

    Returns
    -------
    (...) array
        κ; it scales with the actuators' force units, so compare sets in the same units.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.1, eq. (3.4); §3.2.2, eq. (3.5b)
    """
    n_a = B_hat.shape[-1]
    with np.errstate(divide="ignore"):
        return 1.0 / np.abs(np.linalg.det(B_hat[..., :n_a, :]))


def rate_parameter(B_hat: np.ndarray) -> np.ndarray:
    """λ = |det B̂[:n_a]| / |det B̂[n_c:]| (telescoped (3.5a)) for stacks (..., n_m, n_a).

    λ = |det Ā_r| = Π_k |Ā[k, k+n_a]| (3.5a); with the banded Ā of (3.3) the
    product telescopes to the ratio of the first and last n_a-row minors of B̂.
    λ ≈ 1 means all modes decay at similar rates.  No tolerance is applied:
    inf or nan where a minor vanishes (:func:`structural_stage` reports those).

    Parameters
    ----------
    B_hat : (..., n_m, n_a) array
        Modal input matrices B̂ = ΦᵀB, n_m > n_a.

    Returns
    -------
    (...) array

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.1, eq. (3.3); §3.2.2, eq. (3.5a)
    """
    n_a = B_hat.shape[-1]
    top = np.abs(np.linalg.det(B_hat[..., :n_a, :]))
    bottom = np.abs(np.linalg.det(B_hat[..., -n_a:, :]))
    with np.errstate(divide="ignore", invalid="ignore"):
        return top / bottom


def banded_constraints(B_hat: np.ndarray, rtol: float = RTOL) -> tuple[np.ndarray | None, str | None]:
    """Ā of (3.3), built row by row from left null vectors of B̂'s (n_a+1)-row blocks.

    ĀB̂ = 0, so ĀU = 0 (3.2) for every U = B̂F_a; row k is non-zero only in
    columns k..k+n_a, with Ā[k, k] = 1.

    Parameters
    ----------
    B_hat : (n_m, n_a) array
        Modal input matrix B̂ = ΦᵀB, n_m > n_a.
    rtol : float
        Relative tolerance for rank-deficient blocks and vanishing minors.

    Returns
    -------
    A_bar : (n_c, n_m) array or None
        The normalised constraints, None when they cannot be formed.
    diagnostic : str or None
        Why Ā is None.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.1, eqs. (3.2), (3.3)
    """
    n_m, n_a = B_hat.shape
    n_c = n_m - n_a
    A = np.zeros((n_c, n_m))
    for k in range(n_c):
        block = B_hat[k:k + n_a + 1]
        U, s, _ = la.svd(block)
        if s[-1] <= rtol * s[0]:
            return None, (f"Ā cannot be formed: modes {k + 1}..{k + n_a + 1} see the actuators in a "
                          "dependent way (rank-deficient block of B̂)")
        v = U[:, -1]                     # unit left null vector of the block
        if abs(v[0]) <= rtol or relative_minor(B_hat, slice(k + 1, k + n_a + 1)) <= rtol:
            return None, (f"Ā cannot be normalised: the minor of B̂ over modes {k + 2}..{k + n_a + 1} "
                          "vanishes (Ā[k,k] = 1 is impossible)")
        A[k, k:k + n_a + 1] = v / v[0]
    return A, None


def dummy_actuator_route(B_hat: np.ndarray, dummies: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Ā and B̄a by the thesis' route (3.1)–(3.4) with dummy actuator columns.

    ``dummies`` (n_m, n_c) must make [B̂ dummies] non-singular.  The inverse is
    partitioned into [[B̃a, B̃r], [A_a, A_r]] (3.1); A = [A_a A_r] (3.2) is brought
    to the banded form (3.3) by combining its rows; B̄a = B̃a − B̃r A_r⁻¹ A_a (3.4).
    The result does not depend on where the dummies are.

    Parameters
    ----------
    B_hat : (n_m, n_a) array
        Modal input matrix B̂ = ΦᵀB.
    dummies : (n_m, n_c) array
        Modal input columns of the n_c = n_m − n_a dummy actuators.

    Returns
    -------
    A_bar : (n_c, n_m) array
        Normalised constraints (3.3).
    B_a_bar : (n_a, n_a) array
        Pseudo-transfer matrix (3.4).

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §3.2.1, eqs. (3.1)–(3.4)
    """
    n_m, n_a = B_hat.shape
    n_c = n_m - n_a
    inv = la.solve(np.hstack([B_hat, dummies]), np.eye(n_m))
    Bt_a, Bt_r = inv[:n_a, :n_a], inv[:n_a, n_a:]
    A = inv[n_a:]
    A_a, A_r = A[:, :n_a], A[:, n_a:]
    B_a_bar = Bt_a - Bt_r @ la.solve(A_r, A_a)
    A_bar = np.zeros((n_c, n_m))
    for k in range(n_c):
        # combination c of A's rows that is 1 in column k and 0 outside k..k+n_a
        cols = [k] + list(range(k)) + list(range(k + n_a + 1, n_m))
        rhs = np.zeros(n_c)
        rhs[0] = 1.0
        c = la.solve(A[:, cols].T, rhs)
        A_bar[k] = c @ A
        A_bar[k, cols[1:]] = 0.0          # exact zeros where the solve put rounding
    return A_bar, B_a_bar


def structural_stage(B_hat: np.ndarray, actuators=None, rtol: float = RTOL) -> StructuralResult:
    """λ, κ, Ā and B̄a of one actuator set from its B̂ (n_m × n_a).

    With U = B̂ F_a (2.9b): B̄a = B̂[:n_a]⁻¹ (3.4), κ = |det B̄a| (3.5b), Ā the
    banded left null space of B̂ with unit diagonal (3.3), λ = |det Ā_r| (3.5a).

    Parameters
    ----------
    B_hat : (n_m, n_a) array_like
        Modal input matrix Φᵀ B of the actuator set over n_m ≥ n_a modes.
    actuators : sequence of str, optional
        Names of the actuators (default F1, F2, ...).
    rtol : float
        Relative tolerance for vanishing minors (see the module docstring).

    Returns
    -------
    StructuralResult
        ``None`` for every quantity that is undefined, with a diagnostic.

    Examples
    --------
    The gantry crane of Chapter 4 driven at the trolley (case A): both modes see
    the force equally, so the one constraint is u₁ − u₂ = 0.

    >>> import numpy as np
    >>> r = structural_stage(np.array([[0.70710678], [0.70710678]]), ["Fa"])
    >>> r.A_bar
    array([[ 1., -1.]])
    >>> round(r.rate_parameter, 6), round(r.effort_parameter, 6)
    (1.0, 1.414214)

    References
    ----------
    .. [1] The reference thesis, §3.2, equations (3.1)–(3.5); full citation in :mod:`cmsoc.thesis`.
    """
    B_hat = np.atleast_2d(np.asarray(B_hat, dtype=float))
    n_m, n_a = B_hat.shape
    names = tuple(actuators) if actuators is not None else tuple(f"F{j + 1}" for j in range(n_a))
    diag: list[str] = []

    def result(A_bar=None, B_a_bar=None, lam=None, kap=None):
        return StructuralResult(names, B_hat, A_bar, B_a_bar, lam, kap, tuple(diag), n_m, n_a)

    if n_a == 0:
        diag.append("no actuators")
        return result()
    if not np.all(np.isfinite(B_hat)):
        diag.append("B̂ has non-finite entries")
        return result()
    if n_m < n_a:
        diag.append(f"more actuators ({n_a}) than modes ({n_m}): B̄a and Ā are not defined (need n_m ≥ n_a)")
        return result()
    scale = float(np.abs(B_hat).max())
    blind = [i + 1 for i in range(n_m) if np.abs(B_hat[i]).max() <= rtol * scale] if scale > 0 else list(range(1, n_m + 1))
    if blind:
        diag.append(f"mode(s) {', '.join(map(str, blind))} not seen by any actuator (B̂ row vanishes): "
                    "uncontrollable, λ undefined")
    idle = [names[j] for j in range(n_a) if np.abs(B_hat[:, j]).max() <= rtol * scale]
    if idle:
        diag.append(f"actuator(s) {', '.join(idle)} see none of the retained modes")
        return result()
    if relative_rank(B_hat, rtol) < n_a:
        s = la.svd(B_hat / np.linalg.norm(B_hat, axis=0), compute_uv=False)
        diag.append(f"actuators are linearly dependent on the retained modes (σ_min/σ_max = {s[-1] / s[0]:.1e} "
                    f"≤ {rtol:g})")
        return result()

    top = B_hat[:n_a]
    kap = B_a_bar = None
    top_vanishes = relative_minor(B_hat, slice(0, n_a)) <= rtol
    if top_vanishes:
        diag.append(f"the leading minor det B̂[modes 1..{n_a}] vanishes: κ is unbounded and λ = 0 (the first "
                    f"{n_a} modes cannot be driven independently)")
    else:
        B_a_bar = la.solve(top, np.eye(n_a))
        kap = float(1.0 / abs(np.linalg.det(top)))

    if n_m == n_a:
        diag.append("fully actuated (n_m = n_a): λ does not apply")
        return result(np.zeros((0, n_m)), B_a_bar, None, kap)
    if blind or top_vanishes:
        return result(None, B_a_bar, None, kap)
    A_bar, why = banded_constraints(B_hat, rtol)
    lam = None
    if why:
        diag.append(why)
    else:
        lam = float(abs(np.prod(np.diag(A_bar[:, n_a:]))))
    return result(A_bar, B_a_bar, lam, kap)


def actuator_set(model, modes, actuators, n_modes: int, rtol: float = RTOL) -> StructuralResult:
    """Structural stage of ``actuators`` (resolved) over the first ``n_modes`` modes.

    Forms B̂ = ΦᵀB (2.9b) of the mass-normalised modes and runs
    :func:`structural_stage` on it, adding diagnostics for rigid-body modes,
    rigid modes the (self-equilibrated) actuators cannot move, and (nearly)
    repeated frequencies.

    Parameters
    ----------
    model : FEModel or analytic model
    modes : Modes
        Its modes (Φᵀ M Φ = I).
    actuators : sequence of Actuator
        Resolved actuators (:mod:`cmsoc.actuators`).
    n_modes : int
        n_m, the number of modes retained.
    rtol : float
        Relative tolerance for vanishing minors.

    Returns
    -------
    StructuralResult
        With only a diagnostic when n_m exceeds the modes available.

    References
    ----------
    .. [thesis] see cmsoc.thesis (the reference thesis, full citation there), §2.2, eq. (2.9b); §3.2, eqs. (3.1)–(3.5b)
    """
    names = tuple(a.name for a in actuators)
    if n_modes > modes.count:
        why = (f"n_m = {n_modes} exceeds the number of free DOFs ({modes.count})"
               if modes.shapes is not None and modes.count == modes.shapes.shape[0]
               else f"n_m = {n_modes} exceeds the {modes.count} computed modes")
        return StructuralResult(names, None, None, None, None, None, (why,), n_modes, len(names))
    B_hat = np.array(modal_input_matrix(model, modes, actuators, n_modes), dtype=float)
    rigid = [i for i in range(n_modes) if modes.omega[i] == 0.0]
    notes = []
    if rigid:
        notes.append(rigid_body_note(model, rigid))
        unseen = unseen_rigid_modes(model, modes, actuators, B_hat, rigid, rtol)
        if unseen:
            B_hat[unseen] = 0.0             # rounding only: exactly unseen, so the stage says so
            notes.append(f"the actuators exert internal (self-equilibrated) forces and cannot move rigid-body "
                         f"mode(s) {', '.join(str(i + 1) for i in unseen)}")
    result = structural_stage(B_hat, names, rtol)
    result = replace(result, diagnostics=tuple(notes) + result.diagnostics)
    groups = [g for g in modes.repeated_groups(n_modes) if not all(i in rigid for i in g)]
    if groups:
        note = ("modes " + "; ".join(", ".join(str(i + 1) for i in g) for g in groups) +
                " have (nearly) equal frequencies: their shapes are not unique, so B̂, λ and κ depend on the "
                "basis the eigensolver picked within each group")
        result = replace(result, diagnostics=result.diagnostics + (note,))
    return result


def rigid_body_note(model, rigid, modes=None) -> str:
    """What zero-frequency modes mean: a free body (no supports) or a rigid-body DOF of a lumped model;
    with ``modes`` for an imported model, the tolerance they were told apart by."""
    which = ", ".join(str(i + 1) for i in rigid)
    note = f"mode(s) {which} are rigid-body (zero-frequency) modes"
    rtol = getattr(modes, "matrix_rtol", 0.0)
    if modes is not None and rtol > 0 and modes.rigid_omega2 is not None and len(modes.rigid_omega2):
        note += (f" (|ω²| ≤ {float(np.abs(modes.rigid_omega2).max()):.1e} within the tolerance {modes.rigid_tol:.1e} "
                 f"of matrices whose entries are rounded to {rtol:.0e} relative)")
    if getattr(model, "mesh", None) is not None and not getattr(model, "supported", True):
        if getattr(model, "kind", "") == "nastran":
            note += ": the structure is free in them (add SPCs unless it is meant to float freely)"
        else:
            note += ": the structure has no supports (add [[supports]] unless it is meant to float freely)"
    return note


def unseen_rigid_modes(model, modes, actuators, B_hat, rigid, rtol: float = RTOL) -> list[int]:
    """Rigid modes whose B̂ row is rounding only: |φ_iᵀ b_j| ≤ rtol·‖φ_i‖‖b_j‖ for every actuator j
    (a member actuator's equal and opposite forces do no work in a rigid-body motion)."""
    if not getattr(model, "has_dofs", False) or modes.shapes is None or not len(actuators):
        return []
    B = model.input_matrix(actuators)
    cols = np.linalg.norm(B, axis=0)
    out = []
    for i in rigid:
        scale = np.linalg.norm(modes.shapes[:, i]) * cols
        if np.all(np.abs(B_hat[i]) <= rtol * np.maximum(scale, 1e-300)):
            out.append(i)
    return out
