"""Real structures in: spectra accurate to their top, rigid modes told from tiny masses and fine meshes,
massless DOFs, tied DOFs, directional masses, scalar points, imported models with nodes.

Each model is checked against an independent computation: 40-digit arithmetic (mpmath), scipy's
dense solver on the same matrices, OpenSeesPy on the model as its verification script states it, the
SAP2000 periods printed there, or a closed form.
"""

from __future__ import annotations

import json
import re
from pathlib import Path

import numpy as np
import pytest
import scipy.io
import scipy.linalg as la

from cmsoc.config import load_study, study_from_dict
from cmsoc.errors import InputError
from cmsoc.modal import modal_analysis, strain_energy_percent
from helpers import run_cli as run
from cmsoc.analysis import analysis

ROOT = Path(__file__).resolve().parents[1]
REAL = ROOT / "tests" / "data" / "real"
PORTAL = REAL / "portal_frame2d.toml"
# PortalFrame2d.tcl's SAP2000 periods [s], printed to 4 decimals: agreement within half a unit of the last.
SAP2000_PERIODS = np.array([1.2732, 0.4313, 0.2420, 0.1602, 0.1190, 0.0951, 0.0795])
SAP2000_ROUNDING = 0.5e-4


def free_frame3d() -> dict:
    """A free 3-D frame of 9 nodes (54 DOFs, 6 rigid modes): a short stiff core and long soft arms with
    point masses, so that ω² spans 5e1 to 7e11 like an assembled Craig–Bampton system."""
    nodes = {"1": [0, 0, 0], "2": [0.05, 0, 0], "3": [0.1, 0, 0], "4": [0.1, 0.05, 0], "5": [0.1, 0.05, 0.05],
             "6": [1.1, 0.05, 0.05], "7": [1.1, 1.0, 0.05], "8": [0.0, 1.0, 0.3], "9": [0.0, 1.0, 1.3]}
    els = [(1, 2, "core"), (2, 3, "core"), (3, 4, "core"), (4, 5, "core"), (5, 6, "arm"), (6, 7, "arm"),
           (1, 8, "arm"), (8, 9, "arm")]
    return {"model": {"type": "frame3d"},
            "materials": {"st": {"E": 2.1e11, "density": 7850.0, "nu": 0.3}},
            "sections": {"core": {"material": "st", "diameter": 0.04}, "arm": {"material": "st", "diameter": 0.01}},
            "nodes": nodes, "elements": [{"nodes": [a, b], "section": s} for a, b, s in els],
            "point_masses": [{"node": 6, "mass": 2.0}, {"node": 9, "mass": 1.5}, {"node": 7, "mass": 0.5}]}


def reference_eigenvalues(K: np.ndarray, M: np.ndarray, digits: int = 40) -> np.ndarray:
    """ω² of K φ = ω² M φ in ``digits``-digit arithmetic (Cholesky of M, then the symmetric eigenproblem)."""
    import mpmath as mp
    mp.mp.dps = digits
    L = mp.cholesky(mp.matrix(M.tolist()))
    Li = mp.inverse(L)
    A = Li * mp.matrix(K.tolist()) * Li.T
    return np.array(sorted(float(e) for e in mp.eigsy((A + A.T) / 2, eigvals_only=True)))


def write_matrices(folder: Path, M, K, labels) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    scipy.io.mmwrite(str(folder / "M.mtx"), M, precision=17)
    scipy.io.mmwrite(str(folder / "K.mtx"), K, precision=17)
    (folder / "dofs.txt").write_text("\n".join(labels) + "\n")
    (folder / "model.toml").write_text('[model]\ntype = "matrices"\nmass = "M.mtx"\nstiffness = "K.mtx"\n'
                                       'dofs = "dofs.txt"\n')
    return folder / "model.toml"


# -- 1. the whole computed spectrum ------------------------------------------------------------------
@pytest.fixture(scope="module")
def free54(tmp_path_factory):
    study = study_from_dict(free_frame3d(), "free54.toml")
    K, M = study.model.stiffness.toarray(), study.model.mass.toarray()
    path = write_matrices(tmp_path_factory.mktemp("free54"), study.model.mass, study.model.stiffness,
                          study.model.dof_labels)
    return K, M, load_study(path)


@pytest.mark.slow
def test_imported_spectrum_to_its_top_against_40_digits(free54):
    """Every elastic mode of a 54-DOF free system (6 rigid modes) imported as Matrix Market agrees with a
    40-digit solution to 1e-8 in ω² (observed 5e-10, the conditioning floor ε·|φ|ᵀ|K||φ|/ω₁² of its stiff
    core); the shift-inverted problem alone, as the tool solved it before, is 1e-6 off at the top."""
    K, M, study = free54
    ref = reference_eigenvalues(K, M)
    m = modal_analysis(study.model, 54)
    assert m.n_rigid == 6
    w2 = m.omega ** 2
    assert np.max(np.abs(w2[6:] - ref[6:]) / ref[6:]) < 1e-8
    assert "direct" in m.route and m.route[:6] == ("inverse",) * 6
    # the criterion can fail: the old route (one shift-inverted solve) misses the top by far more
    ratio = np.diag(K) / np.diag(M)
    sigma = -1e-4 * ratio[ratio > 0].min()
    old = np.sort(sigma + 1.0 / la.eigh(M, K - sigma * M, eigvals_only=True))
    assert np.max(np.abs(old[6:] - ref[6:]) / ref[6:]) > 1e-6


def test_both_dense_routes_agree_with_scipy(free54):
    """The low modes agree with the shift-inverted solve and the top ones with scipy's direct
    ``eigh(K, M)`` to 1e-8 (both routes see the same matrices); per-mode residuals stay at rounding."""
    K, M, study = free54
    m = modal_analysis(study.model, 54)
    direct = la.eigh(K, M, eigvals_only=True)
    top = slice(30, 54)
    assert np.allclose(m.omega[top] ** 2, direct[top], rtol=1e-8, atol=0)
    assert m.residuals is not None and m.residuals.shape == (54,) and m.residuals.max() < 1e-12
    assert m.orthogonality < 1e-8


# -- 2. rigid-mode detection that scales with the model ---------------------------------------------
def _frame(**change) -> dict:
    import tomllib
    raw = tomllib.loads((ROOT / "configs" / "frame.toml").read_text())
    keep = ("model", "materials", "sections", "keypoints", "lines", "supports", "title")
    raw = {k: v for k, v in raw.items() if k in keep}
    if "divisions" in change:
        for ln in raw["lines"]:
            ln["divisions"] = change["divisions"]
    if "density" in change:
        raw["materials"]["al"]["density"] = change["density"]
        raw["point_masses"] = [{"node": 27, "mass": 1.0}, {"node": 7, "mass": 0.5}]
    if change.get("free"):
        raw.pop("supports")
    return raw


@pytest.mark.parametrize("density", [1e-6, 1e-12, 1e-18])
def test_tiny_densities_are_not_mechanisms_and_match_massless_members(density):
    """Members of density down to 1e-18 carrying two point masses: no false mechanism, and the modes of
    the massive DOFs agree with the exactly massless model (density 0, condensed statically) to within
    the members' share of the mass (≤ 1e-6 relative in ω² at density 1e-6, 1e-10 below)."""
    tiny = study_from_dict(_frame(density=density), "tiny.toml")
    zero = study_from_dict(_frame(density=0.0), "zero.toml")
    a, b = analysis(tiny).compute_modes(4), analysis(zero).compute_modes(4)
    assert a.n_rigid == 0 and b.n_rigid == 0 and b.n_condensed > 0
    tol = 1e-6 if density > 1e-10 else 1e-10
    assert np.allclose(a.omega ** 2, b.omega ** 2, rtol=tol, atol=0)


@pytest.mark.slow
def test_fine_mesh_is_not_a_mechanism():
    """The thesis frame with 400 elements per line (10,791 DOFs, shift-invert Lanczos): elastic, and its
    first frequency equals the coarse mesh's to the 4 digits the thesis prints (27.56 rad/s); the free
    version has exactly 3 rigid modes."""
    fine = study_from_dict(_frame(divisions=400), "fine.toml")
    m = analysis(fine).compute_modes(4)
    assert m.n_rigid == 0 and m.solver == "lanczos"
    assert m.omega[0] == pytest.approx(27.565, rel=2e-4)
    free = analysis(study_from_dict(_frame(divisions=100, free=True), "free.toml")).compute_modes(6)
    assert free.n_rigid == 3 and free.omega[3] > 1.0


def test_supported_mechanism_still_found():
    """A real mechanism stays one: two frames joined by nothing but a pin is caught by the test that no
    longer depends on the smallest mass."""
    raw = _frame()
    raw["keypoints"]["k9"] = [3.0, 0.0]
    raw["keypoints"]["k10"] = [3.0, 1.0]
    raw["lines"].append({"from": "k9", "to": "k10", "section": "member", "divisions": 2})
    with pytest.raises(InputError, match="mechanism"):
        analysis(study_from_dict(raw, "loose.toml")).compute_modes(4)


# -- 3. massless DOFs, 5. directional masses: closed forms ------------------------------------------
def _cantilever(dofs: list[str] | None) -> dict:
    mass = {"node": "tip", "mass": 2.0}
    if dofs is not None:
        mass["dofs"] = dofs
    return {"model": {"type": "frame2d"}, "materials": {"st": {"E": 2.0e11, "density": 0.0}},
            "sections": {"s": {"material": "st", "area": 1e-4, "Iz": 1e-8}},
            "keypoints": {"base": [0.0, 0.0], "tip": [0.0, 1.5]},
            "lines": [{"from": "base", "to": "tip", "section": "s", "divisions": 3}],
            "supports": [{"node": "base", "dofs": "all"}], "point_masses": [mass]}


def test_massless_cantilever_with_directional_tip_mass_closed_form():
    """A massless column with a tip mass acting in ux only has one mode, ω² = 3EI/(L³m) (the tip's lateral
    stiffness); with the mass in ux and uy a second, ω² = EA/(Lm).  Exact (the condensation is), so to
    1e-10; asking for more modes than DOFs with mass is refused naming the count."""
    E, A, I, L, m = 2.0e11, 1e-4, 1e-8, 1.5, 2.0
    one = study_from_dict(_cantilever(["ux"]), "c.toml")
    assert one.model.max_modes == 1
    modes = analysis(one).compute_modes(1)
    assert modes.omega[0] ** 2 == pytest.approx(3 * E * I / (L ** 3 * m), rel=1e-10)
    assert modes.n_condensed == one.model.n_dof - 1
    with pytest.raises(InputError, match=r"carry mass \(1 of the 9 free DOFs\)"):
        analysis(one).compute_modes(2)
    both = analysis(study_from_dict(_cantilever(None), "c2.toml")).compute_modes(2)
    assert both.omega ** 2 == pytest.approx([3 * E * I / (L ** 3 * m), E * A / (L * m)], rel=1e-10)


def test_point_mass_dofs_are_checked():
    bad = _cantilever(["uz"])
    with pytest.raises(InputError, match="point_masses") as err:
        study_from_dict(bad, "c.toml")
    assert err.value.field == "point_masses[0].dofs"


# -- 4. ties: OpenSees' PortalFrame2d.tcl as it is stated --------------------------------------------
def test_portal_frame_periods_against_sap2000():
    """7 periods of the tied, massless portal frame within the rounding of the SAP2000 values the
    verification script prints (4 decimals); 42 massless DOFs condensed, 7 modes at most."""
    study = load_study(PORTAL)
    modes = analysis(study).modes
    assert modes.count == 7 and modes.n_condensed == 42 and study.model.max_modes == 7
    periods = 2 * np.pi / modes.omega
    assert np.all(np.abs(periods - SAP2000_PERIODS) <= SAP2000_ROUNDING)


def _opensees_portal(ties: bool, other_mass: float, solver: tuple = ()) -> np.ndarray:
    """ω² of PortalFrame2d.tcl in OpenSeesPy (its equalDOF floors and nodal masses; ``ties=False``:
    the floor mass spread in ux over the floor's three nodes, beams carrying the axial stiffness)."""
    from cmsoc.interop.opensees import import_opensees
    ops = import_opensees()
    study = load_study(PORTAL)
    mesh = study.model.mesh
    ops.wipe()
    ops.model("basic", "-ndm", 2, "-ndf", 3)
    for k, (x, y) in enumerate(mesh.coords):
        ops.node(int(mesh.label(k + 1)), float(x), float(y))
    for n in (1, 2, 3):
        ops.fix(n, 1, 1, 1)
    for j in range(1, 8):
        mid = 3 * j + 2
        if ties:
            for s in (mid - 1, mid + 1):
                ops.equalDOF(mid, s, 1)
            ops.mass(mid, 0.49, other_mass, other_mass)
        else:
            for s in (mid - 1, mid, mid + 1):
                ops.mass(s, 0.49 / 3, other_mass, other_mass)
    ops.geomTransf("Linear", 1)
    sections = study.model.sections
    for e, (i, j) in enumerate(mesh.elements):
        sec = sections[mesh.element_section[e]]
        ops.element("elasticBeamColumn", e + 1, int(mesh.label(int(i))), int(mesh.label(int(j))),
                    float(sec.area), float(sec.E), float(sec.Iz), 1)
    lam = np.array(ops.eigen(*solver, 7))
    ops.wipe()
    return lam


def test_portal_frame_against_opensees():
    """The same frame in OpenSeesPy (its script's 1e-10 masses in uy and rz, which cmsoc leaves out as
    stated): ω² within 1e-6 (observed 3e-14)."""
    ours = load_study(PORTAL).modes.omega ** 2
    theirs = _opensees_portal(ties=True, other_mass=1e-10)
    assert np.allclose(ours, theirs, rtol=1e-6, atol=0)


def test_x_only_masses_without_ties_against_opensees(tmp_path):
    """No ties, the floor mass spread over each floor's nodes in ux only and exactly zero elsewhere
    (OpenSees' full generalized LAPACK solver accepts the singular M): ω² to 1e-8."""
    text = PORTAL.read_text()
    text = re.sub(r"\[\[ties\]\]\nnodes = \[(\d+), \d+, \d+\]\ndofs = \[\"ux\"\]\n\[\[point_masses\]\]\n"
                  r"node = \d+\nmass = 0.49\ndofs = \[\"ux\"\]",
                  lambda m: "\n".join(f'[[point_masses]]\nnode = {n}\nmass = {0.49 / 3!r}\ndofs = ["ux"]'
                                      for n in (int(m.group(1)) - 1, int(m.group(1)), int(m.group(1)) + 1)),
                  text)
    assert "[[ties]]" not in text
    path = tmp_path / "portal_untied.toml"
    path.write_text(text)
    study = load_study(path)
    ours = analysis(study).compute_modes(7).omega ** 2
    theirs = _opensees_portal(ties=False, other_mass=0.0, solver=("-fullGenLapack",))
    assert np.allclose(ours, theirs, rtol=1e-8, atol=0)


def test_ties_equal_an_explicit_constraint_projection():
    """A second route for ties: the untied model's M and K projected by hand on the null space of the
    constraints q_s − q_m = 0 (scipy), against the tied model: the same ω² to 1e-10; any tied DOF can be
    named by an output (its row of T is its master's)."""
    import tomllib
    raw = tomllib.loads(PORTAL.read_text())
    for pm in raw["point_masses"]:
        pm.pop("dofs")                       # masses in ux and uy: the untied model has mass everywhere needed
    ties = raw.pop("ties")
    tied = dict(raw, ties=ties)
    for m in raw["materials"].values():
        m["density"] = 1e-3
    tied["materials"] = raw["materials"]
    free = study_from_dict(raw, "untied.toml").model
    with_ties = study_from_dict(tied, "tied.toml").model
    C = []
    for t in ties:
        master, *slaves = t["nodes"]
        for s in slaves:
            row = np.zeros(free.n_dof)
            row[list(free.dof_labels).index(f"{s}.ux")] = 1.0
            row[list(free.dof_labels).index(f"{master}.ux")] = -1.0
            C.append(row)
    N = la.null_space(np.array(C))
    K, M = N.T @ free.stiffness.toarray() @ N, N.T @ free.mass.toarray() @ N
    expect = 1.0 / la.eigh(M, K, eigvals_only=True)[::-1][:10]     # K is definite: the low modes to ε
    got = modal_analysis(with_ties, 10).omega ** 2
    assert np.allclose(got, expect, rtol=1e-10, atol=0)
    assert np.array_equal(with_ties.dof_vector("4.ux", "x"), with_ties.dof_vector("5.ux", "x"))


@pytest.mark.parametrize(("tie", "message"), [
    ({"nodes": [5], "dofs": ["ux"]}, "at least two nodes"),
    ({"nodes": [5, 2], "dofs": ["ux"]}, "supported"),
    ({"nodes": [5, 4], "dofs": ["uz"]}, "distinct DOFs"),
    ({"nodes": [5, 4], "dofs": ["ux"], "extra": 1}, "extra"),
])
def test_bad_ties_name_the_field(tie, message):
    import tomllib
    raw = tomllib.loads(PORTAL.read_text())
    raw["ties"] = [tie]
    with pytest.raises(InputError, match=message) as err:
        study_from_dict(raw, "p.toml")
    assert err.value.field.startswith("ties[0]")


def test_tie_cycle_is_refused():
    import tomllib
    raw = tomllib.loads(PORTAL.read_text())
    raw["ties"] = [{"nodes": [5, 4], "dofs": ["ux"]}, {"nodes": [4, 6], "dofs": ["ux"]},
                   {"nodes": [6, 5], "dofs": ["ux"]}]
    with pytest.raises(InputError, match="cycle"):
        study_from_dict(raw, "p.toml")


# -- 6. scalar points ---------------------------------------------------------------------------------
def _chains():
    """18 grid DOFs (3 grids × 6) and 6 scalar points, one free chain per component: integer springs and
    masses of ≤ 4 digits, exact in a DMIG punch's 10 digits.  6 rigid modes (one per chain)."""
    labels = [(g, c) for g in (101, 102, 103) for c in range(1, 7)] + [(9000 + c, 0) for c in range(1, 7)]
    index = {p: i for i, p in enumerate(labels)}
    n = len(labels)
    K, M = np.zeros((n, n)), np.zeros((n, n))
    for c in range(1, 7):
        chain = [(101, c), (102, c), (103, c), (9000 + c, 0)]
        for a, b in zip(chain, chain[1:]):
            i, j = index[a], index[b]
            k = 1000.0 * c + 17.0 * i
            K[i, i] += k
            K[j, j] += k
            K[i, j] -= k
            K[j, i] -= k
        for p in chain:
            M[index[p], index[p]] = 1.5 + 0.25 * c + (0.5 if p[1] == 0 else 0.0)
    return labels, K, M


@pytest.fixture(scope="module")
def scalar_models(tmp_path_factory):
    pytest.importorskip("pyyeti")
    import pandas as pd
    from pyyeti.nastran import bulk
    labels, K, M = _chains()
    folder = tmp_path_factory.mktemp("dmig")
    idx = pd.MultiIndex.from_tuples(labels)
    bulk.wtdmig(str(folder / "KAAX.pch"), {"KAAX": pd.DataFrame(K, index=idx, columns=idx)})
    bulk.wtdmig(str(folder / "MAAX.pch"), {"MAAX": pd.DataFrame(M, index=idx, columns=idx)})
    actuators = '[actuators]\nFs = { vector = { "9003.s" = 1.0 } }\nFg = { vector = { "102.uz" = 1.0 } }\n'
    (folder / "dmig.toml").write_text('[model]\ntype = "matrices"\nformat = "nastran_dmig"\nmass = "MAAX.pch"\n'
                                      'stiffness = "KAAX.pch"\n' + actuators)
    scipy.io.mmwrite(str(folder / "K.mtx"), K, precision=17)
    scipy.io.mmwrite(str(folder / "M.mtx"), M, precision=17)
    (folder / "dofs.csv").write_text("".join(f"{g},{c}\n" for g, c in labels))
    (folder / "mtx.toml").write_text('[model]\ntype = "matrices"\nmass = "M.mtx"\nstiffness = "K.mtx"\n'
                                     'dofs = "dofs.csv"\n' + actuators)
    return K, M, load_study(folder / "dmig.toml"), load_study(folder / "mtx.toml")


def test_dmig_with_scalar_points_matches_matrix_market_and_scipy(scalar_models):
    """The same matrices as a DMIG punch with scalar points (component 0) and as Matrix Market with a
    `node,0` DOF map: the same DOFs `<id>.s`, the same modes to 1e-12, both to 1e-10 against scipy."""
    K, M, dmig, mtx = scalar_models
    assert dmig.model.dof_labels == mtx.model.dof_labels
    assert "9001.s" in dmig.model.dof_labels and "101.ux" in dmig.model.dof_labels
    a, b = modal_analysis(dmig.model, 24), modal_analysis(mtx.model, 24)
    assert a.n_rigid == b.n_rigid == 6
    assert np.allclose(a.omega, b.omega, rtol=1e-12, atol=0)
    ref = la.eigh(K, M, eigvals_only=True)
    assert np.allclose(a.omega[6:] ** 2, ref[6:], rtol=1e-10, atol=0)


def test_scalar_point_actuator(scalar_models):
    """An actuator on a scalar point: B̂ = Φᵀ e_s (the mode shapes' component there)."""
    _, _, dmig, _ = scalar_models
    model = dmig.model
    modes = modal_analysis(model, 24)
    B_hat = model.modal_input_matrix(modes, [dmig.actuators["Fs"]])
    j = list(model.dof_labels).index("9003.s")
    assert np.allclose(B_hat[:, 0], modes.shapes[j], rtol=0, atol=1e-14)


def test_dof_map_scalar_point_errors(tmp_path):
    """A DOF map's unknown code names the file and line and says what 0 means."""
    from cmsoc.model.readers import read_dof_map
    p = tmp_path / "dofs.csv"
    p.write_text("1,ux\n2,0\n3,s\n4,7\n")
    with pytest.raises(InputError, match=r"line 4: DOF 7 .*0 = a scalar point"):
        read_dof_map(p)
    p.write_text("1,ux\n2,0\n3,s\n")
    assert read_dof_map(p) == [("1", "ux"), ("2", "s"), ("3", "s")]


# -- 7. imported models with nodes; free structures ---------------------------------------------------
def test_export_then_modes_round_trip(tmp_path, capsys):
    """`export` → `modes` gives the original ω to 1e-10 (it crashed on every imported model with nodes);
    the imported model says it has no element matrices instead of strain-energy shares."""
    src = ROOT / "configs" / "frame.toml"
    code, _, err = run(capsys, "export", src, "--out", tmp_path / "exp")
    assert code == 0, err
    code, out, err = run(capsys, "modes", tmp_path / "exp" / "model.toml", "--json", "--count", "6")
    assert code == 0, err
    got = np.array([m["omega"] for m in json.loads(out)["modes"]])
    want = analysis(load_study(src)).compute_modes(6).omega
    assert np.allclose(got, want, rtol=1e-10, atol=0)
    assert "no element matrices" in json.loads(out)["diagnostic"]


def test_imported_model_with_elements_and_member_actuator(tmp_path, capsys):
    """An imported model with nodes, elements.csv and a member actuator (`between`): `modes` and
    `structural` run; the actuator's B̂ equals the native model's to 1e-9."""
    src = ROOT / "configs" / "frame.toml"
    run(capsys, "export", src, "--out", tmp_path / "exp")
    cfg = tmp_path / "exp" / "model.toml"
    cfg.write_text(cfg.read_text() + '\n[actuators]\nF2 = { between = [7, 13] }\n')
    code, out, err = run(capsys, "modes", cfg)
    assert code == 0, err
    native = load_study(src)
    imported = load_study(cfg)
    m_n, m_i = analysis(native).compute_modes(4), analysis(imported).compute_modes(4)
    b_n = native.model.modal_input_matrix(m_n, [native.actuators["F2"]])
    b_i = imported.model.modal_input_matrix(m_i, [imported.actuators["F2"]])
    assert np.allclose(np.abs(b_n), np.abs(b_i), rtol=1e-9, atol=1e-12)


def test_free_truss_has_no_negative_strain_energy_share():
    """A free frame: the rigid modes hold no strain energy (share 0, not ±rounding), the elastic shares lie
    in [0, 100] and add up to 100 over all members."""
    study = study_from_dict(_frame(free=True), "free.toml")
    modes = analysis(study).compute_modes(6)
    assert modes.n_rigid == 3
    lines = {f"l{k}": ln.elements for k, ln in enumerate(study.model.mesh.lines)}
    shares = strain_energy_percent(study.model, modes, lines)
    total = sum(shares.values())
    assert np.all(total[:3] == 0.0)
    assert np.allclose(total[3:], 100.0, rtol=1e-9)
    assert all(np.all(v >= -1e-9) and np.all(v <= 100 + 1e-9) for v in shares.values())


# -- massless DOFs through the other stages -------------------------------------------------------------
PORTAL_CONTROL = '''
[actuators]
D1 = { between = [1, 5] }     # a brace in the first storey
D2 = { between = [4, 8] }     # and in the second

[control]
weights = { potential = 1.0, kinetic = 1.0, effort = 1e-2 }
rayleigh = { alpha = 0.1, beta = 0.001 }
outputs = ["23.ux"]

[[cases]]
name = "two"
actuators = ["D1", "D2"]
modes = 2
initial_modal = [1.0, 0.5]
'''


def test_lanczos_with_a_singular_mass_matrix_agrees_with_condensation():
    """Shift-invert Lanczos on the uncondensed portal frame (M singular on 42 DOFs, ARPACK mode 3) gives
    the condensed dense route's modes: ω² to 1e-10, the same shapes (|φᵀMφ'| = 1) on every DOF."""
    model = load_study(PORTAL).model
    dense = modal_analysis(model, 5, solver="dense")
    lanczos = modal_analysis(model, 5, solver="lanczos")
    assert np.allclose(lanczos.omega, dense.omega, rtol=1e-10, atol=0)
    overlap = np.abs(np.diag(dense.shapes.T @ (model.mass @ lanczos.shapes)))
    assert np.allclose(overlap, 1.0, atol=1e-8)
    assert np.allclose(np.abs(lanczos.shapes), np.abs(dense.shapes), rtol=0, atol=1e-8 * np.abs(dense.shapes).max())


def test_newmark_on_massless_dofs_converges_to_the_modal_solution(tmp_path):
    """Newmark integrates the full tied, massless portal frame (its initial acceleration from statics on
    the massless DOFs); against the exact integration of all 7 modes its error falls as Δt² (ratio ≈ 4 a
    halving; observed 4.1 and 3.7) and is 0.3 % of the peak at Δt = 1 ms."""
    from cmsoc.cases import verify_case
    path = tmp_path / "portal.toml"
    path.write_text(PORTAL.read_text() + PORTAL_CONTROL)
    study = load_study(path)
    case = study.case("two")
    errors = []
    for dt in (2e-3, 1e-3):
        modal = verify_case(study, case, modes=7, method="modal", dt=dt, t_end=1.0)
        newmark = verify_case(study, case, modes=7, method="newmark", dt=dt, t_end=1.0)
        assert newmark.n_modes_model == 7
        errors.append(np.abs(modal.response - newmark.response).max() / np.abs(modal.response).max())
    assert errors[1] < 5e-3
    assert 3.0 < errors[0] / errors[1] < 5.0


def test_search_over_a_free_frame_ranks_no_noise(tmp_path):
    """A free frame whose retained modes include 3 rigid ones that member actuators cannot move: every
    group says so, ranks no set and claims no best (κ of rounding noise, 7e16…1e33, was ranked as
    "exhaustive: the best there is")."""
    import tomllib
    text = (ROOT / "configs" / "frame.toml").read_text()
    raw = tomllib.loads(text.replace('[[supports]]              # d,1,all / d,12,all\nnodes = ["k1", "k2"]\n'
                                     'dofs = "all"\n', ""))
    assert "supports" not in raw
    raw.pop("modes")
    raw["search"].update(modes=5, actuators=[1], load="envelope", energy=1.0)
    raw["search"].pop("case")
    study = study_from_dict(raw, tmp_path / "free.toml")
    from cmsoc.placement.search import run_search
    result = run_search(study)
    for g in result.groups:
        assert g.best is None and g.top == ()
        assert any("rigid-body modes that no candidate can move" in n for n in g.notes)
        assert "none controls" in g.objective_statement() and "best there is" not in g.objective_statement()


def test_lanczos_on_a_free_model_replaces_a_far_shift_and_agrees_with_dense():
    """A free chain of 4 unit masses and unit springs: the first shift −1e-4·min K_ii/M_ii lies more than
    SHIFT_RATIO below ω₁² (a compact free system), so Lanczos solves again at σ = −ω₁²; its rigid mode
    and elastic modes agree with the closed form ω_k = 2 sin(kπ/(2n)) of the free-free chain."""
    import scipy.sparse as sp

    from cmsoc.modal import SHIFT_RATIO, _lanczos, _shift

    n = 4
    K = sp.diags([np.r_[1.0, 2.0 * np.ones(n - 2), 1.0], -np.ones(n - 1), -np.ones(n - 1)], [0, 1, -1]).tocsr()
    M = sp.identity(n, format="csr")
    exact = 2 * np.sin(np.arange(3) * np.pi / (2 * n))
    assert exact[1] ** 2 / abs(_shift(K, M)) > SHIFT_RATIO
    w2, _, sigma = _lanczos(K, M, 3, False, n)
    assert sigma == pytest.approx(-exact[1] ** 2, rel=1e-8)
    assert abs(w2[0]) < 1e-12 and np.allclose(np.sqrt(w2[1:]), exact[1:], rtol=1e-12, atol=0)
