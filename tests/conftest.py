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

from cmsoc.config import load_study
from cmsoc.threads import single_threaded_blas
from helpers import CONFIGS

single_threaded_blas()      # as the CLI does: the tests' problems are small (tests that need threads ask)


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


def pytest_collection_modifyitems(config, items):
    """The long end-to-end tests (marked slow) first: spread over the workers early, the short ones fill
    the gaps, so the whole run ends sooner (pytest-xdist)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
