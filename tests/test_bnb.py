"""Branch and bound (cmsoc.placement.bnb) against exhaustive enumeration with the scorer."""

from itertools import combinations
from math import comb

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from cmsoc.placement.bnb import BnBOptions, branch_and_bound
from cmsoc.engine.volume import qr_greedy
from cmsoc.placement.incumbent import swap_descent
from cmsoc.placement.scoring import Scorer

from helpers import damage_row
from cmsoc.analysis import analysis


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


OPTIONS = {"hadamard": BnBOptions(metric=False), "metric": BnBOptions(),
           "cluster": BnBOptions(branching="cluster", cluster_leaves=1)}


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


@pytest.mark.slow
@given(problems(), st.sampled_from(["kappa", "score"]), st.sampled_from(["hadamard", "metric", "cluster"]))
@settings(max_examples=150, deadline=None, derandomize=True)
def test_same_optimum_as_exhaustive(problem, objective, bound):
    """Both bounds of member branching (projected-norm Hadamard alone, and with the relaxation
    metric) and cluster branching (its nodes of more than one set bounded, not enumerated).

    The contract: the value is the scorer's for the set returned and equals the exhaustive
    optimum within the rounding bound; proven optimal, no set beats it by more.  Sets of equal
    exact value (duplicated or opposite candidates) may differ in the last bits: either may
    be returned.  A minor is computed to |Δm| ≤ rounding_bound(n_a)·Π‖b_c‖ =: ε, so κ = 1/|m_0|
    to κ²ε and the score |ln λ| + ln κ (2 ln|m_0| and ln|m_{n_c}|) to ε(2κ + λκ)."""
    from cmsoc.placement.scoring import rounding_bound

    b, n_a = problem
    best, best_set, total = reference(b, n_a, objective)
    r = branch_and_bound(b, n_a, objective, OPTIONS[bound])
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


@given(problems(), st.sampled_from(["kappa", "score"]), st.integers(0, 2**32 - 1),
       st.sampled_from(["member", "cluster"]))
@settings(max_examples=60, deadline=None, derandomize=True)
def test_require_and_exclude(problem, objective, seed, branching):
    b, n_a = problem
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(b))
    require = tuple(int(v) for v in perm[: rng.integers(0, n_a + 1)])
    exclude = tuple(int(v) for v in perm[len(require): len(require) + rng.integers(0, 4)])
    best, best_set, total = reference(b, n_a, objective, require, exclude)
    r = branch_and_bound(b, n_a, objective, BnBOptions(require=require, exclude=exclude, branching=branching,
                                                       cluster_leaves=1))
    assert r.best_value == best and r.best_set == best_set and r.total == total
    if r.best_set is not None:
        assert set(require) <= set(r.best_set) and not set(exclude) & set(r.best_set)


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["kappa", "score"])
@pytest.mark.parametrize("branching", ["member", "cluster"])
def test_time_limit_gives_a_valid_bound(objective, branching):
    b = np.random.default_rng(3).standard_normal((26, 6))
    best, _, _ = reference(b, 4, objective)
    seen = []
    r = branch_and_bound(b, 4, objective, BnBOptions(time_limit=0.0, warm_start=False, branching=branching),
                         progress=seen.append)
    assert r.status == "time_limit"
    assert r.bound <= best <= r.best_value
    assert r.gap > 0 and r.pruned + r.scored < r.total
    assert seen and 0.0 <= seen[-1].fraction < 1.0
    assert seen[-1].bound == r.bound or (np.isnan(seen[-1].bound) and r.nodes == 0)
    full = branch_and_bound(b, 4, objective, incumbent=r.best_set)
    assert full.proven and full.best_value == best


def test_incumbent_and_argument_checks():
    b = np.random.default_rng(5).standard_normal((12, 5))
    best, best_set, _ = reference(b, 3, "kappa")
    r = branch_and_bound(b, 3, options=BnBOptions(warm_start=False), incumbent=[best_set, (0, 1, 2)])
    assert r.start_set == best_set and r.best_set == best_set
    for kwargs in ({"objective": "volume"}, {"options": BnBOptions(require=[1], exclude=[1])},
                   {"options": BnBOptions(require=[0, 1, 2, 3])}, {"options": BnBOptions(exclude=[12])},
                   {"options": BnBOptions(branching="greedy")}, {"options": BnBOptions(cluster_leaves=0)}):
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

    return build_candidates(mast.model, analysis(mast).compute_modes(6), "members", mast.actuators, 6).participation


def robust_values(P, n_a, objective, sets):
    """The worst case over the models, from each model's own Scorer (independent of RobustScorer)."""
    per = [objective_values(Scorer(p, n_a), sets, objective) for p in P]
    return np.max(per, axis=0)


@st.composite
def robust_problems(draw):
    """2–3 models of one set of candidates: random (perturbed copies of the nominal, some with
    integer entries: exact ties) or smooth (cos participation, the scenarios' wavenumbers scaled)."""
    n_m = draw(st.integers(1, 6))
    n_a = draw(st.integers(1, min(4, n_m)))
    n = draw(st.integers(n_a, 12))
    K = draw(st.integers(2, 3))
    rng = np.random.default_rng(draw(st.integers(0, 2**32 - 1)))
    kind = draw(st.sampled_from(["gauss", "int", "smooth"]))
    if kind == "smooth":
        x = np.sort(rng.uniform(0, 1, n))
        k = np.arange(1, n_m + 1)
        P = [np.cos(np.pi * np.outer(x, k * (1 + (m > 0) * rng.uniform(-0.2, 0.2, n_m)))) * k for m in range(K)]
    elif kind == "int":
        b0 = rng.integers(-3, 4, (n, n_m)).astype(float)
        P = [b0] + [b0 + rng.integers(-1, 2, (n, n_m)) for _ in range(K - 1)]
    else:
        b0 = rng.standard_normal((n, n_m))
        P = [b0] + [b0 * (1 + 0.3 * rng.standard_normal(n_m)) + 0.3 * rng.standard_normal((n, n_m))
                    for _ in range(K - 1)]
    if draw(st.booleans()):
        damage_row(P[-1], "zero", int(rng.integers(0, n)), 0, n_a=n_a)      # idle in one scenario only
    return P, n_a


@given(robust_problems(), st.sampled_from(["kappa", "score"]), st.integers(0, 2**32 - 1), st.booleans(),
       st.sampled_from(["member", "cluster"]))
@pytest.mark.slow
@settings(max_examples=40, deadline=None, derandomize=True)
def test_robust_same_optimum_as_brute_force(problem, objective, seed, constrained, branching):
    """The worst case over the models: bnb's value is bit for bit the brute force's over every allowed
    set (each model's Scorer, the largest value), the set the lexicographically first of them."""
    from cmsoc.placement.robust import RobustScorer

    P, n_a = problem
    n = len(P[0])
    rng = np.random.default_rng(seed)
    perm = rng.permutation(n)
    require = tuple(int(v) for v in perm[: rng.integers(0, n_a + 1)]) if constrained else ()
    exclude = tuple(int(v) for v in perm[len(require): len(require) + rng.integers(0, 3)]) if constrained else ()
    sets = np.array([c for c in combinations(range(n), n_a)
                     if set(require) <= set(c) and not set(exclude) & set(c)], dtype=np.int64).reshape(-1, n_a)
    v = robust_values(P, n_a, objective, sets)
    assert np.array_equal(v, objective_values(RobustScorer(P, n_a, objective), sets, objective))
    r = branch_and_bound(P, n_a, objective, BnBOptions(require=require, exclude=exclude, branching=branching,
                                                       cluster_leaves=2))
    assert r.proven and r.total == len(sets) and r.pruned + r.scored == r.total
    from cmsoc.placement.bnb import root_children
    kids = root_children(P, n_a, objective, require=require, exclude=exclude)
    assert sum(c[3] for c in kids) == r.total
    assert all(c[2] <= v[[set(c[0]) <= set(s) and not set(c[1]) & set(s) for s in sets.tolist()]].min() for c in kids)
    j = int(np.argmin(v)) if len(v) else 0
    if not len(v) or not np.isfinite(v[j]):
        assert r.best_set is None
        return
    assert r.best_value == v[j] and r.best_set == tuple(int(x) for x in sets[j])


@pytest.mark.slow
@given(robust_problems(), st.sampled_from(["kappa", "score"]), st.sampled_from(["member", "cluster"]))
@settings(max_examples=25, deadline=None, derandomize=True)
def test_robust_near_optimal_catalogue(problem, objective, branching):
    """Every set within ε of the worst-case optimum, as the brute force lists them, complete."""
    P, n_a = problem
    sets = np.array(list(combinations(range(len(P[0])), n_a)), dtype=np.int64)
    v = robust_values(P, n_a, objective, sets)
    eps = 0.3 if objective == "kappa" else 0.5
    r = branch_and_bound(P, n_a, objective, BnBOptions(near_optimal=eps, branching=branching, cluster_leaves=1))
    assert r.proven
    if not np.isfinite(v.min()):
        assert r.near is None
        return
    lim = v.min() * (1 + eps) if objective == "kappa" else v.min() + eps
    want = {tuple(int(x) for x in s) for s in sets[np.isfinite(v) & (v <= lim)]}
    assert r.near_complete and {tuple(int(x) for x in s) for s in r.near.sets} == want


def test_robust_is_no_better_than_any_model():
    """The worst-case optimum is at least each model's own optimum, and the nominal's optimum is
    no better in the worst case than the robust one (both as brute force confirms above)."""
    from cmsoc.placement.robust import RobustScorer

    rng = np.random.default_rng(11)
    b0 = rng.standard_normal((16, 5))
    P = [b0, b0 * [1.2, 1, 0.8, 1, 1.1], b0 + 0.2 * rng.standard_normal(b0.shape)]
    rob = branch_and_bound(P, 3, "kappa")
    for p in P:
        assert branch_and_bound(p, 3, "kappa").best_value <= rob.best_value
    nominal = branch_and_bound(P[0], 3, "kappa")
    worst_of_nominal = RobustScorer(P, 3, "kappa")(np.array([nominal.best_set])).kappa[0]
    assert rob.best_value <= worst_of_nominal
    with pytest.raises(ValueError, match="scenarios"):
        branch_and_bound([b0, b0[:, :4]], 3)
    scorer = RobustScorer(P, 3, "kappa")                 # the lead's route: the nominal and the scorer
    again = branch_and_bound(P[0], 3, "kappa", scorer=scorer)
    assert again.best_value == rob.best_value and again.best_set == rob.best_set
    for bad in ({"scorer": scorer, "objective": "score"}, {"scorer": Scorer(b0, 3), "P": P}):
        with pytest.raises(ValueError):
            branch_and_bound(bad.pop("P", P[0]), 3, **bad)


@given(problems(), st.sampled_from(["kappa", "score"]), st.integers(1, 2), st.integers(0, 2**32 - 1))
@settings(max_examples=25, deadline=None, derandomize=True)
def test_root_children_partition_the_space(problem, objective, depth, seed):
    """The subtrees cover every set once (leaf counts sum to the total), each bound is below its
    subtree's optimum, and the best of the subtrees' optima is the whole problem's (same set)."""
    from cmsoc.placement.bnb import root_children

    b, n_a = problem
    rng = np.random.default_rng(seed)
    perm = rng.permutation(len(b))
    require = tuple(int(v) for v in perm[: rng.integers(0, n_a + 1)])
    exclude = tuple(int(v) for v in perm[len(require): len(require) + rng.integers(0, 3)])
    whole = branch_and_bound(b, n_a, objective, BnBOptions(require=require, exclude=exclude))
    kids = root_children(b, n_a, objective, require=require, exclude=exclude, depth=depth)
    assert sum(c[3] for c in kids) == whole.total
    seen = set()
    best = (np.inf, None)
    for req, exc, bound, leaves in kids:
        assert set(require) <= set(req) and set(exclude) <= set(exc) and not set(req) & set(exc)
        sub = branch_and_bound(b, n_a, objective, BnBOptions(require=req, exclude=exc))
        assert sub.total == leaves and sub.proven
        assert bound <= sub.best_value or not np.isfinite(sub.best_value)
        sets = {c for c in combinations(range(len(b)), n_a) if set(req) <= set(c) and not set(exc) & set(c)}
        assert not sets & seen
        seen |= sets
        if sub.best_set is not None and (sub.best_value, sub.best_set) < best:
            best = (sub.best_value, sub.best_set)
    assert len(seen) == whole.total
    assert best == ((whole.best_value, whole.best_set) if whole.best_set is not None else (np.inf, None))


@given(st.integers(1, 6), st.integers(0, 2**32 - 1), st.sampled_from(["kappa", "score"]), st.integers(1, 64))
@settings(max_examples=40, deadline=None, derandomize=True)
def test_cluster_on_smooth_candidates(n_m, seed, objective, leaves):
    """Cluster branching where it is meant to work: cos participation at sorted random positions
    (neighbours nearly collinear), every node size scored whole from 1 to 64 sets; the exhaustive
    optimum, the lexicographically first set among ties."""
    rng = np.random.default_rng(seed)
    n_a = int(rng.integers(1, n_m + 1))
    n = int(rng.integers(n_a, 15))
    x = np.sort(rng.uniform(0, 1, n))
    b = np.cos(np.pi * np.outer(x, np.arange(1, n_m + 1))) * np.arange(1, n_m + 1)
    best, best_set, total = reference(b, n_a, objective)
    r = branch_and_bound(b, n_a, objective, BnBOptions(branching="cluster", cluster_leaves=leaves))
    assert r.proven and r.total == total and r.pruned + r.scored == r.total and r.branching == "cluster"
    assert r.best_value == best and r.best_set == best_set


@pytest.mark.slow
@pytest.mark.parametrize("n, n_a, objective", [(100, 4, "kappa"), (50, 4, "score")])
def test_cluster_and_member_agree_on_a_fine_strip(n, n_a, objective):
    """The cos-participation strip (κ: n_m = n_a; the score: n_m = 6, both windows): both trees
    prove the same optimum, bit for bit; auto picks cluster."""
    x = np.arange(1, n + 1) / (n + 1)
    n_m = 4 if objective == "kappa" else 6
    b = np.cos(np.pi * np.outer(x, np.arange(1, n_m + 1))) * np.arange(1, n_m + 1)
    m = branch_and_bound(b, n_a, objective, BnBOptions(branching="member"))
    c = branch_and_bound(b, n_a, objective, BnBOptions(branching="cluster"))
    assert m.proven and c.proven and c.branching == "cluster" and m.branching == "member"
    assert c.best_value == m.best_value and c.best_set == m.best_set
    assert c.pruned + c.scored == c.total == comb(n, n_a)


def test_auto_branching(monkeypatch):
    """auto: the member tree first; smooth candidates switch to cluster branching when it has not
    finished in AUTO_PROBE seconds (0 here: at once), other candidates stay with it."""
    import cmsoc.placement.bnb as bnb

    monkeypatch.setattr(bnb, "AUTO_PROBE", 0.0)
    x = np.arange(1, 41) / 41
    smooth = np.cos(np.pi * np.outer(x, np.arange(1, 5))) * np.arange(1, 5)
    rough = np.random.default_rng(4).standard_normal((40, 4))
    for b, tree in ((smooth, "cluster"), (rough, "member"), (smooth[:, :2], "member")):
        n_a = b.shape[1]
        r = branch_and_bound(b, n_a, "kappa", BnBOptions(near_optimal=0.2))
        ref = branch_and_bound(b, n_a, "kappa", BnBOptions(branching="member", near_optimal=0.2))
        assert r.branching == tree and r.proven and r.pruned + r.scored == r.total and r.n_new <= r.scored
        assert (r.best_value, r.best_set) == (ref.best_value, ref.best_set)
        assert r.near_complete and np.array_equal(r.near.sets, ref.near.sets)
