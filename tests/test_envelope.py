"""Worst peak over an energy ellipsoid of initial states (cmsoc.envelope): hand checks, identities, bounds.

Notation: x = (η, η̇) of n mass-normalised modes, E(x0) = ½ x0ᵀ W x0 with W = diag(ω², 1), an output row
c, g(t) = ‖W^{-1/2} e^{Aᵀt} c‖ and the worst peak √(2E)·max_t g(t) (module docstring of cmsoc.envelope).
"""

import time

import numpy as np
import pytest
import scipy.linalg as la

import cmsoc.envelope as envelope
from cmsoc import control as ctl
from cmsoc.envelope import energy_envelope
from cmsoc.errors import InputError, SolverError
from cmsoc.tolerances import ENVELOPE_RTOL


def energy_of(x, omega):
    omega = np.asarray(omega, float)
    n = len(omega)
    return 0.5 * float(np.sum(omega**2 * x[:n] ** 2) + np.sum(x[n:] ** 2))


def single_mode(omega, gd, gv, b=1.0):
    """ẋ = A x for η̈ = −ω²η + b·F, F = −(g_d η + g_v η̇): A = [[0, 1], [−ω² − b g_d, −b g_v]]."""
    return np.array([[0.0, 1.0], [-omega**2 - b * gd, -b * gv]])


def brute_force_peak(A, c, omega, energy, t_max, n=4001):
    """√(2E)·max_t ‖W^{-1/2} e^{Aᵀt} c‖ by one scipy.linalg.expm per sample: a coarse grid, then a dense one
    (spacing 1e-4·t_max/n) around its best sample."""
    s = np.concatenate([1.0 / np.asarray(omega, float), np.ones(len(omega))])

    def g(t):
        return np.linalg.norm(s * (la.expm(t[:, None, None] * A.T[None]) @ c), axis=1)

    t = np.linspace(0.0, t_max, n)
    i = int(np.argmax(g(t)))
    fine = np.linspace(max(t[i] - t[1], 0.0), t[i] + t[1], 2001)
    values = g(fine)
    k = int(np.argmax(values))
    return np.sqrt(2 * energy) * values[k], fine[k]


def three_mode_loop(seed, stiffening=1.0):
    """A random stable 3-mode closed loop as the control stage builds it: ω = (1, 2.5, 4), Qd = stiffening·ω²,
    Qv = 1, R = 1 (one weight per mode: ModalProblem.R is modal), zero damping, random B̂ (3 × 2), route (b).
    Rows: the two actuator forces −G and two random outputs."""
    omega = np.array([1.0, 2.5, 4.0])
    rng = np.random.default_rng(seed)
    problem = ctl.ModalProblem(omega, rng.standard_normal((3, 2)), stiffening * omega**2, np.ones(3), np.ones(3),
                               np.zeros((3, 3)))
    law = ctl.riccati_route(problem)
    return omega, law, np.vstack([-law.gains, rng.standard_normal((2, 6))])


@pytest.fixture(scope="module")
def three_modes():
    """Qd = ω² (the energy weights of (2.8)): nearly dissipative, the worst peaks are at t = 0."""
    return three_mode_loop(11)


@pytest.fixture(scope="module")
def stiff_three_modes():
    """Qd = 50ω²: the law stiffens the structure, two outputs peak after t = 0."""
    return three_mode_loop(12, stiffening=50.0)


@pytest.fixture(params=["three_modes", "stiff_three_modes"])
def loop(request):
    return request.getfixturevalue(request.param)


# -- 1. hand-checked single modes ----------------------------------------------------------------------------
def test_undamped_oscillator_is_refused():
    """η̈ + ω²η = 0 conserves E, so |η| ≤ √(2E)/ω and |η̇| ≤ √(2E) for all t (equality at t = 0 for the pure
    displacement / pure velocity start; g is constant).  Its poles ±iω are not asymptotically stable: there
    is no finite search horizon, and energy_envelope says so rather than guess."""
    with pytest.raises(SolverError, match="not asymptotically stable"):
        energy_envelope(single_mode(2.0, 0.0, 0.0), np.eye(2), [2.0], 1.0)


def test_lightly_damped_force_row_at_least_its_initial_value():
    """F = −(g_d η + g_v η̇), light rate gain: at t = 0 the worst |F| over E(x0) = E is
    √(2E)·√(g_d²/ω² + g_v²) (Cauchy–Schwarz in u = W^{1/2}x0); the envelope includes t = 0, so it is ≥ that,
    and it agrees with a brute-force grid of matrix exponentials."""
    omega, gd, gv, energy = 1.5, 3.0, 0.2, 0.7
    A = single_mode(omega, gd, gv)
    c = -np.array([gd, gv])
    res = energy_envelope(A, c, [omega], energy)
    at_zero = np.sqrt(2 * energy) * np.hypot(gd / omega, gv)
    assert res.peaks[0] >= at_zero * (1 - 1e-15)
    ref, t_ref = brute_force_peak(A, c, [omega], energy, t_max=10.0)
    assert res.peaks[0] == pytest.approx(ref, rel=1e-6)
    assert res.peaks[0] >= ref * (1 - 1e-12)                   # never below a state actually reached
    assert res.times[0] == pytest.approx(t_ref, abs=1e-3)


def test_rate_feedback_overdamped_peak_is_at_t0():
    """g_d = 0, b g_v > 2ω: real poles, and dE/dt = −b g_v η̇² ≤ 0 along every trajectory.  Hence for ANY row
    c = (c_d, c_v), |cᵀx(t)| ≤ √(2E(x(t)))·√(c_d²/ω² + c_v²) ≤ √(2E)·√(c_d²/ω² + c_v²): the t = 0 value is the
    worst peak (for the force row −(0, g_v): √(2E)·g_v)."""
    omega, gv, energy = 2.0, 5.0, 3.0
    A = single_mode(omega, 0.0, gv)
    assert np.all(np.abs(la.eigvals(A).imag) == 0) and gv > 2 * omega
    C = np.array([[0.0, -gv], [1.0, 0.0], [0.0, 1.0], [0.7, -1.3]])
    res = energy_envelope(A, C, [omega], energy)
    at_zero = np.sqrt(2 * energy) * np.hypot(C[:, 0] / omega, C[:, 1])
    np.testing.assert_allclose(res.peaks, at_zero, rtol=ENVELOPE_RTOL)
    assert res.peaks[0] == pytest.approx(np.sqrt(2 * energy) * gv, rel=1e-15)
    np.testing.assert_allclose(res.times, 0.0, atol=1e-6)
    # the worst state of the velocity row is the pure velocity start η̇(0) = ±√(2E)
    np.testing.assert_allclose(np.abs(res.states[2]), [0.0, np.sqrt(2 * energy)], atol=1e-9)


def test_stiffening_critically_damped_peak_after_t0():
    """η̈ + 2ω'η̇ + ω'²η = 0 with ω'² = ω² + g_d (feedback adds stiffness; a double, defective pole −ω').
    Velocity row: e^{At} gives η̇(t) = e^{−ω't}(−ω'²t η0 + (1 − ω't) η̇0), so with u = ω't, k = ω'/ω
        g(t)² = e^{−2u} (k²u² + (1 − u)²),   d/du = 2e^{−2u}(1 − u)(k²u + u − 2),
    decreasing to a minimum at u = 2/(k² + 1), then rising to u = 1: the worst |η̇| is √(2E)·max(1, k/e),
    for k > e at t = 1/ω' from the pure displacement start η(0) = √(2E)/ω.  Above the t = 0 value √(2E)."""
    omega, wp, energy = 1.0, 4.0, 0.5
    A = np.array([[0.0, 1.0], [-wp**2, -2 * wp]])
    res = energy_envelope(A, [0.0, 1.0], [omega], energy)
    exact = np.sqrt(2 * energy) * wp / (np.e * omega)
    assert exact > np.sqrt(2 * energy)
    assert res.peaks[0] == pytest.approx(exact, rel=ENVELOPE_RTOL)
    assert res.times[0] == pytest.approx(1 / wp, rel=1e-4)
    np.testing.assert_allclose(np.abs(res.states[0]), [np.sqrt(2 * energy) / omega, 0.0], atol=1e-5)
    ref, _ = brute_force_peak(A, np.array([0.0, 1.0]), [omega], energy, t_max=3.0)
    assert res.peaks[0] == pytest.approx(ref, rel=1e-6)


# -- 2. scaling ------------------------------------------------------------------------------------------------
def test_peaks_scale_with_the_square_root_of_the_energy(three_modes):
    omega, law, C = three_modes
    a = energy_envelope(law.closed_loop, C, omega, 1.0)
    for k in (1e-6, 2.0, 1e8):
        b = energy_envelope(law.closed_loop, C, omega, k)
        np.testing.assert_allclose(b.peaks, np.sqrt(k) * a.peaks, rtol=1e-12)
        np.testing.assert_allclose(b.states, np.sqrt(k) * a.states, rtol=1e-12, atol=1e-15 * np.sqrt(k))
        np.testing.assert_array_equal(b.times, a.times)
        assert b.energy == k


# -- 3. the worst state is worst -------------------------------------------------------------------------------
def test_worst_state_reaches_the_peak(stiff_three_modes):
    omega, law, C = stiff_three_modes
    energy = 2.5
    res = energy_envelope(law.closed_loop, C, omega, energy)
    assert res.rtol == ENVELOPE_RTOL and res.states.shape == (C.shape[0], 6)
    assert np.any(res.times > 0)                                # some rows peak after t = 0
    t = np.linspace(0.0, 2 * res.times.max() + 2.0, 3001)
    coarse = la.expm(t[:, None, None] * law.closed_loop[None])               # one expm per sample
    for j, x0 in enumerate(res.states):
        assert energy_of(x0, omega) == pytest.approx(energy, rel=1e-12)
        # y(t) = c e^{At} x0 on a coarse grid and on a fine one (spacing 1e-5 s) around the worst time
        fine = res.times[j] + np.linspace(-1e-3, 1e-3, 201)
        fine = fine[fine >= 0]
        y = np.concatenate([coarse @ x0 @ C[j], la.expm(fine[:, None, None] * law.closed_loop[None]) @ x0 @ C[j]])
        assert np.abs(y).max() == pytest.approx(res.peaks[j], rel=1e-6)
        assert np.abs(y).max() <= res.peaks[j] * (1 + 1e-9)
        y_star = C[j] @ la.expm(res.times[j] * law.closed_loop) @ x0
        assert y_star == pytest.approx(res.peaks[j], rel=1e-9)     # reached, with a + sign


# -- 4. never below a given state's peak --------------------------------------------------------------------------
def test_no_state_of_that_energy_peaks_higher(loop):
    omega, law, C = loop
    energy = 0.3
    res = energy_envelope(law.closed_loop, C, omega, energy)
    rng = np.random.default_rng(5)
    for _ in range(12):
        x0 = rng.standard_normal(6)
        x0 *= np.sqrt(energy / energy_of(x0, omega))
        peaks, _ = ctl.peak_abs(ctl.Flow(law.closed_loop, x0), C)
        assert np.all(peaks <= res.peaks * (1 + 1e-9))
    # the worst states themselves: peak_abs of its own trajectory finds the envelope peak
    for j in range(C.shape[0]):
        peaks, _ = ctl.peak_abs(ctl.Flow(law.closed_loop, res.states[j]), C[j:j + 1])
        assert peaks[0] == pytest.approx(res.peaks[j], rel=1e-9)


# -- 5. errors -------------------------------------------------------------------------------------------------
def test_rigid_mode_is_refused_with_its_index():
    A = np.block([[np.zeros((2, 2)), np.eye(2)], [-np.diag([1.0, 0.0]), -np.eye(2)]])
    with pytest.raises(SolverError, match=r"mode 2 has ω = 0.*no energy bound"):
        energy_envelope(A, np.eye(4), [1.0, 0.0], 1.0)


def test_unstable_loop_is_refused():
    A = single_mode(1.0, 0.0, -0.1)                             # negative damping: Re λ > 0
    with pytest.raises(SolverError, match="no finite peak: the closed loop is not asymptotically stable"):
        energy_envelope(A, [1.0, 0.0], [1.0], 1.0)


@pytest.mark.parametrize("energy", [0.0, -1.0, float("nan"), float("inf")])
def test_energy_must_be_positive(energy):
    with pytest.raises(InputError) as err:
        energy_envelope(single_mode(1.0, 0.0, 1.0), [1.0, 0.0], [1.0], energy)
    assert err.value.field == "search.energy"


def test_shape_mismatch_is_a_programming_error():
    with pytest.raises(ValueError, match="2n"):
        energy_envelope(single_mode(1.0, 0.0, 1.0), [1.0, 0.0, 0.0], [1.0], 1.0)


# -- the stopping rules and what the result states -----------------------------------------------------------
def test_zero_row():
    res = energy_envelope(single_mode(1.0, 1.0, 1.0), [[0.0, 0.0], [1.0, 0.0]], [1.0], 2.0)
    assert res.peaks[0] == 0.0 and res.times[0] == 0.0
    assert energy_of(res.states[0], [1.0]) == pytest.approx(2.0, rel=1e-15)


def test_tail_bounds_agree(three_modes, monkeypatch):
    """The eigen-coefficient bound, the Lyapunov bound (forced by a zero eigenvector-condition limit) and the
    fixed horizon 50/α_min (no bound at all) stop at different times, not at different peaks."""
    omega, law, C = three_modes
    ref = energy_envelope(law.closed_loop, C, omega, 1.0)
    monkeypatch.setattr(envelope, "ENVELOPE_EIG_COND", 0.0)
    lyap = energy_envelope(law.closed_loop, C, omega, 1.0)
    monkeypatch.setattr(envelope, "_tail_bounds", lambda *args: (None, None))
    fixed = energy_envelope(law.closed_loop, C, omega, 1.0)
    for other in (lyap, fixed):
        np.testing.assert_allclose(other.peaks, ref.peaks, rtol=1e-12)
        assert other.rtol == ENVELOPE_RTOL
    assert fixed.steps > ref.steps


def test_exhausted_budget_states_a_looser_tolerance(stiff_three_modes, monkeypatch):
    """This loop needs 192 samples to certify its tail; cut at 64, the result says how far off it may be."""
    omega, law, C = stiff_three_modes
    full = energy_envelope(law.closed_loop, C, omega, 1.0)
    monkeypatch.setattr(envelope, "ENVELOPE_MAX_SAMPLES", 64)
    cut = energy_envelope(law.closed_loop, C, omega, 1.0)
    assert full.steps > 64 and full.rtol == ENVELOPE_RTOL
    assert cut.steps == 64 and ENVELOPE_RTOL < cut.rtol < np.inf
    assert np.all(cut.peaks <= full.peaks * (1 + 1e-12)) and np.all(full.peaks <= cut.peaks * (1 + cut.rtol))
    monkeypatch.setattr(envelope, "_tail_bounds", lambda *args: (None, None))
    assert energy_envelope(law.closed_loop, C, omega, 1.0).rtol == np.inf       # no bound, horizon not reached


def test_refinement_paths_agree(stiff_three_modes, monkeypatch):
    """The Taylor series around a grid state and expm(Ãτ) (its fallback, forced by a one-term series) refine
    to the same peaks; with one refined interval per row allowed, the peaks stay, the stated rtol widens."""
    omega, law, C = stiff_three_modes
    ref = energy_envelope(law.closed_loop, C, omega, 1.0)
    monkeypatch.setattr(envelope, "_TAYLOR_TERMS", 1)
    np.testing.assert_allclose(energy_envelope(law.closed_loop, C, omega, 1.0).peaks, ref.peaks, rtol=1e-12)
    monkeypatch.undo()
    monkeypatch.setattr(envelope, "ENVELOPE_MAX_REFINE", 1)
    capped = energy_envelope(law.closed_loop, C, omega, 1.0)
    assert np.all(capped.peaks <= ref.peaks * (1 + 1e-12))
    assert np.all(ref.peaks <= capped.peaks * (1 + capped.rtol)) and capped.rtol >= ENVELOPE_RTOL


# -- 6. vectorisation ----------------------------------------------------------------------------------------------
def test_thirty_modes_eight_rows_is_fast():
    n, n_a = 30, 8
    rng = np.random.default_rng(3)
    omega = np.sort(rng.uniform(1.0, 40.0, n))
    law = ctl.riccati_route(ctl.ModalProblem(omega, rng.standard_normal((n, n_a)), omega**2, np.ones(n),
                                             np.ones(n), np.zeros((n, n))))
    t0 = time.perf_counter()
    res = energy_envelope(law.closed_loop, -law.gains, omega, 1.0)
    elapsed = time.perf_counter() - t0
    print(f"energy_envelope, 30 modes, 8 rows: {1e3 * elapsed:.1f} ms, {res.steps} steps")
    assert res.peaks.shape == (8,) and res.rtol == ENVELOPE_RTOL
    assert elapsed < 2.0
