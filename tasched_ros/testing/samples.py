"""Deterministic sample messages with every field set to a non-default value.

For contract tests, fuzzing bag writers and demos: ``filled(SitePlan, seed=3)`` returns a SitePlan
whose every field (recursively, sequences with two elements) differs from the default. Floats
are multiples of 1/8 so that float32 fields survive a round trip exactly.
"""

from __future__ import annotations

import importlib
import re
from typing import Any

_SEQ = re.compile(r"^sequence<(.+?)(?:, \d+)?>$")
_ARRAY = re.compile(r"^(.+)\[(\d+)\]$")
_INT_MAX = {
    "int8": 127,
    "uint8": 255,
    "int16": 2**15 - 1,
    "uint16": 2**16 - 1,
    "int32": 2**31 - 1,
    "uint32": 2**32 - 1,
    "int64": 2**63 - 1,
    "uint64": 2**64 - 1,
    "char": 255,
    "byte": 255,
}


def _msg_class(type_name: str) -> type:
    package, name = type_name.split("/")
    return getattr(importlib.import_module(f"{package}.msg"), name)


def _value(field: str, field_type: str, seed: int) -> Any:
    if field_type in ("string", "wstring") or field_type.startswith(("string<", "wstring<")):
        return f"{field}-{seed}"
    if field_type in ("double", "float"):
        return 1.0 + seed + 0.125 * (len(field) % 8)
    if field_type == "boolean":
        return True
    if field_type in _INT_MAX:
        if field_type in ("byte",):
            return bytes([1 + seed % 200])
        return 1 + (seed + len(field)) % min(_INT_MAX[field_type], 200)
    seq = _SEQ.match(field_type)
    if seq:
        inner = seq.group(1)
        return [_value(field, inner, seed + k) for k in range(2)]
    arr = _ARRAY.match(field_type)
    if arr:
        return [_value(field, arr.group(1), seed + k) for k in range(int(arr.group(2)))]
    if "/" in field_type:
        return filled(_msg_class(field_type), seed + 1)
    raise TypeError(f"no sample value for field {field!r} of type {field_type!r}")


def filled(msg_type: type, seed: int = 1) -> Any:
    """An instance of ``msg_type`` with every field non-default (see the module docstring)."""
    msg = msg_type()
    for field, field_type in msg_type.get_fields_and_field_types().items():
        if field_type == "uint32" and field == "nanosec":
            setattr(msg, field, 1000 + seed)  # builtin Time/Duration: keep nanosec < 1e9
            continue
        setattr(msg, field, _value(field, field_type, seed))
    return msg


def default_fields(msg: Any) -> list[str]:
    """Names of the top-level fields of ``msg`` that still equal the type's default."""
    blank = type(msg)()
    return [f for f in msg.get_fields_and_field_types() if getattr(msg, f) == getattr(blank, f)]
