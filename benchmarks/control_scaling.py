"""Control stage cost and accuracy vs the number of modes (thesis frame, actuator F2).

Run: python benchmarks/control_scaling.py
Prints, for n_m = 3, 10, 30, 100: the time of one route-(b) solve (QR + Riccati
in an orthonormal basis of range(B̂)), its relative Riccati residual, and the
time of the "Riccati in DOF space" LQR the thesis argues against (2n = 228
states, energy weights of (2.8) with a = b = c = 1); then the accuracy of
route (a) (the operator E_p(D)) against route (b) as n_m grows.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import scipy.linalg as la

from cmsoc import control as ctl
from cmsoc.actuators import input_matrix, modal_input_matrix
from cmsoc.config import load_study
from cmsoc.modal import modal_analysis
from cmsoc.structural import structural_stage
from timing import best_of

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "frame.toml"




def dof_space_lqr(model, B):
    """min ½∫ qᵀKq + q̇ᵀMq̇ + Fᵀ K⁻¹ F with F = B F_a: the 2n-state LQR of (2.8)."""
    M, K = model.mass.toarray(), model.stiffness.toarray()
    n = M.shape[0]
    A = np.block([[np.zeros((n, n)), np.eye(n)], [-la.solve(M, K), np.zeros((n, n))]])
    Bx = np.vstack([np.zeros_like(B), la.solve(M, B)])
    Q = la.block_diag(K, M)
    R = B.T @ la.solve(K, B)
    return la.solve_continuous_are(A, Bx, Q, R)


def main() -> None:
    study = load_study(CONFIG)
    model = study.model
    act = study.actuator_list(["F2"])
    modes = modal_analysis(model, 100, study.sign_dofs)
    B = input_matrix(model, act)
    t_dof, _ = best_of(lambda: dof_space_lqr(model, B), repeat=3)
    print(f"DOF-space LQR, 2n = {2 * model.n_dof} states: {1e3 * t_dof:.1f} ms")
    print(f"{'n_m':>4} {'route (b) [ms]':>15} {'residual':>10} {'DOF-space / (b)':>16}")
    for n in (3, 10, 30, 100):
        w = modes.omega[:n]
        Bh = modal_input_matrix(model, modes, act, n)
        p = ctl.ModalProblem(w, Bh, w**2, np.ones(n), 1 / w**2, np.zeros((n, n)))
        t_b, law = best_of(lambda: ctl.riccati_route(p))
        print(f"{n:>4} {1e3 * t_b:>15.2f} {law.accuracy:>10.1e} {t_dof / t_b:>16.1f}")
    print("\nroute (a) (operator E_p, ordered QZ) against route (b): max relative pole difference")
    print(f"{'n_m':>4} {'route (a) [ms]':>15} {'mismatch':>10}")
    for n in (3, 5, 10, 15, 20, 30, 40, 60):
        w = modes.omega[:n]
        Bh = modal_input_matrix(model, modes, act, n)
        s = structural_stage(Bh)
        p = ctl.ModalProblem(w, Bh, w**2, np.ones(n), 1 / w**2, np.zeros((n, n)))
        law_b = ctl.riccati_route(p)
        try:
            t_a, law_a = best_of(lambda: ctl.operator_route(p, s.A_bar, s.B_a_bar), repeat=2)
            mis = ctl.pole_mismatch(law_a.poles, law_b.poles)
            print(f"{n:>4} {1e3 * t_a:>15.2f} {mis:>10.1e}   (λ = {s.rate_parameter:.3g})")
        except Exception as err:   # route (a) breaking down is what this measures
            print(f"{n:>4} {'-':>15} {'failed':>10}   {type(err).__name__}: {err}   (λ = {s.rate_parameter})")

    print("\nroute (a) against route (b) as κ grows (ss_beam, two actuators at x and x + d, three modes)")
    from cmsoc.model.beam import SimplySupportedBeam
    beam = SimplySupportedBeam()
    w = beam.omega(3)
    print(f"{'d/L':>8} {'kappa':>10} {'mismatch':>10} {'Riccati residual':>17}")
    for d in (1e-1, 1e-3, 1e-5, 1e-7, 1e-9):
        Bh = beam.shapes([0.3, 0.3 + d], 3).T
        s = structural_stage(Bh)
        p = ctl.ModalProblem(w, Bh, w**2, np.ones(3), 1 / w**2, np.zeros((3, 3)))
        b = ctl.riccati_route(p)
        a = ctl.operator_route(p, s.A_bar, s.B_a_bar)
        print(f"{d:>8.0e} {s.effort_parameter:>10.2e} {ctl.pole_mismatch(a.poles, b.poles):>10.1e} {b.accuracy:>17.1e}")


if __name__ == "__main__":
    main()
