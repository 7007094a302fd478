"""tasched-report from a bag alone: a simulated run's ledger written out as the graph's topics.

The bag holds what the node graph would publish -- site plans, plan statistics, every result
(plus a late, weaker duplicate), one dome closure and one telescope fault -- and the run folder
holds nothing else but config.json. The report must show the ledger's numbers, the closure and
the fault.
"""

from __future__ import annotations

import shutil
import sqlite3
from pathlib import Path

import numpy as np
import pytest
from rclpy.serialization import serialize_message
from tasched_interfaces.msg import SiteConditions, SitePlan, TelescopeStatus

from tasched_ros.cli import simulate
from tasched_ros.core.model import Fault, ObservationRecord, Outcome
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.record.bag_writer import BagWriter
from tasched_ros.record.report.cli import write_report
from tasched_ros.record.report.from_bag import from_bag
from tasched_ros.ros import names
from tasched_ros.ros.convert import block_to_msg, record_to_msg, stats_to_msg
from tasched_ros.ros.timeconv import to_time_msg

from .test_report import Page

CLOSED = (3 * 3600.0, 5 * 3600.0)  # seconds after the first horizon start
FAULT = (7 * 3600.0, 8.5 * 3600.0)


def records(ledger_path: Path) -> list[ObservationRecord]:
    db = sqlite3.connect(ledger_path)
    try:
        cols = ('task_id, block_id, field_id, site, telescope, start, "end", outcome, airmass, '
                "seeing_arcsec, sky_mag_arcsec2, m5, quality_ok, reason")
        rows = db.execute(f"SELECT {cols} FROM observations ORDER BY start").fetchall()
    finally:
        db.close()
    return [ObservationRecord(*r[:7], Outcome(r[7]), *r[8:12], bool(r[12]), r[13]) for r in rows]


def write_bag(run: Path, bag: Path) -> dict[str, object]:
    """The run's plans and results as topics; returns what was injected beyond the ledger."""
    with Ledger(run / "ledger.sqlite", read_only=True) as ledger:
        db = sqlite3.connect(run / "ledger.sqlite")
        plan_ids = [r[0] for r in db.execute("SELECT plan_id FROM plans ORDER BY horizon_start")]
        db.close()
        plans = [ledger.plan(p) for p in plan_ids]
    recs = records(run / "ledger.sqlite")
    sites = sorted({b.site for p in plans for b in p.blocks})
    site, tel = recs[0].site, recs[0].telescope
    t0 = plans[0].horizon.start
    messages = []  # (t, topic, msgtype, message)
    for plan in plans:
        h = plan.horizon
        for s in sites:
            msg = SitePlan(site=s, plan_id=plan.plan_id, horizon_start=to_time_msg(h.start),
                           horizon_end=to_time_msg(h.end), slot_s=h.slot_s, block_s=h.block_s,
                           blocks=[block_to_msg(b) for b in plan.for_site(s)])
            messages.append((h.start - 60, names.site_plan_topic(s), "SitePlan", msg))
        messages.append((h.start - 60, names.PLAN_STATISTICS_TOPIC, "PlanStatistics",
                         stats_to_msg(plan.stats, plan.plan_id)))
    done = next(r for r in recs if r.outcome == Outcome.COMPLETED)
    weaker = ObservationRecord(*[getattr(done, f) for f in ("task_id", "block_id", "field_id",
                                                            "site", "telescope", "start", "end")],
                               Outcome.SKIPPED, reason="late duplicate")
    for r in [*recs, weaker]:
        messages.append((r.end + (3600 if r is weaker else 1), names.OBSERVATION_RESULTS_TOPIC,
                         "ObservationResult", record_to_msg(r)))
    for t, is_open in ((t0, True), (t0 + CLOSED[0], False), (t0 + CLOSED[1], True)):
        msg = SiteConditions(site=site, dome_open=is_open, cloud_fraction=0.0, seeing_arcsec=1.0)
        msg.header.stamp = to_time_msg(t)
        messages.append((t, names.site_conditions_topic(site), "SiteConditions", msg))
    for t, state in ((t0, 0), (t0 + FAULT[0], 3), (t0 + FAULT[1], 0)):
        msg = TelescopeStatus(site=site, telescope=tel, state=state)
        msg.header.stamp = to_time_msg(t)
        messages.append((t, names.status_topic(site, tel), "TelescopeStatus", msg))
    with BagWriter(bag) as writer:
        connections = {}
        for t, topic, kind, msg in sorted(messages, key=lambda m: m[0]):
            if topic not in connections:
                connections[topic] = writer.add_topic(topic, f"tasched_interfaces/msg/{kind}", [])
            ns = int(t * 1e9)
            writer.write(connections[topic], ns, ns, serialize_message(msg))
    return {"site": site, "telescope": tel, "t0": t0}


@pytest.fixture(scope="module")
def bag_run(tmp_path_factory):
    base = tmp_path_factory.mktemp("bagreport")
    run = base / "run"
    assert simulate.main(["--days", "2", "--set", "inputs.site_set=n2", "--set",
                          "inputs.fields=100", "--out", str(run)]) == 0
    only_bag = base / "only_bag"
    only_bag.mkdir()
    (only_bag / "config.json").write_text((run / "config.json").read_text())
    injected = write_bag(run, only_bag / "bag")
    return run, only_bag, injected


@pytest.fixture(scope="module")
def bag_data(bag_run):
    return from_bag(bag_run[1])


def numbers(index: Path) -> dict[str, list[list[str | None]]]:
    page = Page()
    page.feed(index.read_text())
    return {t: [[c[1] for c in row] for row in rows] for t, rows in page.tables.items()}


def test_bag_report_shows_the_ledgers_numbers(bag_run):
    run, only_bag, _ = bag_run
    from_ledger = numbers(run / "report" / "index.html")
    from_the_bag = numbers(write_report(only_bag))  # auto: the folder has a bag
    assert "observations read from the bag" in (only_bag / "report" / "index.html").read_text()
    for table_id in ("metrics", "telescopes", "plans"):
        got, want = from_the_bag[table_id], from_ledger[table_id]
        assert [[c is None for c in r] for r in got] == [[c is None for c in r] for r in want]
        # instants travel as builtin_interfaces/Time (nanoseconds) and are float64 UTC seconds
        # on either side (an ulp of 2.4e-7 s at 1.8e9 s): an interval can move by ~1e-7 s,
        # so a small spread (UC of a few intervals, minutes) by ~1e-9 -- hence abs 1e-8 too
        assert [float(c) for r in got for c in r if c is not None] == pytest.approx(
            [float(c) for r in want for c in r if c is not None], rel=1e-9, abs=1e-8,
            nan_ok=True), table_id


def test_bag_dome_and_fault_reach_the_timeline(bag_run, bag_data):
    injected, run = bag_run[2], bag_data
    day = run.days[0]
    site, tel, t0 = injected["site"], injected["telescope"], injected["t0"]
    i = day.visibility.site_names.index(site)
    mids = day.horizon.slot_mids() - t0
    closed = (mids >= CLOSED[0]) & (mids < CLOSED[1])
    assert np.array_equal(day.dome_open[i], ~closed)
    others = [k for k in range(len(day.visibility.site_names)) if k != i]
    assert day.dome_open[others].all()
    assert day.faults == [Fault(site, tel, t0 + FAULT[0], t0 + FAULT[1])]
    assert run.days[1].faults == []


def test_a_weaker_late_duplicate_does_not_replace_a_result(bag_data):
    assert "late duplicate" not in set(bag_data.reason.tolist())
    assert (bag_data.table.outcome != Outcome.SKIPPED).all()


def test_a_bag_beside_a_ledger_that_differs_is_said_on_the_page(bag_run, tmp_path):
    run, only_bag, _ = bag_run
    folder = tmp_path / "both"
    shutil.copytree(only_bag / "bag", folder / "bag")
    shutil.copy(only_bag / "config.json", folder / "config.json")
    shutil.copy(run / "ledger.sqlite", folder / "ledger.sqlite")
    assert from_bag(folder).notes == [f"The bag and the run's ledger hold the same "
                                      f"{len(records(run / 'ledger.sqlite'))} results."]
    db = sqlite3.connect(folder / "ledger.sqlite")
    with db:
        db.execute("DELETE FROM observations WHERE rowid IN "
                   "(SELECT rowid FROM observations LIMIT 3)")
    db.close()
    (note,) = from_bag(folder).notes
    assert "3 only in the bag" in note and "0 only in the ledger" in note
