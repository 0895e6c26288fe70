"""Space Euler–Bernoulli frame element: axial, two bending planes, St-Venant torsion.

Local DOFs per element: [u1 v1 w1 θx1 θy1 θz1, u2 ... θz2].  Local x runs
from node a to node b; the section orientation vector ``v`` lies in the local
x–y plane (local z = x × v, y = z × x).  Bending of v (local x–y plane) uses
Iz, bending of w (x–z plane) uses Iy, torsion GJ.  Consistent mass with
torsional inertia ρ·Ip·L/6·[2 1; 1 2], Ip = Iy + Iz.

Default orientation when none is given: global z, or global x for elements
(nearly) parallel to z.  It only matters for sections with Iy ≠ Iz.
"""

from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..tolerances import GEOMETRY_RTOL
from .section import Section

from .frame2d import BAR_K, BAR_M, bending_blocks, put, rotate

NODE_DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")
TRANSLATIONAL = (True, True, True, False, False, False)

# In the x–z plane θy = -dw/dx, so the couplings between w and θy change sign.
_FLIP = np.array([[1, -1, 1, -1], [-1, 1, -1, 1], [1, -1, 1, -1], [-1, 1, -1, 1]], float)


def local_axes(xa: np.ndarray, xb: np.ndarray, orientation=None, field: str = "orientation"):
    """(n_e, 3, 3) rotations (rows: local x, y, z in global axes) and lengths.

    Raises :class:`InputError` (``field``) with the element index if ``orientation`` is
    parallel to an element.
    """
    d = xb - xa
    L = np.linalg.norm(d, axis=1)
    ex = d / L[:, None]
    n = len(L)
    if orientation is None:
        v = np.tile([0.0, 0.0, 1.0], (n, 1))
        v[np.abs(ex[:, 2]) > 0.999] = [1.0, 0.0, 0.0]
    else:
        v = np.broadcast_to(np.asarray(orientation, float), (n, 3)).copy()
    ez = np.cross(ex, v)
    nz = np.linalg.norm(ez, axis=1)
    bad = np.flatnonzero(nz <= GEOMETRY_RTOL * np.linalg.norm(v, axis=1))
    if bad.size:
        raise InputError(field, f"the orientation vector is parallel to element {int(bad[0])}")
    ez /= nz[:, None]
    ey = np.cross(ez, ex)
    return np.stack([ex, ey, ez], axis=1), L


def element_matrices(xa, xb, section: Section, field: str = "orientation"):
    """Global stiffness and mass of n_e elements of one section, each (n_e, 12, 12).

    Raises :class:`InputError` (naming ``field``) when the section's orientation
    vector is parallel to an element.
    """
    lam, L = local_axes(xa, xb, section.orientation, field)
    n = len(L)
    E, G, A, Iy, Iz, J, rho = (np.broadcast_to(np.asarray(v, float), (n,)) for v in
                               (section.E, section.G, section.area, section.Iy, section.Iz, section.J, section.density))
    mass = rho * A * L
    k = np.zeros((n, 12, 12))
    m = np.zeros((n, 12, 12))
    put(k, [0, 6], (E * A / L)[:, None, None] * BAR_K)
    put(m, [0, 6], mass[:, None, None] * BAR_M)
    put(k, [3, 9], (G * J / L)[:, None, None] * BAR_K)
    put(m, [3, 9], (rho * (Iy + Iz) * L)[:, None, None] * BAR_M)
    kz, mz = bending_blocks(L, E * Iz, mass)
    put(k, [1, 5, 7, 11], kz)
    put(m, [1, 5, 7, 11], mz)
    ky, my = bending_blocks(L, E * Iy, mass)
    put(k, [2, 4, 8, 10], ky * _FLIP)
    put(m, [2, 4, 8, 10], my * _FLIP)
    R = np.zeros((n, 12, 12))
    for o in range(0, 12, 3):
        R[:, o:o + 3, o:o + 3] = lam
    return rotate(k, R), rotate(m, R)
