"""cmsoc.select against python-sensors' QR: sensor placement on mode-shape bases of the shipped models.

Run: PYTHONPATH=src python benchmarks/select_vs_qr.py [--modes 8] [--k 8,10,12,16] [--time-limit 60]
     [--rows 300]

Bases (rows: sensor DOFs, columns: the first ``--modes`` mass-normalised mode shapes):

* frame — configs/frame.toml, every translation DOF (76);
* mast  — configs/mast.toml, ``--rows`` of its 543 translation DOFs, equally spaced in DOF order
  (node by node), and all 543;
* beam  — configs/beam.toml is analytic (no DOFs): its mode shapes √2 sin(jπx) at ``--rows``
  interior points.

For each k it prints log det(B_SᵀB_S) of python-sensors' ``QR`` (its first k sensors; QR pivoting
by scipy when python-sensors is not installed — the same algorithm, said in the header), the
certified log det of ``cmsoc.select`` with its status, gap, nodes and wall time, and QR's shortfall
Δ = certified − QR in nats (both by one slogdet): the least-squares error ellipsoid of the modal coordinates is
exp(Δ/2) times larger in volume with QR's sensors, exp(Δ/(2n)) times per mode (geometric mean).
For k = n it also runs objective "kappa" (the placement search's branch and bound, the same set).
Times are wall-clock on a possibly shared machine: upper bounds.
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import cmsoc
from cmsoc.analysis import analysis

ROOT = Path(__file__).resolve().parents[1]


def qr_ranking():
    """python-sensors' QR optimiser's ranking function, or scipy's QR pivoting (its algorithm)."""
    try:
        from pysensors.optimizers import QR
        return "python-sensors QR", lambda B: QR().fit(B).get_sensors()
    except ImportError:
        from scipy.linalg import qr
        return "QR pivoting (scipy; python-sensors not installed)", lambda B: qr(B.T, pivoting=True)[2]


def translations(study, modes: int, rows: int | None):
    labels = study.model.dof_labels
    tr = np.array([i for i, lab in enumerate(labels) if lab.rsplit(".", 1)[-1] in ("ux", "uy", "uz")])
    if rows is not None and rows < len(tr):
        tr = tr[np.round(np.linspace(0, len(tr) - 1, rows)).astype(int)]
    return analysis(study).modes_upto(modes).shapes[tr, :modes]


def bases(modes: int, rows: int):
    frame = cmsoc.load_study(ROOT / "configs" / "frame.toml")
    mast = cmsoc.load_study(ROOT / "configs" / "mast.toml")
    x = np.linspace(0, 1, rows + 2)[1:-1]
    return {f"frame, {modes} modes, every translation": translations(frame, modes, None),
            f"mast, {modes} modes, {rows} translations": translations(mast, modes, rows),
            f"mast, {modes} modes, every translation": translations(mast, modes, None),
            f"beam, {modes} modes, {rows} points": np.sqrt(2) * np.sin(np.pi * np.outer(x, np.arange(1, modes + 1)))}


def logdet(B, S):
    return float(np.linalg.slogdet(B[list(S)].T @ B[list(S)])[1])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--modes", type=int, default=8)
    ap.add_argument("--k", default="8,10,12,16")
    ap.add_argument("--time-limit", type=float, default=60.0)
    ap.add_argument("--rows", type=int, default=300)
    args = ap.parse_args(argv)
    name, rank = qr_ranking()
    print(f"log det(B_SᵀB_S) [nats]: {name} against cmsoc.select (time limit {args.time_limit:g} s)")
    for title, B in bases(args.modes, args.rows).items():
        n = B.shape[1]
        ranking = rank(B)
        print(f"\n{title}: {B.shape[0]} × {n}")
        print(f"{'k':>4} {'QR':>10} {'certified':>10} {'Δ nats':>8} {'per mode':>9}  {'status':<15} {'gap':>8}"
              f" {'nodes':>7} {'time s':>7}")
        for k in (int(v) for v in args.k.split(",")):
            if not n <= k <= len(B):
                continue
            t = time.perf_counter()
            s = cmsoc.select(B, k, time_limit=args.time_limit)
            wall = time.perf_counter() - t
            q = logdet(B, ranking[:k])
            d = logdet(B, s.indices) - q             # the same slogdet for both sets (0 for the same set)
            print(f"{k:4d} {q:10.4f} {s.value:10.4f} {d:8.4f} {np.exp(d / (2 * n)):9.4f}  {s.status:<15}"
                  f" {s.gap:8.2g} {s.nodes:7d} {wall:7.2f}")
        t = time.perf_counter()
        kap = cmsoc.select(B, n, objective="kappa", time_limit=args.time_limit)
        wall = time.perf_counter() - t
        same = "the same set" if kap.indices == cmsoc.select(B, n).indices else "another set"
        print(f"   k = n by objective 'kappa' (the search's branch and bound): {kap.status}, {kap.nodes} nodes,"
              f" {wall:.2f} s, {same}, log det {-2 * np.log(kap.value):.4f}")


if __name__ == "__main__":
    main()
