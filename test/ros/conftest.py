"""Fixtures for the tests that run real DDS: one probe node and one echo process per module."""

from __future__ import annotations

import os
import textwrap

import pytest

try:
    import rclpy  # noqa: F401
    import tasched_interfaces  # noqa: F401
except ImportError as exc:  # pragma: no cover - only without `make setup`
    if os.environ.get("TASCHED_REQUIRE_ROS") == "1" or os.environ.get("CI") == "true":
        raise
    pytest.skip(
        f"ROS 2 not installed in this venv ({exc}); run `make setup`", allow_module_level=True
    )

from tasched_ros.ros.harness import RosHarness, node_command, start_process, stop_process

ECHO_PARAMS = textwrap.dedent(
    """\
    /**/tasched_echo:
      ros__parameters:
        depth: 37
    """
)


@pytest.fixture(scope="module")
def ros(ros_domain_id):
    """A probe node in its own context, spun in a thread; torn down after the module.

    One for the module, not one a test: a new participant spends seconds in discovery before
    its first endpoint matches, and the endpoints of a test are its own (new topics or a new
    subscription), so a test cannot hear an earlier one's messages unless it is latched.
    """
    harness = RosHarness(f"probe_{os.getpid()}", domain_id=ros_domain_id)
    yield harness
    harness.close()


@pytest.fixture(scope="module")
def echo(ros_domain_id, tmp_path_factory):
    """An echo process (``python -m tasched_ros.testing.echo``) started with a params file.

    Yields its namespace. Each module gets a distinct namespace, so a late message from one
    module's echo cannot reach another's probes.
    """
    params = tmp_path_factory.mktemp("echo") / "echo.yaml"
    params.write_text(ECHO_PARAMS)
    namespace = f"/echo_{os.getpid()}_{abs(hash(params)) % 10_000}"
    cmd = [
        *node_command("tasched_ros.testing.echo"),
        "--ros-args",
        "--params-file",
        str(params),
        "-r",
        f"__ns:={namespace}",
    ]
    proc = start_process(cmd, domain_id=ros_domain_id)
    yield namespace
    out = stop_process(proc)
    if proc.returncode not in (0, -2):
        print(out)
    assert "echoing 10 message types" in out and "depth=37" in out, out
