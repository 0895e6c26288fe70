"""Finite-horizon maneuvers (§4.2, gantry case A; a frame maneuver): exact, collocation, QP."""

import dataclasses

import numpy as np
import pytest

from cmsoc import maneuver as mv
from cmsoc import thesis as th
from cmsoc import verify as vf
from cmsoc.cases import initial_state, maneuver_case, modal_problem
from helpers import CONFIGS


@pytest.fixture(scope="module")
def case_a(gantry):
    c = gantry.case("caseA")
    p = modal_problem(gantry, c)
    x0, _ = initial_state(gantry, c)
    return p, x0, mv.exact_maneuver(p, x0, 4.0)


def test_initial_state_case_a(case_a):
    """notes.md / (4.11): η1(0) = a√(M+m) = −7.071 for a = −5 m."""
    _, x0, _ = case_a
    np.testing.assert_allclose(x0, [th.GANTRY_ETA1_0.printed, 0, 0, 0], atol=1e-12)


def test_case_a_closed_form_eq_4_18_to_4_21(gantry, case_a):
    """(4.18) η1, (4.19) η2 (the thesis prints 100 η2) and (4.21) u1 = F_a/√2 in the basis (4.17),
    each coefficient to 2 significant digits (the acceptance; all but one also agree to 3)."""
    p, x0, ex = case_a
    labels, coef, resid = mv.closed_form_basis(ex, p, np.eye(4)[:2])
    assert resid < 1e-10
    assert labels == list(th.GANTRY_A_BASIS)
    ours = {"eta1": coef[0], "eta2_x100": 100 * coef[1], "u1": coef[2] / np.sqrt(2)}   # (4.22): F_a = √2 u1
    for key, refs in th.GANTRY_A.items():
        for lab, o, ref in zip(labels, ours[key], refs):
            ref.check(o, f"{key}: {lab}")


def test_case_a_peak_force_and_swing(case_a):
    """§4.2: peak trolley force ≈ 3.6 N, largest swing ≈ 0.28 rad (θ = √2 η2, (4.22))."""
    p, x0, ex = case_a
    th.GANTRY_A_PEAK_FORCE.check(mv.peak_abs_exact(ex)[0])
    theta = mv.peak_abs_exact(ex, np.array([[0.0, np.sqrt(2), 0.0, 0.0]]))[0]
    th.GANTRY_A_SWING.check(theta)
    assert ex.info["terminal_error"] < 1e-12


def test_case_a_six_seconds(gantry):
    """§4.2: t_f = 6 s gives "≈ 1.6 N and ≈ 7°".  Those are the t_f⁻² scaling of the 4 s figures
    (3.6·(4/6)² = 1.6 N, 16°·(4/6)² = 7.1°), not a solution: the exact maneuver needs 1.82 N and
    swings 8.3°, because the local exponent between 4 and 6 s is −1.7, not −2 (the sweep over
    2–8 s has slope −2.03).  So ±15 % and ±20 %."""
    r = maneuver_case(gantry, horizon=6.0)
    th.GANTRY_A_SIX_SECONDS_FORCE.check(r.peak_forces[0])
    th.GANTRY_A_SIX_SECONDS_SWING_DEG.check(np.degrees(r.max_abs_outputs[1]))


def test_cost_is_half_x0_p0_and_matches_quadrature(case_a):
    p, x0, ex = case_a
    t = np.linspace(0, 4, 40001)
    x, f = ex.evaluate(t)
    U = f @ p.B_hat.T
    J = 0.5 * np.trapezoid(U**2 @ p.R, t)
    assert ex.cost == pytest.approx(J, rel=1e-8)


def test_collocation_agrees_and_converges(case_a):
    """CasADi Legendre collocation (degree 3): within 1e-4 relative of the exact peak force and cost
    on 100 intervals; the peak-force error falls as h³ and the cost error as h⁶ (superconvergence)."""
    p, x0, ex = case_a
    pk = mv.peak_abs_exact(ex)[0]
    errs = []
    for n in (25, 50, 100):
        co = mv.collocation_maneuver(p, x0, 4.0, n)
        errs.append((abs(co.peak_forces[0] - pk) / pk, abs(co.cost - ex.cost) / ex.cost))
    assert errs[-1][0] < 1e-4 and errs[-1][1] < 1e-4
    rate_f = np.log2(errs[0][0] / errs[1][0]), np.log2(errs[1][0] / errs[2][0])
    rate_j = np.log2(errs[0][1] / errs[1][1])
    assert all(2.5 < r < 3.5 for r in rate_f), rate_f
    assert 5.0 < rate_j < 7.0, rate_j


@pytest.mark.slow
def test_force_limit_infeasible_then_shortest_horizon(gantry, case_a):
    """F_max = 2 N: infeasible at t_f = 4 s (the unconstrained optimum needs 3.57 N); the shortest
    feasible t_f is found by bisection, and its QP force, integrated forward exactly (an independent
    modal integrator of the piecewise-linear force), brings the crane to rest within the limit."""
    p, x0, _ = case_a
    assert mv.qp_maneuver(p, x0, 4.0, 200, force_limit=2.0).status == "infeasible"
    T, sol = mv.shortest_horizon(p, x0, 1.0, 8.0, intervals=200, force_limit=2.0)
    assert 4.0 < T < 8.0
    assert np.abs(sol.forces).max() <= 2.0 * (1 + 1e-7)
    assert mv.qp_maneuver(p, x0, 0.97 * T, 200, force_limit=2.0).status == "infeasible"
    force = vf.SampledForce(sol.times, sol.forces)
    resp = vf.modal_transient(p.omega, np.zeros(2), p.B_hat, x0, force)
    assert np.linalg.norm(resp.states[-1]) < 1e-6 * np.linalg.norm(x0)
    r = maneuver_case(gantry, method="qp")
    assert not r.feasible and r.shortest_horizon == pytest.approx(T, rel=2e-3) and "infeasible" in r.diagnostic


@pytest.mark.slow
@pytest.mark.parametrize("limits", [{}, {"force_limit": 2.0}, {"force_limit": 2.5, "output_limits": [0.2]}])
@pytest.mark.parametrize("horizon", [3.0, 6.0])
def test_qp_routes_agree(case_a, limits, horizon):
    """The sparse QP handed to Clarabel directly and the same QP stated in cvxpy (the reference
    route, also Clarabel): the same status, and where feasible the same cost and forces to the
    solvers' tolerance (1e-8 relative: interior-point accuracy)."""
    p, x0, _ = case_a
    if "output_limits" in limits:
        limits = {**limits, "output_rows": np.array([[0.0, np.sqrt(2), 0.0, 0.0]])}
    ours, ref = (mv.qp_maneuver(p, x0, horizon, 120, solver=s, **limits) for s in ("clarabel", "cvxpy"))
    assert ours.status == ref.status
    if ref.status == "optimal":
        assert ours.cost == pytest.approx(ref.cost, rel=1e-8)
        assert np.abs(ours.forces - ref.forces).max() <= 1e-6 * np.abs(ref.forces).max()
        assert np.abs(ours.states[-1]).max() <= 1e-8 * np.abs(x0).max()


def test_output_limit(case_a):
    """A bound on the swing: |Lθ| ≤ 0.2 m at 4 s is feasible but costs more force."""
    p, x0, ex = case_a
    rows = np.array([[0.0, np.sqrt(2), 0.0, 0.0]])             # Lθ = φ_2(Lθ) η2 = √2 η2 (4.3)
    sol = mv.qp_maneuver(p, x0, 4.0, 300, output_rows=rows, output_limits=[0.2])
    assert sol.status == "optimal"
    assert np.abs(sol.states @ rows.T).max() <= 0.2 * (1 + 1e-7)
    assert sol.cost > ex.cost


@pytest.mark.slow
def test_frame_maneuver_exact_and_collocation(frame):
    """configs/frame.toml case maneuver1 (F1, n_m = 3, t_f = 0.3 s): exact (stable/anti-stable
    manifold route) and collocation agree within 1e-4 in peak force and cost."""
    r = maneuver_case(frame, frame.case("maneuver1"))
    assert r.exact.info["route"].startswith("stable")
    a = r.agreement["collocation"]
    assert a["peak_force_rel"] < 1e-4 and a["cost_rel"] < 1e-4
    assert r.exact.info["terminal_error"] < 1e-10


def test_manifold_route_equals_shooting(frame):
    """For a short horizon both exact routes are accurate and must agree."""
    c = frame.case("maneuver1")
    p = modal_problem(frame, c)
    x0, _ = initial_state(frame, c)
    manifold = mv.exact_maneuver(p, x0, 0.05)
    # force the shooting route on the same problem
    H = mv.hamiltonian(p)
    import scipy.linalg as la
    E = la.expm(H * 0.05)
    n = 2 * p.n_modes
    p0 = -la.solve(E[:n, n:], E[:n, :n] @ x0)
    assert manifold.info["route"].startswith("stable")
    assert manifold.cost == pytest.approx(0.5 * x0 @ p0, rel=1e-8)


def test_fully_actuated_maneuver(gantry):
    c = dataclasses.replace(gantry.case("caseA"), actuators=("Fa", "Fd"))
    p = modal_problem(gantry, c)
    x0, _ = initial_state(gantry, c)
    ex = mv.exact_maneuver(p, x0, 4.0)
    co = mv.collocation_maneuver(p, x0, 4.0, 100)
    assert co.cost == pytest.approx(ex.cost, rel=1e-6)
    assert ex.cost < mv.exact_maneuver(modal_problem(gantry, gantry.case("caseA")), x0, 4.0).cost


def test_maneuver_cli_json(capsys):
    import json

    from cmsoc.cli import main
    assert main(["maneuver", str(CONFIGS / "gantry.toml"), "--json"]) == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("horizon", "method", "peak_forces", "cost", "max_abs_outputs", "agreement"):
        assert key in out
    assert out["horizon"] == 4.0 and out["method"] == "exact"
    assert out["max_abs_outputs"]["Ltheta"] == pytest.approx(0.283, abs=1e-3)


def test_non_binding_force_limit(tmp_path):
    """A limit that never binds: the QP is feasible and the shortest horizon search says so."""
    from cmsoc.config import load_study
    p = tmp_path / "g.toml"
    p.write_text((CONFIGS / "gantry.toml").read_text().replace("force_limit = 2.0", "force_limit = 1000.0"))
    r = maneuver_case(load_study(p), method="qp")
    assert r.feasible and r.shortest_horizon is not None and r.shortest_horizon < 4.0


def test_long_horizon_with_an_unweighted_mode(case_a):
    """Qd = [1, 0] leaves the pendulum mode's roots ±iω on the imaginary axis while the trolley's are
    hyperbolic: plain shooting through e^{Ht_f} blows up by t_f ≈ 80 s.  The stable/centre/anti-stable
    split keeps the solution exact; the cost settles as t_f grows."""
    p, x0, _ = case_a
    p2 = dataclasses.replace(p, Qd=np.array([1.0, 0.0]))
    sols = [mv.exact_maneuver(p2, x0, T) for T in (40.0, 120.0, 200.0)]
    for s in sols:
        assert s.info["terminal_error"] < 1e-10
        assert mv.peak_abs_exact(s)[0] < 10.0
    assert sols[1].cost == pytest.approx(sols[2].cost, rel=1e-3)
    assert sols[0].cost > sols[1].cost > sols[2].cost > 0


def _shooting_reference(p, x0, T, t):
    """States and forces by plain shooting, one expm per sample: z(t) = e^{Ht}(x0, p0),
    p0 = −E12⁻¹E11x0 (accurate for horizons where e^{Ht_f} is well conditioned)."""
    import scipy.linalg as la

    from cmsoc.control import _orthonormal_input
    _, Rb, Bw, Rw = _orthonormal_input(p)
    H = mv.hamiltonian(p)
    n = 2 * p.n_modes
    E = la.expm(H * T)
    z0 = np.concatenate([x0, -la.solve(E[:n, n:], E[:n, :n] @ x0)])
    z = np.einsum("tij,j->ti", la.expm(np.asarray(t)[:, None, None] * H[None]), z0)
    w = -la.solve(Rw, Bw.T @ z[:, n:].T).T
    return z[:, :n], la.solve_triangular(Rb, w.T).T


@pytest.mark.parametrize("which", ["gantry", "frame"])
def test_grid_evaluation_matches_per_sample_expm(which, request):
    """The propagators (anchors + Taylor, two expm per part) against a per-sample expm of the
    Hamiltonian: the solution's own uniform grid and scattered times, both routes, 1e-10 relative."""
    st = request.getfixturevalue(which)
    name, T = ("caseA", 4.0) if which == "gantry" else ("maneuver1", 0.05)
    p = modal_problem(st, st.case(name))
    x0, _ = initial_state(st, st.case(name))
    sol = mv.exact_maneuver(p, x0, T, n_points=801)
    assert sol.info["route"].startswith("stable/centre" if which == "gantry" else "stable/anti")
    xr, fr = _shooting_reference(p, x0, T, sol.times)
    assert np.abs(sol.states - xr).max() <= 1e-10 * np.abs(xr).max()
    assert np.abs(sol.forces - fr).max() <= 1e-10 * np.abs(fr).max()
    t = np.sort(np.random.default_rng(1).uniform(0, T, 257))
    x, f = sol.evaluate(t)
    xr, fr = _shooting_reference(p, x0, T, t)
    assert np.abs(x - xr).max() <= 1e-10 * np.abs(xr).max()
    assert np.abs(f - fr).max() <= 1e-10 * np.abs(fr).max()


def test_expm_count_is_per_part_not_per_sample(monkeypatch, gantry, frame):
    """A full exact maneuver (solution on its grid, peak searches, closed-form fit) exponentiates
    a handful of matrices, O(invariant parts), whatever the number of samples."""
    import scipy.linalg as la

    real = la.expm
    count = [0]

    def counting(A, *a, **k):
        count[0] += int(np.prod(np.shape(A)[:-2], dtype=int))
        return real(A, *a, **k)
    monkeypatch.setattr(la, "expm", counting)
    for st, name, T in ((gantry, "caseA", 4.0), (frame, "maneuver1", 0.3)):
        p = modal_problem(st, st.case(name))
        x0, _ = initial_state(st, st.case(name))
        for n_points in (201, 8001):
            count[0] = 0
            sol = mv.exact_maneuver(p, x0, T, n_points=n_points)
            mv.peak_abs_exact(sol)
            mv.peak_abs_exact(sol, np.eye(2 * p.n_modes)[:1])
            mv.closed_form_basis(sol, p, np.eye(2 * p.n_modes)[:1])
            assert 0 < count[0] <= 10, (name, n_points, count[0])


def test_horizon_sweep_matches_single_maneuvers(gantry, case_a):
    """horizon_sweep (the Hamiltonian split once) equals exact maneuvers solved one by one; the
    gantry's peak force falls as t_f^−2.03 over 2–8 s (the rigid-body t_f^−2 and the pendulum)."""
    p, x0, _ = case_a
    rows = np.array([[0.0, np.sqrt(2), 0.0, 0.0]])
    sw = mv.horizon_sweep(p, x0, 4.0, rows)
    assert set(sw) == {"horizons", "peak_force", "max_outputs", "slope_force", "slope_outputs"}
    np.testing.assert_allclose(sw["horizons"], 4.0 * np.geomspace(0.5, 2.0, 9))
    for k in (0, 4, 8):
        s = mv.exact_maneuver(p, x0, sw["horizons"][k], n_points=801)
        assert sw["peak_force"][k] == pytest.approx(np.max(mv.peak_abs_exact(s, n_grid=801)), rel=1e-12)
        assert sw["max_outputs"][0][k] == pytest.approx(np.abs(s.states @ rows.T).max(), rel=1e-12)
    assert sw["slope_force"] == pytest.approx(-2.03, abs=0.01)
    assert len(sw["slope_outputs"]) == 1 and sw["slope_outputs"][0] < 0


@pytest.mark.slow
def test_collocation_check_picks_the_mesh(case_a, frame):
    """The check reaches its tolerance on fewer intervals than the fixed rule (100 for the gantry,
    211 for the frame) and sees about the h³ rate of degree-3 collocation (pre-asymptotic meshes)."""
    p, x0, ex = case_a
    a = mv.collocation_check(p, x0, ex, tol=1e-4)
    assert a["method"] == "collocation" and a["peak_force_rel"] <= 1e-4 and a["cost_rel"] < 1e-6
    assert a["intervals"] < 100 and a["intervals"] == a["meshes"][-1]
    assert 2.3 < a["rate"] < 3.7
    c = frame.case("maneuver1")
    pf = modal_problem(frame, c)
    xf, _ = initial_state(frame, c)
    b = mv.collocation_check(pf, xf, mv.exact_maneuver(pf, xf, 0.3), tol=1e-4)
    assert b["peak_force_rel"] <= 1e-4 and b["cost_rel"] < 1e-8 and b["intervals"] < 211
    assert 2.3 < b["rate"] < 3.7


def test_no_feasible_horizon_is_a_solver_error(case_a):
    """An output bound that x(0) itself violates: no horizon is feasible, reported as SolverError."""
    from cmsoc.errors import SolverError
    p, x0, _ = case_a
    with pytest.raises(SolverError, match="no feasible horizon"):
        mv.shortest_horizon(p, x0, 1.0, 2.0, intervals=20, output_rows=np.eye(4)[:1], output_limits=[1.0])
