"""Declaring node parameters with descriptors, ranges and clear error messages.

Every tasched_ros node declares its parameters through :func:`declare` so that a bad params
file (wrong type, out of range) fails at start-up with a message naming the parameter::

    depth = declare(node, "depth", 10, "queue depth", int_range=(1, 1000))
"""

from __future__ import annotations

import sys
from dataclasses import Field, fields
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


_INT64 = (-(2**63), 2**63 - 1)
_DOUBLE = (-sys.float_info.max, sys.float_info.max)


def setting_descriptor(name: str, f: Field, *, read_only: bool) -> ParameterDescriptor:
    """A ROS descriptor from a core :func:`~tasched_ros.core.inputs.settings.setting` field."""
    meta = f.metadata
    descriptor = ParameterDescriptor(name=name, description=meta.get("doc", ""),
                                     read_only=read_only)
    lo, hi, choices = meta.get("lo"), meta.get("hi"), meta.get("choices")
    default = f.default
    if isinstance(default, int) and not isinstance(default, bool):
        span = (_INT64[0] if lo is None else int(lo), _INT64[1] if hi is None else int(hi))
        descriptor.integer_range = [IntegerRange(from_value=span[0], to_value=span[1], step=0)]
        descriptor.additional_constraints = f"integer in [{span[0]}, {span[1]}]"
    elif isinstance(default, float):
        span = (_DOUBLE[0] if lo is None else float(lo), _DOUBLE[1] if hi is None else float(hi))
        descriptor.floating_point_range = [
            FloatingPointRange(from_value=span[0], to_value=span[1], step=0.0)]
        descriptor.additional_constraints = f"number in [{lo}, {hi}]"
    elif choices:
        descriptor.additional_constraints = f"one of {', '.join(choices)}"
    return descriptor


def declare_section(node: Node, section: str, current: Any, *, read_only: bool) -> dict[str, Any]:
    """Declare every field of the config section ``current`` as ``<section>.<key>``.

    Defaults are the values of ``current`` (the run config file with its overrides), so a params
    file or a launch override of ``milp.time_limit_s`` wins over both. Returns the values.
    """
    values = {}
    for f in fields(current):
        name = f"{section}.{f.name}"
        value = getattr(current, f.name)
        if isinstance(value, tuple):  # no run-config key is a list today; keep them file-only
            continue
        try:
            declared = node.declare_parameter(
                name, value, setting_descriptor(name, f, read_only=read_only))
        except ParameterException as exc:
            raise ParameterError(node.get_name(), name, str(exc)) from exc
        values[f.name] = declared.value
    return values
