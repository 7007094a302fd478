"""The night's accounting names a site that produced no result, from the ledger alone."""

from __future__ import annotations

import sqlite3

from tasched_ros.core.config import load_run_config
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
