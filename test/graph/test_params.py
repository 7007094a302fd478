"""A parameter out of range stops the night at once, naming the process and the parameter."""

from __future__ import annotations

import json
import subprocess

import pytest

pytestmark = pytest.mark.ros


def test_sim_clock_speed_out_of_range_fails_the_night_naming_it(pair_config, tmp_path, night):
    out = tmp_path / "run"
    proc = subprocess.run(night(pair_config, out, "--speed", "-1"), capture_output=True,
                          text=True, timeout=180)
    assert proc.returncode != 0
    assert "sim_clock exited early with status 2" in proc.stderr, proc.stderr
    assert "invalid parameter 'speed' of node 'sim_clock'" in proc.stderr, proc.stderr
    assert "-1" in (out / "logs" / "sim_clock.log").read_text()
    info = json.loads((out / "night.json").read_text())
    assert info["processes"]["sim_clock"]["status"] == 2
    assert all(p["status"] is not None for p in info["processes"].values()), "all stopped"
