"""Models from other programs: how long reading and building them takes, and how close their modes come
to the other program's own.

* every Nastran deck in ../shared/data/nastran (built here from the bulk data) against its f06 REAL
  EIGENVALUES table (7 printed digits), and the shipped configs/nastran_truss.bdf;
* pyyeti's NX Nastran Craig–Bampton system (nas2cam_extseout, 54 DOFs, free-free) from its OP4 at full
  precision and as a 10-digit DMIG punch: rigid modes and their tolerance, elastic ω² against the f06;
* the Ohtori et al. (2004) 20-storey benchmark building (dense text, 296 DOFs): T1 and the first six
  periods against a dense shift-inverted solution of the same matrices;
* ANSYS' shipped file.full (ansys-mapdl-reader's example) against the frequencies its README prints.

Columns: build [s] (read + assemble, best of 3), modes [s] (modal_analysis, best of 3), n rigid, the
largest |ω²| of a rigid mode against its tolerance, worst relative ω² difference of the elastic modes.
What is missing (../shared, pyyeti, ansys-mapdl-reader) is skipped with a line saying so.

Run:  python benchmarks/import_models.py
"""

from __future__ import annotations

import sys
import tempfile
from pathlib import Path

import numpy as np
import scipy.linalg as la

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
SHARED = ROOT.parent / "shared" / "data"

import cmsoc  # noqa: E402
from cmsoc.model.f06 import compare_modes, read_real_eigenvalues  # noqa: E402
from cmsoc.threads import single_threaded_blas  # noqa: E402
from timing import best_of  # noqa: E402

DECKS = {"beam_modes": ("beam_modes.dat", "beam_modes.f06"), "pt145": ("pt145.bdf", "pt145.f06"),
         "bah_wing": ("bah_plane.bdf", "bah_plane.f06"), "ha144d": ("ha144ds_fixed.bdf", "ha144ds.f06"),
         "ha144d_antisym": ("ha144da_fixed.bdf", "ha144da.f06"), "pyyeti_full": ("full.dat", "full.out"),
         "fmondsp_glider": ("fmondsp.dat", "fmondsp.f06")}


def row(name, tables, count, f06=None, reference=None):
    build, study = best_of(lambda: cmsoc.study_from_dict(tables), 3)
    count = min(count, study.model.max_modes)
    t_modes, m = best_of(lambda: cmsoc.modal_analysis(study.model, count), 3)
    rigid = f"{np.abs(m.rigid_omega2).max():.1e} ≤ {m.rigid_tol:.1e}" if m.n_rigid else "-"
    if f06 is not None:
        w2 = m.omega ** 2
        w2[:m.n_rigid] = m.rigid_omega2
        worst = compare_modes(w2, read_real_eigenvalues(f06)).worst
        against = "f06"
    else:
        ref_w2 = reference(study.model, count)
        worst = float(np.abs(m.omega[m.n_rigid:] ** 2 / ref_w2[m.n_rigid:] - 1).max())
        against = "dense"
    print(f"{name:<26} {study.model.n_dof:>6} {count:>5} {build:>8.3f} {t_modes:>8.3f} {m.n_rigid:>3} "
          f"{rigid:>20} {worst:>9.1e} {against}")
    return study, m


def dense_inverse(model, count):
    """ω² by the shift-inverted dense problem M φ = μ K φ (K definite: a supported model)."""
    K, M = model.stiffness.toarray(), model.mass.toarray()
    mu = la.eigh(M, K, eigvals_only=True)[::-1][:count]
    return 1.0 / mu


def main() -> None:
    single_threaded_blas()
    print(f"{'model':<26} {'DOFs':>6} {'modes':>5} {'build':>8} {'modes':>8} {'rig':>3} "
          f"{'rigid |ω²| ≤ tol':>20} {'worst Δω²':>9} against")
    nastran = SHARED / "nastran"
    if not nastran.is_dir():
        print(f"(no {nastran}: the public Nastran decks are skipped)")
    for name, (bdf, f06) in DECKS.items():
        if (nastran / name / bdf).exists():
            row(name, {"model": {"type": "nastran", "bdf": str(nastran / name / bdf)}}, 40,
                f06=nastran / name / f06)
    row("nastran_truss (shipped)", {"model": {"type": "nastran", "bdf": str(ROOT / "configs" / "nastran_truss.bdf")}},
        12, reference=dense_inverse)
    try:
        import pyyeti
        from pyyeti.nastran import bulk, n2p, op2
        import pandas as pd
    except ImportError:
        print("(pyyeti not installed: the OP4 and punch routes are skipped)")
        pyyeti = None
    if pyyeti is not None:
        cb = Path(pyyeti.__file__).parent / "tests" / "nas2cam_extseout"
        row("nas2cam SE 0 (OP4)", {"model": {"type": "nastran", "bdf": str(cb / "inboard.blk"),
                                             "matrices": str(cb / "nas2cam.op4")}}, 30, f06=cb / "assemble.out")
        nas = op2.rdnas2cam(str(cb / "nas2cam"))
        uset = nas["uset"][0]
        dof = uset.index.to_frame().values[n2p.mksetpv(uset, "g", "a"), :2]
        idx = pd.MultiIndex.from_arrays([dof[:, 0], dof[:, 1]])
        with tempfile.TemporaryDirectory() as tmp:
            punch = Path(tmp) / "system.pch"
            with open(punch, "w") as fh:
                bulk.wtdmig(fh, {"MAA": pd.DataFrame(nas["maa"][0], idx, idx),
                                 "KAA": pd.DataFrame(nas["kaa"][0], idx, idx)})
            row("nas2cam SE 0 (10-digit DMIG)", {"model": {"type": "matrices", "format": "nastran_dmig",
                                                          "mass": str(punch), "stiffness": str(punch)}},
                30, f06=cb / "assemble.out")
    ohtori = SHARED / "benchmarks" / "ohtori20"
    if ohtori.is_dir():
        study, m = row("Ohtori 20-storey (text)", {"model": {"type": "matrices", "format": "text",
                                                             "mass": str(ohtori / "PyM.txt"),
                                                             "stiffness": str(ohtori / "PyK.txt")}},
                       6, reference=dense_inverse)
        print(f"  periods [s]: {', '.join(f'{2 * np.pi / w:.5g}' for w in m.omega[:6])}  (T1 = 3.7954 s in the issue)")
    else:
        print(f"(no {ohtori}: the Ohtori building is skipped)")
    try:
        from ansys.mapdl.reader import examples
    except ImportError:
        print("(ansys-mapdl-reader not installed: the .full route is skipped)")
        return
    full = Path(examples.__file__).parent / "file.full"
    study, m = row("ANSYS file.full", {"model": {"type": "ansys", "full": str(full)}}, 4,
                   reference=lambda model, n: (2 * np.pi * np.array([1283.200, 1283.200, 5781.975, 6919.399])) ** 2)
    print("  (the reference is the package README's printed frequencies, 7 digits: ~1e-6 is its resolution)")


if __name__ == "__main__":
    main()
