"""The bag recorder under a 20-site night's topic load: what it records and what CPU it takes.

A publisher process offers ``--topics`` latched TelescopeStatus topics republished once a
second, ``/diagnostics`` at 60 Hz and ``/clock`` at 10 Hz (roughly a 20-site night's graph) for
``--seconds``; ``tasched-bag-recorder`` records them; the recorder's closing line gives its CPU
time and peak RSS. Prints a markdown row. Runs on ``ROS_DOMAIN_ID`` (default 133) with
localhost discovery. Usage: ``.venv/bin/python bench/bench_recorder.py [--seconds 20]``.
"""

from __future__ import annotations

import argparse
import json
import os
import re
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

BIN = Path(sys.executable).parent


def publish(topics: int, seconds: float) -> None:
    """The load: runs in the child process (``--publish``); prints what it sent as JSON."""
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
    from rclpy.node import Node
    from rosgraph_msgs.msg import Clock
    from tasched_interfaces.msg import TelescopeStatus

    from tasched_ros.ros import qos
    from tasched_ros.ros.timeconv import ns_to_time_msg

    rclpy.init()
    node = Node("bench_load")
    status = [node.create_publisher(TelescopeStatus, f"/s{k}/t1/status", qos.latched())
              for k in range(topics)]
    diag = node.create_publisher(DiagnosticArray, "/diagnostics", qos.DIAGNOSTICS_QOS)
    clock = node.create_publisher(Clock, "/clock", qos.CLOCK_QOS)
    while clock.get_subscription_count() < 2:  # the recorder: its sim time and its recording
        time.sleep(0.1)
    time.sleep(2.0)  # and the other topics discovered
    sent, k, t0 = 0, 0, time.monotonic()
    values = [KeyValue(key="a", value="1")] * 8
    while time.monotonic() - t0 < seconds:
        k += 1
        clock.publish(Clock(clock=ns_to_time_msg(1_800_000_000 * 10**9 + k * 10**9)))
        for j in range(6):
            diag.publish(DiagnosticArray(status=[DiagnosticStatus(name=f"n{j}", values=values)]))
        sent += 7
        if k % 10 == 0:
            for pub in status:
                pub.publish(TelescopeStatus())
            sent += len(status)
        time.sleep(0.1)
    print(json.dumps({"sent": sent}), flush=True)
    node.destroy_node()
    rclpy.shutdown()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--seconds", type=float, default=20.0)
    parser.add_argument("--topics", type=int, default=160)
    parser.add_argument("--publish", action="store_true", help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.publish:
        publish(args.topics, args.seconds)
        return
    env = {**os.environ, "ROS_AUTOMATIC_DISCOVERY_RANGE": "LOCALHOST",
           "ROS_DOMAIN_ID": os.environ.get("ROS_DOMAIN_ID", "133")}
    with tempfile.TemporaryDirectory() as tmp:
        bag = Path(tmp) / "bag"
        recorder = subprocess.Popen(
            [str(BIN / "tasched-bag-recorder"), "--ros-args", "-p", f"output:={bag}",
             "-p", "use_sim_time:=true"], stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
            text=True, env=env)
        load = subprocess.run(
            [sys.executable, __file__, "--publish", "--seconds", str(args.seconds),
             "--topics", str(args.topics)], capture_output=True, text=True, env=env)
        time.sleep(1.0)
        recorder.send_signal(signal.SIGINT)
        out, _ = recorder.communicate(timeout=60)
    sent = json.loads(load.stdout.strip().splitlines()[-1])["sent"]
    found = re.search(r"closed: (\d+) messages on (\d+) topics; CPU ([\d.]+) s, max RSS (\d+)",
                      out)
    if not found:
        raise SystemExit(f"no closing line from the recorder:\n{out}\n{load.stderr}")
    recorded, topics, cpu, rss = found.groups()
    print("| load s | topics | sent | recorded (own /rosout etc. too) | recorder CPU s | "
          "max RSS MB |")
    print("|---|---|---|---|---|---|")
    print(f"| {args.seconds:g} | {topics} | {sent} | {recorded} | {cpu} | {rss} |")


if __name__ == "__main__":
    main()
