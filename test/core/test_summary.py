"""The run summary on a hand-made horizon: missed blocks, n/a metrics, JSON without NaN."""

import json

import numpy as np

from tasched_ros.core.model import (
    GlobalPlan,
    Horizon,
    ObservationRecord,
    Outcome,
    PlanStatistics,
    SchedulingBlock,
    SolveStatus,
    Visibility,
)
from tasched_ros.core.survey.feedback import update_weights
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.metrics import survey_metrics
from tasched_ros.core.survey.summary import (
    horizon_summary,
    markdown_table,
    read_summary,
    table_rows,
    write_summary,
)

HORIZON = Horizon(0.0, 4 * 1800.0, 300.0, 1800.0)


def block(k, field):
    return SchedulingBlock(f"p/b{k}", field, 0.0, 0.0, "s1", k, k * 1800.0, (k + 1) * 1800.0,
                           tuple(range(6 * k, 6 * k + 6)), 1.0, 1.0)


def record(task, k, field, outcome=Outcome.COMPLETED, ok=True, start=None):
    start = k * 1800.0 if start is None else start
    return ObservationRecord(task, f"p/b{k}" if k >= 0 else "", field, "s1", "t1", start,
                             start + 600.0, outcome, airmass=1.2, m5=23.0, quality_ok=ok)


def test_missed_counts_planned_blocks_without_a_completed_observation(tmp_path):
    plan = GlobalPlan("p", HORIZON, [block(k, 1 + k % 2) for k in range(4)],
                      PlanStatistics(status=SolveStatus.OPTIMAL, gap=1e-9))
    shape = (1, 2, HORIZON.n_slots)
    vis = Visibility(HORIZON, ("s1",), np.array([1, 2]), np.ones(shape, bool),
                     np.full((1, 2, HORIZON.n_blocks), 0.5), np.ones((1, HORIZON.n_slots), bool))
    with Ledger(":memory:") as ledger:
        ledger.record_plan(plan)
        ledger.record_many([
            record("a", 0, 1),  # b0 good
            record("b", 1, 2, ok=False),  # b1 poor: completed, so not missed
            record("c", 2, 1, Outcome.FAILED),  # b2 failed: missed
            record("d", 2, 1, Outcome.SKIPPED, start=2 * 1800.0 + 600),
            record("r", -1, 2, start=3 * 1800.0 + 900),  # a reserve task, no block
        ])  # b3: no report at all: missed
        feedback = update_weights(ledger, "p")
        metrics = survey_metrics(ledger.observations(), np.array([1, 2]), [vis], {"s1": 1})
        entry = horizon_summary(ledger, 0, HORIZON, plan, metrics, feedback)
    assert entry["blocks"] == {"planned": 4, "missed": 2}
    assert entry["results"] == {"observations": 5, "completed": 3, "failed": 1, "aborted": 0,
                                "skipped": 1}
    assert (feedback.n_good, feedback.n_poor, feedback.n_missed) == (1, 1, 2)
    # field 2: reserve r after the poor b1, which counts in no metric -> no interval anywhere
    assert np.isnan(metrics.uc_min) and metrics.n_uc_intervals == 0
    rows = write_summary(tmp_path, [entry])
    text = (tmp_path / "summary.json").read_text()
    assert "NaN" not in text and json.loads(text)["days"][0]["metrics"]["uc_min"] is None
    assert table_rows(read_summary(tmp_path)) == rows  # null read back as NaN, printed n/a
    assert rows[0]["missed"] == "2/4" and rows[0]["UC"] == "n/a" and rows[0]["Poor"] == "1"
    assert rows[0]["completed/failed/aborted/skipped"] == "3/1/0/1"
    assert rows[0]["Observations"] == "2"
    md = (tmp_path / "summary.md").read_text()
    assert md.startswith(f"# Run {tmp_path.name}\n") and markdown_table(rows) in md
