"""Shared paths for the studies (each study is a script with a run(out) function)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
REPORTS = ROOT / "reports"


def out_dir(name: str, out=None) -> Path:
    return Path(out) if out is not None else REPORTS / name
