"""rclpy <-> rosbags: a message class from its type name, QoS profiles both ways.

The recorder writes the QoS its publishers offer into the bag (rosbags ``Qos``); the replay
offers them again (rclpy ``QoSProfile``); both need the message class of a ``pkg/msg/Name``.
"""

from __future__ import annotations

import importlib
from collections.abc import Sequence

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)
from rosbags.interfaces import (
    Qos,
    QosDurability,
    QosHistory,
    QosLiveliness,
    QosReliability,
    QosTime,
)

NS = 1_000_000_000


def message_class(msgtype: str) -> type:
    """The rclpy message class of ``pkg/msg/Name``; ValueError naming it if not importable."""
    try:
        package, kind, name = msgtype.split("/")
        return getattr(importlib.import_module(f"{package}.{kind}"), name)
    except (ValueError, ImportError, AttributeError) as exc:
        raise ValueError(f"message type {msgtype!r} is not importable here ({exc})") from exc


def to_bag_qos(profile: QoSProfile) -> Qos:
    """An rclpy QoS profile as rosbags records it in metadata.yaml (offered_qos_profiles)."""

    def span(duration: Duration) -> QosTime:
        sec, nsec = divmod(duration.nanoseconds, NS)
        return QosTime(sec, nsec)

    return Qos(
        history=QosHistory(int(profile.history)),
        depth=int(profile.depth),
        reliability=QosReliability(int(profile.reliability)),
        durability=QosDurability(int(profile.durability)),
        deadline=span(profile.deadline),
        lifespan=span(profile.lifespan),
        liveliness=QosLiveliness(int(profile.liveliness)),
        liveliness_lease_duration=span(profile.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(profile.avoid_ros_namespace_conventions),
    )


def latched(offered: Sequence[Qos]) -> bool:
    """True when the topic's publishers offered transient_local (its last message latched)."""
    return any(q.durability == QosDurability.TRANSIENT_LOCAL for q in offered)


def replay_qos(offered: Sequence[Qos], depth: int = 1000) -> QoSProfile:
    """A publisher QoS that serves what the recorded publishers served.

    Reliable (serves reliable and best-effort subscribers alike); transient_local with the
    recorded depth when a recorded publisher latched, so late joiners get the last message.
    """
    if latched(offered):
        keep = max(q.depth for q in offered if q.durability == QosDurability.TRANSIENT_LOCAL)
        return QoSProfile(
            history=HistoryPolicy.KEEP_LAST,
            depth=max(1, keep),
            reliability=ReliabilityPolicy.RELIABLE,
            durability=DurabilityPolicy.TRANSIENT_LOCAL,
            liveliness=LivelinessPolicy.AUTOMATIC,
        )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=depth,
        reliability=ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.VOLATILE,
    )
