"""Search at the frontier (issue 20): the near-optimal catalogue, the worst case over scenarios, the
gap in engineering units and branch and bound on Dask — each against a brute force that does not
share the engine's code (the combinations enumerated and scored directly), or against the
in-process route.
"""

from __future__ import annotations

import dataclasses
import itertools
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings, strategies as st

import cmsoc
from cmsoc.placement.bnb import BnBOptions, branch_and_bound
from cmsoc.placement.scoring import Scorer
from cmsoc.placement.search import run_search
from cmsoc.settings import Scenario

from helpers import CONFIGS, with_search
from cmsoc.analysis import analysis, share_analysis


def _values(s, objective):
    return s.score if objective == "score" else np.where(s.degenerate, np.inf, s.kappa)


def _within(P, n_a, objective, eps, require=(), exclude=()):
    """Brute force: every set (holding ``require``, none of ``exclude``) within the band, as names of
    indices, and the optimum."""
    sets = np.array([c for c in itertools.combinations(range(len(P)), n_a)
                     if set(require) <= set(c) and not set(exclude) & set(c)])
    v = _values(Scorer(P, n_a)(sets), objective)
    v = np.where(np.isfinite(v), v, np.inf)
    best = v.min()
    band = best * (1 + eps) if objective == "kappa" else best + eps
    return {tuple(int(x) for x in r) for r in sets[v <= band]}, best


@pytest.fixture(scope="module")
def beam60(beam):
    """The simply supported beam with 60 equally spaced actuator positions, 4 modes."""
    return with_search(beam, positions=60, modes=(4,), actuators=(2, 3), top=5)


@pytest.mark.slow
@pytest.mark.parametrize("objective, eps", [("kappa", 0.25), ("score", 0.3)])
@pytest.mark.parametrize("method", ["exhaustive", "branch_and_bound"])
def test_near_optimal_lists_exactly_the_sets_a_brute_force_finds(beam60, method, objective, eps):
    study = with_search(beam60, method=method, objective=objective, near_optimal=eps)
    res = run_search(study, with_control=False)
    P = res.candidates[4].participation
    assert P.shape[0] == 60
    for g in res.groups:
        want, best = _within(P, g.n_actuators, objective, eps)
        got = {tuple(r.indices) for r in g.near.sets}
        assert g.near.complete and got == want and g.near.count == len(want) > 1
        d = g.to_dict()["near_optimal"]
        assert d["complete"] and d["count"] == len(want) and d["within"] == eps
        value = g.best.kappa if objective == "kappa" else g.best.score
        assert value == best                                 # the optimum, bit for bit


@pytest.mark.slow
def test_a_capped_catalogue_is_the_best_sets_and_says_it_is_incomplete(beam60):
    eps, cap = 0.5, 7
    study = with_search(beam60, method="branch_and_bound", objective="kappa", near_optimal=eps, near_optimal_max=cap,
                        actuators=(3,))
    g = run_search(study, with_control=False).groups[0]
    P = g_P = run_search(with_search(study, near_optimal=None), with_control=False).candidates[4].participation
    want, _ = _within(g_P, 3, "kappa", eps)
    assert len(want) > cap and g.near.count == cap and not g.near.complete
    s = Scorer(P, 3)(np.array(sorted(want)))
    order = np.lexsort((*s.sets[:, ::-1].T, s.kappa))
    assert [tuple(r.indices) for r in g.near.sets] == [tuple(int(x) for x in s.sets[i]) for i in order[:cap]]


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 10_000), st.sampled_from(["kappa", "score"]), st.integers(2, 4), st.floats(0.0, 0.6),
       st.booleans())
@pytest.mark.slow
def test_near_optimal_branch_and_bound_equals_brute_force(seed, objective, n_a, eps, constrained):
    rng = np.random.default_rng(seed)
    n, n_m = 11, 4
    P = rng.normal(size=(n, n_m)) if seed % 2 else np.cos(np.outer(np.linspace(0.2, 2.9, n), np.arange(1, n_m + 1)))
    req, exc = ((int(rng.integers(n)),), (int(rng.integers(n)),)) if constrained else ((), ())
    if set(req) & set(exc):
        exc = ()
    want, best = _within(P, n_a, objective, eps, req, exc)
    r = branch_and_bound(P, n_a, objective, BnBOptions(near_optimal=eps, require=req, exclude=exc))
    assert r.proven and r.near_complete and r.best_value == best
    assert {tuple(int(x) for x in row) for row in r.near.sets} == want


# -- the worst case over scenarios ----------------------------------------------------------------
def test_worst_case_of_a_heavier_beam_is_its_kappa_scaled_in_closed_form(beam60):
    """Mass × s scales every mass-normalised shape by 1/√s: every κ of n_a actuators by s^(n_a/2), so
    the heavier model is every set's worst, the optimum is the nominal one, and the worst κ is the
    nominal κ times s^(n_a/2) (to rounding)."""
    s = 1.21
    study = dataclasses.replace(with_search(beam60, method="exhaustive", objective="kappa"),
                                scenarios=(Scenario(name="heavy", scale={"mass": s}),))
    study = dataclasses.replace(study, search=dataclasses.replace(study.search, robust="worst"))
    share_analysis(study, beam60)
    for g in run_search(study, with_control=False).groups:
        rc = g.robust
        assert g.to_dict()["robust"] == "worst over 2 models" and rc.scenarios == ("heavy",)
        assert rc.nominal.indices == g.best.indices and rc.nominal_cost == 0.0
        assert g.best.kappa == pytest.approx(rc.nominal.kappa * s ** (g.n_actuators / 2), rel=1e-12)
        assert rc.mac_min == pytest.approx(1.0, abs=1e-12)


@pytest.mark.slow
def test_robust_frame_over_its_779_node_pairs_equals_a_brute_force():
    """Issue 20's acceptance: robust = "worst" over the thesis frame and three scenarios that scale section
    properties, n_a = 2 over its 779 node pairs (303,031 pairs): the worst-case optimum of the exhaustive
    route (score) and of branch and bound (κ) equals a brute force of 2 × 2 minors in each model (every
    method × objective pairing is tests/test_real_bnb_robust.py's, at the engine)."""
    from cmsoc.placement.scenarios import scenario_participations

    raw = tomllib.loads((CONFIGS / "frame.toml").read_text())
    raw["search"].update(actuators=[2], robust="worst", top=3, merge_equivalent=False)
    raw["scenarios"] = [{"name": "heavy top", "scale": {"sections.top.area": 1.5}},
                        {"name": "thin members", "scale": {"sections.member.area": 0.8, "sections.member.Iz": 0.8}},
                        {"name": "stiff beams", "scale": {"sections.member.Iz": 1.25}}]
    brute = None
    for objective, method in (("score", "exhaustive"), ("kappa", "branch_and_bound")):   # (every pairing:
        raw["search"].update(method=method, objective=objective)                         # the engine's test)
        study = cmsoc.study_from_dict(raw, "frame.toml")
        res = run_search(study, with_control=False)
        g = res.groups[0]
        assert g.n_sets == 303_031 and g.status in ("exhaustive", "proven_optimal")
        if brute is None:
            c = res.candidates[3]
            models = [c.participation] + [m.participation for m in scenario_participations(study, 3, c)]
            brute = _worst_pairs(models)
        pairs, kappa, score = brute
        v = kappa if objective == "kappa" else score
        j = int(np.argmin(v))
        assert g.best.indices == tuple(int(x) for x in pairs[j])
        assert (g.best.kappa if objective == "kappa" else g.best.score) == pytest.approx(v[j], rel=1e-13)


def _worst_pairs(models):
    """Every pair's worst κ and worst score over the models, from the 2 × 2 window minors directly."""
    pairs = np.array(list(itertools.combinations(range(len(models[0])), 2)))
    K, S = [], []
    for P in models:
        a, b = P[pairs[:, 0]], P[pairs[:, 1]]
        m0 = a[:, 0] * b[:, 1] - a[:, 1] * b[:, 0]
        m1 = a[:, 1] * b[:, 2] - a[:, 2] * b[:, 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            K.append(1 / np.abs(m0))
            S.append(np.abs(np.log(np.abs(m0) / np.abs(m1))) - np.log(np.abs(m0)))
    worst = lambda x: np.where(np.isfinite(np.max(x, 0)), np.max(x, 0), np.inf)
    return pairs, worst(np.array(K)), worst(np.array(S))


# -- the gap in engineering units -----------------------------------------------------------------
@pytest.mark.slow
def test_the_gap_at_the_time_limit_is_in_kappa_and_in_nats_and_says_what_it_means_for_the_forces(mast):
    study = with_search(mast, modes=(6,), actuators=(6,), method="branch_and_bound", objective="kappa",
                        time_limit=1e-3, top=1)
    g = run_search(study, with_control=False).groups[0]
    d = g.to_dict()
    if g.status == "proven_optimal":                      # closed within a millisecond: nothing to check
        pytest.skip("the search closed before the time limit")
    assert d["gap"] == pytest.approx(g.best.kappa / d["bound"] - 1, rel=1e-12)
    assert d["gap_nats"] == pytest.approx(np.log(g.best.kappa) - np.log(d["bound"]), rel=1e-9)
    assert "forces" in d["status_text"]["objective"] and d["engine"] == "in-process"


# -- branch and bound on Dask ---------------------------------------------------------------------
@pytest.mark.slow
def test_branch_and_bound_on_two_dask_workers_proves_the_masts_optimum_as_in_process(mast, tmp_path, monkeypatch):
    """Issue 20's acceptance: `search --method branch_and_bound --workers 2` on the mast (n_m = n_a = 6):
    proven_optimal, the same κ bit for bit as in-process, the same near-optimal catalogue, the engine says
    Dask; and resumable.  (Since issue 32 a tree that closes within the 0.5 s in-process probe starts no
    cluster, as the mast does: the probe is switched off here to run the checkpointed Dask route.)"""
    import cmsoc.engine.scale_out as scale_out

    base = with_search(mast, modes=(6,), actuators=(6,), method="branch_and_bound", objective="kappa", top=1,
                       workers=2, near_optimal=0.2)
    quick = run_search(base, with_control=False, checkpoint=tmp_path / "probe").groups[0]
    if quick.engine == "in-process":          # closed within the probe (0.1 s idle; a loaded machine may need longer)
        assert any("before Dask took any task" in n for n in quick.notes)
        assert not list((tmp_path / "probe").glob("bnb_checkpoint_*.json"))
    else:
        assert quick.engine == "dask: 2 workers"
    monkeypatch.setattr(scale_out, "PROBE_SECONDS", 0.0)
    there = run_search(base, with_control=False, checkpoint=tmp_path).groups[0]
    assert there.best.kappa == quick.best.kappa and there.best.indices == quick.best.indices
    from cmsoc.placement.candidates import build_candidates

    P = build_candidates(mast.model, analysis(mast).modes_upto(6), "members", mast.actuators, 6, base.search).participation
    here = branch_and_bound(P, 6, "kappa", BnBOptions(near_optimal=0.2))    # in-process, the same candidates
    assert here.status == there.status == "proven_optimal" and P.shape == (141, 6)
    assert there.best.kappa == here.best_value and there.best.indices == here.best_set
    assert there.engine == "dask: 2 workers"
    assert there.near.complete and here.near_complete                         # the same catalogue, in order
    assert [r.indices for r in there.near.sets] == [tuple(int(x) for x in row) for row in here.near.sets]
    files = list(tmp_path.glob("bnb_checkpoint_*.json"))
    assert len(files) == 1
    again = run_search(base, with_control=False, checkpoint=tmp_path, resume=True).groups[0]
    assert again.best.kappa == here.best_value and again.status == "proven_optimal"


def test_a_task_that_fails_on_the_cluster_names_the_cluster_and_what_to_do():
    from cmsoc.errors import InputError
    from cmsoc.placement.dask_cluster import cluster_failures, remote_result

    class Failed:
        def result(self):
            raise ModuleNotFoundError("No module named 'cmsoc'")

    with pytest.raises(InputError) as err:
        remote_result(Failed(), "tcp://head:8786")
    assert err.value.field == "search.scheduler" and "same cmsoc version on every worker" in str(err.value)
    with pytest.raises(InputError) as err:
        with cluster_failures(None):
            raise ConnectionResetError("scheduler gone")
    assert err.value.field == "--workers" and "was lost" in str(err.value) and "--resume" in str(err.value)
    with pytest.raises(ZeroDivisionError):                  # our own bugs are not dressed up as the cluster's
        with cluster_failures(None):
            raise ZeroDivisionError


@pytest.mark.slow
def test_search_command_prints_and_writes_the_catalogue_and_the_robust_comparison(capsys, tmp_path):
    """`search` with near_optimal and robust = "worst": the terminal, report.md and the JSON carry the
    catalogue, the robust comparison, the engine and the gap in nats — the same numbers."""
    from helpers import BEAM, mutate, parse_json, run_cli, write_config

    text = mutate(BEAM, ("positions = 99", "positions = 40\nnear_optimal = 0.1\nrobust = \"worst\"\n"
                                           "load = \"envelope\"\nenergy = 1.0"),
                  ('case = "beam"', ""), ("actuators = [1]", "actuators = [2]"), ("modes = 2\nactuators", "modes = 3\nactuators"),
                  append='\n[[scenarios]]\nname = "heavy"\nscale = { mass = 1.1 }\n')
    path = write_config(tmp_path, text)
    code, out, err = run_cli(capsys, "search", path, "--method", "branch_and_bound", "--json", "--top", "2",
                             "--out", tmp_path / "report")     # not the default reports/ of the working folder
    assert code == 0, err
    g = parse_json(out)["groups"][0]
    assert g["robust"] == "worst over 2 models" and g["engine"] == "in-process" and g["gap_nats"] == 0.0
    near = g["near_optimal"]
    assert near["complete"] and near["count"] == len(near["sets"]) >= 1 and near["within"] == 0.1
    assert g["robust_comparison"]["nominal_cost"] == pytest.approx(0.0, abs=1e-12)
    code, out, err = run_cli(capsys, "search", path, "--method", "branch_and_bound", "--top", "2", "--out",
                             tmp_path / "rep")
    assert code == 0, err
    assert f"near-optimal: {near['count']:,} set" in out and "robust: worst case over the nominal model and 1 " in out
    md = (tmp_path / "rep" / "report.md").read_text()
    assert f"Near-optimal catalogue: {near['count']:,} set" in md and "Robust placement: worst case" in md


def test_checkpoint_rewrites_are_throttled_and_flushed():
    """A checkpoint that grows with every finished chunk is rewritten at most every CHECKPOINT_SECONDS
    (not once per chunk: chunks² bytes), and what is pending is written by flush."""
    from cmsoc.engine.checkpoint import Throttled

    writes = []
    save = Throttled(lambda: writes.append(len(writes)))
    for _ in range(1000):
        save()
    assert len(writes) == 1 and save.pending
    save.flush()
    assert len(writes) == 2 and not save.pending
    save.flush()
    assert len(writes) == 2


@pytest.mark.slow
def test_smooth_candidates_on_workers_say_how_they_ran(beam60):
    """Cluster branching is scaled out on Dask since issue 32 (engine/scale_out): with --workers on smooth
    candidates the search gives the in-process optimum, and says it closed within the in-process probe
    (no cluster started) or ran on the workers."""
    one = run_search(with_search(beam60, method="branch_and_bound", objective="kappa", actuators=(4,)),
                     with_control=False).groups[0]
    g = run_search(with_search(beam60, method="branch_and_bound", objective="kappa", actuators=(4,), workers=2),
                   with_control=False).groups[0]
    assert g.status == one.status == "proven_optimal" and g.branching in ("member", "cluster")
    assert g.best.kappa == one.best.kappa and g.best.indices == one.best.indices
    assert g.engine == "dask: 2 workers" or (g.engine == "in-process" and any("before Dask took any task" in n
                                                                              for n in g.notes))
