"""What writing the search report costs against the whole ``cmsoc-place search`` command.

Run: python benchmarks/report_timing.py [--runs 3] [configs ...]
For each config (default: the shipped mast and frame), ``runs`` fresh processes each run the command
``cmsoc-place search CONFIG --out <tmp> --quiet`` as the console script does (``cmsoc.cli.main``), with
``write_search_report`` timed inside; prints per run the command's wall time, the report's seconds and
its share, then the medians.  The acceptance of issue 33: the report at most 20 % of the wall time.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
CONFIGS = [ROOT / "configs" / "mast.toml", ROOT / "configs" / "frame.toml"]

CHILD = r"""
import json, sys, time
import cmsoc.report.search_report as sr
spent = []
original = sr.write_search_report
def timed(*a, **k):
    t = time.perf_counter()
    try:
        return original(*a, **k)
    finally:
        spent.append(time.perf_counter() - t)
sr.write_search_report = timed
from cmsoc.cli import main
code = main(["search", sys.argv[1], "--out", sys.argv[2], "--quiet"])
sys.stderr.write("CMSOC_REPORT_SECONDS " + json.dumps({"code": code, "report": sum(spent)}) + "\n")
"""


def one_run(config: Path) -> tuple[float, float]:
    """(wall seconds of the whole command, seconds in write_search_report) of one fresh process."""
    with tempfile.TemporaryDirectory() as tmp:
        start = time.perf_counter()
        proc = subprocess.run([sys.executable, "-c", CHILD, str(config), str(Path(tmp) / "report")],
                              capture_output=True, text=True, cwd=ROOT)
        wall = time.perf_counter() - start
    line = [ln for ln in proc.stderr.splitlines() if ln.startswith("CMSOC_REPORT_SECONDS ")]
    if proc.returncode != 0 or not line:
        raise SystemExit(f"{config.name}: the search failed (exit {proc.returncode}):\n{proc.stderr[-2000:]}")
    return wall, json.loads(line[0].split(" ", 1)[1])["report"]


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("configs", nargs="*", type=Path, default=CONFIGS)
    ap.add_argument("--runs", type=int, default=3)
    args = ap.parse_args(argv)
    print(f"{'config':<12} {'run':>3} {'search wall [s]':>16} {'report [s]':>11} {'share':>7}")
    for config in args.configs:
        walls, reports = [], []
        for k in range(args.runs):
            wall, report = one_run(config)
            walls.append(wall)
            reports.append(report)
            print(f"{config.name:<12} {k + 1:>3} {wall:>16.2f} {report:>11.2f} {report / wall:>7.1%}")
        shares = [r / w for r, w in zip(reports, walls)]
        print(f"{config.name:<12} {'med':>3} {statistics.median(walls):>16.2f} {statistics.median(reports):>11.2f} "
              f"{statistics.median(shares):>7.1%}   (median of {args.runs})")


if __name__ == "__main__":
    main()
