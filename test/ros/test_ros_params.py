"""A bad params file stops a node at start-up with a message naming the parameter."""

from __future__ import annotations

import subprocess

import pytest

from tasched_ros.ros.harness import node_command, start_process
from tasched_ros.ros.runner import EXIT_BAD_PARAMETER

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(
    ("yaml_value", "expected"),
    [
        ("5000", "out of range"),  # declared with IntegerRange [1, 1000]
        ('"ten"', "expecting type 'INTEGER'"),  # wrong type
    ],
    ids=["out_of_range", "wrong_type"],
)
def test_bad_params_file_rejected(tmp_path, ros_domain_id, yaml_value, expected):
    params = tmp_path / "bad.yaml"
    params.write_text(f"/**/tasched_echo:\n  ros__parameters:\n    depth: {yaml_value}\n")
    proc = start_process(
        node_command("tasched_ros.testing.echo", "--params-file", str(params)),
        domain_id=ros_domain_id,
    )
    try:
        out, _ = proc.communicate(timeout=30)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == EXIT_BAD_PARAMETER, out
    assert "invalid parameter 'depth' of node 'tasched_echo'" in out
    assert expected in out
