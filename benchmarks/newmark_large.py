"""Newmark (average acceleration) on a generated 3D lattice tower with >= 100,000 DOFs, 1,000 steps.

Run: python benchmarks/newmark_large.py [n_bays] [divisions] [steps]
A lateral force F(t) = 100 sin(2π·2t) N at the top corner; prints factorisation
time, time per step, total time and peak memory.
"""

from __future__ import annotations

import resource
import sys
import time

import numpy as np
from towers import lattice_tower

from cmsoc.verify import SecondOrderSystem, newmark


def main() -> None:
    n_bays = int(sys.argv[1]) if len(sys.argv) > 1 else 150
    divisions = int(sys.argv[2]) if len(sys.argv) > 2 else 10
    steps = int(sys.argv[3]) if len(sys.argv) > 3 else 1000
    model = lattice_tower(n_bays, divisions)
    top = model.mesh.keypoint_nodes[f"c0_{n_bays}"]
    f = np.zeros((model.n_full, 1))
    f[(top - 1) * 6, 0] = 1.0
    B = model.to_independent(f)
    force = lambda t: np.array([[100.0 * np.sin(2 * np.pi * 2.0 * float(np.atleast_1d(t)[0]))]])
    rows = model.transform[(top - 1) * 6].toarray()
    n = model.n_dof
    t0 = time.perf_counter()
    system = SecondOrderSystem(M=model.mass, K=model.stiffness, B=B, rows=rows)
    r = newmark(system, force, np.zeros(n), np.zeros(n), 1e-3, steps * 1e-3)
    total = time.perf_counter() - t0
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2
    print(f"DOFs                {n}")
    print(f"steps               {steps} (dt = 1e-3 s)")
    print(f"factorisation       {r.seconds_factorise:.2f} s (SuperLU, once)")
    print(f"time stepping       {r.seconds_steps:.2f} s ({1e3 * r.seconds_steps / steps:.2f} ms/step)")
    print(f"total               {total:.2f} s")
    print(f"top ux at t_end     {r.outputs[-1, 0]:.4e} m")
    print(f"peak memory         {peak:.2f} GiB")


if __name__ == "__main__":
    main()
