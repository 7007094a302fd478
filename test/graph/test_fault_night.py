"""A night with random telescope faults through the graph equals the offline run.

The fault model (``faults.mtbf_h`` / ``faults.mttr_h``, seeded) fails ALMA's t2 twice in the
3 h night (seed 3: at 43 and 128 min, for 27 and 44 min). The mock driver fails and is repaired
at those instants on the sim clock; the site scheduler hears the FAULT status and reassigns, as
the offline site loop does when the same fault begins: every record of the graph's ledger must
equal the offline :class:`Simulator`'s. Automatic re-plans are on (``replan.enabled``, a
telescope out after 10 min): the global scheduler re-plans the rest of the night three times
(t2 out, back, out again) at the instants the offline run does, with the same plans.
"""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest
import yaml

from tasched_ros.core.config import RunConfig, load_run_config
from tasched_ros.core.loop.replan import replan_number
from tasched_ros.core.model import GlobalPlan, Outcome
from tasched_ros.core.sim.simulator import Simulator
from tasched_ros.core.sim.verify import compare, simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.world.faults import simulate_faults

pytestmark = pytest.mark.ros


@pytest.fixture(scope="module")
def fault_config(pair_config):
    config = yaml.safe_load(pair_config.read_text())
    config["faults"] = {"mtbf_h": 2.0, "mttr_h": 0.5}
    config["replan"] = {"enabled": True, "out_of_service_after_s": 600.0}
    path = pair_config.with_name("night_pair_faults.yaml")
    path.write_text(yaml.safe_dump(config, sort_keys=False))
    return path


def assert_plans_equal_offline(ledger_path: Path, config: RunConfig) -> dict[str, GlobalPlan]:
    """The graph's plans are the offline run's: ids, horizons, re-plan reasons, blocks.

    Returns the offline run's plans by id (its day's first plan, then the re-plans).
    """
    with Ledger(ledger_path, read_only=True) as ledger:
        graph_plans = {p: ledger.plan(p) for p in ledger.plan_ids()}
    with Ledger(":memory:") as ledger:  # the offline run's plans, to compare with the graph's
        next(Simulator(config, ledger).run(1))
        offline_plans = {p: ledger.plan(p) for p in ledger.plan_ids()}
    assert list(graph_plans) == list(offline_plans)
    for pid, plan in offline_plans.items():
        theirs = graph_plans[pid]
        assert theirs.horizon == plan.horizon, pid
        assert theirs.stats.detail.split(";")[0] == plan.stats.detail.split(";")[0], pid
        assert ([(b.block_id, b.n_telescopes) for b in theirs.blocks]
                == [(b.block_id, b.n_telescopes) for b in plan.blocks]), pid
    first = config.horizon_at(0)
    assert all(first.start < p.horizon.start < first.end for p in list(graph_plans.values())[1:])
    return offline_plans


def run_against_offline(config_path: Path, out: Path, night):
    """Run the night of ``config_path``; its config, offline run, ledger rows and plans.

    The plans are checked equal to the offline run's on the way (assert_plans_equal_offline).
    """
    proc = subprocess.run(night(config_path, out, "--no-report"),
                          capture_output=True, text=True, timeout=400)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    config = load_run_config(config_path)
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        graph = ledger.observations()
    plans = assert_plans_equal_offline(out / "ledger.sqlite", config)
    return config, simulate_offline(config), graph, plans


def test_a_night_with_random_faults_equals_the_offline_run(fault_config, pair_config, tmp_path,
                                                           night):
    config, offline, graph, offline_plans = run_against_offline(fault_config, tmp_path / "run",
                                                                night)
    assert [replan_number(p) for p in offline_plans] == [0, 1, 2, 3]
    # night.json times the day's plan from its horizon start; a re-plan is held for instead
    timings = json.loads((tmp_path / "run" / "night.json").read_text())["plans"]
    assert [t["day"] for t in timings] == [0, None, None, None]
    assert [t["plan_after_horizon_start_s"] is None for t in timings] == [False, True, True, True]

    # the faults mattered offline: one hit an exposure, and work planned on the failed
    # telescope went elsewhere or was lost
    faults = simulate_faults(config.sites(), config.horizon_at(0), config.faults,
                             config.simulation.seed)
    assert faults, "the seed draws no fault"
    table = offline.table
    assert Outcome.ABORTED in set(table.outcome.tolist())
    clear = simulate_offline(load_run_config(pair_config)).table
    hit = {(f.site, f.telescope) for f in faults}
    on_failed = {str(b) for b, s, t in zip(clear.block_id, clear.site, clear.telescope,
                                           strict=True) if (s, t) in hit}
    where = {str(b): (s, t) for b, s, t in zip(table.block_id, table.site, table.telescope,
                                              strict=True)}
    assert any(where.get(b) not in hit for b in on_failed), "no block moved or missed"
    assert np.count_nonzero(table.outcome == Outcome.COMPLETED) > 0

    result = compare(graph, table)
    assert result.identical, result
