"""The supervisor's process-group helper ends whole groups, even children that ignore SIGINT."""

from __future__ import annotations

import os
import time

from tasched_ros.launch.procgroup import ProcessGroup, group_members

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
    t0 = time.monotonic()
    group.stop(grace_s=0.5)
    assert group_members(stubborn.pgid) == [] and group_members(polite.pgid) == []
    assert polite.proc.returncode == -2  # SIGINT was enough
    assert stubborn.proc.returncode == -9  # needed SIGKILL after SIGINT and SIGTERM
    assert time.monotonic() - t0 < 3.0
    assert (tmp_path / "logs" / "stubborn.log").exists()
