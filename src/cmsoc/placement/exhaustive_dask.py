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

Where it runs: a local cluster of ``workers`` processes (default), or an existing scheduler
(``scheduler="tcp://host:8786"``); the cluster, the connection and its failures are
:mod:`.dask_cluster`'s.  Only the participation matrix travels to the workers, and small
summaries back.

When it pays: the in-process kernel does 15–40 M sets/s on 2 threads, so problems
of a few 10^7 sets finish in seconds in-process; a local cluster costs 1–2.5 s to
start and ≈ 5–10 ms per chunk (benchmarks/dask_exhaustive.py).  The route is for
C(n, n_a) of 10^9 and more, on more cores than one machine has.

Checkpoints
-----------
With ``checkpoint=PATH`` every finished chunk's summary is added to PATH, in the one checkpoint
format of the distributed routes (:mod:`cmsoc.engine.checkpoint`: a numpy ``.npz`` without pickles,
rewritten atomically and at most as often as its cost allows).  The file carries the problem's
fingerprint — a hash of the participation matrix (rounded), n_a, rtol, the mirror map, top_k, seed,
sample size and the chunk plan — and a SHA-256 checksum of its own content, so ``resume=True`` skips
the chunks already done *of the same problem* and refuses the checkpoint of another one.  Before a
chunk is taken from it, the whole file is validated (:func:`load_checkpoint`): checksum, fingerprint,
every array's presence, type and shape, candidate indices in range, finite positive λ and κ (each
stored set rescored: its own values), sample keys in [0, 1), counts that add up to the chunk's sets,
no chunk twice.  A checkpoint that fails any of these is refused with InputError (``--resume``) naming
the file, never half used.  An interrupted run resumed this way gives exactly the result of an
uninterrupted run.  Keep ``n_chunks`` (default: from the problem size only) the same when resuming.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property
from math import ceil, comb
from pathlib import Path
from typing import Callable

import numpy as np

from ..engine import checkpoint as ck
from ..engine.checkpoint import Damaged
from ..errors import InputError
from .dask_cluster import dask_client, gather, import_distributed, tune_malloc
from .enumerate import (EnumerationOptions, PrefixChunk, PrefixSummary, Tally, chunk_plan, exhaustive,
                        exhaustive_chunk, merge_chunks, sample_hint)
from .scoring import Scorer, Scores
from .tally import empty_scores

CHUNK_SETS = 1 << 22            # default chunk size (sets); the plan depends on the problem only
MIN_CHUNKS, MAX_CHUNKS = 32, 4096
ROUTE = ck.Route("cmsoc-exhaustive-checkpoint", 2, "exhaustive-search", arrays=True,   # 2: with the checksum
                 defined_by="participation matrix, rtol or mirror map")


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
    import_distributed(opts.scheduler)
    n, n_a = scorer.n_cand, scorer.n_a
    total = comb(n, n_a) if 1 <= n_a <= n else 0
    if total == 0:
        return tally
    if scorer.n_c < 0:                       # n_a > n_m: nothing to score, every set is degenerate
        return exhaustive(scorer, tally, EnumerationOptions(chunk=opts.chunk), progress=progress, mirror=mirror)
    if opts.scheduler is None and opts.workers < 1:
        raise InputError("--workers", f"must be at least 1, got {opts.workers}")
    plan = chunk_plan(n, n_a, opts.n_chunks or default_chunks(n, n_a), chunk=opts.chunk)
    run = _Run(scorer, tally, plan, mirror, opts.checkpoint)
    done = run.resumed(opts.resume)
    report = None if progress is None else (lambda: progress(_done_sets(done), total))
    if report and done:
        report()
    todo = [p for p in plan if p.index not in done]
    if todo:
        _score_chunks(run, todo, done, opts, report)
    return merge_chunks(tally, scorer, done.values())


@dataclass(frozen=True, eq=False)
class _Run:
    """One run's problem, plan and checkpoint: ``key`` its fingerprint, ``about`` its description."""

    scorer: Scorer
    tally: Tally
    plan: list[PrefixChunk]
    mirror: np.ndarray | None
    checkpoint: str | Path | None

    @property
    def path(self) -> Path | None:
        return Path(self.checkpoint) if self.checkpoint is not None else None

    @cached_property
    def key(self) -> str:
        return fingerprint(self.scorer, self.tally, self.plan, self.mirror)

    @cached_property
    def about(self) -> dict:
        return _describe(self.scorer, self.tally, self.plan)

    def resumed(self, resume: bool) -> dict[int, PrefixSummary]:
        """The chunks of the checkpoint when resuming (none else); the checkpoint's path checked."""
        path = self.path
        if path is None:
            return {}
        ck.check_folder(path, resume, ROUTE)
        if resume and (path.exists() or path.is_symlink()):
            return load_checkpoint(path, self.key, self.plan, self.about, self.scorer)
        return {}

    def saver(self, done: dict[int, PrefixSummary]) -> ck.Throttled | None:
        path = self.path
        if path is None:
            return None
        return ck.Throttled(lambda: save_checkpoint(path, self.key, self.plan, done, self.about))


def _score_chunks(run: _Run, todo: list[PrefixChunk], done: dict[int, PrefixSummary], opts: DaskOptions,
                  report: Callable[[], None] | None) -> None:
    """The chunks of ``todo`` on the cluster, each summary into ``done`` as it finishes (checkpointed)."""
    scorer, tally, mirror = run.scorer, run.tally, run.mirror
    with dask_client(opts.scheduler, opts.workers, opts.connect_timeout) as client:
        hint = sample_hint(scorer, tally.top_k, mirror, seed=tally.seed)      # warm filters, exact
        remote, remote_hint = (client.scatter(x, broadcast=True, hash=False) for x in (scorer, hint))
        futures = [client.submit(_chunk_task, remote, p, tally.top_k, tally.seed,
                                 sample_size=tally.sample_size, mirror=mirror, hint=remote_hint,
                                 pure=False, priority=len(run.plan) - p.index) for p in todo]
        gather(client, futures, opts.scheduler, lambda s: done.__setitem__(s.chunk.index, s),
               run.saver(done), report)


def _chunk_task(scorer, part, top_k, seed, *, sample_size, mirror, hint) -> PrefixSummary:
    """:func:`exhaustive_chunk` on a worker: one BLAS thread, and glibc malloc keeping the blocks'
    arrays (:func:`~.dask_cluster.tune_malloc`)."""
    from ..threads import blas_threads

    tune_malloc()
    with blas_threads(1):
        return exhaustive_chunk(scorer, part, top_k, seed, sample_size=sample_size, mirror=mirror, hint=hint)


def _done_sets(done) -> int:
    return sum(s.n + s.n_mirrored for s in done.values())


# -- fingerprint and checkpoint file --------------------------------------------------------
def fingerprint(scorer: Scorer, tally: Tally, plan: list[PrefixChunk], mirror: np.ndarray | None) -> str:
    """Hash of what determines the chunks' summaries: the participation matrix (rounded,
    :func:`~cmsoc.tolerances.rounded_bytes`), n_a, rtol, the mirror map, top_k, seed, sample size and
    the chunk plan (:func:`cmsoc.engine.checkpoint.fingerprint`)."""
    b = np.ascontiguousarray(scorer.b, np.float64)
    sizes = (b.shape, scorer.n_a, float(scorer.rtol), tally.top_k, tally.seed, tally.sample_size)
    images = b"none" if mirror is None else np.ascontiguousarray(mirror, np.int64).tobytes()
    return ck.fingerprint(ROUTE, sizes, b,   # b rounded: another BLAS kernel's last bits are the same problem
                          b"mirror:" + images, [(p.first, p.stop, p.target, p.fraction) for p in plan])


def _describe(scorer: Scorer, tally: Tally, plan) -> dict:
    return {"n_cand": scorer.n_cand, "n_m": scorer.n_m, "n_a": scorer.n_a, "top_k": tally.top_k,
            "seed": tally.seed, "sample_size": tally.sample_size, "n_chunks": len(plan)}


_SCORES = ("sets", "lam", "kappa", "degenerate")
_KINDS = ("front", "top", "best")
_ARRAYS = ("counts", "degenerate_examples", *(f"{k}_{f}" for k in _KINDS for f in _SCORES), "sample_sets",
           "sample_keys", "sample_counts")


def save_checkpoint(path: Path, key: str, plan: list[PrefixChunk], done: dict[int, PrefixSummary],
                    about: dict | None = None) -> None:
    """Write the finished chunks' summaries to ``path`` (:func:`cmsoc.engine.checkpoint.save`:
    atomically, with the checksum); ``about``: a readable description of the problem, for the message
    that refuses another problem's checkpoint."""
    arrays = {}
    for i, s in done.items():
        arrays.update(_chunk_arrays(f"c{i}_", s))
    payload = {"plan": [[c.first, c.stop, c.n_sets] for c in plan], "done": sorted(done)}
    ck.save(path, ROUTE, key, payload, arrays, about)


def _chunk_arrays(prefix: str, s: PrefixSummary) -> dict[str, np.ndarray]:
    n_a = s.chunk.n_a
    arrays = {prefix + "counts": np.array([s.n, s.n_mirrored, s.n_degenerate], np.int64),
              prefix + "degenerate_examples": np.asarray(s.degenerate_examples, np.int64).reshape(-1, n_a)}
    for name, sc in zip(_KINDS, (s.front, s.top, s.best_kappa)):
        sc = sc if sc is not None else empty_scores(n_a)
        for f, dtype in zip(_SCORES, (np.int64, np.float64, np.float64, bool)):
            arrays[f"{prefix}{name}_{f}"] = np.asarray(getattr(sc, f), dtype)
    arrays[prefix + "sample_sets"] = np.asarray(s.sample_sets, np.int64).reshape(-1, n_a)
    arrays[prefix + "sample_keys"] = np.asarray(s.sample_keys, np.float64)
    arrays[prefix + "sample_counts"] = np.asarray(s.sample_counts, np.int64)
    return arrays


def load_checkpoint(path: Path, key: str, plan: list[PrefixChunk], about: dict | None = None,
                    scorer: Scorer | None = None) -> dict[int, PrefixSummary]:
    """The finished chunks of ``path``, the whole file validated first; InputError (``--resume``)
    naming the file when it is not an intact checkpoint of this problem and plan: unreadable,
    another format version, a checksum that does not match, another problem's fingerprint
    (:func:`cmsoc.engine.checkpoint.load`), or arrays missing, of the wrong type or shape, out of
    range, not finite or not adding up; with ``scorer``, every stored set's λ and κ are rescored and
    must be its own (CHECKPOINT_RTOL)."""
    return ck.load(path, ROUTE, key, lambda c: _summaries(c.payload, c.arrays, plan, scorer), about)


def _summaries(meta: dict, arrays, plan: list[PrefixChunk], scorer: Scorer | None = None) -> dict[int, PrefixSummary]:
    """The chunks' summaries, each array checked (:class:`~cmsoc.engine.checkpoint.Damaged` says what
    is wrong)."""
    done = ck.check_done(meta.get("done"), len(plan), "chunk")
    names = {f"c{i}_{x}" for i in done for x in _ARRAYS}
    stray = sorted(set(arrays) - names)
    if stray:
        raise Damaged(f"array {stray[0]} belongs to no finished chunk")
    return {i: _summary(_Arrays(arrays, plan[i]), plan[i], scorer) for i in done}


class _Arrays:
    """One chunk's arrays, each checked for presence, type and shape as it is taken."""

    def __init__(self, arrays, chunk: PrefixChunk):
        self.arrays, self.c, self.where = arrays, chunk, f"chunk {chunk.index}"

    def get(self, name: str, dtype, *shape) -> np.ndarray:
        a = self.arrays.get(f"c{self.c.index}_{name}")
        if a is None:
            raise Damaged(f"{self.where}: the array {name} is missing")
        if a.dtype != np.dtype(dtype) or a.ndim != len(shape) or any(w is not None and w != d
                                                                      for w, d in zip(shape, a.shape)):
            want = "(" + ", ".join("k" if w is None else str(w) for w in shape) + ")"
            raise Damaged(f"{self.where}: {name} is {a.dtype} of shape {a.shape}, not {np.dtype(dtype)} of shape "
                          f"{want}")
        return a

    def sets(self, name: str, rows: int | None = None) -> np.ndarray:
        """Sets: rows of n_a increasing candidate indices in 0..n_cand−1."""
        c = self.c
        a = self.get(name, np.int64, rows, c.n_a)
        if a.size and (a.min() < 0 or a.max() >= c.n_cand or np.any(np.diff(a, axis=1) <= 0)):
            raise Damaged(f"{self.where}: {name} holds a set that is not {c.n_a} increasing indices of the "
                          f"{c.n_cand} candidates")
        return a


def _summary(a: _Arrays, c: PrefixChunk, scorer: Scorer | None = None) -> PrefixSummary:
    """One chunk's summary from its arrays, checked against the chunk: types, shapes, candidate
    indices (sorted rows in 0..n_cand−1), finite positive λ and κ of usable sets, counts that add up
    to the chunk's sets, best κ no larger than any top or front set's, sample keys in [0, 1)."""
    where = a.where
    n, n_mir, n_deg = (int(v) for v in a.get("counts", np.int64, 3))
    if min(n, n_mir, n_deg) < 0 or n_deg > n or n + n_mir != c.n_sets:
        raise Damaged(f"{where}: its counts ({n} scored, {n_mir} mirror images, {n_deg} degenerate) do not "
                      f"add up to the chunk's {c.n_sets} sets")
    examples = a.sets("degenerate_examples")
    if len(examples) != min(20, n_deg):
        raise Damaged(f"{where}: {len(examples)} degenerate examples for {n_deg} degenerate sets")
    sc = {name: _scores(a, name, n - n_deg) for name in _KINDS}
    best = sc["best"] if len(sc["best"].sets) else None
    least = min((float(x.kappa.min()) for x in (sc["front"], sc["top"]) if len(x.sets)), default=None)
    if least is not None and (best is None or best.kappa[0] > least):
        raise Damaged(f"{where}: its best κ is not the least κ of its sets")
    if scorer is not None:                   # every stored set's λ and κ its own (κ halved throughout was accepted)
        for name in _KINDS:
            if len(sc[name].sets):
                _rescored(scorer, sc[name].sets, sc[name].lam, sc[name].kappa, f"{where}: its {name}")
    sample = a.sets("sample_sets")
    keys = a.get("sample_keys", np.float64, len(sample))
    counts = a.get("sample_counts", np.int64, c.stop - c.first)
    if len(sample) > n - n_deg or not np.all((keys >= 0) & (keys < 1)) or np.any(counts < 0) \
            or int(counts.sum()) != len(sample):
        raise Damaged(f"{where}: its plot sample ({len(sample)} sets) does not fit the chunk")
    return PrefixSummary(c, n, n_mir, n_deg, examples, sc["front"], sc["top"], best, sample, keys, counts)


def _scores(a: _Arrays, name: str, usable: int) -> Scores:
    """The front, top or best of a chunk: at most its ``usable`` sets (one best), finite positive λ and κ."""
    s = a.sets(f"{name}_sets")
    k = len(s)
    lam, kappa = a.get(f"{name}_lam", np.float64, k), a.get(f"{name}_kappa", np.float64, k)
    deg = a.get(f"{name}_degenerate", bool, k)
    if k > usable or (name == "best" and k > 1):
        raise Damaged(f"{a.where}: {k} sets in its {name} of {usable} usable sets")
    if deg.any() or not (np.all(np.isfinite(lam) & (lam > 0)) and np.all(np.isfinite(kappa) & (kappa > 0))):
        raise Damaged(f"{a.where}: its {name} holds a set without finite positive λ and κ")
    return Scores(s, lam, kappa, deg)


def _rescored(scorer: Scorer, sets: np.ndarray, lam: np.ndarray, kappa: np.ndarray, where: str) -> None:
    """The stored λ and κ of ``sets`` are theirs: rescored, equal to CHECKPOINT_RTOL
    (:func:`cmsoc.engine.checkpoint.differs`; else :class:`~cmsoc.engine.checkpoint.Damaged`)."""
    if sets.max() >= scorer.n_cand:
        raise Damaged(f"{where} holds a candidate beyond the problem's {scorer.n_cand}")
    got = scorer(sets)
    for what, mine, theirs in (("κ", got.kappa, kappa), ("λ", got.lam, lam)):
        bad = got.degenerate | ck.differs(mine, theirs)
        if bad.any():
            i = int(np.argmax(bad))
            raise Damaged(f"{where} holds set {' '.join(str(int(x)) for x in sets[i])} with {what} {theirs[i]:.10g}, "
                          f"but the set's {what} is {mine[i]:.10g}")
