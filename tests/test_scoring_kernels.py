"""Prefix-cofactor kernel (Scorer.prefix_minors) and the prefix enumeration
(exhaustive(method="prefix")) against per-set references: numpy.linalg.det per
set, and the chunked per-set path exhaustive(method="sets"), on random problems
with degenerate candidates (zero, duplicated, opposite, scaled columns) and ties."""

from itertools import combinations
from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cmsoc.placement.candidates import canonical
from cmsoc.placement.enumerate import EnumerationOptions, exhaustive, pareto_mask
from cmsoc.placement.tally import Tally
from cmsoc.placement.scoring import Scorer, rounding_bound

from helpers import damage_row


def _problem(seed, n, n_m, damage=()):
    """Random participations; ``damage`` (kind, i, j) rows made degenerate by :func:`helpers.damage_row`."""
    rng = np.random.default_rng(seed)
    b = rng.standard_normal((n, n_m))
    for kind, i, j in damage:
        damage_row(b, kind, i % n, j % n, rng=rng)
    return b


damage = st.lists(st.tuples(st.sampled_from(["zero", "dup", "opp", "triple", "int"]),
                            st.integers(0, 99), st.integers(0, 99)), max_size=5)


@given(st.integers(1, 6), st.integers(0, 2), st.integers(0, 2**32 - 1), damage)
@settings(max_examples=15, deadline=None)
def test_prefix_minors_equal_per_set_determinants(n_a, extra, seed, dmg):
    n_m, n = n_a + extra, n_a + 4
    b = _problem(seed, n, n_m, dmg)
    sc = Scorer(b, n_a)
    for p in combinations(range(n - 1), n_a - 1):
        start = p[-1] + 1 if p else 0
        M = sc.prefix_minors(np.array([p], np.int64).reshape(1, n_a - 1), start)[:, 0]   # (W, L)
        for l in range(start, n):
            B = b[list(p) + [l]].T                                      # n_m × n_a
            ref = [np.linalg.det(B[k:k + n_a]) for k in range(extra + 1)]
            scale = np.prod(np.linalg.norm(B, axis=0))
            np.testing.assert_allclose(M[:, l - start], ref, rtol=0, atol=rounding_bound(n_a) * scale + 1e-300)


def _same(t1: Tally, t2: Tally):
    assert (t1.n_evaluated, t1.n_degenerate, t1.n_mirrored) == (t2.n_evaluated, t2.n_degenerate, t2.n_mirrored)
    assert t1.degenerate_examples == t2.degenerate_examples
    for name in ("front", "top", "best_kappa"):
        a, b = getattr(t1, name), getattr(t2, name)
        assert (a is None) == (b is None), name
        if a is not None:
            np.testing.assert_array_equal(a.sets, b.sets, err_msg=name)
            np.testing.assert_array_equal(a.lam, b.lam, err_msg=name)         # bit for bit
            np.testing.assert_array_equal(a.kappa, b.kappa, err_msg=name)


SIZES = {1: 40, 2: 30, 3: 24, 4: 16, 5: 13, 6: 12}


@given(st.integers(1, 6), st.integers(0, 2), st.integers(0, 2**32 - 1), damage, st.integers(1, 12),
       st.booleans())
@pytest.mark.slow
@settings(max_examples=25, deadline=None)
def test_prefix_enumeration_equals_sets_path(n_a, extra, seed, dmg, top_k, mirrored):
    """Same counts, degenerate examples, front, top-K and best κ as the per-set chunked path."""
    b = _problem(seed, SIZES[n_a], n_a + extra, dmg)
    mirror = None
    if mirrored:                                  # pairs (i, n−1−i) mirror each other, the middle one itself
        n = len(b)
        mirror = n - 1 - np.arange(n)
    sc = Scorer(b, n_a)
    old = exhaustive(sc, Tally(top_k=top_k), EnumerationOptions(chunk=97, method="sets"), mirror=mirror)
    new = exhaustive(sc, Tally(top_k=top_k), EnumerationOptions(method="prefix"), mirror=mirror)
    _same(old, new)


@given(st.integers(1, 4), st.integers(0, 2), st.integers(0, 2**32 - 1), damage, st.integers(1, 30))
@settings(max_examples=20, deadline=None)
def test_prefix_enumeration_against_brute_force(n_a, extra, seed, dmg, top_k):
    """Top-K = the first K of all usable sets sorted by (score, set); front = Pareto front of all usable
    sets with ties going to the lexicographically smallest; best κ likewise (every set scored by
    Scorer.__call__)."""
    b = _problem(seed, SIZES[n_a], n_a + extra, dmg)
    sc = Scorer(b, n_a)
    sets = np.array(list(combinations(range(len(b)), n_a)))
    s = sc(sets)
    ok = ~s.degenerate
    t = exhaustive(sc, Tally(top_k=top_k), EnumerationOptions(workers=2, chunk=50))
    assert t.n_evaluated == comb(len(b), n_a) and t.n_degenerate == int((~ok).sum())
    assert t.degenerate_examples == [tuple(r) for r in sets[~ok][:20]]
    score = s.score[ok]
    order = np.lexsort(tuple(sets[ok][:, ::-1].T) + (score,))[:top_k]
    np.testing.assert_array_equal(t.top.sets, sets[ok][order])
    with np.errstate(divide="ignore"):
        x, y = np.abs(np.log(s.lam[ok])), np.log(s.kappa[ok])
    np.testing.assert_array_equal(t.front.sets, sets[ok][pareto_mask(x, y)])
    j = int(np.argmin(s.kappa[ok]))
    np.testing.assert_array_equal(t.best_kappa.sets[0], sets[ok][j])


def test_ties_at_the_top_k_boundary_go_to_the_smallest_sets():
    """Duplicated candidates give exactly tied scores; the top-K cut keeps the lexicographically
    first of them, whatever the chunking (argpartition alone would not)."""
    base = np.random.default_rng(3).standard_normal((4, 3))
    b = np.repeat(base, 6, axis=0)                       # 24 candidates, each value 6 times
    sc = Scorer(b, 2)
    results = [exhaustive(sc, Tally(top_k=k), EnumerationOptions(chunk=c, method=m))
               for k in (5, 40) for c in (7, 1 << 20) for m in ("sets", "prefix")]
    for k in (0, 4):
        for r in results[k + 1:k + 4]:
            _same(results[k], r)
    sets = np.array(list(combinations(range(24), 2)))
    s = sc(sets)
    ok = ~s.degenerate
    order = np.lexsort(tuple(sets[ok][:, ::-1].T) + (s.score[ok],))
    np.testing.assert_array_equal(results[0].top.sets, sets[ok][order[:5]])


@pytest.mark.parametrize("side", [1 - 1e-9, 1 - 1e-14, 1.0, 1 + 1e-14, 1 + 1e-9])
def test_relative_minor_at_the_tolerance(side):
    """A set whose relative minor is within rounding of rtol is classified as the per-set path does."""
    rtol = 1e-10
    b = np.array([[1.0, 0.0, 0.3], [1.0, rtol * side * np.sqrt(2) * 1.0, 0.2], [0.3, 0.9, 0.1],
                  [0.5, -0.4, 0.8]])
    b[1, 1] = rtol * side * np.linalg.norm(b[0]) * np.linalg.norm(b[1])   # det of rows 0,1 (modes 1-2)
    sc = Scorer(b, 2, rtol=rtol)
    _same(exhaustive(sc, Tally(top_k=3), EnumerationOptions(method="sets")),
          exhaustive(sc, Tally(top_k=3), EnumerationOptions(method="prefix")))


def test_results_do_not_depend_on_workers_or_block_size():
    b = _problem(11, 40, 5, [("dup", 3, 4), ("zero", 7, 0), ("opp", 9, 10)])
    sc = Scorer(b, 3)
    ref = exhaustive(sc, Tally(top_k=10), EnumerationOptions(workers=1))
    for workers, chunk in ((2, 1 << 20), (2, 300), (1, 37)):
        t = exhaustive(sc, Tally(top_k=10), EnumerationOptions(workers=workers, chunk=chunk))
        _same(ref, t)
        np.testing.assert_array_equal(t.sample.sets, ref.sample.sets) if chunk == 1 << 20 else None


def test_sample_is_a_sample_of_usable_sets():
    b = _problem(5, 60, 4)
    sc = Scorer(b, 3)
    t = exhaustive(sc, Tally(top_k=5, sample_size=2000))
    s = t.sample
    assert len(s.sets) == 2000
    assert not s.degenerate.any() and np.all(np.diff(s.sets, axis=1) > 0)
    assert len(np.unique(s.sets, axis=0)) == 2000                      # without replacement
    np.testing.assert_array_equal(s.lam, sc(s.sets).lam)
    # roughly uniform over the enumeration: the first candidate of the sampled sets
    first = np.bincount(s.sets[:, 0], minlength=60)[:58]
    expect = np.array([comb(60 - 1 - i, 2) for i in range(58)], float)
    expect *= 2000 / expect.sum()
    assert np.abs(first[:10] - expect[:10]).max() < 5 * np.sqrt(expect[:10]).max()


def test_mirror_skipping_counts():
    b = _problem(2, 20, 4)
    mirror = 19 - np.arange(20)
    t = exhaustive(Scorer(b, 3), Tally(top_k=3), mirror=mirror)
    sets = np.array(list(combinations(range(20), 3)))
    assert t.n_mirrored == int((~canonical(sets, mirror)).sum())
    assert t.n_evaluated + t.n_mirrored == comb(20, 3)
