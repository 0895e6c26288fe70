"""Causes of the fuzzing report (issue 23), each with the fault it found reproduced for real: Dask
schedulers that do not answer, answer garbage or speak another scheme (local socket servers, a real
local cluster), checkpoints damaged or tampered with, branch and bound's counts under tiny time
limits, a top far beyond the sets and the time estimate of a long exhaustive run."""

from __future__ import annotations

import io
import json
import logging
import re
import socket
import struct
import subprocess
import sys
import tempfile
import threading
import time
from math import comb
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import cmsoc.tolerances
from cmsoc.errors import InputError
from cmsoc.engine import checkpoint as dist        # the one checkpoint module (its checksum)
from cmsoc.placement.exhaustive_dask import DaskOptions, exhaustive_distributed
from cmsoc.placement.enumerate import EnumerationOptions, exhaustive
from cmsoc.placement.tally import Tally
from cmsoc.placement.methods import METHODS, GroupProblem
from cmsoc.placement.scoring import Scorer
from cmsoc.placement.search import run_search
from cmsoc.settings import SearchSettings
from helpers import BEAM, CONFIGS, ROOT, assert_bad_input, mutate, run_cli, subprocess_env, with_search, write_config

distributed = pytest.importorskip("distributed")


def participation(n_cand: int, n_m: int, seed: int) -> np.ndarray:
    """Random participation rows with an idle candidate and a parallel pair (degenerate sets)."""
    b = np.random.default_rng(seed).normal(size=(n_cand, n_m))
    b[3] = 0.0
    b[7] = -2.0 * b[8]
    return b


def same_tally(a: Tally, b: Tally) -> None:
    for f in ("n_evaluated", "n_degenerate", "n_mirrored", "degenerate_examples"):
        assert getattr(a, f) == getattr(b, f), f
    for f in ("front", "top", "best_kappa", "sample"):
        x, y = getattr(a, f), getattr(b, f)
        assert (x is None) == (y is None), f
        if x is not None:
            for g in ("sets", "lam", "kappa", "degenerate"):
                assert np.array_equal(getattr(x, g), getattr(y, g), equal_nan=True), (f, g)


# -- 1. schedulers ------------------------------------------------------------------------------
class Server:
    """A local TCP server on a free port: ``mode`` "silent" accepts and never writes, "garbage"
    writes ``payload`` to every connection and keeps it open.  Counts the connections."""

    def __init__(self, mode: str, payload: bytes = b""):
        self.mode, self.payload, self.accepted, self.conns = mode, payload, 0, []
        self.sock = socket.socket()
        self.sock.bind(("127.0.0.1", 0))
        self.sock.listen(16)
        self.address = f"tcp://127.0.0.1:{self.sock.getsockname()[1]}"
        self.thread = threading.Thread(target=self._serve, daemon=True)
        self.thread.start()

    def _serve(self):
        while True:
            try:
                conn, _ = self.sock.accept()
            except OSError:
                return
            self.accepted += 1
            self.conns.append(conn)
            if self.mode == "garbage":
                try:
                    conn.sendall(self.payload)
                except OSError:
                    pass

    def close(self):
        self.sock.close()
        for c in self.conns:
            c.close()


@pytest.fixture
def server(request):
    s = Server(*request.param)
    yield s
    s.close()


def search_beam(tmp_path, capsys, *flags):
    return run_cli(capsys, "search", write_config(tmp_path, BEAM), "--quiet", "--out", tmp_path / "out", *flags)


@pytest.mark.slow                  # waits out the scheduler timeout
@pytest.mark.parametrize("server", [("silent",)], indirect=True)
def test_scheduler_that_accepts_and_never_answers_is_refused_in_the_timeout(server, tmp_path, capsys, monkeypatch):
    """It hung `search` (> 200 s): Dask's own bound covers the TCP connection, not the handshake."""
    monkeypatch.setattr(cmsoc.tolerances, "SCHEDULER_TIMEOUT", 1.0)      # the bound, shortened for the test
    t = time.monotonic()
    code, out, err = search_beam(tmp_path, capsys, "--workers", "1", "--scheduler", server.address)
    assert time.monotonic() - t < 1.0 + 3.0
    assert_bad_input(code, out, err, "mutant.toml", "--scheduler", server.address, "did not answer")
    assert server.accepted >= 1                         # it did connect: the probe's deadline ended it


GARBAGE = [("garbage", struct.pack("<Q", 3_543_824_036_068_086_856) + b"\x00" * 64)]       # the "3.07 EiB" frame
GARBAGE += [("garbage", np.random.default_rng(seed).bytes(4096)) for seed in range(3)]


@pytest.mark.parametrize("server", GARBAGE, indirect=True)
def test_scheduler_that_answers_garbage_is_refused(server, tmp_path, capsys, monkeypatch):
    """It ended in a MemoryError traceback ("Unable to allocate 3.07 EiB"): Dask's reader took the
    first 8 bytes for a frame length."""
    monkeypatch.setattr(cmsoc.tolerances, "SCHEDULER_TIMEOUT", 1.0)
    t = time.monotonic()
    code, out, err = search_beam(tmp_path, capsys, "--scheduler", server.address)
    assert time.monotonic() - t < 1.0 + 3.0
    assert_bad_input(code, out, err, "--scheduler", server.address)


@pytest.mark.parametrize("address, words", [
    ("tls://127.0.0.1:{port}", "tls:// needs a security configuration"),
    ("ucx://127.0.0.1:{port}", "supported: tcp://host:port"),
    ("inproc://127.0.0.1:{port}", "supported: tcp://host:port"),
    ("tcp://127.0.0.1:{port}0000", "port 1-65535"),
    ("tcp://127.0.0.1:x{port}", "port 1-65535"),
    ("tcp://127.0.0.1", "port 1-65535"),
    ("tcp://:{port}", "host name or IP address"),
    ("tcp://127.0.0.1:{port}/path", "tcp://host:port"),
])
def test_other_schemes_and_malformed_addresses_are_refused_before_connecting(address, words, tmp_path, capsys):
    """tls:// and ucx:// gave TypeError tracebacks, a malformed tcp:// a Client left to __del__."""
    s = Server("silent")
    try:
        address = address.format(port=s.address.rsplit(":", 1)[1])
        code, out, err = search_beam(tmp_path, capsys, "--scheduler", address)
        assert_bad_input(code, out, err, "mutant.toml", "--scheduler", words)
        with pytest.raises(InputError, match="search.scheduler") as e:          # the API, likewise
            exhaustive_distributed(Scorer(participation(20, 4, 0), 2), Tally(top_k=3), DaskOptions(scheduler=address))
        assert words in e.value.message
        time.sleep(0.05)
        assert s.accepted == 0                             # decided before connecting
    finally:
        s.close()
    with pytest.raises(InputError, match="search.scheduler"):                     # and in [search] itself
        SearchSettings(scheduler=address)


@pytest.mark.slow                  # a subprocess
def test_malformed_address_exits_at_once_with_one_line(tmp_path):
    """The process waited 22 s after the error line and printed a Client.__del__ traceback."""
    cfg = write_config(tmp_path, BEAM)
    t = time.monotonic()
    proc = subprocess.run([sys.executable, "-m", "cmsoc.cli", "search", str(cfg), "--quiet", "--out",
                           str(tmp_path / "out"), "--scheduler", "tcp://localhost:abc"],
                          capture_output=True, text=True, env=subprocess_env(), cwd=ROOT, timeout=60)
    took = time.monotonic() - t
    assert proc.returncode == 2 and proc.stdout == "", proc.stderr
    assert proc.stderr.count("\n") == 1 and proc.stderr.startswith("error: mutant.toml: --scheduler:"), proc.stderr
    assert took < 15, f"{took:.1f} s"                   # start-up, not the 20 s a stray client's close waits


@pytest.mark.slow                  # a Dask cluster
def test_real_scheduler_still_runs_within_one_deadline(cluster):
    """The probe lets a real scheduler through (and the result is the in-process one)."""
    b = participation(30, 4, 1)
    ref = exhaustive(Scorer(b, 2), Tally(top_k=5))
    same_tally(ref, exhaustive_distributed(Scorer(b, 2), Tally(top_k=5), DaskOptions(scheduler=cluster, n_chunks=3,
                                                                                       connect_timeout=5.0)))


@pytest.mark.slow                  # a Dask cluster
def test_a_worker_address_is_not_a_scheduler(cluster):
    client = distributed.Client(cluster, set_as_default=False)
    try:
        worker = next(iter(client.scheduler_info()["workers"]))
    finally:
        client.close()
    with pytest.raises(InputError, match="is not a Dask scheduler"):
        exhaustive_distributed(Scorer(participation(20, 4, 0), 2), Tally(top_k=3),
                               DaskOptions(scheduler=worker, connect_timeout=3.0))


def scratch_left(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir())


@pytest.mark.slow                  # starts a Dask cluster
def test_local_cluster_leaves_no_scratch_space(tmp_path, monkeypatch):
    """dask-scratch-space was left in $TMPDIR after every local-cluster run."""
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))          # $TMPDIR of this process and its workers
    b = participation(30, 4, 2)
    got = exhaustive_distributed(Scorer(b, 2), Tally(top_k=5), DaskOptions(workers=1, n_chunks=2))
    same_tally(exhaustive(Scorer(b, 2), Tally(top_k=5)), got)
    assert scratch_left(tmp) == []


@pytest.mark.slow                  # starts a Dask cluster
def test_interrupted_local_cluster_leaves_no_scratch_space(tmp_path, monkeypatch):
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    monkeypatch.setattr(tempfile, "tempdir", str(tmp))

    def interrupt(done, total):
        assert any(tmp.iterdir())                   # the cluster's scratch folder is there while it runs
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        exhaustive_distributed(Scorer(participation(30, 4, 3), 2), Tally(top_k=5), DaskOptions(workers=1, n_chunks=4),
                               progress=interrupt)
    assert scratch_left(tmp) == []


# -- 2. checkpoints -----------------------------------------------------------------------------
@pytest.fixture(scope="module")
def cluster():
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1, processes=True, dashboard_address=None,
                                  silence_logs=logging.ERROR, scheduler_kwargs={"dashboard_address": ":0"}) as c:
        yield c.scheduler_address


CK_B = participation(36, 5, 4)


@pytest.fixture(scope="module")
def checkpoint(cluster, tmp_path_factory):
    """A complete checkpoint of C(36, 3) sets in 5 chunks, and the in-process tally it must give."""
    path = tmp_path_factory.mktemp("ck") / "run.npz"
    exhaustive_distributed(Scorer(CK_B, 3), Tally(top_k=6), DaskOptions(scheduler=cluster, n_chunks=5, chunk=500,
                                                                         checkpoint=path))
    meta, _ = read_npz(path.read_bytes())
    assert meta["done"] == [0, 1, 2, 3, 4]
    return path.read_bytes(), exhaustive(Scorer(CK_B, 3), Tally(top_k=6), EnumerationOptions(chunk=500))


def resume(path: Path, cluster=None) -> Tally:
    return exhaustive_distributed(Scorer(CK_B, 3), Tally(top_k=6), DaskOptions(scheduler=cluster, n_chunks=5, chunk=500,
                                                                                 checkpoint=path, resume=True))


def read_npz(data: bytes) -> tuple[dict, dict]:
    with np.load(io.BytesIO(data), allow_pickle=False) as z:
        return json.loads(str(z["meta"])), {k: z[k] for k in z.files if k != "meta"}


def write_npz(path: Path, meta: dict, arrays: dict, *, checksum: bool = True) -> Path:
    """The checkpoint ``path`` with ``meta`` and ``arrays``; ``checksum``: recomputed (a tampering
    that knows the format), else the old one kept."""
    if checksum:
        meta = dict(meta, checksum=dist._checksum(meta, arrays))
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
    path.write_bytes(buf.getvalue())
    return path


@pytest.mark.slow
def test_intact_checkpoint_resumes_to_the_uninterrupted_result(checkpoint, tmp_path):
    data, ref = checkpoint
    path = tmp_path / "run.npz"
    path.write_bytes(data)
    same_tally(ref, resume(path))               # every chunk done: no cluster needed


def refused(path: Path, *words: str) -> str:
    with pytest.raises(InputError) as e:
        resume(path)
    assert e.value.field == "--resume" and str(path) in e.value.message, e.value
    for w in words:
        assert w in e.value.message, e.value.message
    return e.value.message


@pytest.mark.parametrize("damage, words", [
    (lambda d: b"", ["an empty file"]),
    (lambda d: d[: len(d) // 2], ["not a cmsoc exhaustive-search checkpoint"]),
    (lambda d: d[:-40], ["not a cmsoc exhaustive-search checkpoint"]),
    (lambda d: b"PK\x03\x04" + bytes(200), ["not a cmsoc exhaustive-search checkpoint"]),
    (lambda d: np.lib.format.magic(1, 0) + bytes(100), ["not a cmsoc exhaustive-search checkpoint"]),
])
def test_unreadable_checkpoint_is_refused(checkpoint, tmp_path, damage, words):
    """Truncated files gave tracebacks; a 0-byte one exited 130 "interrupted" (click took its EOFError
    for Ctrl-D)."""
    path = tmp_path / "run.npz"
    path.write_bytes(damage(checkpoint[0]))
    refused(path, *words)


def test_values_tampered_under_a_valid_fingerprint_are_refused(checkpoint, tmp_path):
    """They were accepted and changed the result without a word."""
    meta, arrays = read_npz(checkpoint[0])
    first = meta["done"][0]
    arrays[f"c{first}_top_kappa"] = arrays[f"c{first}_top_kappa"] * 0.5          # a better κ than there is
    path = write_npz(tmp_path / "run.npz", meta, arrays, checksum=False)
    refused(path, "does not match its checksum")
    meta2 = dict(meta, done=meta["done"][:-1])                       # a chunk dropped from the list only
    refused(write_npz(tmp_path / "run.npz", meta2, arrays, checksum=False), "does not match its checksum")


def chunk_with_degenerate_sets(meta, arrays) -> int:
    return max(meta["done"], key=lambda i: arrays[f"c{i}_counts"][2])


def edit(key: str, fn):
    def apply(meta, arrays):
        name = f"c{chunk_with_degenerate_sets(meta, arrays)}_{key}"
        arrays[name] = fn(arrays[name])
    return apply


def drop(key: str):
    def apply(meta, arrays):
        del arrays[f"c{chunk_with_degenerate_sets(meta, arrays)}_{key}"]
    return apply


def meta_edit(**changes):
    def apply(meta, arrays):
        meta.update({k: v(meta) for k, v in changes.items()})
    return apply


@pytest.mark.parametrize("tamper, words", [
    (drop("top_kappa"), "the array top_kappa is missing"),
    (drop("counts"), "the array counts is missing"),
    (edit("top_sets", lambda a: a.reshape(-1)), "top_sets is int64 of shape"),
    (edit("sample_keys", lambda a: a.astype(np.float32)), "sample_keys is float32"),
    (edit("front_lam", lambda a: np.r_[a, 1.0]), "front_lam is float64 of shape"),
    (edit("top_sets", lambda a: np.where(a == a.max(), 36, a)), "increasing indices of the 36 candidates"),
    (edit("top_sets", lambda a: -a), "increasing indices"),
    (edit("top_sets", lambda a: a[:, ::-1].copy()), "increasing indices"),
    (edit("top_kappa", lambda a: np.where(np.arange(len(a)) == 0, np.nan, a)), "finite positive"),
    (edit("front_lam", lambda a: -a), "finite positive"),
    (edit("best_kappa", lambda a: a * 10), "best κ is not the least"),
    (edit("counts", lambda a: a + np.array([1, 0, 0])), "do not add up"),
    (edit("counts", lambda a: np.array([a[0], a[1], a[0] + 1])), "do not add up"),
    (edit("sample_keys", lambda a: a + 1.0), "plot sample"),
    (edit("sample_counts", lambda a: a + 1), "plot sample"),
    (edit("degenerate_examples", lambda a: a[:0]), "degenerate examples"),
    (meta_edit(done=lambda m: m["done"] + [m["done"][0]]), "listed as finished twice"),
    (meta_edit(done=lambda m: m["done"] + [99]), "not one of the plan's"),
    (meta_edit(done=lambda m: m["done"][:1] + ["1"]), "not a list of chunk numbers"),
    (meta_edit(done=lambda m: m["done"][1:]), "belongs to no finished chunk"),
    (meta_edit(version=lambda m: 1), "another version of cmsoc"),
])
def test_damaged_checkpoint_content_is_refused_naming_the_file(checkpoint, tmp_path, tamper, words):
    """Missing, reshaped, out-of-range, NaN arrays gave tracebacks (IndexError, ValueError) or a
    wrong result; the content is now checked even under a correct checksum."""
    meta, arrays = read_npz(checkpoint[0])
    tamper(meta, arrays)
    refused(write_npz(tmp_path / "run.npz", meta, arrays), words)


def test_checkpoint_path_that_is_a_folder_or_under_a_file_is_refused(tmp_path):
    b = participation(20, 4, 5)
    folder = tmp_path / "run.npz"
    folder.mkdir()
    for resume_ in (True, False):
        with pytest.raises(InputError, match="is a folder, not a file"):
            exhaustive_distributed(Scorer(b, 2), Tally(top_k=3), DaskOptions(workers=1, checkpoint=folder, resume=resume_))
    blocker = tmp_path / "file"
    blocker.write_text("x")
    with pytest.raises(InputError, match="is a file, not a folder") as e:
        exhaustive_distributed(Scorer(b, 2), Tally(top_k=3),
                               DaskOptions(workers=1, checkpoint=blocker / "sub" / "run.npz", resume=True))
    assert e.value.field == "--resume" and str(blocker) in e.value.message


def test_cli_resume_from_a_bad_checkpoint_is_one_error_line(tmp_path, capsys):
    """Through the command: a 0-byte checkpoint (was: exit 130 "interrupted") and a checkpoint folder
    that is a file (was: a traceback) are bad input naming --resume and the file."""
    ck = tmp_path / ".out.checkpoint"
    ck.mkdir()
    (ck / "checkpoint_nm2_na1.npz").write_bytes(b"")
    code, out, err = search_beam(tmp_path, capsys, "--resume")
    assert_bad_input(code, out, err, "mutant.toml", "--resume", "checkpoint_nm2_na1.npz", "an empty file")
    (ck / "checkpoint_nm2_na1.npz").unlink()
    ck.rmdir()
    ck.write_text("not a folder")
    code, out, err = search_beam(tmp_path, capsys, "--resume")
    assert_bad_input(code, out, err, "mutant.toml", "--resume", ".out.checkpoint", "is a file, not a folder")


# -- 3. branch and bound's counts ---------------------------------------------------------------
def bnb_count(b: np.ndarray, n_a: int, time_limit, objective="score", mirror=None, require=()) -> tuple[int, int]:
    """(sets counted as evaluated, sets of the space) of the branch_and_bound method, as the group
    reports them (tally.n_evaluated + the certificate's n_scored)."""
    opts = SearchSettings(modes=(b.shape[1],), actuators=(n_a,), objective=objective, top=3)
    problem = GroupProblem(Scorer(b, n_a), n_a, opts.method_role, time_limit, tuple(require), mirror)
    tally = Tally(top_k=3)
    cert = METHODS["branch_and_bound"](problem, tally)
    return tally.n_evaluated + cert.n_scored, problem.n_sets


def mirror_map(n: int) -> np.ndarray:
    """Candidates 3 ↔ 4, 5 ↔ 6, …; the first three (and an odd last one) without an image."""
    m = -np.ones(n, np.int64)
    for i in range(3, n - 1, 2):
        m[i], m[i + 1] = i + 1, i
    return m


@pytest.mark.slow                  # 24 searches (the hypothesis version below is the quick one)
@pytest.mark.parametrize("time_limit", [1e-9, 1e-4, None])
@pytest.mark.parametrize("objective", ["score", "kappa"])
@pytest.mark.parametrize("n_cand, n_m, n_a, mirror, require", [
    (40, 4, 1, False, ()),      # a small space: the local search enumerates it, branch and bound rescores
    (40, 4, 2, True, ()),       # ... with mirror images skipped (branch and bound does not skip them)
    (90, 5, 3, False, ()),      # C(90, 3) = 117,480: the local search samples, branch and bound goes on
    (60, 5, 3, False, (11,)),   # required candidates: branch and bound alone
])
def test_branch_and_bound_never_counts_more_sets_than_there_are(time_limit, objective, n_cand, n_m, n_a, mirror,
                                                              require):
    """With --time-limit 1e-6 the mast reported 143 of 141 sets evaluated (and 9,872 of 9,870): the
    best set was added to the tally a second time and the leaves the local search had scored
    counted again."""
    b = participation(n_cand, n_m, n_cand + n_a)
    n, total = bnb_count(b, n_a, time_limit, objective, mirror_map(n_cand) if mirror else None, require)
    assert 0 < n <= total
    if comb(n_cand, n_a) <= 20_000 and not mirror:
        assert n == total                     # every set scored, each once


@settings(max_examples=15, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(time_limit=st.floats(1e-9, 3e-3), seed=st.integers(0, 10_000), n_a=st.integers(1, 3),
       objective=st.sampled_from(["score", "kappa"]))
@pytest.mark.slow
def test_branch_and_bound_counts_hypothesis(time_limit, seed, n_a, objective):
    n, total = bnb_count(participation(60, 4, seed), n_a, time_limit, objective)
    assert 0 < n <= total


def test_tiny_time_limit_through_the_search(beam):
    """The search's group line: every one of the beam's 99 sets evaluated, not 101."""
    g = run_search(with_search(beam, method="branch_and_bound", time_limit=1e-6), with_control=False).groups[0]
    assert g.n_evaluated == g.n_sets == 99


# -- 4. a top beyond the sets, and the estimate of a long run -----------------------------------
def test_top_beyond_the_sets_means_all_of_them(beam):
    g = run_search(with_search(beam, top=10**6), with_control=False).groups[0]
    assert len(g.top) == g.n_sets - g.n_degenerate == 99 - 1           # every set that can be ranked


@pytest.mark.parametrize("flag, config_edit, field, words", [
    (["--top", "1000000"], None, "--top", "every one of its 77,028 sets in group n_m = 3, n_a = 2"),
    (["--top", "5000"], None, "--top", "its best 5,000 sets in group n_m = 3, n_a = 2"),
    ([], ("top = 10\n", "top = 10\ncheck_top = 2000\n"), "search.check_top", "its best 2,000 sets"),
])
def test_top_whose_checks_would_take_minutes_is_refused_before_any_work(flag, config_edit, field, words, tmp_path,
                                                                          capsys):
    """`search --top 1000000` ran past 90 s (the mast: 9,870 and 457,310 control-stage checks)."""
    text = (CONFIGS / "frame.toml").read_text(encoding="utf-8")
    if config_edit:
        text = mutate(text, config_edit)
    t = time.monotonic()
    code, out, err = run_cli(capsys, "search", write_config(tmp_path, text), "--quiet", "--out", tmp_path / "o", *flag)
    assert_bad_input(code, out, err, "mutant.toml", field, words, f"at most {cmsoc.tolerances.MAX_CHECKED_SETS:,}")
    assert time.monotonic() - t < 10                   # refused at the first group, before it is scored
    assert not (tmp_path / "o").exists()


def test_warm_filters_give_the_cold_enumeration_exactly(monkeypatch):
    """The in-process enumeration now starts from a sample's filters (for a steady, measurable rate):
    the tally is the cold one, set for set, sample included."""
    import cmsoc.placement.enumerate as enumerate_

    b = participation(70, 5, 6)
    for n_a, m in ((3, None), (3, mirror_map(70)), (4, None)):
        cold = exhaustive(Scorer(b, n_a), Tally(top_k=7, sample_size=500), mirror=m)
        monkeypatch.setattr(enumerate_, "WARM_FROM", 1)
        warm = exhaustive(Scorer(b, n_a), Tally(top_k=7, sample_size=500), mirror=m)
        monkeypatch.undo()
        same_tally(cold, warm)


@pytest.mark.slow
def test_exhaustive_time_estimate_is_measured_within_a_factor_two(beam, monkeypatch):
    """The estimate said 1,569 s for a 53 s run: it timed a separate slice, which for n_a = 2 was the
    whole enumeration, unfiltered, and divided by the slice's nominal share.  Now the run times itself."""
    import cmsoc.placement.methods as methods

    monkeypatch.setattr(methods, "ESTIMATE_ABOVE", 10**6)
    monkeypatch.setattr(methods, "ESTIMATE_AFTER", 0.5)
    notes, times = [], []

    class Progress:
        def note(self, text):
            notes.append(text)
            times.append(time.perf_counter())

        def __call__(self, label, done, total):
            if notes and done == total:
                times.append(time.perf_counter())

    study = with_search(beam, positions=12000, actuators=(2,), method="exhaustive")     # C(12000, 2) = 72 M sets
    g = run_search(study, with_control=False, progress=Progress()).groups[0]
    assert g.n_evaluated == comb(12000, 2) and len(notes) == 1, notes
    said, unit = re.search(r"\((\S+) (s|min) more\)", notes[0]).groups()
    took = times[-1] - times[0]                     # from the note to the last set scored
    assert 0.5 <= float(said) * (60 if unit == "min" else 1) / took <= 2.0, (notes[0], took)


def test_in_process_main_keeps_numerical_warnings_off_stderr_and_restores_the_filters(capsys):
    """main(argv) in a notebook or test: a RuntimeWarning raised during the run does not reach stderr, and
    the caller's warning filters are the same afterwards."""
    import warnings

    from cmsoc import cli

    before = list(warnings.filters)
    real = cli._command

    def noisy():
        command = real()

        def run(**kw):
            import numpy as np
            np.log(np.zeros(1))                       # RuntimeWarning: divide by zero
            return command(**kw)
        return run

    cli._command = noisy
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            inside = list(warnings.filters)
            code = cli.main(["modes", str(CONFIGS / "gantry.toml")])
            after = list(warnings.filters)
    finally:
        cli._command = real
    assert code == 0 and capsys.readouterr().err == ""
    assert not [w for w in caught if issubclass(w.category, RuntimeWarning)]      # shown nowhere
    assert after == inside and list(warnings.filters) == before                  # the caller's filters kept
