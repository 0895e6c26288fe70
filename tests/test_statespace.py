"""State-space export of a controlled case, checked with python-control."""

import json

import numpy as np
import pytest

class _PythonControl:
    """python-control (in the test extra: never skipped), imported on first use, not at collection
    (it loads scipy.signal: 0.8 s in every test process)."""

    def __getattr__(self, name):
        if name.startswith("_"):               # pytest's collection asks for _mock_name and the like
            raise AttributeError(name)
        import control as module
        return getattr(module, name)


control = _PythonControl()

from cmsoc.cases import control_case
from cmsoc.control import assign_poles
from cmsoc.statespace import case_state_space


def _match(a, b, rtol):
    """Every eigenvalue of ``a`` has one of ``b`` within rtol (relative to its size)."""
    a, b = np.sort_complex(np.asarray(a)), list(np.asarray(b))
    for z in a:
        k = int(np.argmin([abs(z - w) for w in b]))
        assert abs(z - b[k]) <= rtol * max(abs(z), 1.0), (z, b[k])
        b.pop(k)


@pytest.mark.parametrize("config, case", [("frame", "case1"), ("frame", "case7"), ("gantry", "caseB"),
                                          ("mast", "case6")])
@pytest.mark.slow
def test_closed_loop_poles_reproduced_by_python_control(request, config, case):
    study = request.getfixturevalue(config)             # the shipped study (conftest)
    c = study.case(case)
    cc = control_case(study, c, cross_check=False)
    ss = case_state_space(study, c, cc, dof=config != "mast")
    n, n_a = cc.problem.n_modes, cc.problem.n_actuators
    modal = ss.modal_closed
    assert modal.A.shape == (2 * n, 2 * n) and modal.B.shape == (2 * n, n_a)
    assert modal.C.shape == (len(c.control.outputs) + n_a, 2 * n) and modal.D.shape == (modal.C.shape[0], n_a)
    sys_cl = control.ss(modal.A, modal.B, modal.C, modal.D)
    _match(control.poles(sys_cl), cc.law.poles if len(cc.law.poles) == 2 * n else np.linalg.eigvals(cc.law.closed_loop),
           1e-10)
    # the control stage's pole table (α, β per mode) from python-control's poles
    ours = assign_poles(np.asarray(sys_cl.A))
    for p, q in zip(ours, cc.poles):
        assert p.mode == q.mode
        assert p.alpha == pytest.approx(q.alpha, rel=1e-10) and p.beta == pytest.approx(q.beta, rel=1e-10, abs=1e-12)
    # open loop: the structure's own poles ±iω (plus damping)
    _match(control.poles(control.ss(ss.modal_open.A, ss.modal_open.B, ss.modal_open.C, ss.modal_open.D)),
           np.linalg.eigvals(cc.problem.state_matrix), 1e-10)
    # the force outputs of the closed loop are −K x (D = I on the added input)
    x = np.arange(1, 2 * n + 1, dtype=float)
    np.testing.assert_allclose(modal.C[-n_a:] @ x, -cc.law.gains @ x, rtol=1e-12)
    if ss.dof_closed is not None:
        d = ss.dof_closed
        nd = study.model.n_dof
        assert d.A.shape == (2 * nd, 2 * nd)
        full = control.poles(control.ss(d.A, d.B, d.C, d.D))
        # the controlled poles are poles of the DOF closed loop too (gains see only the controlled modes)
        ctl_poles = np.linalg.eigvals(cc.law.closed_loop)
        for z in ctl_poles:
            assert np.min(np.abs(full - z)) <= 1e-8 * max(abs(z), 1.0), z
        # and the DOF open loop has the modes' frequencies
        w = np.sort(np.abs(control.poles(control.ss(ss.dof_open.A, ss.dof_open.B, ss.dof_open.C, ss.dof_open.D)).imag))
        for om in cc.problem.omega:
            assert np.min(np.abs(w - om)) <= 1e-8 * om
    d = ss.to_dict()
    json.dumps(d)
    assert d["modal"]["closed_loop"]["inputs"] == list(cc.structural.actuators)
    assert d["modal"]["closed_loop"]["outputs"][-n_a:] == [f"F_{a}" for a in cc.structural.actuators]


def test_step_response_of_modal_closed_loop_matches_flow(frame):
    """python-control's initial-condition response equals the control stage's closed-form states."""
    study = frame
    c = study.case("case1")
    cc = control_case(study, c, cross_check=False)
    ss = case_state_space(study, c, cc, dof=False)
    t = np.linspace(0, 0.2, 201)
    resp = control.initial_response(control.ss(ss.modal_closed.A, ss.modal_closed.B, ss.modal_closed.C,
                                               ss.modal_closed.D), T=t, X0=cc.x0)
    y = np.asarray(resp.outputs).T
    n_a = cc.problem.n_actuators
    np.testing.assert_allclose(y[:, -n_a:], cc.forces(t), rtol=1e-6, atol=1e-6 * np.abs(cc.forces(t)).max())
