"""Pieces of the report that the small run does not reach: replans, status spans, dome samples."""

from __future__ import annotations

import numpy as np

from tasched_ros.core.model import (
    Fault,
    GlobalPlan,
    Horizon,
    PlanStatistics,
    SchedulingBlock,
)
from tasched_ros.record.report.figures import label_spots
from tasched_ros.record.report.from_bag import dome_on_slots, down_spans
from tasched_ros.record.report.rundata import in_force

DAY = Horizon(start=20000 * 86400.0)


def block(block_id: str, start: float) -> SchedulingBlock:
    return SchedulingBlock(block_id, 1, 0.0, 0.0, "tug", 0, start, start + 1800.0, (0,), 1.0, 1.0)


def test_a_replan_takes_over_the_blocks_after_it():
    h = DAY
    first = GlobalPlan("p1", h, [], PlanStatistics())
    replan = GlobalPlan("p2", Horizon(h.start + 7200.0, h.duration_s - 7200.0), [],
                        PlanStatistics())
    nxt = GlobalPlan("p3", Horizon(h.end), [], PlanStatistics())
    missed = [[block("a", h.start), block("b", h.start + 9000.0)],
              [block("c", h.start + 9000.0)], [block("d", h.end + 60.0)]]
    kept = in_force([first, replan, nxt], missed)
    # p1's block after the replan is p2's business; the next day's plan is no replan
    assert [b.block_id for b in kept] == ["a", "c", "d"]


def test_fault_spans_run_from_the_first_fault_status_to_the_next_other_one():
    samples = [(10.0, 0), (20.0, 3), (25.0, 3), (30.0, 2), (40.0, 4), (45.0, 3)]
    assert down_spans("tug", "t1", samples, end=100.0) == [Fault("tug", "t1", 20.0, 30.0),
                                                           Fault("tug", "t1", 40.0, 100.0)]
    assert down_spans("tug", "t1", [(5.0, 0), (6.0, 2)], end=100.0) == []


def test_dome_on_slots_holds_the_last_report_and_is_open_before_any():
    h = Horizon(0.0, 3600.0, 300.0, 1800.0)  # slot middles 150, 450, ..., 3450
    samples = [(1000.0, False), (400.0, True), (2000.0, True)]  # out of order on purpose
    got = dome_on_slots(samples, h)
    mids = h.slot_mids()
    assert np.array_equal(got, ~((mids >= 1000.0) & (mids < 2000.0)))


def test_site_labels_never_overlap():
    lon = np.array([-111.6, -111.6, -111.4, -105.8, -104.0, -116.9])  # Arizona and around
    lat = np.array([31.96, 31.96, 32.4, 32.8, 30.7, 33.4])
    names = ["kitt_peak", "kp_second", "mt_graham", "sunspot", "mcdonald", "palomar"]
    spots = label_spots(lon, lat, names)
    boxes = [(x, x + 3.4 * len(n), y) for (x, y), n in zip(spots, names, strict=True)]
    for i, (a0, a1, ay) in enumerate(boxes):
        for b0, b1, by in boxes[i + 1:]:
            assert not (a0 < b1 and b0 < a1 and abs(ay - by) < 6.0)
