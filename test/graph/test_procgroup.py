"""The supervisor's process-group helper ends whole groups, even children that ignore SIGINT."""

from __future__ import annotations

import os
import time

from tasched_ros.supervisor.procgroup import ProcessGroup, group_members

# a leader that ignores SIGINT and SIGTERM and has a grandchild doing the same
STUBBORN = "trap '' INT TERM; sh -c \"trap '' INT TERM; sleep 60\" & sleep 60; wait"


def test_stop_escalates_to_sigkill_and_reaps_the_whole_group(tmp_path):
    group = ProcessGroup(dict(os.environ), tmp_path / "logs")
    polite = group.start("polite", ["sleep", "60"])
    stubborn = group.start("stubborn", ["sh", "-c", STUBBORN])
    deadline = time.monotonic() + 5.0
    while len(group_members(stubborn.pgid)) < 3 and time.monotonic() < deadline:
        time.sleep(0.05)
    assert len(group_members(stubborn.pgid)) >= 3, "leader, sub-shell and sleeps"
    assert polite.pgid != stubborn.pgid != os.getpgrp()
    group.stop(grace_s=0.5)
    assert group_members(stubborn.pgid) == [] and group_members(polite.pgid) == []
    assert polite.proc.returncode == -2  # SIGINT was enough
    assert stubborn.proc.returncode == -9  # needed SIGKILL after SIGINT and SIGTERM
    assert (tmp_path / "logs" / "stubborn.log").exists()


FORKING = """
import os, sys, time
from pathlib import Path
from tasched_ros.supervisor.prefork import preload
from tasched_ros.supervisor.procgroup import ProcessGroup

preload()
group = ProcessGroup({**os.environ, "TASCHED_PROBE": "child"}, Path(sys.argv[1]))
ok = group.fork("plan", ["tasched-plan", "--help"])
bad = group.fork("bad", ["tasched-plan", "--set", "milp.no_such_key=1"])
assert ok.pgid != os.getpgrp()
while len(group.exited()) < 2:
    time.sleep(0.05)
print(ok.proc.returncode, bad.proc.returncode)
import rclpy  # noqa: E402 -- after this, forking must be refused
try:
    group.fork("late", ["tasched-plan", "--help"])
except RuntimeError as exc:
    print("refused:", exc)
"""


def test_fork_runs_the_console_script_in_its_own_session(tmp_path):
    import subprocess
    import sys

    out = subprocess.run([sys.executable, "-c", FORKING, str(tmp_path)], capture_output=True,
                         text=True, timeout=120, check=True).stdout.splitlines()
    assert out[0] == "0 2"  # --help exits 0; a bad --set is refused with status 2
    assert out[1].startswith("refused: rclpy was imported")
    assert "usage: tasched-plan" in (tmp_path / "plan.log").read_text()
    assert "no_such_key" in (tmp_path / "bad.log").read_text()
