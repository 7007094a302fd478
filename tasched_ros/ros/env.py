"""Environment defaults every tasched_ros ROS process needs; import before ``rclpy.init``.

* ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``: DDS discovery stays on this machine unless the
  operator explicitly sets another range (a real multi-host deployment does).
* ``AMENT_PREFIX_PATH`` gains ``sys.prefix`` when the package is installed into a plain venv
  (PyPI ROS wheels), so ``get_package_share_directory('tasched_ros')`` works without sourcing a
  ROS setup script.

rcl reads these when a context is initialised, not at import, so importing this module anywhere
before ``rclpy.init()`` is enough. ``tasched_ros.ros`` imports it on package import.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

DISCOVERY_RANGE_VAR = "ROS_AUTOMATIC_DISCOVERY_RANGE"
DEFAULT_DISCOVERY_RANGE = "LOCALHOST"


def _prefix_has_ament_index(prefix: str) -> bool:
    return (Path(prefix) / "share" / "ament_index" / "resource_index" / "packages").is_dir()


def apply_defaults(environ: os._Environ[str] | dict[str, str] | None = None) -> None:
    """Set the defaults in ``environ`` (``os.environ`` by default) without overriding the user."""
    env = os.environ if environ is None else environ
    env.setdefault(DISCOVERY_RANGE_VAR, DEFAULT_DISCOVERY_RANGE)
    if _prefix_has_ament_index(sys.prefix):
        parts = [p for p in env.get("AMENT_PREFIX_PATH", "").split(os.pathsep) if p]
        if sys.prefix not in parts:
            env["AMENT_PREFIX_PATH"] = os.pathsep.join([*parts, sys.prefix])


apply_defaults()
