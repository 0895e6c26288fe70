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
chunk plan — and a SHA-256 checksum of its own content, so ``resume=True`` skips the
chunks already done *of the same problem* and refuses the checkpoint of another one.
Before a chunk is taken from it, the whole file is validated (:func:`load_checkpoint`):
checksum, fingerprint, every array's presence, type and shape, candidate indices in
range, finite positive λ and κ, sample keys in [0, 1), counts that add up to the
chunk's sets, no chunk twice.  A checkpoint that fails any of these is refused with
InputError (``--resume``) naming the file, never half used: resuming promises the
result of an uninterrupted run, and a damaged file could only break that promise.
An interrupted run resumed this way gives exactly the result of an uninterrupted run.
Keep ``n_chunks`` (default: from the problem size only) the same when resuming.

Connecting
----------
A scheduler address is checked before anything connects (:func:`cmsoc.settings.scheduler_address`:
``tcp://host:port`` only).  Then a probe of our own, in a thread with a deadline, does the
comm handshake and asks the scheduler who it is — Dask's own connect bounds the TCP
connection only, so an address that accepts and never answers would hang it, and one that
answers garbage would end in Dask's reader (a MemoryError for a bogus frame length).  Only
an address that answered as a Dask scheduler gets a :class:`distributed.Client`; the probe,
the client and the wait for the first worker share one deadline (``connect_timeout``).

A local cluster keeps its scratch space (``dask-scratch-space``) in a temporary folder of
its own, removed when the cluster is closed — also after an error or an interrupt.
"""

from __future__ import annotations

import hashlib
import io
import json
import logging
import shutil
import tempfile
import time
from dataclasses import dataclass
from math import ceil, comb
from pathlib import Path
from typing import Callable

import numpy as np

from ..errors import InputError
from ..atomic import atomic_write_bytes
from ..settings import short
from ..tolerances import CHECKPOINT_RTOL, rounded_bytes
from .enumerate import (EnumerationOptions, PrefixChunk, PrefixSummary, Tally, chunk_plan, exhaustive,
                        exhaustive_chunk, merge_chunks, sample_hint)
from .scoring import Scorer, Scores
from .tally import empty_scores

MISSING_DASK = "the distributed route needs dask.distributed: pip install 'cmsoc[dask]'"
CHUNK_SETS = 1 << 22            # default chunk size (sets); the plan depends on the problem only
MIN_CHUNKS, MAX_CHUNKS = 32, 4096
CHECKPOINT_SECONDS = 1.0       # the least wait between two rewrites of a checkpoint (Throttled)
WORKER_MEMORY = 4 << 30         # cap of a local worker's memory limit (a chunk needs ≲ 200 MB)
_FORMAT = "cmsoc-exhaustive-checkpoint"
_VERSION = 2                    # 2: with the checksum of the content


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
    ``connect_timeout`` bounds reaching ``scheduler``, its answer and the wait for its first worker,
    together (default :data:`cmsoc.tolerances.SCHEDULER_TIMEOUT`).

    Raises :class:`~cmsoc.errors.InputError` when dask.distributed is not installed, the scheduler
    address is not ``tcp://host:port``, the scheduler cannot be reached, does not answer as one or
    has no worker, or the checkpoint is not a valid checkpoint of this problem.
    """
    opts = DaskOptions() if options is None else options
    scheduler, workers, n_chunks = opts.scheduler, opts.workers, opts.n_chunks
    checkpoint, resume, connect_timeout, chunk = opts.checkpoint, opts.resume, opts.connect_timeout, opts.chunk
    field = "search.scheduler" if scheduler is not None else "--workers"
    if connect_timeout is None:
        from .. import tolerances
        connect_timeout = tolerances.SCHEDULER_TIMEOUT
    if scheduler is not None:
        from ..settings import scheduler_address
        scheduler_address(scheduler)                 # the scheme, host and port, before anything connects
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
    if path is not None:
        _check_checkpoint_folder(path, resume)
        if resume and (path.exists() or path.is_symlink()):
            done = load_checkpoint(path, key, plan, about, scorer)
    if progress and done:
        progress(_done_sets(done), total)
    todo = [p for p in plan if p.index not in done]
    if todo:
        with cluster_failures(scheduler), _client(Client, LocalCluster, scheduler, workers, connect_timeout) as client:
            hint = sample_hint(scorer, tally.top_k, mirror, seed=tally.seed)      # warm filters, exact
            remote, remote_hint = (client.scatter(x, broadcast=True, hash=False) for x in (scorer, hint))
            futures = [client.submit(_chunk_task, remote, p, tally.top_k, tally.seed,
                                     sample_size=tally.sample_size, mirror=mirror, hint=remote_hint,
                                     pure=False, priority=len(plan) - p.index) for p in todo]
            save = Throttled(lambda: save_checkpoint(path, key, plan, done, about) if path is not None else None)
            try:
                for fut in as_completed(futures, loop=client.loop):
                    s = remote_result(fut, scheduler)
                    done[s.chunk.index] = s
                    fut.release()
                    save()
                    if progress:
                        progress(_done_sets(done), total)
            finally:
                save.flush()                 # also on Ctrl-C: every finished chunk is in the checkpoint
    return merge_chunks(tally, scorer, done.values())


class Throttled:
    """A checkpoint rewrite that runs at most as often as its own cost allows: after a write of w
    seconds the next one waits max(CHECKPOINT_SECONDS, 4w), so rewriting a file that grows with every
    finished chunk costs at most a fifth of the run (not chunks² writes); :meth:`flush` writes what is
    pending (at the end, and on the way out of an interrupted run).  A run killed outright loses at
    most the chunks of the last wait, which a resumed run computes again."""

    def __init__(self, write: Callable[[], None]):
        self.write, self.next, self.pending = write, 0.0, False

    def __call__(self) -> None:
        now = time.monotonic()
        if now < self.next:
            self.pending = True
            return
        self.write()
        took = time.monotonic() - now
        self.next, self.pending = now + max(CHECKPOINT_SECONDS, 4 * took), False

    def flush(self) -> None:
        if self.pending:
            self.write()
            self.pending = False


def _lost(err: BaseException) -> bool:
    """A connection to the scheduler or a worker lost (not a bug of ours)."""
    name = type(err).__name__
    return isinstance(err, (OSError, TimeoutError)) or "Comm" in name or "Killed" in name or "Cancelled" in name


def cluster_error(err: BaseException, scheduler: str | None) -> InputError:
    """The InputError that says a run on Dask failed on the cluster's side: ``err`` raised by a task
    (a worker without cmsoc, or another version) or a connection lost, naming where it ran — the
    input it names is the cluster, which the user set up."""
    where = f"the Dask cluster at {scheduler}" if scheduler else "the local Dask cluster"
    field = "search.scheduler" if scheduler else "--workers"
    if _lost(err):
        hint = "the scheduler or a worker was lost; start them again (--resume continues from the checkpoint)"
    else:
        hint = "install the same cmsoc version on every worker (pip install 'cmsoc[dask]')"
    return InputError(field, f"the search failed on {where} ({type(err).__name__}: {_first_line(err)}): {hint}")


def remote_result(fut, scheduler: str | None):
    """A finished task's value; whatever the task raised but cmsoc's own errors is a
    :func:`cluster_error` (cmsoc's errors pass as they are)."""
    from ..errors import CmsocError

    try:
        return fut.result()
    except CmsocError:
        raise
    except Exception as err:                  # noqa: BLE001 - raised on a worker: said once, with its place
        raise cluster_error(err, scheduler) from None


class cluster_failures:
    """A connection to the cluster lost while a route runs on Dask is a :func:`cluster_error`
    (everything else passes)."""

    def __init__(self, scheduler: str | None):
        self.scheduler = scheduler

    def __enter__(self):
        return self

    def __exit__(self, kind, err, tb):
        if isinstance(err, Exception) and _lost(err) and not isinstance(err, InputError):
            raise cluster_error(err, self.scheduler) from None
        return False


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
    """Client of ``scheduler`` (probed, then connected, within ``timeout`` together), or of a local
    cluster started for the call in a scratch folder of its own (removed on the way out)."""

    def __init__(self, Client, LocalCluster, scheduler, workers, timeout):
        self.args = Client, LocalCluster, scheduler, workers, timeout
        self.cluster = self.client = self.scratch = None

    def __enter__(self):
        Client, LocalCluster, scheduler, workers, timeout = self.args
        try:
            if scheduler is None:
                self.scratch = tempfile.mkdtemp(prefix="cmsoc-dask-")
                self.cluster = _local_cluster(LocalCluster, workers, self.scratch)
                self.client = Client(self.cluster, set_as_default=False)
            else:
                deadline = time.monotonic() + timeout
                self.client = _connect(Client, scheduler, timeout)
                try:
                    self.client.wait_for_workers(1, timeout=max(deadline - time.monotonic(), 0.1))
                except (TimeoutError, OSError):
                    raise InputError("search.scheduler", f"no worker joined the scheduler at {scheduler} "
                                     f"within {timeout:g} s") from None
        except BaseException:
            self.__exit__(None, None, None)
            raise
        return self.client

    def __exit__(self, *exc):
        try:
            for thing in (self.client, self.cluster):
                if thing is not None:
                    try:
                        thing.close()
                    except Exception:               # noqa: BLE001 - closing best-effort on the way out
                        pass
        finally:
            if self.scratch is not None:           # the workers' dask-scratch-space, also after Ctrl-C
                shutil.rmtree(self.scratch, ignore_errors=True)
            self.client = self.cluster = self.scratch = None
        return False


def _connect(Client, address: str, timeout: float):
    """A client of the scheduler at ``address``, which the probe found answering as one (InputError
    otherwise), all within ``timeout``."""
    t0 = time.monotonic()
    with _quiet_dask():
        _probe(address, timeout)
        left = max(timeout - (time.monotonic() - t0), 0.1)
        try:
            return Client(address, timeout=left, set_as_default=False)
        except Exception as err:                    # noqa: BLE001 - it answered the probe, then failed
            raise _unreachable(address, t0, timeout, err) from None


def _probe(address: str, timeout: float) -> dict:
    """The scheduler's identity, asked over a comm of our own in a thread with a deadline: the
    handshake and one request, both bounded (InputError when there is no answer in ``timeout``,
    no connection, or an answer that is not a Dask scheduler's)."""
    import asyncio
    import threading

    from distributed.comm import connect
    from distributed.core import send_recv

    async def ask():
        comm = await connect(address, timeout=timeout)
        try:
            return await send_recv(comm, op="identity")
        finally:
            comm.abort()

    out: dict = {}

    def run():
        try:
            out["info"] = asyncio.run(asyncio.wait_for(ask(), timeout))
        except BaseException as err:                # noqa: BLE001 - handed to the caller below
            out["error"] = err

    t0 = time.monotonic()
    thread = threading.Thread(target=run, name="cmsoc-scheduler-probe", daemon=True)
    thread.start()
    thread.join(timeout + 1.0)                      # wait_for ends it at the deadline; the second is slack
    err, info = out.get("error"), out.get("info")
    if thread.is_alive() or isinstance(err, (asyncio.TimeoutError, TimeoutError)):
        raise InputError("search.scheduler", f"{address} accepted the connection but did not answer as a Dask "
                         f"scheduler within {timeout:g} s (is it a Dask scheduler's address and port?)")
    if isinstance(err, OSError):
        raise _unreachable(address, t0, timeout, err)
    if err is not None:
        raise InputError("search.scheduler", f"{address} answered, but not in Dask's protocol "
                         f"({type(err).__name__} reading its reply): is it a Dask scheduler's address and port?")
    kind = info.get("type") if isinstance(info, dict) else None
    if kind != "Scheduler":
        raise InputError("search.scheduler", f"{address} is not a Dask scheduler (it answered as "
                         f"{kind or 'something else'}): give the scheduler's address, port 8786 by default")
    return info


def _unreachable(address: str, t0: float, timeout: float, err: BaseException) -> InputError:
    return InputError("search.scheduler", f"cannot reach the Dask scheduler at {address} (gave up after "
                      f"{time.monotonic() - t0:.1f} s, timeout {timeout:g} s): {_first_line(err)}")


class _quiet_dask:
    """Dask's loggers silenced while connecting: a failure is reported once, as an InputError."""

    def __enter__(self):
        self.logger = logging.getLogger("distributed")
        self.level = self.logger.level
        self.logger.setLevel(logging.CRITICAL + 1)

    def __exit__(self, *exc):
        self.logger.setLevel(self.level)
        return False


def _first_line(err: BaseException) -> str:
    text = str(err).strip().splitlines()
    return text[0] if text else type(err).__name__


def _local_cluster(LocalCluster, workers: int, scratch: str):
    """``workers`` processes of one thread; the scheduler's and the workers' scratch space in
    ``scratch`` (Dask's default is ``$TMPDIR/dask-scratch-space``, left behind)."""
    import dask
    from distributed.system import MEMORY_LIMIT

    with dask.config.set({"temporary-directory": scratch}):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            silence_logs=logging.ERROR, memory_limit=min(WORKER_MEMORY, MEMORY_LIMIT // workers),
                            local_directory=scratch,
                            scheduler_kwargs={"dashboard_address": ":0"})     # no dashboard; its HTTP server
                                                                              # on a free port, not 8787


# -- fingerprint and checkpoint file --------------------------------------------------------
def fingerprint(scorer: Scorer, tally: Tally, plan: list[PrefixChunk], mirror: np.ndarray | None) -> str:
    """Hash of what determines the chunks' summaries: the participation matrix (rounded,
    :func:`~cmsoc.tolerances.rounded_bytes`), n_a, rtol, the mirror map, top_k, seed, sample size and
    the chunk plan."""
    h = hashlib.sha256(f"{_FORMAT} {_VERSION}\n".encode())
    b = np.ascontiguousarray(scorer.b, np.float64)
    h.update(repr((b.shape, scorer.n_a, float(scorer.rtol), tally.top_k, tally.seed, tally.sample_size)).encode())
    h.update(rounded_bytes(b))                     # rounded: another BLAS kernel's last bits are the same problem
    h.update(b"mirror:" + (b"none" if mirror is None else np.ascontiguousarray(mirror, np.int64).tobytes()))
    h.update(repr([(p.first, p.stop, p.target, p.fraction) for p in plan]).encode())
    return h.hexdigest()


def _describe(scorer: Scorer, tally: Tally, plan) -> dict:
    return {"n_cand": scorer.n_cand, "n_m": scorer.n_m, "n_a": scorer.n_a, "top_k": tally.top_k,
            "seed": tally.seed, "sample_size": tally.sample_size, "n_chunks": len(plan)}


_SCORES = ("sets", "lam", "kappa", "degenerate")
_KINDS = ("front", "top", "best")


def save_checkpoint(path: Path, key: str, plan: list[PrefixChunk], done: dict[int, PrefixSummary],
                    about: dict | None = None) -> None:
    """Write the finished chunks' summaries to ``path`` (atomically), with the SHA-256 checksum of
    the content; ``about``: a readable description of the problem, for the message that refuses
    another problem's checkpoint."""
    arrays = {}
    for i, s in done.items():
        p, n_a = f"c{i}_", s.chunk.n_a
        arrays[p + "counts"] = np.array([s.n, s.n_mirrored, s.n_degenerate], np.int64)
        arrays[p + "degenerate_examples"] = np.asarray(s.degenerate_examples, np.int64).reshape(-1, n_a)
        for name, sc in zip(_KINDS, (s.front, s.top, s.best_kappa)):
            sc = sc if sc is not None else empty_scores(n_a)
            for f, dtype in zip(_SCORES, (np.int64, np.float64, np.float64, bool)):
                arrays[f"{p}{name}_{f}"] = np.asarray(getattr(sc, f), dtype)
        arrays[p + "sample_sets"] = np.asarray(s.sample_sets, np.int64).reshape(-1, n_a)
        arrays[p + "sample_keys"] = np.asarray(s.sample_keys, np.float64)
        arrays[p + "sample_counts"] = np.asarray(s.sample_counts, np.int64)
    meta = {"format": _FORMAT, "version": _VERSION, "fingerprint": key, "problem": about or {},
            "plan": [[c.first, c.stop, c.n_sets] for c in plan], "done": sorted(done)}
    meta["checksum"] = _checksum(meta, arrays)
    buf = io.BytesIO()
    np.savez(buf, meta=np.array(json.dumps(meta)), **arrays)
    try:
        atomic_write_bytes(path, buf.getvalue())
    except OSError as err:
        raise InputError("--out", f"cannot write the checkpoint {path}: {err.strerror or err}") from None


def _checksum(meta: dict, arrays: dict[str, np.ndarray]) -> str:
    """SHA-256 of the metadata (but its checksum) and of every array: name, type, shape and bytes."""
    h = hashlib.sha256(json.dumps({k: v for k, v in meta.items() if k != "checksum"}, sort_keys=True).encode())
    for name in sorted(arrays):
        a = np.ascontiguousarray(arrays[name])
        h.update(f"\n{name} {a.dtype.str} {a.shape}\n".encode())
        h.update(a.tobytes())
    return h.hexdigest()


def _check_checkpoint_folder(path: Path, resume: bool) -> None:
    """The checkpoint can be written: ``path`` is not a folder, and its folder is not a file."""
    field = "--resume" if resume else "--out"
    if path.is_dir():
        raise InputError(field, f"the checkpoint {path} is a folder, not a file: remove or rename it")
    folder = path.parent
    while not (folder.exists() or folder.is_symlink()) and folder != folder.parent:
        folder = folder.parent
    if not folder.is_dir():
        raise InputError(field, f"the checkpoint folder {folder} is a file, not a folder: remove or rename it "
                                "(the exhaustive route on Dask keeps its checkpoints there)")


def load_checkpoint(path: Path, key: str, plan: list[PrefixChunk], about: dict | None = None,
                    scorer: Scorer | None = None) -> dict[int, PrefixSummary]:
    """The finished chunks of ``path``, the whole file validated first; InputError (``--resume``)
    naming the file when it is not an intact checkpoint of this problem and plan: unreadable,
    another format version, a checksum that does not match, another problem's fingerprint, or
    arrays missing, of the wrong type or shape, out of range, not finite or not adding up; with
    ``scorer``, every stored set's λ and κ are rescored and must be its own (CHECKPOINT_RTOL)."""
    path = Path(path)
    meta, arrays = _read_checkpoint(path)
    afresh = "delete it, or run without --resume to start afresh"
    if meta.get("version") != _VERSION:
        raise InputError("--resume", f"{path} was written by another version of cmsoc (checkpoint format "
                                     f"{short(meta.get('version'))}, this one reads {_VERSION}); {afresh}")
    if meta.get("checksum") != _checksum(meta, arrays):
        raise InputError("--resume", f"{path} does not match its checksum: it was changed or damaged after it "
                                     f"was written; {afresh}")
    if meta.get("fingerprint") != key:
        raise InputError("--resume", f"{path} is the checkpoint of another problem or chunk plan "
                         f"({_difference(meta.get('problem', {}), about or {})}); delete it or run without resuming")
    try:
        return _summaries(meta, arrays, plan, scorer)
    except _Damaged as err:
        raise InputError("--resume", f"{path} is not a valid checkpoint: {err}; {afresh}") from None


def _read_checkpoint(path: Path) -> tuple[dict, dict[str, np.ndarray]]:
    """The metadata and arrays of a checkpoint file (InputError when it cannot be read as one)."""
    if path.is_dir():
        raise InputError("--resume", f"the checkpoint {path} is a folder, not a file: remove or rename it")
    try:
        z = np.load(path, allow_pickle=False)
        if not isinstance(z, np.lib.npyio.NpzFile):
            raise ValueError("not an .npz archive")
        with z:
            meta = json.loads(str(z["meta"][()]))
            if not isinstance(meta, dict) or meta.get("format") != _FORMAT:
                raise ValueError("not a checkpoint")
            arrays = {k: z[k] for k in z.files if k != "meta"}
    except Exception as err:                  # noqa: BLE001 - whatever the file holds, it is not a checkpoint
        why = "an empty file" if path.is_file() and path.stat().st_size == 0 else _first_line(err)
        raise InputError("--resume", f"{path} is not a cmsoc exhaustive-search checkpoint ({why}); "
                                     "delete it, or run without --resume to start afresh") from None
    return meta, arrays


class _Damaged(Exception):
    """Why the content of a checkpoint (checksum and fingerprint correct) cannot be used."""


def _summaries(meta: dict, arrays: dict[str, np.ndarray], plan: list[PrefixChunk],
               scorer: Scorer | None = None) -> dict[int, PrefixSummary]:
    """The chunks' summaries, each array checked (:class:`_Damaged` says what is wrong)."""
    done = meta.get("done")
    if not isinstance(done, list) or not all(type(i) is int for i in done):
        raise _Damaged("its list of finished chunks is not a list of chunk numbers")
    if len(set(done)) != len(done):
        raise _Damaged("a chunk is listed as finished twice")
    for i in done:
        if not 0 <= i < len(plan):
            raise _Damaged(f"chunk {i} is not one of the plan's {len(plan)} chunks")
    names = {f"c{i}_{x}" for i in done for x in _ARRAYS}
    stray = sorted(set(arrays) - names)
    if stray:
        raise _Damaged(f"array {stray[0]} belongs to no finished chunk")
    return {i: _summary(arrays, plan[i], scorer) for i in done}


_ARRAYS = ("counts", "degenerate_examples", *(f"{k}_{f}" for k in _KINDS for f in _SCORES), "sample_sets",
           "sample_keys", "sample_counts")


def _summary(arrays: dict[str, np.ndarray], c: PrefixChunk, scorer: Scorer | None = None) -> PrefixSummary:
    """One chunk's summary from its arrays, checked against the chunk: types, shapes, candidate
    indices (sorted rows in 0..n_cand−1), finite positive λ and κ of usable sets, counts that add up
    to the chunk's sets, best κ no larger than any top or front set's, sample keys in [0, 1)."""
    n_a, where = c.n_a, f"chunk {c.index}"

    def get(name: str, dtype, *shape):
        a = arrays.get(f"c{c.index}_{name}")
        if a is None:
            raise _Damaged(f"{where}: the array {name} is missing")
        if a.dtype != np.dtype(dtype) or a.ndim != len(shape) or any(w is not None and w != d
                                                                      for w, d in zip(shape, a.shape)):
            want = "(" + ", ".join("k" if w is None else str(w) for w in shape) + ")"
            raise _Damaged(f"{where}: {name} is {a.dtype} of shape {a.shape}, not {np.dtype(dtype)} of shape {want}")
        return a

    def sets(name: str, rows: int | None = None) -> np.ndarray:
        a = get(name, np.int64, rows, n_a)
        if a.size and (a.min() < 0 or a.max() >= c.n_cand or np.any(np.diff(a, axis=1) <= 0)):
            raise _Damaged(f"{where}: {name} holds a set that is not {n_a} increasing indices of the "
                           f"{c.n_cand} candidates")
        return a

    n, n_mir, n_deg = (int(v) for v in get("counts", np.int64, 3))
    if min(n, n_mir, n_deg) < 0 or n_deg > n or n + n_mir != c.n_sets:
        raise _Damaged(f"{where}: its counts ({n} scored, {n_mir} mirror images, {n_deg} degenerate) do not "
                       f"add up to the chunk's {c.n_sets} sets")
    examples = sets("degenerate_examples")
    if len(examples) != min(20, n_deg):
        raise _Damaged(f"{where}: {len(examples)} degenerate examples for {n_deg} degenerate sets")
    sc = {}
    for name in _KINDS:
        s = sets(f"{name}_sets")
        k = len(s)
        lam, kappa = get(f"{name}_lam", np.float64, k), get(f"{name}_kappa", np.float64, k)
        deg = get(f"{name}_degenerate", bool, k)
        if k > n - n_deg or (name == "best" and k > 1):
            raise _Damaged(f"{where}: {k} sets in its {name} of {n - n_deg} usable sets")
        if deg.any() or not (np.all(np.isfinite(lam) & (lam > 0)) and np.all(np.isfinite(kappa) & (kappa > 0))):
            raise _Damaged(f"{where}: its {name} holds a set without finite positive λ and κ")
        sc[name] = Scores(s, lam, kappa, deg)
    best = sc["best"] if len(sc["best"].sets) else None
    least = min((float(x.kappa.min()) for x in (sc["front"], sc["top"]) if len(x.sets)), default=None)
    if least is not None and (best is None or best.kappa[0] > least):
        raise _Damaged(f"{where}: its best κ is not the least κ of its sets")
    if scorer is not None:                   # every stored set's λ and κ its own (κ halved throughout was accepted)
        for name in _KINDS:
            if len(sc[name].sets):
                _rescored(scorer, sc[name].sets, sc[name].lam, sc[name].kappa, f"{where}: its {name}")
    sample = sets("sample_sets")
    keys = get("sample_keys", np.float64, len(sample))
    counts = get("sample_counts", np.int64, c.stop - c.first)
    if len(sample) > n - n_deg or not np.all((keys >= 0) & (keys < 1)) or np.any(counts < 0) \
            or int(counts.sum()) != len(sample):
        raise _Damaged(f"{where}: its plot sample ({len(sample)} sets) does not fit the chunk")
    return PrefixSummary(c, n, n_mir, n_deg, examples, sc["front"], sc["top"], best, sample, keys, counts)


def _rescored(scorer: Scorer, sets: np.ndarray, lam: np.ndarray, kappa: np.ndarray, where: str) -> None:
    """The stored λ and κ of ``sets`` are theirs: rescored, equal to CHECKPOINT_RTOL (else :class:`_Damaged`)."""
    if sets.max() >= scorer.n_cand:
        raise _Damaged(f"{where} holds a candidate beyond the problem's {scorer.n_cand}")
    got = scorer(sets)
    for what, mine, theirs in (("κ", got.kappa, kappa), ("λ", got.lam, lam)):
        bad = got.degenerate | ~(np.abs(mine - theirs) <= CHECKPOINT_RTOL * np.abs(mine))
        if bad.any():
            i = int(np.argmax(bad))
            raise _Damaged(f"{where} holds set {' '.join(str(int(x)) for x in sets[i])} with {what} {theirs[i]:.10g}, "
                           f"but the set's {what} is {mine[i]:.10g}")


def _difference(theirs: dict, ours: dict) -> str:
    diff = [f"{k} {theirs.get(k)} there, {v} here" for k, v in ours.items() if theirs.get(k) != v]
    return ", ".join(diff) if diff else "a different participation matrix, rtol or mirror map"


def discard_checkpoints(folder: Path) -> None:
    """Remove the checkpoint folder of a completed run (``search --resume`` has nothing left to resume)."""
    import shutil

    folder = Path(folder)
    if folder.is_dir() and not folder.is_symlink():
        shutil.rmtree(folder, ignore_errors=True)
