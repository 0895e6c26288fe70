"""Element matrices of the Nastran line and scalar elements cmsoc builds (vectorised over elements).

Every function takes stacks of elements of one kind and returns stacks of matrices in the **basic**
system over the grid DOFs ``[ux uy uz rx ry rz]`` of end A then end B (12 × 12), ready for
:func:`cmsoc.model.base.assemble`.

Local element system (Nastran QRG, CBAR/CBEAM): x from end A to end B (the grid points plus their
offsets), the orientation vector v in the x–y plane ("plane 1"), z = x × v, y = z × x.  Plane 1 bends
with I1 (displacement v, rotation θz) and shears with K1·A·G; plane 2 (x–z, w, θy) with I2 and K2·A·G.

Stiffness (CBAR, CBAR-like CBEAM), by flexibility: the tip flexibility of the cantilever clamped at
end A (local),

    f_u = ∫ dx / EA,   f_θx = ∫ dx / GJ,
    plane 1: [[∫(L−x)²/EI1 + ∫1/(K1 A G),  ∫(L−x)/EI1], [·, ∫1/EI1]]   (v, θz)
    plane 2: as plane 1 with I2, K2 and the off-diagonal negated (θy = −dw/dx),

gives K_BB = f⁻¹, and with D the rigid transfer u_B = D u_A (D = [[I, −[r×]], [0, I]], r = (L, 0, 0))

    K = [[Dᵀ K_BB D, −Dᵀ K_BB], [−K_BB D, K_BB]].

For a uniform section this is the two-node Timoshenko element (φ = 12 EI/(K A G L²)),
EI/((1+φ)L³)·[[12, 6L, −12, 6L], [6L, (4+φ)L², −6L, (2−φ)L²], ...], exactly; a shear factor of 0 (or
pyNastran's blank PBAR value 1e8, Nastran's "infinite") leaves shear flexibility out (QRG PBAR remark
on K1/K2; PBEAM: K = 0.0 means no shear flexibility).  For a tapered CBEAM the integrals are evaluated
by Gauss–Legendre quadrature over the property variation given by the caller.

Pin flags (PA, PB: released local DOFs at the element ends, i.e. after the offsets) are condensed
statically, K' = K_kk − K_kr K_rr⁺ K_rk, the released rows and columns zero; K_rr⁺ is the pseudo-inverse,
so a component released at both ends (PA = PB = 4) leaves the element without that stiffness instead of
failing.  Offsets WA, WB (basic) are rigid: u_end = u_grid + θ_grid × w.

Mass (the conventions found against the f06 tables, see ``reference/notes.md`` "Fourth-wave leads"):

* lumped (default, PARAM COUPMASS ≤ 0): (ρA + NSM)·L/2 on the three translations of each end;
  CBEAM also ρ·(I1 + I2)·L/2 of torsional inertia (about the element axis) at each end — the polar
  moment; the f06 decks' CBEAMs are ROD/TUBE sections, where J = I1 + I2, so the f06 does not tell
  the polar moment from J.  No mass on the other rotations.
* coupled (COUPMASS 1), CBAR: axial (ρA + NSM)·L·[[5/12, 1/12], [1/12, 5/12]]; bending in both planes
  the cubic consistent (ρA + NSM)·L/420·[[156, 22L, 54, −13L], ...] without rotary inertia; no
  torsional inertia.  CBEAM coupled (not checked against an f06): the same plus torsion
  ρ(I1 + I2)L/6·[[2, 1], [1, 2]]; it differs from the textbook consistent mass (cmsoc's frame3d)
  in the axial block only, by ρAL/12·[[1, −1], [−1, 1]].
* rods (CROD, CONROD, CTUBE): lumped (ρA + NSM)·L/2 on every translation of each end; coupled
  (ρA + NSM)·L/6·[[2, 1], [1, 2]] on every translation.  Stiffness EA/L (axial), GJ/L (torsion).

Mass is put at the element ends (after the offsets) and carried to the grids by the same rigid
offset transform.
"""

from __future__ import annotations

import numpy as np

from .frame2d import BEND_M, BEND_POWERS, put

# Gauss–Legendre points for the flexibility integrals (exact for uniform sections with 2; tapered
# sections: the integrand 1/EI(x) is rational, 12 points give ~1e-14 relative on the shared decks' tapers).
GAUSS_POINTS = 3
# Eigenvalues of the released block K_rr below this fraction of its largest are zero (a mechanism inside the
# element, condense_pins): rounding leaves ~1e-16; a genuine stiffness ratio (GJ/L against EA/L of a wire) is
# above 1e-8.
PIN_SINGULAR_RTOL = 1e-10
# pyNastran's value for a blank PBAR K1/K2 (Nastran: infinite shear stiffness).
PYNASTRAN_BLANK_SHEAR = 1.0e8
# Coupled axial mass of the CBAR (NX, matched to pyyeti_full's f06): mean of lumped and consistent.
CBAR_AXIAL_MASS = np.array([[5.0, 1.0], [1.0, 5.0]]) / 12.0
_FLIP = np.array([[1, -1, 1, -1], [-1, 1, -1, 1], [1, -1, 1, -1], [-1, 1, -1, 1]], float)
_PLANE1 = [1, 5, 7, 11]      # v1 θz1 v2 θz2
_PLANE2 = [2, 4, 8, 10]      # w1 θy1 w2 θy2


def skew(r: np.ndarray) -> np.ndarray:
    """(n, 3, 3) cross-product matrices, skew(r) @ a = r × a."""
    r = np.asarray(r, float)
    z = np.zeros(r.shape[:-1])
    return np.stack([np.stack([z, -r[..., 2], r[..., 1]], -1),
                     np.stack([r[..., 2], z, -r[..., 0]], -1),
                     np.stack([-r[..., 1], r[..., 0], z], -1)], -2)


def line_axes(xa: np.ndarray, xb: np.ndarray, v: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(n, 3, 3) rotations Λ (rows: local x, y, z in basic), lengths L, and |x × v| / |v| (0: v ∥ x)."""
    d = xb - xa
    L = np.linalg.norm(d, axis=1)
    ex = d / L[:, None]
    ez = np.cross(ex, v)
    nz = np.linalg.norm(ez, axis=1)
    ok = nz / np.maximum(np.linalg.norm(v, axis=1), 1e-300)
    ez = ez / np.maximum(nz, 1e-300)[:, None]
    ey = np.cross(ez, ex)
    return np.stack([ex, ey, ez], axis=1), L, ok


def rigid_offset(w: np.ndarray) -> np.ndarray:
    """(n, 6, 6) transform of a rigid offset w: [u; θ]_end = [[I, −[w×]], [0, I]] [u; θ]_grid."""
    n = len(w)
    G = np.tile(np.eye(6), (n, 1, 1))
    G[:, 0:3, 3:6] = -skew(w)
    return G


def end_transform(lam: np.ndarray, wa: np.ndarray, wb: np.ndarray) -> np.ndarray:
    """(n, 12, 12) local element-end DOFs from basic grid DOFs: blockdiag(Λ)·blockdiag(G_A, G_B)."""
    n = len(lam)
    R = np.zeros((n, 12, 12))
    for o in range(0, 12, 3):
        R[:, o:o + 3, o:o + 3] = lam
    G = np.zeros((n, 12, 12))
    G[:, :6, :6] = rigid_offset(wa)
    G[:, 6:, 6:] = rigid_offset(wb)
    return R @ G


def gauss(n: int = GAUSS_POINTS) -> tuple[np.ndarray, np.ndarray]:
    """Points ξ in [0, 1] and weights (summing to 1)."""
    x, w = np.polynomial.legendre.leggauss(n)
    return (x + 1) / 2, w / 2


def flexibility_stiffness(L: np.ndarray, xi: np.ndarray, wts: np.ndarray, EA, GJ, EI1, EI2, GA1, GA2) -> np.ndarray:
    """(n, 12, 12) local stiffness from the cantilever flexibility (module docstring).

    ``EA`` ... ``GA2`` are (n, q) values at the quadrature points ``xi`` (q,); GA1, GA2 = K·A·G, with
    ``np.inf`` for no shear flexibility.
    """
    n = len(L)
    s = (1.0 - xi)[None, :] * L[:, None]                                               # L − x
    integ = lambda f: (f * wts[None, :]).sum(axis=1) * L                               # noqa: E731
    # A part without stiffness (EA, GJ or EI zero anywhere: pt145's I2 = 0) has no stiffness at all:
    # its flexibility block is set to 1 and its rows of K_BB to 0.
    parts = (([0], EA), ([3], GJ), ([1, 5], EI1), ([2, 4], EI2))
    absent = {tuple(d): np.any(np.asarray(v) == 0, axis=1) for d, v in parts}
    inv = lambda a: np.where(np.isinf(a) | (a == 0), 0.0, 1.0 / np.where(a == 0, 1.0, a))   # noqa: E731
    f = np.zeros((n, 6, 6))
    f[:, 0, 0] = integ(inv(EA))
    f[:, 3, 3] = integ(inv(GJ))
    for (a, b), EI, GA, sign in (((1, 5), EI1, GA1, 1.0), ((2, 4), EI2, GA2, -1.0)):
        f[:, a, a] = integ(s**2 * inv(EI)) + integ(inv(GA))
        f[:, a, b] = f[:, b, a] = sign * integ(s * inv(EI))
        f[:, b, b] = integ(inv(EI))
    for dofs, off in absent.items():
        for e in np.flatnonzero(off):
            f[e][np.ix_(dofs, dofs)] = np.eye(len(dofs))
    kbb = np.linalg.inv(f)
    for dofs, off in absent.items():
        for e in np.flatnonzero(off):
            kbb[e][dofs, :] = 0.0
            kbb[e][:, dofs] = 0.0
    D = np.tile(np.eye(6), (n, 1, 1))
    D[:, 0:3, 3:6] = -skew(np.stack([L, 0 * L, 0 * L], axis=1))
    k = np.zeros((n, 12, 12))
    k[:, :6, :6] = np.swapaxes(D, 1, 2) @ kbb @ D
    k[:, :6, 6:] = -np.swapaxes(D, 1, 2) @ kbb
    k[:, 6:, :6] = -kbb @ D
    k[:, 6:, 6:] = kbb
    return 0.5 * (k + np.swapaxes(k, 1, 2))


def condense_pins(k: np.ndarray, released: np.ndarray) -> np.ndarray:
    """Static condensation of released local DOFs: ``released`` (n, 12) bool (PA, PB flags).

    K_rr may be singular: the same axial or torsional component released at both ends (PA = PB = 4), or a
    released DOF of a part without stiffness (I2 = 0).  The released DOFs then take the motion of least
    energy, K' = K_kk − K_kr K_rr⁺ K_rk (pseudo-inverse; exact for the positive semi-definite K): the
    element has no stiffness in that combination (PA = PB = 4: no torsion)."""
    out = k.copy()
    for e in np.flatnonzero(released.any(axis=1)):
        r = np.flatnonzero(released[e])
        c = np.flatnonzero(~released[e])
        w, q = np.linalg.eigh(k[e][np.ix_(r, r)])
        keep = w > PIN_SINGULAR_RTOL * max(float(np.abs(w).max()), 1e-300)
        krr_pinv = (q[:, keep] / w[keep]) @ q[:, keep].T
        kk = k[e][np.ix_(c, c)] - k[e][np.ix_(c, r)] @ krr_pinv @ k[e][np.ix_(r, c)]
        kk = 0.5 * (kk + kk.T)
        out[e] = 0.0
        out[e][np.ix_(c, c)] = kk
    return out


def bar_mass_local(L: np.ndarray, m_a: np.ndarray, m_b: np.ndarray, torsion_a: np.ndarray, torsion_b: np.ndarray,
                   coupled: bool, mpl: np.ndarray | None = None, jpl: np.ndarray | None = None) -> np.ndarray:
    """(n, 12, 12) local mass of CBAR/CBEAM.

    Lumped: ``m_a``, ``m_b`` on the translations of each end, ``torsion_a``/``torsion_b`` on θx
    (CBEAM: ρJL/2, CBAR: 0).  Coupled: ``mpl`` the mass per length (ρA + NSM), ``jpl`` ρJ per length
    (None: no torsional inertia, the CBAR); see the module docstring.
    """
    n = len(L)
    m = np.zeros((n, 12, 12))
    if not coupled:
        for o, ma, ta in ((0, m_a, torsion_a), (6, m_b, torsion_b)):
            for i in range(3):
                m[:, o + i, o + i] = ma
            m[:, o + 3, o + 3] = ta
        return m
    mass = mpl * L
    put(m, [0, 6], mass[:, None, None] * CBAR_AXIAL_MASS)
    lp = L[:, None, None] ** BEND_POWERS[None]
    mb = (mass / 420)[:, None, None] * BEND_M * lp
    put(m, _PLANE1, mb)
    put(m, _PLANE2, mb * _FLIP)
    if jpl is not None:
        put(m, [3, 9], (jpl * L)[:, None, None] * np.array([[2.0, 1.0], [1.0, 2.0]]) / 6)
    return m


def to_basic(a_local: np.ndarray, Tr: np.ndarray) -> np.ndarray:
    """Trᵀ a Tr for stacks (local end DOFs -> basic grid DOFs)."""
    return np.swapaxes(Tr, 1, 2) @ a_local @ Tr


def rod_matrices(xa: np.ndarray, xb: np.ndarray, EA: np.ndarray, GJ: np.ndarray, mpl: np.ndarray,
                 coupled: bool) -> tuple[np.ndarray, np.ndarray]:
    """(n, 12, 12) basic stiffness and mass of rods (CROD, CONROD, CTUBE): EA/L along the axis e,
    GJ/L about it; lumped mass mpl·L/2 (coupled mpl·L/6·[[2, 1], [1, 2]]) on every translation."""
    d = xb - xa
    L = np.linalg.norm(d, axis=1)
    e = d / L[:, None]
    ee = e[:, :, None] * e[:, None, :]
    k = np.zeros((len(L), 12, 12))
    m = np.zeros_like(k)
    pair = np.array([[1.0, -1.0], [-1.0, 1.0]])
    for a in range(2):
        for b in range(2):
            k[:, 6 * a:6 * a + 3, 6 * b:6 * b + 3] = (EA / L)[:, None, None] * pair[a, b] * ee
            k[:, 6 * a + 3:6 * a + 6, 6 * b + 3:6 * b + 6] = (GJ / L)[:, None, None] * pair[a, b] * ee
    mw = np.array([[2.0, 1.0], [1.0, 2.0]]) / 6 if coupled else np.eye(2) / 2
    for a in range(2):
        for b in range(2):
            m[:, 6 * a:6 * a + 3, 6 * b:6 * b + 3] = (mpl * L * mw[a, b])[:, None, None] * np.eye(3)
    return k, m
