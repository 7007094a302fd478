"""The environment defaults of every tasched_ros ROS process, and that the user's values win."""

from __future__ import annotations

from tasched_ros.ros import env


def test_defaults_fill_in_localhost_discovery_and_udp():
    environ: dict[str, str] = {}
    env.apply_defaults(environ)
    assert environ[env.DISCOVERY_RANGE_VAR] == "LOCALHOST"
    assert environ[env.TRANSPORTS_VAR] == "UDPv4"


def test_explicit_settings_are_kept():
    environ = {env.DISCOVERY_RANGE_VAR: "SUBNET", env.TRANSPORTS_VAR: "SHM"}
    env.apply_defaults(environ)
    assert environ[env.DISCOVERY_RANGE_VAR] == "SUBNET"
    assert environ[env.TRANSPORTS_VAR] == "SHM"
