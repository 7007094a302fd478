"""Message definitions for bags: ROS 2 Jazzy's standard types plus any installed package's .msg.

A rosbag2 connection carries its type's full definition (``ros2msg`` text) and RIHS01 hash, so a
bag decodes without our package. ``rosbags`` ships the standard Jazzy types; our own
(``tasched_interfaces``) and anything else the graph publishes are parsed from the ``.msg`` files
an installed package keeps under ``share/<package>/msg/`` (ament prefixes), with the source
tree's ``msg_defs/`` as the fallback for ``tasched_interfaces``.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

from rosbags.typesys import Stores, get_types_from_msg, get_typestore
from rosbags.typesys.store import Typestore

OUR_PACKAGE = "tasched_interfaces"
SOURCE_MSG_DEFS = Path(__file__).resolve().parents[2] / "msg_defs"


class UnknownTypeError(LookupError):
    """A message type whose .msg definition is in no ament prefix."""


def msg_dirs(package: str) -> list[Path]:
    """Directories that may hold ``package``'s .msg files, most authoritative first."""
    prefixes = [p for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
    dirs = [Path(p) / "share" / package / "msg" for p in [*prefixes, sys.prefix]]
    if package == OUR_PACKAGE:
        dirs.append(SOURCE_MSG_DEFS / "msg")
    return dirs


class BagTypes:
    """A rosbags Typestore that learns a package's messages the first time one is needed."""

    def __init__(self) -> None:
        self.store: Typestore = get_typestore(Stores.ROS2_JAZZY)
        self.definitions: dict[str, tuple[str, str]] = {}
        self.ensure_package(OUR_PACKAGE)

    def ensure_package(self, package: str) -> None:
        """Register every .msg of ``package`` (and, recursively, the packages they use)."""
        folder = next((d for d in msg_dirs(package) if d.is_dir()), None)
        if folder is None:
            raise UnknownTypeError(f"no msg/ folder of package {package!r} in any ament prefix")
        types = {}
        for path in sorted(folder.glob("*.msg")):
            types.update(get_types_from_msg(path.read_text(), f"{package}/msg/{path.stem}"))
        for other in sorted(referenced_packages(types) - {package}):
            if not any(name.startswith(other + "/") for name in self.store.fielddefs):
                self.ensure_package(other)
        self.store.register(types)

    def ensure(self, msgtype: str) -> None:
        """Make ``msgtype`` (``pkg/msg/Name``) known, or raise UnknownTypeError naming it."""
        if msgtype in self.store.fielddefs:
            return
        package, kind, _ = (msgtype.split("/") + ["", ""])[:3]
        if kind != "msg":
            raise UnknownTypeError(f"{msgtype!r} is not a message type (pkg/msg/Name)")
        self.ensure_package(package)
        if msgtype not in self.store.fielddefs:
            raise UnknownTypeError(f"{msgtype!r}: no such .msg in package {package!r}")

    def definition(self, msgtype: str) -> tuple[str, str]:
        """The ``ros2msg`` definition text (dependencies appended) and RIHS01 hash of a type."""
        if msgtype not in self.definitions:
            self.ensure(msgtype)
            msgdef, _ = self.store.generate_msgdef(msgtype, ros_version=2)
            self.definitions[msgtype] = msgdef, self.store.hash_rihs01(msgtype)
        return self.definitions[msgtype]


def referenced_packages(types: dict) -> set[str]:
    """Packages of the message types that the fields of parsed ``types`` refer to."""
    found: set[str] = set()

    def visit(desc) -> None:
        _, arg = desc
        if isinstance(arg, tuple) and len(arg) == 2 and isinstance(arg[0], tuple):
            visit(arg[0])  # array / sequence: (element description, size)
        elif isinstance(arg, str) and "/" in arg:
            found.add(arg.split("/")[0])

    for _, fields in types.values():
        for _, desc in fields:
            visit(desc)
    return found
