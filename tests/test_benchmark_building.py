"""The Ohtori et al. (2004) 20-storey benchmark building (../shared/data/benchmarks/ohtori20: dense M and
K as text, 296 DOFs, from the OpenSeesPy port siwalan/BenchmarkControlProblems @a8dc39c), loaded through
cmsoc with ``format = "text"``: its periods against an independent dense solution, its DOF layout, and
the certified placement search of studies/benchmark_building.py (20 inter-storey actuators, n_m = n_a = 4)
by both certified routes.

On the dense reference.  No DOF of these matrices is massless: every rotation carries a rotary inertia
of 1.8e-7 of the floor mass, so cmsoc condenses nothing (``n_condensed == 0``) and the like-for-like
dense check is the full 296-DOF problem — no condensation.  It must be solved shift-inverted,
``eigh(M, K)`` (K is positive definite: the frame is supported): the textbook ``eigh(K, M)`` goes through
the Cholesky factor of M, whose diagonal spans 6e7, with ω² spanning 1e11, and is 3e-6 off in ω1²
(its own eigenvector's Rayleigh quotient, in extended precision, agrees with cmsoc to 1e-14).  The
rotations' inertia is negligible: condensing them as if massless moves the first six periods by less
than 2e-9, which the second check shows on the well-conditioned condensed problem.
"""

import importlib
import math

import numpy as np
import pytest
import scipy.linalg as sl

from helpers import ROOT, shared_data
from cmsoc.analysis import analysis

T1_PRINTED = "3.7954"          # s, the dense solution quoted for these matrices (5 digits)


@pytest.fixture(scope="module")
def bench():
    """The study module (studies/benchmark_building.py) and the data folder."""
    import sys

    mass = shared_data("benchmarks", "ohtori20", "PyM.txt")
    shared_data("benchmarks", "ohtori20", "PyK.txt")
    sys.path.insert(0, str(ROOT / "studies"))
    try:
        module = importlib.import_module("benchmark_building")
    finally:
        sys.path.remove(str(ROOT / "studies"))
    return module, mass.parent


@pytest.fixture(scope="module")
def matrices(bench):
    _, data = bench
    return np.loadtxt(data / "PyM.txt"), np.loadtxt(data / "PyK.txt")


@pytest.fixture(scope="module")
def study(bench):
    import cmsoc

    _, data = bench
    return cmsoc.study_from_dict({"model": {"type": "matrices", "format": "text",
                                            "mass": str((data / "PyM.txt").resolve()),
                                            "stiffness": str((data / "PyK.txt").resolve())},
                                  "modes": {"count": 6}})


def test_first_period(study):
    assert study.model.n_dof == 296
    T1 = 2 * math.pi / analysis(study).modes.omega[0]
    assert f"{T1:.5g}" == T1_PRINTED
    assert analysis(study).modes.n_condensed == 0 and analysis(study).modes.n_rigid == 0


def test_six_periods_against_dense_eigh(study, matrices):
    M, K = matrices
    np.testing.assert_array_equal(study.model.mass.toarray(), M)
    np.testing.assert_array_equal(study.model.stiffness.toarray(), K)
    T = 2 * np.pi / analysis(study).modes.omega[:6]
    mu = sl.eigh(M, K, eigvals_only=True)[::-1][:6]          # 1/ω², largest first: the low modes, accurate
    np.testing.assert_allclose(T, 2 * np.pi * np.sqrt(mu), rtol=1e-8)
    # the rotations condensed as if massless (the well-conditioned problem a plain eigh solves): the
    # rotary inertia moves no period by 1e-8
    rot = np.diag(M) < 1e-6 * np.diag(M).max()
    assert rot.sum() == 138                                  # one rz per node, nothing else that light
    m = ~rot
    Kc = K[np.ix_(m, m)] - K[np.ix_(m, rot)] @ np.linalg.solve(K[np.ix_(rot, rot)], K[np.ix_(rot, m)])
    w2 = sl.eigh(Kc, M[np.ix_(m, m)], eigvals_only=True)[:6]
    np.testing.assert_allclose(T, 2 * np.pi / np.sqrt(w2), rtol=1e-8)


def test_dof_layout(bench, study, matrices):
    """Storey k's floor translation is DOF 6 + 3(k-1): the frame's lumped floor masses (half the
    benchmark's: 2.8166e5 kg at storey 1, 2.7582e5 kg above, 2.9188e5 kg at the roof) sit there and
    nowhere else, and the first mode is the sway of these DOFs."""
    module, _ = bench
    M, _ = matrices
    d = np.diag(M)
    floors = np.array([module.floor_dof(k) for k in range(1, 21)])
    np.testing.assert_array_equal(floors, 6 + 3 * np.arange(20))
    np.testing.assert_allclose(d[floors], [281660.0] + [275820.0] * 18 + [291880.0], rtol=1e-12)
    others = np.delete(d, floors)
    assert others.max() < 0.25 * d[floors].min()             # the single-node ux/uy masses are ≤ 5.8e4 kg
    assert not np.any(M - np.diag(d))                        # lumped
    phi = analysis(study).modes.shapes[:, 0]
    sway = phi[floors]
    assert np.all(np.diff(sway) > 0)                          # monotone from storey 1 to the roof
    assert d[floors] @ sway ** 2 > 0.99                       # 99.9 % of mode 1's (unit) mass is floor sway
    acts = module.storey_actuators()
    assert list(acts) == [f"S{k}" for k in range(1, 21)]
    assert acts["S1"] == {"vector": {"6": 1.0}}
    assert acts["S20"] == {"vector": {"63": 1.0, "60": -1.0}}


@pytest.mark.slow
def test_certified_search_routes_agree(bench):
    """C(20, 4) = 4845 sets, min κ: exhaustive (every set) and branch and bound (proven) give the same best
    set and κ."""
    module, data = bench
    found = {}
    for method in ("exhaustive", "branch_and_bound"):
        result, _ = module.search(module.build_study(data, method))
        (g,) = result.groups
        assert (g.n_modes, g.n_actuators, g.n_sets) == (4, 4, 4845)
        assert g.objective == "kappa"
        assert g.status == {"exhaustive": "exhaustive", "branch_and_bound": "proven_optimal"}[method]
        found[method] = g.best
    ex, bb = found["exhaustive"], found["branch_and_bound"]
    assert ex.actuators == bb.actuators
    assert bb.kappa == pytest.approx(ex.kappa, rel=1e-12)
    assert ex.actuators[0] == "S1"                            # the ground storey is always in the best set


@pytest.mark.slow
def test_study_writes_its_report(bench, tmp_path, capsys):
    module, _ = bench
    files = module.run(tmp_path / "benchmark_building")
    assert {p.name for p in files} >= {"report.md", "report.html"}
    md = (tmp_path / "benchmark_building" / "report.md").read_text(encoding="utf-8")
    assert f"| 1 | {T1_PRINTED} |" in md and "proven_optimal" in md and "| exhaustive | exhaustive |" in md
    out = capsys.readouterr().out
    assert out.startswith(f"periods [s]: {T1_PRINTED} ")


def test_study_without_the_data_says_so(monkeypatch, tmp_path, capsys):
    monkeypatch.syspath_prepend(str(ROOT / "studies"))
    module = importlib.import_module("benchmark_building")
    monkeypatch.setattr(module, "DATA", tmp_path / "absent")
    assert module.run(tmp_path / "out") is None
    assert "not present" in capsys.readouterr().out
    assert not (tmp_path / "out").exists()
