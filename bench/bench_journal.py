"""The telescope driver's journal: what one telescope's night of events costs, by visit count.

Every visit writes three events to the journal (the exposure begun, a liveness mark, its result),
each made durable before the driver goes on, so this cost sits inside the driver's tick. Writes a
fresh journal per run (in a temporary folder: the disk the runs' folders use) and prints the
median wall and CPU milliseconds of each night size. ``--other FILE`` times a journal module
from another revision alongside, alternating run by run (e.g. ``git show REV:tasched_ros/core/
telescope/journal.py > /tmp/old_journal.py``), so the two are measured side by side.

Usage: ``.venv/bin/python bench/bench_journal.py [--visits 20 60 200] [--runs 7]
[--other FILE]``.
"""

from __future__ import annotations

import argparse
import importlib.util
import statistics
import sys
import tempfile
import time
from pathlib import Path
from types import ModuleType

from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.telescope import journal


def load_other(path: Path) -> ModuleType:
    """``path`` as a sibling of the journal module (its relative imports resolve the same)."""
    name = "tasched_ros.core.telescope._bench_other_journal"
    spec = importlib.util.spec_from_file_location(name, path)
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module  # dataclasses look their module up
    spec.loader.exec_module(module)
    return module


def visit(k: int) -> ObservationRecord:
    return ObservationRecord(f"k{k}", f"b{k}", k, "paranal", "t1", 60.0 * k, 60.0 * k + 45.0,
                             Outcome.COMPLETED, airmass=1.2, seeing_arcsec=0.8,
                             sky_mag_arcsec2=21.0, m5=23.1)


def night(module: ModuleType, path: Path, visits: int) -> tuple[float, float]:
    """Wall and CPU milliseconds of ``visits`` visits' events into a fresh journal."""
    wall, cpu = time.perf_counter(), time.process_time()
    j = module.VisitJournal.open(path)
    for k in range(visits):
        j.begin(visit(k), 60.0 * k)
        j.alive(60.0 * k + 30.0)
        j.finished(visit(k))
    getattr(j, "close", lambda: None)()
    return (time.perf_counter() - wall) * 1e3, (time.process_time() - cpu) * 1e3


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--visits", type=int, nargs="+", default=[20, 60, 200])
    parser.add_argument("--runs", type=int, default=7)
    parser.add_argument("--other", type=Path, help="a journal.py from another revision")
    args = parser.parse_args()
    modules = {"this": journal, **({"other": load_other(args.other)} if args.other else {})}
    folder = Path(tempfile.mkdtemp(prefix="bench_journal_"))
    print(f"| visits | {' | '.join(f'{m}: wall / CPU ms (median)' for m in modules)} |")
    print(f"|---|{'---|' * len(modules)}")
    for visits in args.visits:
        times: dict[str, list[tuple[float, float]]] = {m: [] for m in modules}
        for run in range(args.runs):
            for name, module in modules.items():
                times[name].append(night(module, folder / f"{name}{visits}_{run}", visits))
        cells = [f"{statistics.median(w for w, _ in t):.1f} / "
                 f"{statistics.median(c for _, c in t):.1f}" for t in times.values()]
        print(f"| {visits} | {' | '.join(cells)} |", flush=True)
    print(f"\n{args.runs} runs per size, alternating (journals in {folder})")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
