"""The night's accounting names a site that produced no result, from the ledger alone."""

from __future__ import annotations

import sqlite3
from collections import Counter

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.replan import replan_horizon, replan_id
from tasched_ros.core.loop.survey_loop import SurveyLoop
from tasched_ros.core.sim.simulator import Simulator
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.supervisor.accounting import account, describe


def test_a_site_without_results_is_silent_and_named(tmp_path):
    path = tmp_path / "ledger.sqlite"
    config = load_run_config(None, ["inputs.site_set=n2", "inputs.fields=50"])
    with Ledger(path) as ledger:
        list(Simulator(config, ledger).run(1))
    before = {a.site: a for a in account(path)}
    assert len(before) == 2 and not any(a.silent for a in before.values())
    assert all(a.with_result == a.planned_blocks > 0 for a in before.values())
    lost = sorted(before)[0]
    with sqlite3.connect(path) as db:  # the site never reported
        db.execute("DELETE FROM observations WHERE site = ?", (lost,))
    after = {a.site: a for a in account(path)}
    assert after[lost].silent and after[lost].with_result == 0
    assert not after[sorted(before)[1]].silent
    assert describe(list(after.values()))[0].startswith(f"site {lost} was SILENT")


def test_a_plans_blocks_count_until_its_replan_took_over(tmp_path):
    """After a re-plan from t the site's work is the re-plan's: the first plan counts to t."""
    path = tmp_path / "ledger.sqlite"
    config = load_run_config(None, ["inputs.site_set=n2", "inputs.fields=50"])
    with Ledger(path) as ledger:
        loop = SurveyLoop(config, ledger)
        first = loop.plan(0).plan
        sub = replan_horizon(first.horizon, first.horizon.start + 6 * 3600.0)
        again = loop.plan(0, horizon=sub, plan_id=replan_id(first.plan_id, 1)).plan
    expected = Counter([b.site for b in first.blocks if b.start < sub.start]
                       + [b.site for b in again.blocks])
    assert again.blocks and any(b.start >= sub.start for b in first.blocks)
    assert {a.site: a.planned_blocks for a in account(path)} == dict(expected)
