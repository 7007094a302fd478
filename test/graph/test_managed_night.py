"""``tasched-night --managed``: the lifecycle manager brings the graph up; the night is the same.

The pair night (2 sites x 2 telescopes, one 3 h horizon) with every managed node started
unconfigured and brought up in order by the supervisor before the clock starts: its ledger
equals, record by record, the offline simulator's, as the default start path's does.
"""

from __future__ import annotations

import json
import subprocess

import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.sim.verify import compare, simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.supervisor.lifecycle import stages

pytestmark = pytest.mark.ros


def test_a_managed_night_brings_every_node_up_in_order_and_equals_offline(pair_config,
                                                                          tmp_path, night):
    out = tmp_path / "run"
    proc = subprocess.run(night(pair_config, out, "--managed", "--no-bag", "--no-report"),
                          capture_output=True, text=True, timeout=240)
    assert proc.returncode == 0, proc.stdout + proc.stderr
    info = json.loads((out / "night.json").read_text())
    brought = [o["node"] for o in info["lifecycle"]]
    assert brought == [n for stage in stages(brought) for n in stage]  # parents first
    assert brought[0] == "/global_scheduler"
    assert len(brought) == 1 + 2 + 4 and {o["state"] for o in info["lifecycle"]} == {"active"}
    # the clock started after the bring-up: no node missed a moment of the night
    assert info["first_clock_wall_s"] >= max(o["wall_s"] for o in info["lifecycle"])
    for site in ("alma", "cerro_tololo"):
        params = (out / "params" / f"site_{site}.yaml").read_text()
        assert "autostart: false" in params
    offline = simulate_offline(load_run_config(pair_config))
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
    assert offline.planned_task_ids <= set(graph.task_id.tolist()), "a task without result"
    result = compare(graph, offline.table)
    assert result.identical, result


def test_a_node_that_does_not_come_up_is_named_in_night_json(pair_config, tmp_path):
    """The supervisor's side of a failed bring-up, with a manager that reports one failure."""
    from tasched_ros.supervisor.lifecycle import Outcome
    from tasched_ros.supervisor.night import Night, parse_args

    run = Night(parse_args(["--config", str(pair_config), "--out", str(tmp_path / "run"),
                            "--managed"]))
    nodes = [n for names in run.managed.values() for n in names]
    assert nodes[0] == "/global_scheduler" and len(nodes) == 7

    bad = "/alma/t2/telescope_driver"

    class Manager:  # what LifecycleManager.bring_up returns when a driver fails to configure
        def bring_up(self, names):
            return [Outcome(n, "unconfigured", "configure failed") if n == bad
                    else Outcome(n, "active") for n in names]

    run.manager = Manager()
    assert not run.bring_up(nodes)
    assert run.lifecycle_failed() == [bad]
    run.record(None)
    listed = json.loads((tmp_path / "run" / "night.json").read_text())["lifecycle"]
    assert [o["node"] for o in listed if o["problem"]] == [bad]
    assert sorted(o["node"] for o in listed) == sorted(nodes)
