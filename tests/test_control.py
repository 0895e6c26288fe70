"""Control stage: thesis values (Chapters 4 and 5, Appendix A) and the two routes cross-checked."""

import numpy as np
import pytest
import scipy.linalg as la
from hypothesis import assume, given, settings
from hypothesis import strategies as st

from cmsoc import control as ctl
from cmsoc import thesis as th
from cmsoc.cases import control_case
from cmsoc.structural import structural_stage
from helpers import CONFIGS


# -- gantry crane, Chapter 4 ----------------------------------------------------------
def test_gantry_case_b_poles_and_gains(gantry):
    """(4.23) α = 0.853, 0.513, β = 0.856, 4.46; (4.30) G_d = [3.00 0.732], G_v = [3.66 −0.924]."""
    r = control_case(gantry, gantry.case("caseB"))
    for p, a, b in zip(r.poles, th.GANTRY_B.alpha, th.GANTRY_B.beta):
        a.check(p.alpha, f"α{p.mode}")
        b.check(p.beta, f"β{p.mode}")
    Gd, Gv = r.dof_gains
    for ours, ref in zip(np.concatenate([Gd[0], Gv[0]]), th.GANTRY_B_GAINS):
        ref.check(ours)
    # with position and velocity sensors on x and Lθ, the output gains G of (A.7) are the same numbers
    np.testing.assert_allclose(r.sensor_gains[0], np.concatenate([Gd[0], Gv[0]]), rtol=1e-10)
    th.GANTRY_B_PEAK_FORCE.check(r.peak_forces[0])


def test_gantry_case_b_solution_functions(gantry):
    """(4.24)–(4.26): coefficients of η1, η2 and u1 in the form (3.20), 3 significant digits.

    (4.24) prints the cos(β2 t) coefficient of η1 as −0.564/100; the initial
    condition η1(0) = a√(M+m) = −7.071 (4.11) requires +0.564/100
    (−7.077 + 0.00564 = −7.071): a sign misprint.
    """
    r = control_case(gantry, gantry.case("caseB"))
    g = r.law.gains
    b1 = r.problem.B_hat[0, 0]
    C = np.vstack([np.eye(4)[:2], -b1 * g])                  # η1, η2, u1 = b̂1 F_a
    coef = ctl.damped_sinusoids(r.flow, C, list(r.poles))
    for row, key in enumerate(("eta1", "eta2", "u1")):
        for k, pair in enumerate(th.GANTRY_B_SOLUTION[key]):
            for ours, ref in zip(coef[row, k], pair):
                ref.check(ours, f"{key}, e^(−α{k + 1}t) term")


def test_gantry_case_c_gains_and_inconsistent_roots(gantry):
    """(4.32) G_d = [3.46 9.10], G_v = [5.43 1.79] reproduce with the stated weights.

    The roots printed in (4.31) (α = 1.63, 1.31; β = 0.661, 1.65) are not the
    closed-loop poles of those gains: substituting the printed gains (4.32)
    into (3.23) gives α = 1.18, 2.43 and β = 0.641, 3.61 — our poles.  The
    text's (4.31) is inconsistent with its (4.32).
    """
    r = control_case(gantry, gantry.case("caseC"))
    Gd, Gv = r.dof_gains
    for ours, ref in zip(np.concatenate([Gd[0], Gv[0]]), th.GANTRY_C_GAINS):
        ref.check(ours)
    M, K = gantry.model.mass.toarray(), gantry.model.stiffness.toarray()
    B = np.array([[1.0], [0.0]])
    g = [v.printed for v in th.GANTRY_C_GAINS]
    printed = np.array([g[:2]]), np.array([g[2:]])
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-la.solve(M, K + B @ printed[0]), -la.solve(M, B @ printed[1])]])
    ev = la.eigvals(A)
    alphas = sorted(-ev.real[ev.imag > 0])
    # the printed gains' poles are the corrected (4.31)
    assert alphas == pytest.approx(sorted(v.expected for v in th.GANTRY_C.alpha), abs=0.02)
    for p, a, b in zip(r.poles, th.GANTRY_C.alpha, th.GANTRY_C.beta):
        a.check(p.alpha, f"α{p.mode}")
        b.check(p.beta, f"β{p.mode}")
        assert abs(p.alpha - a.printed) > 0.1                      # (4.31) as printed is not our pole


def test_gantry_case_d_fully_actuated_poles(gantry):
    """(4.37): α = 3.62, 1.49 and β = 2.78, 0.474 — the thesis numbers them the other way round:
    E_1 = r⁴ − 4r² + 6 (the rigid trolley mode, (4.35)) has the roots 1.49 ± 0.474i and
    E_2 (the pendulum, (4.36)) 3.62 ± 2.78i.  We assign poles to modes by eigenvector."""
    r = control_case(gantry, gantry.case("caseD"))
    (p1, p2) = r.poles
    assert (p1.mode, p2.mode) == (1, 2)
    for p, a, b in zip(r.poles, th.GANTRY_D.alpha, th.GANTRY_D.beta):
        a.check(p.alpha, f"α{p.mode}")
        b.check(p.beta, f"β{p.mode}")
    # §4.5 prints t_ef = 0.78 s and a 104 N peak: they follow from (4.37)'s swapped labels
    # (tests/test_thesis_notes.py).  With the correct poles: 3.5/α_min = 3.5/1.49 = 2.35 s, the trolley
    # within 3 % at ≈ 3.1 s (the thesis' convention of §4.4), 12.2 N on each actuator.
    assert r.t_ef == pytest.approx(3.5 / 1.49, rel=5e-3)               # α_min printed to 3 digits
    th.GANTRY_D_T_EF.check(r.output_settling["x"])
    th.GANTRY_D_PEAK_FORCE.check(r.peak_forces[0])
    assert r.peak_forces[0] == pytest.approx(r.peak_forces[1], rel=1e-9)


def test_gantry_case_a_has_no_time_invariant_solution(gantry):
    r = control_case(gantry, gantry.case("caseA"))
    assert r.law is None and "Qd = 0" in r.diagnostic


# -- plane frame, Chapter 5 ----------------------------------------------------------
@pytest.mark.parametrize("name", [n for n in th.TABLE_5_2 if n not in th.FRAME_CASES_NOT_REPRODUCED])
def test_table_5_2(frame, name):
    """Table 5-2: α, β, t_ef and peak forces to the digits printed, except where a value's note says
    otherwise (cmsoc.thesis): case 4's fourth mode (α4, t_ef, F2: within 3 %) and case 7's F2 = 70 N
    (2 digits; ours 70.9 N).

    Case 3: the table prints α = 10.7, 46.1, 45.6 against β = 27.7, 114, 217;
    the roots are −45.6 ± 114i and −46.1 ± 217i (both routes), so the printed
    α2 and α3 are transposed: the corrected values are checked.
    """
    row = th.TABLE_5_2[name]
    r = control_case(frame, frame.case(name))
    assert len(r.poles) == len(row.alpha)
    for p, a, b in zip(r.poles, row.alpha, row.beta):
        a.check(p.alpha, f"{name} α{p.mode}")
        b.check(p.beta, f"{name} β{p.mode}")
    row.t_ef.check(r.t_ef, f"{name} t_ef")
    assert len(r.peak_forces) == len(row.peak_forces)
    for f, ref in zip(r.peak_forces, row.peak_forces):
        ref.check(f, f"{name} peak force")
    assert r.route_agreement < 1e-10


def test_appendix_a_roots_and_gains(frame):
    """Appendix A (3.24) roots and (3.76) modal gains of case 1.

    The thesis used ANSYS frequencies to 5–6 digits and float[4] mode shapes,
    so agreement is to about 1e-4, not to the 10 digits MAPLE prints.
    """
    r = control_case(frame, frame.case("case1"))
    for p, a, b in zip(r.poles, th.FRAME_CASE1_ROOTS.alpha, th.FRAME_CASE1_ROOTS.beta):
        a.check(p.alpha, f"α{p.mode}")
        b.check(p.beta, f"β{p.mode}")
    for ours, ref in zip(r.law.gd[0], th.FRAME_CASE1_GD):
        ref.check(ours, "g_d")
    for ours, ref in zip(r.law.gv[0], th.FRAME_CASE1_GV):
        ref.check(ours, "g_v")


def test_frame_characteristic_roots_are_the_hamiltonian_spectrum(frame):
    from cmsoc.cases import modal_problem, structural_case
    case = frame.case("case7")
    p, s = modal_problem(frame, case), structural_case(frame, case)
    roots = ctl.characteristic_roots(p, s.A_bar)
    assert len(roots) == 4 * case.modes
    assert ctl.pole_mismatch(roots, la.eigvals(ctl.hamiltonian(p))) < 1e-9


# -- routes, invariances, robustness --------------------------------------------------
@st.composite
def problems(draw, max_modes=12):
    n = draw(st.integers(1, max_modes))
    n_a = draw(st.integers(1, n))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    omega = np.sort(rng.uniform(1.0, 50.0, n))
    B = rng.standard_normal((n, n_a))
    s = structural_stage(B)
    assume(s.effort_parameter is not None and (n == n_a or s.rate_parameter is not None))
    assume(s.rate_parameter is None or 1e-3 < s.rate_parameter < 1e3)
    Qd = omega**2 * rng.uniform(0.2, 5.0, n)
    Qv = rng.uniform(0.0, 2.0, n)
    R = rng.uniform(0.2, 5.0, n) / omega**2
    zeta = rng.uniform(0.0, 0.05, n) * draw(st.sampled_from([0.0, 1.0]))
    return ctl.ModalProblem(omega, B, Qd, Qv, R, np.diag(2 * zeta * omega)), s


@settings(max_examples=40, deadline=None)
@given(problems())
def test_routes_agree(prob):
    """Routes (a) and (b): the same poles (1e-8 relative) and gains, on random systems with n_m ≤ 12."""
    p, s = prob
    b = ctl.riccati_route(p)
    a = ctl.operator_route(p, s.A_bar, s.B_a_bar)
    assert ctl.pole_mismatch(a.poles, b.poles) < 1e-8
    np.testing.assert_allclose(a.gains, b.gains, rtol=1e-6, atol=1e-8 * np.abs(b.gains).max())
    assert b.accuracy < 1e-10


@settings(max_examples=20, deadline=None)
@given(problems(max_modes=6), st.integers(0, 2**32 - 1))
def test_gains_independent_of_initial_conditions(prob, seed):
    """The thesis' route to the gains (A.5): take route (a)'s closed-form trajectory for an
    initial state, form F_a(t) = B̄a U_a(t) with U = η̈ + Δη̇ + Ωη (3.4), and fit F_a = −g x.
    Two random initial states give the same gains, equal to route (b)'s."""
    p, s = prob
    law_a = ctl.operator_route(p, s.A_bar, s.B_a_bar)
    law_b = ctl.riccati_route(p)
    n = p.n_modes
    rng = np.random.default_rng(seed)
    t = np.linspace(0, 2.0 / max(-law_a.poles.real.max(), 1e-3), 8 * n)
    fits = []
    for _ in range(2):
        x0 = rng.standard_normal(2 * n)
        # a trajectory through each unit state too, so the fit is determined (the thesis fits the
        # coefficients of each e^{r t} term, which is the same span)
        X = np.vstack([ctl.Flow(law_a.closed_loop, x).states(t) for x in [x0, *np.eye(2 * n)]])
        xdot = X @ law_a.closed_loop.T
        U = xdot[:, n:] + X[:, n:] @ p.Delta.T + X[:, :n] * p.omega**2
        F = U[:, :p.n_actuators] @ s.B_a_bar.T
        fits.append(-la.lstsq(X, F)[0].T)
    scale = np.abs(law_b.gains).max()
    np.testing.assert_allclose(fits[0], fits[1], atol=1e-7 * scale)
    np.testing.assert_allclose(fits[0], law_b.gains, atol=1e-7 * scale)


def test_gains_same_for_different_initial_conditions_in_config(frame):
    import dataclasses
    case = frame.case("case7")
    a = control_case(frame, case)
    b = control_case(frame, dataclasses.replace(case, initial_modal=(0.3, -0.02, 0.01)))
    np.testing.assert_allclose(a.law.gains, b.law.gains, rtol=1e-12)
    assert a.cost != b.cost


def test_huge_kappa_stays_accurate():
    """Two beam actuators 1e-9 L apart (κ ≈ 1.5e8): route (b) keeps a small Riccati residual and
    the cost ½x0ᵀPx0 agrees with quadrature of (3.7); the Lyapunov route with U_g agrees too."""
    from cmsoc.model.beam import SimplySupportedBeam
    beam = SimplySupportedBeam()
    B = beam.shapes([0.3, 0.3 + 1e-9], 2).T
    w = beam.omega(2)
    p = ctl.ModalProblem(w, B, w**2, np.ones(2), 1 / w**2, np.zeros((2, 2)))
    assert structural_stage(B).effort_parameter > 1e8
    law = ctl.riccati_route(p)
    assert law.accuracy < 1e-10
    x0 = np.array([1.0, 1.0, 0.0, 0.0])
    J = ctl.cost(p, law, x0)
    X = ctl.lyapunov_cost_matrix(p, law)
    assert 0.5 * x0 @ X @ x0 == pytest.approx(J, rel=1e-8)
    t = np.linspace(0, 20, 200001)
    x = ctl.Flow(law.closed_loop, x0).states(t)
    U = -x @ law.modal_gains.T
    integrand = x[:, :2] ** 2 @ p.Qd + x[:, 2:] ** 2 @ p.Qv + U**2 @ p.R
    assert J == pytest.approx(0.5 * np.trapezoid(integrand, t), rel=1e-5)


def test_fully_actuated_is_imsc():
    """n_a = n_m: modes decouple (IMSC, §3.3.3); poles are the stable roots of each E_ii(r) = 0."""
    omega = np.array([3.0, 7.0, 11.0])
    Qd, Qv, R = np.array([2.0, 5.0, 1.0]), np.array([1.0, 0.5, 0.2]), np.array([0.5, 1.0, 2.0])
    B = np.array([[1.0, 0.3, 0.0], [0.2, 1.0, 0.5], [0.0, 0.4, 1.0]])
    p = ctl.ModalProblem(omega, B, Qd, Qv, R, np.zeros((3, 3)))
    law = ctl.riccati_route(p)
    expected = []
    for w, qd, qv, r in zip(omega, Qd, Qv, R):
        roots = np.roots([r, 0, 2 * w**2 * r - qv, 0, r * w**4 + qd])
        expected += list(roots[roots.real < 0])
    assert ctl.pole_mismatch(law.poles, np.array(expected)) < 1e-10
    # U = −B̂ g x: each modal control feeds back its own mode only
    Ug = B @ law.gains
    for block in (Ug[:, :3], Ug[:, 3:]):
        np.testing.assert_allclose(block - np.diag(np.diag(block)), 0, atol=1e-9 * np.abs(block).max())


def test_repeated_real_roots_both_routes():
    """One mode, ω = 1, Qd = 0, Qv = 4, R = 1: E(r) = (r² − 1)², closed loop η̈ + 2η̇ + η = 0,
    a double pole at −1 where (3.19) does not apply; η(t) = (1 + t)e^{−t} for η(0) = 1, η̇(0) = 0."""
    p = ctl.ModalProblem(np.array([1.0]), np.array([[1.0]]), np.array([0.0]), np.array([4.0]), np.array([1.0]),
                         np.zeros((1, 1)))
    s = structural_stage(p.B_hat)
    for law in (ctl.riccati_route(p), ctl.operator_route(p, np.zeros((0, 1)), s.B_a_bar)):
        np.testing.assert_allclose(law.poles, [-1, -1], atol=1e-6)
        t = np.linspace(0, 5, 11)
        eta = ctl.Flow(law.closed_loop, np.array([1.0, 0.0])).states(t)[:, 0]
        np.testing.assert_allclose(eta, (1 + t) * np.exp(-t), atol=1e-6)


def test_uncontrollable_undamped_mode_is_a_diagnostic():
    p = ctl.ModalProblem(np.array([2.0, 5.0]), np.array([[1.0], [0.0]]), np.ones(2), np.ones(2), np.ones(2),
                         np.zeros((2, 2)))
    with pytest.raises(ctl.ControlError, match="not seen"):
        ctl.riccati_route(p)


def test_large_problem_riccati_residual():
    """n_m = 40: route (b) keeps a Riccati residual below 1e-8 relative."""
    rng = np.random.default_rng(1)
    n = 40
    omega = np.sort(rng.uniform(1.0, 500.0, n))
    B = rng.standard_normal((n, 3))
    p = ctl.ModalProblem(omega, B, omega**2, np.ones(n), 1 / omega**2, np.zeros((n, n)))
    law = ctl.riccati_route(p)
    assert law.accuracy < 1e-8
    assert np.all(law.poles.real < 0)


def test_cost_three_ways(gantry):
    """J: ½x0ᵀPx0 (Riccati), ½x0ᵀXx0 (closed-loop Lyapunov) and quadrature of (3.7) agree."""
    r = control_case(gantry, gantry.case("caseC"))
    J_riccati = 0.5 * r.x0 @ r.law.riccati @ r.x0
    t = np.linspace(0, 40, 400001)
    x = r.states(t)
    F = r.forces(t)
    U = F @ r.problem.B_hat.T
    integrand = (x[:, :2] ** 2 @ r.problem.Qd + x[:, 2:] ** 2 @ r.problem.Qv + U**2 @ r.problem.R)
    J_quad = 0.5 * np.trapezoid(integrand, t)
    assert r.cost == pytest.approx(J_riccati, rel=1e-10)
    assert r.cost == pytest.approx(J_quad, rel=1e-6)


def test_peak_force_located_accurately(frame):
    r = control_case(frame, frame.case("case1"))
    t = np.linspace(0, 0.6, 600001)
    fine = np.abs(r.forces(t)[:, 0])
    assert r.peak_forces[0] >= fine.max() - 1e-9 * fine.max()
    assert r.peak_forces[0] == pytest.approx(fine.max(), rel=1e-8)
    assert abs(r.peak_times[0] - t[np.argmax(fine)]) < 2e-6


def test_energy_form_rejects_rigid_modes(tmp_path):
    from cmsoc.cli import main
    cfg = tmp_path / "g.toml"
    cfg.write_text('[model]\ntype = "lumped"\ndofs = ["x", "y"]\nmass = [[2.0, -1.0], [-1.0, 1.0]]\n'
                   'stiffness = [[0.0, 0.0], [0.0, 9.8]]\n[actuators]\nFa = { vector = { "x" = 1.0 } }\n'
                   '[[cases]]\nname = "c"\nactuators = ["Fa"]\nmodes = 2\n')
    assert main(["control", str(cfg)]) == 2


@pytest.mark.slow
def test_control_cli_json_and_plots(frame_case1_plots):
    """`control configs/frame.toml --case case1 --json --plots DIR`: the JSON keys and the four figures."""
    import json

    code, out, err, plots = frame_case1_plots
    assert code == 0, err
    (c,) = json.loads(out)["cases"]
    for key in ("name", "lambda", "kappa", "poles", "settling_times", "t_ef", "peak_forces", "cost",
                "modal_gains", "gains", "diagnostic"):
        assert key in c
    assert [p["mode"] for p in c["poles"]] == [1, 2, 3]
    assert np.array(c["gains"]["Gd"]).shape == (1, frame_dofs())
    assert np.array(c["modal_gains"]["gd"]).shape == (1, 3)
    for stem in ("modal_variables", "modal_controls", "forces", "outputs"):
        for ext in ("png", "svg"):
            assert (plots / f"case1_{stem}.{ext}").stat().st_size > 1000
    assert not list(plots.glob(".*tmp"))


def frame_dofs():
    return 114


def test_control_cli_null_for_unsolvable(capsys):
    import json

    from cmsoc.cli import main
    assert main(["control", str(CONFIGS / "gantry.toml"), "--case", "caseA", "--json"]) == 0
    (c,) = json.loads(capsys.readouterr().out)["cases"]
    assert c["poles"] == [] and c["t_ef"] is None and c["cost"] is None and c["diagnostic"]
