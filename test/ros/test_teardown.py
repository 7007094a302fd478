"""A stopping process: its nodes release first, and a DDS teardown that hangs cannot keep it.

Real processes, a real participant, SIGINT as the supervisor sends it. The node's
``destroy_node`` sleeps as the entity destruction of a whole 20-site graph stopping at once
blocked in Fast DDS (docs/performance.md, session 16).
"""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time

from tasched_ros.ros.runner import TEARDOWN_S

SCRIPT = textwrap.dedent(
    """\
    import pathlib, sys, time
    from rclpy.node import Node
    from tasched_ros.ros.runner import run_nodes

    marker, hang_s = pathlib.Path(sys.argv[1]), float(sys.argv[2])

    class Slow(Node):
        def __init__(self):
            super().__init__("slow_teardown")
            self.create_publisher(__import__("std_msgs.msg").msg.String, "teardown_probe", 1)
            self.said = False
            self.create_timer(0.05, self.spinning)

        def spinning(self):
            if not self.said:
                self.said = True
                print("up", flush=True)

        def release(self):
            marker.write_text("released")

        def destroy_node(self):
            time.sleep(hang_s)
            super().destroy_node()

    raise SystemExit(run_nodes(lambda: [Slow()], ["slow_teardown"]))
    """
)


def stop_after_up(tmp_path, hang_s: float) -> tuple[int, float, str, str]:
    """Start the script, SIGINT it once up; its status, seconds to exit, marker, stderr."""
    script = tmp_path / "slow.py"
    script.write_text(SCRIPT)
    marker = tmp_path / "marker"
    proc = subprocess.Popen([sys.executable, str(script), str(marker), str(hang_s)],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=os.environ.copy())
    try:
        assert proc.stdout.readline().strip() == "up", proc.stderr.read()
        proc.send_signal(signal.SIGINT)
        t0 = time.monotonic()
        status = proc.wait(timeout=TEARDOWN_S + 30.0)
        took = time.monotonic() - t0
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    text = marker.read_text() if marker.exists() else ""
    return status, took, text, proc.stderr.read()


def test_a_hanging_teardown_ends_the_process_with_its_status_after_releasing(tmp_path):
    status, took, marker, stderr = stop_after_up(tmp_path, hang_s=600.0)
    assert status == 0, stderr
    assert marker == "released"  # what must survive was closed before the teardown
    assert TEARDOWN_S - 0.5 <= took <= TEARDOWN_S + 10.0, took
    assert f"ended with status 0 after {TEARDOWN_S:g} s of shutdown" in stderr


def test_a_prompt_teardown_ends_as_before(tmp_path):
    status, took, marker, stderr = stop_after_up(tmp_path, hang_s=0.0)
    assert status == 0, stderr
    assert marker == "released"
    assert took < TEARDOWN_S, took
    assert "ended with status" not in stderr
