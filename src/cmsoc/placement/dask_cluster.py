"""Dask execution for the distributed routes: the cluster, the tasks' results, the failures — written once.

The exhaustive route in chunks (:mod:`.exhaustive_dask`) and branch and bound's subtrees
(:mod:`.bnb_dask`) run here: :func:`dask_client` gives a client of an existing scheduler or of a local
cluster started for the call, :func:`gather` hands every finished task's value to the route as it
comes (any order), with the route's throttled checkpoint write and progress, and a failure of the
cluster (a worker without cmsoc, a connection lost) is one :class:`~cmsoc.errors.InputError` naming
where it ran (:func:`cluster_error`).  ``pip install 'cmsoc[dask]'`` installs ``distributed``; it is
imported only when a route runs on Dask (:func:`import_distributed`).

Where it runs
-------------
* ``scheduler=None``: a local cluster of ``workers`` processes, one thread each, started and closed by
  the call; its scratch space (``dask-scratch-space``) in a temporary folder of its own, removed when
  the cluster is closed — also after an error or an interrupt;
* ``scheduler="tcp://host:8786"``: an existing cluster.  On one machine run ``dask scheduler`` (it
  listens on port 8786), on every machine that should work ``dask worker tcp://host:8786 --nthreads 1
  --nworkers N`` (N = its cores; one thread per worker: the tasks are numpy-bound and single-threaded
  BLAS is fastest, :func:`tune_malloc`), with the same cmsoc version installed (``pip install
  'cmsoc[dask]'``), then ``cmsoc-place search CONFIG --scheduler tcp://host:8786``.

Connecting
----------
A scheduler address is checked before anything connects (:func:`cmsoc.settings.scheduler_address`:
``tcp://host:port`` only).  Then a probe of our own, in a thread with a deadline, does the comm
handshake and asks the scheduler who it is — Dask's own connect bounds the TCP connection only, so an
address that accepts and never answers would hang it, and one that answers garbage would end in Dask's
reader (a MemoryError for a bogus frame length).  Only an address that answered as a Dask scheduler gets
a :class:`distributed.Client`; the probe, the client and the wait for the first worker share one
deadline (``timeout``, default :data:`cmsoc.tolerances.SCHEDULER_TIMEOUT`).

Interrupts.  Ctrl-C while tasks run leaves through :func:`gather`'s ``finally`` (the checkpoint
flushed: every finished task is in it) and :func:`dask_client`'s exit (client and cluster closed, the
scratch folder removed).
"""

from __future__ import annotations

import logging
import shutil
import tempfile
import time
from contextlib import contextmanager
from typing import TYPE_CHECKING, Callable, Iterable, Iterator

from ..errors import CmsocError, InputError

if TYPE_CHECKING:
    from ..engine.checkpoint import Throttled

__all__ = ["MISSING_DASK", "import_distributed", "dask_client", "gather", "remote_result", "cluster_error",
           "cluster_failures", "tune_malloc", "cluster_field"]

MISSING_DASK = "the distributed route needs dask.distributed: pip install 'cmsoc[dask]'"
WORKER_MEMORY = 4 << 30         # cap of a local worker's memory limit (a chunk needs ≲ 200 MB)


def cluster_field(scheduler: str | None) -> str:
    """The input that names the cluster: ``search.scheduler``, or ``--workers`` for a local one."""
    return "search.scheduler" if scheduler is not None else "--workers"


def import_distributed(scheduler: str | None):
    """The ``distributed`` module, after the scheduler's address (when given) is checked without
    connecting; InputError when the address is not ``tcp://host:port`` or Dask is not installed."""
    if scheduler is not None:
        from ..settings import scheduler_address
        scheduler_address(scheduler)                 # the scheme, host and port, before anything connects
    try:
        import distributed
    except ImportError:
        raise InputError(cluster_field(scheduler), MISSING_DASK) from None
    return distributed


@contextmanager
def dask_client(scheduler: str | None, workers: int, timeout: float | None = None) -> Iterator:
    """A client of the scheduler at ``scheduler`` (probed, connected and given its first worker within
    ``timeout`` together), or of a local cluster of ``workers`` processes started for the block and
    closed after it; a connection lost inside the block is a :func:`cluster_error`."""
    if scheduler is None:
        _check_local_workers(workers)
    from .. import tolerances

    dd = import_distributed(scheduler)
    timeout = tolerances.SCHEDULER_TIMEOUT if timeout is None else timeout
    with cluster_failures(scheduler), _client(dd.Client, dd.LocalCluster, scheduler, workers, timeout) as client:
        yield client


def gather(client, futures: Iterable, scheduler: str | None, take: Callable[[object], None],
           save: Throttled | None = None, progress: Callable[[], None] | None = None) -> None:
    """Each task's value, as the tasks finish (in any order), handed to ``take``; then ``save`` (the
    route's :class:`~cmsoc.engine.checkpoint.Throttled` checkpoint write) and ``progress``.  What the
    save has pending is flushed on the way out, also on Ctrl-C: every finished task is in the checkpoint."""
    from distributed import as_completed

    try:
        for fut in as_completed(futures, loop=client.loop):
            value = remote_result(fut, scheduler)
            fut.release()
            take(value)
            if save is not None:
                save()
            if progress is not None:
                progress()
    finally:
        if save is not None:
            save.flush()


def _lost(err: BaseException) -> bool:
    """A connection to the scheduler or a worker lost (not a bug of ours)."""
    name = type(err).__name__
    return isinstance(err, (OSError, TimeoutError)) or "Comm" in name or "Killed" in name or "Cancelled" in name


def cluster_error(err: BaseException, scheduler: str | None) -> InputError:
    """The InputError that says a run on Dask failed on the cluster's side: ``err`` raised by a task
    (a worker without cmsoc, or another version) or a connection lost, naming where it ran — the
    input it names is the cluster, which the user set up."""
    where = f"the Dask cluster at {scheduler}" if scheduler else "the local Dask cluster"
    if _lost(err):
        hint = "the scheduler or a worker was lost; start them again (--resume continues from the checkpoint)"
    else:
        hint = "install the same cmsoc version on every worker (pip install 'cmsoc[dask]')"
    return InputError(cluster_field(scheduler or None),
                      f"the search failed on {where} ({type(err).__name__}: {_first_line(err)}): {hint}")


def remote_result(fut, scheduler: str | None):
    """A finished task's value; whatever the task raised but cmsoc's own errors is a
    :func:`cluster_error` (cmsoc's errors pass as they are)."""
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


def tune_malloc() -> None:
    """On a worker, glibc only, once per process: arrays < 32 MiB from the heap, trimmed beyond 64 MiB
    free (the nanny's MALLOC_TRIM_THRESHOLD_=65536 makes every block's arrays fresh mmaps: 3× slower);
    one implementation, :func:`cmsoc.engine.scale_out.tune_malloc` (the scale-out's tasks call it)."""
    from ..engine.scale_out import tune_malloc as tune

    tune()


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


def local_cores() -> int:
    """The cores this process may run on (its CPU affinity where the system says, else the CPU count)."""
    import os

    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def _check_local_workers(workers: int) -> None:
    """A local cluster runs one single-threaded process per worker: more workers than cores only queue
    (16 on 2 cores took 55 s to start, 64 never finished starting), so more are refused with the count."""
    cores = local_cores()
    if workers > cores:
        raise InputError("--workers", f"{workers:,} local workers on a machine with {cores} core"
                                      f"{'s' if cores != 1 else ''}: give at most {cores} (one process per core), "
                                      "or search.scheduler for a cluster of more machines")


def _local_cluster(LocalCluster, workers: int, scratch: str):
    """``workers`` processes of one thread; the scheduler's and the workers' scratch space in
    ``scratch`` (Dask's default is ``$TMPDIR/dask-scratch-space``, left behind).  The workers'
    statistical profiler is off: sampling the task's stack every 10 ms made MESP's Python-heavy
    node evaluations 10–25 % slower on a worker than in-process (n = 124, s = 30: 14.3 s against 11.6 s)."""
    import dask
    from distributed.system import MEMORY_LIMIT

    with dask.config.set({"temporary-directory": scratch, "distributed.worker.profile.enabled": False}):
        return LocalCluster(n_workers=workers, threads_per_worker=1, processes=True, dashboard_address=None,
                            silence_logs=logging.ERROR, memory_limit=min(WORKER_MEMORY, MEMORY_LIMIT // workers),
                            local_directory=scratch,
                            scheduler_kwargs={"dashboard_address": ":0"})     # no dashboard; its HTTP server
                                                                              # on a free port, not 8787


PROBE_NOTE = ("branch and bound closed in-process before Dask took any task (its in-process probe is the first "
              "{:g} s): the problem is too small to split")


def scale_out_runner(scheduler: str | None, workers: int, timeout: float | None = None, client=None, **tuning):
    """The :class:`~cmsoc.engine.scale_out.ScaleOut` of the search's cluster: ``client`` (a caller's),
    or the scheduler at ``scheduler``, or a local cluster of ``workers`` processes (refused at once
    beyond the cores, before any search); a worker's failure in the cluster's words.  ``tuning``:
    ScaleOut's probe, per_worker, slice_seconds, measure."""
    import contextlib

    from ..engine.scale_out import ScaleOut

    import_distributed(scheduler)
    if scheduler is None and client is None:
        _check_local_workers(workers)
    connect = (lambda: contextlib.nullcontext(client)) if client is not None else \
        (lambda: dask_client(scheduler, max(workers, 1), timeout))
    return ScaleOut(connect, workers=workers, result=lambda fut: remote_result(fut, scheduler), **tuning)


def scale_out_words(runner) -> tuple[str, tuple[str, ...]]:
    """The engine a scale-out search reports (``dask: N workers``, or ``in-process``) and its notes
    (a tree that closed before any task ran says so)."""
    st = runner.stats
    if st.in_process:
        return "in-process", (PROBE_NOTE.format(runner.probe),)
    return f"dask: {st.workers} worker{'s' if st.workers != 1 else ''}", ()
