"""The graph-vs-offline comparison: a record judged good on one side only is a difference.

The metrics count only good COMPLETED observations, and the next plan's history reads them: a
night whose records agree in time and outcome but not in quality is not the same night (a
5-site night's drivers, matched late to the weather, judged two first visits under the
default sky and planned day 1's re-plans from another history).
"""

from __future__ import annotations

from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.sim.verify import compare
from tasched_ros.core.survey.ledger import Ledger


def table(good: bool):
    with Ledger(":memory:") as ledger:
        ledger.record_many([
            ObservationRecord("a", "ba", 1, "s1", "t1", 0.0, 600.0, Outcome.COMPLETED),
            ObservationRecord("b", "bb", 2, "s1", "t2", 0.0, 600.0, Outcome.COMPLETED,
                              quality_ok=good)])
        return ledger.observations()


def test_records_differing_only_in_quality_are_not_identical():
    assert compare(table(True), table(True)).identical
    result = compare(table(True), table(False))
    assert not result.identical and result.differing == ("b",)
