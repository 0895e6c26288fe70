"""Nastran bulk data built by cmsoc (model/nastran.py) against the f06 of public decks, a native model
and hand numbers.

The decks are read in ../shared/data/nastran (``helpers.shared_data``, skipped without); the small decks
are written here into tmp_path.
"""

from __future__ import annotations

import numpy as np
import pytest

from cmsoc.actuators import between
from cmsoc.capacity import member_capacity
from cmsoc.errors import InputError
from cmsoc.model import nastran
from cmsoc.model.f06 import compare_modes, read_real_eigenvalues
from cmsoc.model.frame import PointMass, Support, build_frame
from cmsoc.model.mesh import mesh_elements
from cmsoc.model.nastran import build_nastran, read_deck
from cmsoc.model.section import Section
from helpers import dense_omega2, shared_data

# The f06 prints 7 significant digits of ω²: a match claims 1e-6 relative.
F06_RTOL = 1e-6
# The same truss natively and from a deck: only rounding differs.
NATIVE_RTOL = 1e-10

DECKS = {   # name: (deck, f06, f06 modes, rigid modes)
    "beam_modes": (("beam_modes", "beam_modes.dat"), ("beam_modes", "beam_modes.f06"), 10, 0),
    "pt145": (("pt145", "pt145.bdf"), ("pt145", "pt145.f06"), 30, 0),
    "bah_wing": (("bah_wing", "bah_plane.bdf"), ("bah_wing", "bah_plane.f06"), 8, 2),
    "ha144d": (("ha144d", "ha144ds_fixed.bdf"), ("ha144d", "ha144ds.f06"), 21, 3),
    "ha144d_antisym": (("ha144d_antisym", "ha144da_fixed.bdf"), ("ha144d_antisym", "ha144da.f06"), 16, 3),
    "pyyeti_full": (("pyyeti_full", "full.dat"), ("pyyeti_full", "full.out"), 278, 6),
    "fmondsp_glider": (("fmondsp_glider", "fmondsp.dat"), ("fmondsp_glider", "fmondsp.f06"), 18, 6),
}


omega2 = dense_omega2


@pytest.mark.parametrize("name", sorted(DECKS))
def test_deck_matches_f06(name):
    deck, f06, n_modes, n_rigid = DECKS[name]
    model = build_nastran(shared_data("nastran", *deck))
    table = read_real_eigenvalues(shared_data("nastran", *f06))
    assert table.count == n_modes
    cmp = compare_modes(omega2(model), table)
    assert cmp.count == n_modes
    assert int(cmp.rigid.sum()) == n_rigid
    assert cmp.rigid_ok, cmp.to_dict()
    assert cmp.worst <= F06_RTOL, cmp.to_dict()
    assert model.kind == "nastran" and model.node_dofs == nastran.NODE_DOFS


@pytest.mark.parametrize("name", ["bah_wing", "ha144d", "pt145"])
def test_modal_analysis_copes(name):
    """cmsoc's own modal stage on the decks: symmetry SPCs (bah_wing) and SUPORT (ha144d) leave rigid
    motions free, so the model is not ``supported`` and its rigid modes are accepted."""
    from cmsoc.modal import modal_analysis

    deck, f06, n_modes, n_rigid = DECKS[name]
    model = build_nastran(shared_data("nastran", *deck))
    assert model.supported == (n_rigid == 0)
    modes = modal_analysis(model, n_modes)
    cmp = compare_modes(modes.omega**2, read_real_eigenvalues(shared_data("nastran", *f06)))
    assert int(cmp.rigid.sum()) == n_rigid and cmp.rigid_ok and cmp.worst <= F06_RTOL


def test_solid_shell_bar_refused_naming_cards():
    path = shared_data("nastran", "solid_shell_bar", "mode_solid_shell_bar.bdf")
    with pytest.raises(InputError) as err:
        build_nastran(path)
    msg = str(err.value)
    for card in ("CHEXA (1)", "CPENTA (2)", "CQUAD4 (4)", "CTETRA (2)", "CTRIA3 (8)"):
        assert card in msg
    assert "mode_solid_shell_bar.bdf" in msg and "matrices" in msg and "Traceback" not in msg


def test_f06_reads_the_table_before_augmentation():
    t = read_real_eigenvalues(shared_data("nastran", "pt145", "pt145.f06"))
    assert "BEFORE AUGMENTATION" in t.subtitle
    assert t.eigenvalue[6] == pytest.approx(7.468511e7)          # after augmentation: 7.676654e7
    assert t.generalized_mass[0] == pytest.approx(2.677916e-05)
    full = read_real_eigenvalues(shared_data("nastran", "pyyeti_full", "full.out"))   # over 6 pages
    assert full.count == 278 and list(full.mode) == list(range(1, 279))


def test_deck_reports_suport_wtmass_and_cd():
    ha = read_deck(shared_data("nastran", "ha144d", "ha144ds_fixed.bdf"))
    assert ha.wtmass == pytest.approx(0.031081) and ha.suport == ((90, "135"),) and ha.spc_set == 2
    pt = read_deck(shared_data("nastran", "pt145", "pt145.bdf"))
    assert pt.coupmass and set(pt.cd) == {1}
    c, s = np.cos(np.radians(15)), np.sin(np.radians(15))
    np.testing.assert_allclose(pt.cd_axes[0], [[c, s, 0], [-s, c, 0], [0, 0, 1]], atol=1e-5)
    model = build_nastran(shared_data("nastran", "pt145", "pt145.bdf"))
    # a CD grid's independent DOF is its CD component: the column of T is the CD axis in basic
    j = model.dof_labels.index("2.uz")
    np.testing.assert_allclose(model.transform[:, j].toarray().ravel()[6:9], [0, 0, 1], atol=1e-12)
    assert "2.ux" not in model.dof_labels           # PS 126 fixes CD components 1, 2, 6


# -- small decks written here ------------------------------------------------------------------------
TOWER_BASE = [(1, 0, 0, 0), (2, 1, 0, 0), (3, 1, 1, 0), (4, 0, 1, 0)]
TOWER_TOP = [(5, 0, 0, 1), (6, 1, 0, 1), (7, 1, 1, 1), (8, 0, 1, 1)]
TOWER_BARS = [(1, 5), (2, 6), (3, 7), (4, 8), (5, 6), (6, 7), (7, 8), (8, 5), (1, 6), (2, 7), (3, 8), (4, 5), (5, 7)]
TOWER_MASS = {5: 10.0, 6: 12.0, 7: 9.0, 8: 11.0}
E_STEEL, AREA = 2.1e11, 1.0e-4


def _tower_deck(tmp_path):
    """The truss in a deck: the top grids given in a rotated CORD2R (CP) and displaced in it (CD), so the
    CP and CD paths are exercised; rods massless (RHO 0), the mass on CONM2s."""
    # CORD2R 1: origin (0, 0, 1), z along basic z, x along basic y: local (a, b, c) -> basic (-b, a, 1 + c).
    lines = ["SOL 103", "CEND", "SPC = 1", "BEGIN BULK", "CORD2R,1,,0.,0.,1.,0.,0.,2.", ",0.,1.,1."]
    lines += [f"GRID,{g},,{x:.1f},{y:.1f},{z:.1f}" for g, x, y, z in TOWER_BASE]
    lines += [f"GRID,{g},1,{y:.1f},{-x:.1f},0.,1" for g, x, y, z in TOWER_TOP]
    lines += [f"CROD,{k + 1},1,{a},{b}" for k, (a, b) in enumerate(TOWER_BARS)]
    lines += ["PROD,1,1,1.e-4,0.", "MAT1,1,2.1e11,,0.3,0.", "SPC1,1,123456,1,2,3,4"]
    lines += [f"CONM2,{100 + g},{g},,{m}" for g, m in TOWER_MASS.items()]
    lines.append("ENDDATA")
    path = tmp_path / "tower.bdf"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def test_rod_truss_matches_native_frame3d(tmp_path):
    """Exact by construction: frame3d members with I = J = 0 have the rod's axial stiffness EA/L and no
    other; pinning every rotation natively removes what the deck's empty rotations (no mass, no
    stiffness) drop; the mass is on point masses in both, so no element mass convention enters."""
    model = build_nastran(_tower_deck(tmp_path))
    nodes = {str(g): np.array([x, y, z], float) for g, x, y, z in TOWER_BASE + TOWER_TOP}
    mesh = mesh_elements(nodes, [("", str(a), str(b), "rod") for a, b in TOWER_BARS])
    sec = {"rod": Section(E=E_STEEL, density=0.0, area=AREA, Iz=0.0, Iy=0.0, J=0.0, G=8e10)}
    idx = {str(g): k + 1 for k, (g, *_) in enumerate(TOWER_BASE + TOWER_TOP)}
    supports = [Support(idx[str(g)], ("ux", "uy", "uz", "rx", "ry", "rz")) for g, *_ in TOWER_BASE]
    supports += [Support(idx[str(g)], ("rx", "ry", "rz")) for g, *_ in TOWER_TOP]
    native = build_frame("frame3d", mesh, sec, supports, [PointMass(idx[str(g)], m) for g, m in TOWER_MASS.items()])
    ours, ref = omega2(model), np.sort(np.linalg.eigvals(np.linalg.solve(native.mass.toarray(), native.stiffness.toarray())).real)
    assert model.n_dof == native.n_dof == 12
    np.testing.assert_allclose(ours, ref, rtol=NATIVE_RTOL)
    np.testing.assert_allclose(model.mesh.coords[idx["6"] - 1], [1, 0, 1], atol=1e-12)   # CP resolved to basic
    assert [line.label for line in model.mesh.lines][:2] == ["E1", "E2"]


def _capacity_deck(tmp_path, prop: str):
    """Bulk data alone (no executive, case control or BEGIN BULK), as a punch file."""
    text = "\n".join(["GRID,1,,0.,0.,0.", "GRID,2,,2.,0.,0.", "GRID,3,,2.,1.5,0.",
                      f"{'CTUBE' if prop.startswith('PTUBE') else 'CROD'},1,7,1,2",
                      f"{'CTUBE' if prop.startswith('PTUBE') else 'CROD'},2,7,2,3", prop,
                      "MAT1,3,2.1e11,,0.3,7850.,,,", ",355.e6", "SPC1,1,123456,1", "SPC1,1,3456,2,3"]) + "\n"
    path = tmp_path / "rods.bdf"
    path.write_text(text, encoding="utf-8")
    return build_nastran(path)


def test_tube_capacity_hand_numbers(tmp_path):
    """PTUBE OD 0.05, T 0.005, L = 2 m, S355: σ_y A = 355e6·π(0.05² − 0.04²)/4 = 250.9 kN;
    π² E I / L² with I = π(0.05⁴ − 0.04⁴)/64 = 1.8113e-7 m⁴: 93.85 kN (governs)."""
    model = _capacity_deck(tmp_path, "PTUBE,7,3,0.05,0.005")
    cap = member_capacity(model, between(model, "a", "1", "2"))
    A = np.pi * (0.05**2 - 0.04**2) / 4
    I = np.pi * (0.05**4 - 0.04**4) / 64
    assert cap.member == "E1" and cap.section == "P7" and cap.length == pytest.approx(2.0)
    assert cap.yield_force == pytest.approx(355e6 * A, rel=1e-12) == pytest.approx(250_920.0, rel=1e-4)
    assert cap.buckling_force == pytest.approx(np.pi**2 * 2.1e11 * I / 4, rel=1e-12)
    assert cap.buckling_force == pytest.approx(93_854.5, rel=1e-5) and cap.governs == "buckling"


def test_prod_capacity_uses_j_over_two(tmp_path):
    """PROD A = 1e-3, J = 2e-7: Iz = Iy = J/2 = 1e-7 (circular section); member E2 is 1.5 m long."""
    model = _capacity_deck(tmp_path, "PROD,7,3,1.e-3,2.e-7")
    cap = member_capacity(model, between(model, "a", "2", "3"))
    assert cap.yield_force == pytest.approx(355e6 * 1e-3, rel=1e-12)
    assert cap.buckling_force == pytest.approx(np.pi**2 * 2.1e11 * 1e-7 / 1.5**2, rel=1e-12)


# -- refusals ---------------------------------------------------------------------------------------
def _deck(tmp_path, *cards: str):
    path = tmp_path / "bad.bdf"
    path.write_text("\n".join(["SOL 103", "CEND", "BEGIN BULK", "GRID,1,,0.,0.,0.", "GRID,2,,1.,0.,0.", *cards,
                               "ENDDATA"]) + "\n",
                    encoding="utf-8")
    return path


def test_missing_property_and_material_named(tmp_path):
    with pytest.raises(InputError, match="CROD 5 refers to property 9"):
        build_nastran(_deck(tmp_path, "CROD,5,9,1,2"))
    with pytest.raises(InputError, match="CROD 5 .*material 4"):
        build_nastran(_deck(tmp_path, "CROD,5,9,1,2", "PROD,9,4,1.0"))


def test_unparsable_deck_named_without_traceback(tmp_path):
    path = _deck(tmp_path, "CROD,5,9,1,2,banana,apple")
    with pytest.raises(InputError) as err:
        build_nastran(path)
    msg = str(err.value)
    assert "bad.bdf" in msg and "cannot read the deck" in msg and "\n" not in msg


def test_size_refused_before_assembly(tmp_path, monkeypatch):
    monkeypatch.setattr(nastran, "MAX_DOFS", 6)
    with pytest.raises(InputError, match="12 DOFs, above the limit of 6"):
        build_nastran(_deck(tmp_path, "CROD,5,9,1,2", "PROD,9,4,1.0", "MAT1,4,1.e7,,0.3,1."))
