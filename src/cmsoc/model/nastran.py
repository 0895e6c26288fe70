"""M and K of a Nastran bulk-data deck, built by cmsoc (the deck read with pyNastran).

:func:`read_deck` turns a deck into plain typed data (:class:`NastranDeck`, no pyNastran objects);
:func:`assemble_deck` builds an :class:`~cmsoc.model.base.FEModel` (``kind="nastran"``) from it;
:func:`build_nastran` does both with the checks.  :func:`deck_geometry` gives the mesh and sections
alone (for a model whose matrices come from elsewhere).

Cards built
-----------
GRID (CP, CD of CORD1R/C/S, CORD2R/C/S; PS permanent constraints), SPOINT, CROD/CONROD/CTUBE with
PROD/PTUBE, CBAR/CBEAM with PBAR/PBARL/PBEAM/PBEAML (orientation X or G0, OFFT, pin flags PA/PB, offsets
WA/WB), CELAS1/CELAS2 (+PELAS), CMASS1/CMASS2 (+PMASS), CONM1, CONM2, RBE2, RBAR, SPC/SPC1/SPCADD (the
case's set), SUPORT/SUPORT1 (read and reported only: cmsoc finds rigid modes itself), MAT1, PARAM WTMASS,
PARAM COUPMASS, INCLUDE (by pyNastran).  See :mod:`cmsoc.model.nastran_elements` for the element
equations and the mass conventions.

Refused
-------
Any other card that has stiffness or mass or constrains DOFs (solids, shells, CSHEAR, CBUSH, CGAP,
CELAS3/4, CMASS3/4, CDAMP is ignored (damping), GENEL, RBE1/RBE3/RROD/RSPLINE, MPC selected by the case,
NSM/NSML/NSM1, DMIG selected by K2GG/M2GG) raises an :class:`InputError` naming every such card type
and its count.  PBARL/PBEAML shapes other than ROD, TUBE, TUBE2, BOX, BAR; PBAR/PBEAM with I12 ≠ 0;
PBEAM with neutral-axis or shear-centre offsets; RBAR whose independent DOFs are split over both ends.

Ignored (they do not enter M or K of the structure): aerodynamics (AERO, AEROS, CAERO*, PAERO*, SPLINE*,
SET1, AELIST, AEFACT, AESURF, AESTAT, AECOMP, MKAERO*, FLFACT, FLUTTER, GUST, MONPNT*, MONDSP1), loads
and dynamics (FORCE, MOMENT, LOAD, DLOAD, TLOAD*, RLOAD*, DAREA, TABLED*, TABDMP1, FREQ*, TSTEP, EIGR,
EIGRL), CDAMP*/PDAMP, PLOTEL, USET, EPOINT, DMIG not selected by K2GG/M2GG, the other PARAMs.

Section properties
------------------
PBARL/PBEAML: A, I1, I2 from pyNastran; J and the shear factors as Nastran's echo of the equivalent
PBAR/PBEAM (beam_modes.f06, fmondsp.f06): ROD J = πr⁴/2, K = 0.9; TUBE/TUBE2 J = π(r_o⁴ − r_i⁴)/2,
K = 0.5; BOX (d1 wide, d2 high, d3 top/bottom wall, d4 side wall) J = 2 t₃ t₄ (d1−t₄)²(d2−t₃)²/
(d1 t₄ + d2 t₃ − t₄² − t₃²) (Bredt), K1 = 2 t₄ (d2 − 2t₃)/A, K2 = 2 t₃ (d1 − 2t₄)/A; BAR (not checked
against an f06) J = b h³ (1/3 − 0.21 h/b (1 − h⁴/(12 b⁴))) with h ≤ b, K = 5/6.  Tapered PBEAM/PBEAML:
the properties at end A and end B (intermediate stations are refused), interpolated along the element
as TAPER (see :data:`TAPER`) for the flexibility integrals; the mass per length linearly.

Assumed, not checked against an f06
-----------------------------------
The features below are checked by exact equivalences (``tests/test_nastran_equivalences.py``: CD, CP,
G0, offsets against RBE2s, pins against hinges and closed forms, CELAS against CROD, CMASS and CONM1
against CONM2, CONM2 offsets and CID, RBE2 CM 123 against a native tie, SPCADD, coupled rod mass); what
those cannot tell is Nastran's convention, assumed as follows:

* CBAR/CBEAM offsets: the element mass (lumped or coupled) sits at the element ends, the offset points,
  and is carried to the grids by the same rigid transform as the stiffness.
* Pin flags act on the element-system DOFs at the element ends (after the offsets); a component released
  at both ends (PA = PB = 4) leaves the element without that stiffness (Nastran may refuse such flags).
* CMASS1/CMASS2 between two components: m·[[1, −1], [−1, 1]] on them, as a CELAS.
* CONM2 with a cylindrical or spherical CID: X and Iij along that system's axes at the grid (QRG CONM2:
  "defined by a local Cartesian system similar to the method in which displacement coordinate systems
  are defined"); CONM1's matrix likewise.  CONM2 I21, I31, I32 enter as −I21 … (QRG CONM2).
* CROD coupled mass: (ρA + NSM)L/6·[[2, 1], [1, 2]] on every translation, not only the axial one.
* CBEAM: torsional inertia from I1 + I2 (not J); coupled mass as CBAR's (NX axial [5/12, 1/12]) plus
  torsion (see :mod:`cmsoc.model.nastran_elements`).

DOFs
----
Full DOFs: 6 per GRID in ascending id, ``"<gid>.ux"`` ... ``"<gid>.rz"`` in the **basic** system, then
the SPOINTs ``"<id>.s"``.  The independent DOFs are the grid's components in its displacement system CD
(Nastran's g-set) that are neither constrained (SPC, PS), nor dependent (RBE2/RBAR), nor empty (no mass
and no stiffness: Nastran's AUTOSPC; e.g. the rotations of a grid on rods only).  ``transform`` T maps
them to the basic full DOFs (a CD grid's column is its CD axis in basic); ``dof_owner`` is the full
index of the same component in basic (for a CD grid: the basic DOF of the same name, which the
independent DOF is *not* equal to).  Members (mesh lines) are named ``"E<eid>"``, sections ``"P<pid>"``
(a CONROD's own ``"CONROD<eid>"``).
"""

from __future__ import annotations

import contextlib
import io
from dataclasses import dataclass, field
from pathlib import Path
from typing import Mapping

import numpy as np
import scipy.sparse as sp

from ..errors import InputError
from ..tolerances import EMPTY_RTOL, MAX_DOFS, PARALLEL_RTOL, RIGID_MOTION_RTOL
from . import nastran_elements as ne
from .base import FEModel, assemble, check_magnitude, linear_constraints
from .mesh import Mesh, mesh_elements
from .section import Section

NODE_DOFS = ("ux", "uy", "uz", "rx", "ry", "rz")
LINE_TYPES = ("CROD", "CONROD", "CTUBE", "CBAR", "CBEAM")
SCALAR_TYPES = ("CELAS1", "CELAS2")
MASS_TYPES = ("CMASS1", "CMASS2", "CONM1", "CONM2")
RIGID_TYPES = ("RBE2", "RBAR")
IGNORED_ELEMENTS = ("CDAMP1", "CDAMP2", "CDAMP3", "CDAMP4", "CDAMP5", "CVISC", "PLOTEL")
# Tapered properties: "linear" (A, I, J linear in x) or "power" (A ∝ (linear)², I, J ∝ (linear)⁴, a
# section of linearly varying dimensions).
TAPER = "linear"
SHAPE_SHEAR = {"ROD": 0.9, "TUBE": 0.5, "TUBE2": 0.5, "BAR": 5.0 / 6.0}


# -- the deck as data -------------------------------------------------------------------------------
@dataclass(frozen=True)
class CoordSystem:
    cid: int
    kind: str                      # "R", "C" or "S"
    origin: np.ndarray             # (3,) basic
    axes: np.ndarray               # (3, 3): columns are the local axes in basic (x_basic = origin + axes @ x_local)


@dataclass(frozen=True)
class LineElement:
    eid: int
    type: str                      # CROD, CONROD, CTUBE, CBAR, CBEAM
    nodes: tuple[int, int]
    pid: int                       # CONROD: 0 (its own property, in ``properties`` under -eid)
    orientation: np.ndarray | None = None    # v in basic (CBAR/CBEAM), from X or G0
    g0: int | None = None
    offt: str = "GGG"
    pa: str = ""                   # released components at A (element system), e.g. "456"
    pb: str = ""
    wa: np.ndarray = field(default_factory=lambda: np.zeros(3))   # offsets in basic
    wb: np.ndarray = field(default_factory=lambda: np.zeros(3))


@dataclass(frozen=True)
class LineProperty:
    """A rod or beam section; ``*_b`` the values at end B (tapered PBEAM/PBEAML), else equal to A's."""

    pid: int
    type: str                      # PROD, PTUBE, PBAR, PBARL, PBEAM, PBEAML, CONROD
    mid: int
    A: float
    I1: float = 0.0
    I2: float = 0.0
    J: float = 0.0
    K1: float | None = None        # None: no shear flexibility
    K2: float | None = None
    nsm: float = 0.0
    shape: str = ""                # PBARL/PBEAML section type
    A_b: float | None = None
    I1_b: float | None = None
    I2_b: float | None = None
    J_b: float | None = None
    nsm_b: float | None = None

    @property
    def tapered(self) -> bool:
        return any(v is not None and v != a for v, a in ((self.A_b, self.A), (self.I1_b, self.I1),
                                                          (self.I2_b, self.I2), (self.J_b, self.J),
                                                          (self.nsm_b, self.nsm)))


@dataclass(frozen=True)
class Material:
    mid: int
    E: float
    G: float
    nu: float
    rho: float
    yield_stress: float | None = None


@dataclass(frozen=True)
class ScalarElement:
    """CELAS1/2 (value: stiffness) or CMASS1/2 (value: mass) between (grid, component) pairs;
    component 0 for a scalar point, grid 0 for ground."""

    eid: int
    type: str
    value: float
    g1: int
    c1: int
    g2: int = 0
    c2: int = 0


@dataclass(frozen=True)
class PointMass:
    """CONM2 (mass, offset, inertia about the CG) or CONM1 (6 × 6 matrix), both in system ``cid``
    (CONM2 cid −1: the offset is the CG's basic position)."""

    eid: int
    type: str
    grid: int
    cid: int
    mass: float = 0.0
    offset: np.ndarray = field(default_factory=lambda: np.zeros(3))
    inertia: np.ndarray = field(default_factory=lambda: np.zeros(6))     # I11 I21 I22 I31 I32 I33
    matrix: np.ndarray | None = None                                      # CONM1


@dataclass(frozen=True)
class RigidElement:
    """RBE2 or RBAR as a master grid (all six DOFs independent) and dependent (grid, components)."""

    eid: int
    type: str
    master: int
    dependent: tuple[tuple[int, str], ...]


@dataclass(frozen=True)
class NastranDeck:
    path: Path
    grid_ids: np.ndarray                # (n,) ascending
    xyz: np.ndarray                     # (n, 3) basic
    cp: np.ndarray
    cd: np.ndarray
    cd_axes: np.ndarray                 # (n, 3, 3): columns the grid's CD axes in basic (at the grid)
    spoints: tuple[int, ...]
    coords: Mapping[int, CoordSystem]
    elements: tuple[LineElement, ...]
    properties: Mapping[int, LineProperty]      # CONROD under -eid
    materials: Mapping[int, Material]
    scalars: tuple[ScalarElement, ...]          # springs and scalar masses
    point_masses: tuple[PointMass, ...]
    rigid: tuple[RigidElement, ...]
    spc: tuple[tuple[int, str], ...]            # (grid, components) of the case's SPC set and GRID PS
    spc_set: int | None
    suport: tuple[tuple[int, str], ...]
    wtmass: float = 1.0
    coupmass: bool = False
    unsupported: Mapping[str, int] = field(default_factory=dict)
    ignored: Mapping[str, int] = field(default_factory=dict)

    @property
    def n_dof(self) -> int:
        return 6 * len(self.grid_ids) + len(self.spoints)


# -- reading ----------------------------------------------------------------------------------------
def read_deck(path: Path, field: str = "model.bdf") -> NastranDeck:
    """Read a bulk-data deck (with its case control and INCLUDEs) into a :class:`NastranDeck`.

    Raises
    ------
    InputError
        ``field``: the deck does not parse (the file and pyNastran's first message line), refers to a
        missing grid, property, material or coordinate system, or uses a card cmsoc cannot build.
    """
    path = Path(path)
    model = _parse(path, field)
    where = f"{path.name}"
    coords = _coords(model, field, where)
    grid_ids = np.array(sorted(model.nodes), dtype=np.int64)
    xyz, cd_axes = _grid_geometry(model, grid_ids, coords, field, where)
    spoints = tuple(sorted(int(s) for s in model.spoints))
    materials = {int(mid): _material(m) for mid, m in model.materials.items() if m.type == "MAT1"}
    elements, props = _line_elements(model, grid_ids, xyz, cd_axes, field, where)
    spc, spc_set = _spc(model, field, where)
    return NastranDeck(
        path=path, grid_ids=grid_ids, xyz=xyz,
        cp=np.array([model.nodes[g].cp for g in grid_ids], dtype=np.int64),
        cd=np.array([model.nodes[g].cd for g in grid_ids], dtype=np.int64), cd_axes=cd_axes,
        spoints=spoints, coords=coords, elements=elements, properties=props, materials=materials,
        scalars=_scalars(model, field, where), point_masses=_point_masses(model),
        rigid=_rigid(model, field, where), spc=spc, spc_set=spc_set, suport=_suport(model),
        wtmass=float(model.params["WTMASS"].values[0]) if "WTMASS" in model.params else 1.0,
        coupmass=bool("COUPMASS" in model.params and int(model.params["COUPMASS"].values[0]) > 0),
        unsupported=_unsupported(model), ignored=_ignored(model))


def _parse(path: Path, field: str):
    from pyNastran.bdf.bdf import read_bdf

    if not path.is_file():
        raise InputError(field, f"{path}: no such file")
    sink = io.StringIO()
    try:
        with contextlib.redirect_stdout(sink), contextlib.redirect_stderr(sink):
            model = read_bdf(str(path), xref=False, validate=False, debug=None, punch=_bulk_only(path))
            model.cross_reference(xref_nodes=True, xref_elements=False, xref_nodes_with_elements=False,
                                  xref_properties=False, xref_masses=False, xref_materials=False,
                                  xref_loads=False, xref_constraints=False, xref_aero=False, xref_sets=False,
                                  xref_optimization=False)
    except Exception as exc:        # pyNastran raises many kinds; report its first line, never a traceback
        first = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(field, f"{path}: cannot read the deck: {first}") from None
    return model


def _bulk_only(path: Path) -> bool:
    """Bulk data alone (neither a CEND nor a BEGIN BULK line): pyNastran's ``punch`` mode."""
    try:
        lines = [line.strip().upper() for line in path.read_text(encoding="latin-1", errors="replace").splitlines()]
    except OSError:
        return False
    return not any(line.startswith("CEND") or line.startswith("BEGIN") for line in lines)


def _coords(model, field: str, where: str) -> dict[int, CoordSystem]:
    out = {}
    for cid, c in model.coords.items():
        kind = c.type[-1] if c.type[-1] in "RCS" else "R"
        out[int(cid)] = CoordSystem(int(cid), kind, np.asarray(c.origin, float), np.asarray(c.beta(), float).T)
    return out


def _cd_axes(cs: CoordSystem, x: np.ndarray) -> np.ndarray:
    """The displacement axes of system ``cs`` at basic point ``x`` (columns, basic): rectangular, or
    (r, θ, z) of a cylindrical, (r, θ, φ) of a spherical system (QRG, CORD2C/CORD2S)."""
    if cs.kind == "R":
        return cs.axes
    p = cs.axes.T @ (x - cs.origin)
    phi = np.arctan2(p[1], p[0])
    c, s = np.cos(phi), np.sin(phi)
    if cs.kind == "C":
        local = np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])
    else:
        th = np.arctan2(np.hypot(p[0], p[1]), p[2])
        ct, st = np.cos(th), np.sin(th)
        local = np.array([[st * c, ct * c, -s], [st * s, ct * s, c], [ct, -st, 0.0]])
    return cs.axes @ local


def _grid_geometry(model, grid_ids, coords, field: str, where: str):
    xyz = np.zeros((len(grid_ids), 3))
    axes = np.zeros((len(grid_ids), 3, 3))
    for k, g in enumerate(grid_ids):
        node = model.nodes[g]
        for cid in (node.cp, node.cd):
            if cid not in coords:
                raise InputError(field, f"{where}: GRID {g} refers to coordinate system {cid}, which the deck "
                                        "does not define")
        xyz[k] = node.get_position()
        axes[k] = _cd_axes(coords[node.cd], xyz[k]) if node.cd > 0 else np.eye(3)
    return xyz, axes


def _material(m) -> Material:
    """MAT1; pyNastran applies Nastran's rule for a blank E, G or NU (QRG MAT1 remark: one blank is
    computed from E = 2(1+ν)G; E and NU or G and NU both blank are 0).  The yield stress is ST, else SC
    (0 or blank: None)."""
    ys = next((float(s) for s in (m.St, m.Sc) if s), None)
    return Material(int(m.mid), float(m.e or 0.0), float(m.g or 0.0), float(m.nu or 0.0), float(m.rho or 0.0), ys)


def _grid_index(grid_ids: np.ndarray) -> dict[int, int]:
    return {int(g): k for k, g in enumerate(grid_ids)}


def _line_elements(model, grid_ids, xyz, cd_axes, field: str, where: str):
    index = _grid_index(grid_ids)
    elements, props = [], {}
    for eid in sorted(model.elements):
        e = model.elements[eid]
        if e.type not in LINE_TYPES:
            continue
        nodes = tuple(int(n) for n in e.node_ids[:2])
        for n in nodes:
            if n not in index:
                raise InputError(field, f"{where}: {e.type} {eid} refers to GRID {n}, which the deck does not define")
        if e.type == "CONROD":
            props[-eid] = LineProperty(-eid, "CONROD", int(e.mid), float(e.A), J=float(e.j or 0.0),
                                       nsm=float(e.nsm or 0.0))
            elements.append(LineElement(int(eid), "CONROD", nodes, 0))
            continue
        if e.pid not in model.properties:
            raise InputError(field, f"{where}: {e.type} {eid} refers to property {e.pid}, which the deck does not define")
        if e.pid not in props:
            props[e.pid] = _line_property(model.properties[e.pid], field, where)
        elements.append(_bar_element(e, index, xyz, cd_axes, field, where) if e.type in ("CBAR", "CBEAM")
                        else LineElement(int(eid), e.type, nodes, int(e.pid)))
    for p in props.values():
        if p.mid not in model.materials or model.materials[p.mid].type != "MAT1":
            owner = next(el for el in elements if el.pid == p.pid or -el.eid == p.pid)
            raise InputError(field, f"{where}: {owner.type} {owner.eid} (property {p.pid if p.pid > 0 else 'CONROD'}) "
                                    f"refers to material {p.mid}, which the deck does not define as a MAT1")
    return tuple(elements), props


def _bar_element(e, index, xyz, cd_axes, field: str, where: str) -> LineElement:
    """CBAR/CBEAM: v from G0 (x_G0 − x_A) or X (in the CD of grid A, or basic with OFFT 'B..'); offsets
    in the CD of their grid (OFFT 'G') or basic ('B'); element-system offsets ('O') are refused."""
    a, b = (index[int(n)] for n in e.node_ids[:2])
    offt = e.offt if isinstance(e.offt, str) else "GGG"
    if "O" in offt[1:]:
        raise InputError(field, f"{where}: {e.type} {e.eid}: offsets in the element system (OFFT {offt}) are not supported")
    if e.g0 is not None:
        if int(e.g0) not in index:
            raise InputError(field, f"{where}: {e.type} {e.eid} refers to GRID {e.g0} (G0), which the deck does not define")
        v = xyz[index[int(e.g0)]] - xyz[a]
    else:
        x = np.asarray(e.x, float)
        v = x if offt[0] == "B" else cd_axes[a] @ x
    wa = np.asarray(e.wa, float)
    wb = np.asarray(e.wb, float)
    wa = wa if offt[1] == "B" else cd_axes[a] @ wa
    wb = wb if offt[2] == "B" else cd_axes[b] @ wb
    pins = [str(p) if p else "" for p in (e.pa, e.pb)]
    return LineElement(int(e.eid), e.type, (int(e.node_ids[0]), int(e.node_ids[1])), int(e.pid), v,
                       None if e.g0 is None else int(e.g0), offt, pins[0], pins[1], wa, wb)


def _shear(k) -> float | None:
    """Nastran's shear factor: blank (pyNastran 1e8) or 0 -> None (no shear flexibility)."""
    if k is None or k == 0 or k >= ne.PYNASTRAN_BLANK_SHEAR:
        return None
    return float(k)


def _line_property(p, field: str, where: str) -> LineProperty:
    t = p.type
    if t == "PROD":
        return LineProperty(int(p.pid), t, int(p.mid), float(p.A), J=float(p.j or 0.0), nsm=float(p.nsm or 0.0))
    if t == "PTUBE":       # QRG PTUBE: T blank = solid; pyNastran 1.3.4's J() is wrong, so computed here
        od, wall = float(p.OD1), float(p.t or 0.0)
        if p.OD2 is not None and float(p.OD2) != od:
            raise InputError(field, f"{where}: PTUBE {p.pid}: a tapered tube (OD2 ≠ OD) is not supported")
        di = od - 2 * wall if wall else 0.0
        return LineProperty(int(p.pid), t, int(p.mid), np.pi * (od**2 - di**2) / 4,
                            J=np.pi * (od**4 - di**4) / 32, nsm=float(p.nsm or 0.0))
    if t == "PBAR":
        if p.i12:
            raise InputError(field, f"{where}: PBAR {p.pid}: I12 = {p.i12} ≠ 0 is not supported")
        return LineProperty(int(p.pid), t, int(p.mid), float(p.A), float(p.i1), float(p.i2), float(p.j),
                            _shear(p.k1), _shear(p.k2), float(p.nsm or 0.0))
    if t in ("PBARL", "PBEAML"):
        return _l_property(p, field, where)
    if t == "PBEAM":
        return _pbeam(p, field, where)
    raise InputError(field, f"{where}: property {p.pid} is a {t}, not a rod or beam property")


def _pbeam(p, field: str, where: str) -> LineProperty:
    if len(p.A) > 2 and not np.allclose(p.A[1:-1], p.A[0]):
        raise InputError(field, f"{where}: PBEAM {p.pid}: intermediate stations are not supported")
    if np.any(np.asarray(p.i12) != 0):
        raise InputError(field, f"{where}: PBEAM {p.pid}: I12 ≠ 0 is not supported")
    if any(getattr(p, k, 0.0) for k in ("n1a", "n2a", "n1b", "n2b", "m1a", "m2a", "m1b", "m2b")):
        raise InputError(field, f"{where}: PBEAM {p.pid}: neutral-axis or non-structural-mass offsets are not supported")
    k1 = None if p.k1 == 0 else float(p.k1)
    k2 = None if p.k2 == 0 else float(p.k2)
    return LineProperty(int(p.pid), "PBEAM", int(p.mid), float(p.A[0]), float(p.i1[0]), float(p.i2[0]),
                        float(p.j[0]), k1, k2, float(p.nsm[0]), "", float(p.A[-1]), float(p.i1[-1]),
                        float(p.i2[-1]), float(p.j[-1]), float(p.nsm[-1]))


def _section_of(shape: str, dim, pid: int, field: str, where: str, card: str):
    """(A, I1, I2, J, K1, K2) of a PBARL/PBEAML section (module docstring)."""
    d = [float(x) for x in dim]
    if shape == "ROD":
        r = d[0]
        A, I = np.pi * r**2, np.pi * r**4 / 4
        return A, I, I, 2 * I, 0.9, 0.9
    if shape in ("TUBE", "TUBE2"):
        ro, ri = (d[0], d[1]) if shape == "TUBE" else (d[0], d[0] - d[1])
        A, I = np.pi * (ro**2 - ri**2), np.pi * (ro**4 - ri**4) / 4
        return A, I, I, 2 * I, 0.5, 0.5
    if shape == "BOX":
        b, h, t1, t2 = d
        A = b * h - (b - 2 * t2) * (h - 2 * t1)
        I1 = (b * h**3 - (b - 2 * t2) * (h - 2 * t1) ** 3) / 12
        I2 = (h * b**3 - (h - 2 * t1) * (b - 2 * t2) ** 3) / 12
        J = 2 * t1 * t2 * (b - t2) ** 2 * (h - t1) ** 2 / (b * t2 + h * t1 - t2**2 - t1**2)
        return A, I1, I2, J, 2 * t2 * (h - 2 * t1) / A, 2 * t1 * (b - 2 * t2) / A
    if shape == "BAR":
        b, h = d
        lo, hi = min(b, h), max(b, h)
        J = hi * lo**3 * (1 / 3 - 0.21 * lo / hi * (1 - lo**4 / (12 * hi**4)))
        return b * h, b * h**3 / 12, h * b**3 / 12, J, 5 / 6, 5 / 6
    raise InputError(field, f"{where}: {card} {pid}: section type {shape} is not supported "
                            "(ROD, TUBE, TUBE2, BOX, BAR are)")


def _l_property(p, field: str, where: str) -> LineProperty:
    dims = np.atleast_2d(np.asarray(p.dim, float))
    if len(dims) > 2:
        raise InputError(field, f"{where}: {p.type} {p.pid}: intermediate stations are not supported")
    a = _section_of(p.beam_type, dims[0], p.pid, field, where, p.type)
    b = _section_of(p.beam_type, dims[-1], p.pid, field, where, p.type)
    nsm = np.atleast_1d(np.asarray(p.nsm, float))
    return LineProperty(int(p.pid), p.type, int(p.mid), a[0], a[1], a[2], a[3], a[4], a[5], float(nsm[0]),
                        p.beam_type, b[0], b[1], b[2], b[3], float(nsm[-1]))


def _scalars(model, field: str, where: str) -> tuple[ScalarElement, ...]:
    out = []
    for eid in sorted(model.elements):
        e = model.elements[eid]
        if e.type in SCALAR_TYPES:
            k = e.k if e.type == "CELAS2" else _scalar_prop(model, e, "PELAS", field, where).k
            out.append(_scalar(e, float(k)))
    for eid in sorted(model.masses):
        e = model.masses[eid]
        if e.type in ("CMASS1", "CMASS2"):
            m = e.mass if e.type == "CMASS2" else _scalar_prop(model, e, "PMASS", field, where).mass
            out.append(_scalar(e, float(m)))
    return tuple(out)


def _scalar_prop(model, e, kind: str, field: str, where: str):
    src = model.properties if kind == "PELAS" else model.properties_mass
    if e.pid not in src:
        raise InputError(field, f"{where}: {e.type} {e.eid} refers to {kind} {e.pid}, which the deck does not define")
    return src[e.pid]


def _scalar(e, value: float) -> ScalarElement:
    n = [int(x) if x else 0 for x in e.nodes]
    c = [int(x) if x else 0 for x in (e.c1, e.c2)]
    return ScalarElement(int(e.eid), e.type, value, n[0], c[0], n[1] if len(n) > 1 else 0, c[1])


def _point_masses(model) -> tuple[PointMass, ...]:
    out = []
    for eid in sorted(model.masses):
        e = model.masses[eid]
        if e.type == "CONM2":
            out.append(PointMass(int(eid), "CONM2", int(e.nid), int(e.cid), float(e.mass),
                                 np.asarray(e.X, float), np.asarray(e.I, float)))
        elif e.type == "CONM1":
            low = np.tril(np.asarray(e.mass_matrix, float))        # pyNastran fills the lower triangle only
            out.append(PointMass(int(eid), "CONM1", int(e.nid), int(e.cid), matrix=low + np.tril(low, -1).T))
    return tuple(out)


def _rigid(model, field: str, where: str) -> tuple[RigidElement, ...]:
    out = []
    for eid in sorted(model.rigid_elements):
        e = model.rigid_elements[eid]
        if e.type == "RBE2":
            out.append(RigidElement(int(eid), "RBE2", int(e.gn), tuple((int(g), str(e.cm)) for g in e.Gmi)))
        elif e.type == "RBAR":
            cna, cnb, cma, cmb = (str(x or "") for x in (e.cna, e.cnb, e.cma, e.cmb))
            if not cma and not cmb:       # QRG RBAR: blank CMA and CMB -> every DOF not in CNA/CNB
                cma = "".join(c for c in "123456" if c not in cna)
                cmb = "".join(c for c in "123456" if c not in cnb)
            if sorted(cna) == list("123456") and not cnb and not cma:
                out.append(RigidElement(int(eid), "RBAR", int(e.ga), ((int(e.gb), cmb),)))
            elif sorted(cnb) == list("123456") and not cna and not cmb:
                out.append(RigidElement(int(eid), "RBAR", int(e.gb), ((int(e.ga), cma),)))
            else:
                raise InputError(field, f"{where}: RBAR {eid}: independent DOFs split over both ends "
                                        f"(CNA {cna or '-'}, CNB {cnb or '-'}) are not supported")
    return tuple(out)


def _case_value(model, name: str):
    """The case control's ``name`` value: of the modes subcase (ANALYSIS = MODES), else the first subcase,
    else the global case; None without one."""
    ccd = model.case_control_deck
    if ccd is None:
        return None
    subs = ccd.subcases
    ordered = [subs[k] for k in sorted(subs) if k > 0]
    has = lambda sub, key: bool(sub.has_parameter(key)[0])     # noqa: E731  (pyNastran returns a list)
    modes = [s for s in ordered if has(s, "ANALYSIS") and str(s.get_parameter("ANALYSIS")[0]).upper() == "MODES"]
    for sub in modes[:1] + ordered[:1] + ([subs[0]] if 0 in subs else []):
        if has(sub, name):
            return sub.get_parameter(name)[0]
    return None


def _spc(model, field: str, where: str) -> tuple[tuple[tuple[int, str], ...], int | None]:
    """(grid, components) of the case's SPC set (SPCADD resolved) plus every GRID's PS; without a set in
    the case control, every SPC set."""
    sid = _case_value(model, "SPC")
    sets = sorted(set(model.spcs) | set(model.spcadds))
    if sid is None:
        chosen = sets
    else:
        sid = int(sid)
        if sid not in sets:
            raise InputError(field, f"{where}: the case control selects SPC = {sid}, which the deck does not define")
        chosen = [sid]
    out: list[tuple[int, str]] = []

    def add(s: int, depth: int = 0) -> None:
        for card in model.spcadds.get(s, ()):
            for sub in card.sets:
                add(int(sub), depth + 1)
        for card in model.spcs.get(s, ()):
            comps = card.components if isinstance(card.components, list) else [card.components] * len(card.nodes)
            out.extend((int(n), str(c)) for n, c in zip(card.nodes, comps) if n)

    for s in chosen:
        add(s)
    out += [(int(g), str(n.ps)) for g, n in sorted(model.nodes.items()) if n.ps]
    return tuple(out), (sid if sid is not None else (sets[0] if len(sets) == 1 else None))


def _suport(model) -> tuple[tuple[int, str], ...]:
    out = []
    for card in model.suport:
        out += [(int(n), str(c)) for n, c in zip(card.nodes, card.Cs)]
    for card in model.suport1.values():
        out += [(int(n), str(c)) for n, c in zip(card.nodes, card.Cs)]
    return tuple(out)


def _unsupported(model) -> dict[str, int]:
    """Card types that would enter M or K (or constrain DOFs) and that cmsoc does not build, with counts."""
    out: dict[str, int] = {}

    def count(t: str) -> None:
        out[t] = out.get(t, 0) + 1

    for e in model.elements.values():
        if e.type not in LINE_TYPES + SCALAR_TYPES + IGNORED_ELEMENTS:
            count(e.type)
    for e in model.masses.values():
        if e.type not in MASS_TYPES:
            count(e.type)
    for e in model.rigid_elements.values():
        if e.type not in RIGID_TYPES:
            count(e.type)
    for name in ("nsms", "nsmadds"):
        for cards in getattr(model, name, {}).values():
            for c in cards:
                count(c.type)
    if _case_value(model, "MPC") is not None:
        for cards in model.mpcs.values():
            for c in cards:
                count(c.type)
    for key in ("K2GG", "M2GG", "K42GG"):
        if _case_value(model, key) is not None and model.dmig:
            out[f"DMIG (via {key})"] = len(model.dmig)
    return out


def _ignored(model) -> dict[str, int]:
    built = set(LINE_TYPES + SCALAR_TYPES + MASS_TYPES + RIGID_TYPES) | {
        "GRID", "SPOINT", "PROD", "PTUBE", "PBAR", "PBARL", "PBEAM", "PBEAML", "PELAS", "PMASS", "MAT1",
        "SPC", "SPC1", "SPCADD", "SUPORT", "SUPORT1", "CORD1R", "CORD1C", "CORD1S", "CORD2R", "CORD2C",
        "CORD2S", "ENDDATA"}
    return {t: n for t, n in sorted(model.card_count.items()) if t not in built}


# -- checks -----------------------------------------------------------------------------------------
def check_deck(deck: NastranDeck, field: str = "model.bdf") -> None:
    """Refuse what cmsoc cannot build (every such card type with its count) and oversized decks."""
    where = deck.path.name
    if deck.unsupported:
        listed = ", ".join(f"{t} ({n})" for t, n in sorted(deck.unsupported.items()))
        raise InputError(field, f"{where}: cannot build {listed}: give matrices = ... (an OP4/OP2 with MAA/KAA) "
                                "or remove them")
    if deck.n_dof > MAX_DOFS:
        raise InputError(field, f"{where}: {len(deck.grid_ids):,} grids and {len(deck.spoints):,} scalar points "
                                f"make {deck.n_dof:,} DOFs, above the limit of {MAX_DOFS:,} DOFs")
    if not deck.elements and not deck.scalars:
        raise InputError(field, f"{where}: the deck has no element cmsoc builds (rods, bars, beams, springs)")
    known = set(int(g) for g in deck.grid_ids)
    for what, pairs in (("SPC", deck.spc), ("SUPORT", deck.suport)):
        for g, _ in pairs:
            if g not in known and g not in deck.spoints:
                raise InputError(field, f"{where}: {what} on GRID {g}, which the deck does not define")
    for r in deck.rigid:
        for g in (r.master, *(d for d, _ in r.dependent)):
            if g not in known:
                raise InputError(field, f"{where}: {r.type} {r.eid} refers to GRID {g}, which the deck does not define")
    for pm in deck.point_masses:
        if pm.grid not in known:
            raise InputError(field, f"{where}: {pm.type} {pm.eid} refers to GRID {pm.grid}, which the deck does not define")
        if pm.cid > 0 and pm.cid not in deck.coords:
            raise InputError(field, f"{where}: {pm.type} {pm.eid} refers to coordinate system {pm.cid}, which the "
                                    "deck does not define")


# -- geometry ---------------------------------------------------------------------------------------
def section_name(el: LineElement) -> str:
    return f"CONROD{el.eid}" if el.type == "CONROD" else f"P{el.pid}"


def _prop(deck: NastranDeck, el: LineElement) -> LineProperty:
    return deck.properties[-el.eid if el.type == "CONROD" else el.pid]


def deck_geometry(deck: NastranDeck) -> tuple[Mesh, dict[str, Section]]:
    """The mesh (nodes: GRID ids as strings, basic coordinates; one line ``"E<eid>"`` per rod, bar or
    beam) and the sections by name (``"P<pid>"``, ``"CONROD<eid>"``): E, G, ρ, A, Iz = I1, Iy = I2, J
    (end A of a tapered property) and the yield stress (MAT1 ST, else SC).  A rod has no bending
    stiffness in the model; its section gets Iz = Iy = J/2 (a circular section's, exact for CTUBE), used
    only by the capacity check's Euler load.

    :func:`~cmsoc.model.mesh.mesh_elements` refuses coincident grids and two elements on one pair of
    grids, both legal in Nastran: the mesh is then built directly, with the same lines.
    """
    nodes = {str(int(g)): deck.xyz[k] for k, g in enumerate(deck.grid_ids)}
    elems = [(f"E{el.eid}", str(el.nodes[0]), str(el.nodes[1]), section_name(el)) for el in deck.elements]
    sections = {}
    for el in deck.elements:
        name = section_name(el)
        if name not in sections:
            p = _prop(deck, el)
            m = deck.materials[p.mid]
            rod = el.type in ("CROD", "CONROD", "CTUBE")
            I1, I2 = (p.J / 2, p.J / 2) if rod else (p.I1, p.I2)
            sections[name] = Section(E=m.E, density=m.rho, area=p.A, Iz=I1, Iy=I2, J=p.J, G=m.G,
                                     yield_stress=m.yield_stress)
    try:
        mesh = mesh_elements(nodes, elems, field="model.bdf", nodes_field="model.bdf")
    except InputError:
        mesh = _direct_mesh(nodes, elems)
    return mesh, sections


def _direct_mesh(nodes: dict[str, np.ndarray], elems) -> Mesh:
    from .mesh import Line

    labels = tuple(nodes)
    index = {lab: k + 1 for k, lab in enumerate(labels)}
    conn = np.array([(index[i], index[j]) for _, i, j, _ in elems], dtype=np.int64).reshape(-1, 2)
    lines = tuple(Line(e, i, j, s, (index[i], index[j]), (e,), name) for e, (name, i, j, s) in enumerate(elems))
    return Mesh(np.array([nodes[k] for k in labels], float).reshape(-1, 3), conn, tuple(s for *_, s in elems),
                {}, lines, labels)


# -- assembly ---------------------------------------------------------------------------------------
def build_nastran(path: Path, title: str = "", field: str = "model.bdf") -> FEModel:
    """Read, check and assemble a deck (:func:`read_deck`, :func:`check_deck`, :func:`assemble_deck`)."""
    deck = read_deck(path, field)
    check_deck(deck, field)
    return assemble_deck(deck, title, field)


def assemble_deck(deck: NastranDeck, title: str = "", field: str = "model.bdf") -> FEModel:
    """The :class:`FEModel` (``kind="nastran"``) of a checked deck: M = Tᵀ M_full T, K = Tᵀ K_full T
    over the independent DOFs (module docstring), WTMASS on every mass."""
    index = _grid_index(deck.grid_ids)
    n_grid = len(deck.grid_ids)
    n_full = deck.n_dof
    ke, me, edofs = _line_matrices(deck, index, field)
    K, M = assemble(n_full, edofs, ke, me) if len(ke) else (sp.csr_matrix((n_full, n_full)),) * 2
    Ks, Ms = _scalar_matrices(deck, index, n_full)
    K = (K + Ks).tocsr()
    M = ((M + Ms + _point_mass_matrix(deck, index, n_full)) * deck.wtmass).tocsr()
    check_magnitude(K, field, "the stiffness is out of range; check the units")
    check_magnitude(M, field, "the mass is out of range; check the units (and PARAM WTMASS)")
    Tg = _g_transform(deck)
    fixed, depends = _constraints(deck, index, field)
    Tc, owner = constraint_matrix(n_full, fixed, depends)
    T = (Tg @ Tc).tocsr()
    Kr, Mr = (T.T @ K @ T).tocsr(), (T.T @ M @ T).tocsr()
    keep = _not_empty(Kr, Mr, owner, n_grid)
    T, owner = T[:, keep].tocsr(), owner[keep]
    Kr, Mr = Kr[keep][:, keep].tocsr(), Mr[keep][:, keep].tocsr()
    mesh, sections = deck_geometry(deck)
    labels = tuple(f"{int(g)}.{d}" for g in deck.grid_ids for d in NODE_DOFS) + tuple(f"{s}.s" for s in deck.spoints)
    translational = np.concatenate([np.tile([True] * 3 + [False] * 3, n_grid), np.zeros(len(deck.spoints), bool)])
    return FEModel(kind="nastran", mass=Mr, stiffness=Kr, full_dof_labels=labels, transform=T, dof_owner=owner,
                   mesh=mesh, node_dofs=NODE_DOFS, translational=translational,
                   element_stiffness=ke if len(ke) else None, element_dofs=edofs if len(ke) else None,
                   supported=bool(len(deck.spc)) and free_rigid_motions(deck, T) == 0, rigid_body_limit=6, title=title or deck.path.stem,
                   sections=sections)


def _dof_index(index: Mapping[int, int], deck: NastranDeck, g: int, c: int) -> int:
    """Full (= g-set) index of component c (1..6; 0 for a scalar point) of grid or scalar point g."""
    if c == 0:
        return 6 * len(deck.grid_ids) + deck.spoints.index(g)
    return 6 * index[g] + c - 1


def _line_matrices(deck: NastranDeck, index, field: str):
    """Basic element stiffness and mass (n_e, 12, 12) and full DOFs (n_e, 12) of every line element,
    in the order of ``deck.elements`` (the mesh lines)."""
    n = len(deck.elements)
    ke, me = np.zeros((n, 12, 12)), np.zeros((n, 12, 12))
    conn = np.array([[index[a], index[b]] for a, b in (el.nodes for el in deck.elements)], dtype=np.int64).reshape(-1, 2)
    edofs = (conn[:, :, None] * 6 + np.arange(6)).reshape(n, 12)
    groups: dict[tuple[str, int], list[int]] = {}
    for e, el in enumerate(deck.elements):
        groups.setdefault((el.type, el.eid if el.type == "CONROD" else el.pid), []).append(e)
    for (etype, _), idx in groups.items():
        idx = np.array(idx)
        els = [deck.elements[i] for i in idx]
        p = _prop(deck, els[0])
        mat = deck.materials[p.mid]
        xa, xb = deck.xyz[conn[idx, 0]], deck.xyz[conn[idx, 1]]
        if etype in ("CROD", "CONROD", "CTUBE"):
            _check_lengths(xa, xb, els, field, deck)
            ones = np.ones(len(idx))
            ke[idx], me[idx] = ne.rod_matrices(xa, xb, mat.E * p.A * ones, mat.G * p.J * ones,
                                               (mat.rho * p.A + p.nsm) * ones, deck.coupmass)
        else:
            ke[idx], me[idx] = _bar_matrices(deck, els, p, mat, xa, xb, field)
    return ke, me, edofs


def _check_lengths(xa, xb, els, field: str, deck: NastranDeck) -> None:
    L = np.linalg.norm(xb - xa, axis=1)
    scale = max(float(np.abs(deck.xyz).max()), 1.0)
    bad = np.flatnonzero(L <= 1e-12 * scale)
    if bad.size:
        el = els[int(bad[0])]
        raise InputError(field, f"{deck.path.name}: {el.type} {el.eid} has zero length")


def _taper(a: float, b: float, xi: np.ndarray, power: int) -> np.ndarray:
    """Property at ξ between its end values: linear, or (linear in a^(1/power))^power (TAPER)."""
    if TAPER == "linear" or a == b or a <= 0 or b <= 0:
        return a + (b - a) * xi
    ra, rb = a ** (1 / power), b ** (1 / power)
    return (ra + (rb - ra) * xi) ** power


def _bar_matrices(deck: NastranDeck, els, p: LineProperty, mat: Material, xa, xb, field: str):
    """CBAR/CBEAM elements of one property (see :mod:`cmsoc.model.nastran_elements`)."""
    wa = np.array([el.wa for el in els])
    wb = np.array([el.wb for el in els])
    v = np.array([el.orientation for el in els])
    pa, pb = xa + wa, xb + wb
    _check_lengths(pa, pb, els, field, deck)
    lam, L, ok = ne.line_axes(pa, pb, v)
    bad = np.flatnonzero(ok <= PARALLEL_RTOL)
    if bad.size:
        el = els[int(bad[0])]
        raise InputError(field, f"{deck.path.name}: {el.type} {el.eid}: the orientation vector is parallel to the element")
    xi, wts = ne.gauss()
    n = len(els)
    prop_at = lambda a, b, pw: np.tile(_taper(a, b if b is not None else a, xi, pw), (n, 1))   # noqa: E731
    A = prop_at(p.A, p.A_b, 2)
    I1, I2, J = prop_at(p.I1, p.I1_b, 4), prop_at(p.I2, p.I2_b, 4), prop_at(p.J, p.J_b, 4)
    inf = np.full_like(A, np.inf)
    GA1 = inf if p.K1 is None or mat.G == 0 else p.K1 * A * mat.G
    GA2 = inf if p.K2 is None or mat.G == 0 else p.K2 * A * mat.G
    k = ne.flexibility_stiffness(L, xi, wts, mat.E * A, mat.G * J, mat.E * I1, mat.E * I2, GA1, GA2)
    released = np.zeros((n, 12), bool)
    for e, el in enumerate(els):
        for off, pins in ((0, el.pa), (6, el.pb)):
            for c in pins:
                released[e, off + int(c) - 1] = True
    k = ne.condense_pins(k, released)
    m = _bar_mass(deck, els, p, mat, L, xi, wts, A, I1, I2)
    Tr = ne.end_transform(lam, wa, wb)
    return ne.to_basic(k, Tr), ne.to_basic(m, Tr)


def _bar_mass(deck: NastranDeck, els, p: LineProperty, mat: Material, L, xi, wts, A, I1, I2):
    """Local mass: lumped ends ∫ m(x)(1 − ξ) dx and ∫ m(x) ξ dx with m = ρA(x) + NSM(x) (uniform: mL/2),
    CBEAM torsion ∫ ρJ(x)(1 − ξ) dx ...; coupled from the mean mass per length."""
    nsm = p.nsm + ((p.nsm_b if p.nsm_b is not None else p.nsm) - p.nsm) * xi
    mpl = mat.rho * A + nsm[None, :]
    beam = els[0].type == "CBEAM"
    jpl = mat.rho * (I1 + I2) if beam else np.zeros_like(A)
    end = lambda f, w: (f * (w * wts)[None, :]).sum(axis=1) * L          # noqa: E731
    if not deck.coupmass:
        return ne.bar_mass_local(L, end(mpl, 1 - xi), end(mpl, xi), end(jpl, 1 - xi), end(jpl, xi), False)
    mean = (mpl * wts[None, :]).sum(axis=1)
    jmean = (jpl * wts[None, :]).sum(axis=1) if beam else None
    return ne.bar_mass_local(L, None, None, None, None, True, mean, jmean)


def _component_vector(deck: NastranDeck, index, g: int, c: int) -> tuple[np.ndarray, np.ndarray]:
    """Full indices and weights of a unit motion of component c of g (its CD axis in basic)."""
    if c == 0:
        return np.array([_dof_index(index, deck, g, 0)]), np.array([1.0])
    k = index[g]
    base = 6 * k + (0 if c <= 3 else 3)
    return base + np.arange(3), deck.cd_axes[k][:, (c - 1) % 3]


def _scalar_matrices(deck: NastranDeck, index, n_full: int):
    """CELAS/CMASS: value·(d₁ − d₂)(d₁ − d₂)ᵀ, d the components' directions (grid 0: ground)."""
    out = {"K": ([], [], []), "M": ([], [], [])}
    for s in deck.scalars:
        idx, w = [], []
        for g, c, sign in ((s.g1, s.c1, 1.0), (s.g2, s.c2, -1.0)):
            if g == 0:
                continue
            if (c == 0) != (g in deck.spoints) or (c and g not in index):
                raise InputError("model.bdf", f"{deck.path.name}: {s.type} {s.eid}: grid/scalar point {g} "
                                              f"component {c} does not exist")
            i, ww = _component_vector(deck, index, g, c)
            idx.append(i)
            w.append(sign * ww)
        if not idx:
            continue
        i, ww = np.concatenate(idx), np.concatenate(w)
        rows, cols, vals = out["K" if s.type.startswith("CELAS") else "M"]
        rows.append(np.repeat(i, len(i)))
        cols.append(np.tile(i, len(i)))
        vals.append(s.value * np.outer(ww, ww).ravel())
    mats = []
    for key in ("K", "M"):
        rows, cols, vals = out[key]
        mats.append(sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                                  shape=(n_full, n_full)).tocsr() if vals else sp.csr_matrix((n_full, n_full)))
    return mats[0], mats[1]


def _point_mass_matrix(deck: NastranDeck, index, n_full: int) -> sp.csr_matrix:
    """CONM2 (QRG CONM2: inertia [[I11, −I21, −I31], [−I21, I22, −I32], [−I31, −I32, I33]] about the CG in
    CID, offset X in CID; CID −1: X the CG's basic position), carried to the grid by u_cg = u + θ × r;
    CONM1: the 6 × 6 matrix in CID."""
    rows, cols, vals = [], [], []
    for pm in deck.point_masses:
        k = index[pm.grid]
        R = np.eye(3) if pm.cid <= 0 else _cd_axes(deck.coords[pm.cid], deck.xyz[k])
        R6 = np.kron(np.eye(2), R)
        if pm.type == "CONM1":
            m6 = R6 @ pm.matrix @ R6.T
        else:
            i11, i21, i22, i31, i32, i33 = pm.inertia
            inertia = np.array([[i11, -i21, -i31], [-i21, i22, -i32], [-i31, -i32, i33]])
            r = pm.offset - deck.xyz[k] if pm.cid == -1 else R @ pm.offset
            mc = np.zeros((6, 6))
            mc[:3, :3] = pm.mass * np.eye(3)
            mc[3:, 3:] = R @ inertia @ R.T
            G = ne.rigid_offset(r[None])[0]
            m6 = G.T @ mc @ G
        dofs = 6 * k + np.arange(6)
        rows.append(np.repeat(dofs, 6))
        cols.append(np.tile(dofs, 6))
        vals.append(m6.ravel())
    if not vals:
        return sp.csr_matrix((n_full, n_full))
    return sp.coo_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                         shape=(n_full, n_full)).tocsr()


def _g_transform(deck: NastranDeck) -> sp.csr_matrix:
    """u_basic = T_g u_g: block-diagonal CD axes per grid (translations and rotations), 1 per SPOINT."""
    n_grid = len(deck.grid_ids)
    blocks = np.repeat(deck.cd_axes, 2, axis=0)                              # (2 n_grid, 3, 3)
    Tg = sp.block_diag(list(blocks), format="csr") if n_grid else sp.csr_matrix((0, 0))
    return sp.block_diag([Tg, sp.identity(len(deck.spoints))], format="csr") if deck.spoints else Tg


def _constraints(deck: NastranDeck, index, field: str):
    """Fixed g-set DOFs (SPC, PS) and the rigid elements' dependent DOFs as g-set combinations:
    u_d = R_dᵀ [[I, −[r×]], [0, I]] R_m u_m (r = x_d − x_m, R the CD axes), rows of the components CM."""
    where = deck.path.name
    fixed = np.zeros(deck.n_dof, bool)
    for g, comps in deck.spc:
        for c in comps:
            if c in "123456" or (c == "0" and g in deck.spoints):
                fixed[_dof_index(index, deck, g, 0 if g in deck.spoints else int(c))] = True
    depends: dict[int, list[tuple[int, float]]] = {}
    for r in deck.rigid:
        km = index[r.master]
        Rm = np.kron(np.eye(2), deck.cd_axes[km])
        for g, comps in r.dependent:
            kd = index[g]
            Rd = np.kron(np.eye(2), deck.cd_axes[kd])
            W = Rd.T @ ne.rigid_offset((deck.xyz[kd] - deck.xyz[km])[None])[0] @ Rm
            for c in comps:
                j = 6 * kd + int(c) - 1
                if j in depends:
                    raise InputError(field, f"{where}: {r.type} {r.eid}: {g}.{NODE_DOFS[int(c) - 1]} is already "
                                            "dependent on another rigid element")
                if fixed[j]:
                    raise InputError(field, f"{where}: {r.type} {r.eid}: {g}.{NODE_DOFS[int(c) - 1]} is both "
                                            "constrained (SPC) and dependent")
                row = W[int(c) - 1]
                depends[j] = [(6 * km + i, float(row[i])) for i in range(6) if row[i] != 0.0]
    return fixed, depends


def constraint_matrix(n: int, fixed: np.ndarray, depends: Mapping[int, list[tuple[int, float]]]):
    """T (n × n_independent) and the independent indices (:func:`cmsoc.model.base.linear_constraints`);
    a cycle of rigid elements is an InputError naming the deck."""
    try:
        return linear_constraints(n, fixed, depends)
    except ValueError:
        raise InputError("model.bdf", "the rigid elements make a DOF depend on itself (a cycle)") from None


def _not_empty(K: sp.csr_matrix, M: sp.csr_matrix, owner: np.ndarray, n_grid: int) -> np.ndarray:
    """Mask of the independent DOFs that have mass or stiffness (diagonal above EMPTY_RTOL of the largest of
    its kind: translations, rotations, scalar points)."""
    kind = np.where(owner >= 6 * n_grid, 2, (owner % 6) // 3)
    keep = np.zeros(len(owner), bool)
    for A in (K, M):
        d = np.abs(A.diagonal())
        for k in range(3):
            sel = kind == k
            if sel.any():
                keep[sel] |= d[sel] > EMPTY_RTOL * max(float(d[sel].max()), 1e-300)
    return keep


def free_rigid_motions(deck: NastranDeck, T: sp.csr_matrix) -> int:
    """How many rigid-body motions of the whole structure (u = a + θ × x, θ at every grid) the constraints
    leave possible: the dimension of {c : R c ∈ range(T)}, R the six rigid-body vectors over the full DOFs.

    A deck whose SPCs are symmetry conditions (bah_wing: plunge and pitch free) or that has SUPORT
    (ha144d) is *free* in those motions: ``supported`` is then False, so :mod:`cmsoc.modal` accepts its
    rigid-body modes (at most ``rigid_body_limit`` = 6).
    """
    n_grid = len(deck.grid_ids)
    if T.shape[1] == 0:
        return 0
    R = np.zeros((deck.n_dof, 6))
    x = deck.xyz - deck.xyz.mean(axis=0)
    for k in range(3):
        R[k:6 * n_grid:6, k] = 1.0
        R[3 + k:6 * n_grid:6, 3 + k] = 1.0
        e = np.eye(3)[k]
        R[np.arange(6 * n_grid).reshape(n_grid, 6)[:, :3], 3 + k] = np.cross(e, x)
    TtT = (T.T @ T).tocsc()
    from scipy.sparse.linalg import splu

    q = splu(TtT).solve(np.asarray(T.T @ R))         # least squares: TᵀT q = Tᵀ R (T has full column rank)
    sv = np.linalg.svd((R - T @ q) / np.linalg.norm(R, axis=0), compute_uv=False)
    return int(np.sum(sv <= RIGID_MOTION_RTOL))
