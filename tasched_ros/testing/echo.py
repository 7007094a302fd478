"""A stub node that echoes every tasched_interfaces type back over DDS.

Run as ``python -m tasched_ros.testing.echo``.

Used by the contract tests to prove that every message type of the contract crosses a process
boundary intact: in the node's namespace, topics ``in/<type>`` (reliable, volatile, depth
``depth``) are echoed to ``out/<type>`` (latched). The services and the action are tested
against the real nodes that serve them (``test/nodes``).
"""

from __future__ import annotations

import re
from collections.abc import Sequence

from rclpy.node import Node
from tasched_interfaces import msg as tmsg

from tasched_ros.ros import qos
from tasched_ros.ros.params import declare
from tasched_ros.ros.runner import run_node

MESSAGE_TYPES = (
    tmsg.SkyField,
    tmsg.SchedulingBlock,
    tmsg.SitePlan,
    tmsg.ObservationTask,
    tmsg.TelescopeQueue,
    tmsg.TelescopeStatus,
    tmsg.ObservationResult,
    tmsg.SiteConditions,
    tmsg.SiteReport,
    tmsg.PlanStatistics,
)


def snake(type_name: str) -> str:
    """``SitePlan`` -> ``site_plan``: the topic/service token of a type."""
    return re.sub(r"(?<!^)(?=[A-Z])", "_", type_name).lower()


class EchoNode(Node):
    """Echo every contract type; see the module docstring."""

    def __init__(self) -> None:
        super().__init__("tasched_echo")
        self.depth = declare(
            self, "depth", 10, "depth of the in/* subscriptions", int_range=(1, 1000)
        )
        self.echo_publishers = {}
        self.echo_subscriptions = []
        for msg_type in MESSAGE_TYPES:
            token = snake(msg_type.__name__)
            pub = self.create_publisher(msg_type, f"out/{token}", qos.latched())
            self.echo_publishers[msg_type] = pub
            self.echo_subscriptions.append(
                self.create_subscription(
                    msg_type,
                    f"in/{token}",
                    self._make_echo(msg_type, pub),
                    qos.reliable_stream(self.depth),
                )
            )
        self.get_logger().info(
            f"echoing {len(MESSAGE_TYPES)} message types in namespace "
            f"'{self.get_namespace()}' (depth={self.depth})"
        )

    def _make_echo(self, msg_type, pub):
        def echo(message) -> None:
            pub.publish(message)

        return echo


def main(args: Sequence[str] | None = None) -> int:
    """Entry point (``python -m tasched_ros.testing.echo``)."""
    return run_node(EchoNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
