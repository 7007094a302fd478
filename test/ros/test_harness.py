"""The harness's executor outlives a callback's exception, as a node's does.

It used to end its spin silently: the supervisor's monitor heard its first /clock before it had
finished building itself, raised, and heard nothing more (a CI night with 24 results in its
ledger and none, nor any plan, in night.json).
"""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import KeyValue

from tasched_ros.ros import qos
from tasched_ros.ros.harness import RosHarness

pytestmark = pytest.mark.ros


def test_a_callback_that_raises_does_not_stop_the_others(ros_domain_id, capfd):
    with RosHarness("harness_probe", domain_id=ros_domain_id) as ros:
        heard: list[str] = []

        def fragile(msg: KeyValue) -> None:
            heard.append(msg.value)
            if msg.value == "first":
                raise RuntimeError("a callback bug")

        ros.node.create_subscription(KeyValue, "harness_probe", fragile, qos.reliable_stream(10))
        pub = ros.publisher(KeyValue, "harness_probe", qos.reliable_stream(10))
        pub.publish(KeyValue(value="first"))
        ros.wait_for(lambda: heard, 10.0, "the first message")
        pub.publish(KeyValue(value="second"))
        ros.wait_for(lambda: heard == ["first", "second"], 10.0, "the second, after the error")
    assert "RuntimeError: a callback bug" in capfd.readouterr().err
