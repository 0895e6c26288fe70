"""[model] type = "nastran" end to end: the shipped deck's members, capacities and search; the f06 comparison
of `modes`; the exact-matrices route (OP4 + USET) and the 10-digit punch of the same free-free system; bad
input.  The decks in ../shared/data and pyyeti's own test runs are read where they are; tests skip without."""

import json
import math
from pathlib import Path

import numpy as np
import pytest

import cmsoc
from cmsoc.capacity import member_capacity
from cmsoc.errors import InputError
from helpers import CONFIGS, shared_data

pytest.importorskip("pyNastran")


def _pyyeti(*parts):
    pyyeti = pytest.importorskip("pyyeti")
    path = Path(pyyeti.__file__).parent / "tests" / Path(*parts)
    if not path.exists():
        pytest.skip(f"pyyeti's test data {path} not installed")
    return path


def _modes_json(capsys, config: Path, *extra) -> dict:
    from cmsoc.cli import main
    assert main(["modes", str(config), "--json", *extra]) == 0
    return json.loads(capsys.readouterr().out)


@pytest.fixture(scope="module")
def truss():
    return cmsoc.load_study(CONFIGS / "nastran_truss.toml")


def test_the_shipped_deck_has_its_members_sections_and_capacities(truss):
    model = truss.model
    assert model.kind == "nastran" and len(model.mesh.lines) == 48 and model.mesh.dim == 3
    # the PTUBE 1 longeron E1 (grids 1-11, L = 1 m) and the PTUBE 2 face diagonal E5 (grids 1-12, L = √2 m),
    # by hand from OD, t (PTUBE) and E, ST (MAT1): A = π(D² − d²)/4, I = π(D⁴ − d⁴)/64, σ_y = ST
    E, sy = 7.0e10, 2.4e8
    for member, (D, t, L) in {"E1": (0.04, 0.003, 1.0), "E5": (0.025, 0.002, math.sqrt(2.0))}.items():
        line = next(ln for ln in model.mesh.lines if ln.label == member)
        act = cmsoc.actuators.between(model, member, model.mesh.label(line.nodes[0]), model.mesh.label(line.nodes[-1]))
        cap = member_capacity(model, act)
        d = D - 2 * t
        A, I = math.pi * (D**2 - d**2) / 4, math.pi * (D**4 - d**4) / 64
        assert cap.length == pytest.approx(L, rel=1e-15)
        assert cap.yield_force == pytest.approx(sy * A, rel=1e-13)
        assert cap.buckling_force == pytest.approx(math.pi**2 * E * I / L**2, rel=1e-13)
        assert cap.governs == "buckling"


def test_the_shipped_deck_equals_the_same_truss_built_natively(truss):
    """The same tower as a frame3d from Python: rods are bars with no bending (I = J = 0 and the rotations
    held), the tubes' masses lumped at the grids as Nastran lumps a CROD/CTUBE (ρAL/2 at each end, no
    rotary inertia), the payloads as point masses: the same M and K, so the same ω² to rounding."""
    model = truss.model
    deck_w2 = cmsoc.modal_analysis(model, 12).omega ** 2
    from cmsoc.model.nastran import read_deck
    deck = read_deck(CONFIGS / "nastran_truss.bdf")
    ids = [str(int(g)) for g in deck.grid_ids]
    lumped = {k: 0.0 for k in range(len(ids))}
    index = {int(g): k for k, g in enumerate(deck.grid_ids)}
    for el in deck.elements:
        p = deck.properties[el.pid]
        mass = 2700.0 * p.A * float(np.linalg.norm(deck.xyz[index[el.nodes[1]]] - deck.xyz[index[el.nodes[0]]]))
        for g in el.nodes:
            lumped[index[g]] += mass / 2
    for g in (41, 42, 43, 44):
        lumped[index[g]] += 20.0
    mats = {"al": cmsoc.Material(E=7.0e10, density=0.0, nu=0.33)}
    sections = {f"P{pid}": cmsoc.SectionSpec("al", area=deck.properties[pid].A, Iz=1e-30, Iy=1e-30, J=1e-30)
                for pid in (1, 2)}
    conn = np.array([[index[a], index[b]] for a, b in (el.nodes for el in deck.elements)])
    native = cmsoc.frame_from_arrays(
        deck.xyz, conn, materials=mats, sections=sections, element_sections=[f"P{el.pid}" for el in deck.elements],
        node_ids=ids, supports={**{index[g]: "all" for g in (1, 2, 3, 4)},
                                **{k: ("rx", "ry", "rz") for k in range(4, len(ids))}},
        point_masses={k: m for k, m in lumped.items() if m > 0})
    native_w2 = cmsoc.modal_analysis(native, 12).omega ** 2
    # I = J = 1e-30 m⁴ against A·L² ~ 1e-4 m⁴: the bending terms are 1e-26 of the axial ones
    np.testing.assert_allclose(deck_w2, native_w2, rtol=1e-10)


@pytest.mark.slow
def test_a_member_search_on_the_deck_checks_capacities(truss, tmp_path, capsys):
    from cmsoc.cli import main
    assert main(["search", str(CONFIGS / "nastran_truss.toml"), "--out", str(tmp_path / "out"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    group = next(g for g in out["groups"] if g["n_actuators"] == 1)
    assert group["status"] == "exhaustive"
    # every checked set's capacity is its member's min(σ_y·A, π²EI/L²) from the deck's PTUBE and MAT1
    caps = {}
    for line in truss.model.mesh.lines:
        sec = truss.model.sections[line.section]
        L = float(np.linalg.norm(np.subtract(*truss.model.mesh.coords[[line.nodes[-1] - 1, line.nodes[0] - 1]])))
        caps[line.label] = min(2.4e8 * sec.area, math.pi**2 * 7.0e10 * min(sec.Iz, sec.Iy) / L**2)
    caps["L1"], caps["D1"] = caps["E1"], caps["E5"]          # the named actuators replace these members
    assert group["top"]
    for row in group["top"]:
        for name, cap in row["capacity"].items():
            assert cap == pytest.approx(caps[name], rel=1e-13)
        assert row["feasible"] == all(row["peak_forces"][a] <= row["capacity"][a] for a in row["actuators"])


def test_modes_compares_with_the_f06(tmp_path, capsys):
    deck = shared_data("nastran", "pyyeti_full", "full.dat")
    cfg = tmp_path / "full.toml"
    cfg.write_text(f'[model]\ntype = "nastran"\nbdf = "{deck}"\nf06 = "{deck.with_suffix(".out")}"\n'
                   '[modes]\ncount = 30\n', encoding="utf-8")
    out = _modes_json(capsys, cfg)
    assert out["n_rigid"] == 6 and out["rigid"]["tolerance_omega2"] > max(abs(w) for w in out["rigid"]["omega2"])
    f06 = out["f06"]
    assert f06["count"] == 30 and f06["n_rigid"] == 6 and f06["rigid_ok"]
    assert f06["worst_relative"] <= 1e-6           # the f06 prints 7 digits of ω²


def test_exact_matrices_from_an_op4_with_the_deck_for_geometry(tmp_path, capsys):
    folder = _pyyeti("nas2cam_extseout")
    cfg = tmp_path / "cb.toml"
    cfg.write_text(f'[model]\ntype = "nastran"\nbdf = "{folder / "inboard.blk"}"\nmatrices = "{folder / "nas2cam.op4"}"\n'
                   f'f06 = "{folder / "assemble.out"}"\n[modes]\ncount = 12\n', encoding="utf-8")
    out = _modes_json(capsys, cfg)
    assert out["n_dof"] == 54 and out["n_rigid"] == 6
    assert out["f06"]["worst_relative"] <= 1e-6 and out["f06"]["rigid_ok"]
    assert "DOF order from nas2cam.op2 USET" in out["diagnostic"]
    study = cmsoc.load_study(cfg)
    assert study.model.full_dof("3.ux", "x") >= 0          # the boundary grids are nodes: between actuators work
    assert study.model.mesh.coords.shape[1] == 3


def test_a_ten_digit_punch_of_the_free_system_loads(tmp_path):
    """The same 54 DOFs as a DMIG punch (10 digits): six rigid modes within the rounding of the punch, the
    elastic ω² within the first-order bound of that rounding of the full-precision ones."""
    from pyyeti.nastran import bulk, n2p, op2
    import pandas as pd

    nas = op2.rdnas2cam(str(_pyyeti("nas2cam_extseout", "nas2cam.op2").with_suffix("")))
    M, K, uset = nas["maa"][0], nas["kaa"][0], nas["uset"][0]
    dof = uset.index.to_frame().values[n2p.mksetpv(uset, "g", "a"), :2]
    idx = pd.MultiIndex.from_arrays([dof[:, 0], dof[:, 1]])
    punch = tmp_path / "system.pch"
    with open(punch, "w") as fh:
        bulk.wtdmig(fh, {"MAA": pd.DataFrame(M, idx, idx), "KAA": pd.DataFrame(K, idx, idx)})
    study = cmsoc.study_from_dict({"model": {"type": "matrices", "format": "nastran_dmig", "mass": str(punch),
                                             "stiffness": str(punch)}})
    assert study.model.matrix_rtol == pytest.approx(5e-10)
    modes = cmsoc.modal_analysis(study.model, 20)
    exact = cmsoc.modal_analysis(cmsoc.model_from_matrices(M, K), 20)
    assert modes.n_rigid == exact.n_rigid == 6
    assert np.abs(modes.rigid_omega2).max() <= modes.rigid_tol
    w2, ref = modes.omega[6:] ** 2, exact.omega[6:] ** 2
    # rounding each entry by 5e-10 relative moves ω² by at most 5e-10·(|φ|ᵀ|K||φ| + ω²|φ|ᵀ|M||φ|)
    phi = exact.shapes[:, 6:]
    bound = 5e-10 * (np.einsum("ij,ij->j", abs(phi), abs(K) @ abs(phi))
                     + ref * np.einsum("ij,ij->j", abs(phi), abs(M) @ abs(phi)))
    assert np.all(np.abs(w2 - ref) <= bound) and np.abs(w2 / ref - 1).max() <= 1e-5


def test_bad_input_names_the_file_and_field(tmp_path):
    solid = shared_data("nastran", "solid_shell_bar", "mode_solid_shell_bar.bdf")
    with pytest.raises(InputError) as e:
        cmsoc.study_from_dict({"model": {"type": "nastran", "bdf": str(solid)}}, tmp_path / "s.toml")
    assert e.value.field == "model.bdf" and "CHEXA (1)" in e.value.message and "CQUAD4 (4)" in e.value.message
    folder = _pyyeti("nas2cam_extseout")
    with pytest.raises(InputError) as e:
        cmsoc.study_from_dict({"model": {"type": "nastran", "bdf": str(folder / "inboard.blk"),
                                         "matrices": str(folder / "nas2cam.op4"), "stiffness": "KXX"}})
    assert e.value.field == "model.matrices" and "KAA" in e.value.message.upper()
    with pytest.raises(InputError) as e:
        cmsoc.study_from_dict({"model": {"type": "nastran", "bdf": str(tmp_path / "none.bdf")}})
    assert e.value.field == "model.bdf"
    with pytest.raises(InputError) as e:
        cmsoc.study_from_dict({"model": {"type": "nastran", "bdf": str(CONFIGS / "nastran_truss.bdf"),
                                         "f06": str(tmp_path / "none.f06")}}, tmp_path / "x.toml")
    assert e.value.field == "model.f06" and "none.f06" in e.value.message
    with pytest.raises(InputError) as e:
        cmsoc.study_from_dict({"model": {"type": "nastran", "bdf": str(CONFIGS / "nastran_truss.bdf"),
                                         "colour": "red"}})
    assert e.value.field == "model.colour"


@pytest.mark.slow
def test_en1993_resistances_of_the_decks_tubes(tmp_path, capsys):
    """[model] sections gives what a deck cannot (the buckling curve); EN 1993-1-1 §6.3.1 by hand for the
    PTUBE 1 longeron (OD 40, t 3 mm, L = 1 m, S240-like aluminium here only as numbers, curve a, γ_M1 = 1.1):
    N_cr = π²EI/L², λ̄ = √(A f_y/N_cr), Φ = ½(1 + α(λ̄ − 0.2) + λ̄²), χ = 1/(Φ + √(Φ² − λ̄²)), N_b,Rd = χ A f_y/γ_M1;
    the compressive peak (max F_a) against it, the tensile one against A f_y/γ_M0."""
    from cmsoc.cli import main
    text = (CONFIGS / "nastran_truss.toml").read_text(encoding="utf-8")
    text = text.replace('bdf = "nastran_truss.bdf"', f'bdf = "{CONFIGS / "nastran_truss.bdf"}"\n'
                                                     'sections = { all = { buckling_curve = "a" } }')
    text = text.replace('force_limit = "capacity"', 'force_limit = "capacity"\ncapacity_code = "en1993"\n'
                                                    'gamma_m = [1.0, 1.1]')
    cfg = tmp_path / "en.toml"
    cfg.write_text(text, encoding="utf-8")
    assert main(["search", str(cfg), "--out", str(tmp_path / "out"), "--json", "--quiet"]) == 0
    group = next(g for g in json.loads(capsys.readouterr().out)["groups"] if g["n_actuators"] == 1)
    row = next(r for r in group["top"] if r["actuators"] == ["L1"])
    D, t, L, E, fy = 0.04, 0.003, 1.0, 7.0e10, 2.4e8
    A, I = math.pi * (D**2 - (D - 2 * t) ** 2) / 4, math.pi * (D**4 - (D - 2 * t) ** 4) / 64
    ncr = math.pi**2 * E * I / L**2
    lam = math.sqrt(A * fy / ncr)
    phi = 0.5 * (1 + 0.21 * (lam - 0.2) + lam**2)
    chi = 1 / (phi + math.sqrt(phi**2 - lam**2))
    check = row["capacity_check"]["L1"]
    assert check["code"] == "en1993" and check["figures"]["chi"] == pytest.approx(chi, rel=1e-12)
    assert check["compression"]["resistance"] == pytest.approx(chi * A * fy / 1.1, rel=1e-12)
    assert check["tension"]["resistance"] == pytest.approx(A * fy, rel=1e-12)
    assert check["compression"]["governs"] == "buckling" and check["tension"]["governs"] == "yield"
    assert check["tension"]["peak"] <= row["peak_forces"]["L1"] * (1 + 1e-12)
    assert max(check["tension"]["peak"], check["compression"]["peak"]) == pytest.approx(row["peak_forces"]["L1"],
                                                                                          rel=1e-12)


@pytest.mark.slow
def test_the_terminal_gives_each_infeasible_rows_reason(tmp_path, capsys):
    """#30: a checked set outside its limits is not just an 'x': its row says why, in words."""
    from cmsoc.cli import main
    assert main(["search", str(CONFIGS / "nastran_truss.toml"), "--out", str(tmp_path / "out"), "--quiet"]) == 0
    rows = [ln for ln in capsys.readouterr().out.splitlines() if ln.strip().startswith("x ")]
    assert rows and all(" — peak force above the member's capacity" in ln for ln in rows), rows
