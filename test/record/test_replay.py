"""``tasched-replay`` puts a bag back on DDS: every message, with /clock, latched as latched."""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import ObservationResult, SitePlan

from tasched_ros.cli.replay import main
from tasched_ros.ros import qos
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.timeconv import time_msg_to_ns

from .graph_publisher import N_RESULTS, T0_NS

pytestmark = pytest.mark.ros
REPLAY = str(Path(sys.executable).parent / "tasched-replay")


def test_replay_publishes_every_message_with_clock_and_latches_the_last_plan(
    recorded, ros_domain_id
):
    with RosHarness("replay_probe", domain_id=ros_domain_id) as ros:
        results = ros.collect(ObservationResult, "/late/result", qos.TELESCOPE_RESULT_QOS)
        clock = ros.collect(Clock, "/clock", QoSProfile(
            depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))
        proc = subprocess.Popen(
            [REPLAY, str(recorded.bag), "--rate", "2000", "--delay", "2", "--linger", "20"],
            stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        try:
            lines = []
            for line in proc.stdout:
                lines.append(line)
                if " messages, " in line:  # the last message is out; latched still offered
                    break
            assert " messages, " in lines[-1], "".join(lines)
            ros.wait_for(lambda: len(results) >= N_RESULTS, timeout=10.0, what="the results")
            late = ros.collect(SitePlan, "/site_a/site_plan", qos.SITE_PLAN_QOS)
            ros.wait_for(lambda: late, timeout=10.0, what="the latched plan")
        finally:
            proc.terminate()
            proc.wait(timeout=10)
    assert [r.task_id for r in results] == [f"t{k}" for k in range(N_RESULTS)]
    assert [p.plan_id for p in late] == ["p3"]  # the last plan, to a late joiner
    stamps = [time_msg_to_ns(c.clock) for c in clock]
    assert stamps and stamps == sorted(stamps) and stamps[0] >= T0_NS


def test_replay_refuses_what_it_cannot_play(tmp_path, capsys):
    assert main([str(tmp_path / "no_bag")]) == 2
    assert "not a folder" in capsys.readouterr().err
    with pytest.raises(SystemExit) as stop:
        main([str(tmp_path), "--rate", "0"])
    assert stop.value.code == 2 and "must be > 0" in capsys.readouterr().err
