"""``tasched-report RUN_DIR``: write ``RUN_DIR/report/`` (index.html and its figures)."""

from __future__ import annotations

import argparse
from pathlib import Path

from ...cli.common import guarded
from ...core.errors import InputError
from . import figures
from .daily import day_rows
from .page import render
from .rundata import RunData, from_ledger


def load_run(folder: Path, source: str = "auto") -> RunData:
    """The run from its bag when it has one (``auto``) or when asked, else from its ledger."""
    if not folder.is_dir():
        raise InputError("not a run folder (no such directory)", source=str(folder))
    if source == "bag" or (source == "auto" and (folder / "bag").is_dir()):
        from .from_bag import from_bag

        return from_bag(folder)
    return from_ledger(folder)


def write_report(folder: Path, out: Path | None = None, source: str = "auto") -> Path:
    """Render the report of the run in ``folder``; returns the path of its index.html."""
    run = load_run(folder, source)
    target = out or folder / "report"
    target.mkdir(parents=True, exist_ok=True)
    rows = day_rows(run)
    made = {
        "metrics": [figures.metrics_by_day(rows, target)],
        "timeline": [figures.timeline(run, day, target) for day in run.days],
        "sky": figures.sky_maps(run, target),
        "histograms": figures.histograms(run, target),
        "sites": [figures.sites_map(run, target)],
        "plans": [figures.plan_timings(run, target)],
    }
    index = target / "index.html"
    index.write_text(render(run, rows, made))
    return index


def try_report(folder: Path) -> str:
    """For the end of tasched-night and tasched-simulate: the report's path, or why none."""
    try:
        return f"report: {write_report(folder)}"
    except InputError as err:
        return f"report: not written ({err})"


@guarded
def main(argv: list[str] | None = None) -> int:
    """Write a self-contained HTML report (metrics, sky maps, timelines) of a run folder."""
    parser = argparse.ArgumentParser(prog="tasched-report", description=main.__doc__)
    parser.add_argument("run_dir", type=Path, help="a run folder of tasched-night/-simulate")
    parser.add_argument("--out", type=Path, default=None, help="report folder (RUN_DIR/report)")
    parser.add_argument(
        "--source",
        choices=("auto", "ledger", "bag"),
        default="auto",
        help="read observations from the bag (auto: when RUN_DIR/bag exists)",
    )
    args = parser.parse_args(argv)
    print(f"report: {write_report(args.run_dir, args.out, args.source)}")
    return 0
