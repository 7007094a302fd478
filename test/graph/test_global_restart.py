"""The global scheduler SIGKILLed mid-night: ``tasched-night`` starts it again and nothing is lost.

The pair night at 1000x (the 3 h horizon lasts ~11 s wall); once the first result of its last
hour is stored the test kills the global scheduler process with SIGKILL. The supervisor starts
it again (~3 s wall: after the horizon end, when the sites' final reports, latched, are already
out); it reopens the ledger, plans the running horizon again (the same plan: planning reads
only the history before the horizon) and publishes it, the sites keep their plan (same id and
revision) and re-send the results they stored once its heartbeat names a new run and its result
subscription is there, and it must not close the horizon before the results the final reports
count are stored. The ledger must equal the offline run's record by record, the summary too,
and night.json list the restart.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import time
from pathlib import Path

import pytest

from tasched_ros.cli import simulate
from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.sim.verify import compare, simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.summary import read_summary

pytestmark = pytest.mark.ros


def global_scheduler_pid(log: Path) -> int | None:
    """The process whose stdout is the global scheduler's log (the oldest: a solver it may have
    started writes there too), from /proc."""
    found = []
    for entry in filter(str.isdigit, os.listdir("/proc")):
        try:
            if Path(os.readlink(f"/proc/{entry}/fd/1")) == log:
                found.append(int(entry))
        except OSError:
            continue
    return min(found, default=None)


def stored_results(path: Path, *, since: float | None = None, until: float | None = None) -> int:
    """Results starting in [since, until) in the ledger so far (0 while it is being created)."""
    try:
        with Ledger(path, read_only=True) as ledger:
            return len(ledger.observations(since=since, until=until))
    except InputError:  # not there yet, or the global scheduler is creating it right now
        return 0


def test_a_killed_global_scheduler_is_restarted_and_the_night_loses_nothing(
        pair_config, tmp_path, night):
    out = tmp_path / "run"
    cmd = night(pair_config, out, "--no-report")
    cmd[cmd.index("--speed") + 1] = "1000"  # a fresh global takes ~3 s wall: mid-night still
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    horizon = load_run_config(pair_config).horizon_at(0)
    log = out / "logs" / "global_scheduler.log"
    ledger_path = out / "ledger.sqlite"
    killed = None
    try:
        deadline = time.monotonic() + 120.0
        while killed is None and time.monotonic() < deadline and proc.poll() is None:
            if stored_results(ledger_path, since=horizon.end - 3600.0) >= 1 and (
                    pid := global_scheduler_pid(log)) is not None:
                os.kill(pid, signal.SIGKILL)
                killed = pid
            time.sleep(0.1)
        stdout, stderr = proc.communicate(timeout=240)
    finally:
        if proc.poll() is None:
            proc.kill()
    assert killed is not None, "the night ended before the test could kill the global scheduler"
    assert proc.returncode == 0, stdout[-3000:] + stderr[-3000:]
    assert "global_scheduler was killed by signal 9: starting it again" in stderr
    restarts = [(r["process"], r["status"])
                for r in json.loads((out / "night.json").read_text())["restarts"]]
    # and once more if the new one never heard the clock (a lost shared-memory port: it asks)
    assert restarts in ([("global_scheduler", -9)],
                        [("global_scheduler", -9), ("global_scheduler", 75)]), restarts
    offline = simulate_offline(load_run_config(pair_config))
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        result = compare(ledger.observations(), offline.table)
    assert result.identical, result
    assert simulate.main(["--config", str(pair_config), "--no-report", "--out",
                          str(tmp_path / "offline")]) == 0
    night_days, offline_days = read_summary(out), read_summary(tmp_path / "offline")
    for key in ("plan_id", "results", "blocks", "feedback"):
        assert [e[key] for e in night_days] == [e[key] for e in offline_days], key
