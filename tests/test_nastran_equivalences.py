"""Nastran features cmsoc builds that no public f06 exercises, each checked against an independent second
route to the same answer (model/nastran.py, model/nastran_elements.py).

Every deck is written here into tmp_path.  The routes are exact equivalences, so the tolerances are set
by rounding only:

* ``EXACT`` (1e-12, relative to the largest entry): two matrices over the same DOFs whose entries come
  from the same numbers by different code paths (sums and products of O(1) factors: ~1e-16 each).
* ``OMEGA`` (1e-10, per mode, relative): ω² from two models of the same structure in different DOF bases or
  with different constraint mechanisms.  A dense symmetric eigensolver is backward stable: the error of a
  mode is ~ε·‖K‖/‖M‖ relative to that mode's ω², here at most ~1e-12 (the spread of the decks' ω² is below
  1e4); 1e-10 leaves two orders of margin and is still far below any modelling difference (a wrong sign,
  a transposed axis or a misplaced offset moves ω² by 1e-3 or more).
* Hand closed forms (pinned beams, spring–mass systems): the same 1e-10.

What is Nastran's convention and what cmsoc assumes without an f06 is stated at each test and in the
module docstring of :mod:`cmsoc.model.nastran`.
"""

from __future__ import annotations

import numpy as np
import pytest

from helpers import dense_omega2

from cmsoc.model import frame3d, nastran
from cmsoc.model.frame import PointMass, Support, Tie, build_frame
from cmsoc.model.nastran import build_nastran
from cmsoc.model.section import Section

EXACT = 1e-12
OMEGA = 1e-10

E, NU, RHO = 7.0e10, 0.3, 2700.0
G = E / (2 * (1 + NU))
A_, I1_, I2_, J_ = 1.0e-3, 2.0e-7, 5.0e-7, 3.0e-7
GRIDS = {1: (0.0, 0.0, 0.0), 2: (1.0, 0.1, 0.0), 3: (1.2, 0.9, 0.35), 4: (1.9, 1.2, 1.0), 5: (0.5, 1.3, 0.8)}
BARS = {1: (1, 2), 2: (2, 3), 3: (3, 4), 4: (4, 5), 5: (5, 2)}
V = np.array([0.3, 0.2, 1.0])              # every bar's orientation vector (basic)
# CONM2 on grids 3, 4, 5: mass, inertia I11 I21 I22 I31 I32 I33 (Nastran's fields)
CONM2 = {3: (2.0, (0.02, 0.004, 0.03, -0.003, 0.002, 0.025)), 4: (3.0, (0.05, 0.0, 0.04, 0.0, 0.0, 0.06)),
         5: (1.5, (0.01, 0.0, 0.01, 0.0, 0.0, 0.01))}


# -- writing decks ----------------------------------------------------------------------------------
def _f(x) -> str:
    if x is None:
        return ""
    if isinstance(x, (int, np.integer)):
        return str(int(x))
    if isinstance(x, str):
        return x
    return repr(float(x))


def card(name: str, *fields) -> str:
    """A free-field card: 8 fields on the first line, 8 per continuation line."""
    vals = [_f(v) for v in fields]
    lines = [",".join([name] + vals[:8])]
    for k in range(8, len(vals), 8):
        lines.append(",".join([""] + vals[k:k + 8]))
    return "\n".join(lines)


def build(tmp_path, cards, name: str = "deck", case: str = ""):
    path = tmp_path / f"{name}.bdf"
    path.write_text("\n".join(["SOL 103", "CEND", *([case] if case else []), "BEGIN BULK", *cards, "ENDDATA"]) + "\n",
                    encoding="utf-8")
    return build_nastran(path)


def cord2(kind: str, cid: int, a, b, c, rid: int = 0) -> str:
    return card(f"CORD2{kind}", cid, rid, *a, *b, *c)


def axes_from_points(a, b, c) -> np.ndarray:
    """Columns x, y, z of a CORD2x defined by points A (origin), B (on z), C (in the x–z plane), QRG CORD2R."""
    a, b, c = (np.asarray(p, float) for p in (a, b, c))
    z = (b - a) / np.linalg.norm(b - a)
    x = (c - a) - ((c - a) @ z) * z
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def local_axes(kind: str, origin, axes, p) -> np.ndarray:
    """Displacement axes (columns, basic) at basic point p: QRG CORD2C (r, θ, z), CORD2S (r, θ, φ), θ of a
    sphere from its z axis, φ about z from x."""
    q = axes.T @ (np.asarray(p, float) - origin)
    if kind == "R":
        return axes
    phi = np.arctan2(q[1], q[0])
    if kind == "C":
        loc = [[np.cos(phi), np.sin(phi), 0.0], [-np.sin(phi), np.cos(phi), 0.0], [0.0, 0.0, 1.0]]
    else:
        th = np.arccos(q[2] / np.linalg.norm(q))
        loc = [[np.sin(th) * np.cos(phi), np.sin(th) * np.sin(phi), np.cos(th)],
               [np.cos(th) * np.cos(phi), np.cos(th) * np.sin(phi), -np.sin(th)],
               [-np.sin(phi), np.cos(phi), 0.0]]
    return axes @ np.array(loc).T


def to_local_coords(kind: str, origin, axes, p) -> tuple[float, float, float]:
    """Basic point p as (x, y, z), (r, θ°, z) or (r, θ°, φ°) of a system (GRID CP)."""
    q = axes.T @ (np.asarray(p, float) - origin)
    if kind == "R":
        return tuple(q)
    r = np.hypot(q[0], q[1])
    phi = np.degrees(np.arctan2(q[1], q[0]))
    if kind == "C":
        return r, phi, q[2]
    rho = np.linalg.norm(q)
    return rho, np.degrees(np.arccos(q[2] / rho)), phi


def grid(gid, xyz, cp=0, cd=0) -> str:
    return card("GRID", gid, cp or None, *(float(x) for x in xyz), cd or None)


def cbar(eid, pid, ga, gb, x=V, offt=None, pa=None, pb=None, wa=None, wb=None, g0=None, kind="CBAR") -> str:
    head = [eid, pid, ga, gb] + ([g0, None, None] if g0 is not None else [float(c) for c in x]) + [offt]
    if pa is None and pb is None and wa is None and wb is None:
        return card(kind, *head)
    wa = (None,) * 3 if wa is None else wa
    wb = (None,) * 3 if wb is None else wb
    return card(kind, *head, pa, pb, *wa, *wb)


def props(rho=RHO, pid=1, mid=1, kind="PBAR") -> list[str]:
    prop = card("PBAR", pid, mid, A_, I1_, I2_, J_) if kind == "PBAR" else \
        card("PBEAM", pid, mid, A_, I1_, I2_, 0.0, J_)
    return [prop, card("MAT1", mid, E, G, NU, rho)]


def conm2(eid, g, m, inertia, cid=None, x=(None, None, None)) -> str:
    return card("CONM2", eid, g, cid, float(m), *(None if c is None else float(c) for c in x), None,
                *(float(i) for i in inertia))


def frame(cd=None, x_in_cd=True, bars=None, rho=RHO, extra=(), spc="SPC1,1,123456,1", masses=True) -> list[str]:
    """The space frame of the module (5 grids, 5 CBARs, CONM2 on 3–5, grid 1 clamped).  ``cd``: grid ->
    (cid, axes at the grid in basic); the orientation X is then written in grid A's CD (``x_in_cd``), or
    in basic with OFFT BGG."""
    cd = cd or {}
    cards = [grid(g, xyz, cd=cd.get(g, (0, None))[0]) for g, xyz in GRIDS.items()]
    for eid, (a, b) in (bars or BARS).items():
        if a in cd and x_in_cd:
            cards.append(cbar(eid, 1, a, b, cd[a][1].T @ V))
        elif a in cd:
            cards.append(cbar(eid, 1, a, b, V, offt="BGG"))
        else:
            cards.append(cbar(eid, 1, a, b))
    if masses:
        cards += [conm2(100 + g, g, m, inertia) for g, (m, inertia) in CONM2.items()]
    return cards + props(rho) + ([spc] if spc else []) + list(extra)


omega2 = dense_omega2


def assert_same_omega(a, b, rtol=OMEGA):
    wa, wb = omega2(a), omega2(b)
    assert wa.shape == wb.shape
    np.testing.assert_allclose(wa, wb, rtol=rtol, atol=0)


def assert_same_matrices(a, b, tol=EXACT):
    np.testing.assert_array_equal(a.dof_owner, b.dof_owner)
    for x, y in ((a.stiffness, b.stiffness), (a.mass, b.mass)):
        x, y = x.toarray(), y.toarray()
        assert np.abs(x - y).max() <= tol * np.abs(y).max(), np.abs(x - y).max() / np.abs(y).max()


# Coordinate systems used as CD / CP / CID (origins off the grids, general orientations)
SYS = {
    10: ("R", (0.3, -0.2, 0.1), (0.5, 0.4, 1.1), (1.4, -0.1, 0.3)),
    11: ("C", (0.2, 0.3, -0.4), (0.1, 0.9, 0.5), (1.3, 0.2, -0.2)),
    12: ("S", (-0.5, 0.1, 0.2), (-0.3, 0.4, 1.2), (0.6, 0.0, 0.4)),
}


def sys_cards() -> list[str]:
    return [cord2(kind, cid, a, b, c) for cid, (kind, a, b, c) in SYS.items()]


def sys_axes(cid: int, p) -> np.ndarray:
    kind, a, b, c = SYS[cid]
    return local_axes(kind, np.asarray(a, float), axes_from_points(a, b, c), p)


# -- CD: the displacement system ------------------------------------------------------------------
def test_cd_rectangular_cylindrical_spherical_leave_omega_unchanged(tmp_path):
    """CD only changes the DOF basis of a grid: ω² identical.  The CBAR orientation X is in grid A's CD
    (QRG CBAR, OFFT 'G'), so it is written in CD components (or in basic with OFFT 'BGG'); a wrong CD axis
    turns the bars' planes and moves ω².  The grids' DOF columns of T are the QRG axes at the grid."""
    ref = build(tmp_path, frame(), "basic")
    cd = {2: (10, sys_axes(10, GRIDS[2])), 3: (11, sys_axes(11, GRIDS[3])), 4: (12, sys_axes(12, GRIDS[4])),
          5: (11, sys_axes(11, GRIDS[5]))}
    in_cd = build(tmp_path, frame(cd) + sys_cards(), "cd")
    offt_b = build(tmp_path, frame(cd, x_in_cd=False) + sys_cards(), "offt_b")
    assert_same_omega(in_cd, ref)
    assert_same_omega(offt_b, ref)
    T = in_cd.transform.toarray()
    labels = in_cd.full_dof_labels
    for g, (_, axes) in cd.items():
        for k, name in enumerate(("ux", "uy", "uz")):
            col = [j for j, o in enumerate(in_cd.dof_owner) if labels[o] == f"{g}.{name}"]
            assert len(col) == 1
            rows = [labels.index(f"{g}.{d}") for d in ("ux", "uy", "uz")]
            np.testing.assert_allclose(T[rows, col[0]], axes[:, k], atol=1e-14)
    # the test can fail: X taken in basic while the grid has a CD (OFFT GGG) turns the bars
    wrong = build(tmp_path, [c if not c.startswith("CBAR,2,") else cbar(2, 1, 2, 3, V) for c in frame(cd)] + sys_cards(),
                  "wrong")
    assert np.max(np.abs(omega2(wrong) / omega2(ref) - 1)) > 1e-4


def test_spc_in_a_cd_system(tmp_path):
    """An SPC acts on the grid's CD components (QRG SPC/SPC1, GRID CD).  Exact cases at grid 4: a CORD2R
    whose x is basic y (SPC 14 ≡ basic SPC 25); a CORD2C (axes parallel to basic) in which grid 4 is at
    θ = 90° (r = y, θ = −x: SPC 125 ≡ basic 124); a CORD2S in which grid 4 is on the equator at φ = 90°
    (r = y, θ = −z, φ = −x: SPC 12 ≡ basic 23).  General cases: a CORD2C / CORD2S at a general point vs
    a CORD2R built by hand on the (r, θ, z) / (r, θ, φ) axes at that grid: identical ω²."""
    g4 = np.array(GRIDS[4])
    sysr = card("CORD2R", 20, 0, *g4, *(g4 + [0, 0, 1]), *(g4 + [0, 1, 0]))       # x = basic y, z = basic z
    sysc = card("CORD2C", 21, 0, g4[0], 0.0, g4[2], g4[0], 0.0, g4[2] + 1, g4[0] + 1, 0.0, g4[2])   # grid at θ = 90°
    syss = card("CORD2S", 22, 0, g4[0], 0.0, g4[2], g4[0], 0.0, g4[2] + 1, g4[0] + 1, 0.0, g4[2])   # equator, φ = 90°

    def with_spc(cd, comps, extra=()):
        return frame({4: (cd, None)}, x_in_cd=False, extra=[f"SPC1,1,{comps},4", *extra])

    for cd, sysc_, comps, basic in ((20, sysr, "14", "25"), (21, sysc, "125", "124"), (22, syss, "12", "23")):
        local = build(tmp_path, with_spc(cd, comps, [sysc_]), f"cd{cd}")
        ref = build(tmp_path, frame(extra=[f"SPC1,1,{basic},4"]), f"basic{cd}")
        assert_same_omega(local, ref)
    # general point: cylindrical vs the rectangular system of its axes there
    ax = sys_axes(11, GRIDS[4])
    rect_c = card("CORD2R", 30, 0, *g4, *(g4 + ax[:, 2]), *(g4 + ax[:, 0]))
    cyl = build(tmp_path, with_spc(11, "16", sys_cards()), "cyl")
    rec = build(tmp_path, with_spc(30, "16", [rect_c]), "rect")
    assert_same_omega(cyl, rec)
    # spherical likewise
    ax = sys_axes(12, GRIDS[4])
    rect = card("CORD2R", 31, 0, *g4, *(g4 + ax[:, 2]), *(g4 + ax[:, 0]))
    assert_same_omega(build(tmp_path, with_spc(12, "25", sys_cards()), "sph"),
                      build(tmp_path, with_spc(31, "25", [rect]), "rect_s"))
    # can fail: the constraint on another component
    assert np.max(np.abs(omega2(cyl) / omega2(build(tmp_path, with_spc(30, "26", [rect_c]), "other")) - 1)) > 1e-4


# -- CP: grids located in a local system ----------------------------------------------------------
def test_cp_cylindrical_spherical_and_nested_give_the_basic_matrices(tmp_path):
    """Grids given as (r, θ, z) of a CORD2C, (r, θ, φ) of a CORD2S and (x, y, z) of a CORD2R defined in
    the CORD2C (RID 11) vs the same grids in basic: CP only locates the grid, CD stays basic, so M and K
    are equal entry by entry."""
    ref = build(tmp_path, frame(), "basic")
    rid_sys = card("CORD2R", 13, 11, 0.2, 10.0, 0.1, 0.3, 40.0, 1.0, 1.1, 5.0, 0.2)   # points in (r, θ°, z) of 11
    kind, a, b, c = SYS[11]
    o11, ax11 = np.asarray(a, float), axes_from_points(a, b, c)

    def cyl_to_basic(p):                           # (r, θ°, z) of system 11 -> basic
        r, t, z = p
        return o11 + ax11 @ np.array([r * np.cos(np.radians(t)), r * np.sin(np.radians(t)), z])

    o13 = cyl_to_basic((0.2, 10.0, 0.1))
    ax13 = axes_from_points(o13, cyl_to_basic((0.3, 40.0, 1.0)), cyl_to_basic((1.1, 5.0, 0.2)))
    where = {2: (11, "C", o11, ax11), 3: (12, "S", np.asarray(SYS[12][1], float), axes_from_points(*SYS[12][1:])),
             4: (13, "R", o13, ax13), 5: (11, "C", o11, ax11)}
    cards = []
    for cc in frame():
        gid = int(cc.split(",")[1]) if cc.startswith("GRID,") else None
        if gid in where:
            cp, kind, o, ax = where[gid]
            cards.append(grid(gid, to_local_coords(kind, o, ax, GRIDS[gid]), cp=cp))
        else:
            cards.append(cc)
    local = build(tmp_path, cards + sys_cards() + [rid_sys], "cp")
    assert_same_matrices(local, ref)
    np.testing.assert_allclose(local.mesh.coords, ref.mesh.coords, atol=1e-14)


# -- CBAR orientation -----------------------------------------------------------------------------
def test_g0_equals_x_towards_g0(tmp_path):
    """G0: v from GA to G0 in basic (QRG CBAR), whatever GA's CD; X in GA's CD.  A grid G0 off every element
    (no mass, no stiffness: dropped) vs X = its direction: identical K and M."""
    g0 = np.array(GRIDS[2]) + np.array([0.7, -0.4, 1.3])
    ax = sys_axes(10, GRIDS[2])
    cd = {2: (10, ax)}
    with_x = frame(cd, bars={1: (1, 2), 2: (2, 3), 3: (3, 4), 4: (4, 5)}) + sys_cards() + [grid(9, g0)]
    x_ref = build(tmp_path, with_x + [cbar(5, 1, 2, 5, ax.T @ (g0 - GRIDS[2]))], "x")
    via_g0 = build(tmp_path, with_x + [cbar(5, 1, 2, 5, g0=9)], "g0")
    assert_same_matrices(via_g0, x_ref)
    assert not any(via_g0.full_dof_labels[o].startswith("9.") for o in via_g0.dof_owner)
    other = build(tmp_path, with_x + [cbar(5, 1, 2, 5, V)], "v")          # can fail: another v
    assert np.abs(other.stiffness.toarray() - x_ref.stiffness.toarray()).max() > 1e-4 * abs(x_ref.stiffness).max()


# -- offsets WA/WB --------------------------------------------------------------------------------
WA, WB = np.array([0.05, -0.1, 0.08]), np.array([-0.07, 0.02, 0.1])


def _offset_pair(tmp_path, rho_bar: float, cd=None, pins=(None, None), extra=()):
    """Bar 3 (grids 3–4) with offsets WA, WB vs the bar between new grids 13, 14 at the offset points,
    joined to 3 and 4 by RBE2 123456.  Bar 3 has its own property (density ``rho_bar``)."""
    cd = cd or {}
    others = {k: v for k, v in BARS.items() if k != 3}
    base = frame(cd, bars=others) + sys_cards() + [card("PBAR", 2, 2, A_, I1_, I2_, J_), card("MAT1", 2, E, G, NU, rho_bar), *extra]
    wa = cd[3][1].T @ WA if 3 in cd else WA          # OFFT GGG: offsets in the grid's CD
    wb = cd[4][1].T @ WB if 4 in cd else WB
    xv = cd[3][1].T @ V if 3 in cd else V
    offset = build(tmp_path, base + [cbar(3, 2, 3, 4, xv, pa=pins[0], pb=pins[1], wa=wa, wb=wb)], "offset")
    rigid = build(tmp_path, base + [grid(13, np.add(GRIDS[3], WA)), grid(14, np.add(GRIDS[4], WB)),
                                    cbar(3, 2, 13, 14, V, pa=pins[0], pb=pins[1]),
                                    "RBE2,201,3,123456,13", "RBE2,202,4,123456,14"], "rigid")
    return offset, rigid


def test_offsets_equal_rigid_links_stiffness(tmp_path):
    """The offset transform (element code) vs RBE2s to the offset points (constraint code), the offset bar
    massless so that only stiffness enters: identical ω².  Also with the grids in CD systems (offsets and X
    in CD components) and with a pin flag at the offset end."""
    offset, rigid = _offset_pair(tmp_path, 0.0)
    assert_same_omega(offset, rigid)
    cd = {3: (11, sys_axes(11, GRIDS[3])), 4: (12, sys_axes(12, GRIDS[4]))}
    assert_same_omega(*_offset_pair(tmp_path, 0.0, cd))
    assert_same_omega(*_offset_pair(tmp_path, 0.0, pins=("4", "56")))
    plain = build(tmp_path, frame(), "plain")                          # can fail: offsets matter here
    assert np.max(np.abs(omega2(offset) / omega2(plain) - 1)) > 1e-3


def test_offset_bar_mass_sits_at_the_offset_ends(tmp_path):
    """ASSUMPTION (no f06): the lumped bar mass is put at the element ends (the offset points) and carried
    rigidly to the grids, as the stiffness is (MSC/NX treat offsets as rigid links).  Then the offset bar
    with density equals the bar between the offset points joined by RBE2s, mass included."""
    offset, rigid = _offset_pair(tmp_path, 5 * RHO)
    assert_same_omega(offset, rigid)
    assert_same_omega(*_offset_pair(tmp_path, 5 * RHO, extra=("PARAM,COUPMASS,1",)))      # coupled mass likewise
    assert np.max(np.abs(omega2(offset) / omega2(build(tmp_path, frame(rho=RHO), "p")) - 1)) > 1e-3


def test_offsets_in_the_element_system_refused(tmp_path):
    from cmsoc.errors import InputError

    with pytest.raises(InputError, match="OFFT GOO"):
        build(tmp_path, frame(bars={1: (1, 2)}) + [cbar(7, 1, 2, 3, offt="GOO", wa=WA, wb=WB)], "goo")


# -- pin flags --------------------------------------------------------------------------------------
def test_pin_456_equals_a_hinge_by_rbe2_123(tmp_path):
    """PB = 456 on bar 2 (grids 2–3) vs bar 2 ending on grid 23, coincident with 3, tied to 3 by an RBE2
    of components 123 only (a spherical hinge): identical ω² (the hinge's rotations are massless and
    condensed, as the pin's released DOFs are inside the element)."""
    others = {k: v for k, v in BARS.items() if k != 2}
    pinned = build(tmp_path, frame(bars=others) + [cbar(2, 1, 2, 3, pb="456")], "pin")
    hinge = build(tmp_path, frame(bars=others) + [grid(23, GRIDS[3]), cbar(2, 1, 2, 23), "RBE2,9,3,123,23"], "hinge")
    assert_same_omega(pinned, hinge)
    plain = build(tmp_path, frame(), "plain")
    assert np.max(np.abs(omega2(pinned) / omega2(plain) - 1)) > 1e-3


def test_single_pin_acts_in_the_element_system(tmp_path):
    """PA = 5 on bar 4 (grids 4–5): the rotation about the element's y axis released at end A (pin flags are
    in the element system, QRG CBAR).  Route two: bar 4 starts at grid 24 (coincident with 4) whose CD is a
    CORD2R on the element axes (x along the bar, z = x × v, y = z × x), tied to 4 by an RBE2 of 12346 (all
    but that rotation).  Identical ω²; a pin of 6 instead differs."""
    xa, xb = np.array(GRIDS[4]), np.array(GRIDS[5])
    ex = (xb - xa) / np.linalg.norm(xb - xa)
    ez = np.cross(ex, V)
    ez /= np.linalg.norm(ez)
    ey = np.cross(ez, ex)
    elem = card("CORD2R", 40, 0, *xa, *(xa + ez), *(xa + ex))
    others = {k: v for k, v in BARS.items() if k != 4}
    pinned = build(tmp_path, frame(bars=others) + [cbar(4, 1, 4, 5, pa="5")], "pin")
    via = build(tmp_path, frame(bars=others) + [elem, grid(24, xa, cd=40), cbar(4, 1, 24, 5, np.array([ex, ey, ez]) @ V),
                                                "RBE2,9,4,12346,24"], "via")
    assert_same_omega(pinned, via)
    pin6 = build(tmp_path, frame(bars=others) + [cbar(4, 1, 4, 5, pa="6")], "pin6")
    assert np.max(np.abs(omega2(pin6) / omega2(pinned) - 1)) > 1e-3


def test_pin_closed_forms(tmp_path):
    """Two bars of length a along x (v = y), both ends clamped, a point mass m at the middle grid 2, bars
    massless.  PB = 6 on bar 1 (a hinge in plane 1 at grid 2): the transverse stiffness in y is
    3EI1/a³ (bar 1, cantilever with a free-end moment) + 3EI1/a³ (bar 2, grid 2's θz free, massless),
    ω²_y = 6EI1/(m a³); in z (plane 2, not released) both halves clamped-guided: ω²_z = 24EI2/(m a³);
    axial ω² = 2EA/(m a).  The condensed element matrix has zero θz_B row and column and the pinned–fixed
    end stiffness 3EI1/a³·[[1, a, −1], [a, a², −a], [−1, −a, 1]] over (v_A, θz_A, v_B)."""
    a, m = 0.8, 4.0
    cards = [grid(1, (0, 0, 0)), grid(2, (a, 0, 0)), grid(3, (2 * a, 0, 0)),
             cbar(1, 1, 1, 2, (0, 1, 0), pb="6"), cbar(2, 1, 2, 3, (0, 1, 0)),
             conm2(10, 2, m, (0,) * 6), "SPC1,1,123456,1,3"] + props(0.0)
    model = build(tmp_path, cards, "pin")
    w2 = np.sort(omega2(model))
    hand = np.sort([6 * E * I1_ / (m * a**3), 24 * E * I2_ / (m * a**3), 2 * E * A_ / (m * a)])
    np.testing.assert_allclose(w2, hand, rtol=OMEGA)
    ke = model.element_stiffness[0]
    np.testing.assert_array_equal(ke[11], 0.0)
    np.testing.assert_array_equal(ke[:, 11], 0.0)
    sub = ke[np.ix_([1, 5, 7], [1, 5, 7])]
    hand_k = 3 * E * I1_ / a**3 * np.array([[1, a, -1], [a, a * a, -a], [-1, -a, 1]])
    np.testing.assert_allclose(sub, hand_k, rtol=EXACT, atol=EXACT * np.abs(hand_k).max())


def test_the_same_component_released_at_both_ends(tmp_path):
    """PA = PB = 4: the element carries no torsion (its torsional block is singular; the condensation
    leaves zero torsional stiffness, the rest untouched) — vs the same bar with J = 0."""
    cards = [grid(1, (0, 0, 0)), grid(2, (1.0, 0, 0)), conm2(10, 2, 2.0, (0.1, 0, 0.1, 0, 0, 0.1)),
             "SPC1,1,123456,1"] + props(0.0)
    both = build(tmp_path, cards + [cbar(1, 1, 1, 2, (0, 1, 0), pa="4", pb="4")], "both")
    no_j = build(tmp_path, [c.replace(f",{J_!r}", ",0.0") if c.startswith("PBAR") else c for c in cards]
                 + [cbar(1, 1, 1, 2, (0, 1, 0))], "noj")
    assert_same_matrices(both, no_j)


# -- scalar springs and masses --------------------------------------------------------------------
def test_celas_equals_a_rod_along_the_cd_axis(tmp_path):
    """A CROD between grids 1 and 2 (EA/L axial, GJ/L torsion) along a general direction d, both grids in a
    CORD2R whose x is d: CELAS2 (k = EA/L on components 1–1, GJ/L on 4–4) and CELAS1 + PELAS give the same
    K, entry by entry; a grounded CELAS on grid 2 equals one to grid 1 when grid 1 is clamped."""
    d = np.array([0.6, -0.3, 0.5])
    x2 = 1.3 * d / np.linalg.norm(d)
    L = np.linalg.norm(x2)
    sysd = card("CORD2R", 5, 0, 0.0, 0.0, 0.0, *np.cross(d, [0, 0, 1.0]), *d)     # z ⊥ d, x along d
    k, kt = E * A_ / L, G * J_ / L
    base = [grid(1, (0, 0, 0), cd=5), grid(2, x2, cd=5), conm2(9, 2, 3.0, (0.1, 0.0, 0.2, 0.0, 0.0, 0.3)), sysd,
            "SPC1,1,123456,1"]
    rod = build(tmp_path, base + [card("CROD", 1, 7, 1, 2), card("PROD", 7, 1, A_, J_), card("MAT1", 1, E, G, NU, 0.0)], "rod")
    celas2 = build(tmp_path, base + [card("CELAS2", 1, k, 1, 1, 2, 1), card("CELAS2", 2, kt, 1, 4, 2, 4)], "celas2")
    celas1 = build(tmp_path, base + [card("CELAS1", 1, 3, 1, 1, 2, 1), card("CELAS1", 2, 4, 1, 4, 2, 4),
                                     card("PELAS", 3, k), card("PELAS", 4, kt)], "celas1")
    grounded = build(tmp_path, base + [card("CELAS2", 1, k, 2, 1), card("CELAS2", 2, kt, 2, 4)], "ground")
    for other in (celas2, celas1, grounded):
        assert_same_matrices(other, rod)
    assert rod.n_dof == 6                               # grid 2 (its rotations carry the CONM2's inertia)


def test_cmass_equals_conm2_translations(tmp_path):
    """CMASS2 of m on components 1, 2, 3 of grid 2 (grounded), CMASS1 + PMASS, and a CONM2 of m: the same
    M (a grid in a rotated CD: the isotropic mass mI is the same in every basis).  A CMASS between two
    grids' components is m·[[1, −1], [−1, 1]] (ASSUMPTION, as a CELAS: QRG CMASS1 connects two points)."""
    m = 2.5
    cards = [grid(1, (0, 0, 0)), grid(2, (1.0, 0.2, 0.1), cd=10), cbar(1, 1, 1, 2), "SPC1,1,123456,1"] + props(0.0) + sys_cards()
    ref = build(tmp_path, cards + [conm2(9, 2, m, (0.0,) * 6)], "conm2")
    cm2 = build(tmp_path, cards + [card("CMASS2", 10 + c, m, 2, c) for c in (1, 2, 3)], "cm2")
    cm1 = build(tmp_path, cards + [card("CMASS1", 10 + c, 5, 2, c) for c in (1, 2, 3)] + [card("PMASS", 5, m)], "cm1")
    assert_same_matrices(cm2, ref)
    assert_same_matrices(cm1, ref)
    # between two grids: kinetic energy m(q₂ − q₃)²/2 of the two components (grid 2's CD x, grid 3's basic x)
    two = build(tmp_path, cards + [grid(3, (2.0, 0.0, 0.0)), cbar(2, 1, 2, 3), card("CMASS2", 20, m, 2, 1, 3, 1),
                                   conm2(9, 3, 1.0, (0.0,) * 6)], "two")
    lab = [two.full_dof_labels[o] for o in two.dof_owner]
    i, j = lab.index("2.ux"), lab.index("3.ux")
    M = two.mass.toarray()
    np.testing.assert_allclose(M[i, i], m, rtol=EXACT)
    np.testing.assert_allclose(M[i, j], -m, rtol=EXACT)     # the relative motion of the two components


# -- CONM2 / CONM1 ----------------------------------------------------------------------------------
XOFF = np.array([0.2, -0.1, 0.3])


def test_conm2_offset_equals_the_mass_on_a_rigidly_joined_grid(tmp_path):
    """CONM2 on grid 4 with offset X (CID 0) vs with CID −1 (X the CG's basic position) vs the same CONM2
    without offset on a new grid 14 at the CG joined to 4 by RBE2 123456: identical ω²."""
    m, inertia = CONM2[4]
    base = [c for c in frame() if not c.startswith("CONM2,104,")]
    off = build(tmp_path, base + [conm2(104, 4, m, inertia, x=XOFF)], "off")
    cg = np.add(GRIDS[4], XOFF)
    basic = build(tmp_path, base + [conm2(104, 4, m, inertia, cid=-1, x=cg)], "cgbasic")
    rbe = build(tmp_path, base + [grid(14, cg), conm2(104, 14, m, inertia), "RBE2,9,4,123456,14"], "rbe")
    assert_same_matrices(basic, off)
    assert_same_omega(off, rbe)
    assert np.max(np.abs(omega2(off) / omega2(build(tmp_path, frame(), "plain")) - 1)) > 1e-3


def test_conm2_cid_rotates_offset_and_inertia(tmp_path):
    """CONM2 with CID = a CORD2R, a CORD2C (QRG CONM2: X and Iij in the local Cartesian axes of CID at the
    grid) vs CID 0 with X and the inertia tensor rotated to basic by hand: identical M."""
    m, (i11, i21, i22, i31, i32, i33) = CONM2[3]
    tensor = np.array([[i11, -i21, -i31], [-i21, i22, -i32], [-i31, -i32, i33]])   # QRG CONM2 remark
    base = [c for c in frame() if not c.startswith("CONM2,103,")] + sys_cards()
    for cid in (10, 11, 12):
        R = sys_axes(cid, GRIDS[3])
        tb = R @ tensor @ R.T
        fields = (tb[0, 0], -tb[1, 0], tb[1, 1], -tb[2, 0], -tb[2, 1], tb[2, 2])
        local = build(tmp_path, base + [conm2(103, 3, m, (i11, i21, i22, i31, i32, i33), cid=cid, x=XOFF)], f"cid{cid}")
        ref = build(tmp_path, base + [conm2(103, 3, m, fields, x=R @ XOFF)], f"ref{cid}")
        assert_same_matrices(local, ref)


def _box(m, a, b, c):
    """Principal moments of a solid box a × b × c about its centre."""
    return m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12


def test_conm2_products_of_inertia_sign(tmp_path):
    """A box (principal moments A, B, C by hand) whose principal axes are those of a rotated CORD2R, on a grid
    whose CD is that system, translations fixed, rotational CELAS2 k4, k5, k6 on CD components 4, 5, 6.  Its
    inertia entered in basic (I21, I31, I32 = +∫xy dm, … : the QRG's matrix [I11 −I21 −I31; …]) is
    diagonal in CD, so ω² = k4/A, k5/B, k6/C exactly; the products with the opposite sign couple the
    rotations and move ω².  The same box entered with CID = the system and no products: identical."""
    m = 12.0
    A, B, C = _box(m, 0.6, 0.4, 0.2)
    R = axes_from_points(*SYS[10][1:])
    tb = R @ np.diag([A, B, C]) @ R.T
    fields = (tb[0, 0], -tb[1, 0], tb[1, 1], -tb[2, 0], -tb[2, 1], tb[2, 2])
    k4, k5, k6 = 3.0e3, 5.0e3, 8.0e3
    base = [grid(1, (0.4, 0.1, -0.2), cd=10), "SPC1,1,123,1", card("CELAS2", 1, k4, 1, 4), card("CELAS2", 2, k5, 1, 5),
            card("CELAS2", 3, k6, 1, 6)] + sys_cards()
    w2 = omega2(build(tmp_path, base + [conm2(9, 1, m, fields)], "basic"))
    np.testing.assert_allclose(np.sort(w2), np.sort([k4 / A, k5 / B, k6 / C]), rtol=OMEGA)
    w2c = omega2(build(tmp_path, base + [conm2(9, 1, m, (A, 0.0, B, 0.0, 0.0, C), cid=10)], "cid"))
    np.testing.assert_allclose(np.sort(w2c), np.sort([k4 / A, k5 / B, k6 / C]), rtol=OMEGA)
    flipped = (fields[0], -fields[1], fields[2], -fields[3], -fields[4], fields[5])
    w2f = omega2(build(tmp_path, base + [conm2(9, 1, m, flipped)], "flip"))
    assert np.max(np.abs(np.sort(w2f) / np.sort([k4 / A, k5 / B, k6 / C]) - 1)) > 1e-3


def _rigid_mass(m, inertia_fields, r):
    """6 × 6 mass at a grid of a point mass m at offset r with inertia (QRG fields) about its CG:
    u_cg = u + θ × r, so M = [[m I, −m[r×]], [m[r×], J − m[r×]²]]."""
    i11, i21, i22, i31, i32, i33 = inertia_fields
    J = np.array([[i11, -i21, -i31], [-i21, i22, -i32], [-i31, -i32, i33]])
    S = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    return np.block([[m * np.eye(3), -m * S], [m * S, J - m * S @ S]])


def test_conm1_equals_the_conm2_it_stands_for(tmp_path):
    """CONM1 with the 21 lower-triangle entries (QRG CONM1: M11, M21, M22, M31, …, M66) of the 6 × 6 mass of a
    CONM2 with offset and products of inertia (written by hand, u_cg = u + θ × r), in CID 0 and in a
    rotated CID: the same M as that CONM2."""
    m, inertia = CONM2[3]
    M6 = _rigid_mass(m, inertia, XOFF)
    tri = [M6[i, j] for i in range(6) for j in range(i + 1)]
    base = [c for c in frame() if not c.startswith("CONM2,103,")] + sys_cards()
    ref = build(tmp_path, base + [conm2(103, 3, m, inertia, x=XOFF)], "conm2")
    conm1 = build(tmp_path, base + [card("CONM1", 103, 3, None, *tri)], "conm1")
    assert_same_matrices(conm1, ref)
    ref10 = build(tmp_path, base + [conm2(103, 3, m, inertia, cid=10, x=XOFF)], "conm2_10")
    conm1_10 = build(tmp_path, base + [card("CONM1", 103, 3, 10, *tri)], "conm1_10")
    assert_same_matrices(conm1_10, ref10)


def test_rigid_body_mass_of_the_point_masses(tmp_path):
    """The rigid-body mass Φᵀ M Φ (Φ: translations and rotations about the origin over every grid) of the
    frame's CONM2s (one with offset and CID) equals the hand total: Σ m, Σ m x_cg, Σ (J + m(|x|²I − x xᵀ))."""
    m, inertia = CONM2[3]
    cards = [c for c in frame(rho=0.0, spc=None) if not c.startswith("CONM2,103,")] + sys_cards()
    cards.append(conm2(103, 3, m, inertia, cid=10, x=XOFF))
    model = build(tmp_path, cards, "rb")
    R10 = sys_axes(10, GRIDS[3])
    Mt = np.zeros((6, 6))
    for g, (mm, fields) in CONM2.items():
        i11, i21, i22, i31, i32, i33 = fields
        J = np.array([[i11, -i21, -i31], [-i21, i22, -i32], [-i31, -i32, i33]])
        x = np.array(GRIDS[g], float)
        if g == 3:
            J, x = R10 @ J @ R10.T, x + R10 @ XOFF
        S = np.array([[0, -x[2], x[1]], [x[2], 0, -x[0]], [-x[1], x[0], 0]])
        Mt += np.block([[mm * np.eye(3), -mm * S], [mm * S, J - mm * S @ S]])
    n_grid = len(GRIDS)
    Phi = np.zeros((6 * n_grid, 6))
    for k, g in enumerate(sorted(GRIDS)):
        S = np.array(GRIDS[g], float)
        Sx = np.array([[0, -S[2], S[1]], [S[2], 0, -S[0]], [-S[1], S[0], 0]])
        Phi[6 * k:6 * k + 3, :3] = np.eye(3)
        Phi[6 * k:6 * k + 3, 3:] = -Sx
        Phi[6 * k + 3:6 * k + 6, 3:] = np.eye(3)
    T = model.transform.toarray()
    q = np.linalg.lstsq(T, Phi, rcond=None)[0]
    np.testing.assert_allclose(T @ q, Phi, atol=1e-12)           # every rigid motion is in the model's span
    np.testing.assert_allclose(q.T @ model.mass.toarray() @ q, Mt, atol=EXACT * np.abs(Mt).max())


# -- RBE2 with partial components -------------------------------------------------------------------
def test_rbe2_123_equals_a_native_tie(tmp_path):
    """Beam 1–2, beam 2'–3 with 2' coincident with 2, an RBE2 of CM 123 from 2 to 2' (a hinge), CONM2s vs the
    native frame3d (Euler–Bernoulli, as CBAR without shear factors) with a Tie of ux uy uz between 2 and 2':
    identical ω².  Both beams clamped at their far ends (1, 3), masses on 2 and 2' with rotary inertia, bars
    massless so no element mass convention enters."""
    pts = {1: (0, 0, 0), 2: (1.0, 0.3, 0.2), 22: (1.0, 0.3, 0.2), 3: (1.5, 1.1, 0.9)}
    masses = {2: (2.0, (0.01, 0.0, 0.02, 0.0, 0.0, 0.03)), 22: (1.0, (0.02, 0.0, 0.01, 0.0, 0.0, 0.02))}
    cards = [grid(g, x) for g, x in pts.items()] + [cbar(1, 1, 1, 2), cbar(2, 1, 22, 3), "RBE2,9,2,123,22",
                                                    "SPC1,1,123456,1,3"] + props(0.0)
    cards += [conm2(10 + g, g, mm, i) for g, (mm, i) in masses.items()]
    deck = build(tmp_path, cards, "rbe2")
    order = [1, 2, 22, 3]
    nodes = {str(g): np.array(pts[g], float) for g in order}
    mesh = nastran._direct_mesh(nodes, [("a", "1", "2", "s"), ("b", "22", "3", "s")])
    sec = {"s": Section(E=E, density=0.0, area=A_, Iz=I1_, Iy=I2_, J=J_, G=G, orientation=tuple(V))}
    idx = {g: k + 1 for k, g in enumerate(order)}
    native = build_frame("frame3d", mesh, sec, [Support(1, frame3d.NODE_DOFS), Support(4, frame3d.NODE_DOFS)],
                         [PointMass(idx[g], mm, (i[0], i[2], i[5])) for g, (mm, i) in masses.items()],
                         ties=[Tie((idx[2], idx[22]), ("ux", "uy", "uz"))])
    assert_same_omega(deck, native)
    rigid = build(tmp_path, [c.replace("RBE2,9,2,123,", "RBE2,9,2,123456,") for c in cards], "rbe2all")
    assert np.max(np.abs(omega2(rigid)[:3] / omega2(deck)[:3] - 1)) > 1e-3      # a rigid joint: stiffer


def test_rbe2_partial_components_rows(tmp_path):
    """RBE2 CM 123 to a grid at offset r from the master: u_d = u_m + θ_m × r (QRG RBE2, rigid body), the
    dependent's rotations independent: its rows of T by hand."""
    r = np.array([0.3, -0.2, 0.5])
    cards = [grid(1, (0, 0, 0)), grid(2, (1.0, 0, 0)), grid(3, np.add((1.0, 0, 0), r)), cbar(1, 1, 1, 2), cbar(2, 1, 3, 1),
             "RBE2,9,2,123,3", "SPC1,1,123456,1", conm2(8, 2, 1.0, (0.1, 0, 0.1, 0, 0, 0.1)),
             conm2(7, 3, 1.0, (0.1, 0, 0.1, 0, 0, 0.1))] + props(0.0)
    model = build(tmp_path, cards, "rows")
    T = model.transform.toarray()
    lab = model.full_dof_labels
    own = [lab[o] for o in model.dof_owner]
    cols = [own.index(f"2.{d}") for d in nastran.NODE_DOFS]
    rows = [lab.index(f"3.{d}") for d in ("ux", "uy", "uz")]
    S = np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])
    np.testing.assert_allclose(T[np.ix_(rows, cols)], np.hstack([np.eye(3), -S]), atol=1e-15)
    assert all(f"3.{d}" in own for d in ("rx", "ry", "rz"))


# -- SPCADD ------------------------------------------------------------------------------------------
def test_spcadd_equals_one_spc1(tmp_path):
    """SPC = 100 selecting SPCADD 100 = sets 1 + 2 (SPC1 123 and 456 of grid 1, SPC of grid 5 component 3)
    vs SPC = 7, one SPC1 with both: identical M, K and DOFs; SPC = 1 alone differs."""
    body = frame(spc=None)
    sets = ["SPC1,1,123,1", "SPC1,2,456,1", "SPC,2,5,3,0.0", "SPCADD,100,1,2", "SPC1,7,123456,1", "SPC1,7,3,5"]
    added = build(tmp_path, body + sets, "add", case="SPC = 100")
    one = build(tmp_path, body + sets, "one", case="SPC = 7")
    assert_same_matrices(added, one)
    part = build(tmp_path, body + sets, "part", case="SPC = 1")
    assert part.n_dof == added.n_dof + 4


# -- coupled mass (PARAM COUPMASS 1) --------------------------------------------------------------
def test_crod_coupled_and_lumped_mass(tmp_path):
    """A single CROD (general direction, no constraints): COUPMASS 1 gives (ρA + NSM)L/6·[[2, 1], [1, 2]] on
    every translation (QRG/Reference Manual, CROD coupled mass: linear shape functions in all three
    directions); lumped (default) (ρA + NSM)L/2 on every translation."""
    xb = np.array([0.7, -0.4, 1.1])
    L = np.linalg.norm(xb)
    nsm = 0.3
    cards = [grid(1, (0, 0, 0)), grid(2, xb), card("CROD", 1, 7, 1, 2), card("PROD", 7, 1, A_, J_, None, nsm),
             card("MAT1", 1, E, G, NU, RHO)]
    mpl = RHO * A_ + nsm
    for coup, w in (("PARAM,COUPMASS,1", np.array([[2.0, 1.0], [1.0, 2.0]]) / 6), (None, np.eye(2) / 2)):
        model = build(tmp_path, cards + ([coup] if coup else []), "rod_c" if coup else "rod_l")
        own = [model.full_dof_labels[o] for o in model.dof_owner]
        tr = [own.index(f"{g}.{d}") for g in (1, 2) for d in ("ux", "uy", "uz")]
        M = model.mass.toarray()[np.ix_(tr, tr)]
        np.testing.assert_allclose(M, mpl * L * np.kron(w, np.eye(3)), rtol=0, atol=EXACT * mpl * L)
        assert np.abs(np.delete(model.mass.toarray(), tr, 0)).max() == 0.0   # no rotary mass


def test_cbeam_coupled_mass_against_frame3d(tmp_path):
    """A single CBEAM (general direction), COUPMASS 1, against cmsoc's frame3d element (textbook consistent
    mass: axial ρAL/6·[[2, 1], [1, 2]], cubic bending without rotary inertia, torsion ρ·Ip·L/6·[[2, 1], [1, 2]]
    with Ip = Iy + Iz).  They agree in bending and torsion and differ only in the axial block: cmsoc gives
    the CBEAM the CBAR's NX axial coupled mass ρAL·[[5/12, 1/12], [1/12, 5/12]] (found on pyyeti_full's
    f06 for CBAR; ASSUMPTION for CBEAM, no f06), i.e. M_nastran − M_frame3d = ρAL/12·[[1, −1], [−1, 1]]
    along the element axis.  (The stiffness is not compared: PBEAM's K1, K2 default to 1, shear flexible.)"""
    xb = np.array([0.9, 0.5, -0.6])
    cards = [grid(1, (0, 0, 0)), grid(2, xb), cbar(1, 1, 1, 2, kind="CBEAM")] + props(kind="PBEAM")
    model = build(tmp_path, cards + ["PARAM,COUPMASS,1"], "beam")
    assert list(model.dof_owner) == list(range(12))
    sec = Section(E=E, density=RHO, area=A_, Iz=I1_, Iy=I2_, J=J_, G=G, orientation=tuple(V))
    _, m3 = frame3d.element_matrices(np.zeros((1, 3)), xb[None], sec)
    L = np.linalg.norm(xb)
    e = xb / L
    diff = np.zeros((12, 12))
    diff[np.ix_(range(3), range(3))] = diff[np.ix_(range(6, 9), range(6, 9))] = np.outer(e, e)
    diff[np.ix_(range(3), range(6, 9))] = diff[np.ix_(range(6, 9), range(3))] = -np.outer(e, e)
    diff *= RHO * A_ * L / 12
    scale = np.abs(m3[0]).max()
    np.testing.assert_allclose(model.mass.toarray() - m3[0], diff, atol=EXACT * scale)
    lumped = build(tmp_path, cards, "beam_l")
    Ml = lumped.mass.toarray()
    # lumped CBEAM: ρAL/2 per translation, ρ·Ip·L/2 about the axis at each end (the f06 decks' ROD/TUBE have J = Ip)
    rot = np.kron(np.eye(2), np.block([[np.eye(3) * RHO * A_ * L / 2, np.zeros((3, 3))],
                                       [np.zeros((3, 3)), RHO * (I1_ + I2_) * L / 2 * np.outer(e, e)]]))
    np.testing.assert_allclose(Ml, rot, atol=EXACT * np.abs(rot).max())
