"""Two corrections to the thesis notes (README, "Where the thesis is wrong or inconsistent"),
each reproduced here.

1. §4.5's t_ef = 0.78 s and 104 N are not unexplained: they follow exactly from (4.37)'s swapped
   pole labels — give the trolley mode η1 the pendulum's poles 3.62 ± 2.78i (and η2 the trolley's
   1.49 ± 0.474i): F_a(0) = 20.83 × 7.071/√2 = 104.16 N and x reaches 3 % at 0.781 s.
2. The thesis reads the gantry's 3 % time off the trolley trajectory (case C: 3.51 s here, printed
   3.5 s), not as 3.5/α_min (2.98 s); on that convention case D's correct value is ≈ 3.1 s.
"""

import numpy as np
import pytest

from cmsoc import thesis as th
from cmsoc.cases import control_case, output_matrix
from cmsoc.control import Flow, output_settling_time


def _decoupled_loop(omega, poles):
    """Closed loop of independently controlled modes: η̈_i + 2α_i η̇_i + (α_i² + β_i²) η_i = 0,
    and the modal controls u_i = −(α_i² + β_i² − ω_i²) η_i − 2α_i η̇_i that produce it."""
    n = len(omega)
    k = np.array([a * a + b * b for a, b in poles])
    c = np.array([2 * a for a, _ in poles])
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-np.diag(k), -np.diag(c)]])
    U = np.hstack([-np.diag(k - omega**2), -np.diag(c)])
    return A, U


def test_swapped_labels_give_the_printed_078s_and_104N(gantry):
    case = gantry.case("caseD")
    r = control_case(gantry, case)
    omega = r.problem.omega
    swapped = [(th.GANTRY_D.alpha[0].printed, th.GANTRY_D.beta[0].printed),     # (4.37) as printed:
               (th.GANTRY_D.alpha[1].printed, th.GANTRY_D.beta[1].printed)]     # mode 1 ← 3.62 ± 2.78i
    A, U = _decoupled_loop(omega, swapped)
    F0 = np.linalg.solve(r.structural.B_hat, U @ r.x0)                           # F_a = B̂⁻¹ u (n_m = n_a)
    th.GANTRY_D_SWAPPED_PEAK.check(abs(F0[0]))
    # the arithmetic of the docstring: 20.83 (= 3.62² + 2.78²) and 7.071 (= 5√2) to 4 digits, half a unit
    # of the last each: 2.4e-4 + 0.7e-4 relative
    assert abs(F0[0]) == pytest.approx(20.83 * 7.071 / np.sqrt(2), rel=3.1e-4)
    names, rows = output_matrix(gantry, case)
    t3 = output_settling_time(Flow(A, r.x0), rows[names.index("x")])
    th.GANTRY_D_SWAPPED_T_EF.check(t3)
    # the correct labels (ours) reproduce the control stage itself: the same poles, 12.2 N
    A_ok, U_ok = _decoupled_loop(omega, [(p.alpha, p.beta) for p in r.poles])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(A_ok)), np.sort_complex(r.law.poles), rtol=1e-9)
    assert abs(np.linalg.solve(r.structural.B_hat, U_ok @ r.x0)[0]) == pytest.approx(r.peak_forces[0], rel=1e-6)


def test_three_percent_time_is_read_off_the_trolley(gantry):
    c = control_case(gantry, gantry.case("caseC"))
    th.GANTRY_C_T_EF.check(c.output_settling["x"])                  # 3.51 s vs 3.5 printed
    assert c.t_ef == pytest.approx(2.98, abs=0.005)                 # 3.5/α_min: another convention
    d = control_case(gantry, gantry.case("caseD"))
    assert d.output_settling["x"] == pytest.approx(3.1, abs=0.05)   # case D on the thesis' convention
