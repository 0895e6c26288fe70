"""Placement search: bulk scoring = single-set structural stage, enumeration, fronts,
optimiser vs exhaustive, the κ bound, the thesis frame and beam, reports."""

import json
from itertools import combinations
from math import comb

import numpy as np
import re

import pytest
from hypothesis import example, assume, given, settings
from hypothesis import strategies as st

from cmsoc import thesis as th
from cmsoc.settings import Symmetry
from cmsoc.engine.relaxation import kappa_lower_bound
from cmsoc.placement.candidates import CandidateOptions, build_candidates, canonical
from cmsoc.placement.enumerate import exhaustive, pareto_mask
from cmsoc.engine.subsets import combination_chunks
from cmsoc.placement.tally import Tally
from cmsoc.placement.local_search import local_search
from cmsoc.placement.scoring import Scorer
from cmsoc.placement.search import run_search
from cmsoc.structural import structural_stage
from helpers import CONFIGS


@pytest.mark.slow
@given(st.integers(1, 4), st.integers(0, 3), st.integers(0, 2**32 - 1))
@settings(max_examples=40, deadline=None)
def test_bulk_scores_equal_structural_stage(n_a, extra, seed):
    """The vectorised window-minor formulas give the λ, κ of :func:`structural_stage` (n_a = 1..4)."""
    n_m = n_a + extra
    b = np.random.default_rng(seed).standard_normal((9, n_m))
    sets = np.array(list(combinations(range(9), n_a)))
    s = Scorer(b, n_a)(sets)
    for row, lam, kap, deg in zip(sets, s.lam, s.kappa, s.degenerate):
        r = structural_stage(b[row].T)
        assert not deg
        assert kap == pytest.approx(r.effort_parameter, rel=1e-9)
        if n_m > n_a:
            assert lam == pytest.approx(r.rate_parameter, rel=1e-7)


@pytest.mark.parametrize("n, k, chunk", [(7, 1, 3), (7, 2, 4), (9, 3, 10), (8, 4, 7), (6, 6, 2), (5, 2, 100)])
def test_combination_chunks_enumerate_each_subset_once(n, k, chunk):
    got = np.concatenate(list(combination_chunks(n, k, chunk)))
    assert max(len(c) for c in combination_chunks(n, k, chunk)) <= chunk
    np.testing.assert_array_equal(got, np.array(list(combinations(range(n), k))))


@given(st.lists(st.tuples(st.integers(0, 6), st.integers(0, 6)), min_size=1, max_size=40))
def test_pareto_mask_matches_brute_force(points):
    p = np.array(points, float)
    mask = pareto_mask(p[:, 0], p[:, 1])
    for i, (x, y) in enumerate(p):
        dominated = np.any((p[:, 0] <= x) & (p[:, 1] <= y) & ((p[:, 0] < x) | (p[:, 1] < y)))
        assert mask[i] == (not dominated)          # equal points are alike: all kept


def test_pareto_mask_treats_rounding_alike():
    """Mirror images differ in the last bits (the beam's 0.44L vs 0.56L: λ 3.98936487777973747 vs
    ...436): on the 1e-9 grid they are one point, both on the front or both off it, in any order."""
    lam = np.array([3.98936487777973747, 3.98936487777973436, 2.0, 5.0])
    kap = np.array([10.0, 10.0 * (1 + 1e-15), 50.0, 8.0])
    x, y = np.abs(np.log(lam)), np.log(kap)
    for order in ([0, 1, 2, 3], [1, 0, 3, 2], [3, 2, 1, 0]):
        m = pareto_mask(x[order], y[order])
        got = dict(zip(order, m))
        assert got[0] == got[1] == True          # noqa: E712
    slightly_worse = pareto_mask(np.array([1.0, 1.0]), np.array([2.0, 2.0 + 1e-6]))
    assert slightly_worse.tolist() == [True, False]      # beyond the tolerance: dominated


def test_degenerate_sets_are_counted_and_never_ranked():
    """Candidate 1 duplicates candidate 0 (dependent actuators) and candidate 2 cannot see mode 2."""
    b = np.array([[1.0, 0.5, 0.2], [2.0, 1.0, 0.4], [0.3, 0.0, 0.7], [0.4, -0.3, 0.9], [0.9, 0.2, -0.5]])
    tally = exhaustive(Scorer(b, 2), Tally(top_k=10))
    assert tally.n_evaluated == comb(5, 2)
    assert tally.n_degenerate >= 1 and (0, 1) in tally.degenerate_examples
    assert not any({0, 1} == set(s) for s in tally.top.sets)
    assert np.all(np.isfinite(tally.top.score))


@settings(max_examples=25, deadline=None)
@given(st.integers(1, 3), st.integers(0, 2), st.integers(0, 2**32 - 1))
def test_kappa_bound_is_a_lower_bound(n_a, extra, seed):
    """κ bound ≤ the best κ found by exhaustive search, on random problems; the gap is reported."""
    b = np.random.default_rng(seed).standard_normal((12, n_a + extra))
    tally = exhaustive(Scorer(b, n_a), Tally(top_k=3))
    bound = kappa_lower_bound(b, n_a)
    assert bound.status.startswith("optimal")
    assert bound.kappa_bound <= tally.best_kappa.kappa[0] * (1 + 1e-9)
    if n_a == 1:       # the relaxation is exact: pick the largest |b_1|
        assert bound.kappa_bound == pytest.approx(tally.best_kappa.kappa[0], rel=1e-5)


@pytest.mark.slow
@settings(max_examples=25, deadline=None)
@given(st.integers(1, 6), st.integers(0, 3), st.integers(12, 200), st.integers(0, 2**32 - 1))
@example(6, 0, 12, 1201)        # the barrier method stopped at a gap of 7e-6 (its decrement test was too loose)
def test_kappa_bound_routes_agree(n_a, extra, m, seed):
    """The dual certificate of the barrier method and the relaxation solved by cvxpy + Clarabel
    (the reference route) agree: each overstates t* (of the scaled problem) by at most
    1e-6·max(1, |t*|) (our gap tolerance; cvxpy's safety margin), so ln κ = −U/2 differs by at
    most 1e-6·max(1, |t*|); and the certificate U(X) ≥ t* for an arbitrary X ≻ 0."""
    from cmsoc.engine.relaxation import dual_bound

    rng = np.random.default_rng(seed)
    b = rng.standard_normal((m, n_a + extra)) * rng.uniform(0.1, 10)
    ours, ref = kappa_lower_bound(b, n_a), kappa_lower_bound(b, n_a, method="cvxpy")
    assume(ref.status == "optimal")          # an inaccurate reference is no reference
    assert ours.status == "optimal"
    T = b[:, :n_a] / np.abs(b[:, :n_a]).max()
    t_ref = -2 * np.log(ref.kappa_bound / np.abs(b[:, :n_a]).max() ** -n_a)   # t* (+ its 1e-6 margin)
    assert abs(np.log(ours.kappa_bound / ref.kappa_bound)) <= 1e-6 * max(1.0, abs(t_ref))
    A = rng.standard_normal((n_a, n_a))
    assert dual_bound(T, n_a, A @ A.T + 0.1 * np.eye(n_a)) >= t_ref - 2e-6 * max(1, abs(t_ref))


def test_kappa_bound_nearly_dependent_candidates():
    """Candidates dependent to 1e-12 (X(z) singular to working precision): still a valid bound
    below the exhaustive best κ, flagged as not solved to the gap tolerance — never an exception."""
    rng = np.random.default_rng(0)
    b = rng.standard_normal((40, 3))
    b[:, 2] = b[:, 1] + 1e-12 * rng.standard_normal(40)
    bound = kappa_lower_bound(b, 3)
    tally = exhaustive(Scorer(b, 3), Tally(top_k=1))
    assert bound.status == "optimal_inaccurate" and 0 < bound.kappa_bound < np.inf
    assert tally.best_kappa is None or bound.kappa_bound <= tally.best_kappa.kappa[0]   # None: every set degenerate


@pytest.mark.slow
@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.integers(-3, 3), st.floats(-1e3, 1e3)), min_size=3, max_size=25))
def test_spearman_equals_scipy(pairs):
    """The search's rank correlation (numpy, ties averaged) against scipy.stats.spearmanr, the
    reference route: equal to rounding, and None exactly where scipy's is undefined (constant input)."""
    import warnings

    from scipy.stats import spearmanr

    from cmsoc.placement.search import spearman

    a, b = (np.array(v, float) for v in zip(*pairs))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = spearmanr(a, b).statistic
    ours = spearman(a, b)
    if np.isfinite(ref):
        assert ours == pytest.approx(ref, abs=1e-12)
    else:
        assert ours is None


# -- the shipped configs --------------------------------------------------------------
def test_beam_lambda_one_at_third_points(beam):
    """§3.2.2 / Figure 3-3 on a grid containing L/3, L/2, 2L/3: λ = 1 at the third points,
    κ smallest at the midpoint, where λ → ∞ (degenerate: mode 2 unseen)."""
    c = build_candidates(beam.model, beam.modes, "positions", beam.actuators, 2, CandidateOptions(positions=5))
    x = c.positions / beam.model.length
    s = Scorer(c.participation, 1)(np.arange(len(c))[:, None])
    third = np.isclose(x, th.BEAM_LAMBDA_ONE_AT[0]) | np.isclose(x, th.BEAM_LAMBDA_ONE_AT[1])
    np.testing.assert_allclose(s.lam[third], 1.0, rtol=1e-12)
    mid = np.isclose(x, 0.5)
    assert s.degenerate[mid].all() and np.isnan(s.lam[mid]).all()
    assert np.nanargmin(s.kappa) == np.flatnonzero(mid)[0]
    np.testing.assert_allclose(s.kappa, th.beam_effort_parameter(x) / beam.model.normalisation, rtol=1e-12)


@pytest.fixture(scope="module")
def frame_search(frame):
    return run_search(frame, top=5)


def test_frame_search_reports_table_5_1_sets(frame_search):
    """Candidates F1 (18–27), F2 (7–13), F3 (2–12) are found among the node pairs and carry
    the Table 5-1 values (3 significant digits; case 3's λ see test_frame_thesis)."""
    rows = {name: r for g in frame_search.groups for name, r in g.reference}
    for name in ("case1", "case2", "case3"):
        th.TABLE_5_1[name].lam.check(rows[name].lam, f"{name} λ")
        th.TABLE_5_1[name].kappa.check(rows[name].kappa, f"{name} κ")
    assert rows["case7"].actuators == ("F2", "F3")


@pytest.mark.slow
def test_optimiser_finds_the_exhaustive_best(frame):
    """Two actuators among 779 node pairs (303,031 sets ≥ 1e5): local search = exhaustive optimum."""
    c = build_candidates(frame.model, frame.modes, "node_pairs", frame.actuators, 3)
    scorer = Scorer(c.participation, 2)
    ex = exhaustive(scorer, Tally(top_k=1))
    assert ex.n_evaluated == comb(len(c), 2) >= 100_000
    op = local_search(scorer, Tally(top_k=1), seed=0)
    assert op.n_evaluated < ex.n_evaluated
    assert set(op.top.sets[0]) == set(ex.top.sets[0])
    assert op.top.score[0] == pytest.approx(ex.top.score[0], rel=1e-12)


def test_mirror_images_skipped_keep_the_optimum(frame):
    c = build_candidates(frame.model, frame.modes, "node_pairs", frame.actuators, 3,
                         CandidateOptions(symmetry=Symmetry(axis="x", at=0.5)))
    sym = c.mirror
    assert np.all(sym[sym[sym >= 0]] == np.flatnonzero(sym >= 0))      # an involution
    plain = exhaustive(Scorer(c.participation, 2), Tally(top_k=1))
    dedup = exhaustive(Scorer(c.participation, 2), Tally(top_k=1), mirror=sym)
    assert dedup.n_evaluated + dedup.n_mirrored == plain.n_evaluated
    assert dedup.n_evaluated < 0.6 * plain.n_evaluated
    assert dedup.top.score[0] == pytest.approx(plain.top.score[0], rel=1e-12)
    i, j = np.flatnonzero((sym >= 0) & (sym != np.arange(len(sym))))[:2]
    pair = np.sort(np.array([[i, j], [sym[i], sym[j]]]), axis=1)
    assert canonical(pair, sym).sum() == 1            # of a set and its distinct mirror image, one is kept


def test_top_sets_run_through_the_control_stage(frame_search):
    g = frame_search.groups[0]
    assert all(r.control is not None and r.control.law is not None for r in g.top)
    assert [r.rank for r in g.top] == list(range(1, len(g.top) + 1))
    assert set(g.rank_correlation) == {"score_vs_cost", "abs_log_lambda_vs_t_ef", "log_kappa_vs_peak_force"}
    assert g.gap is not None and g.gap >= 0


@pytest.mark.slow
def test_search_cli_json_and_reports(tmp_path, capsys):
    from cmsoc.cli import main
    code = main(["search", str(CONFIGS / "beam.toml"), "--out", str(tmp_path), "--json", "--quiet", "--top", "3"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("n_candidates", "n_evaluated", "method", "pareto", "top", "kappa_bound", "gap", "degenerate"):
        assert key in out
    assert out["n_candidates"] == 99 and out["degenerate"] == 1 and out["method"] == "exhaustive"
    assert [t["rank"] for t in out["top"]] == [1, 2, 3]
    assert {"actuators", "lambda", "kappa", "t_ef", "peak_forces", "cost"} <= set(out["top"][0])
    for name in ("ranking.csv", "report.md", "report.html", "pareto.png", "beam_lambda_kappa.png"):
        assert (tmp_path / name).stat().st_size > 200
    page = (tmp_path / "report.html").read_text()
    assert "data:image/png;base64," in page                               # self-contained: nothing is loaded
    markup = re.sub(r"<script[^>]*>.*?</script>", "", page, flags=re.S)   # (plotly.js itself names URLs it never loads)
    assert not re.search(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//""", markup), "an external resource"
    assert not re.search(r"<script[^>]+src=", page), "a script loaded from elsewhere"
    assert not list(tmp_path.glob(".*.tmp"))


@pytest.mark.parametrize("spec, kw, count", [
    ("members", {}, 9),
    ("members", {"sections": ["top"]}, 1),
    ("keypoint_pairs", {}, 27),                     # C(8, 2) minus the pair of fixed base keypoints
    ("node_pairs", {"max_length": 0.25}, None),
    (["F1", "F2", "F3"], {}, 3),
])
def test_candidate_kinds(frame, spec, kw, count):
    c = build_candidates(frame.model, frame.modes, spec, frame.actuators, 3, CandidateOptions(**kw))
    if count is not None:
        assert len(c) == count
    if spec == "node_pairs":
        x = frame.model.mesh.coords
        assert all(np.linalg.norm(x[a.nodes[0] - 1] - x[a.nodes[1] - 1]) <= 0.25 for a in c.actuators)
    if isinstance(spec, list):
        np.testing.assert_allclose(c.participation[0],
                                   build_candidates(frame.model, frame.modes, "node_pairs", frame.actuators, 3)
                                   .participation[list(build_candidates(frame.model, frame.modes, "node_pairs",
                                                                        frame.actuators, 3).names).index("F1")])


def test_negligible_candidate_is_degenerate_like_structural_stage():
    """A candidate seeing the modes at 1e-16 of the others (a pair of mirror nodes under
    antisymmetric modes) makes its sets degenerate, as structural_stage says."""
    b = np.array([[1.0, 0.5, 0.2], [0.3, -0.7, 0.9], [1e-16, -2e-16, 1e-16]])
    s = Scorer(b, 2)(np.array([[0, 2], [0, 1]]))
    assert s.degenerate[0] and not s.degenerate[1]
    assert structural_stage(b[[0, 2]].T).effort_parameter is None


def test_optimiser_on_a_tiny_problem_enumerates():
    b = np.array([[1.0, 0.5, 0.2], [0.3, -0.7, 0.9]])
    t = local_search(Scorer(b, 2), Tally(top_k=3))
    assert t.n_evaluated == 1 and len(t.top.sets) == 1


class _RecordingTally(Tally):
    """A Tally that keeps every set it is given (to check what the optimiser counts)."""

    def add(self, s):
        self.__dict__.setdefault("recorded", []).append(np.sort(s.sets, axis=1))
        super().add(s)


class _RecordingScorer(Scorer):
    """A Scorer that keeps every set it scores."""

    def __call__(self, sets):
        self.__dict__.setdefault("scored", []).append(np.sort(np.asarray(sets), axis=1))
        return super().__call__(sets)


def test_optimiser_counts_distinct_sets(frame):
    """local_search's n_evaluated is the number of distinct sets it scored: every set handed to the
    tally is new (no repeats), and they are all the distinct sets the scorer saw except, at most, the
    random restart sets a descent never left (scored as starts, counted only when met again).
    Measured (seed 1, 779 candidates, pairs): 127,059 scorings of 41,573 distinct sets; n_evaluated =
    41,573, none missing.  Without the optimiser's de-duplication the tally gets 87,463 sets."""
    c = build_candidates(frame.model, frame.modes, "node_pairs", frame.actuators, 3)
    scorer = _RecordingScorer(c.participation, 2)
    t = local_search(scorer, _RecordingTally(top_k=1), seed=1, sample=2000)
    tallied = np.concatenate(t.recorded)
    distinct_tallied = np.unique(tallied, axis=0)
    assert t.n_evaluated == len(tallied) == len(distinct_tallied)          # each set counted once
    scored = np.unique(np.concatenate(scorer.scored), axis=0)
    assert len(scored) > t.n_evaluated / 2 and len(scorer.scored) > 10      # the descent did repeat itself
    assert sum(len(x) for x in scorer.scored) > 1.5 * t.n_evaluated
    seen = {r.tobytes() for r in distinct_tallied}
    missing = [r for r in scored if r.tobytes() not in seen]
    assert len(missing) <= 16                                                # restarts=16 starts at most
    assert t.n_evaluated <= comb(len(c), 2)


def test_merge_equivalent_candidates(frame):
    """Modes 1–3 of the symmetric frame are antisymmetric, so a node pair and its mirror image have
    participations b and −b: merged, named actuators kept as representatives, λ and κ unchanged."""
    plain = build_candidates(frame.model, frame.modes, "node_pairs", frame.actuators, 3)
    merged = build_candidates(frame.model, frame.modes, "node_pairs", frame.actuators, 3, CandidateOptions(merge_equivalent=True))
    assert len(merged) < 0.6 * len(plain)
    assert {"F1", "F2", "F3"} <= set(merged.names)
    assert "F5" in merged.aliases["F2"]            # F5 mirrors F2 (case 6); the first-named actuator is kept
    best_plain = exhaustive(Scorer(plain.participation, 2), Tally(top_k=1))
    best_merged = exhaustive(Scorer(merged.participation, 2), Tally(top_k=1))
    assert best_merged.top.score[0] == pytest.approx(best_plain.top.score[0], rel=1e-12)
