"""Typed model specs: a frame from plain data (no TOML, no tables) through scenarios, search and capacity
checks; the spec route equals the TOML route (the layers' imports: tests/test_architecture.py)."""

import dataclasses
import math

import numpy as np
import pytest

import cmsoc
from cmsoc.capacity import member_capacity
from cmsoc.errors import InputError
from cmsoc.placement.scenarios import scenario_model
from cmsoc.analysis import analysis



def _truss(scale_E: float = 1.0):
    """A plane Warren truss, 4 bays of 2 m, 1.5 m deep, pin-jointed members (I tiny), S355 CHS-like rods."""
    bays, w, h = 4, 2.0, 1.5
    bottom = [(i * w, 0.0) for i in range(bays + 1)]
    top = [((i + 0.5) * w, h) for i in range(bays)]
    coords = np.array(bottom + top)
    nb = bays + 1
    el = [(i, i + 1) for i in range(bays)] + [(nb + i, nb + i + 1) for i in range(bays - 1)]
    el += [(i, nb + i) for i in range(bays)] + [(i + 1, nb + i) for i in range(bays)]
    mats = {"s355": cmsoc.Material(E=2.1e11 * scale_E, density=7850.0, yield_stress=3.55e8)}
    secs = {"chs": cmsoc.SectionSpec("s355", area=1.117e-3, Iz=7.3e-7)}
    return coords, np.array(el), mats, secs


def test_a_frame_from_arrays_equals_the_same_frame_from_tables():
    coords, el, mats, secs = _truss()
    model = cmsoc.frame_from_arrays(coords, el, materials=mats, sections=secs, supports={0: "all", 4: ("uy",)})
    tables = {"model": {"type": "frame2d"},
              "materials": {"s355": {"E": 2.1e11, "density": 7850.0, "yield_stress": 3.55e8}},
              "sections": {"chs": {"material": "s355", "area": 1.117e-3, "Iz": 7.3e-7}},
              "nodes": {str(k + 1): list(x) for k, x in enumerate(coords)},
              "elements": [{"nodes": [str(i + 1), str(j + 1)], "section": "chs"} for i, j in el],
              "supports": [{"nodes": ["1"], "dofs": "all"}, {"nodes": ["5"], "dofs": ["uy"]}]}
    ref = cmsoc.study_from_dict(tables).model
    assert model.dof_labels == ref.dof_labels
    assert abs(model.stiffness - ref.stiffness).max() == 0 and abs(model.mass - ref.mass).max() == 0
    assert isinstance(model.spec, cmsoc.FrameSpec)


def test_a_frame_from_arrays_goes_through_scenarios_search_and_capacities():
    coords, el, mats, secs = _truss()
    model = cmsoc.frame_from_arrays(coords, el, materials=mats, sections=secs, supports={0: "all", 4: ("uy",)})
    stiffer = cmsoc.Scenario(name="stiff", scale={"materials.s355.E": 1.21}, field="scenarios[0]")
    search = cmsoc.SearchSettings(modes=(2,), actuators=(1, 2), candidates="members", method="exhaustive",
                                  objective="kappa", robust="worst", load="case", case="ref")
    case = cmsoc.Case(name="ref", actuators=(), modes=2, initial_displacement={"7.uy": -0.01})
    study = cmsoc.Study(model=model, cases=(case,), search=search, scenarios=(stiffer,), mode_count=4)
    # the scenario scales the spec: E × 1.21 scales K, so ω × 1.1 exactly
    sm = scenario_model(study, stiffer)
    np.testing.assert_allclose(cmsoc.modal_analysis(sm, 4).omega, analysis(study).modes.omega[:4] * 1.1, rtol=1e-12)
    result = cmsoc.run_search(study, with_control=False)
    assert all(g.status == "exhaustive" for g in result.groups)
    # a member's capacity from the spec's material and section, by hand: σ_y·A and π²EI/L²
    from cmsoc.actuators import between
    cap = member_capacity(model, between(model, "d", "1", "6"))
    L = math.hypot(1.0, 1.5)
    assert cap.member == "1-6" and cap.length == pytest.approx(L, rel=1e-15)
    assert cap.yield_force == pytest.approx(3.55e8 * 1.117e-3, rel=1e-15)
    assert cap.buckling_force == pytest.approx(math.pi**2 * 2.1e11 * 7.3e-7 / L**2, rel=1e-14)
    # and through the search with the control stage: every checked set's capacity is its member's
    checked = cmsoc.run_search(dataclasses.replace(study, search=dataclasses.replace(search, force_limit="capacity",
                                                                                       robust="nominal")))
    rows = [r for g in checked.groups for r in g.to_dict()["top"]]
    assert rows
    for r in rows:
        for name, cap in r["capacity"].items():
            a = study.model.mesh.coords[[int(n) - 1 for n in name.split("-")]]
            length = float(np.linalg.norm(a[1] - a[0]))
            assert cap == pytest.approx(min(3.55e8 * 1.117e-3, math.pi**2 * 2.1e11 * 7.3e-7 / length**2), rel=1e-14)


def test_specs_check_themselves():
    with pytest.raises(InputError) as e:
        cmsoc.Material(E=-1.0, density=1.0, field="materials.x")
    assert e.value.field == "materials.x.E"
    with pytest.raises(InputError) as e:
        cmsoc.Material(E=1.0, density=1.0, nu=0.7)
    assert e.value.field == "materials.nu" and "Poisson" in e.value.message
    coords, el, mats, secs = _truss()
    with pytest.raises(InputError) as e:
        cmsoc.FrameSpec(kind="frame2d", materials=mats, sections={"x": cmsoc.SectionSpec("alu", area=1.0, Iz=1.0)})
    assert e.value.field == "sections.x.material"
    with pytest.raises(InputError) as e:
        cmsoc.frame_from_arrays(coords, el, materials=mats, sections=secs, supports={0: ("uz",)})
    assert e.value.field == "supports[0].dofs"


def test_model_from_matrices_keeps_the_rounding():
    M = np.diag([2.0, 1.0])
    K = np.array([[1.0, -1.0], [-1.0, 1.0]]) * 1e3
    m = cmsoc.model_from_matrices(M, K, ["a", "b"], matrix_rtol=5e-10)
    modes = cmsoc.modal_analysis(m, 2)
    assert modes.n_rigid == 1 and modes.omega[1] ** 2 == pytest.approx(1e3 * 1.5, rel=1e-12)
    assert m.matrix_rtol == 5e-10 and modes.matrix_rtol == 5e-10


def test_the_shipped_frame_builds_from_its_spec_again(frame):
    again = cmsoc.build_model(frame.model.spec)
    assert again.dof_labels == frame.model.dof_labels
    assert abs(again.stiffness - frame.model.stiffness).max() == 0
    scaled = dataclasses.replace(frame.model.spec).scaled("sections", "member", "area", 2.0, "x")
    assert scaled.sections["member"].area == 2 * frame.model.spec.sections["member"].area


