"""A re-plan plans from what was known when it was decided, not from what came in after.

A re-plan decided mid-block takes over at the next block boundary. An observation that ends
between the two was not yet done when it was decided: offline it does not exist yet, while the
node graph's sim clock may have moved on and brought it in before the solve ran. Both runs must
plan the same, so the re-plan reads the observations ended by its decision instant only -- and
a restarted global scheduler reloads it on that same history.
"""

from __future__ import annotations

import time

import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.survey_loop import SurveyLoop
from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.survey.ledger import Ledger


@pytest.fixture(scope="module")
def config():
    return load_run_config(None, ["inputs.site_set=n5", "inputs.fields=200",
                                  "replan.enabled=true"])


def replan_with(config, late=None):
    """Plan the day, record ``late``, re-plan 4 h 10 min in: the loop, the re-plan, its ledger."""
    ledger = Ledger(":memory:")
    loop = SurveyLoop(config, ledger)
    first = loop.plan(0)
    t = first.plan.horizon.start + 4 * 3600.0 + 600.0
    ledger.record_many(late(first, t) if late else [])
    request = loop.replan_request(0, t, 1, "test", {})
    return loop, loop.replan(0, request, first, time.monotonic() + 60.0), ledger


def ended_after_the_decision(first, t):
    """A good observation, for each field of the first plan's blocks after ``t``, ended at t+60 s.

    Before the re-plan's horizon (the next block boundary, 20 min on), after its decision.
    """
    fields = sorted({b.field_id for b in first.plan.blocks if b.start > t})
    return [ObservationRecord(f"late/{f}", f"late/{f}", f, "alma", "t1", t + 60.0 - 300.0,
                              t + 60.0, Outcome.COMPLETED) for f in fields]


def test_observations_ended_after_the_decision_do_not_change_the_replan(config):
    _, alone, _ = replan_with(config)
    loop, heard_late, ledger = replan_with(config, ended_after_the_decision)
    decided = heard_late.plan.horizon.start - 1200.0
    assert heard_late.plan.history_until == decided
    assert ledger.observations(until=heard_late.plan.horizon.start).task_id.size > 0
    key = [(b.block_id, b.score) for b in alone.plan.blocks]
    assert [(b.block_id, b.score) for b in heard_late.plan.blocks] == key
    assert heard_late.plan.stats.objective == alone.plan.stats.objective

    # reloaded (a restart), it ranks its reserves on the history it was planned from
    reloaded = loop.reload(0, heard_late.plan.plan_id)
    assert reloaded.plan.history_until == decided
    assert (reloaded.planned.field_scores == heard_late.planned.field_scores).all()
    assert reloaded.reserves == heard_late.reserves
    ledger.close()
