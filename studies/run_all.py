"""Run every study: python studies/run_all.py [OUT_ROOT]

Each study reruns a chapter of the reference thesis through the public API and
writes reports/<study>/report.md and report.html (tables: quantity, thesis,
ours, relative difference, note; figures embedded in the HTML).
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))

STUDIES = ["ch3_beam", "ch4_gantry", "ch5_frame", "appC_verification", "ch6_mast"]


def main(out_root=None) -> None:
    from cmsoc.threads import single_threaded_blas

    single_threaded_blas()          # the studies' problems are small: threads only spin
    total = time.perf_counter()
    for name in STUDIES:
        t0 = time.perf_counter()
        module = importlib.import_module(name)
        out = None if out_root is None else Path(out_root) / name
        files = module.run(out)
        report = next(p for p in files if p.name == "report.html")
        print(f"{name:<20} {time.perf_counter() - t0:6.1f} s  {report}", flush=True)
    print(f"{'all':<20} {time.perf_counter() - total:6.1f} s")


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else None)
