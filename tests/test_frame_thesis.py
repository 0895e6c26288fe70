"""The plane frame of Chapter 5 against the numbers printed in the thesis.

Tolerances follow the digits printed: a value printed with d significant
digits is checked to half a unit of its last digit unless a note says why not.
"""

import numpy as np
import pytest

from cmsoc import thesis as th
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


@pytest.mark.parametrize("i", range(3))
def test_frequencies_appendix_a(frame, i):
    """Appendix A (2.1), ANSYS: within 0.05 % (model-to-model agreement, not print precision)."""
    th.FRAME_OMEGA[i].check(frame.modes.omega[i], f"ω{i + 1}")


def test_fourth_frequency(frame):
    """§5.3: mode 4 at 73.4 Hz (≈ 461 rad/s); three digits printed -> ±0.05 Hz."""
    th.FRAME_F4_HZ.check(frame.modes.frequency_hz[3])


@pytest.mark.parametrize("dof", th.FRAME_MODE_SHAPES_UX)
def test_mode_shapes_appendix_a(frame, dof):
    """Appendix A (2.4) to 3 significant digits (and in the signs of Appendix A)."""
    ours = frame.model.dof_vector(dof, dof) @ frame.modes.shapes[:, :3]
    for i, (v, ref) in enumerate(zip(ours, th.FRAME_MODE_SHAPES_UX[dof])):
        ref.check(v, f"φ{i + 1} at {dof}")


def test_initial_displacements_eq_5_2(frame):
    """(5.2): η(0) of (5.1a) gives d_x^27 = 38.01 mm, d_x^7 = 28.38 mm, d_y^24 = −5.740 mm.

    This fixes the signs of all four modes (mode 4 contributes −5.2 mm at 24.uy).
    Four digits are printed, but the comparison is model against ANSYS model:
    d_y^24 is dominated by mode 4, whose frequency and shape agree with ANSYS'
    to about 0.05 % (ours −5.738 mm), so 0.1 % is allowed.
    """
    q0 = frame.modes.shapes[:, :4] @ np.array(th.FRAME_ETA0)
    for dof, mm in th.FRAME_INITIAL_MM.items():
        mm.check(1e3 * frame.model.dof_vector(dof, dof) @ q0, dof)


def _case(frame, name):
    c = frame.case(name)
    return actuator_set(frame.model, frame.modes, frame.actuator_list(c.actuators), c.modes)


# Table 5-1 (3 significant digits).
@pytest.mark.parametrize("name", ["case1", "case2", "case7"])
def test_table_5_1(frame, name):
    r = _case(frame, name)
    th.TABLE_5_1[name].lam.check(r.rate_parameter, f"{name} λ")
    th.TABLE_5_1[name].kappa.check(r.effort_parameter, f"{name} κ")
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
    row = th.TABLE_5_1["case3"]
    b = th.FRAME_B_HAT_F3
    assert row.lam.corrected == pytest.approx(abs(b[0] / b[2]), rel=1e-12)
    row.lam.check(r.rate_parameter, "case3 λ")                     # the corrected value, ±1e-4
    assert r.rate_parameter == pytest.approx(row.lam.printed, rel=3e-3)
    assert not abs(r.rate_parameter - row.lam.printed) <= row.lam.print_tolerance    # printed 0.273: off by one
    row.kappa.check(r.effort_parameter, "case3 κ")


def test_table_5_1_case4(frame):
    """Case 4 (F2, four modes): κ = 4.21 (3 digits); λ = 393 is very sensitive to the
    fourth mode (the actuator barely sees it), so within 3 %."""
    r = _case(frame, "case4")
    th.TABLE_5_1["case4"].kappa.check(r.effort_parameter, "case4 κ")
    th.TABLE_5_1["case4"].lam.check(r.rate_parameter, "case4 λ")


def test_case1_matrices_eq_5_3_to_5_5(frame):
    """Case 1 in detail: B̂ (2.5), B̂⁻¹ with F2, F3 as dummies (2.6)/(5.3), Ā (5.4), B̄a (5.5)."""
    c = frame.case("case1")
    r = _case(frame, "case1")
    for ours, ref in zip(r.B_hat[:, 0], th.FRAME_CASE1_B_HAT):
        ref.check(ours, "B̂")
    np.testing.assert_allclose(r.A_bar, [[1, th.FRAME_CASE1_A_BAR[0, 1].printed, 0],
                                         [0, 1, th.FRAME_CASE1_A_BAR[1, 2].printed]], atol=5e-4)
    for (i, j), ref in th.FRAME_CASE1_A_BAR.items():
        ref.check(r.A_bar[i, j], f"Ā[{i}, {j}]")
    th.FRAME_CASE1_B_A_BAR.check(r.B_a_bar[0, 0], "B̄a")

    from cmsoc.actuators import modal_input_matrix
    dummies = modal_input_matrix(frame.model, frame.modes, frame.actuator_list(["F2", "F3"]), 3)
    inv = np.linalg.inv(np.hstack([r.B_hat, dummies]))
    for i, row in enumerate(th.FRAME_CASE1_B_HAT_INV):                 # (2.6)/(5.3)
        for j, ref in enumerate(row):
            ref.check(inv[i, j], f"B̂⁻¹[{i}, {j}]")
    A_bar, B_a_bar = dummy_actuator_route(r.B_hat, dummies)
    np.testing.assert_allclose(A_bar, r.A_bar, atol=1e-12)
    np.testing.assert_allclose(B_a_bar, r.B_a_bar, rtol=1e-12)
    assert c.modes == 3
