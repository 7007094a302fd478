"""The offline site loop carries each telescope's visit through the horizon's events."""

from __future__ import annotations

from test_dispatch import H, block, make_site

from tasched_ros.core.model import Fault, Outcome
from tasched_ros.core.site.dispatch import dispatch_site
from tasched_ros.core.site.site_run import run_site
from tasched_ros.core.telescope.execution import Conditions


def test_a_visit_running_through_another_telescopes_fault_is_aborted_by_its_own():
    """t0 exposes block 0 for 30 min; t1 fails and returns meanwhile (two site events), then t0
    fails at 20 min: its visit ends ABORTED there, as the driver's would (it was recorded
    COMPLETED at the first unrelated event before)."""
    site = make_site(2)
    blocks = [block(1, 0, ra=10.0), block(2, 0, ra=20.0), block(3, 1, ra=30.0)]
    state = dispatch_site(site, blocks, H, available={"t0", "t1"}, now=H.start)
    mine = next(t for t in state.planned("t0") if t.end <= H.block_start(1))
    faults = [Fault("obs", "t1", H.start + 300.0, H.start + 600.0),
              Fault("obs", "t0", H.start + 1200.0, H.start + 1500.0)]
    run = run_site(state, lambda t: Conditions(), faults=faults)
    record = next(r for r in run.records if r.task_id == mine.task_id)
    assert record.outcome == Outcome.ABORTED and record.end == H.start + 1200.0
    assert "t0 fault" in record.reason
    assert len({r.task_id for r in run.records}) == len(run.records)  # each reported once
