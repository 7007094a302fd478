"""A weather night with a non-default dispatch config through the graph equals the offline run.

The dome closes and reopens with the simulated clouds (the forecast errs), so queues are revised
mid-horizon (the site closes and reopens) under ``dispatch.n_reserve=1`` and
``dispatch.min_task_slots=2``: every record of the graph's ledger must equal the offline
:class:`Simulator`'s.
"""

from __future__ import annotations

import subprocess

import pytest
import yaml

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import Outcome
from tasched_ros.core.sim.verify import compare, simulate_offline
from tasched_ros.core.survey.ledger import Ledger

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def weather_config(pair_config):
    config = yaml.safe_load(pair_config.read_text())
    config["simulation"]["weather"] = True
    config["dispatch"] = {"n_reserve": 1, "min_task_slots": 2}
    # short spells and a forecast that errs: the dome closes on planned work (seed 3: offline,
    # 8 of 22 records ABORTED)
    config["weather"] = {"clear_mean_s": 3600.0, "cloudy_mean_s": 1800.0, "cloud_sigma": 0.25,
                         "cloud_tau_s": 900.0, "forecast_cloud_sigma": 0.3}
    path = pair_config.with_name("night_pair_weather.yaml")
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def test_weather_night_with_a_non_default_dispatch_equals_the_offline_run(weather_config,
                                                                          tmp_path, night):
    proc = subprocess.run(night(weather_config, tmp_path / "run", "--no-report"),
                          capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    offline = simulate_offline(load_run_config(weather_config))
    with Ledger(tmp_path / "run" / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
    # the weather mattered: closing domes skipped or aborted planned work
    outcomes = set(offline.table.outcome.tolist())
    assert {Outcome.SKIPPED, Outcome.ABORTED} & outcomes, outcomes
    assert Outcome.COMPLETED in outcomes
    result = compare(graph, offline.table)
    assert result.identical, result
