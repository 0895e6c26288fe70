"""cmsoc.select: the certified placement engine on a candidate × mode matrix.

The independent route everywhere is brute force: every set of k rows, log det(B_SᵀB_S) by
``np.linalg.slogdet`` of the Gram matrix on the basis itself (no whitening, no bound).  The two
routes round differently; ``LOGDET_TOL`` covers that (the log det of an n × n Gram with condition
c carries an error ≲ n·c·ε ≈ 1e-12 for these bases, n ≤ 8, c ≲ 1e3).
"""

import doctest
import math
from itertools import combinations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st
from scipy.linalg import qr

import cmsoc
from cmsoc.errors import InputError
from cmsoc.engine import dopt
from cmsoc.engine.tree import Tree
from cmsoc.placement.bnb import branch_and_bound
from cmsoc.analysis import analysis

LOGDET_TOL = 1e-9          # nats, × max(1, |log det|): the two routes' rounding (module docstring)


def brute(B, k, require=(), exclude=()):
    """(log det, set) of every allowed set, best first (ties: lexicographic)."""
    rows = [i for i in range(len(B)) if i not in set(exclude)]
    vals = []
    for S in combinations(rows, k):
        if set(require) <= set(S):
            sign, ld = np.linalg.slogdet(B[list(S)].T @ B[list(S)])
            vals.append((ld if sign > 0 else -np.inf, S))
    return sorted(vals, key=lambda v: (-v[0], v[1]))


def cosine(m, n, stretch=1.0):
    """A smooth basis: n cosine modes at m equally spaced points (the shape of beam modes)."""
    return np.cos(np.pi * stretch * np.outer(np.linspace(0, 1, m), np.arange(n)))


def agrees(value, S, ranked):
    """``value`` is the brute-force optimum and ``S`` a set that reaches it (the same set unless the
    runner-up is within rounding)."""
    top, tol = ranked[0][0], LOGDET_TOL * max(1.0, abs(ranked[0][0]))
    assert value == pytest.approx(top, abs=tol)
    if len(ranked) == 1 or ranked[1][0] < top - tol:
        assert tuple(S) == ranked[0][1]
    else:
        assert dict((s, v) for v, s in ranked)[tuple(S)] == pytest.approx(top, abs=tol)


@pytest.mark.parametrize("B, k, require, exclude", [
    (np.random.default_rng(1).standard_normal((12, 3)), 5, (), ()),
    (np.random.default_rng(2).standard_normal((13, 4)), 7, (3,), (0, 5)),
    (cosine(14, 3), 3, (), ()),                      # k = n
    (cosine(14, 3), 6, (), (7,)),
    (cosine(13, 4, 1.3), 6, (0, 12), ()),
])
@pytest.mark.parametrize("enum_leaves", [1, dopt.ENUM_LEAVES])
@pytest.mark.parametrize("branching", ["rows", "cluster"])
def test_engine_is_brute_force(B, k, require, exclude, enum_leaves, branching):
    """Both trees (down to single leaves, or scoring small nodes whole) find the brute-force optimum
    and count every set once: pruned + scored = C(free, k − |require|)."""
    r = dopt.d_optimal(B, k, require=require, exclude=exclude, method="branch_and_bound", enum_leaves=enum_leaves,
                       branching=branching)
    ranked = brute(B, k, require, exclude)
    assert r.status == "proven_optimal" and r.gap == 0.0 and r.bound == r.value
    agrees(r.value, r.best_set, ranked)
    assert r.pruned + r.scored == r.total == len(ranked)
    S, v, total = dopt.exhaustive_logdet(B, k, require, exclude)
    assert total == len(ranked)
    agrees(v, S, ranked)


@st.composite
def problems(draw):
    m = draw(st.integers(5, 10))
    n = draw(st.integers(1, 4))
    k = draw(st.integers(n, min(m, n + 4)))
    seed = draw(st.integers(0, 2**32 - 1))
    rng = np.random.default_rng(seed)
    kind = draw(st.sampled_from(["gauss", "cosine", "duplicated"]))
    B = cosine(m, n, 1.0 + rng.random()) if kind == "cosine" else rng.standard_normal((m, n))
    if kind == "duplicated":                        # exact ties between sets, and a zero row
        B[1] = B[0]
        B[m - 1] = 0.0
    rows = list(range(m))
    require = draw(st.lists(st.sampled_from(rows), max_size=min(2, k), unique=True))
    exclude = draw(st.lists(st.sampled_from([i for i in rows if i not in require]), max_size=m - k, unique=True))
    return B, k, tuple(require), tuple(exclude)


@given(problems(), st.sampled_from(["rows", "cluster"]))
@settings(max_examples=80, deadline=None, derandomize=True)
def test_engine_is_brute_force_property(problem, branching):
    """Random, smooth and tied bases with required and excluded rows: the tree's optimum is the
    brute-force one, its bound never below it, its count exact; or every set is singular and the
    engine says which argument made it so."""
    B, k, require, exclude = problem
    sv = np.linalg.svd(B[[i for i in range(len(B)) if i not in exclude]], compute_uv=False)
    if sv[-1] <= 1e-8 * sv[0]:                    # rank < n (RANK_RTOL = 1e-10 decides; none lies between)
        with pytest.raises(InputError) as err:
            dopt.d_optimal(B, k, require=require, exclude=exclude, method="branch_and_bound")
        assert err.value.field == ("exclude" if exclude else "basis")
        return
    if require and np.linalg.matrix_rank(B[list(require)], tol=1e-8) + k - len(require) < B.shape[1]:
        with pytest.raises(InputError) as err:       # the required rows too dependent: every set singular
            dopt.d_optimal(B, k, require=require, exclude=exclude, method="branch_and_bound")
        assert err.value.field == "require"
        return
    ranked = brute(B, k, require, exclude)
    r = dopt.d_optimal(B, k, require=require, exclude=exclude, method="branch_and_bound", enum_leaves=1,
                       branching=branching)
    agrees(r.value, r.best_set, ranked)
    assert set(require) <= set(r.best_set) and not set(exclude) & set(r.best_set)
    assert r.pruned + r.scored == r.total == len(ranked)


def test_auto_takes_turns_between_the_trees(monkeypatch):
    """"auto" with no time for the row tree alone: the two trees in turns of one node's time reach
    the brute-force optimum, and the winner's count is exact."""
    monkeypatch.setattr(dopt, "PROBE", 0.0)
    monkeypatch.setattr(dopt, "SLICE", 0.0)
    B = cosine(16, 3, 1.3)
    ranked = brute(B, 6)
    r = dopt.d_optimal(B, 6, method="branch_and_bound", enum_leaves=1)
    assert r.status == "proven_optimal" and r.pruned + r.scored == r.total == len(ranked)
    agrees(r.value, r.best_set, ranked)


def test_k_equal_n_agrees_with_the_search_branch_and_bound():
    """At k = n, log det(B_SᵀB_S) = −2 ln κ: the log-det engine and the search's κ branch and bound
    choose the same set with the same value (two routes, two bounds)."""
    rng = np.random.default_rng(7)
    for B in (cosine(60, 4, 1.2), rng.standard_normal((50, 4))):
        d = cmsoc.select(B, 4, method="branch_and_bound")
        kb = branch_and_bound(B, 4, "kappa")
        kap = cmsoc.select(B, 4, objective="kappa", method="branch_and_bound")
        assert d.status == kb.status == kap.status == "proven_optimal"
        assert d.indices == tuple(kb.best_set) == kap.indices
        assert d.value == pytest.approx(-2 * math.log(kb.best_value), abs=LOGDET_TOL * max(1, abs(d.value)))
        assert kap.value == kb.best_value and kap.gap == 0.0


def test_kappa_below_n_is_the_search_kappa():
    """objective "kappa" with k < n: κ = 1/|det B_S[:, :k]| as the search scores it; enumeration and
    branch and bound agree, and brute force over the non-degenerate sets finds the same κ."""
    B = np.random.default_rng(3).standard_normal((14, 5))
    e = cmsoc.select(B, 3, objective="kappa", method="exhaustive", require=[2], exclude=[4])
    t = cmsoc.select(B, 3, objective="kappa", method="branch_and_bound", require=[2], exclude=[4])
    assert e.status == "exhaustive" and t.status == "proven_optimal"
    assert e.indices == t.indices and e.value == t.value
    best = min(1 / abs(np.linalg.det(B[list(S), :3])) for S in combinations([i for i in range(14) if i != 4], 3)
               if 2 in S)
    assert e.value == pytest.approx(best, rel=1e-12)


def test_bound_holds_for_every_set_and_the_time_limit_is_honest():
    """The root bound (what a zero time limit reports) and the open bound of a search stopped after a
    few nodes are ≥ the log det of every set; the stopped result says ``time_limit`` with gap =
    bound − value ≥ 0, and its value is some set's."""
    B = cosine(18, 3, 1.4)
    ranked = brute(B, 6)
    top = ranked[0][0]
    W, off, req, free = dopt._space(B, 6, (), ())
    tree_nodes = dopt.d_optimal(B, 6, method="branch_and_bound", enum_leaves=1).nodes
    assert tree_nodes >= 4
    for stop_after in (0, 1, 2, tree_nodes // 2, tree_nodes):
        best = dopt._Best(W)
        root = dopt._warm_start(W, req, free, 6, best)
        tree = Tree(dopt._RowBranching(W, req, free, 6, root, enum_leaves=1), best)
        open_bound = tree.search(stop=lambda: tree.nodes >= stop_after)      # −∞ when complete
        assert max(open_bound, best.value) + off >= top - LOGDET_TOL
        assert (open_bound > -np.inf) == (stop_after < tree_nodes)
        assert best.value + off <= top + LOGDET_TOL
    best = dopt._Best(W)
    cluster = Tree(dopt._ClusterBranching(W, req, free, 6, (dopt._feasible(np.ones(len(free)), 6), np.inf),
                                          enum_leaves=1), best, best_first=True)
    for stop_after in (1, 2, 5):                     # best first: the open bound only falls
        bound = cluster.search(stop=lambda: cluster.nodes >= stop_after)
        assert max(bound, best.value) + off >= top - LOGDET_TOL
    for branching in ("rows", "cluster", "auto"):    # a time limit stops after the first node
        r = dopt.d_optimal(B, 6, method="branch_and_bound", enum_leaves=1, time_limit=1e-9, branching=branching)
        assert r.status == "time_limit" and r.bound >= top - LOGDET_TOL and r.gap == pytest.approx(r.bound - r.value)
        assert r.gap >= 0 and any(abs(v - r.value) < 1e-9 for v, S in ranked if S == r.best_set)


def test_selection_object():
    """Frozen, JSON-plain, a notebook table with the leverages (which sum to n)."""
    import dataclasses
    import json

    B = cosine(30, 3)
    s = cmsoc.select(B, 5)
    assert s.status == "exhaustive" and s.proven and len(s.indices) == 5
    assert sum(s.leverage) == pytest.approx(3.0, rel=1e-12)
    with pytest.raises(dataclasses.FrozenInstanceError):
        s.k = 3
    d = json.loads(json.dumps(s.to_dict()))
    assert d["indices"] == list(s.indices) and d["status"] == "exhaustive" and d["n_sets"] == math.comb(30, 5)
    html = s._repr_html_()
    assert "<table" in html and "exhaustive" in html and "leverage" in html
    from cmsoc import selection
    failed, attempted = doctest.testmod(selection)
    assert attempted >= 3 and failed == 0
    assert callable(cmsoc.select)               # the module's import does not shadow the function


@pytest.mark.parametrize("args, field", [
    (dict(k=2), "k"),                                   # logdet below n
    (dict(k=4, objective="kappa"), "k"),                # kappa above n
    (dict(k=21), "k"),
    (dict(k=20, exclude=[0]), "k"),                     # more than the rows left
    (dict(k=3.0), "k"),
    (dict(k=True), "k"),
    (dict(k=4, require=[1], exclude=[1, 2]), "require"),
    (dict(k=4, require=[0, 1, 2, 3, 4]), "require"),    # more required than k
    (dict(k=4, require=[20]), "require"),
    (dict(k=4, exclude=[-1]), "exclude"),
    (dict(k=4, exclude=3), "exclude"),
    (dict(k=4, exclude=[1.5]), "exclude"),
    (dict(k=4, objective="trace"), "objective"),
    (dict(k=4, method="greedy"), "method"),
    (dict(k=4, time_limit=0), "time_limit"),
    (dict(k=4, time_limit=float("nan")), "time_limit"),
])
def test_bad_arguments_name_the_argument(args, field):
    B = cosine(20, 3)
    with pytest.raises(InputError) as err:
        cmsoc.select(B, **args)
    assert err.value.field == field


def test_singular_after_exclusion_names_exclude():
    """Ten equal rows and ten others: excluding the others leaves rows that span one direction."""
    B = cosine(20, 3)
    B[:10] = B[0]
    with pytest.raises(InputError) as err:
        cmsoc.select(B, 4, exclude=range(10, 20))
    assert err.value.field == "exclude"


@pytest.mark.parametrize("basis", [np.zeros(5), np.zeros((0, 3)), [[1.0, np.nan]], [[1.0, np.inf]], "rows",
                                   [[1, 2], [3]], np.zeros((6, 3)), np.ones((6, 3)) * 1j])
def test_bad_basis_names_the_basis(basis):
    with pytest.raises(InputError) as err:
        cmsoc.select(basis, 3)
    assert err.value.field == "basis"


def _logdet(B, S):
    return np.linalg.slogdet(B[list(S)].T @ B[list(S)])[1]


def _qr_pivots(B, k):
    """python-sensors' ``QR`` optimiser: the pivots of QR with column pivoting of Bᵀ (its ``fit`` is
    ``scipy.linalg.qr(basis.T, pivoting=True)``), the first k."""
    return qr(B.T, pivoting=True)[2][:k]


def _sine_basis(points=30, modes=4):
    """The simply supported beam's first mass-normalised mode shapes at interior points."""
    x = np.linspace(0, 1, points + 2)[1:-1]
    return np.sqrt(2) * np.sin(np.pi * np.outer(x, np.arange(1, modes + 1)))


def test_never_below_qr_pivoting():
    """On the beam's first 4 modes at 30 points: the certified log det is ≥ that of QR pivoting's
    first k rows (python-sensors' QR), for k = n and beyond, both by the same slogdet."""
    B = _sine_basis()
    for k in (4, 6, 10):
        s = cmsoc.select(B, k)
        assert s.proven
        assert _logdet(B, s.indices) >= _logdet(B, _qr_pivots(B, k)) - LOGDET_TOL * max(1, abs(s.value))


@pytest.mark.slow
def test_python_sensors_qr_is_qr_pivoting_and_never_above():
    """python-sensors itself (the test extra; importing it takes seconds, scikit-learn): its ranking is
    QR pivoting's, and the certified log det is never below its first k sensors'."""
    pysensors = pytest.importorskip("pysensors", reason="python-sensors (the test extra) is not installed")
    B = _sine_basis()
    ranking = pysensors.optimizers.QR().fit(B).get_sensors()
    np.testing.assert_array_equal(ranking[:10], _qr_pivots(B, 10))
    for k in (4, 7):
        s = cmsoc.select(B, k)
        assert s.proven and s.value >= _logdet(B, ranking[:k]) - LOGDET_TOL * max(1, abs(s.value))


@pytest.mark.slow
def test_the_doc_example_prints_what_it_says(monkeypatch):
    """docs/select.md: every ``print(...)  # text`` of its Python block prints exactly ``text``."""
    import re
    import sys
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    blocks = re.findall(r"```python\n(.*?)```", (root / "docs" / "select.md").read_text(encoding="utf-8"), re.S)
    assert len(blocks) == 1
    monkeypatch.chdir(root)
    printed = {}

    def recorder(*args):
        printed[sys._getframe(1).f_lineno] = " ".join(str(a) for a in args)
    exec(compile(blocks[0], "docs/select.md", "exec"), {"__name__": "doc", "print": recorder})
    claims = {i + 1: line.split("#", 1)[1].strip() for i, line in enumerate(blocks[0].splitlines())
              if line.startswith("print(") and "#" in line}
    assert len(claims) == 4 and all(printed[i] == text for i, text in claims.items()), (printed, claims)


def mode_shape_basis(study, n_modes, n_rows):
    """The first ``n_modes`` mass-normalised mode shapes at ``n_rows`` of the translation DOFs
    (equally spaced in the DOF order, which walks the structure node by node)."""
    labels = study.model.dof_labels
    tr = np.array([i for i, lab in enumerate(labels) if lab.rsplit(".", 1)[-1] in ("ux", "uy", "uz")])
    pick = tr[np.round(np.linspace(0, len(tr) - 1, n_rows)).astype(int)] if n_rows < len(tr) else tr
    return analysis(study).modes_upto(n_modes).shapes[pick, :n_modes]


@pytest.mark.slow
def test_acceptance_mast_300_by_8(mast):
    """Issue 24: a 300 × 8 mode-shape basis of the mast — proven optimal (or exhaustive) for k = 8
    and k = 12, the log det ≥ python-sensors' QR for the same k."""
    B = mode_shape_basis(mast, 8, 300)
    assert B.shape == (300, 8)
    for k in (8, 12):
        s = cmsoc.select(B, k)
        assert s.status in ("proven_optimal", "exhaustive"), (k, s.status, s.gap)
        assert _logdet(B, s.indices) == pytest.approx(s.value, abs=LOGDET_TOL * max(1, abs(s.value)))
        pysensors = pytest.importorskip("pysensors", reason="python-sensors (the test extra) is not installed")
        qr_set = pysensors.optimizers.QR().fit(B).get_sensors()[:k]
        assert s.value >= _logdet(B, qr_set) - LOGDET_TOL * max(1, abs(s.value))
