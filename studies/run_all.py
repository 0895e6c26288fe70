"""Run every study: python studies/run_all.py [OUT_ROOT]

Each study reruns a chapter of the reference thesis through the public API and
writes reports/<study>/report.md and report.html (tables: quantity, thesis,
ours, relative difference, note; figures embedded in the HTML).
"""

from __future__ import annotations

import importlib
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
ROOT = Path(__file__).resolve().parents[1]

STUDIES = ["ch3_beam", "ch4_gantry", "ch5_frame", "appC_verification", "ch6_mast"]


_STOP = None          # set by the parent on Ctrl-C: a study not yet started is skipped


def _init(stop) -> None:
    import signal

    global _STOP
    _STOP = stop
    signal.signal(signal.SIGINT, signal.SIG_IGN)     # an idle worker ignores Ctrl-C: the parent stops the pool


def _run(name: str, out_root) -> tuple[str, float | None, Path | None]:
    """One study (in a worker), unless Ctrl-C came first; SIGINT is live only while it runs."""
    import signal

    from cmsoc import interrupts

    if _STOP is not None and _STOP.is_set():
        return name, None, None
    interrupts.install(once=True)   # Ctrl-C inside IPOPT (which CasADi swallows) still stops the study;
    try:                            # a second one (forwarded by the parent) does not cut the clean-up short
        return _study(name, out_root)
    finally:
        signal.signal(signal.SIGINT, signal.SIG_IGN)


def _study(name: str, out_root) -> tuple[str, float, Path]:
    """One study into a folder beside its report folder, swapped in as a whole when it is complete."""
    from cmsoc.report.files import replaced_folder
    from cmsoc.threads import single_threaded_blas

    single_threaded_blas()          # the studies' problems are small: threads only spin
    t0 = time.perf_counter()
    module = importlib.import_module(name)
    target = (Path(out_root) if out_root is not None else ROOT / "reports") / name
    with replaced_folder(target) as tmp:
        files = module.run(tmp)
    report = target / next(p for p in files if p.name == "report.html").name
    return name, time.perf_counter() - t0, report


def main(out_root=None, jobs: int | None = None) -> None:
    """Every study, ``jobs`` at a time (default: one per core), a line of progress per study."""
    import multiprocessing
    import os
    from concurrent.futures import ProcessPoolExecutor, as_completed

    total = time.perf_counter()
    jobs = jobs or min(len(STUDIES), os.cpu_count() or 1)
    for name in STUDIES:            # loaded once here: the forked workers inherit them instead of importing
        importlib.import_module(name)
    ctx = multiprocessing.get_context("fork")
    stop = ctx.Event()
    pool = ProcessPoolExecutor(max_workers=jobs, mp_context=ctx, initializer=_init, initargs=(stop,))
    from cmsoc.progress import Progress

    try:
        with Progress(unit="studies") as bar:           # a bar on a terminal only; the lines below stay
            bar("studies", 0, len(STUDIES))
            for k, f in enumerate(as_completed([pool.submit(_run, name, out_root) for name in STUDIES]), 1):
                name, seconds, report = f.result()
                print(f"{name:<20} {seconds:6.1f} s  {report}", flush=True)
                bar("studies", k, len(STUDIES))
    except KeyboardInterrupt:
        # pass the interrupt on: each running study removes its unfinished folder, finished ones stay whole
        import signal
        signal.signal(signal.SIGINT, signal.SIG_IGN)   # a second Ctrl-C does not cut the shutdown short
        stop.set()                  # studies already queued to a worker do not start
        for proc in list(getattr(pool, "_processes", {}).values()):
            if proc.is_alive():
                os.kill(proc.pid, signal.SIGINT)
        pool.shutdown(wait=True, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
    print(f"{'all':<20} {time.perf_counter() - total:6.1f} s")


if __name__ == "__main__":
    import signal
    from concurrent.futures.process import BrokenProcessPool

    signal.signal(signal.SIGINT, signal.default_int_handler)      # also when started in the background

    try:
        main(sys.argv[1] if len(sys.argv) > 1 else None)
    except (KeyboardInterrupt, BrokenProcessPool):
        sys.stderr.write("interrupted\n")
        raise SystemExit(130)
