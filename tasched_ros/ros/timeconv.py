"""Conversions between POSIX seconds (the core's instants) and ROS time messages."""

from __future__ import annotations

import math

from builtin_interfaces.msg import Duration, Time

from tasched_ros.core.model import NS_PER_S as _NS
from tasched_ros.core.model import ns_parts


def _split(seconds: float) -> tuple[int, int]:
    if not math.isfinite(seconds):
        raise ValueError(f"cannot convert non-finite seconds {seconds!r} to a ROS time")
    sec, nanosec = ns_parts(seconds)
    if not -(2**31) <= sec < 2**31:
        raise ValueError(f"seconds {seconds!r} out of the int32 range of ROS time")
    return int(sec), int(nanosec)


def to_time_msg(seconds: float) -> Time:
    """POSIX seconds (UTC) -> ``builtin_interfaces/Time`` (nanosecond rounding)."""
    sec, nanosec = _split(seconds)
    return Time(sec=sec, nanosec=nanosec)


def from_time_msg(msg: Time) -> float:
    """``builtin_interfaces/Time`` -> POSIX seconds (float)."""
    return msg.sec + msg.nanosec / _NS


def to_duration_msg(seconds: float) -> Duration:
    """Seconds -> ``builtin_interfaces/Duration``."""
    sec, nanosec = _split(seconds)
    return Duration(sec=sec, nanosec=nanosec)


def from_duration_msg(msg: Duration) -> float:
    """``builtin_interfaces/Duration`` -> seconds (float)."""
    return msg.sec + msg.nanosec / _NS


def time_msg_to_ns(msg: Time) -> int:
    """``builtin_interfaces/Time`` -> integer nanoseconds (exact; for bags and clocks)."""
    return msg.sec * _NS + msg.nanosec


def ns_to_time_msg(ns: int) -> Time:
    """Integer nanoseconds -> ``builtin_interfaces/Time`` (exact)."""
    sec, nanosec = divmod(int(ns), _NS)
    return Time(sec=sec, nanosec=nanosec)
