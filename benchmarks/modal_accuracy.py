"""Accuracy and cost of the eigen-solution over the whole computed spectrum (cmsoc.modal).

For each model: the time of ``modal_analysis`` (best of 3), which route gave how many modes, and the
largest relative error in ω² of the elastic modes against a reference:

* ``free54``: the 54-DOF free 3-D frame of tests/test_real_structures.py (6 rigid modes, ω² from 5e1
  to 7e11), against 40-digit arithmetic (mpmath) — the old single shift-inverted solve is shown too;
* the shipped models and the tied, massless portal frame, against scipy's dense solvers on the same
  matrices (the shift-inverted problem for the lower half, the direct one for the upper half: each is
  accurate there).

Run:  python benchmarks/modal_accuracy.py
"""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import scipy.linalg as la

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "tests"))

from cmsoc.config import load_study, study_from_dict  # noqa: E402
from cmsoc.modal import Condensation as _Condensed, _shift, modal_analysis  # noqa: E402
from cmsoc.threads import single_threaded_blas  # noqa: E402
from timing import best_of  # noqa: E402




def scipy_reference(model, count):
    """ω² of the condensed problem: shift-inverted for the lower half, direct for the upper half."""
    c = _Condensed(model)
    sigma = _shift(c.K, c.M)
    p = c.K.shape[0]
    low = np.sort(sigma + 1.0 / la.eigh(c.M, c.K - sigma * c.M, eigvals_only=True, subset_by_index=[p - count, p - 1]))
    high = la.eigh(c.K, c.M, eigvals_only=True, subset_by_index=[0, count - 1])
    half = count // 2
    return np.concatenate([low[:half], high[half:]])


def report(name, model, count, ref=None, old=None):
    t, m = best_of(lambda: modal_analysis(model, count), 3)
    w2 = m.omega ** 2
    ref = scipy_reference(model, count) if ref is None else ref
    el = slice(m.n_rigid, count)
    err = np.max(np.abs(w2[el] - ref[el]) / ref[el])
    line = (f"{name:<12} {model.n_dof:>6} {count:>6} {m.n_rigid:>5} {m.route.count('direct'):>7} "
            f"{t * 1e3:>9.1f} {err:>10.1e}")
    if old is not None:
        line += f"   (one shift-inverted solve: {np.max(np.abs(old[el] - ref[el]) / ref[el]):.1e})"
    print(line)


def main():
    single_threaded_blas()
    print("model          DOFs  modes rigid  direct   time [ms]  max err ω²")
    from test_real_structures import free_frame3d, reference_eigenvalues
    study = study_from_dict(free_frame3d(), "free54.toml")
    K, M = study.model.stiffness.toarray(), study.model.mass.toarray()
    ref = reference_eigenvalues(K, M)
    ratio = np.diag(K) / np.diag(M)
    sigma = -1e-4 * ratio[ratio > 0].min()
    old = np.sort(sigma + 1.0 / la.eigh(M, K - sigma * M, eigvals_only=True))
    report("free54", study.model, 54, ref, old)
    for name, path, count in (("frame", "configs/frame.toml", 114), ("frame", "configs/frame.toml", 20),
                              ("mast", "configs/mast.toml", 30), ("mast", "configs/mast.toml", 300),
                              ("portal", "tests/data/real/portal_frame2d.toml", 7)):
        report(name, load_study(ROOT / path).model, count)


if __name__ == "__main__":
    main()
