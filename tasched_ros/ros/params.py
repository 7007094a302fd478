"""Declaring node parameters with descriptors, ranges and clear error messages.

Every tasched_ros node declares its parameters through :func:`declare` so that a bad params
file (wrong type, out of range) fails at start-up with a message naming the parameter::

    depth = declare(node, "depth", 10, "queue depth", int_range=(1, 1000))
"""

from __future__ import annotations

from typing import Any

from rcl_interfaces.msg import FloatingPointRange, IntegerRange, ParameterDescriptor
from rclpy.exceptions import ParameterException
from rclpy.node import Node


class ParameterError(ValueError):
    """A parameter override was rejected; ``str()`` names the node and the parameter."""

    def __init__(self, node_name: str, name: str, reason: str) -> None:
        super().__init__(f"invalid parameter '{name}' of node '{node_name}': {reason}")
        self.node_name = node_name
        self.name = name
        self.reason = reason


def declare(
    node: Node,
    name: str,
    default: Any,
    description: str,
    *,
    int_range: tuple[int, int] | None = None,
    float_range: tuple[float, float] | None = None,
    read_only: bool = False,
) -> Any:
    """Declare ``name`` with a descriptor (and range); return its value (default or override).

    Raises :class:`ParameterError` when an override has the wrong type or is out of range.
    """
    descriptor = ParameterDescriptor(description=description, read_only=read_only)
    if int_range is not None:
        lo, hi = int_range
        descriptor.integer_range = [IntegerRange(from_value=int(lo), to_value=int(hi), step=0)]
        descriptor.additional_constraints = f"integer in [{lo}, {hi}]"
    if float_range is not None:
        lo, hi = float_range
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=float(lo), to_value=float(hi), step=0.0)
        ]
        descriptor.additional_constraints = f"number in [{lo}, {hi}]"
    try:
        return node.declare_parameter(name, default, descriptor).value
    except ParameterException as exc:
        reason = str(exc)
        if int_range is not None or float_range is not None:
            reason += f" (allowed: {descriptor.additional_constraints})"
        raise ParameterError(node.get_name(), name, reason) from exc
