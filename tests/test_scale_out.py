"""Branch and bound that scales out (cmsoc.engine.scale_out, cmsoc.placement.bnb_dask.scale_out_bnb):
the in-process tree's open children as tasks, re-split every time slice.

Every scaled-out search must give the in-process one's best set and value exactly (κ, the score,
MESP), prove it when every task closed (pruned + scored = the size of the space), and at a stop
report a bound that still bounds the optimum.  The fast tests run the driver's pieces serially in
this process (the tasks' function itself, slices of one expansion: every child moves through the
queue); the slow ones on a real 2-worker local cluster, started once for the module."""

from __future__ import annotations

import contextlib
import math

import numpy as np
import pytest

from cmsoc.engine import solve_mesp
from cmsoc.engine import scale_out as so
from cmsoc.engine.tree import Tree
from cmsoc.placement.bnb import BnBOptions, branch_and_bound


def strip(n: int, n_m: int, seed: int) -> np.ndarray:
    """Smooth candidates (cluster branching): k cos(kπx) at n points, a seeded perturbation."""
    x = np.arange(1, n + 1) / (n + 1)
    k = np.arange(1, n_m + 1)
    return np.cos(np.pi * np.outer(x, k)) * k + 0.02 * np.random.default_rng(seed).normal(size=(n, n_m))


def covariance(n: int, seed: int) -> np.ndarray:
    a = np.random.default_rng(seed).normal(size=(n, n + 3))
    return a @ a.T / n


def serial(part_of, tree: Tree, deadline=None, *, expansions: int = 3, seconds: float = 0.0) -> float:
    """The scale-out driver's loop in this process: the tree grown by ``expansions``, its open children
    queued, each task one group of ``_slice`` (a time slice of ``seconds``: at least one expansion),
    what it leaves open queued again; the open bound as ``Tree.search`` returns it."""
    ob = tree.search(deadline, node_limit=tree.nodes + expansions)
    if ob == -np.inf:
        return ob
    part, host = part_of(tree)
    queue = so._Queue(tree)
    for g in tree.export():
        queue.push(g)
    settings = {"best_first": tree.best_first, "max_open": tree.max_open, "max_bytes": tree.max_bytes}
    runner = so.ScaleOut(None, part_of)
    while queue.children:
        groups = queue.take(max(1, queue.children // 3))
        if groups:
            runner._absorb(tree, host, queue, so._slice(part, groups, host.best(), seconds, None, settings))
    assert runner.stats.returned > 0                      # the slices did re-split
    return -np.inf


def serial_hook(**kw):
    from cmsoc.placement.bnb_dask import _kappa_part

    return lambda tree, deadline: serial(_kappa_part, tree, deadline, **kw)


CASES = [("kappa", "cluster", 0, (40, 4, 4)), ("score", "cluster", 1, (40, 5, 4)),     # (n, n_m, n_a)
         ("kappa", "member", 2, (24, 5, 5)), ("score", "member", 3, (30, 5, 4)), ("kappa", "cluster", 4, (60, 5, 5))]


@pytest.mark.parametrize("objective, branching, seed, shape", CASES)
def test_re_split_slices_in_process_give_the_in_process_optimum(objective, branching, seed, shape):
    """Slices of one expansion, every open child through the queue: the same set and value as one tree,
    proven, every set pruned or scored once."""
    n, n_m, n_a = shape
    P = strip(n, n_m, seed)
    opts = BnBOptions(branching=branching, cluster_leaves=8)
    here = branch_and_bound(P, n_a, objective, opts)
    there = branch_and_bound(P, n_a, objective, opts, search=serial_hook())
    assert here.proven and there.proven
    assert there.best_set == here.best_set and there.best_value == here.best_value
    assert there.pruned + there.scored == there.total == here.total


def test_near_optimal_catalogue_of_re_split_slices_is_the_in_process_one():
    P = np.random.default_rng(5).normal(size=(22, 4))
    opts = BnBOptions(branching="member", near_optimal=0.5)
    here = branch_and_bound(P, 3, "kappa", opts)
    there = branch_and_bound(P, 3, "kappa", opts, search=serial_hook())
    assert here.near_complete and there.near_complete
    assert np.array_equal(here.near.sets, there.near.sets) and np.array_equal(here.near.kappa, there.near.kappa)


@pytest.mark.parametrize("seed, s", [(0, 8), (1, 12), (2, 5)])
def test_mesp_re_split_slices_give_the_in_process_set(seed, s):
    from cmsoc.engine.mesp import _mesp_part

    C = covariance(26, seed)

    class Serial:
        part_of = None

        def run(self, tree, deadline, stop=None):
            return serial(_mesp_part, tree, deadline, expansions=2)

    here = solve_mesp(C, s, exhaustive_limit=0)
    there = solve_mesp(C, s, exhaustive_limit=0, scale_out=Serial())
    assert here.status == there.status == "proven_optimal"
    assert there.indices == here.indices and there.value == here.value


def test_export_then_seed_resumes_a_depth_first_tree_in_visiting_order():
    """A member tree stopped, exported and seeded into a new tree visits the same children next."""
    from cmsoc.engine.volume import MemberBranching, Space
    from cmsoc.placement.incumbent import Incumbent
    from cmsoc.placement.scoring import Scorer

    P = np.random.default_rng(9).normal(size=(30, 4))
    sc = Scorer(P, 4)
    space = Space.of(P, 4, 1, sc.idle)
    a = Tree(MemberBranching(space), Incumbent(sc, "kappa", space.scale))
    a.search(node_limit=5)
    groups = a.export()
    assert a.n_open() == 0 and sum(len(g.order) for g in groups) > 0
    admitted = [(g, int(i)) for g in groups for i in g.order if a.incumbent.admits(g.bounds[i])]
    b = Tree(a.branching, a.incumbent)
    b.seed(groups)
    assert b.n_open() == len(admitted)                       # the rest pruned on the way in, as new children
    assert b._next() == admitted[0]                           # the child the stopped tree would have visited


# -- on a real local cluster ----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def client():
    pytest.importorskip("distributed")
    from cmsoc.placement.dask_cluster import dask_client

    with dask_client(None, 2) as c:
        yield c


TUNING = {"probe": 0.0, "per_worker": 2, "slice_seconds": 0.0}     # split at once; a slice: one expansion


@pytest.mark.slow
@pytest.mark.parametrize("objective, branching, seed, shape", CASES[:4] + [("score", "auto", 5, (44, 5, 4))])
def test_two_workers_give_the_in_process_optimum(client, objective, branching, seed, shape):
    from cmsoc.placement.bnb_dask import scale_out_bnb

    n, n_m, n_a = shape
    P = strip(n, n_m, seed)
    opts = BnBOptions(branching=branching, cluster_leaves=8)
    here = branch_and_bound(P, n_a, objective, opts)
    out = scale_out_bnb(P, n_a, objective, opts, client=client, measure=True, **TUNING)
    there = out.result
    assert out.engine == "dask: 2 workers" and out.n_tasks >= 2 and out.stats.returned > 0
    assert here.proven and there.proven
    assert there.best_set == here.best_set and there.best_value == here.best_value
    assert there.pruned + there.scored == there.total
    assert max(out.stats.task_bytes) < 64 << 10                # a task ships its nodes, not the problem


@pytest.mark.slow
def test_mesp_on_two_workers_gives_the_in_process_set(client):
    C = covariance(30, 4)
    runner = so.ScaleOut(lambda: contextlib.nullcontext(client), workers=2, **TUNING)
    here = solve_mesp(C, 10, exhaustive_limit=0)
    there = solve_mesp(C, 10, exhaustive_limit=0, scale_out=runner)
    assert runner.stats.tasks >= 2 and not runner.stats.in_process
    assert here.status == there.status == "proven_optimal"
    assert there.indices == here.indices and there.value == here.value


@pytest.mark.slow
def test_a_stopped_run_reports_a_bound_below_the_optimum(client):
    """At the time limit every open child is queued or in a task: the bound still bounds the optimum κ."""
    from cmsoc.placement.bnb_dask import scale_out_bnb

    P = strip(300, 6, 7)
    full = branch_and_bound(P, 6, "kappa", BnBOptions(branching="cluster"))
    out = scale_out_bnb(P, 6, "kappa", BnBOptions(branching="cluster", time_limit=0.3), client=client, **TUNING)
    r = out.result
    assert full.proven
    if r.proven:
        pytest.skip("the search closed within 0.3 s")
    assert r.status == "time_limit" and r.bound <= full.best_value <= r.best_value
    assert math.isclose(r.gap, r.best_value / r.bound - 1)


def test_a_problem_that_closes_in_the_probe_starts_no_cluster():
    from cmsoc.placement.bnb_dask import scale_out_bnb

    def never():
        raise AssertionError("the cluster was started")

    P = np.random.default_rng(3).normal(size=(20, 4))
    here = branch_and_bound(P, 3, "kappa")
    runner = so.ScaleOut(never, None, probe=5.0)
    there = branch_and_bound(P, 3, "kappa", search=runner.run)
    assert runner.stats.in_process and runner.stats.tasks == 0
    assert there.best_set == here.best_set and there.best_value == here.best_value
    out = scale_out_bnb(P, 3, "kappa", probe=5.0, client=object())     # the client is never used
    assert out.engine == "in-process" and out.result.best_value == here.best_value


@pytest.mark.slow
def test_a_checkpointed_cluster_run_is_scaled_out_and_says_it_keeps_no_checkpoint(client, tmp_path, monkeypatch):
    """Cluster branching asked for with a checkpoint: the scale-out route (the member subtrees would not
    pay), no file written, the note in the result; the member tree keeps the resumable route (its
    in-process probe switched off: this small tree would close there and start no cluster)."""
    import cmsoc.engine.scale_out as scale_out
    from cmsoc.placement.bnb_dask import NO_CHECKPOINT_NOTE, PROBE_NOTE, branch_and_bound_distributed

    P = strip(60, 4, 8)
    ck = tmp_path / "bnb_checkpoint.json"
    here = branch_and_bound(P, 4, "kappa", BnBOptions(branching="cluster"))
    monkeypatch.setattr(scale_out, "PROBE_SECONDS", 5.0)          # this tree closes in 0.1 s; 5 s under any load
    probed = branch_and_bound_distributed(P, 4, "kappa", BnBOptions(branching="member"), checkpoint=ck,
                                          scheduler=client.scheduler.address)
    assert probed.notes == (PROBE_NOTE.format(scale_out.PROBE_SECONDS),) and not ck.exists()
    assert probed.engine == "in-process" and probed.result.best_value == here.best_value
    monkeypatch.setattr(scale_out, "PROBE_SECONDS", 0.0)
    out = branch_and_bound_distributed(P, 4, "kappa", BnBOptions(branching="cluster"), checkpoint=ck,
                                       scheduler=client.scheduler.address)
    # this small tree may still close in-process while the first tasks are prepared: then that is the note
    assert out.notes in ((NO_CHECKPOINT_NOTE,), (PROBE_NOTE.format(0.0),)) and not ck.exists()
    assert out.result.best_set == here.best_set and out.result.best_value == here.best_value
    member = branch_and_bound_distributed(P, 4, "kappa", BnBOptions(branching="member"), checkpoint=ck,
                                          scheduler=client.scheduler.address)
    assert member.notes == () and ck.exists() and member.result.best_value == here.best_value


def test_pruned_counts_past_two_to_the_63_stay_exact():
    """The 1,999-position strip at n_a = 8 stopped with OverflowError in-process: its cluster tree's leaf
    counts mix int64 arrays and Python ints (past 2⁶²), and an int64 running total of pruned leaves
    could not take a Python int beyond 2⁶³.  The counts are Python ints, summed exactly."""
    from cmsoc.engine.tree import Children

    big = 2 ** 62

    class Branching:
        def root(self, tree):
            return Children(np.array([0.0, 0.0]), np.array([big, big], dtype=np.int64), [None, None])

    class Nothing:
        def admits(self, bounds):
            return np.zeros(np.shape(bounds), dtype=bool)

    tree = Tree(Branching(), Nothing(), best_first=True)
    assert tree.search() == -np.inf
    assert tree.pruned == 2 ** 63 and isinstance(tree.pruned, int)
    tree._add(Children(np.array([0.0, 0.0]), np.array([10 ** 30, 1], dtype=object), [None, None]))
    assert tree.pruned == 2 ** 63 + 10 ** 30 + 1
