"""Missed and poor fields gain weight; good observations reset it; the ledger keeps it."""

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.model import (
    GlobalPlan,
    Horizon,
    ObservationRecord,
    Outcome,
    PlanStatistics,
    SchedulingBlock,
)
from tasched_ros.core.survey.feedback import FeedbackConfig, update_weights
from tasched_ros.core.survey.ledger import Ledger


def rec(task, field, end, outcome=Outcome.COMPLETED, ok=True, block=""):
    return ObservationRecord(task, block or task, field, "s1", "t1", end - 300.0, end, outcome,
                             quality_ok=ok)


def test_missed_twice_outweighs_observed_well_and_persists(tmp_path):
    path = tmp_path / "ledger.sqlite"
    cfg = FeedbackConfig(missed_boost=0.5, poor_boost=0.2, max_weight=10.0)
    with Ledger(path) as led:
        up = update_weights(led, [rec("a", 1, 1000.0, Outcome.FAILED),
                                  rec("b", 1, 2000.0, Outcome.SKIPPED),
                                  rec("c", 2, 1000.0), rec("d", 3, 1500.0, ok=False)],
                            config=cfg)
        assert (up.n_good, up.n_poor, up.n_missed) == (1, 1, 2)
    with Ledger(path) as led:
        w = led.history(np.array([1, 2, 3, 4])).weight
    assert w.tolist() == pytest.approx([1.5**2, 1.0, 1.2, 1.0])
    assert w[0] > w[1]


def test_good_observation_resets_and_cap_holds():
    cfg = FeedbackConfig(missed_boost=1.0, max_weight=3.0)
    with Ledger(":memory:") as led:
        update_weights(led, [rec(f"m{i}", 1, 100.0 * i, Outcome.ABORTED) for i in range(1, 4)],
                       config=cfg)
        assert led.history(np.array([1])).weight[0] == 3.0  # 2**3 = 8 capped at 3
        update_weights(led, [rec("late-miss", 1, 900.0, Outcome.FAILED),
                             rec("good", 1, 800.0)], config=cfg)
        assert led.history(np.array([1])).weight[0] == 2.0  # reset by the good one, then x2
        update_weights(led, [rec("good2", 1, 1000.0), rec("same-time-miss", 1, 1000.0,
                                                         Outcome.FAILED)], config=cfg)
        assert led.history(np.array([1])).weight[0] == 1.0


def test_plan_feedback_counts_each_block_once_and_only_once():
    blocks = [SchedulingBlock(f"p/b{i}", f, 0, 0, "s1", i, 1800.0 * i, 1800.0 * (i + 1), (),
                              1, 1) for i, f in enumerate([1, 1, 2, 3, 3])]
    plan = GlobalPlan("p", Horizon(0.0, 86400.0), blocks, PlanStatistics())
    cfg = FeedbackConfig(missed_boost=1.0, poor_boost=0.5, max_weight=100.0)
    with Ledger(":memory:") as led:
        led.record_plan(plan)
        led.record_many([rec("x1", 1, 900.0, Outcome.FAILED, block="p/b0"),
                         rec("x2", 1, 950.0, Outcome.FAILED, block="p/b0"),  # same block
                         rec("y", 2, 4000.0, ok=False, block="p/b2"),
                         rec("z1", 3, 6000.0, ok=False, block="p/b3"),
                         rec("z2", 3, 6100.0, block="p/b3")])  # b3 good, b4 missed later
        up = update_weights(led, "p", config=cfg)
        assert (up.n_good, up.n_poor, up.n_missed) == (1, 1, 3)
        assert led.history(np.array([1, 2, 3])).weight.tolist() == [4.0, 1.5, 2.0]
        again = update_weights(led, "p", config=cfg)
        assert not again.applied and again.field_ids.size == 0
        assert led.history(np.array([1, 2, 3])).weight.tolist() == [4.0, 1.5, 2.0]
        with pytest.raises(InputError, match="no plan 'q'"):
            update_weights(led, "q")


def test_config_is_validated():
    with pytest.raises(InputError, match="max_weight: 0.5 is outside"):
        load_section(FeedbackConfig, {"max_weight": 0.5}, "feedback")
