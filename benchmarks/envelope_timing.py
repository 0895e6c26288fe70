"""Timing of the worst peak over an energy ellipsoid (cmsoc.envelope.energy_envelope).

    PYTHONPATH=src python benchmarks/envelope_timing.py [--repeat 3] [--threads]

The thesis frame (configs/frame.toml), actuators F1, F2, F3, the optimal law of route (b)
for the energy weights of (2.8) (a = b = c = 1, then a = 50) and no structural
damping, for n_m = 3, 10, 30, 100 modes.  Outputs: r = 1 (the force of F1) and r = 6 (the three forces and the
three elongations B̂ᵀη).  Printed per case: the best of ``--repeat`` times of
energy_envelope, the propagator steps (grid samples) it took, the stated rtol, the span
sampled, max|λ|/α_min of the closed loop (what the step count grows with) and the worst
time.  BLAS runs on one thread, as the command line sets it (``--threads`` keeps the
default).  The closed-loop solve is not timed.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

from cmsoc import control as ctl
from cmsoc.config import load_study
from cmsoc.envelope import energy_envelope
from cmsoc.modal import modal_analysis
from cmsoc.threads import single_threaded_blas
from cmsoc.tolerances import ENVELOPE_STEP
from timing import best_of

CONFIG = Path(__file__).resolve().parents[1] / "configs" / "frame.toml"
ACTUATORS = ["F1", "F2", "F3"]




def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--repeat", type=int, default=3)
    ap.add_argument("--threads", action="store_true", help="keep BLAS' default thread count")
    args = ap.parse_args()
    if not args.threads:
        single_threaded_blas()
    study = load_study(CONFIG)
    model = study.model
    act = study.actuator_list(ACTUATORS)
    modes = modal_analysis(model, 100, study.sign_dofs)
    energy = 1.0
    for a, title in ((1.0, "energy weights (2.8), a = b = c = 1"),
                     (50.0, "a = 50 (a stiffer law), b = c = 1")):
        print(f"\nthesis frame, actuators {', '.join(ACTUATORS)}, {title}, E = {energy} J")
        print(f"{'n_m':>4} {'r':>2} {'time [ms]':>10} {'steps':>8} {'rtol':>8} {'span [s]':>9} "
              f"{'|λ|max/α_min':>13} {'worst t [s]':>12}")
        for n in (3, 10, 30, 100):
            w = modes.omega[:n]
            B_hat = model.modal_input_matrix(modes, act, n)
            Qd, Qv, R = ctl.energy_weights(w, a, 1.0, 1.0)
            law = ctl.riccati_route(ctl.ModalProblem(w, B_hat, Qd, Qv, R, np.zeros((n, n))))
            lam = law.poles
            ratio = np.abs(lam).max() / -lam.real.max()
            dt = ENVELOPE_STEP / np.abs(lam).max()
            elongations = np.hstack([B_hat.T, np.zeros_like(B_hat.T)])          # δ = B̂ᵀη
            for C in (-law.gains[:1], np.vstack([-law.gains, elongations])):
                t, res = best_of(lambda: energy_envelope(law.closed_loop, C, w, energy), args.repeat)
                print(f"{n:>4} {C.shape[0]:>2} {1e3 * t:>10.2f} {res.steps:>8} {res.rtol:>8.0e} "
                      f"{res.steps * dt:>9.3g} {ratio:>13.3g} {res.times.max():>12.4g}")


if __name__ == "__main__":
    main()
