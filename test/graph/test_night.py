"""``tasched-night`` runs the whole graph as separate processes and matches the simulator.

One short night (2 sites x 2 telescopes, 50 fields, a 3 h horizon) through every node, each
in its own process; its ledger must hold a result for every planned task and equal, record by
record, the offline :class:`Simulator` for the same config and seed (no faults).
"""

from __future__ import annotations

import json
import signal
import subprocess
import time
from pathlib import Path

import pytest
from proc_tree import children_of

from tasched_ros.cli import simulate
from tasched_ros.core.config import load_run_config
from tasched_ros.core.sim.verify import compare, early_starts, simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.summary import read_summary, table_rows
from tasched_ros.supervisor.procgroup import process_groups

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def finished_night(pair_config, tmp_path_factory, night):
    out = tmp_path_factory.mktemp("night") / "run"
    t0 = time.monotonic()
    proc = subprocess.run(night(pair_config, out), capture_output=True, text=True, timeout=240)
    return proc, out, time.monotonic() - t0


def test_night_exits_cleanly_and_leaves_the_run_folder(finished_night):
    proc, out, wall = finished_night
    assert proc.returncode == 0, proc.stdout + proc.stderr
    for name in ("ledger.sqlite", "plan_statistics.json", "summary.json", "summary.md",
                 "night.json", "config.json"):
        assert (out / name).exists(), name
    logs = sorted(p.stem for p in (out / "logs").glob("*.log"))
    assert logs == ["bag_recorder", "global_scheduler", "sim_clock", "site_alma",
                    "site_cerro_tololo", "weather"]
    assert sorted(p.stem for p in (out / "params").glob("*.yaml")) == logs
    info = json.loads((out / "night.json").read_text())
    assert all(p["status"] is not None for p in info["processes"].values())
    assert "UNO" in proc.stdout and "TAR" in proc.stdout  # the metrics table
    assert info["results_seen"] > 0
    print(f"night wall {wall:.1f} s")


def test_every_planned_task_has_a_result_equal_to_the_offline_simulator(finished_night,
                                                                        pair_config):
    proc, out, _ = finished_night
    assert proc.returncode == 0, proc.stderr
    offline = simulate_offline(load_run_config(pair_config))
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
        plan_ids = [p["plan_id"] for p in json.loads((out / "night.json").read_text())["plans"]]
        assert early_starts(ledger, plan_ids) == 0
    assert offline.planned_task_ids and len(graph) > 0
    assert offline.planned_task_ids <= set(graph.task_id.tolist()), "a task without result"
    result = compare(graph, offline.table)
    assert result.identical, result


def dispatched(run: Path) -> bool:
    """Both sites hold the plan and their drivers their queues: the night is executing."""
    logs = [run / "logs" / f"site_{site}.log" for site in ("alma", "cerro_tololo")]
    return all(log.exists() and " dispatched " in log.read_text() for log in logs)


def test_sigint_mid_run_stops_every_process_and_exits_non_zero(pair_config, tmp_path, night):
    proc = subprocess.Popen(night(pair_config, tmp_path / "run", "--speed", "100"),
                            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        deadline = time.monotonic() + 30.0
        # recorder, global scheduler, clock, weather and the two sites' processes
        while len(children_of(proc.pid)) < 6 and time.monotonic() < deadline:
            time.sleep(0.1)
        kids = children_of(proc.pid)
        assert len(kids) == 6, kids
        while not dispatched(tmp_path / "run") and time.monotonic() < deadline + 30.0:
            time.sleep(0.1)  # mid-run: nodes up, executing
        assert dispatched(tmp_path / "run"), "the night never began"
        assert proc.poll() is None
        proc.send_signal(signal.SIGINT)
        out, _ = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert proc.returncode != 0, out
    groups = process_groups()
    assert [k for k in kids if k in groups] == [], "a child's process group survived"
    assert all(not Path(f"/proc/{k}").exists() for k in kids)


def test_the_night_leaves_the_summary_that_tasched_simulate_leaves(finished_night, pair_config,
                                                                   tmp_path):
    proc, out, _ = finished_night
    assert proc.returncode == 0, proc.stderr
    assert simulate.main(["--config", str(pair_config), "--no-report", "--out",
                          str(tmp_path)]) == 0
    night, offline = read_summary(out), read_summary(tmp_path)
    assert night and [e["plan_id"] for e in night] == [e["plan_id"] for e in offline]
    for key in ("results", "blocks", "feedback"):
        assert [e[key] for e in night] == [e[key] for e in offline], key
    assert table_rows(night) == table_rows(offline)  # every metric, as printed
    assert (out / "summary.md").read_text().split("\n", 1)[1] == (
        tmp_path / "summary.md").read_text().split("\n", 1)[1]  # all but the folder's name


def test_the_night_ends_with_the_path_of_its_report(finished_night):
    proc, out, _ = finished_night
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.splitlines()[-1] == f"report: {out / 'report' / 'index.html'}"
    assert "observations read from the bag" in (out / "report" / "index.html").read_text()
    assert (out / "report" / "timeline_day1.png").is_file()


def test_contiguous_horizons_close_on_their_final_reports_and_match_offline(pair_config,
                                                                           tmp_path, night):
    """Two 24 h horizons: day 2 starts where day 1 ends, and the clock holds there until the
    sites have day 2's plan, which the global level makes once day 1 closed. The sites' final
    reports must come at the end, not a slot after it (before 2026-12-25 they never came: each
    day waited out the 120 s report timeout and closed on it, with a WARN)."""
    days = ["--set", "horizon.hours=24", "--days", "2"]
    out = tmp_path / "run"
    proc = subprocess.run(night(pair_config, out, "--speed", "10000", "--no-report", "--no-bag",
                                *days), capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    log = (out / "logs" / "global_scheduler.log").read_text()
    assert "without final reports" not in log
    assert log.count("planned blocks completed") == 4  # both sites, both days
    assert simulate.main(["--config", str(pair_config), *days, "--no-report", "--out",
                          str(tmp_path / "offline")]) == 0
    graph, offline = read_summary(out), read_summary(tmp_path / "offline")
    assert len(graph) == 2 and table_rows(graph) == table_rows(offline)
