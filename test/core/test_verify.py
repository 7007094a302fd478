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


def test_records_judged_under_another_sky_are_not_identical():
    """Same outcome and the same verdict, another seeing: the graph's driver judged it under a
    sky the offline run did not have (issue 11's mid-slew aborts took the default sky)."""
    def judged(seeing: float):
        with Ledger(":memory:") as ledger:
            ledger.record(ObservationRecord("a", "ba", 1, "s1", "t1", 0.0, 600.0,
                                            Outcome.COMPLETED, airmass=1.2,
                                            seeing_arcsec=seeing, sky_mag_arcsec2=20.1,
                                            m5=22.5))
            ledger.record(ObservationRecord("n", "bn", 2, "s1", "t1", 600.0, 600.0,
                                            Outcome.ABORTED, quality_ok=False))
            return ledger.observations()

    assert compare(judged(0.8), judged(0.8)).identical  # NaN quality equals NaN quality
    assert compare(judged(0.8), judged(0.8 + 1e-12)).identical  # float noise
    assert compare(judged(0.8), judged(1.1)).differing == ("a",)
