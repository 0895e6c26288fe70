"""Structural stage: λ, κ, Ā, B̄a — identities, invariances, degenerate sets."""

import numpy as np
import pytest
from hypothesis import assume, given
from hypothesis import strategies as st

from cmsoc import thesis as th
from cmsoc.actuators import modal_input_matrix
from cmsoc.structural import (banded_constraints, dummy_actuator_route, effort_parameter, hadamard_ratio,
                              rate_parameter, structural_stage)

@st.composite
def modal_inputs(draw, max_modes=8):
    """Random B̂ (n_m × n_a) whose minors used by the construction are clear of zero."""
    n_m = draw(st.integers(1, max_modes))
    n_a = draw(st.integers(1, n_m))
    B = np.random.default_rng(draw(st.integers(0, 2**32 - 1))).standard_normal((n_m, n_a))
    for k in range(n_m - n_a + 1):
        assume(hadamard_ratio(B[k:k + n_a]) > 1e-3)
    return B


@given(modal_inputs())
def test_telescoped_lambda_equals_banded_product(B):
    r = structural_stage(B)
    if B.shape[0] == B.shape[1]:
        assert r.rate_parameter is None and "fully actuated" in r.diagnostic
        return
    assert r.rate_parameter == pytest.approx(float(rate_parameter(B)), rel=1e-8)
    assert r.effort_parameter == pytest.approx(float(effort_parameter(B)), rel=1e-10)


@given(modal_inputs(), st.integers(0, 2**32 - 1))
def test_dummy_route_matches_direct(B, seed):
    """(3.1)–(3.4) give the same Ā and B̄a for any non-singular dummy placement."""
    n_m, n_a = B.shape
    assume(n_m > n_a)
    D = np.random.default_rng(seed).standard_normal((n_m, n_m - n_a))
    assume(np.linalg.cond(np.hstack([B, D])) < 1e6)
    A_bar, B_a_bar = dummy_actuator_route(B, D)
    r = structural_stage(B)
    np.testing.assert_allclose(A_bar, r.A_bar, atol=1e-7 * max(1.0, np.abs(r.A_bar).max()))
    np.testing.assert_allclose(B_a_bar, r.B_a_bar, rtol=1e-7, atol=1e-9 * np.abs(r.B_a_bar).max())


@given(modal_inputs(), st.data())
def test_invariant_to_mode_sign_flips(B, data):
    signs = np.array(data.draw(st.lists(st.sampled_from([-1.0, 1.0]), min_size=B.shape[0], max_size=B.shape[0])))
    r0, r1 = structural_stage(B), structural_stage(signs[:, None] * B)
    assert r1.effort_parameter == pytest.approx(r0.effort_parameter, rel=1e-10)
    if r0.rate_parameter is not None:
        assert r1.rate_parameter == pytest.approx(r0.rate_parameter, rel=1e-8)


@given(modal_inputs(), st.floats(1e-3, 1e3), st.data())
def test_units_scaling_and_actuator_order(B, s, data):
    """Force units scale B̂ by s: λ unchanged, κ divided by s^n_a; reordering actuators changes nothing."""
    n_a = B.shape[1]
    perm = np.array(data.draw(st.permutations(range(n_a))))
    r0, r1 = structural_stage(B), structural_stage(s * B[:, perm])
    assert r1.effort_parameter == pytest.approx(r0.effort_parameter / s**n_a, rel=1e-9)
    if r0.rate_parameter is not None:
        assert r1.rate_parameter == pytest.approx(r0.rate_parameter, rel=1e-8)


@given(modal_inputs())
def test_constraints_annihilate_b_hat(B):
    """Ā B̂ = 0 (Ā U = 0 for every U = B̂ F_a, (3.2)) and the banded normalisation of (3.3)."""
    n_m, n_a = B.shape
    assume(n_m > n_a)
    A, _ = banded_constraints(B)
    np.testing.assert_allclose(A @ B, 0, atol=1e-8 * np.abs(A).max() * np.abs(B).max())
    for k in range(n_m - n_a):
        assert A[k, k] == 1.0
        assert not A[k, :k].any() and not A[k, k + n_a + 1:].any()


def test_banded_ar_is_triangular_with_lambda_on_diagonal():
    B = np.array([[1.0, 0.2], [0.3, 1.0], [0.5, -0.4], [0.7, 0.9]])
    r = structural_stage(B)
    Ar = r.A_bar[:, 2:]
    assert Ar[0, 1] == 0.0
    assert r.rate_parameter == pytest.approx(abs(np.linalg.det(Ar)), rel=1e-12)


# -- degenerate sets ----------------------------------------------------------
@pytest.mark.parametrize("B, needle", [
    (np.array([[0.0], [1.0], [0.5]]), "not seen by any actuator"),
    (np.array([[1.0, 2.0], [0.5, 1.0], [0.3, 0.6]]), "linearly dependent"),
    (np.array([[0.0, 1.0], [0.0, 2.0], [0.0, 0.5]]), "see none of the retained modes"),
    (np.array([[1.0, 1.0, 1.0], [0.5, 0.2, 0.1]]), "more actuators"),
], ids=["blind-mode", "dependent", "idle-actuator", "n_m<n_a"])
def test_degenerate_sets_get_diagnostics(B, needle):
    r = structural_stage(B, [f"F{j}" for j in range(B.shape[1])])
    assert r.rate_parameter is None and r.effort_parameter is None
    assert needle in r.diagnostic


def test_vanishing_leading_minor():
    """Two actuators that see modes 1 and 2 identically (up to scale) but differ on mode 3."""
    B = np.array([[1.0, 2.0], [1.0, 2.0], [0.0, 1.0]])
    r = structural_stage(B)
    assert r.effort_parameter is None and "leading minor" in r.diagnostic
    assert r.rate_parameter is None                      # Ā cannot be normalised either


def test_vanishing_trailing_minor_leaves_kappa():
    """λ → ∞ (the last modes are not independently reachable): λ null, κ still defined."""
    B = np.array([[1.0, 0.0], [0.0, 1.0], [1.0, 2.0], [2.0, 4.0]])      # det B̂[2:] = 0
    r = structural_stage(B)
    assert r.rate_parameter is None and "cannot be normalised" in r.diagnostic
    assert r.effort_parameter == pytest.approx(1.0)


def test_blind_mode_keeps_kappa():
    """Mode 3 unseen: uncontrollable, λ undefined; κ of the leading modes still reported."""
    r = structural_stage(np.array([[2.0], [0.5], [0.0]]))
    assert r.rate_parameter is None and "not seen" in r.diagnostic
    assert r.effort_parameter == pytest.approx(0.5)


def test_fully_actuated():
    B = np.array([[2.0, 0.0], [0.0, 4.0]])
    r = structural_stage(B)
    assert r.rate_parameter is None and "fully actuated" in r.diagnostic
    assert r.effort_parameter == pytest.approx(1 / 8)
    np.testing.assert_allclose(r.B_a_bar, np.diag([0.5, 0.25]))


# -- the beam of §3.2.2 -------------------------------------------------------
def test_beam_closed_forms_unnormalised():
    """§3.2.2 with B̂ = [sin(πx/L), sin(2πx/L)]: λ = 1/(2cos(πx/L)), κ = 1/sin(πx/L)."""
    x = np.linspace(0.02, 0.98, 49)
    x = x[np.abs(x - 0.5) > 1e-9]
    B = np.stack([np.sin(np.pi * x), np.sin(2 * np.pi * x)], axis=-1)[..., None]     # (n_x, 2, 1)
    np.testing.assert_allclose(rate_parameter(B), th.beam_rate_parameter(x), rtol=1e-12)
    np.testing.assert_allclose(effort_parameter(B), th.beam_effort_parameter(x), rtol=1e-12)


def test_beam_mass_normalised_factor(beam):
    """Mass normalisation multiplies B̂ by s = sqrt(2/(ρA L)): λ unchanged, κ divided by s."""
    from cmsoc.actuators import beam_position
    s = beam.model.normalisation
    for x in (0.2, 1 / 3, 0.45, 2 / 3, 0.9):
        r = structural_stage(modal_input_matrix(beam.model, beam.modes, [beam_position(beam.model, "b", x)], 2))
        assert r.rate_parameter == pytest.approx(th.beam_rate_parameter(x), rel=1e-12)
        assert r.effort_parameter == pytest.approx(th.beam_effort_parameter(x) / s, rel=1e-12)


def test_beam_midpoint_cannot_see_mode_2(beam):
    from cmsoc.actuators import beam_position
    r = structural_stage(modal_input_matrix(beam.model, beam.modes, [beam_position(beam.model, "mid", 0.5)], 2))
    assert r.rate_parameter is None and "not seen" in r.diagnostic


# -- the gantry crane of §4.1 -------------------------------------------------
def test_gantry_modes_eq_4_3(gantry):
    """(4.3) with M = m = 1, L = 1, g = 9.8: ω2² = (1 + m/M) g/L, Φ = [[1/√2, 1/√2], [0, √2]]."""
    m = gantry.modes
    assert m.n_rigid == 1 and m.omega[0] == 0.0
    assert m.omega[1] == pytest.approx(np.sqrt(2 * 9.8), rel=1e-12)
    np.testing.assert_allclose(m.shapes, [[1 / np.sqrt(2), 1 / np.sqrt(2)], [0.0, np.sqrt(2)]], atol=1e-12)


def test_gantry_structural_eq_4_6_4_7(gantry):
    """(4.6): Ā = [1, −√(M/m)] = [1, −1]; (4.7): B̄a = √(M+m) = √2; λ = 1."""
    from cmsoc.structural import actuator_set
    r = actuator_set(gantry.model, gantry.modes, gantry.actuator_list(["Fa"]), 2)
    np.testing.assert_allclose(r.A_bar, [[1.0, -1.0]], atol=1e-12)
    assert r.B_a_bar[0, 0] == pytest.approx(np.sqrt(2), rel=1e-12)
    assert r.effort_parameter == pytest.approx(np.sqrt(2), rel=1e-12)
    assert r.rate_parameter == pytest.approx(1.0, rel=1e-12)
