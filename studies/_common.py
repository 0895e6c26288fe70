"""Shared paths for the studies (each study is a script with a run(out) function)."""

from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = ROOT / "configs"
REPORTS = ROOT / "reports"


def out_dir(name: str, out=None) -> Path:
    return Path(out) if out is not None else REPORTS / name


def row(label: str, value, ours, extra: str = "") -> tuple:
    """A comparison row from a :class:`cmsoc.thesis.Value`: printed value, ours, and the value's
    source, correction and note (plus ``extra``)."""
    return (label, value.printed, None if ours is None else float(ours), value.comparison_note(extra))
