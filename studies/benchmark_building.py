"""The Ohtori et al. (2004) 20-storey benchmark building: periods and a certified actuator placement.

Data: ../shared/data/benchmarks/ohtori20/PyM.txt, PyK.txt — dense M and K (296 DOFs, SI units) of the
N-S moment frame of the benchmark, exported from the OpenSeesPy port siwalan/BenchmarkControlProblems
@a8dc39c (twentystory/py/modelPy.py), read with ``[model] format = "text"``.  Never copied into the
project; without it the study says so and exits 0.

DOF layout (from modelPy.py, confirmed on M's diagonal): a 2-D frame (ndf 3: ux, uy, rz), six column
lines (node tag 100·line + level, levels 0..22: basement B2 = 0, B1 = 1, ground = 2, storeys 1..20 =
levels 3..22).  Level 0 is pinned (ux, uy fixed), level 2's ux is fixed (the ground slab), and at every
storey the ux of lines 2..6 is tied to line 1 (equalDOF, Transformation: the slaves are removed).  The
remaining 296 DOFs are numbered node by node (Plain numberer), line 1 first: node 100 rz (index 0), 101
ux uy rz (1-3), 102 uy rz (4-5), then 3 a node, so **storey k's floor translation is DOF 6 + 3(k-1)**
(storey 1 = 6, roof = 63).  M's diagonal there holds the lumped floor masses of the frame, 2.8166e5 kg
(storey 1), 2.7582e5 kg (storeys 2-19), 2.9188e5 kg (roof): the benchmark's half-building floor masses.
Every rz carries a small rotary inertia (1.8e-7 of the floor mass), so no DOF is massless.

Candidates: an actuator between storeys k-1 and k (a chevron brace pushing floor k against floor k-1) is
the vector +1 on storey k's floor DOF, -1 on storey k-1's; the ground storey's pushes storey 1 against
the (fixed) ground: +1 on storey 1 only.  20 candidates, n_m = 4, n_a = 4: C(20, 4) = 4,845 sets,
searched by both certified routes (exhaustive, branch and bound) with the objective κ.
"""

from __future__ import annotations

import sys
import time
from pathlib import Path

import numpy as np

from _common import ROOT, out_dir
import cmsoc
from cmsoc.report.document import Document
from cmsoc.analysis import analysis

DATA = ROOT.parent / "shared" / "data" / "benchmarks" / "ohtori20"
N_STOREYS = 20
N_DOF = 296
N_MODES, N_ACTUATORS = 4, 4
SOURCE = "siwalan/BenchmarkControlProblems @a8dc39c twentystory/py/ (OpenSeesPy port of Ohtori et al. 2004)"


def floor_dof(storey: int) -> int:
    """The index of storey ``storey``'s (1..20) floor translation among the 296 DOFs."""
    if not 1 <= storey <= N_STOREYS:
        raise ValueError(f"storey {storey} is not in 1..{N_STOREYS}")
    return 6 + 3 * (storey - 1)


def storey_actuators() -> dict[str, dict]:
    """``[actuators]`` of the 20 inter-storey candidates: ``S<k>`` between storey k-1 and k (S1: ground)."""
    out = {}
    for k in range(1, N_STOREYS + 1):
        vector = {str(floor_dof(k)): 1.0}
        if k > 1:
            vector[str(floor_dof(k - 1))] = -1.0
        out[f"S{k}"] = {"vector": vector}
    return out


def study_tables(data: Path = DATA, method: str = "exhaustive") -> dict:
    """The configuration tables of the study (absolute paths: study_from_dict resolves relative ones
    against the study's folder)."""
    acts = storey_actuators()
    return {
        "title": "Ohtori et al. (2004) 20-storey benchmark building (N-S frame)",
        "model": {"type": "matrices", "format": "text",
                  "mass": str(Path(data, "PyM.txt").resolve()), "stiffness": str(Path(data, "PyK.txt").resolve())},
        "modes": {"count": 6},
        "actuators": acts,
        "search": {"modes": N_MODES, "actuators": N_ACTUATORS, "candidates": list(acts), "method": method,
                   "objective": "kappa", "top": 10},
    }


def build_study(data: Path = DATA, method: str = "exhaustive") -> cmsoc.Study:
    return cmsoc.study_from_dict(study_tables(data, method), path=Path(data) / "benchmark_building")


def search(study: cmsoc.Study):
    """The certified structural search (no control stage: the study has no reference case).
    Returns (SearchResult, seconds)."""
    t0 = time.perf_counter()
    result = cmsoc.run_search(study, with_control=False)
    return result, time.perf_counter() - t0


def periods(study: cmsoc.Study, count: int = 6) -> np.ndarray:
    return 2.0 * np.pi / analysis(study).modes.omega[:count]


def run(out=None):
    if not (DATA / "PyM.txt").is_file() or not (DATA / "PyK.txt").is_file():
        print(f"benchmark_building: the benchmark matrices are not present ({DATA}; public reference data in "
              "../shared/data beside the checkout) — nothing to do")
        return None
    exhaustive = build_study(DATA, "exhaustive")
    bnb = build_study(DATA, "branch_and_bound")
    T = periods(exhaustive)
    routes = {}
    for name, s in (("exhaustive", exhaustive), ("branch_and_bound", bnb)):
        result, seconds = search(s)
        routes[name] = (result.groups[0], seconds)

    doc = Document("Ohtori et al. (2004) 20-storey benchmark building")
    doc.text(f"M and K: {N_DOF} DOFs, dense text (format = \"text\") from {SOURCE}. Storey k's floor "
             "translation is DOF 6 + 3(k − 1) (node-by-node numbering, column line 1 first; the other lines' ux "
             "are tied to it at every storey). No DOF is massless: the rotations carry 1.8e-7 of the floor "
             "mass, so nothing is condensed.")
    doc.heading("Periods")
    doc.table(["mode", "T [s]", "f [Hz]"], [[i + 1, f"{t:.5g}", f"{1.0 / t:.5g}"] for i, t in enumerate(T)])
    doc.text(f"T1 = {T[0]:.5g} s (the dense solution quoted for these matrices: 3.7954 s). cmsoc's dense solver "
             "(shift-inverted) agrees with LAPACK's eigh(M, K) to 1e-13; the textbook eigh(K, M) is 3e-6 off in "
             "ω1² here (M's diagonal spans 6e7, ω² spans 1e11), so it is no reference for these matrices.")
    doc.heading(f"Certified placement: n_m = {N_MODES}, n_a = {N_ACTUATORS}, 20 inter-storey candidates, min κ")
    rows = []
    for name, (g, seconds) in routes.items():
        rows.append([name, g.status, f"{g.n_sets:,}", " ".join(g.best.actuators), f"{g.best.kappa:.6g}",
                     f"{seconds:.3f}"])
    doc.table(["method", "status", "sets", "best set", "κ", "search time [s]"], rows)
    g = routes["exhaustive"][0]
    doc.table(["rank", "set", "κ"], [[i + 1, " ".join(r.actuators), f"{r.kappa:.6g}"] for i, r in enumerate(g.top)])
    doc.text("S<k> acts between storey k − 1 and k (S1 between the ground and storey 1). κ = 1/|det B̂| with "
             "mass-normalised modes and unit-force actuators has the unit kg^(n_a/2): only ratios between sets "
             "mean something.")
    files = doc.write(out_dir("benchmark_building", out))
    print(f"periods [s]: {' '.join(f'{t:.5g}' for t in T)}")
    for name, (g, seconds) in routes.items():
        print(f"{name:<17} {g.status:<15} best {' '.join(g.best.actuators):<16} κ = {g.best.kappa:.6g}  "
              f"({seconds:.3f} s, {g.n_sets:,} sets)")
    return files


if __name__ == "__main__":
    run(sys.argv[1] if len(sys.argv) > 1 else None)
