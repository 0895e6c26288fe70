"""Bundles, regions and spacing (cmsoc.engine.rules, cmsoc.placement.ruled, cmsoc.select).

Every route is held against brute force: the admissible sets of small problems enumerated with
itertools and checked against the definition (a union of whole groups, each region's count, no two
rows of different groups closer than min_distance), scored one by one.  The engine's answer must be
the brute-force optimum (value to rounding; the set itself, ties to the lexicographically smallest),
and its counts must add up (pruned + scored = the unions of whole groups of k rows).
"""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import cmsoc
from cmsoc.engine.rules import Region, Rules, admissible_sets, greedy_start, search_rules, unit_swaps
from cmsoc.engine.rule_objectives import Entropy, LogDet
from cmsoc.placement.ruled import VolumeObjective
from cmsoc.placement.scoring import Scorer
from helpers import assert_bad_input, run_cli

TIE = 1e-9      # values within this (relative) are ties: the engines prune only below the incumbent less 1e-9


def _by_definition(rules_args, n, S) -> bool:
    groups, regions, dmin, X = rules_args
    S = set(S)
    for g in groups:
        if 0 < len(S & set(g)) < len(g):
            return False
    for reg in regions:
        c = len(S & set(reg.rows))
        if (reg.exact and c != reg.count) or c > reg.count:
            return False
    if dmin is not None:
        unit = {i: j for j, g in enumerate(groups) for i in g}
        for a, b in itertools.combinations(sorted(S), 2):
            if unit.get(a, ("own", a)) != unit.get(b, ("own", b)) and np.linalg.norm(X[a] - X[b]) < dmin:
                return False
    return True


def _brute(objective, n, k, args, require=(), exclude=()):
    best, best_set, count = -math.inf, None, 0
    for S in itertools.combinations(range(n), k):
        if not set(require) <= set(S) or set(exclude) & set(S) or not _by_definition(args, n, S):
            continue
        count += 1
        v = float(objective.values(np.array([S]))[0])
        if v > best + TIE * max(1, abs(best)) or (best_set is None and v > -math.inf):
            best, best_set = v, S
    return best_set, best, count


@st.composite
def problems(draw):
    n = draw(st.integers(5, 11))
    m = draw(st.integers(2, 4))
    seed = draw(st.integers(0, 2**31))
    rng = np.random.default_rng(seed)
    perm = [int(i) for i in rng.permutation(n)]
    groups, at = [], 0
    for _ in range(draw(st.integers(0, 3))):
        size = draw(st.integers(2, 3))
        if at + size <= n:
            groups.append(sorted(perm[at:at + size]))
            at += size
    regions = []
    for j in range(draw(st.integers(0, 2))):
        rows = tuple(sorted(int(i) for i in rng.choice(n, draw(st.integers(1, n)), replace=False)))
        regions.append(Region(f"r{j}", rows, draw(st.integers(0, 3)), draw(st.booleans())))
    X = rng.uniform(size=(n, 2))
    dmin = draw(st.sampled_from([None, None, 0.25, 0.5]))
    return n, m, rng, groups, regions, dmin, X


def _objectives(n, m, rng, k):
    B = rng.normal(size=(n, m))
    out = [("entropy", Entropy(B @ B.T + 0.2 * np.eye(n)))]
    if k >= m:
        out.append(("logdet", LogDet(B, np.arange(n))))
    if k <= m:
        out.append(("kappa", VolumeObjective(Scorer(B, k), "kappa")))
        if k < m:
            out.append(("score", VolumeObjective(Scorer(B, k), "score")))
    return out


def _check(res, expect, name):
    S, v, count = expect
    if S is None:
        assert res.best_set is None, name
        return
    assert res.best_set is not None, name
    assert abs(res.value - v) <= 1e-8 * max(1, abs(v)), (name, res, expect)
    assert set(res.best_set) == set(S) or abs(res.value - v) <= TIE * max(1, abs(v)), name


@pytest.mark.slow
@given(problems(), st.integers(1, 6), st.sampled_from([1, 8, 2000]))
@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
def test_every_objective_equals_brute_force(problem, k, leaf_limit):
    n, m, rng, groups, regions, dmin, X = problem
    k = min(k, n)
    rules = Rules.of(n, groups, regions, dmin, X if dmin else None)
    for name, obj in _objectives(n, m, rng, k):
        expect = _brute(obj, n, k, (groups, regions, dmin, X))
        tree = search_rules(obj, rules, k, leaf_limit=leaf_limit)
        _check(tree, expect, f"{name} tree")
        assert tree.status == "proven_optimal"
        assert tree.pruned + tree.scored == tree.total
        enum = search_rules(obj, rules, k, exhaustive=True)
        _check(enum, expect, f"{name} enumeration")
        assert enum.scored == expect[2]


@given(problems(), st.integers(2, 6))
@settings(max_examples=30, deadline=None)
def test_require_and_exclude_take_whole_groups(problem, k):
    n, m, rng, groups, regions, dmin, X = problem
    rules = Rules.of(n, groups, regions, dmin, X if dmin else None)
    k = min(k, n)
    req, exc = [int(rng.integers(n))], [int(rng.integers(n))]
    unit = lambda i: next((g for g in groups if i in g), [i])       # noqa: E731
    req_rows, exc_rows = unit(req[0]), unit(exc[0])
    if set(req_rows) & set(exc_rows):
        with pytest.raises(ValueError, match="both required and excluded"):
            search_rules(Entropy(np.eye(n)), rules, k, require=req, exclude=exc)
        return
    if len(req_rows) > k:
        return
    B = rng.normal(size=(n, n))
    obj = Entropy(B @ B.T / n + 0.1 * np.eye(n))
    expect = _brute(obj, n, k, (groups, regions, dmin, X), req_rows, exc_rows)
    _check(search_rules(obj, rules, k, require=req, exclude=exc, leaf_limit=4), expect, "entropy")


@given(st.lists(st.integers(1, 3), min_size=0, max_size=9), st.integers(0, 12), st.integers(0, 2**31))
@settings(max_examples=80, deadline=None)
def test_count_and_top_equal_their_definitions(sizes, r, seed):
    rng = np.random.default_rng(seed)
    groups, at = [], 0
    for s in sizes:
        groups.append(list(range(at, at + s)))
        at += s
    if not at:
        return
    rules = Rules.of(at, [g for g in groups if len(g) > 1])
    units = np.arange(len(rules.units))
    w = rng.normal(size=len(units))
    combos = [c for t in range(len(units) + 1) for c in itertools.combinations(units, t)
              if sum(rules.sizes[list(c)]) == r]
    assert rules.count(units, r) == len(combos)
    best = max((sum(w[list(c)]) for c in combos), default=-math.inf)
    assert rules.top(units, w, r) == pytest.approx(best, abs=1e-12) if combos else rules.top(units, w, r) == -math.inf


def test_admissible_equals_the_definition():
    rng = np.random.default_rng(3)
    n = 10
    groups = [[0, 4, 7], [2, 3]]
    regions = [Region("a", (1, 2, 3, 5), 2), Region("b", (6, 8, 9), 1, exact=True)]
    X = rng.uniform(size=(n, 2))
    rules = Rules.of(n, groups, regions, 0.3, X)
    sets = np.array(list(itertools.combinations(range(n), 5)))
    want = np.array([_by_definition((groups, regions, 0.3, X), n, S) for S in sets])
    assert (rules.admissible(sets) == want).all()
    got = np.vstack([rows for rows, _ in admissible_sets(rules, 5)])
    assert sorted(map(tuple, got)) == [tuple(S) for S in sets[want]]


@pytest.mark.slow
def test_bundles_make_the_bound_stronger_and_the_tree_smaller():
    """T_U ≤ T: with triaxial bundles the log-det tree of 20 nodes × 3 closes in fewer nodes than
    the same tree with each row alone needs to prove the (larger) unconstrained optimum."""
    rng = np.random.default_rng(0)
    B = rng.normal(size=(60, 6))
    groups = [[3 * i, 3 * i + 1, 3 * i + 2] for i in range(20)]
    bundled = search_rules(LogDet(B, np.arange(60)), Rules.of(60, groups), 12, leaf_limit=50)
    alone = search_rules(LogDet(B, np.arange(60)), Rules.of(60), 12, leaf_limit=50)
    assert bundled.status == alone.status == "proven_optimal"
    assert bundled.value <= alone.value + 1e-12
    assert all(set(range(3 * (i // 3), 3 * (i // 3) + 3)) <= set(bundled.best_set) for i in bundled.best_set)
    # the unconstrained D-optimal route (cmsoc.engine.dopt, a different tree) agrees without rules
    assert cmsoc.select(B, 12).value == pytest.approx(alone.value + LogDet(B, np.arange(60)).offset, abs=1e-9)


def test_worst_case_over_models_equals_brute_force():
    """robust = "worst" with rules: a set's κ (score) is its worst over the models, the bound the
    least of the models' (the same Space as branch and bound without rules)."""
    from cmsoc.placement.robust import RobustScorer

    rng = np.random.default_rng(8)
    P = rng.normal(size=(10, 4))
    models = [P, P + 0.1 * rng.normal(size=P.shape)]
    args = ([[0, 1], [2, 3]], [Region("a", (4, 5, 6), 1)], None, None)
    rules = Rules.of(10, args[0], args[1])
    for objective, k in (("kappa", 3), ("score", 3), ("kappa", 4)):
        obj = VolumeObjective(RobustScorer(models, k, objective), objective)
        expect = _brute(obj, 10, k, args)
        _check(search_rules(obj, rules, k, leaf_limit=1), expect, objective)


def test_unit_swaps_stay_admissible_and_below_the_optimum():
    rng = np.random.default_rng(5)
    n = 12
    B = rng.normal(size=(n, 3))
    groups = [[0, 1], [2, 3], [4, 5]]
    rules = Rules.of(n, groups, [Region("left", tuple(range(6)), 2)])
    obj = LogDet(B, np.arange(n))
    start = greedy_start(rules, 4, np.linalg.norm(B, axis=1))
    S, v, seen = unit_swaps(obj, rules, start)
    assert rules.admissible(np.array([S]))[0] and seen >= 1
    assert v <= search_rules(obj, rules, 4).value + 1e-12


# -- cmsoc.select ---------------------------------------------------------------------------------

def test_select_with_groups_regions_spacing_every_objective():
    rng = np.random.default_rng(11)
    B = rng.normal(size=(12, 4))
    X = rng.uniform(size=(12, 2))
    kw = dict(groups=[[0, 1, 2], [3, 4, 5]], regions={"a": ([6, 7, 8, 9], 1), "b": {"rows": [10, 11], "exact": 1}},
              min_distance=0.2, coordinates=X)
    args = ([[0, 1, 2], [3, 4, 5]], [Region("a", (6, 7, 8, 9), 1), Region("b", (10, 11), 1, True)], 0.2, X)
    for objective, k, basis, obj in (("logdet", 5, B, LogDet(B, np.arange(12))),
                                     ("kappa", 4, B, VolumeObjective(Scorer(B, 4), "kappa")),
                                     ("entropy", 4, B @ B.T + np.eye(12), Entropy(B @ B.T + np.eye(12)))):
        S, v, count = _brute(obj, 12, k, args)
        assert S is not None
        for method in ("exhaustive", "branch_and_bound", "auto"):
            s = cmsoc.select(basis, k, objective=objective, method=method, **kw)
            assert s.proven and set(s.indices) == set(S)
        assert s.n_sets >= count


@pytest.mark.parametrize("kw, field", [
    (dict(groups=[[0, 1], [1, 2]]), "groups"),
    (dict(groups=[[0, 99]]), "groups"),
    (dict(regions={"a": ([0, 1], -1)}), "regions.a"),
    (dict(regions={"a": {"rows": [0], "max": 1, "exact": 1}}), "regions.a"),
    (dict(regions=[1, 2]), "regions"),
    (dict(min_distance=0.1), "coordinates"),
    (dict(min_distance=-1.0, coordinates=np.zeros((8, 2))), "min_distance"),
    (dict(min_distance=0.1, coordinates=np.zeros((3, 2))), "coordinates"),
    (dict(regions={"a": ([0, 1, 2, 3, 4, 5, 6, 7], 1)}), "regions"),
])
def test_select_rules_bad_input_names_the_argument(kw, field):
    B = np.random.default_rng(0).normal(size=(8, 2))
    with pytest.raises(cmsoc.InputError) as e:
        cmsoc.select(B, 3, **kw)
    assert e.value.field == field


@pytest.mark.slow
def test_mast_eight_triaxial_bundles_certified():
    """8 triaxial accelerometers over the mast's joints (40 keypoints with three free translations),
    D-optimal on 6 modes: proven by the unit tree; the same value on a second route — the search
    without the tree's ordering (leaf_limit 20 000: larger enumerated nodes) — and no unit swap above it."""
    study = cmsoc.load_study("configs/mast.toml")
    m = study.model
    modes = cmsoc.modal_analysis(m, 6)
    labels = list(m.dof_labels)
    rows, groups = [], []
    for node in m.mesh.keypoint_nodes.values():
        idx = [f"{node}.{d}" for d in ("ux", "uy", "uz")]
        if all(i in labels for i in idx):
            groups.append(list(range(len(rows), len(rows) + 3)))
            rows += [labels.index(i) for i in idx]
    assert len(groups) == 40
    s = cmsoc.select(modes.shapes[rows], 24, groups=groups, time_limit=120)
    assert s.status == "proven_optimal" and s.n_sets == math.comb(40, 8)
    assert all(set(g) <= set(s.indices) or not set(g) & set(s.indices) for g in groups)
    obj = LogDet(modes.shapes[rows], np.arange(len(rows)))
    rules = Rules.of(len(rows), groups)
    other = search_rules(obj, rules, 24, leaf_limit=20_000)
    assert other.status == "proven_optimal" and other.pruned + other.scored == other.total
    assert other.value + obj.offset == pytest.approx(s.value, abs=1e-9)
    S, v, _ = unit_swaps(obj, rules, greedy_start(rules, 24, np.linalg.norm(modes.shapes[rows], axis=1)))
    assert v + obj.offset <= s.value + 1e-9
    # bundles cost information: at most the unconstrained D-optimal 24 rows (cmsoc.engine.dopt)
    assert s.value <= cmsoc.select(modes.shapes[rows], 24, time_limit=60).bound + 1e-9


# -- the search: [search] bundles, [[search.regions]], min_distance ------------------------------

BEAM = """title = "beam with regions"
[model]
type = "ss_beam"
length = 1.0
EI = 1.0
mass_per_length = 1.0

[search]
modes = 4
actuators = [3]
candidates = "positions"
positions = 19
top = 5
load = "none"
objective = "{objective}"
method = "{method}"
{extra}
[[search.regions]]
name = "left"
candidates = [{left}]
max = 1
"""


def _beam(tmp_path, method, objective="kappa", extra="min_distance = 0.2"):
    left = ", ".join(f'"x={k / 20:.4g}L"' for k in range(1, 10))
    p = tmp_path / f"beam_{method}_{objective}.toml"
    p.write_text(BEAM.format(method=method, objective=objective, extra=extra, left=left))
    return p


def _OUT(tmp_path):
    return "--out", tmp_path / "r", "--quiet", "--json"


def _groups(out):
    import json

    return json.loads(out)["groups"]


@pytest.mark.slow
@pytest.mark.parametrize("objective", ["kappa", "score"])
def test_search_methods_agree_over_regions_and_spacing(tmp_path, capsys, objective):
    res = {}
    for method in ("exhaustive", "branch_and_bound", "local"):
        code, out, err = run_cli(capsys, "search", _beam(tmp_path, method, objective), *_OUT(tmp_path))
        assert code == 0, err
        res[method] = _groups(out)[0]
    ex, bb, lo = res["exhaustive"], res["branch_and_bound"], res["local"]
    assert ex["status"] == "exhaustive" and bb["status"] == "proven_optimal" and lo["status"] == "heuristic"
    assert ex["best"]["actuators"] == bb["best"]["actuators"]
    assert ex["best"][objective] == bb["best"][objective] == bb["bound"]
    assert lo["best"][objective] >= ex["best"][objective]
    # the brute force of the same participation, the rules by their definition
    xs = [float(a[2:-1]) for a in ex["best"]["actuators"]]
    assert sum(x < 0.5 for x in xs) <= 1 and min(np.diff(sorted(xs))) >= 0.2


def test_search_bundles_node_translations_every_method(tmp_path, capsys):
    """[search] candidates = "translations", bundles = "node" on the portal frame: each method ranks
    whole nodes (ux and uy together), and exhaustive = branch and bound."""
    text = open("configs/frame.toml").read()
    i, j = text.index("[search]"), text.index("[verification]")
    best = {}
    for method in ("exhaustive", "branch_and_bound", "local"):
        p = tmp_path / f"frame_{method}.toml"
        p.write_text(text[:i] + f'[search]\nmodes = 4\nactuators = [4]\ncandidates = "translations"\n'
                     f'bundles = "node"\ntop = 3\nload = "none"\nmethod = "{method}"\n\n' + text[j:])
        code, out, err = run_cli(capsys, "search", p, *_OUT(tmp_path))
        assert code == 0, err
        g = _groups(out)[0]
        acts = g["best"]["actuators"]
        nodes = {a.split(".")[0] for a in acts}
        assert len(nodes) == 2 and all(f"{n}.ux" in acts and f"{n}.uy" in acts for n in nodes)
        best[method] = (acts, g["best"]["score"])
    assert best["exhaustive"] == best["branch_and_bound"]
    assert best["local"][1] >= best["exhaustive"][1]


@pytest.mark.slow
def test_search_rules_on_dask_equal_in_process(tmp_path, capsys):
    """On a 2-worker cluster (started once, here): the search's exhaustive and branch-and-bound routes
    with regions and spacing give the in-process set, value and status; and the unit tree scaled out
    (engine/scale_out: probe off, slices of 10 ms, so open nodes really travel and come back) gives
    the in-process optimum on every objective, every set counted once."""
    import contextlib
    import logging

    distributed = pytest.importorskip("distributed")
    from cmsoc.engine.scale_out import ScaleOut

    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR) as c, distributed.Client(c) as client:
        for method in ("exhaustive", "branch_and_bound"):
            local = _groups(run_cli(capsys, "search", _beam(tmp_path, method), *_OUT(tmp_path))[1])[0]
            p = _beam(tmp_path, method, extra=f'min_distance = 0.2\nscheduler = "{c.scheduler_address}"')
            code, out, err = run_cli(capsys, "search", p, *_OUT(tmp_path))
            assert code == 0, err
            dask = _groups(out)[0]
            assert dask["engine"].startswith("dask: 2 workers") or (
                dask["engine"] == "in-process" and any("before Dask took any task" in n for n in dask["notes"]))
            assert dask["best"]["actuators"] == local["best"]["actuators"]
            assert dask["best"]["kappa"] == local["best"]["kappa"] and dask["status"] == local["status"]
        rng = np.random.default_rng(21)
        n = 40
        B = rng.normal(size=(n, 4))
        rules = Rules.of(n, [[3 * i, 3 * i + 1, 3 * i + 2] for i in range(10)],
                         [Region("left", tuple(range(20)), 4)], 0.15, rng.uniform(size=(n, 2)))
        for k, obj in ((6, LogDet(B, np.arange(n))), (4, VolumeObjective(Scorer(B, 4), "kappa")),
                       (6, Entropy(B @ B.T + 0.3 * np.eye(n)))):
            here = search_rules(obj, rules, k, leaf_limit=4)
            runner = ScaleOut(lambda: contextlib.nullcontext(client), workers=2, probe=0.0, per_worker=2,
                              slice_seconds=0.01)
            there = search_rules(obj, rules, k, leaf_limit=4, scale_out=runner)
            assert not runner.stats.in_process and runner.stats.tasks >= 2
            assert there.status == here.status == "proven_optimal"
            assert there.best_set == here.best_set and there.value == here.value
            assert there.pruned + there.scored == there.total == here.total


@pytest.mark.parametrize("extra, field", [
    ('bundles = "node"', "search.bundles"),
    ('bundles = "axis"', "search.bundles"),
    ("min_distance = -1", "search.min_distance"),
])
def test_search_rules_bad_settings_name_the_key(tmp_path, capsys, extra, field):
    p = _beam(tmp_path, "exhaustive", extra=extra)
    assert_bad_input(*run_cli(capsys, "search", p, "--out", tmp_path / "r"), field)


def test_search_region_unknown_candidate_is_named(tmp_path, capsys):
    p = _beam(tmp_path, "exhaustive")
    p.write_text(p.read_text().replace('candidates = ["x=0.05L"', 'candidates = ["x=0.07L"'))
    assert_bad_input(*run_cli(capsys, "search", p, "--out", tmp_path / "r"), "search.regions[0].candidates[0]", "x=0.07L")


def test_search_region_needs_max_or_exact(tmp_path, capsys):
    p = _beam(tmp_path, "exhaustive")
    p.write_text(p.read_text().replace("max = 1", "exact = 1\nmax = 1"))
    assert_bad_input(*run_cli(capsys, "search", p, "--out", tmp_path / "r"), "search.regions[0]", "exactly one of")


@pytest.mark.parametrize("method", ["exhaustive", "branch_and_bound", "local"])
def test_search_without_an_admissible_set_is_refused(tmp_path, capsys, method):
    """min_distance beyond the beam: no two positions may be chosen, so no set of three exists — an
    error naming the key (exhaustive and branch and bound prove it, the local search says it may be so)."""
    p = _beam(tmp_path, method, extra="min_distance = 10")
    err = assert_bad_input(*run_cli(capsys, "search", p, "--out", tmp_path / "r"), "search.min_distance", "n_a = 3")
    assert ("none of the" in err) == (method != "local")
    assert not (tmp_path / "r").exists()


def test_search_bundles_that_cannot_make_n_a_are_refused(tmp_path, capsys):
    text = open("configs/frame.toml").read()
    i, j = text.index("[search]"), text.index("[verification]")
    p = tmp_path / "frame_odd.toml"
    p.write_text(text[:i] + '[search]\nmodes = 4\nactuators = [3]\ncandidates = "translations"\nbundles = "node"\n'
                 'load = "none"\nmethod = "exhaustive"\n\n' + text[j:])
    assert_bad_input(*run_cli(capsys, "search", p, "--out", tmp_path / "r"), "search.bundles", "bundle sizes: 2")
