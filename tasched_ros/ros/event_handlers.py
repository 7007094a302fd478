"""Nodes without rclpy's default QoS event handlers.

rclpy gives every publisher and subscription two event handlers by default (incompatible QoS,
incompatible type), and each is one more waitable that the executor rebuilds its wait set
with and asks "ready?" -- in Python -- at every wake-up. A site process (a site scheduler and
its drivers) so polled 56 handlers besides its 28 endpoints, while the graph's own endpoints
always use the named profiles of :mod:`tasched_ros.ros.qos` and never mismatch. A node of
this package therefore creates an endpoint without handlers unless the caller passes its own.
A third party's endpoint with a wrong QoS is still reported: by its own node's default
handlers, and by the conformance kits, whose readers use the contract's profiles.
"""

from __future__ import annotations

from rclpy.event_handler import PublisherEventCallbacks, SubscriptionEventCallbacks

NO_PUBLISHER_EVENTS = PublisherEventCallbacks(use_default_callbacks=False)
NO_SUBSCRIPTION_EVENTS = SubscriptionEventCallbacks(use_default_callbacks=False)


class WithoutEventHandlers:
    """Mixin for a :class:`rclpy.node.Node` subclass: endpoints without default handlers.

    It also covers the endpoints rclpy makes for the node (``/parameter_events``, the sim-time
    ``/clock`` subscription), which go through the same two methods.
    """

    def create_publisher(self, *args, event_callbacks=None, **kwargs):
        return super().create_publisher(  # type: ignore[misc]
            *args, event_callbacks=event_callbacks or NO_PUBLISHER_EVENTS, **kwargs)

    def create_subscription(self, *args, event_callbacks=None, **kwargs):
        return super().create_subscription(  # type: ignore[misc]
            *args, event_callbacks=event_callbacks or NO_SUBSCRIPTION_EVENTS, **kwargs)
