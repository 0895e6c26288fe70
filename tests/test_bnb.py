"""Branch and bound (cmsoc.placement.bnb) against exhaustive enumeration with the scorer."""

from itertools import combinations
from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cmsoc.placement.bnb import BnBOptions, branch_and_bound, qr_greedy, swap_descent
from cmsoc.placement.scoring import Scorer

from helpers import damage_row


def objective_values(scorer: Scorer, sets: np.ndarray, objective: str) -> np.ndarray:
    """The reference: κ of usable sets (as the tally's best κ) or the score; ∞ for degenerate sets."""
    s = scorer(sets)
    if objective == "score":
        return s.score
    return np.where(s.degenerate | ~np.isfinite(s.kappa), np.inf, s.kappa)


def reference(b, n_a, objective, require=(), exclude=()):
    """Best value and lexicographically first best set over every allowed set (None: no usable set)."""
    scorer = Scorer(b, n_a)
    sets = np.array([c for c in combinations(range(len(b)), n_a)
                     if set(require) <= set(c) and not set(exclude) & set(c)], dtype=np.int64).reshape(-1, n_a)
    if not len(sets):
        return np.inf, None, 0
    v = objective_values(scorer, sets, objective)
    j = int(np.argmin(v))
    return v[j], (tuple(int(x) for x in sets[j]) if np.isfinite(v[j]) else None), len(sets)


@st.composite
def problems(draw):
    """Small problems with the degenerate cases of the scorer: zero, duplicate and opposite
    candidates, candidates blind to the leading window, integer entries (exact ties)."""
    n_m = draw(st.integers(1, 8))
    n_a = draw(st.integers(1, min(5, n_m)))
    n = draw(st.integers(n_a, 14 if n_a <= 4 else 12))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    b = rng.integers(-3, 4, (n, n_m)).astype(float) if draw(st.booleans()) else rng.standard_normal((n, n_m))
    for kind in draw(st.lists(st.sampled_from(["zero", "dup", "opp", "blind", "tiny"]), max_size=4)):
        i, j = rng.integers(0, n, 2)
        damage_row(b, kind, i, j, n_a=n_a)
    return b, n_a


@given(problems(), st.sampled_from(["kappa", "score"]), st.booleans())
@settings(max_examples=150, deadline=None, derandomize=True)
def test_same_optimum_as_exhaustive(problem, objective, metric):
    """Both bounds (projected-norm Hadamard alone, and with the relaxation metric).

    The contract: the value is the scorer's for the set returned and equals the exhaustive
    optimum within the rounding bound; proven optimal, no set beats it by more.  Sets of equal
    exact value (duplicated or opposite candidates) may differ in the last bits: either may
    be returned.  A minor is computed to |Δm| ≤ rounding_bound(n_a)·Π‖b_c‖ =: ε, so κ = 1/|m_0|
    to κ²ε and the score |ln λ| + ln κ (2 ln|m_0| and ln|m_{n_c}|) to ε(2κ + λκ)."""
    from cmsoc.placement.scoring import rounding_bound

    b, n_a = problem
    best, best_set, total = reference(b, n_a, objective)
    r = branch_and_bound(b, n_a, objective, BnBOptions(metric=metric))
    assert r.status == "proven_optimal" and r.gap == 0.0 and r.bound == r.best_value
    assert r.total == total and r.pruned + r.scored == r.total
    if best_set is None:
        assert r.best_set is None and not np.isfinite(r.best_value)
        return
    scorer = Scorer(b, n_a)
    sets = np.array(list(combinations(range(len(b)), n_a)), dtype=np.int64)
    values = objective_values(scorer, sets, objective)
    s = scorer(sets)
    eps = rounding_bound(n_a) * np.prod(scorer.norm[sets], axis=1)
    with np.errstate(invalid="ignore"):
        slack = eps * (s.kappa ** 2 if objective == "kappa" else 2 * s.kappa + s.lam * s.kappa)
    mine = np.flatnonzero((sets == r.best_set).all(axis=1))[0]
    assert values[mine] == r.best_value                     # the scorer's value, bit for bit
    usable = np.isfinite(values)
    assert best <= r.best_value                             # the set is one of the space
    assert np.all(r.best_value <= values[usable] + slack[usable] + slack[mine])   # no set beats it beyond rounding


@given(problems(), st.sampled_from(["kappa", "score"]), st.integers(0, 2**32 - 1))
@settings(max_examples=60, deadline=None, derandomize=True)
def test_require_and_exclude(problem, objective, seed):
    b, n_a = problem
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(b))
    require = tuple(int(v) for v in perm[: rng.integers(0, n_a + 1)])
    exclude = tuple(int(v) for v in perm[len(require): len(require) + rng.integers(0, 4)])
    best, best_set, total = reference(b, n_a, objective, require, exclude)
    r = branch_and_bound(b, n_a, objective, BnBOptions(require=require, exclude=exclude))
    assert r.best_value == best and r.best_set == best_set and r.total == total
    if r.best_set is not None:
        assert set(require) <= set(r.best_set) and not set(exclude) & set(r.best_set)


@pytest.mark.parametrize("objective", ["kappa", "score"])
def test_time_limit_gives_a_valid_bound(objective):
    b = np.random.default_rng(3).standard_normal((26, 6))
    best, _, _ = reference(b, 4, objective)
    seen = []
    r = branch_and_bound(b, 4, objective, BnBOptions(time_limit=0.0, warm_start=False), progress=seen.append)
    assert r.status == "time_limit"
    assert r.bound <= best <= r.best_value
    assert r.gap > 0 and r.pruned + r.scored < r.total
    assert seen and 0.0 <= seen[-1].fraction < 1.0
    full = branch_and_bound(b, 4, objective, incumbent=r.best_set)
    assert full.proven and full.best_value == best


def test_incumbent_and_argument_checks():
    b = np.random.default_rng(5).standard_normal((12, 5))
    best, best_set, _ = reference(b, 3, "kappa")
    r = branch_and_bound(b, 3, options=BnBOptions(warm_start=False), incumbent=[best_set, (0, 1, 2)])
    assert r.start_set == best_set and r.best_set == best_set
    for kwargs in ({"objective": "volume"}, {"options": BnBOptions(require=[1], exclude=[1])},
                   {"options": BnBOptions(require=[0, 1, 2, 3])}, {"options": BnBOptions(exclude=[12])}):
        with pytest.raises(ValueError):
            branch_and_bound(b, 3, **kwargs)
    with pytest.raises(ValueError):
        branch_and_bound(b, 6)


def test_heuristics():
    rng = np.random.default_rng(7)
    b = rng.standard_normal((20, 4))
    piv = qr_greedy(b[:, :3], 3)
    assert len(set(piv.tolist())) == 3
    scorer = Scorer(b, 3)
    s = swap_descent(scorer, np.array([0, 1, 2]), fixed=[0])
    assert 0 in s and scorer(s[None]).score[0] <= scorer(np.array([[0, 1, 2]])).score[0]


@pytest.mark.slow
def test_mast_four_actuators_six_modes(mast6):
    """The shipped mast, n_m = 6, n_a = 4: the optimum of the exhaustive route (1.6e7 sets, ~20 s,
    run once: κ = 27679965.331727415 at (9, 11, 12, 74), score 17.931335036558345 at (11, 31, 74, 77))."""
    k = branch_and_bound(mast6, 4, "kappa")
    s = branch_and_bound(mast6, 4, "score")
    assert k.proven and s.proven and k.total == comb(141, 4)
    assert k.best_set == (9, 11, 12, 74) and k.best_value == pytest.approx(27679965.331727415, rel=1e-10)
    assert s.best_set == (11, 31, 74, 77) and s.best_value == pytest.approx(17.931335036558345, rel=1e-10)
    scorer = Scorer(mast6, 4)
    for r, obj in ((k, "kappa"), (s, "score")):       # the value is the scorer's, bit for bit
        assert objective_values(scorer, np.array([r.best_set]), obj)[0] == r.best_value


@pytest.fixture(scope="module")
def mast6(mast):
    """The participations of the shipped mast's 141 members in its first 6 modes."""
    from cmsoc.placement.candidates import build_candidates

    return build_candidates(mast.model, mast.compute_modes(6), "members", mast.actuators, 6).participation
