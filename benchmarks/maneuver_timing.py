"""Timing of the finite-horizon maneuvers (issue 12): wall and CPU time, BLAS threads 1 vs default.

    PYTHONPATH=src python benchmarks/maneuver_timing.py [--runs 5] [--before REV]

For the gantry (case A, exact / collocation / qp) and the frame (maneuver1, exact) it
prints the median over ``--runs`` of :func:`cmsoc.cases.maneuver_case` (the glue as it
stands) and of the proposed exact-method path (exact maneuver, peaks, and
:func:`cmsoc.maneuver.collocation_check` instead of the fixed-mesh check), each with
OpenBLAS limited to one thread (threadpoolctl) and with its default thread count.  It
also counts the matrices exponentiated (scipy.linalg.expm wrapped, a batch of k
matrices counts k) for one run; ``--before REV`` counts them as well for the
maneuver module of git revision REV (e.g. the commit before issue 12's work).
Start-up (imports) is excluded: each case is run once before timing.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import scipy.linalg as la
from threadpoolctl import threadpool_info, threadpool_limits

ROOT = Path(__file__).resolve().parents[1]

from cmsoc import maneuver as mv  # noqa: E402
from cmsoc.cases import initial_state, maneuver_case, modal_problem  # noqa: E402
from cmsoc.config import load_study  # noqa: E402


class ExpmCounter:
    """Wraps scipy.linalg.expm; ``count`` is the number of matrices exponentiated."""

    def __init__(self):
        self.count = 0
        self._real = la.expm

    def __enter__(self):
        def counting(A, *a, **k):
            self.count += int(np.prod(np.shape(A)[:-2], dtype=int))
            return self._real(A, *a, **k)
        la.expm = counting
        return self

    def __exit__(self, *exc):
        la.expm = self._real


def proposed_exact(study, case, horizon, module=mv):
    """The exact method as the proposed glue runs it: solution, peaks, collocation_check."""
    p = modal_problem(study, case)
    x0, _ = initial_state(study, case)
    ex = module.exact_maneuver(p, x0, horizon)
    module.peak_abs_exact(ex)
    if hasattr(module, "collocation_check"):
        module.collocation_check(p, x0, ex)
    return ex


def timed(fn, runs):
    walls, cpus = [], []
    for _ in range(runs):
        w, c = time.perf_counter(), time.process_time()
        fn()
        walls.append(time.perf_counter() - w)
        cpus.append(time.process_time() - c)
    return statistics.median(walls), statistics.median(cpus)


def old_module(rev):
    """The maneuver module of git revision ``rev``, imported as cmsoc._maneuver_before."""
    src = subprocess.run(["git", "-C", str(ROOT), "show", f"{rev}:src/cmsoc/maneuver.py"], check=True,
                         capture_output=True, text=True).stdout
    path = Path(tempfile.mkdtemp()) / "maneuver_before.py"
    path.write_text(src)
    spec = importlib.util.spec_from_file_location("cmsoc._maneuver_before", path)
    mod = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = mod
    spec.loader.exec_module(mod)
    return mod


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--runs", type=int, default=5)
    ap.add_argument("--before", default=None, help="git revision whose maneuver module is counted too")
    args = ap.parse_args(argv)
    gantry = load_study(ROOT / "configs" / "gantry.toml")
    frame = load_study(ROOT / "configs" / "frame.toml")
    cases = [
        ("gantry exact (glue)", lambda: maneuver_case(gantry, method="exact")),
        ("gantry collocation (glue)", lambda: maneuver_case(gantry, method="collocation")),
        ("gantry qp (glue)", lambda: maneuver_case(gantry, method="qp")),
        ("frame maneuver1 exact (glue)", lambda: maneuver_case(frame, frame.case("maneuver1"))),
        ("gantry exact (proposed check)", lambda: proposed_exact(gantry, gantry.case("caseA"), 4.0)),
        ("frame exact (proposed check)", lambda: proposed_exact(frame, frame.case("maneuver1"), 0.3)),
        ("gantry horizon_sweep", lambda: mv.horizon_sweep(
            modal_problem(gantry, gantry.case("caseA")), initial_state(gantry, gantry.case("caseA"))[0], 4.0,
            np.eye(4)[:2])),
    ]
    blas = [(i["internal_api"], i["num_threads"]) for i in threadpool_info() if i["user_api"] == "blas"]
    print(f"BLAS: {blas}; median of {args.runs} runs; start-up excluded")
    print(f"{'':32s} {'1 thread wall/cpu [s]':>24s} {'default wall/cpu [s]':>24s} {'expm matrices':>14s}")
    for name, fn in cases:
        fn()                                        # warm-up (imports, casadi plugin loading)
        with ExpmCounter() as c:
            fn()
        with threadpool_limits(1, user_api="blas"):
            w1, c1 = timed(fn, args.runs)
        wd, cd = timed(fn, args.runs)
        print(f"{name:32s} {w1:11.3f} /{c1:7.3f}     {wd:11.3f} /{cd:7.3f}     {c.count:14d}")
    if args.before:
        mod = old_module(args.before)
        for label, st, case, T in (("gantry", gantry, "caseA", 4.0), ("frame", frame, "maneuver1", 0.3)):
            with ExpmCounter() as c:
                ex = mod.exact_maneuver(modal_problem(st, st.case(case)), initial_state(st, st.case(case))[0], T)
                mod.peak_abs_exact(ex)
            with ExpmCounter() as d:
                ex = mv.exact_maneuver(modal_problem(st, st.case(case)), initial_state(st, st.case(case))[0], T)
                mv.peak_abs_exact(ex)
            print(f"{label} exact maneuver + peak search: expm matrices {c.count} at {args.before}, {d.count} now")


if __name__ == "__main__":
    main()
