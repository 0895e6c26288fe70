"""What the decision costs: each checked set through the control stage under the stated load.

Run: python benchmarks/decision_timing.py
Prints, for the shipped mast search (141 members, modes [2, 3], n_a = 1..3, force_limit = "capacity")
and the frame's spill2 search (sensors: spillover per set): per group the number of checked sets,
the seconds of the control-stage checks alone and per set, for load = "case" and load = "envelope"
(energy = case6's own), and the whole run_search.  One BLAS thread, as the CLI runs.
"""

from __future__ import annotations

import dataclasses
import time
from pathlib import Path

import numpy as np

from cmsoc.config import load_study
from cmsoc.placement import checks
from cmsoc.placement.search import run_search
from cmsoc.threads import single_threaded_blas
from cmsoc.analysis import analysis

CONFIGS = Path(__file__).resolve().parents[1] / "configs"


def timed_checks():
    """Wrap check_set to accumulate its time per call."""
    spent = []
    original = checks.check_set

    def wrapper(*args, **kwargs):
        t0 = time.perf_counter()
        out = original(*args, **kwargs)
        spent.append(time.perf_counter() - t0)
        return out
    return spent, original, wrapper


def run(study, label):
    import cmsoc.placement.search as search_mod

    spent, original, wrapper = timed_checks()
    search_mod.check_set = wrapper
    try:
        t0 = time.perf_counter()
        result = run_search(study)
        total = time.perf_counter() - t0
    finally:
        search_mod.check_set = original
    n = sum(g.decision.n_checked for g in result.groups)
    print(f"{label:<44} {n:>5} sets  checks {sum(spent):6.2f} s  ({1e3 * sum(spent) / max(n, 1):6.1f} ms/set)  "
          f"whole search {total:6.2f} s")
    for g in result.groups:
        d = g.decision
        pick = d.recommended or d.closest
        print(f"    n_m = {g.n_modes}, n_a = {g.n_actuators}: {d.n_feasible:>3}/{d.n_checked} feasible, "
              f"{'recommended' if d.recommended else 'closest'} {' '.join(pick.actuators) if pick else '-'}")


def main():
    single_threaded_blas()
    mast = load_study(CONFIGS / "mast.toml")
    run(mast, "mast, load = case (case6), capacity")
    eta = np.array(mast.case("case6").initial_modal)
    w = analysis(mast).modes_upto(3).omega[:3]
    energy = 0.5 * float(np.sum(w**2 * eta**2))
    env = dataclasses.replace(mast, search=dataclasses.replace(mast.search, load="envelope", energy=energy))
    run(env, f"mast, load = envelope ({energy:.3g} J), capacity")
    frame = load_study(CONFIGS / "frame.toml")
    spill = dataclasses.replace(frame, search=dataclasses.replace(frame.search, modes=(2,), actuators=(1,),
                                                                  case="spill2", check_top=50, require_stable=True))
    run(spill, "frame, spill2 sensors, require_stable")


if __name__ == "__main__":
    main()
