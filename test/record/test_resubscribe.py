"""A re-subscription keeps what the old subscription held but had not handed out yet.

The recorder node is not spun here, so every message DDS delivered to it is still in the
subscription's history (acknowledged to the reliable publisher) when a best-effort publisher
joins and ``discover`` replaces the subscription: the messages must reach the bag, not vanish
with the old subscription (a CI run lost one of ten this way).
"""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from rclpy.duration import Duration
from rclpy.parameter import Parameter
from rclpy.qos import QoSProfile, ReliabilityPolicy

from tasched_ros.nodes.bag_recorder import BagRecorder
from tasched_ros.record.bag_reader import read_messages
from tasched_ros.ros import qos
from tasched_ros.ros.harness import RosHarness

pytestmark = pytest.mark.ros


def test_messages_held_by_the_replaced_subscription_reach_the_bag(ros_domain_id, tmp_path):
    with RosHarness("latched_source", domain_id=ros_domain_id) as ros:
        latched = ros.node.create_publisher(DiagnosticArray, "/mixed", qos.SITE_PLAN_QOS)
        output = Parameter("output", value=str(tmp_path / "bag"))
        recorder = BagRecorder(context=ros.context, parameter_overrides=[output])  # never spun
        try:
            ros.wait_for(lambda: latched.get_subscription_count() == 1, 20, "the recorder")
            for k in range(3):
                latched.publish(DiagnosticArray(status=[DiagnosticStatus(name=f"latched_{k}")]))
            assert latched.wait_for_all_acked(Duration(seconds=10))
            best_effort = QoSProfile(depth=10, reliability=ReliabilityPolicy.BEST_EFFORT)
            ros.node.create_publisher(DiagnosticArray, "/mixed", best_effort)
            ros.wait_for(lambda: len(recorder.get_publishers_info_by_topic("/mixed")) == 2, 20,
                         "the best-effort publisher")
            recorder.discover()
            assert recorder.recordings["/mixed"].qos.reliability == ReliabilityPolicy.BEST_EFFORT
            assert recorder.recordings["/mixed"].count == 3
        finally:
            recorder.destroy_node()
    names = [m.msg.status[0].name for m in read_messages(tmp_path / "bag", {"/mixed"})]
    assert names == ["latched_0", "latched_1", "latched_2"]
