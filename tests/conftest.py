import os
import sys
from pathlib import Path

import pytest

# Write and reuse byte-compiled modules, also in the workers and the command-line subprocesses the
# tests start: with PYTHONDONTWRITEBYTECODE set (as on the CI machines), every process compiled the
# whole package again and pytest re-rewrote every test module.
sys.dont_write_bytecode = False
os.environ.pop("PYTHONDONTWRITEBYTECODE", None)

from cmsoc.config import load_study
from cmsoc.threads import single_threaded_blas

single_threaded_blas()      # as the CLI does: the tests' problems are small (tests that need threads ask)

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"


@pytest.fixture(scope="session")
def frame():
    """The thesis plane frame of Chapter 5 (configs/frame.toml)."""
    return load_study(CONFIGS / "frame.toml")


@pytest.fixture(scope="session")
def gantry():
    return load_study(CONFIGS / "gantry.toml")


@pytest.fixture(scope="session")
def beam():
    return load_study(CONFIGS / "beam.toml")


def pytest_collection_modifyitems(config, items):
    """The long end-to-end tests (marked slow) first: spread over the workers early, the short ones fill
    the gaps, so the whole run ends sooner (pytest-xdist)."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)


def damage_row(b, kind: str, i: int, j: int, *, n_a: int = 0, rng=None) -> None:
    """Make row i of the participations ``b`` one of the scorer's degenerate cases, in place:
    ``zero``, ``dup`` (= row j), ``opp`` (= −row j), ``blind`` (zero in the first n_a modes),
    ``tiny`` (1e-6 × row j), ``triple`` (3 × row j) or ``int`` (small integers: exact ties)."""
    if kind == "zero":
        b[i] = 0.0
    elif kind == "dup":
        b[i] = b[j]
    elif kind == "opp":
        b[i] = -b[j]
    elif kind == "blind":
        b[i, :n_a] = 0.0
    elif kind == "tiny":
        b[i] = 1e-6 * b[j]
    elif kind == "triple":
        b[i] = 3.0 * b[j]
    elif kind == "int":
        b[i] = rng.integers(-2, 3, b.shape[1])
    else:
        raise ValueError(kind)
