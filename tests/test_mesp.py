"""Maximum-entropy sampling engine (cmsoc.engine.solve_mesp): exact against brute force, valid bounds,
the literature's n = 63 instance."""

from __future__ import annotations

import itertools
import json
import math

import numpy as np
import pytest

from cmsoc.engine import MespResult, log_det, solve_mesp
from cmsoc.engine.bounds import DDFact, Linx, ascend, gamma_s, project_capped_simplex
from helpers import shared_data


def _psd(rng, n, rank=None, scale=1.0):
    r = n if rank is None else rank
    G = rng.standard_normal((n, r)) * rng.uniform(0.3, 3.0, size=r)
    return scale * (G @ G.T)


def _brute(C, s, R=(), E=()):
    free = [i for i in range(C.shape[0]) if i not in R and i not in E]
    best, bestS = -math.inf, None
    for T in itertools.combinations(free, s - len(R)):
        v = log_det(C, list(R) + list(T))
        if bestS is None or v > best:
            best, bestS = v, tuple(sorted(list(R) + list(T)))
    return best, bestS


def _same(a, b, tol=1e-8):
    return (a == b == -math.inf) or abs(a - b) <= tol * (1 + abs(b))


def test_brute_force_scales_small():
    rng = np.random.default_rng(15)
    C = _psd(rng, 8, rank=5)
    bf, _ = _brute(C, 3)
    for scale in (1e-12, 1e12):
        r = solve_mesp(scale * C, 3, exhaustive_limit=0)
        assert _same(r.value, bf + 3 * math.log(scale)), (scale, r.value)


def test_brute_force_agreement_full_rank():
    rng = np.random.default_rng(11)
    for _ in range(4):
        n = int(rng.integers(7, 11))
        s = int(rng.integers(2, n - 1))
        C = _psd(rng, n)
        r = solve_mesp(C, s, exhaustive_limit=0)
        bf, _ = _brute(C, s)
        assert r.status == "proven_optimal"
        assert _same(r.value, bf), (n, s, r.value, bf)
        assert len(r.indices) == s and list(r.indices) == sorted(r.indices)
        assert r.value == log_det(C, r.indices)
        assert r.bound >= bf - 1e-9 and r.gap == 0.0


def test_brute_force_agreement_rank_deficient_and_fixings():
    rng = np.random.default_rng(12)
    for k in range(5):
        n = int(rng.integers(7, 11))
        rank = int(rng.integers(2, n))
        s = int(rng.integers(2, n - 1))
        C = _psd(rng, n, rank)
        idx = rng.permutation(n)
        R = tuple(int(i) for i in idx[: int(rng.integers(0, min(2, s) + 1))])
        E = tuple(int(i) for i in idx[len(R): len(R) + int(rng.integers(0, 3))])
        if n - len(E) < s:
            E = ()
        r = solve_mesp(C, s, require=R, exclude=E, exhaustive_limit=0)
        bf, _ = _brute(C, s, R, E)
        assert _same(r.value, bf), (n, rank, s, R, E, r.value, bf)
        assert set(R) <= set(r.indices) and not set(E) & set(r.indices)
        if s > rank:
            assert r.value == -math.inf
        if math.isfinite(bf):                 # a singular set is never chosen over a finite one
            assert math.isfinite(r.value)


@pytest.mark.slow
def test_brute_force_n14_and_scales():
    rng = np.random.default_rng(13)
    C = _psd(rng, 14)
    r = solve_mesp(C, 5, exhaustive_limit=0)
    assert _same(r.value, _brute(C, 5)[0])
    C = _psd(rng, 9, rank=6)
    bf, _ = _brute(C, 4)
    for scale in (1e-12, 1e12):      # (1e±12 on a rank-6 matrix: tiny and huge scales, singular sets)
        r = solve_mesp(scale * C, 4, exhaustive_limit=0)
        assert _same(r.value, bf + 4 * math.log(scale)), (scale, r.value)


def test_rank_deficient_every_set_singular_and_exhaustive_route():
    rng = np.random.default_rng(14)
    C = _psd(rng, 9, rank=3)
    r = solve_mesp(C, 5, exhaustive_limit=0)
    assert r.value == -math.inf and r.status == "proven_optimal"
    r = solve_mesp(C, 3)                      # small space: enumerated
    assert r.status == "exhaustive" and _same(r.value, _brute(C, 3)[0])
    assert isinstance(r, MespResult)


def test_bad_inputs():
    C = np.eye(4)
    with pytest.raises(ValueError):
        solve_mesp(C, 5)
    with pytest.raises(ValueError):
        solve_mesp(C, 2, require=[0], exclude=[0])
    with pytest.raises(ValueError):
        solve_mesp(C, 1, require=[0, 1])
    with pytest.raises(ValueError):
        solve_mesp(np.ones((3, 4)), 1)


def test_root_and_node_bounds_valid():
    """Every bound the engine reports at a node (root or a random require/exclude node) is ≥ the true
    optimum of that node."""
    rng = np.random.default_rng(21)
    checked = 0
    for k in range(3):
        n = int(rng.integers(8, 11))
        s = int(rng.integers(2, n - 2))
        C = _psd(rng, n, None if k % 2 else int(rng.integers(s, n)))
        idx = rng.permutation(n)
        nr = int(rng.integers(0, 2)) if k > 1 else 0
        R = tuple(int(i) for i in idx[:nr])
        E = tuple(int(i) for i in idx[nr: nr + int(rng.integers(0, 3))]) if k > 1 else ()
        r = solve_mesp(C, s, require=R, exclude=E, exhaustive_limit=0, node_limit=1)
        bf, _ = _brute(C, s, R, E)
        for name, b in r.root_bounds.items():
            assert b >= bf - 1e-8, (name, b, bf)
            checked += 1
        assert r.bound >= bf - 1e-8
    assert checked >= 5


def test_certificates_valid_at_any_iterate_with_fixing():
    """The dual certificate is valid at an arbitrary (not optimised) x, and so are its fixing bounds."""
    rng = np.random.default_rng(22)
    for k in range(6):
        n = int(rng.integers(6, 9))
        s = int(rng.integers(2, n - 1))
        C = _psd(rng, n)
        vals = {S: log_det(C, S) for S in itertools.combinations(range(n), s)}
        opt = max(vals.values())
        x = project_capped_simplex(rng.uniform(-1, 2, n), s)
        Ci = np.linalg.inv(C)
        ld = np.linalg.slogdet(C)[1]
        for name, b, off, comp in (("ddfact", DDFact(C, s, 0.0), 0.0, False),
                                   ("linx", Linx(C, s, 0.0, float(rng.uniform(0.2, 5))), 0.0, False),
                                   ("comp", DDFact(Ci, n - s, 0.0), ld, True)):
            xx = project_capped_simplex(1 - x, n - s) if comp else x
            _, _, ub, ub0, ub1 = b.evaluate(xx)
            assert ub + off >= opt - 1e-9, (name, ub + off, opt)
            for i in range(n):
                with_i = max(v for S, v in vals.items() if i in S)
                without_i = max(v for S, v in vals.items() if i not in S)
                lo, hi = (ub1[i], ub0[i]) if comp else (ub0[i], ub1[i])   # comp: y_i = 1 − x_i
                assert lo + off >= without_i - 1e-9, (name, i)
                assert hi + off >= with_i - 1e-9, (name, i)
            # ascent keeps a valid bound too
            u = ascend(b, xx, iters=30)[0]
            assert u + off >= opt - 1e-9


def test_gamma_s_at_integral_point_is_logdet():
    rng = np.random.default_rng(23)
    C = _psd(rng, 8)
    b = DDFact(C, 4, 0.0)
    S = [0, 2, 5, 7]
    x = np.zeros(8)
    x[S] = 1
    lam = np.linalg.eigvalsh(C[np.ix_(S, S)])[::-1]
    assert abs(b.evaluate(x)[0] - log_det(C, S)) < 1e-9
    assert abs(gamma_s(lam, 4)[0] - log_det(C, S)) < 1e-9


@pytest.mark.slow
def test_data63_small_s_reach_best_known():
    import scipy.io

    path = shared_data("mesp", "data63.mat")
    d = scipy.io.loadmat(str(path))
    C, lb = d["C"], d["lblist"].ravel()
    pub = json.loads(shared_data("mesp", "published.json").read_text())["instances"]["63"]
    for s in (2, 3, 4):
        r = solve_mesp(C, s, time_limit=5)
        assert r.status in ("exhaustive", "proven_optimal")
        assert abs(r.value - lb[s - 1]) < 1e-6, (s, r.value, lb[s - 1])
        assert abs(pub[str(s)]["lb"] - lb[s - 1]) < 1e-9
        if r.root_bounds:                     # our root bound is no weaker than the published one
            assert min(r.root_bounds.values()) <= pub[str(s)]["root_ub"] + 1e-4


@pytest.mark.slow
def test_data63_s5_to_7_proven_and_s10_beats_best_known():
    """The published best-known value at s = 10 is not optimal: the proven optimum is 0.0047 nats higher."""
    import scipy.io

    d = scipy.io.loadmat(str(shared_data("mesp", "data63.mat")))
    C, lb = d["C"], d["lblist"].ravel()
    for s in (5, 6, 7):
        r = solve_mesp(C, s, time_limit=30)
        assert r.status == "proven_optimal" and abs(r.value - lb[s - 1]) < 1e-6
    r = solve_mesp(C, 10, time_limit=60)
    assert r.status == "proven_optimal"
    assert r.value > -18.3032657 + 4e-3
    assert abs(np.linalg.slogdet(C[np.ix_(r.indices, r.indices)])[1] - r.value) < 1e-9


def test_select_with_the_entropy_objective_is_the_engine():
    """cmsoc.select(C, s, objective="entropy"): the certified MESP engine behind the public API, against a
    brute force over every subset; bad covariances are refused naming the argument."""
    import itertools

    import cmsoc
    from cmsoc.errors import InputError

    rng = np.random.default_rng(3)
    F = rng.normal(size=(12, 5))
    C = F @ F.T + 0.1 * np.eye(12)
    best = max(itertools.combinations(range(12), 4), key=lambda S: np.linalg.slogdet(C[np.ix_(S, S)])[1])
    for method in ("auto", "exhaustive", "branch_and_bound"):
        s = cmsoc.select(C, 4, objective="entropy", method=method)
        assert s.proven and s.indices == best and s.objective == "entropy"
        assert s.value == pytest.approx(np.linalg.slogdet(C[np.ix_(best, best)])[1], abs=1e-9)
    t = cmsoc.select(C, 4, objective="entropy", require=[0], exclude=[best[0]] if best[0] != 0 else [1])
    assert 0 in t.indices and t.proven
    for bad, field in ((C[:, :5], "basis"), (C + np.triu(np.ones((12, 12)), 1), "basis"), (-C, "basis")):
        with pytest.raises(InputError) as e:
            cmsoc.select(bad, 3, objective="entropy")
        assert e.value.field == field
    with pytest.raises(InputError) as e:
        cmsoc.select(C, 13, objective="entropy")
    assert e.value.field == "k"
