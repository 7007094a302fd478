"""A small hand-driven graph for the recorder tests: one process, known publishers, counted.

Run as a script: ``python graph_publisher.py FOLDER [RECORDERS]``. It publishes

* ``/clock`` (reliable, volatile) from 2026-03-21T00:00Z, 60 sim s per message at 20 Hz;
* ``/site_a/site_plan`` (latched): one plan *before* the recorder starts, more after;
* ``/diag_be`` (DiagnosticArray, best effort): a best-effort publisher must not be missed;
* ``/mixed`` (DiagnosticArray): latched first, then a best-effort publisher joins (the recorder
  must re-subscribe best effort to hear it);
* ``/late/result`` (ObservationResult, reliable): a publisher that only appears mid-run;

writes ``FOLDER/ready`` once the first plan is latched (the test then starts the recorder),
waits until the ``RECORDERS`` recorders (default 1) subscribed (each has two /clock
subscriptions: its raw one and its sim-time one),
publishes, and keeps what it sent, per topic, in ``FOLDER/sent.json`` (the counts on the
publishing side). ``FOLDER/stop`` ends the clock and the process.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.qos import QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import ObservationResult, SitePlan

from tasched_ros.ros import qos
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.timeconv import ns_to_time_msg

T0_NS = 1_773_964_800 * 1_000_000_000  # 2026-03-20T00:00:00Z
STEP_NS = 60 * 1_000_000_000
BEST_EFFORT = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
N_PLANS, N_DIAG, N_RESULTS, N_MIXED = 4, 40, 120, 5
TOPICS = ("/clock", "/site_a/site_plan", "/diag_be", "/mixed", "/late/result")


def wait_for(condition, what: str, timeout_s: float = 60.0) -> None:
    end = time.monotonic() + timeout_s
    while not condition():
        if time.monotonic() > end:
            raise SystemExit(f"graph_publisher: no {what} after {timeout_s:g} s")
        time.sleep(0.05)


def main(folder: Path, recorders: int = 1) -> None:
    sent: dict[str, int] = {}
    with RosHarness("graph_publisher") as ros:
        node = ros.node
        clock = node.create_publisher(Clock, "/clock", qos.CLOCK_QOS)
        plans = node.create_publisher(SitePlan, "/site_a/site_plan", qos.SITE_PLAN_QOS)
        diag = node.create_publisher(DiagnosticArray, "/diag_be", BEST_EFFORT)
        mixed = node.create_publisher(DiagnosticArray, "/mixed", qos.SITE_PLAN_QOS)
        t_ns = T0_NS

        def tick() -> None:
            nonlocal t_ns
            t_ns += STEP_NS
            clock.publish(Clock(clock=ns_to_time_msg(t_ns)))
            sent["/clock"] = sent.get("/clock", 0) + 1
            time.sleep(0.05)

        def send(pub, topic: str, msg) -> None:
            pub.publish(msg)
            sent[topic] = sent.get(topic, 0) + 1

        send(plans, "/site_a/site_plan", SitePlan(site="site_a", plan_id="p0"))
        (folder / "ready").write_text("")
        wait_for(lambda: clock.get_subscription_count() >= 2 * recorders
                 and min(p.get_subscription_count() for p in (diag, plans, mixed)) >= recorders,
                 "the recorder's subscriptions")
        for k in range(1, N_PLANS):
            tick()
            send(plans, "/site_a/site_plan", SitePlan(site="site_a", plan_id=f"p{k}"))
        for k in range(N_DIAG):
            tick()
            status = DiagnosticStatus(name=f"probe_{k}", message="x" * k)
            send(diag, "/diag_be", DiagnosticArray(status=[status]))
        for k in range(N_MIXED):
            tick()
            send(mixed, "/mixed", DiagnosticArray(status=[DiagnosticStatus(name=f"latched_{k}")]))
        # a best-effort publisher joins the latched topic: the recorder must re-subscribe
        mixed_be = node.create_publisher(DiagnosticArray, "/mixed", BEST_EFFORT)
        wait_for(lambda: mixed_be.get_subscription_count() >= recorders or tick(),
                 "re-subscription")
        for _ in range(40):  # the writer sees the match first: give the reader's side 2 s,
            tick()           # or the first best-effort samples can land before it matched
            #                  (0.5 s lost one sample in a CI-like run on a quiet machine)
        for k in range(N_MIXED):
            tick()
            send(mixed_be, "/mixed", DiagnosticArray(status=[DiagnosticStatus(name=f"be_{k}")]))
        # a topic that only appears now; wait until the recorder subscribed to it
        late = node.create_publisher(ObservationResult, "/late/result", qos.TELESCOPE_RESULT_QOS)
        wait_for(lambda: late.get_subscription_count() >= recorders or tick(), "late subscriber")
        for k in range(N_RESULTS):
            send(late, "/late/result", ObservationResult(task_id=f"t{k}", field_id=k))
            if k % 10 == 0:
                tick()
        tick()
        (folder / "sent.json").write_text(json.dumps(sent))
        while not (folder / "stop").exists():  # the clock keeps running until the test is done
            tick()
            (folder / "sent.json").write_text(json.dumps(sent))


if __name__ == "__main__":
    main(Path(sys.argv[1]), *map(int, sys.argv[2:3]))
