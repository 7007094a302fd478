"""Node tests: the node under test and a probe in one Context, a fake /clock from the probe."""

from __future__ import annotations

import os

import pytest

try:
    import rclpy  # noqa: F401
    import tasched_interfaces  # noqa: F401
except ImportError as exc:  # pragma: no cover - only without `make setup`
    if os.environ.get("TASCHED_REQUIRE_ROS") == "1" or os.environ.get("CI") == "true":
        raise
    pytest.skip(f"ROS 2 not installed ({exc}); run `make setup`", allow_module_level=True)

from nodegraph import Graph

from tasched_ros.ros.harness import RosHarness


@pytest.fixture
def graph(ros_domain_id):
    ros = RosHarness(f"probe_{os.getpid()}", domain_id=ros_domain_id)
    g = Graph(ros)
    yield g
    ros.executor.shutdown(timeout_sec=2.0)
    for node in g.nodes:
        node.destroy_node()
    ros.close()
