"""Verification stage (§5.4, Appendix C): exact modal superposition, Newmark, load steps, spillover."""

import dataclasses

import numpy as np
import pytest
import scipy.linalg as la

from cmsoc import thesis as th
from cmsoc import verify as vf
from cmsoc.actuators import input_matrix
from cmsoc.cases import control_case, verify_case
from helpers import CONFIGS
from cmsoc.analysis import analysis


@pytest.fixture(scope="module")
def verify2(frame):
    return frame.case("verify2")


def test_two_mode_model_reproduces_control_stage(frame, verify2):
    """§5.4 / Figure 5-10: the control force on the same two modes gives the control stage's
    d_x^7 (to 1e-6 relative; exact integration, so it is at rounding level)."""
    r = verify_case(frame, verify2, modes=2, method="modal", outputs=["7.ux"])
    assert r.max_rel_error < 1e-6
    assert r.max_abs_error < 1e-6 * np.abs(r.control_response).max()


def test_four_modes_residual_vibration_is_mode_3(frame, verify2):
    """Figure 5-11 / C-6: with four modes a residual vibration at 35.0 Hz (mode 3) persists and
    mode 4 is not excited (the actuator and the initial state barely see it)."""
    r = verify_case(frame, verify2, modes=4, method="modal", outputs=["7.ux", "38.uy"])
    (m3, f3, a3), (m4, f4, a4) = r.residual_modes
    assert (m3, m4) == (3, 4)
    th.APPC_RESIDUAL_HZ.check(f3, "residual frequency")
    assert a4 < 1e-3 * a3
    # the late response is a 35 Hz oscillation: its dominant frequency after the controlled modes decay
    late = r.times > 0.25
    y = r.response[late, 0] - r.control_response[late, 0]
    spec = np.abs(np.fft.rfft(y * np.hanning(len(y)), n=1 << 16))
    freq = np.fft.rfftfreq(1 << 16, d=r.times[1] - r.times[0])
    assert freq[np.argmax(spec)] == pytest.approx(th.APPC_RESIDUAL_HZ.expected, abs=0.5)   # the FFT's resolution


def test_exact_and_piecewise_linear_integrations_agree(frame, verify2):
    """Two independent integrations of the modal equations: closed form for the exponential force
    and the exact linear-load propagator for the same force sampled finely."""
    cc = control_case(frame, verify2)
    modes = analysis(frame).compute_modes(6)
    phiB = modes.shapes.T @ input_matrix(frame.model, frame.actuator_list(["F2"]))
    x0 = np.zeros(12)
    x0[:2] = cc.x0[:2]
    F = vf.control_force(cc.flow, cc.law.gains)
    sampled = vf.sample(F, 0.2, 1e-5)
    a = vf.modal_transient(modes.omega, np.zeros(6), phiB, x0, F, sampled.times)
    b = vf.modal_transient(modes.omega, np.zeros(6), phiB, x0, sampled)
    np.testing.assert_allclose(b.states[:, :6], a.states[:, :6], atol=1e-7 * np.abs(a.states[:, :6]).max())


def test_free_response_closed_form_matches_expm():
    omega = np.array([0.0, 2.0, 3.0, 1.0, 5.0])
    delta = np.array([0.0, 0.0, 0.6, 2.0, 14.0])           # rigid, undamped, under-, critically, over-damped
    x0 = np.array([1.0, -0.5, 0.3, 0.7, 0.2, 0.4, 1.0, -1.0, 0.5, 2.0])
    t = np.linspace(0, 3, 7)
    eta, vel = vf.free_response(omega, delta, x0, t)
    for i in range(5):
        A = np.array([[0, 1], [-omega[i] ** 2, -delta[i]]])
        ref = np.array([la.expm(A * tt) @ [x0[i], x0[5 + i]] for tt in t])
        np.testing.assert_allclose(np.c_[eta[:, i], vel[:, i]], ref, atol=1e-10)


def test_newmark_converges_as_dt_squared(frame, verify2):
    """Newmark (average acceleration) on the full 114-DOF model against exact modal integration of
    the same model (all 114 modes): the error in the modal coordinates of modes 1–4 falls as Δt²."""
    cc = control_case(frame, verify2)
    m = frame.model
    modes = analysis(frame).compute_modes(m.n_dof)
    phi = modes.shapes
    B = input_matrix(m, frame.actuator_list(["F2"]))
    F = vf.control_force(cc.flow, cc.law.gains)
    x0 = np.zeros(2 * m.n_dof)
    x0[:2] = cc.x0[:2]
    T = 0.1
    ref = vf.modal_transient(modes.omega, np.zeros(m.n_dof), phi.T @ B, x0, F, np.arange(0, T + 1e-12, 2.5e-5))
    rows = (m.mass @ phi[:, :4]).T
    errors = []
    for dt in (4e-4, 2e-4, 1e-4):
        system = vf.SecondOrderSystem(M=m.mass, K=m.stiffness, B=B, rows=rows)
        r = vf.newmark(system, F, phi @ x0[:m.n_dof], np.zeros(m.n_dof), dt, T)
        errors.append(np.abs(r.outputs - ref.eta[:: int(round(dt / 2.5e-5)), :4]).max())
    rates = np.log2(np.array(errors[:-1]) / np.array(errors[1:]))
    assert np.all(np.abs(rates - 2.0) < 0.1), rates


def test_newmark_full_model_matches_all_mode_superposition(frame, verify2):
    """Δt = 1e-4 s: Newmark on the full model agrees with the exact superposition of all modes
    to its own time-discretisation error (a few 1e-6 m at d_x^7 over 0.4 s)."""
    nm = verify_case(frame, verify2, modes=4, method="newmark", outputs=["7.ux"], dt=1e-4)
    full = verify_case(frame, verify2, modes=frame.model.n_dof, method="modal", outputs=["7.ux"], dt=1e-4)
    assert np.abs(nm.response - full.response).max() < 1e-5


def test_four_modes_plus_static_correction_match_all_modes(frame, verify2):
    """Figure C-7 / C.6 claims four-mode superposition within 1e-6 m of the full model at d_x^7.
    Physics: the modes above 4 respond quasi-statically to the concentrated actuator force, so
    four modes alone miss their static share; the mode-acceleration correction adds it,

        q ≈ Φ_4 η_4 + (K⁻¹ − Σ_{i≤4} φ_i φ_iᵀ/ω_i²) B F_a(t).

    Appendix C's initial state η(0) = (0.005, 0.002), exact integration, 0.4 s, measured at d_x^7:
    four modes alone differ from the all-mode (114) solution by 1.83e-5 m; with the correction by
    4.6e-6 m, and that rest is the undamped free vibration of the truncated modes, which start at
    rest from zero while F_a(0) = −8.89 N acts at once: its static share at t = 0 is 4.40e-6 m.
    (Newmark on the full model is within 3.6e-6 m of the all-mode solution.)
    """
    from scipy.sparse.linalg import spsolve

    appc = dataclasses.replace(verify2, initial_modal=th.APPC_ETA0)
    m4 = verify_case(frame, appc, modes=4, method="modal", outputs=["7.ux"], dt=1e-4)
    full = verify_case(frame, appc, modes=frame.model.n_dof, method="modal", outputs=["7.ux"], dt=1e-4)
    np.testing.assert_array_equal(m4.times, full.times)
    m = frame.model
    B = input_matrix(m, frame.actuator_list(list(appc.actuators)))
    modes = analysis(frame).compute_modes(4)
    phi, omega = modes.shapes[:, :4], modes.omega[:4]
    row = m.dof_vector("7.ux", "7.ux")
    KinvB = spsolve(m.stiffness.tocsc(), B).reshape(B.shape)
    static_truncated = row @ KinvB - (row @ phi / omega**2) @ (phi.T @ B)         # (n_a,): modes ≥ 5, static
    F = m4.control.forces(m4.times)
    corrected = m4.response[:, 0] + F @ static_truncated

    four_only = np.abs(m4.response[:, 0] - full.response[:, 0]).max()
    with_correction = np.abs(corrected - full.response[:, 0]).max()
    assert four_only == pytest.approx(1.83e-5, rel=0.05)
    assert four_only > 10 * th.APPC_FOUR_MODES_VS_FULL.printed           # C.6's claim does not hold here
    assert with_correction < 6e-6 and with_correction < 0.3 * four_only   # a few µm
    start_transient = abs(F[0] @ static_truncated)
    assert start_transient == pytest.approx(4.40e-6, rel=0.02)
    assert with_correction < 1.1 * start_transient                        # the rest: modes ≥ 5 ringing from t = 0


def test_figure_c3_force_samples(frame, verify2):
    """Figure C-3: F_act(nΔt) for the Appendix C initial state η(0) = (0.005, 0.002), 10 digits
    printed from single-precision shapes, so 1e-4 relative.  The printed first entry, +8.888535801,
    has lost its sign: the rest of the column (−8.5146, −8.1413, ...) and the ANSYS input
    (f,7,fx,...+6.28514394 = F/√2 with F < 0 pulling node 7 towards 13) need −8.8885."""
    cc = control_case(frame, dataclasses.replace(verify2, initial_modal=th.APPC_ETA0))
    ours = cc.forces(th.APPC_FORCE_DT * np.arange(len(th.APPC_FORCE_SAMPLES)))[:, 0]
    for k, (f, ref) in enumerate(zip(ours, th.APPC_FORCE_SAMPLES)):
        ref.check(f, f"F_act({k}Δt)")
    assert th.APPC_FORCE_SAMPLES[0].printed > 0 > th.APPC_FORCE_SAMPLES[0].expected


def test_load_step_error_trend_figure_c4(frame, verify2):
    """Figure C-4: sampling F_act at a load step and interpolating linearly (ANSYS) — the error
    grows with the load step and with time (two modes, exact integration otherwise)."""
    errs = {}
    for h in (1e-3, 5e-4, 1e-4):
        r = verify_case(frame, verify2, modes=2, method="modal", outputs=["7.ux"], load_step=h)
        e = np.abs(r.response - r.control_response)[:, 0]
        early, late = e[r.times <= 0.03].max(), e[r.times >= 0.2].max()
        errs[h] = (e.max(), early, late)
    assert errs[1e-3][0] > errs[5e-4][0] > errs[1e-4][0]
    # open loop, the sampling error excites free vibration that persists while the exact response decays
    for h, (total, early, late) in errs.items():
        assert late > early, h


def test_collocated_feedback_stays_stable(frame):
    """Collocated rate feedback through the actuator's own elongation rate, F = −k bᵀq̇, on the
    10-mode model with no passive damping: dissipative, so every mode the actuator sees is damped."""
    m = frame.model
    modes = analysis(frame).compute_modes(10)
    b = input_matrix(m, frame.actuator_list(["F2"]))
    phiB = modes.shapes.T @ b
    C = np.hstack([np.zeros((1, 10)), phiB.T])            # y = bᵀq̇ = (Φᵀb)ᵀ η̇
    loop = vf.closed_loop_spillover(modes.omega, np.zeros(10), phiB, C, np.array([[50.0]]), 2)
    assert loop.stable and loop.max_real_part < 0


def test_non_collocated_sensors_destabilise_mode_3(frame):
    """The CMSOC gains of two modes fed back through position and velocity sensors at 27.ux and
    7.ux (G of (A.7)): observation and control spillover push mode 3 into the right half-plane
    (no passive damping)."""
    r = verify_case(frame, frame.case("spill2"), modes=4, method="modal", outputs=["7.ux"])
    assert r.control.sensor_gains is not None
    assert not r.closed_loop.stable and not r.closed_loop.marginal
    mode, alpha, beta = r.closed_loop.least_damped_residual
    assert mode == 3 and alpha < 0
    assert "spillover" in r.diagnostic
    # on the 2-mode model the same sensor feedback is the control stage's closed loop: stable
    r2 = verify_case(frame, frame.case("spill2"), modes=2, method="modal", outputs=["7.ux"])
    assert r2.closed_loop.stable


def test_full_model_sensor_loop_equals_the_all_mode_verification(frame):
    """On a small model the sensor loop is also closed on every mode; that loop is the n_v-mode
    loop of a verification with n_v = all DOFs (same gains, same sensors)."""
    n = frame.model.n_dof
    r = verify_case(frame, frame.case("spill2"), modes=4, method="modal", outputs=["7.ux"])
    every = verify_case(frame, frame.case("spill2"), modes=n, method="modal", outputs=["7.ux"])
    full, ref = r.closed_loop_full.eigenvalues, every.closed_loop.eigenvalues
    assert len(full) == 2 * n
    scale = np.abs(ref).max()
    for key in (lambda z: np.sort(z.real), lambda z: np.sort(np.abs(z.imag))):
        np.testing.assert_allclose(key(full), key(ref), rtol=0, atol=1e-9 * scale)
    assert r.closed_loop.max_real_part > 0 and full.real.max() > 0      # spillover on both models


def test_ideal_feedback_leaves_residual_modes_marginal(frame, verify2):
    r = verify_case(frame, verify2, modes=4, method="modal", outputs=["7.ux"])
    assert r.closed_loop.marginal and not r.closed_loop.stable


def test_static_initial_state(frame, tmp_path):
    """Initial state from nodal loads F_dist (q0 = K⁻¹F): the verification model starts in that
    deformation, all of its modal components included."""
    from cmsoc.config import load_study
    text = (CONFIGS / "frame.toml").read_text().replace('outputs = ["7.ux", "38.uy"]',
                                                        'outputs = ["7.ux", "38.uy"]\ninitial_loads = { "27.ux" = 10.0 }')
    p = tmp_path / "f.toml"
    p.write_text(text)
    study = load_study(p)
    r = verify_case(study, study.case("verify2"), modes=6, outputs=["27.ux"])
    q0 = np.linalg.solve(study.model.stiffness.toarray(), study.model.to_independent(
        np.eye(study.model.n_full)[study.model.full_dof("27.ux", "x")] * 10.0))
    d27 = study.model.dof_vector("27.ux", "x") @ q0
    # six modes represent the static deflection to within their truncation
    assert r.response[0, 0] == pytest.approx(d27, rel=2e-3)
    assert "F_dist" in r.diagnostic


def test_verify_cli_json(capsys):
    import json

    from cmsoc.cli import main
    assert main(["verify", str(CONFIGS / "frame.toml"), "--json"]) == 0
    (c,) = json.loads(capsys.readouterr().out)["cases"]
    for key in ("name", "method", "n_modes_model", "max_abs_error", "max_rel_error", "residual_modes", "closed_loop"):
        assert key in c
    assert c["residual_modes"][0]["mode"] == 3
    assert {"stable", "max_real_part"} <= set(c["closed_loop"])


def _hht_spectral_radius(alpha: float, omega: float, h: float) -> float:
    """Spectral radius of the HHT-α amplification matrix of the undamped oscillator ü + ω²u = 0
    (state u, v, a; γ = ½ − α, β = ¼(1 − α)²), written out independently of cmsoc.verify."""
    g, b = 0.5 - alpha, 0.25 * (1 - alpha) ** 2
    w2 = omega**2
    d = 1 + (1 + alpha) * b * h * h * w2
    cu, cv, ca = (alpha - (1 + alpha)) * w2 / d, -(1 + alpha) * w2 * h / d, -(1 + alpha) * w2 * h * h * (0.5 - b) / d
    A = np.array([[1 + b * h * h * cu, h + b * h * h * cv, h * h * (0.5 - b) + b * h * h * ca],
                  [g * h * cu, 1 + g * h * cv, h * (1 - g) + g * h * ca],
                  [cu, cv, ca]])
    return float(np.abs(np.linalg.eigvals(A)).max())


def test_hht_alpha_agrees_and_damps_high_modes(frame, verify2):
    """HHT-α (α = −0.1) stays second-order accurate on the resolved modes and damps the high ones.

    1. verify_case: at Δt = 1e-4 s the HHT response at d_x^7 agrees with average acceleration
       (α = 0) to 2e-5 m, and differs from it (α reaches the integrator).
    2. Free vibration of the full model in mode 41 (ω = 11,082 rad/s, ωΔt = 1.11 at Δt = 1e-4 s):
       average acceleration keeps the amplitude (spectral radius 1; measured window ratio 0.987,
       the sampling of the peaks), HHT-α with α = −0.1 decays it to 0.21 in 180 steps, at the rate
       of the HHT amplification matrix's spectral radius, ln ρ = −8.47e-3 per step (measured
       −8.6e-3: within 5 %).  If α were ignored the amplitude would stay at 1.
    """
    base = verify_case(frame, verify2, modes=4, method="newmark", outputs=["7.ux"], dt=1e-4, t_end=0.1)
    hht = verify_case(frame, verify2, modes=4, method="newmark", outputs=["7.ux"], dt=1e-4, t_end=0.1,
                      hht_alpha=-0.1)
    diff = np.abs(hht.response - base.response).max()
    assert 1e-9 < diff < 2e-5, diff

    m = frame.model
    k, dt, n, w = 40, 1e-4, 200, 20                      # mode 41, 200 steps, windows of 20 steps
    modes = analysis(frame).compute_modes(k + 1)
    phi, omega = modes.shapes[:, k], modes.omega[k]
    assert omega * dt > 1.0                              # a mode the step does not resolve
    zero_force = np.zeros((m.n_dof, 1))
    ratios = {}
    for alpha in (0.0, -0.1):
        system = vf.SecondOrderSystem(M=m.mass, K=m.stiffness, B=zero_force, rows=(m.mass @ phi)[None])
        r = vf.newmark(system, lambda t: np.zeros((1, 1)), phi, np.zeros(m.n_dof), dt, n * dt, alpha=alpha)
        eta = np.abs(r.outputs[:, 0])
        ratios[alpha] = eta[-w:].max() / eta[:w].max()
    assert ratios[0.0] == pytest.approx(1.0, abs=0.02)
    assert _hht_spectral_radius(0.0, omega, dt) == pytest.approx(1.0, abs=1e-12)
    assert ratios[-0.1] < 0.5
    measured = np.log(ratios[-0.1]) / (n - w)
    assert measured == pytest.approx(np.log(_hht_spectral_radius(-0.1, omega, dt)), rel=0.05)

    with pytest.raises(ValueError):
        n_dof = frame.model.n_dof
        system = vf.SecondOrderSystem(M=frame.model.mass, K=frame.model.stiffness, B=np.zeros((n_dof, 1)),
                                      rows=np.zeros((1, n_dof)))
        vf.newmark(system, lambda t: np.zeros((1, 1)), np.zeros(n_dof), np.zeros(n_dof), 1e-3, 1e-2, alpha=-0.5)
