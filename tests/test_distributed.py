"""The exhaustive route on Dask (cmsoc.placement.exhaustive_dask): real local clusters, no mocks (the tests
that start one are end to end: marked slow).

Every distributed tally must equal the in-process ``exhaustive`` tally exactly: counts,
degenerate examples, Pareto front, top-K, best κ and the plot sample, array for array."""

import logging
import socket
import time

import numpy as np
import pytest

from cmsoc.errors import InputError
from cmsoc.placement.candidates import build_candidates
from cmsoc.placement.enumerate import chunk_plan, exhaustive, exhaustive_chunk, merge_chunks, sample_hint
from cmsoc.placement.tally import Tally
from cmsoc.placement.scoring import Scorer

distributed = pytest.importorskip("distributed")
from cmsoc.placement.exhaustive_dask import DaskOptions, exhaustive_distributed  # noqa: E402


def assert_same(a: Tally, b: Tally):
    for f in ("n_evaluated", "n_degenerate", "n_mirrored", "degenerate_examples"):
        assert getattr(a, f) == getattr(b, f), f
    for f in ("front", "top", "best_kappa", "sample"):
        x, y = getattr(a, f), getattr(b, f)
        if x is None or y is None:
            assert x is None and y is None, f
            continue
        for g in ("sets", "lam", "kappa", "degenerate"):
            assert np.array_equal(getattr(x, g), getattr(y, g), equal_nan=True), (f, g)


def problem(n_cand, n_m, seed, mirrored):
    rng = np.random.default_rng(seed)
    b = rng.normal(size=(n_cand, n_m))
    b[5] = 0.0                                  # an idle candidate: degenerate sets
    b[9] = 2.0 * b[11]                          # parallel candidates: degenerate pairs
    mirror = None
    if mirrored:                                # i ↔ n−1−i, the first four without an image
        mirror = np.arange(n_cand)[::-1].copy()
        mirror[:4] = -1
        mirror[-4:] = -1
    return b, mirror


CASES = [(40, 5, 2, 0, False), (60, 4, 3, 1, False), (48, 6, 3, 2, True), (44, 5, 4, 3, True), (50, 4, 4, 4, False)]


@pytest.fixture(scope="module")
def cluster():
    """A 2-worker local cluster started by the test; the function only gets its address."""
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR, scheduler_kwargs={"dashboard_address": ":0"}) as c:
        yield c.scheduler_address


@pytest.mark.slow
@pytest.mark.parametrize("n_cand, n_m, n_a, seed, mirrored", CASES)
def test_chunks_in_process_equal_exhaustive(n_cand, n_m, n_a, seed, mirrored):
    """chunk_plan + exhaustive_chunk + merge_chunks (any order, any number of chunks) = exhaustive."""
    b, mirror = problem(n_cand, n_m, seed, mirrored)
    ref = exhaustive(Scorer(b, n_a), Tally(top_k=8, seed=seed, sample_size=300), mirror=mirror)
    for n_chunks in (1, 5, 40):
        plan = chunk_plan(n_cand, n_a, n_chunks)
        assert [p.first for p in plan[1:]] == [p.stop for p in plan[:-1]] and plan[0].first == 0
        sc = Scorer(b, n_a)
        hint = sample_hint(sc, 8, mirror) if n_chunks > 1 else None
        parts = [exhaustive_chunk(sc, p, 8, seed, sample_size=300, mirror=mirror, hint=hint) for p in plan[::-1]]
        assert_same(ref, merge_chunks(Tally(top_k=8, seed=seed, sample_size=300), sc, parts))


@pytest.mark.slow
@pytest.mark.parametrize("n_cand, n_m, n_a, seed, mirrored", CASES)
def test_scheduler_address_equals_in_process(cluster, n_cand, n_m, n_a, seed, mirrored):
    b, mirror = problem(n_cand, n_m, seed, mirrored)
    ref = exhaustive(Scorer(b, n_a), Tally(top_k=10, seed=seed), mirror=mirror)
    got = exhaustive_distributed(Scorer(b, n_a), Tally(top_k=10, seed=seed), DaskOptions(scheduler=cluster, n_chunks=7),
                                 mirror=mirror)
    assert got.n_evaluated > 0 and got.n_degenerate > 0
    assert_same(ref, got)


@pytest.mark.slow
def test_frame_node_pairs_local_cluster(frame, capfd):
    """The thesis frame's 779 node pairs, C(779, 2) sets, on a local cluster the function starts itself."""
    c = build_candidates(frame.model, frame.modes, "node_pairs", frame.actuators, 3)
    ref = exhaustive(Scorer(c.participation, 2), Tally(top_k=10))
    seen = []
    capfd.readouterr()
    got = exhaustive_distributed(Scorer(c.participation, 2), Tally(top_k=10), DaskOptions(workers=2),
                                 progress=lambda d, t: seen.append((d, t)))
    assert_same(ref, got)
    assert seen[-1] == (ref.n_evaluated, ref.n_evaluated) and [d for d, _ in seen] == sorted(d for d, _ in seen)
    assert capfd.readouterr().err == ""            # the cluster's logs are silenced


@pytest.mark.slow
def test_resume_after_interruption_equals_uninterrupted(cluster, tmp_path):
    b, mirror = problem(60, 5, 7, True)
    ref = exhaustive(Scorer(b, 3), Tally(top_k=10, seed=7), mirror=mirror)
    ck = tmp_path / "search.ckpt"
    calls = []

    def stop_after_three(done, total):
        calls.append(done)
        if len(calls) == 3:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        exhaustive_distributed(Scorer(b, 3), Tally(top_k=10, seed=7), DaskOptions(scheduler=cluster, n_chunks=9,
                               checkpoint=ck), mirror=mirror, progress=stop_after_three)
    assert ck.exists() and not list(tmp_path.glob(".*.tmp"))
    resumed = []
    got = exhaustive_distributed(Scorer(b, 3), Tally(top_k=10, seed=7),
                                 DaskOptions(scheduler=cluster, n_chunks=9, checkpoint=ck, resume=True), mirror=mirror,
                                 progress=lambda d, t: resumed.append(d))
    assert resumed[0] == calls[2]                   # the three finished chunks were loaded, not rerun
    assert len(resumed) == 1 + 9 - 3
    assert_same(ref, got)
    again = exhaustive_distributed(Scorer(b, 3), Tally(top_k=10, seed=7),      # all done: nothing to run
                                   DaskOptions(scheduler=cluster, n_chunks=9, checkpoint=ck, resume=True),
                                   mirror=mirror)
    assert_same(ref, again)


@pytest.mark.slow
def test_checkpoint_of_another_problem_is_refused(cluster, tmp_path):
    ck = tmp_path / "search.ckpt"
    b, _ = problem(40, 5, 0, False)
    exhaustive_distributed(Scorer(b, 2), Tally(top_k=5), DaskOptions(scheduler=cluster, n_chunks=3, checkpoint=ck))
    other = b.copy()
    other[0, 0] += 1e-4 * abs(b).max()       # a real change (rounding-level noise is the same problem: 24 bits)
    for scorer, tally, n_chunks in ((Scorer(other, 2), Tally(top_k=5), 3), (Scorer(b, 2), Tally(top_k=6), 3),
                                    (Scorer(b, 2), Tally(top_k=5), 1)):
        with pytest.raises(InputError, match="checkpoint of another problem") as err:
            exhaustive_distributed(scorer, tally, DaskOptions(scheduler=cluster, n_chunks=n_chunks, checkpoint=ck,
                                                              resume=True))
        assert err.value.field == "--resume"
    (tmp_path / "junk").write_text("not a checkpoint")
    with pytest.raises(InputError, match="not a cmsoc exhaustive-search checkpoint"):
        exhaustive_distributed(Scorer(b, 2), Tally(top_k=5),
                               DaskOptions(scheduler=cluster, checkpoint=tmp_path / "junk", resume=True))


def test_unreachable_scheduler_is_an_input_error_quickly():
    with socket.socket() as s:                  # a free port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    address = f"tcp://127.0.0.1:{port}"
    b, _ = problem(40, 5, 0, False)
    t0 = time.monotonic()
    with pytest.raises(InputError) as err:
        exhaustive_distributed(Scorer(b, 2), Tally(top_k=5), DaskOptions(scheduler=address, connect_timeout=0.5))
    assert time.monotonic() - t0 < 0.5 + 4.0
    assert err.value.field == "search.scheduler"
    assert address in err.value.message and "0.5 s" in err.value.message


def test_without_dask_an_input_error_says_what_to_install(monkeypatch):
    import sys

    monkeypatch.setitem(sys.modules, "distributed", None)       # `import distributed` raises ImportError
    b, _ = problem(40, 5, 0, False)
    with pytest.raises(InputError, match=r"pip install 'cmsoc\[dask\]'") as err:
        exhaustive_distributed(Scorer(b, 2), Tally(top_k=5), DaskOptions(workers=2))
    assert err.value.field == "--workers"
