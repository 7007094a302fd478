"""Typed, validated configuration sections.

Every tunable of the core lives in a frozen dataclass whose fields carry their range; YAML
sections, CLI overrides and ROS parameters all go through :func:`load_section`, so a bad value
is refused in one place with a message naming the key and the value.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import MISSING, Field, field, fields
from datetime import date
from typing import Any, TypeVar

from ..errors import InputError

T = TypeVar("T")


def setting(default: Any, doc: str, *, lo: float | None = None, hi: float | None = None,
            choices: tuple[str, ...] | None = None,
            item: Callable[[Any, str], Any] | None = None) -> Any:
    """Declare a config field with its documentation and admissible range (inclusive).

    A tuple setting's ``item(value, where)`` checks and converts each element of the list (an
    entry given as a YAML mapping becomes a typed, hashable object); without it the elements
    are kept as given. A typed element has ``to_plain()``, which :func:`plain` writes back.
    """
    meta = {"doc": doc, "lo": lo, "hi": hi, "choices": choices, "item": item}
    if isinstance(default, (list, dict, set)):
        raise TypeError("mutable defaults: use a tuple")
    return field(default=default, metadata=meta)


class Section:
    """Base of the config sections: every field is checked against its :func:`setting`.

    On construction, so a section built in code (``MilpConfig(mip_gap=5.0)``) is refused exactly
    as the same value in a YAML file would be.
    """

    def __post_init__(self) -> None:
        for f in fields(self):  # type: ignore[arg-type]
            value = coerce(f, getattr(self, f.name), f"{type(self).__name__}.{f.name}")
            object.__setattr__(self, f.name, value)


def describe(cls: type) -> list[tuple[str, Any, str]]:
    """(name, default, doc) of each field: used for --help texts and ROS parameter descriptors."""
    return [(f.name, f.default, f.metadata.get("doc", "")) for f in fields(cls)]


def load_section(cls: type[T], data: Mapping[str, Any] | None, source: str) -> T:
    """Build ``cls`` from a mapping, refusing unknown keys, wrong types and out-of-range values."""
    if data is None:
        data = {}
    if not isinstance(data, Mapping):
        raise InputError(f"expected a mapping, got {type(data).__name__}", source=source,
                         value=data)
    known = {f.name: f for f in fields(cls)}
    unknown = sorted(set(map(str, data)) - set(known))
    if unknown:
        raise InputError(f"unknown key {unknown[0]!r}; known keys: {', '.join(sorted(known))}",
                         source=source, value=unknown[0])
    values = {key: coerce(known[key], value, f"{source}: {key}") for key, value in data.items()}
    return cls(**values)


def coerce(f: Field, value: Any, where: str) -> Any:
    """Check one value against its field's default type and declared range."""
    default = f.default if f.default is not MISSING else None
    meta = f.metadata
    if isinstance(default, bool):
        if not isinstance(value, bool):
            raise InputError(f"expected true/false, got {value!r}", source=where, value=value)
        return value
    if isinstance(default, (int, float)) or (default is None and isinstance(value, (int, float))):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise InputError(f"expected a number, got {value!r}", source=where, value=value)
        if not math.isfinite(value):
            raise InputError(f"expected a finite number, got {value!r}", source=where, value=value)
        if isinstance(default, int) and not isinstance(default, bool):
            if float(value) != int(value):
                raise InputError(f"expected an integer, got {value!r}", source=where, value=value)
            value = int(value)
        elif isinstance(default, float):
            value = float(value)
        lo, hi = meta.get("lo"), meta.get("hi")
        if (lo is not None and value < lo) or (hi is not None and value > hi):
            raise InputError(f"{value!r} is outside [{lo}, {hi}]", source=where, value=value)
        return value
    if isinstance(default, str):
        if isinstance(value, (int, float)) and not isinstance(value, bool):
            value = str(value)  # a YAML/CLI scalar such as ``fields: 1000``
        elif isinstance(value, date):  # YAML types an unquoted 2026-04-02T12:00:00Z itself
            value = value.isoformat()
        if not isinstance(value, str):
            raise InputError(f"expected a string, got {value!r}", source=where, value=value)
        choices = meta.get("choices")
        if choices and value not in choices:
            raise InputError(f"{value!r} is not one of {', '.join(choices)}", source=where,
                             value=value)
        return value
    if isinstance(default, tuple):
        if not isinstance(value, (list, tuple)):
            raise InputError(f"expected a list, got {value!r}", source=where, value=value)
        item = meta.get("item")
        if item is None:
            return tuple(value)
        return tuple(item(v, f"{where}[{i}]") for i, v in enumerate(value))
    if default is None and value is None:
        return None
    raise InputError(f"unsupported value {value!r}", source=where, value=value)


def plain(value: Any) -> Any:
    """A setting's value as YAML/JSON data (typed list entries through their ``to_plain``)."""
    if isinstance(value, tuple):
        return [plain(v) for v in value]
    to_plain = getattr(value, "to_plain", None)
    return to_plain() if callable(to_plain) else value
