r"""Matching the modes of a perturbed model to the nominal modes by the mass-weighted MAC.

The modal assurance criterion of a nominal shape φ_i and a perturbed shape ψ_j,
weighted by a mass matrix M,

.. math::

    \mathrm{MAC}_{ij} = \frac{(\varphi_i^\mathsf{T} M \psi_j)^2}
                             {(\varphi_i^\mathsf{T} M \varphi_i)\,(\psi_j^\mathsf{T} M \psi_j)} \in [0, 1],

is 1 when the two shapes are the same deformation (up to scale and sign) and
0 when they are M-orthogonal.  **M is the nominal model's mass matrix**, for
every scenario: one fixed inner product makes the MAC values of different
scenarios comparable, and since the nominal modes are an M-orthonormal basis
(ΦᵀMΦ = I), each perturbed shape's MAC against *all* nominal modes sums to 1
(Parseval): a row of MAC values says how the perturbed shape divides among
the nominal modes, and a MAC of 0.9 means 90 % of its (nominal) kinetic-energy
norm lies on its match.  The perturbed model's own M would give the same
values where the perturbation leaves M alone (a stiffness scenario) and lose
the partition property where it does not.

Matching nominal modes 1..n to perturbed modes within a window of the first
w ≥ n perturbed modes is an assignment problem: choose distinct j(i) that
maximise Σ_i MAC_{i j(i)}.  It is solved exactly by
:func:`scipy.optimize.linear_sum_assignment` (the Hungarian method), so two
modes that swap order under the perturbation (close frequencies crossing) are
matched to each other, not to their places in the spectrum.  Each match's
sign is chosen so that φ_iᵀ M ψ_j(i) > 0: the perturbed shape points the way
the nominal one does (|det B̂_S| does not depend on signs, the reports'
participation tables do).

Degenerate (repeated) eigenvalues have no unique shapes: a repeated group of
nominal modes whose matched perturbed modes are repeated too is rotated onto
the nominal basis (the orthogonal Procrustes solution R = UVᵀ of ψ_Jᵀ M φ_G =
U S Vᵀ), which keeps ψ_J R M-orthonormal eigenvectors of the same ω and
makes each MAC the best the subspace allows.

This module is numerical: it imports no configuration, case or report code.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import linear_sum_assignment

__all__ = ["MAC_MIN", "ModeMatch", "mac_matrix", "match_modes", "matching_window"]

# A nominal mode whose best match in a scenario has a MAC below this is not "the same mode" there: 0.8 is the
# customary threshold for correlated modes in test–analysis correlation (MAC > 0.8–0.9; Allemang 2003), and
# with the Parseval property above it means more than 80 % of the perturbed shape lies on its nominal mode.
MAC_MIN = 0.8
# Two eigenvalues are one repeated group when their ω agree within this relative tolerance (the tolerance
# Modes.repeated_groups uses for the nominal model).
REPEATED_RTOL = 1e-6


def matching_window(n: int, available: int) -> int:
    """How many perturbed modes the matching looks among for ``n`` nominal modes: 2n + 2 (room for every
    nominal mode's match to move up past as many others as there are), at most ``available``."""
    return max(n, min(2 * n + 2, available))


@dataclass(frozen=True, eq=False)
class ModeMatch:
    """The perturbed mode matched to each of the first n nominal modes.

    Attributes
    ----------
    order : ndarray of int, (n,)
        Perturbed mode (0-based) matched to nominal mode i.
    sign : ndarray, (n,)
        ±1: the perturbed shape times ``sign[i]`` points the nominal way (φ_iᵀ M ψ > 0).
    mac : ndarray, (n,)
        MAC of nominal mode i with its match (after the rotation of a repeated group).
    shapes : ndarray, (n_dof, n)
        The matched perturbed shapes in the nominal order, signs aligned (rotated within repeated groups).
    matrix : ndarray, (n, w)
        The MAC of every nominal mode with every perturbed mode of the window (before any rotation).
    """

    order: np.ndarray
    sign: np.ndarray
    mac: np.ndarray
    shapes: np.ndarray
    matrix: np.ndarray

    def worst(self) -> int:
        """The nominal mode (0-based) with the smallest MAC."""
        return int(np.argmin(self.mac))


def mac_matrix(phi: np.ndarray, psi: np.ndarray, mass) -> np.ndarray:
    """MAC_ij of the columns of ``phi`` (n_dof, n) and ``psi`` (n_dof, w), weighted by ``mass`` (n_dof, n_dof;
    dense or sparse, symmetric positive semi-definite).  A column of zero M-norm has MAC 0 with everything."""
    Mpsi = np.asarray(mass @ psi)
    cross = phi.T @ Mpsi
    n_phi = np.einsum("ij,ij->j", phi, np.asarray(mass @ phi))
    n_psi = np.einsum("ij,ij->j", psi, Mpsi)
    denom = np.outer(n_phi, n_psi)
    with np.errstate(divide="ignore", invalid="ignore"):
        out = np.where(denom > 0, cross**2 / np.where(denom > 0, denom, 1.0), 0.0)
    return np.clip(out, 0.0, 1.0)


def match_modes(phi: np.ndarray, psi: np.ndarray, mass, omega_psi: np.ndarray | None = None,
                groups: list[tuple[int, ...]] = ()) -> ModeMatch:
    """Match each nominal shape (column of ``phi``) to a distinct perturbed shape (column of ``psi``).

    Parameters
    ----------
    phi : ndarray, (n_dof, n)
        The nominal shapes of the modes to match.
    psi : ndarray, (n_dof, w), w ≥ n
        The perturbed model's shapes over the matching window (:func:`matching_window`).
    mass : ndarray or sparse matrix, (n_dof, n_dof)
        The nominal mass matrix (see the module docstring for why the nominal one).
    omega_psi : ndarray, (w,), optional
        The perturbed ω: a nominal repeated group (``groups``) is rotated onto the nominal basis only where
        its matches are repeated too.
    groups : list of tuples of int
        Repeated groups (0-based, among the first n) of the nominal modes
        (:meth:`cmsoc.modal.Modes.repeated_groups`).

    Returns
    -------
    ModeMatch
    """
    n, w = phi.shape[1], psi.shape[1]
    if w < n:
        raise ValueError(f"{w} perturbed modes cannot match {n} nominal modes")
    matrix = mac_matrix(phi, psi, mass)
    rows, cols = linear_sum_assignment(matrix, maximize=True)
    order = cols[np.argsort(rows)]
    shapes = psi[:, order].copy()
    cross = np.einsum("ij,ij->j", phi, np.asarray(mass @ shapes))
    sign = np.where(cross < 0, -1.0, 1.0)
    shapes *= sign
    for g in groups:
        g = [i for i in g if i < n]
        if len(g) < 2 or omega_psi is None:
            continue
        w_g = omega_psi[order[g]]
        if np.ptp(w_g) > REPEATED_RTOL * max(float(np.max(np.abs(w_g))), np.finfo(float).tiny):
            continue                                   # the perturbation split the group: its shapes are unique
        U, _, Vt = np.linalg.svd(shapes[:, g].T @ np.asarray(mass @ phi[:, g]))
        shapes[:, g] = shapes[:, g] @ (U @ Vt)
    mac = np.diag(mac_matrix(phi, shapes, mass)).copy()
    return ModeMatch(order=order, sign=sign, mac=mac, shapes=shapes, matrix=matrix)
