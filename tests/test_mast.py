"""The mast of Chapter 6 (configs/mast.toml) against §6.1-6.3 of the thesis.

The thesis does not give the mast's bracing, so configs/mast.toml uses its own
(battens at every level, X-bracing in every other full bay, one diagonal per
face elsewhere; see the file's header).  The frequencies are therefore checked
within 3 % for the bending modes and 10 % for torsion (cmsoc.thesis.MAST_OMEGA),
the strain-energy shares (Table 6-2) and the structural indicators (Table 6-1)
qualitatively, by the orderings the thesis states, and the control stage
(Table 6-3) exactly where it does not depend on the bracing: the fully
actuated cases 1 and 2, whose poles follow from ω and the weights alone.
"""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from cmsoc import thesis as th
from cmsoc.cases import control_case, structural_case
from cmsoc.cli import main
from cmsoc.config import load_study
from cmsoc.modal import strain_energy_percent
from helpers import CONFIGS

MAST = CONFIGS / "mast.toml"
PLATE_RADIUS = th.MAST_PLATE_DIAMETER.printed / 2          # 162 mm diameter plate (§6.1)
PLATE_LINE = 'point_masses = [{ node = "p", mass = 2.4116, inertia = [0.00400085, 0.00400085, 0.00791126] }]'


@pytest.fixture(scope="module")
def controls(mast):
    return {c.name: control_case(mast, c) for c in mast.cases}


def tip(mast, dof: str) -> np.ndarray:
    """Components of modes 1-3 at a DOF of point p."""
    return mast.model.dof_vector(f"p.{dof}", dof) @ mast.modes.shapes[:, :3]


# -- model --------------------------------------------------------------------------------------
def test_geometry(mast):
    """§6.1 in the built model: 1820 mm long (70 mm half-bays + twelve 140 mm bays), chords on a
    140 x 100 mm isosceles triangle centred on the z axis, p at the centre of the plate above the top."""
    mesh = mast.model.mesh
    xyz = {k: mesh.coords[n - 1] for k, n in mesh.keypoint_nodes.items()}
    levels = np.unique(np.round([v[2] for k, v in xyz.items() if k != "p"], 9))
    half, bay = th.MAST_BAY.printed / 2, th.MAST_BAY.printed
    np.testing.assert_allclose(np.diff(levels), [half] + [bay] * th.MAST_BAYS + [half], atol=1e-12)
    th.MAST_LENGTH.check(levels[-1] - levels[0], "length")
    for i in range(len(levels)):
        s, n, e = xyz[f"s{i}"], xyz[f"n{i}"], xyz[f"e{i}"]
        assert s[2] == n[2] == e[2] == pytest.approx(levels[i])
        th.MAST_TRIANGLE_BASE.check(np.linalg.norm(n - s), "triangle base")      # along y
        assert abs(n[0] - s[0]) < 1e-12
        th.MAST_TRIANGLE_HEIGHT.check(e[0] - s[0], "triangle height")           # along x
        assert np.linalg.norm(e[:2] - 0.5 * (s + n)[:2] - [e[0] - s[0], 0]) < 1e-12   # isosceles: e on the axis
        assert (s + n + e)[:2] / 3 == pytest.approx([0.0, 0.0], abs=1e-12)       # centroid on the z axis
    assert xyz["p"] == pytest.approx([0.0, 0.0, levels[-1] + th.MAST_PLATE_THICKNESS.printed / 2])
    # the model is small: the dense solver, fast
    assert mast.modes.solver == "dense" and mast.model.n_dof < 1500


def test_plate_is_rigid(mast):
    """The plate is rigid: in every mode the top chord nodes move as points of the rigid body of p,
    u = u_p + θ_p × (x − x_p), to rounding."""
    m = mast.model
    mesh = m.mesh
    xp = mesh.coords[mesh.keypoint_nodes["p"] - 1]
    phi = mast.modes.shapes
    comp = lambda ref, d: m.dof_vector(f"{ref}.{d}", d) @ phi
    up = np.array([comp("p", d) for d in ("ux", "uy", "uz")])          # (3, n_modes)
    rp = np.array([comp("p", d) for d in ("rx", "ry", "rz")])
    scale = np.abs(up).max(axis=0)
    for node in ("s14", "n14", "e14"):
        r = mesh.coords[mesh.keypoint_nodes[node] - 1] - xp
        u = np.array([comp(node, d) for d in ("ux", "uy", "uz")])
        np.testing.assert_allclose(u, up + np.cross(rp.T, r).T, atol=1e-10 * scale.max())
        np.testing.assert_allclose(np.array([comp(node, d) for d in ("rx", "ry", "rz")]), rp, atol=1e-10 * scale.max())
    assert np.abs(rp[2, 2]) * PLATE_RADIUS > 10 * np.abs(up[:2, 2]).max()  # mode 3 twists the plate


@pytest.fixture(scope="module")
def bare_mast(tmp_path_factory):
    """The same mast without the plate's mass and inertia (the rigid links kept)."""
    text = MAST.read_text(encoding="utf-8")
    assert PLATE_LINE in text
    p = tmp_path_factory.mktemp("mast") / "mast.toml"
    p.write_text(text.replace(PLATE_LINE, 'point_masses = [{ node = "p", mass = 0.0, inertia = [0.0, 0.0, 0.0] }]'),
                 encoding="utf-8")
    return load_study(p)


def test_plate_mass_and_inertia(mast, bare_mast):
    """§6.1's 15 mm x 162 mm steel disc: the plate adds to the assembled mass matrix exactly its mass
    ρπr²t = 2.41 kg in the three translations of p and its centroidal inertia m(3r² + t²)/12,
    m(3r² + t²)/12, mr²/2 in the rotations, and nothing else; without it the mast is 2.4 times stiffer
    per mass in bending (ω1 = 127 against 54 rad/s)."""
    m = mast.model
    r, t = PLATE_RADIUS, th.MAST_PLATE_THICKNESS.printed
    mass = th.MAST_RHO.printed * math.pi * r**2 * t
    inertia = {"rx": mass * (3 * r**2 + t**2) / 12, "ry": mass * (3 * r**2 + t**2) / 12, "rz": mass * r**2 / 2}
    dM = (m.mass - bare_mast.model.mass).toarray()
    total = 0.0
    for d in ("ux", "uy", "uz", "rx", "ry", "rz"):
        e = m.dof_vector(f"p.{d}", d)
        ref = inertia.get(d, mass)
        assert e @ dM @ e == pytest.approx(ref, rel=1e-5), d
        total += ref
    assert np.abs(dM).sum() == pytest.approx(total, rel=1e-5)          # nothing elsewhere
    assert (m.stiffness - bare_mast.model.stiffness).count_nonzero() == 0
    assert np.all(bare_mast.modes.omega[:3] > 1.5 * mast.modes.omega[:3])


@pytest.mark.parametrize("i", range(3))
def test_frequencies(mast, i):
    """§6.1: ω1 = 55.2, ω2 = 66.7 rad/s within 3 %, ω3 = 426 rad/s within 10 % (our bracing differs, so
    the tolerance is the bracing's, not the print's: see cmsoc.thesis.MAST_OMEGA)."""
    th.MAST_OMEGA[i].check(mast.modes.omega[i], f"ω{i + 1}")


def test_mode_shapes_at_the_tip(mast):
    """Figure 6-1: mode 1 bends in the xz-plane, mode 2 in the yz-plane, mode 3 twists the mast.

    The tip rotation is weighed by the plate's radius, so that translations and
    rotation compare as displacements.  Signs: sign_dofs p.ux, p.uy, p.rz positive.
    """
    ux, uy, rz = tip(mast, "ux"), tip(mast, "uy"), PLATE_RADIUS * tip(mast, "rz")
    assert ux[0] > 0 and abs(ux[0]) > 10 * max(abs(uy[0]), abs(rz[0]))
    assert uy[1] > 0 and abs(uy[1]) > 10 * max(abs(ux[1]), abs(rz[1]))
    assert rz[2] > 0 and abs(rz[2]) > 10 * max(abs(ux[2]), abs(uy[2]))


def test_initial_state_6_1(mast):
    """§6.1 after (6.1): p deflected 2.28 mm in x, 2.58 mm in y and rotated 0.548° about z.

    Our mode shapes at p are those of a different bracing: within 10 %
    (ours 2.20 mm, 2.47 mm, 0.517°).
    """
    eta0 = np.array(th.MAST_ETA0)
    ref = th.MAST_TIP_INITIAL
    ref["ux_mm"].check(1e3 * tip(mast, "ux") @ eta0, "p.ux")
    ref["uy_mm"].check(1e3 * tip(mast, "uy") @ eta0, "p.uy")
    ref["rz_deg"].check(np.degrees(tip(mast, "rz") @ eta0), "p.rz")


# -- Table 6-2 ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def shares(mast):
    mesh = mast.model.mesh
    groups = {}
    for name in "ABCDE":
        line = mesh.line_between(*mast.actuators[name].nodes)
        assert line is not None, f"{name} must replace a member"
        groups[name] = line.elements
    return {k: v[:3] for k, v in strain_energy_percent(mast.model, mast.modes, groups).items()}


def test_strain_energy_pattern_table_6_2(shares):
    """§6.2, Table 6-2, as the text reads it: B holds the largest share of mode 1 among A-E; A and C
    hold the largest shares of mode 2 and B almost none; D and E hold more of mode 3 than of modes 1, 2."""
    assert max("ABCDE", key=lambda k: shares[k][0]) == "B"
    assert sorted("ABCDE", key=lambda k: -shares[k][1])[:2] == ["C", "A"] or \
        sorted("ABCDE", key=lambda k: -shares[k][1])[:2] == ["A", "C"]
    assert shares["B"][1] < 0.02 * min(shares["A"][1], shares["C"][1])       # thesis: 0.063 vs 10.2, 9.75
    for k in "DE":
        assert shares[k][2] > 5 * max(shares[k][0], shares[k][1])
    # A is the base chord with the smaller share of mode 1 (thesis 2.83 < 3.95)
    assert shares["A"][0] < shares["C"][0]


def test_strain_energy_magnitudes_table_6_2(shares):
    """Loosely: every share of Table 6-2 above 0.1 % within a factor of 2 of the thesis' value
    (ours differ by at most 25 %: a different bracing, the same load paths)."""
    for k, ref in th.TABLE_6_2.items():
        for i, r in enumerate(v.printed for v in ref):
            if r > 0.1:
                assert r / 2 < shares[k][i] < 2 * r, (k, i + 1, shares[k][i], r)


def test_cli_modes_reports_the_shares(mast, shares, capsys):
    """`cmsoc-place modes configs/mast.toml --json`: one strain-energy entry per member actuator A-E."""
    assert main(["modes", str(MAST), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    assert sorted(out["strain_energy"]) == list("ABCDE") and out["diagnostic"] is None
    for k in "ABCDE":
        np.testing.assert_allclose(out["strain_energy"][k], shares[k], rtol=1e-9)
    np.testing.assert_allclose([m["omega"] for m in out["modes"]], mast.modes.omega, rtol=1e-12)


# -- Table 6-1 ----------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def structural(mast):
    return {c.name: structural_case(mast, c) for c in mast.cases}


def test_structural_orderings_table_6_1(structural):
    """§6.2 with Table 6-1.  Our bracing differs, so the values differ; the orderings the thesis draws hold:

    - cases 1, 2 are fully actuated: λ does not apply;
    - case 2 (D, E) has a far larger κ than case 1 (A, B);
    - case 4 (B alone) has a far larger λ than cases 3 (A) and 5 (C);
    - among cases 3-5, κ orders 4 < 5 < 3 (220 < 386 < 457);
    - κ depends only on the first n_a modes: cases 6, 7 have the κ of cases 1, 3.
      (The thesis prints 45.4e3 for case 6 against 45.0e3 for case 1: 1 % apart.)
    """
    lam = {k: r.rate_parameter for k, r in structural.items()}
    kap = {k: r.effort_parameter for k, r in structural.items()}
    assert lam["case1"] is None and lam["case2"] is None
    # Thesis: 783e3 / 45.0e3 = 17.  Ours: 7.8e6 / 4.4e4 = 178.  The thesis' own forces (Table 6-3,
    # about 12 times those of case 1 for each actuator) imply κ2 ≈ 12² κ1 ≈ 6e6, so its 783(10³)
    # looks like a misprint of 7.83(10⁶); the test asks only for "much larger".
    assert kap["case2"] > 10 * kap["case1"]
    assert lam["case4"] > 10 * max(lam["case3"], lam["case5"])
    assert kap["case4"] < kap["case5"] < kap["case3"]
    assert lam["case3"] < lam["case5"] < 1.0                      # 0.436 < 0.527
    assert kap["case6"] == pytest.approx(kap["case1"], rel=1e-12)
    assert kap["case7"] == pytest.approx(kap["case3"], rel=1e-12)
    assert 0.5 < lam["case6"] < 1.0 and 0.5 < lam["case7"] < 1.0  # 0.713, 0.637: near unity


def test_structural_values_loosely_table_6_1(structural):
    """Loosely against Table 6-1 (the bracing differs): κ of cases 1, 3-7 and λ of cases 3, 5-7 within
    25 % (ours are within 8 %); λ of case 4, the ratio of two small participations of B, within 35 %."""
    for name, row in th.TABLE_6_1.items():
        r = structural[name]
        if name != "case2":
            assert r.effort_parameter == pytest.approx(row.kappa.printed, rel=0.25), name
        if row.lam is not None:
            assert r.rate_parameter == pytest.approx(row.lam.printed, rel=0.35 if name == "case4" else 0.25), name
        else:
            assert r.rate_parameter is None, name


# -- Table 6-3 ----------------------------------------------------------------------------------
def imsc_alpha(omega, a=1.0, b=1.0, c=10.0):
    """α of one mode controlled alone (fully actuated, undamped), weights (2.8) with c = 10.

    The closed loop of η̈ + ω²η = u with Qd = aω², Qv = b, R = c/ω² is
    s² + 2αs + ω²√(1 + a/c): 2α = ω√(b/c − 2 + 2√(1 + a/c)).
    """
    return 0.5 * omega * math.sqrt(b / c - 2.0 + 2.0 * math.sqrt(1.0 + a / c))


def test_closed_form_reproduces_table_6_3():
    """With the thesis' ω (55.2, 66.7) the closed form gives Table 6-3's α = 12.3, 14.8 to the digits printed."""
    for i in range(2):
        th.TABLE_6_3["case1"].alpha[i].check(imsc_alpha(th.MAST_OMEGA[i].printed), f"α{i + 1}")
        th.TABLE_6_3["case1"].beta[i].check(th.MAST_OMEGA[i].printed, f"β{i + 1} = ω{i + 1}")


@pytest.mark.parametrize("name", ["case1", "case2"])
def test_fully_actuated_alpha_table_6_3(mast, controls, name):
    """Table 6-3, cases 1 and 2: α1 = 12.3, α2 = 14.8, β = ω, for any actuators.

    Our poles equal the closed form at our ω (1e-8); α/ω equals the thesis' 12.3/55.2 and 14.8/66.7
    to print precision (0.5 %); α itself differs from the thesis' by our frequency difference
    (ω1 -2.0 %, ω2 -1.5 %), so within that difference plus 0.5 %.
    """
    cc = controls[name]
    omega = mast.modes.omega[:2]
    for i, pole in enumerate(cc.poles):
        assert pole.alpha == pytest.approx(imsc_alpha(omega[i]), rel=1e-8)
        assert pole.beta == pytest.approx(omega[i] * math.sqrt(math.sqrt(1.1) - (pole.alpha / omega[i])**2),
                                          rel=1e-8)
        thesis_alpha, thesis_omega = th.TABLE_6_3[name].alpha[i].printed, th.MAST_OMEGA[i].printed
        assert pole.alpha / omega[i] == pytest.approx(thesis_alpha / thesis_omega, rel=0.005)
        freq_diff = abs(omega[i] / thesis_omega - 1.0)
        assert pole.alpha == pytest.approx(thesis_alpha, rel=freq_diff + 0.005)


def test_case2_needs_much_larger_forces(controls):
    """§6.3: same response as case 1, far larger forces (thesis: 17.0, 14.5 kN against 1.45, 1.25 kN)."""
    c1, c2 = controls["case1"], controls["case2"]
    np.testing.assert_allclose([p.alpha for p in c2.poles], [p.alpha for p in c1.poles], rtol=1e-9)
    np.testing.assert_allclose([p.beta for p in c2.poles], [p.beta for p in c1.poles], rtol=1e-9)
    assert c2.peak_forces.min() > 5 * c1.peak_forces.max()
    # loosely against the thesis' kN (bracing differs; ours 1.26, 1.33 and 16.9, 13.9 kN)
    kN = lambda name: [1e3 * v.printed for v in th.TABLE_6_3[name].peak_forces]
    np.testing.assert_allclose(c1.peak_forces, kN("case1"), rtol=0.25)
    np.testing.assert_allclose(c2.peak_forces, kN("case2"), rtol=0.25)


def test_under_actuated_cases_order_as_table_6_3(controls):
    """§6.3: case 4 (B alone) attenuates mode 2 slowly and takes by far the longest; case 5 (C)
    settles sooner than case 3 (A); case 6 (A, B, three modes) settles about as fast as case 1 and
    faster than case 7 (A alone, three modes)."""
    tef = {k: c.t_ef for k, c in controls.items()}
    a4 = [p.alpha for p in controls["case4"].poles]
    assert a4[1] < 0.2 * a4[0]                                    # thesis 0.717 vs 12.2
    assert tef["case4"] > 3 * max(tef["case3"], tef["case5"])    # 4.88 s vs 0.925, 0.775 s
    assert tef["case5"] < tef["case3"]
    assert tef["case6"] == pytest.approx(tef["case1"], rel=0.05)
    assert tef["case7"] > 2 * tef["case6"]
    for name, row in th.TABLE_6_3.items():                       # loosely: within 30 % (ours 3.7 s for 4.88)
        assert tef[name] == pytest.approx(row.t_ef.printed, rel=0.30), name


def test_search_covers_every_member(mast):
    """The search takes every member as a candidate (141 single members, C(141, 2) pairs)
    and ranks the thesis' cases among them: cases 3-5 in (n_m, n_a) = (2, 1), 1-2 in (2, 2), 7 in
    (3, 1) and case 6 in (3, 2)."""
    from math import comb

    from cmsoc.placement.search import run_search
    n_members = len(mast.model.mesh.lines)
    result = run_search(mast, top=1, with_control=False)          # ranks by the score: no control stage needed
    groups = {(g.n_modes, g.n_actuators): g for g in result.groups}
    for (n_m, n_a), g in groups.items():
        assert g.n_evaluated == comb(n_members, n_a), (n_m, n_a)
    refs = {(key, name): tuple(r.actuators) for key, g in groups.items() for name, r in g.reference}
    assert refs == {((2, 1), "case3"): ("A",), ((2, 1), "case4"): ("B",), ((2, 1), "case5"): ("C",),
                    ((2, 2), "case1"): ("A", "B"), ((2, 2), "case2"): ("D", "E"), ((3, 1), "case7"): ("A",),
                    ((3, 2), "case6"): ("A", "B")}
    assert n_members == 141
