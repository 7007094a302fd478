"""A whole night through the node graph, against the offline simulator: prints the figures.

Runs ``tasched-night`` (multi-process by default; the shipped config: 20 sites x 2 telescopes,
1000 fields, one 24 h horizon), then the offline :class:`Simulator` for the same config and seed,
and reports: wall seconds, wall time from the horizon start on /clock to the plan's
publication, result count, whether the executed schedules are identical (and how many records
differ), constraint violations and early starts. Targets on a 2-core machine: <= 120 s wall,
plan <= 5 s after the horizon start.

Usage: ``.venv/bin/python bench/bench_night.py [--single-process] [--speed X] [--clock-rate HZ]
[--set k=v ...]``.
"""

from __future__ import annotations

import argparse
import functools
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from tasched_ros.core.config import RunConfig, load_run_config
from tasched_ros.core.sim.verify import OfflineNight, compare, early_starts, simulate_offline
from tasched_ros.core.survey.audit import AuditSky, count_violations
from tasched_ros.core.survey.ledger import Ledger

NIGHT = str(Path(sys.executable).parent / "tasched-night")


@functools.cache
def offline_night(overrides: tuple[str, ...]) -> tuple[RunConfig, OfflineNight]:
    """The config and its offline run: deterministic, so a soak computes it once."""
    config = load_run_config(None, list(overrides))
    return config, simulate_offline(config)


def measure(overrides: list[str], out: Path, *, speed: float = 2000.0,
            clock_rate: float = 10.0, extra: tuple[str, ...] = ()) -> dict[str, str] | None:
    """One ``tasched-night`` and the offline run of the same config: the figures, or None."""
    cmd = [NIGHT, "--out", str(out), "--speed", str(speed), "--clock-rate", str(clock_rate),
           *[f"--set={o}" for o in overrides], *extra]
    print("running:", " ".join(cmd), flush=True)
    t0 = time.perf_counter()
    status = subprocess.run(cmd, check=False, stdout=subprocess.DEVNULL).returncode
    wall = time.perf_counter() - t0
    if status != 0:
        print(f"tasched-night failed with status {status} (logs: {out / 'logs'})")
        return None
    night = json.loads((out / "night.json").read_text())
    t1 = time.perf_counter()
    config, offline = offline_night(tuple(overrides))
    offline_s = time.perf_counter() - t1
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
        early = early_starts(ledger, [p["plan_id"] for p in night["plans"]])
    result = compare(graph, offline.table)
    missing = offline.planned_task_ids - set(graph.task_id.tolist())
    # a restarted site re-dispatches from its restart: a block may go to its other telescope
    # (another task id, the same visit), so a lost visit shows here, not in the task count
    missing_blocks = offline.planned_block_ids - set(graph.block_id.tolist())
    if not result.identical:
        print("first differences:", result.only_graph[:5], result.only_offline[:5],
              result.differing[:5])
    return {
        "mode": " ".join(extra) or "fork",
        "wall s (tasched-night, total)": f"{wall:.1f}",
        "wall s (supervisor: start to global exit)": f"{night['wall_s']:.1f}",
        "first /clock after start, wall s": f"{night['first_clock_wall_s']:.1f}",
        "plan published, wall s after start": ", ".join(
            f"{p['wall_s']:.1f}" for p in night["plans"] if p["day"] is not None),
        "plan after horizon start on /clock, wall s": ", ".join(
            "n/a" if p["plan_after_horizon_start_s"] is None
            else f"{p['plan_after_horizon_start_s']:.2f}"
            for p in night["plans"] if p["day"] is not None),
        "re-plans": str(sum(p["day"] is None for p in night["plans"])),
        "results (ledger rows)": str(len(graph)),
        "results seen on /observation_results": str(night["results_seen"]),
        "planned tasks without a result": str(len(missing)),
        "planned blocks without a result (any telescope)": str(len(missing_blocks)),
        "offline simulator records": str(len(offline.table)),
        "offline simulator, s": f"{offline_s:.1f}",
        "identical to offline": str(result.identical),
        "differing records": str(result.n_differing),
        "violations (graph ledger)": str(count_violations(
            graph, offline.visibilities,
            AuditSky(config.sites(), config.fields(), config.visibility))),
        "tasks started before their block": str(early),
        "processes restarted at their request": ", ".join(
            r["process"] for r in night.get("restarts", [])) or "none",
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    parser.add_argument("--speed", type=float, default=2000.0)  # tasched-night's defaults
    parser.add_argument("--clock-rate", type=float, default=10.0)
    parser.add_argument("--single-process", action="store_true")
    parser.add_argument("--out", type=Path, default=None)
    args = parser.parse_args()
    out = args.out or Path(tempfile.mkdtemp(prefix="bench_night_")) / "run"
    figures = measure(args.overrides, out, speed=args.speed, clock_rate=args.clock_rate,
                      extra=("--single-process",) if args.single_process else ())
    if figures is None:
        return 1
    width = max(map(len, figures))
    for key, value in figures.items():
        print(f"{key.ljust(width)}  {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
