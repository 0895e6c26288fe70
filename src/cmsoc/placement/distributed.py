"""The exhaustive route on Dask: the prefix enumeration in chunks, on a ``dask.distributed`` cluster.

:func:`exhaustive_distributed` splits the enumeration of every n_a-subset into
contiguous ranges of the prefix enumeration (:func:`~cmsoc.placement.enumerate.chunk_plan`:
ranges of blocks, which together cover every set exactly once), scores each chunk
on a worker (:func:`~cmsoc.placement.enumerate.exhaustive_chunk`, one thread per
worker) and merges the chunks' summaries — counts, degenerate examples, Pareto
front, top-K, best κ and the blocks' plot-sample draws — exactly
(:func:`~cmsoc.placement.enumerate.merge_chunks`): the tally is the one the
in-process :func:`~cmsoc.placement.enumerate.exhaustive` gives, set for set and
bit for bit, whatever the number of workers, chunks or the order they finish in
(ties broken lexicographically, as in-process).

Where it runs
-------------
* ``scheduler=None`` (default): a local cluster of ``workers`` processes, one
  thread each, started and closed by the call;
* ``scheduler="tcp://host:8786"``: an existing cluster.  On one machine run
  ``dask scheduler`` (it listens on port 8786), on every machine that should
  work ``dask worker tcp://host:8786 --nthreads 1 --nworkers N`` (N = its cores;
  one thread per worker: the blocks are numpy-bound and single-threaded BLAS is
  fastest), with the same cmsoc version installed (``pip install 'cmsoc[dask]'``),
  then ``cmsoc-place search CONFIG --scheduler tcp://host:8786``.  Only the
  participation matrix travels to the workers, and small summaries back.

``pip install 'cmsoc[dask]'`` installs ``distributed``; it is imported only when
this route is used.

When it pays: the in-process kernel does 15–40 M sets/s on 2 threads, so problems
of a few 10^7 sets finish in seconds in-process; a local cluster costs 1–2.5 s to
start and ≈ 5–10 ms per chunk (benchmarks/dask_exhaustive.py).  The route is for
C(n, n_a) of 10^9 and more, on more cores than one machine has.

Checkpoints
-----------
With ``checkpoint=PATH`` every finished chunk's summary is added to PATH (rewritten
atomically: temporary file in the same folder, then ``os.replace``; a numpy ``.npz``
without pickles).  The file carries the problem's fingerprint — a hash of the
participation matrix, n_a, rtol, the mirror map, top_k, seed, sample size and the
chunk plan — so ``resume=True`` skips the chunks already done *of the same problem*
and refuses the checkpoint of another one.  An interrupted run resumed this way
gives exactly the result of an uninterrupted run.  Keep ``n_chunks`` (default: from
the problem size only) the same when resuming.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import time
from dataclasses import dataclass
from math import ceil, comb
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError
from ..atomic import atomic_write_bytes
from .enumerate import (EnumerationOptions, PrefixChunk, PrefixSummary, Tally, chunk_plan, exhaustive,
                        exhaustive_chunk, merge_chunks, sample_hint)
from .scoring import Scorer, Scores

MISSING_DASK = "the distributed route needs dask.distributed: pip install 'cmsoc[dask]'"
CHUNK_SETS = 1 << 22            # default chunk size (sets); the plan depends on the problem only
MIN_CHUNKS, MAX_CHUNKS = 32, 4096
WORKER_MEMORY = 4 << 30         # cap of a local worker's memory limit (a chunk needs ≲ 200 MB)
_FORMAT = "cmsoc-exhaustive-checkpoint"
_VERSION = 1


def default_chunks(n_cand: int, n_a: int) -> int:
    """Chunks of about :data:`CHUNK_SETS` sets, between 32 and 4096 (capped by the blocks)."""
    return int(min(MAX_CHUNKS, max(MIN_CHUNKS, ceil(comb(n_cand, n_a) / CHUNK_SETS))))


@dataclass(frozen=True, kw_only=True)
class DaskOptions:
    """Where and how :func:`exhaustive_distributed` runs (see its docstring for each field)."""

    scheduler: str | None = None
    workers: int = 2
    n_chunks: int | None = None
    checkpoint: str | Path | None = None
    resume: bool = False
    connect_timeout: float | None = None
    chunk: int = 1 << 20


def exhaustive_distributed(scorer: Scorer, tally: Tally, options: DaskOptions | None = None, *,
                           mirror: np.ndarray | None = None,
                           progress: Callable[[int, int], None] | None = None) -> Tally:
    """Score every n_a-subset on a Dask cluster; the same tally as ``exhaustive(scorer, tally,
    EnumerationOptions(chunk=chunk), mirror=mirror)`` (counts, degenerate examples, front, top-K,
    best κ and plot sample).

    ``options`` (:class:`DaskOptions`) holds ``scheduler``, ``workers``, ``n_chunks``, ``checkpoint``,
    ``resume``, ``connect_timeout`` and ``chunk``.  ``scheduler``: address of a running scheduler
    (``tcp://host:8786``), else a local cluster of ``workers`` processes is started and closed.
    ``n_chunks``: chunks of the enumeration (default :func:`default_chunks`).
    ``checkpoint``/``resume``: see the module docstring.
    ``progress(done_sets, total_sets)`` is called as chunks finish (and once after a resume).
    ``connect_timeout`` bounds the connection to ``scheduler`` and the wait for its first worker
    (default :data:`cmsoc.tolerances.SCHEDULER_TIMEOUT`).

    Raises :class:`~cmsoc.errors.InputError` when dask.distributed is not installed, the scheduler
    cannot be reached or has no worker, or the checkpoint belongs to another problem.
    """
    opts = DaskOptions() if options is None else options
    scheduler, workers, n_chunks = opts.scheduler, opts.workers, opts.n_chunks
    checkpoint, resume, connect_timeout, chunk = opts.checkpoint, opts.resume, opts.connect_timeout, opts.chunk
    field = "search.scheduler" if scheduler is not None else "--workers"
    if connect_timeout is None:
        from .. import tolerances
        connect_timeout = tolerances.SCHEDULER_TIMEOUT
    try:
        from distributed import Client, LocalCluster, as_completed
    except ImportError:
        raise InputError(field, MISSING_DASK) from None
    n, n_a = scorer.n_cand, scorer.n_a
    total = comb(n, n_a) if 1 <= n_a <= n else 0
    if total == 0:
        return tally
    if scorer.n_c < 0:                       # n_a > n_m: nothing to score, every set is degenerate
        return exhaustive(scorer, tally, EnumerationOptions(chunk=chunk), progress=progress, mirror=mirror)
    if scheduler is None and workers < 1:
        raise InputError("--workers", f"must be at least 1, got {workers}")
    plan = chunk_plan(n, n_a, n_chunks or default_chunks(n, n_a), chunk=chunk)
    key = fingerprint(scorer, tally, plan, mirror)
    path = Path(checkpoint) if checkpoint is not None else None
    done: dict[int, PrefixSummary] = {}
    about = _describe(scorer, tally, plan)
    if path is not None and resume and path.exists():
        done = load_checkpoint(path, key, plan, about)
    if progress and done:
        progress(_done_sets(done), total)
    todo = [p for p in plan if p.index not in done]
    if todo:
        with _client(Client, LocalCluster, scheduler, workers, connect_timeout) as client:
            hint = sample_hint(scorer, tally.top_k, mirror, seed=tally.seed)      # warm filters, exact
            remote, remote_hint = (client.scatter(x, broadcast=True, hash=False) for x in (scorer, hint))
            futures = [client.submit(_chunk_task, remote, p, tally.top_k, tally.seed,
                                     sample_size=tally.sample_size, mirror=mirror, hint=remote_hint,
                                     pure=False, priority=len(plan) - p.index) for p in todo]
            for fut in as_completed(futures, loop=client.loop):
                s = fut.result()
                done[s.chunk.index] = s
                fut.release()
                if path is not None:
                    save_checkpoint(path, key, plan, done, about)
                if progress:
                    progress(_done_sets(done), total)
    return merge_chunks(tally, scorer, done.values())


def _chunk_task(scorer, part, top_k, seed, *, sample_size, mirror, hint) -> PrefixSummary:
    """:func:`exhaustive_chunk` on a worker: one BLAS thread, and glibc malloc keeping the blocks'
    arrays (the nanny's MALLOC_TRIM_THRESHOLD_=65536 makes every block's arrays fresh mmaps: 3× slower)."""
    from ..threads import blas_threads

    _tune_malloc()
    with blas_threads(1):
        return exhaustive_chunk(scorer, part, top_k, seed, sample_size=sample_size, mirror=mirror, hint=hint)


_MALLOC_TUNED = False


def _tune_malloc() -> None:
    """glibc only, once per process: arrays < 32 MiB from the heap, trimmed beyond 64 MiB free."""
    global _MALLOC_TUNED
    if _MALLOC_TUNED:
        return
    _MALLOC_TUNED = True
    try:
        import ctypes

        libc = ctypes.CDLL("libc.so.6")
        libc.mallopt(-3, 32 << 20)             # M_MMAP_THRESHOLD
        libc.mallopt(-1, 64 << 20)             # M_TRIM_THRESHOLD
    except (OSError, AttributeError):          # not glibc: keep the allocator's defaults
        pass


def _done_sets(done) -> int:
    return sum(s.n + s.n_mirrored for s in done.values())


class _client:
    """Client of ``scheduler`` (bounded connection), or of a local cluster started for the call."""

    def __init__(self, Client, LocalCluster, scheduler, workers, timeout):
        self.args = Client, LocalCluster, scheduler, workers, timeout
        self.cluster = self.client = None

    def __enter__(self):
        Client, LocalCluster, scheduler, workers, timeout = self.args
        try:
            if scheduler is None:
                self.cluster = _local_cluster(LocalCluster, workers)
                self.client = Client(self.cluster, set_as_default=False)
            else:
                self.client = _connect(Client, scheduler, timeout)
                try:
                    self.client.wait_for_workers(1, timeout=timeout)
                except (TimeoutError, OSError):
                    raise InputError("search.scheduler", f"no worker joined the scheduler at {scheduler} "
                                     f"within {timeout:g} s") from None
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self.client

    def __exit__(self, *exc):
        for thing in (self.client, self.cluster):
            if thing is not None:
                try:
                    thing.close()
                except Exception:                   # noqa: BLE001 - closing best-effort on the way out
                    pass
        self.client = self.cluster = None
        return False


def _connect(Client, address: str, timeout: float):
    t0 = time.monotonic()
    try:
        return Client(address, timeout=timeout, set_as_default=False)
    except (OSError, TimeoutError, ValueError) as err:
        waited = time.monotonic() - t0
        raise InputError("search.scheduler", f"cannot reach the Dask scheduler at {address} "
                         f"(gave up after {waited:.1f} s, timeout {timeout:g} s): {_first_line(err)}") from None


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _local_cluster(LocalCluster, workers: int):
    from distributed.system import MEMORY_LIMIT

    return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                        silence_logs=logging.ERROR, memory_limit=min(WORKER_MEMORY, MEMORY_LIMIT // workers),
                        scheduler_kwargs={"dashboard_address": ":0"})     # no dashboard; its HTTP server
                                                                          # on a free port, not 8787


# -- fingerprint and checkpoint file --------------------------------------------------------
def fingerprint(scorer: Scorer, tally: Tally, plan: list[PrefixChunk], mirror: np.ndarray | None) -> str:
    """Hash of what determines the chunks' summaries: the participation matrix, n_a, rtol, the
    mirror map, top_k, seed, sample size and the chunk plan."""
    h = hashlib.sha256(f"{_FORMAT} {_VERSION}\n".encode())
    b = np.ascontiguousarray(scorer.b, np.float64)
    h.update(repr((b.shape, scorer.n_a, float(scorer.rtol), tally.top_k, tally.seed, tally.sample_size)).encode())
    h.update(b.tobytes())
    h.update(b"mirror:" + (b"none" if mirror is None else np.ascontiguousarray(mirror, np.int64).tobytes()))
    h.update(repr([(p.first, p.stop, p.target, p.fraction) for p in plan]).encode())
    return h.hexdigest()


def _describe(scorer: Scorer, tally: Tally, plan) -> dict:
    return {"n_cand": scorer.n_cand, "n_m": scorer.n_m, "n_a": scorer.n_a, "top_k": tally.top_k,
            "seed": tally.seed, "sample_size": tally.sample_size, "n_chunks": len(plan)}


_SCORES = ("sets", "lam", "kappa", "degenerate")


def save_checkpoint(path: Path, key: str, plan: list[PrefixChunk], done: dict[int, PrefixSummary],
                    about: dict | None = None) -> None:
    """Write the finished chunks' summaries to ``path`` (atomically); ``about``: a readable
    description of the problem, for the message that refuses another problem's checkpoint."""
    arrays = {}
    for i, s in done.items():
        p = f"c{i}_"
        arrays[p + "counts"] = np.array([s.n, s.n_mirrored, s.n_degenerate], np.int64)
        arrays[p + "degenerate_examples"] = s.degenerate_examples
        for name, sc in (("front", s.front), ("top", s.top), ("best", s.best_kappa)):
            for f in _SCORES:
                arrays[f"{p}{name}_{f}"] = getattr(sc, f) if sc is not None else np.empty((0,) * (1 + (f == "sets")))
        arrays[p + "sample_sets"], arrays[p + "sample_keys"] = s.sample_sets, s.sample_keys
        arrays[p + "sample_counts"] = s.sample_counts
    meta = {"format": _FORMAT, "version": _VERSION, "fingerprint": key, "problem": about or {},
            "plan": [[c.first, c.stop, c.n_sets] for c in plan], "done": sorted(done)}
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
    atomic_write_bytes(path, buf.getvalue())


def load_checkpoint(path: Path, key: str, plan: list[PrefixChunk], about: dict | None = None) -> dict[int, PrefixSummary]:
    """The finished chunks of ``path``; InputError if it is not a checkpoint of this problem and plan."""
    try:
        with np.load(path, allow_pickle=False) as z:
            meta = json.loads(str(z["meta"]))
            if meta.get("format") != _FORMAT:
                raise ValueError("not a checkpoint")
            arrays = {k: z[k] for k in z.files if k != "meta"}
    except (OSError, ValueError, KeyError, json.JSONDecodeError) as err:
        raise InputError("--resume", f"{path} is not a cmsoc exhaustive-search checkpoint ({_first_line(err)})") from None
    if meta.get("version") != _VERSION or meta.get("fingerprint") != key:
        raise InputError("--resume", f"{path} is the checkpoint of another problem or chunk plan "
                         f"({_difference(meta.get('problem', {}), about or {})}); delete it or run without resuming")
    out = {}
    for i in meta["done"]:
        p, c = f"c{i}_", plan[i]
        n, n_mir, n_deg = (int(v) for v in arrays[p + "counts"])
        sc = {name: Scores(arrays[f"{p}{name}_sets"].astype(np.int64).reshape(-1, c.n_a),
                           arrays[f"{p}{name}_lam"].astype(float), arrays[f"{p}{name}_kappa"].astype(float),
                           arrays[f"{p}{name}_degenerate"].astype(bool))
              for name in ("front", "top", "best")}
        best = sc["best"] if len(sc["best"].sets) else None
        out[i] = PrefixSummary(c, n, n_mir, n_deg, arrays[p + "degenerate_examples"].reshape(-1, c.n_a),
                               sc["front"], sc["top"], best, arrays[p + "sample_sets"].reshape(-1, c.n_a),
                               arrays[p + "sample_keys"], arrays[p + "sample_counts"])
    return out


def _difference(theirs: dict, ours: dict) -> str:
    diff = [f"{k} {theirs.get(k)} there, {v} here" for k, v in ours.items() if theirs.get(k) != v]
    return ", ".join(diff) if diff else "a different participation matrix, rtol or mirror map"


def discard_checkpoints(folder: Path) -> None:
    """Remove the checkpoint folder of a completed run (``search --resume`` has nothing left to resume)."""
    import shutil

    folder = Path(folder)
    if folder.is_dir() and not folder.is_symlink():
        shutil.rmtree(folder, ignore_errors=True)
