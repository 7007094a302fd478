"""The package's nodes poll no default QoS event handlers, only those a caller asks for.

Each default handler is a waitable rebuilt into the wait set at every wake-up (half of an idle
site process's CPU); the graph's endpoints use the named profiles and never mismatch.
"""

from __future__ import annotations

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.event_handler import SubscriptionEventCallbacks

from tasched_ros.nodes.weather import Weather
from tasched_ros.ros import qos
from tasched_ros.ros.harness import RosHarness
from tasched_ros.ros.managed import ManagedNode

pytestmark = pytest.mark.ros


class Probe(ManagedNode):
    """A managed node with one publisher, one plain and one watched subscription."""

    def configure(self) -> None:
        self.create_publisher(DiagnosticArray, "probe_out", qos.HEARTBEAT_QOS)
        self.create_subscription(DiagnosticArray, "probe_in", lambda m: None, qos.HEARTBEAT_QOS)
        watched = SubscriptionEventCallbacks(incompatible_qos=lambda event: None,
                                             use_default_callbacks=False)
        self.create_subscription(DiagnosticArray, "probe_watched", lambda m: None,
                                 qos.HEARTBEAT_QOS, event_callbacks=watched)


def test_nodes_create_endpoints_without_default_event_handlers(ros_domain_id):
    with RosHarness("event_probe", domain_id=ros_domain_id) as ros:
        weather = Weather(context=ros.context)
        probe = Probe("probe", context=ros.context)
        try:
            # its stations and /parameter_events; a station's only handler is the one it asks
            # for, its writer's matched event (a late reader is sent the slots it missed)
            assert len(list(weather.publishers)) > 1
            assert len(list(weather.waitables)) == len(weather.pubs) > 0
            assert len(list(probe.subscriptions)) == 2
            assert len(list(probe.waitables)) == 1  # only the handler the caller asked for
        finally:
            probe.destroy_node()
            weather.destroy_node()
