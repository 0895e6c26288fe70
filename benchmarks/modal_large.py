"""Modal analysis of a generated 3D lattice tower with >= 100,000 DOFs (20 modes).

Run: python benchmarks/modal_large.py [n_bays] [divisions]
Prints model size, assembly time, eigen-solution time, residual and peak memory.
"""

from __future__ import annotations

import resource
import sys
import time

from towers import lattice_tower

from cmsoc.modal import modal_analysis


def main() -> None:
    n_bays = int(sys.argv[1]) if len(sys.argv) > 1 else 420
    divisions = int(sys.argv[2]) if len(sys.argv) > 2 else 4
    t0 = time.perf_counter()
    model = lattice_tower(n_bays, divisions)
    t1 = time.perf_counter()
    modes = modal_analysis(model, 20)
    t2 = time.perf_counter()
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024**2     # kB -> GiB
    print(f"DOFs              {model.n_dof}")
    print(f"nonzeros of K     {model.stiffness.nnz}")
    print(f"assembly          {t1 - t0:.2f} s")
    print(f"20 modes          {t2 - t1:.2f} s  ({modes.solver})")
    print(f"omega_1..3        {', '.join(f'{w:.3f}' for w in modes.omega[:3])} rad/s")
    print(f"max residual      {modes.residual:.1e}")
    print(f"M-orthogonality   {modes.orthogonality:.1e}")
    print(f"peak memory       {peak:.2f} GiB")


if __name__ == "__main__":
    main()
