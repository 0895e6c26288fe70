from pathlib import Path

import pytest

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
