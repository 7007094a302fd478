"""A bad params file stops a real node at start-up with a message naming the parameter.

The nodes are started as their console scripts with ``--ros-args --params-file``, as an
observatory's own launch would start them: a node parameter and a run-config key each.
"""

from __future__ import annotations

import subprocess
import sys
from pathlib import Path

import pytest

from tasched_ros.ros.harness import start_process
from tasched_ros.ros.runner import EXIT_BAD_PARAMETER

pytestmark = pytest.mark.ros


@pytest.mark.parametrize(
    ("node", "script", "key", "yaml_value", "expected"),
    [
        ("sim_clock", "tasched-sim-clock", "speed", "1.0e9", "out of range"),
        ("sim_clock", "tasched-sim-clock", "speed", '"fast"', "expecting type 'DOUBLE'"),
        ("weather", "tasched-weather", "horizon.slot_minutes", "0.0", "out of range"),
        ("site_scheduler", "tasched-site-scheduler", "dispatch.n_reserve", "-2", "out of range"),
    ],
    ids=["node_param_range", "node_param_type", "config_key_range", "config_key_int"],
)
def test_bad_params_file_rejected(tmp_path, ros_domain_id, node, script, key, yaml_value,
                                  expected):
    params = tmp_path / "bad.yaml"
    params.write_text(f"/**:\n  ros__parameters:\n    site: subaru\n"
                      f"/**/{node}:\n  ros__parameters:\n    {key}: {yaml_value}\n")
    executable = str(Path(sys.executable).parent / script)
    proc = start_process([executable, "--ros-args", "--params-file", str(params)],
                         domain_id=ros_domain_id)
    try:
        out, _ = proc.communicate(timeout=60)
    except subprocess.TimeoutExpired:
        proc.kill()
        raise
    assert proc.returncode == EXIT_BAD_PARAMETER, out
    assert f"invalid parameter '{key}' of node '{node}'" in out
    assert expected in out
