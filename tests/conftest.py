"""Fixtures: the shipped studies, each loaded once per session (modes computed once and shared).
The helpers the test modules share are in helpers.py."""

import os
import sys

import pytest

# Write and reuse byte-compiled modules, also in the workers and the command-line subprocesses the
# tests start: with PYTHONDONTWRITEBYTECODE set (as on the CI machines), every process compiled the
# whole package again and pytest re-rewrote every test module.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

import cmsoc.threads  # noqa: E402  (after the bytecode setting above)

if os.environ.get("PYTEST_XDIST_WORKER"):
    # One pytest-xdist worker runs on every core already: a BLAS thread pool in a worker only spins
    # against the other workers (the mast's dense eigen-solution, which asks for every core from 500
    # DOFs on, took 9-10 s of CPU on two threads beside a busy worker and 0.4 s on one).  Set before
    # any cmsoc module binds the name.
    _blas_threads = cmsoc.threads.blas_threads

    def _one_thread(n=None):
        return _blas_threads(1)
    cmsoc.threads.blas_threads = _one_thread

from cmsoc.config import load_study  # noqa: E402
from helpers import CONFIGS, with_search  # noqa: E402

cmsoc.threads.single_threaded_blas()    # as the CLI does: the tests' problems are small


@pytest.fixture(scope="session")
def frame():
    """The thesis plane frame of Chapter 5 (configs/frame.toml)."""
    return load_study(CONFIGS / "frame.toml")


@pytest.fixture(scope="session")
def gantry():
    """The gantry crane of Chapter 4 (configs/gantry.toml)."""
    return load_study(CONFIGS / "gantry.toml")


@pytest.fixture(scope="session")
def beam():
    """The simply supported beam of §3.2.2 (configs/beam.toml)."""
    return load_study(CONFIGS / "beam.toml")


@pytest.fixture(scope="session")
def mast():
    """The mast of Chapter 6 (configs/mast.toml).  Tests change it only through dataclasses.replace."""
    return load_study(CONFIGS / "mast.toml")


@pytest.fixture(scope="session")
def mast_report(mast, tmp_path_factory):
    """The mast searched for n_m = 2, n_a = 1 and 2 (top 3, a 1500 N force limit) and its report
    folder: (study, result, folder).  The report tests read it; none of them changes it."""
    from cmsoc.placement.search import run_search
    from cmsoc.report.search_report import write_search_report

    study = with_search(mast, modes=(2,), actuators=(1, 2), top=3, force_limit=1500.0)
    result = run_search(study)
    folder = tmp_path_factory.mktemp("mast_report")
    write_search_report(result, folder, study=study)
    return study, result, folder


@pytest.fixture(scope="session")
def frame_case1_plots(tmp_path_factory):
    """`cmsoc-place control configs/frame.toml --case case1 --json --plots DIR`, run once in process into
    a DIR that held a stale figure before: (status, stdout, stderr, DIR)."""
    import contextlib
    import io

    from cmsoc.cli import main

    plots = tmp_path_factory.mktemp("frame_case1_plots") / "p"
    plots.mkdir()
    (plots / "stale_forces.png").write_bytes(b"old")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(["control", str(CONFIGS / "frame.toml"), "--case", "case1", "--json", "--plots", str(plots)])
    return code, out.getvalue(), err.getvalue(), plots


def pytest_collection_modifyitems(config, items):
    """The long end-to-end tests (marked slow) first: spread over the workers early, the short ones fill
    the gaps, so the whole run ends sooner (pytest-xdist)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def pytest_xdist_auto_num_workers(config):
    """``-n auto``: one worker per core for the quick run (CPU-bound tests), two per core for the whole
    suite, where the end-to-end tests spend much of their time waiting on subprocesses, clusters and
    signals (measured on 2 cores: the whole suite 151 s with 2 workers, 118 s with 4; the quick run
    33 s with 2, 38 s with 4)."""
    import os

    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    quick = "not slow" in (config.getoption("markexpr", "") or "")
    return cores if quick else 2 * cores


@pytest.fixture(scope="session", autouse=True)
def _checkout_stays_clean():
    """No test leaves its output in the checkout: the folders under reports/ are the same after the run
    (a search run in-process without --out writes reports/<config stem> of the working folder)."""
    from helpers import ROOT

    reports = ROOT / "reports"
    before = {p.name for p in reports.iterdir()} if reports.is_dir() else set()
    yield
    after = {p.name for p in reports.iterdir()} if reports.is_dir() else set()
    assert after <= before, f"the tests left {sorted(after - before)} in {reports}"
