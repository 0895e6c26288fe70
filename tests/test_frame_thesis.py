"""The plane frame of Chapter 5 against the numbers printed in the thesis.

Tolerances follow the digits printed: a value printed with d significant
digits is checked to half a unit of its last digit unless a note says why not.
"""

import numpy as np
import pytest

from cmsoc.structural import actuator_set, dummy_actuator_route


def test_node_numbering_matches_ansys_lmesh(frame):
    """§5.2/Appendix C node ids (notes.md): ANSYS lmesh order of Appendix C.7."""
    coords = frame.model.mesh.coords
    expected = {1: (0, 0), 2: (0, 1), 7: (0, 2), 12: (1, 0), 13: (1, 1), 18: (1, 2), 24: (0.4, 1), 27: (0, 3),
                32: (1, 3)}
    for node, xy in expected.items():
        np.testing.assert_allclose(coords[node - 1], xy, atol=1e-12, err_msg=f"node {node}")
    assert frame.model.mesh.n_nodes == 40
    assert frame.model.n_dof == 38 * 3


@pytest.mark.parametrize("i, omega", [(0, 27.565), (1, 112.306), (2, 219.968)])
def test_frequencies_appendix_a(frame, i, omega):
    """Appendix A (2.1), ANSYS: within 0.05 % (model-to-model agreement, not print precision)."""
    assert frame.modes.omega[i] == pytest.approx(omega, rel=5e-4)


def test_fourth_frequency(frame):
    """§5.3: mode 4 at 73.4 Hz (≈ 461 rad/s); three digits printed -> ±0.05 Hz."""
    assert frame.modes.frequency_hz[3] == pytest.approx(73.4, abs=0.05)


# Appendix A (2.4): mass-normalised ux components imported from ANSYS (float[4]).
APPENDIX_A_UX = {
    "2.ux": (0.256029993, 0.937929988, 0.938799977),
    "7.ux": (0.592750013, 0.664830029, -1.02020001),
    "27.ux": (0.780439973, -0.430579990, 0.253479987),
}


@pytest.mark.parametrize("dof", APPENDIX_A_UX)
def test_mode_shapes_appendix_a(frame, dof):
    """Appendix A (2.4) to 3 significant digits (and in the signs of Appendix A)."""
    ours = frame.model.dof_vector(dof, dof) @ frame.modes.shapes[:, :3]
    for v, ref in zip(ours, APPENDIX_A_UX[dof]):
        half_unit = 0.5 * 10 ** (np.floor(np.log10(abs(ref))) - 2)      # of the 3rd significant digit
        assert abs(v - ref) <= half_unit, (dof, v, ref)


def test_initial_displacements_eq_5_2(frame):
    """(5.2): η(0) of (5.1a) gives d_x^27 = 38.01 mm, d_x^7 = 28.38 mm, d_y^24 = −5.740 mm.

    This fixes the signs of all four modes (mode 4 contributes −5.2 mm at 24.uy).
    Four digits are printed, but the comparison is model against ANSYS model:
    d_y^24 is dominated by mode 4, whose frequency and shape agree with ANSYS'
    to about 0.05 % (ours −5.738 mm), so 0.1 % is allowed.
    """
    eta0 = np.array([0.05, 0.005, 0.0045, 0.004])
    q0 = frame.modes.shapes[:, :4] @ eta0
    for dof, mm in (("27.ux", 38.01), ("7.ux", 28.38), ("24.uy", -5.740)):
        assert 1e3 * frame.model.dof_vector(dof, dof) @ q0 == pytest.approx(mm, rel=1e-3), dof


def _case(frame, name):
    c = frame.case(name)
    return actuator_set(frame.model, frame.modes, frame.actuator_list(c.actuators), c.modes)


# Table 5-1 (3 significant digits).
@pytest.mark.parametrize("name, lam, kap", [("case1", 0.147, 7.59), ("case2", 0.171, 4.21), ("case7", 0.242, 5.20)])
def test_table_5_1(frame, name, lam, kap):
    r = _case(frame, name)
    assert r.rate_parameter == pytest.approx(lam, abs=5e-4)
    assert r.effort_parameter == pytest.approx(kap, abs=5e-3)
    assert r.diagnostic is None


def test_table_5_1_case3_thesis_inconsistent(frame):
    """Case 3 (F3 alone, three modes): Table 5-1 prints λ = 0.273, κ = 5.53.

    With one actuator λ = |b̂_1|/|b̂_3|.  The thesis' own B̂ (Appendix A (2.5),
    third column, F3 used there as a dummy) gives 0.1807662/0.6634327 = 0.27247,
    which rounds to 0.272, not 0.273: the printed value is off by one in the
    last digit.  We check against the Appendix A value (±0.0001, the agreement
    of our mode shapes with ANSYS') and allow the printed one to 0.3 %.
    """
    r = _case(frame, "case3")
    assert r.rate_parameter == pytest.approx(0.1807661798 / 0.6634327037, abs=1e-4)
    assert r.rate_parameter == pytest.approx(0.273, rel=3e-3)
    assert r.effort_parameter == pytest.approx(5.53, abs=5e-3)


def test_table_5_1_case4(frame):
    """Case 4 (F2, four modes): κ = 4.21 (3 digits); λ = 393 is very sensitive to the
    fourth mode (the actuator barely sees it), so within 3 %."""
    r = _case(frame, "case4")
    assert r.effort_parameter == pytest.approx(4.21, abs=5e-3)
    assert r.rate_parameter == pytest.approx(393, rel=0.03)


def test_case1_matrices_eq_5_3_to_5_5(frame):
    """Case 1 in detail: B̂ (2.5), B̂⁻¹ with F2, F3 as dummies (2.6)/(5.3), Ā (5.4), B̄a (5.5)."""
    c = frame.case("case1")
    r = _case(frame, "case1")
    np.testing.assert_allclose(r.B_hat[:, 0], [-0.1317912124, 0.7714011153, -0.8977846283], rtol=1e-3)
    np.testing.assert_allclose(r.A_bar, [[1, 0.171, 0], [0, 1, 0.859]], atol=5e-4)
    assert r.B_a_bar[0, 0] == pytest.approx(-7.59, abs=5e-3)

    from cmsoc.actuators import modal_input_matrix
    dummies = modal_input_matrix(frame.model, frame.modes, frame.actuator_list(["F2", "F3"]), 3)
    inv = np.linalg.inv(np.hstack([r.B_hat, dummies]))
    maple = [[-1.340734809, 0.6895179818, -0.3245856352],
             [-1.871339370, 0.1264563160, 0.3833599025],
             [-2.096995486, -0.6687747870, -0.2667989978]]
    np.testing.assert_allclose(inv, maple, rtol=2e-3, atol=5e-4)       # (5.3): 3 digits printed
    A_bar, B_a_bar = dummy_actuator_route(r.B_hat, dummies)
    np.testing.assert_allclose(A_bar, r.A_bar, atol=1e-12)
    np.testing.assert_allclose(B_a_bar, r.B_a_bar, rtol=1e-12)
    assert c.modes == 3
