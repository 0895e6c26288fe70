"""Plane Euler–Bernoulli frame element with axial stiffness (ANSYS BEAM3).

Local DOFs per element: [u1, v1, θ1, u2, v2, θ2]; consistent mass (axial
ρAL/6·[2 1; 1 2], bending ρAL/420·[...]); no shear deformation and no rotary
inertia, as BEAM3 without SHEARZ.  The bending blocks defined here are shared
with :mod:`cmsoc.model.frame3d`.
"""

from __future__ import annotations

import numpy as np

from .section import Section

NODE_DOFS = ("ux", "uy", "rz")
TRANSLATIONAL = (True, True, False)

# Hermite cubic bending blocks for (v1, θ1, v2, θ2), as coefficients of the
# powers of L in BEND_POWERS: K = EI/L³·(BEND_K·L^p), M = ρAL/420·(BEND_M·L^p).
BEND_K = np.array([[12, 6, -12, 6], [6, 4, -6, 2], [-12, -6, 12, -6], [6, 2, -6, 4]], float)
BEND_M = np.array([[156, 22, 54, -13], [22, 4, 13, -3], [54, 13, 156, -22], [-13, -3, -22, 4]], float)
BEND_POWERS = np.array([[0, 1, 0, 1], [1, 2, 1, 2], [0, 1, 0, 1], [1, 2, 1, 2]])
BAR_K = np.array([[1, -1], [-1, 1]], float)
BAR_M = np.array([[2, 1], [1, 2]], float) / 6


def put(a: np.ndarray, idx: list[int], block: np.ndarray) -> None:
    """a[:, idx, idx] += block for a stack of element matrices."""
    i, j = np.ix_(idx, idx)
    a[:, i, j] += block


def rotate(a: np.ndarray, R: np.ndarray) -> np.ndarray:
    """Rᵀ a R for stacks of matrices (local -> global)."""
    return np.einsum("eji,ejk,ekl->eil", R, a, R)


def bending_blocks(L: np.ndarray, EI: np.ndarray, mass: np.ndarray):
    lp = L[:, None, None] ** BEND_POWERS[None]
    return (EI / L**3)[:, None, None] * BEND_K * lp, (mass / 420)[:, None, None] * BEND_M * lp


def element_matrices(xa: np.ndarray, xb: np.ndarray, section: Section):
    """Global stiffness and mass of n_e elements of one section, each (n_e, 6, 6).

    ``xa``, ``xb``: (n_e, 2) end coordinates; the section's E, area, Iz and
    density apply to every element.
    """
    d = xb - xa
    L = np.linalg.norm(d, axis=1)
    n = len(L)
    E, A, I, rho = (np.broadcast_to(np.asarray(v, float), (n,))
                    for v in (section.E, section.area, section.Iz, section.density))
    c, s = d[:, 0] / L, d[:, 1] / L
    mass = rho * A * L
    k = np.zeros((n, 6, 6))
    m = np.zeros((n, 6, 6))
    put(k, [0, 3], (E * A / L)[:, None, None] * BAR_K)
    put(m, [0, 3], mass[:, None, None] * BAR_M)
    kb, mb = bending_blocks(L, E * I, mass)
    put(k, [1, 2, 4, 5], kb)
    put(m, [1, 2, 4, 5], mb)
    R = np.zeros((n, 6, 6))
    for o in (0, 3):
        R[:, o, o] = R[:, o + 1, o + 1] = c
        R[:, o, o + 1], R[:, o + 1, o] = s, -s
        R[:, o + 2, o + 2] = 1.0
    return rotate(k, R), rotate(m, R)
