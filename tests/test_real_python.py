"""cmsoc from Python and notebooks: the python-control hand-off, tidy frames, HTML tables.

python-control is the independent reference: its ``lqr`` on cmsoc's open loop, with the weight the
control stage puts on the actuator forces (R_F = B̂ᵀRB̂: R weights the modal controls U = B̂F_a),
gives the control stage's gains and poles.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import cmsoc
from cmsoc.errors import InputError
from cmsoc.analysis import analysis

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gantry():
    return cmsoc.load_study(ROOT / "configs" / "gantry.toml")


@pytest.mark.parametrize("case", ["caseB", "caseC", "caseD"])
def test_state_space_hand_off_to_python_control(gantry, case):
    """closed loop → control.StateSpace with the control stage's poles (1e-12); python-control's lqr on
    the open loop gives the same gains and poles (1e-10; observed 4e-15)."""
    control = pytest.importorskip("control")
    cc = cmsoc.control_case(gantry, gantry.case(case))
    closed = cmsoc.state_space(gantry, case).to_control()
    assert isinstance(closed, control.StateSpace)
    assert closed.input_labels == list(cc.structural.actuators)
    scale = np.abs(cc.law.poles).max()
    assert np.allclose(np.sort_complex(closed.poles()), np.sort_complex(cc.law.poles), rtol=0, atol=1e-12 * scale)
    opened = cmsoc.state_space(gantry, case, loop="open").to_control()
    p = cc.problem
    K, _, E = control.lqr(opened.A, opened.B, np.diag(np.concatenate([p.Qd, p.Qv])),
                          p.B_hat.T @ np.diag(p.R) @ p.B_hat)
    assert np.allclose(K, cc.law.gains, rtol=1e-10, atol=1e-10 * np.abs(cc.law.gains).max())
    assert np.allclose(np.sort_complex(E), np.sort_complex(cc.law.poles), rtol=0, atol=1e-10 * scale)


@pytest.mark.parametrize("coordinates", ["modal", "dof"])
def test_to_control_on_a_frame_whose_dof_names_have_dots(coordinates):
    """python-control refuses '.' in a signal's name; a frame's outputs ("27.ux") arrive as "27_ux", the
    poles unchanged (1e-12)."""
    control = pytest.importorskip("control")
    frame = cmsoc.load_study(ROOT / "configs" / "frame.toml")
    ss = cmsoc.state_space(frame, "case1", coordinates=coordinates)
    sys_ = ss.to_control()
    assert isinstance(sys_, control.StateSpace)
    assert sys_.output_labels == [ss.control_names("outputs")[o] for o in ss.outputs]
    assert all("." not in lab for lab in sys_.output_labels + sys_.state_labels + sys_.input_labels)
    assert "27_ux" in sys_.output_labels or coordinates == "modal" and not ss.outputs
    scale = np.abs(ss.poles).max()
    assert np.allclose(np.sort_complex(sys_.poles()), np.sort_complex(ss.poles), rtol=0, atol=1e-12 * scale)


def test_state_space_dof_coordinates_and_bad_arguments(gantry):
    frame = cmsoc.load_study(ROOT / "configs" / "frame.toml")
    dof = cmsoc.state_space(frame, "case1", coordinates="dof")
    assert dof.A.shape == (2 * frame.model.n_dof,) * 2
    for key, value in (("loop", "half"), ("coordinates", "physical")):
        with pytest.raises(InputError) as err:
            cmsoc.state_space(gantry, "caseB", **{key: value})
        assert err.value.field == key


def test_massless_model_dof_state_space_is_condensed_and_has_the_control_stages_poles(tmp_path):
    """The tied, massless portal frame: the DOF system over the DOFs that carry mass (the others condensed
    statically); its open-loop poles are ±iω of every mode of the modal analysis, its closed loop holds the
    control stage's poles; stiffness-proportional damping on massless DOFs is refused naming why."""
    text = (ROOT / "tests" / "data" / "real" / "portal_frame2d.toml").read_text() + '''
[actuators]
D1 = { between = [1, 5] }
[[cases]]
name = "one"
actuators = ["D1"]
modes = 1
initial_modal = [1.0]
'''
    path = tmp_path / "portal.toml"
    path.write_text(text)
    study = cmsoc.load_study(path)
    assert cmsoc.state_space(study, "one").A.shape == (2, 2)
    model = study.model
    n_mass = model.n_dof - len(model.massless)
    assert len(model.massless) > 0
    open_ = cmsoc.state_space(study, "one", loop="open", coordinates="dof")
    assert open_.A.shape == (2 * n_mass,) * 2
    omega = np.sort(np.abs(np.linalg.eigvals(open_.A).imag))[::2]
    modes = analysis(study).modes_upto(n_mass)
    assert np.allclose(omega, np.sort(modes.omega[:n_mass]), rtol=1e-8)
    closed = cmsoc.state_space(study, "one", coordinates="dof")
    cc = cmsoc.control_case(study, study.case("one"))
    poles = np.linalg.eigvals(closed.A)
    for p in cc.law.poles:                                  # the controlled mode's poles are the control stage's
        assert np.min(np.abs(poles - p)) < 1e-8 * abs(p)
    damped = path.read_text().replace('initial_modal = [1.0]', 'initial_modal = [1.0]\nrayleigh = { alpha = 0.0, beta = 1e-4 }')
    path.write_text(damped)
    with pytest.raises(InputError, match="carry no mass and the damping acts on them"):
        cmsoc.state_space(cmsoc.load_study(path), "one", coordinates="dof")


def test_search_frame_is_tidy_and_results_render_as_tables():
    """to_frame(): one row per ranked set with n_modes, n_actuators, status and actuators as a list; every
    result renders as an HTML table for a notebook."""
    frame = cmsoc.load_study(ROOT / "configs" / "frame.toml")
    result = cmsoc.run_search(frame)
    df = result.to_frame()
    assert {"n_modes", "n_actuators", "status", "rank", "actuators", "lambda", "kappa", "score",
            "peak_force"} <= set(df.columns)
    assert len(df) == sum(len(g.top) for g in result.groups)
    assert all(isinstance(a, list) for a in df["actuators"])
    assert set(df["status"]) == {"exhaustive"}
    assert list(df[df.n_actuators == 2]["actuators"].iloc[0]) == list(result.groups[1].top[0].actuators)
    case = frame.case("case1")
    for obj in (result, frame.modes, cmsoc.structural_case(frame, case), cmsoc.control_case(frame, case),
                cmsoc.verify_case(frame, frame.case("verify2")), cmsoc.state_space(frame, "case1")):
        html = obj._repr_html_()
        assert "<table" in html and "</table>" in html


@pytest.mark.parametrize("loop", ["closed", "open"])
@pytest.mark.parametrize("coordinates", ["modal", "dof"])
def test_to_control_on_an_imported_model_with_scalar_points(loop, coordinates, tmp_path):
    """An imported chain whose DOFs are "1.ux", "2.ux" and a scalar point "10.s" (npz and a DOF list):
    the names arrive in python-control as "1_ux" / "10_s"; the closed loop's poles equal control_case's."""
    import scipy.sparse as sp
    control = pytest.importorskip("control")
    K = sp.csr_matrix(np.array([[2.0, -1.0, 0.0], [-1.0, 2.0, -1.0], [0.0, -1.0, 1.0]]) * 1e4)
    M = sp.csr_matrix(np.diag([1.0, 1.0, 0.5]))
    sp.save_npz(tmp_path / "K.npz", K)
    sp.save_npz(tmp_path / "M.npz", M)
    (tmp_path / "dofs.txt").write_text("1.ux\n2.ux\n10.s\n", encoding="utf-8")
    study = cmsoc.study_from_dict({
        "model": {"type": "matrices", "mass": "M.npz", "stiffness": "K.npz", "dofs": "dofs.txt"},
        "actuators": {"F1": {"vector": {"1.ux": 1.0, "2.ux": -1.0}}, "F2": {"vector": {"10.s": 1.0}}},
        "cases": [{"name": "c", "actuators": ["F1", "F2"], "modes": 3, "initial_modal": [0.01, 0.01, 0.01],
                   "outputs": ["2.ux", "10.s"]}]}, tmp_path / "chain.toml")
    cc = cmsoc.control_case(study, study.case("c"))
    ss = cmsoc.state_space(study, "c", loop=loop, coordinates=coordinates)
    sys_ = ss.to_control()
    labels = sys_.output_labels + sys_.state_labels + sys_.input_labels
    assert all("." not in lab for lab in labels) and {"2_ux", "10_s"} <= set(sys_.output_labels)
    assert coordinates == "modal" or "10_s" in sys_.state_labels
    if loop == "closed":
        scale = np.abs(cc.law.poles).max()
        assert np.allclose(np.sort_complex(sys_.poles()), np.sort_complex(cc.law.poles), rtol=0, atol=1e-10 * scale)


@pytest.mark.slow
def test_to_control_on_the_mast():
    control = pytest.importorskip("control")
    mast = cmsoc.load_study(ROOT / "configs" / "mast.toml")
    cc = cmsoc.control_case(mast, mast.case("case1"))
    sys_ = cmsoc.state_space(mast, "case1").to_control()
    assert isinstance(sys_, control.StateSpace) and all("." not in lab for lab in sys_.output_labels)
    scale = np.abs(cc.law.poles).max()
    assert np.allclose(np.sort_complex(sys_.poles()), np.sort_complex(cc.law.poles), rtol=0, atol=1e-10 * scale)
