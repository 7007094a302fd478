"""A weather night with a non-default dispatch config through the graph equals the offline run.

The dome closes and reopens with the simulated clouds (the forecast errs), so queues are revised
mid-horizon (the site closes and reopens) under ``dispatch.n_reserve=1`` and
``dispatch.min_task_slots=2``: every record of the graph's ledger must equal the offline
:class:`Simulator`'s. Automatic re-plans are on (``replan.enabled``, a site closed 600 s longer
than its forecast said): ALMA's dome, shut by clouds the forecast did not see, re-plans the rest
of the night, and its reopening again -- the same re-plans (ids, reasons, blocks) as offline.
"""

from __future__ import annotations

import pytest
import yaml
from test_fault_night import run_against_offline

from tasched_ros.core.model import Outcome
from tasched_ros.core.sim.verify import compare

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
    # seed 3, offline: ALMA's dome shut at +90 min, open in the forecast until +100 min -> due
    # at +100 min exactly, the end of that forecast-open slot (replan1 from +2 h: closed),
    # then replan2 when it is back. The knife edge: the graph's reports are stamped
    # 1 us past the modelled instants, which tipped it past the next (forecast-closed) slot
    # until ReplanWatch counted a closure from its start to the nearest ms
    config["replan"] = {"enabled": True, "closed_after_s": 600.0}
    path = pair_config.with_name("night_pair_weather.yaml")
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def test_weather_night_with_a_non_default_dispatch_equals_the_offline_run(weather_config,
                                                                          tmp_path, night):
    _, offline, graph, plans = run_against_offline(weather_config, tmp_path / "run", night)
    reasons = [p.stats.detail.split(";")[0] for p in list(plans.values())[1:]]
    assert any("closed" in r and "(forecast open)" in r for r in reasons), reasons
    assert any(" back " in r for r in reasons), reasons
    # the weather mattered: closing domes skipped or aborted planned work
    outcomes = set(offline.table.outcome.tolist())
    assert {Outcome.SKIPPED, Outcome.ABORTED} & outcomes, outcomes
    assert Outcome.COMPLETED in outcomes
    result = compare(graph, offline.table)
    assert result.identical, result
