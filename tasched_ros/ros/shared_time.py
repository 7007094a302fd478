"""One ``/clock`` subscription per process: the other nodes' ROS clocks follow the first's.

rclpy gives every node with ``use_sim_time`` a ``/clock`` subscription of its own, so in a
process of N nodes (a site scheduler and its drivers) each /clock message wakes the executor N
times, and every wake-up rebuilds the wait set of all the process's entities -- measured as the
largest part of an idle site process's CPU (docs/performance.md, session 6). Here the first
node's time source drives the others' clocks: their own /clock subscriptions are removed and
their clocks attached to it, so they read the same time, jump callbacks and ROS-time timers
included. A clock attached late starts from the last time heard, so no node misses where the
night is. rclpy has no public way to share a time source; this uses the node's
``_time_source``, as ``rclpy.node.Node`` itself does.
"""

from __future__ import annotations

from collections.abc import Sequence

from rclpy.node import Node


def share_ros_time(source: Node, others: Sequence[Node]) -> None:
    """Drive the ROS clocks of ``others`` from ``source``'s /clock subscription."""
    for node in others:
        node._time_source.detach_node()  # destroys its /clock subscription, nothing else
        source._time_source.attach_clock(node.get_clock())
