"""Cadence targets through the TargetBook: visits within their intervals, across horizons/sites.

The book is driven the way the global scheduler drives it (a plan per horizon, a result per
visit); every planned visit is then checked from outside: consecutive starts by brute force
against [min, max], each visit inside the window, and the follow-up limits at the chosen site
with astropy's own sun, moon and target positions (not the planner's visibility mask).
"""

from __future__ import annotations

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import AltAz, EarthLocation, SkyCoord, get_body, get_sun
from astropy.time import Time
from astropy.utils import iers

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.targets import RunningPlan, TargetBook
from tasched_ros.core.model import ObservationRecord, Outcome, SchedulingBlock
from tasched_ros.core.sky.ephemeris import compute_ephemeris
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.targets import Target, TargetStatus

iers.conf.auto_download = False

CONFIG = load_run_config()
SITES = CONFIG.sites()
DAYS = [CONFIG.horizon_at(d) for d in range(2)]
RUNS = [RunningPlan(h, compute_ephemeris(SITES, h)) for h in DAYS]
H = DAYS[0]
HOUR = 3600.0


def cadence(target_id: str = "c1", **kw) -> Target:
    base = dict(target_id=target_id, name="SN2026cad", ra_deg=150.0, dec_deg=-20.0,
                window_start=H.start, window_end=DAYS[-1].end, priority=5.0, duration_s=600.0,
                filter="r")
    return Target(**{**base, **kw})


def book(ledger: Ledger | None = None) -> TargetBook:
    return TargetBook(ledger or Ledger(":memory:"), SITES, survey=CONFIG.visibility,
                      config=CONFIG.follow_up)


def result(block: SchedulingBlock, outcome: Outcome = Outcome.COMPLETED, *, late_s: float = 0.0,
           quality_ok: bool = True) -> ObservationRecord:
    """The visit as a telescope reports it, ``late_s`` after the block's planned start."""
    start = block.start + late_s
    return ObservationRecord(f"{block.block_id}/t1", block.block_id, block.field_id, block.site,
                             "t1", start, start + 700.0, outcome, quality_ok=quality_ok)


def observe(b: TargetBook, target_id: str, *, late_s: float = 0.0, days=RUNS,
            poor: int | None = None) -> list[ObservationRecord]:
    """Run the target through the horizons: each planned visit completes (visit ``poor`` once
    with poor quality first); a target waiting for a later plan gets it. The good records."""
    b.new_plan(days[0], days[0].horizon.start)
    good, day = [], 0
    while not b.targets[target_id].state.final:
        t = b.targets[target_id]
        if t.state == TargetStatus.PENDING:
            day += 1
            if day == len(days):
                break
            b.expire(days[day].horizon.start)
            b.new_plan(days[day], days[day].horizon.start)
            continue
        block = b.blocks[target_id][0]
        if poor == t.visits_done + 1:
            poor = None
            bad = result(block, late_s=late_s, quality_ok=False)
            b.ledger.record(bad)
            b.on_result(bad, bad.end)
            continue
        rec = result(block, late_s=late_s)
        assert b.ledger.record(rec)
        b.on_result(rec, rec.end)
        good.append(rec)
    return good


def site(name: str):
    return next(s for s in SITES if s.name == name)


def check_from_outside(t: Target, records: list[ObservationRecord]) -> None:
    """Brute force over every pair of consecutive visits, and the sky by astropy."""
    starts = [r.start for r in records]
    assert len(starts) == t.n_visits
    for a, b in zip(starts, starts[1:]):
        assert t.min_interval_s <= b - a, (a, b)
        assert not t.max_interval_s or b - a <= t.max_interval_s, (a, b)
    limits = CONFIG.follow_up
    for r in records:
        assert t.window_start <= r.start and r.end <= t.window_end
        s = site(r.site)
        where = EarthLocation.from_geodetic(s.lon_deg * u.deg, s.lat_deg * u.deg,
                                            s.height_m * u.m)
        when = Time(np.arange(r.start, r.end + 1.0, 60.0), format="unix")
        frame = AltAz(obstime=when, location=where)
        star = SkyCoord(t.ra_deg * u.deg, t.dec_deg * u.deg).transform_to(frame)
        sun = get_sun(when).transform_to(frame)
        moon = get_body("moon", when, where).transform_to(frame)
        assert star.alt.deg.min() >= limits.min_altitude_deg - 0.05, r
        assert sun.alt.deg.max() <= limits.twilight_deg + 0.05, r
        # topocentric here; a geocentric moon may sit up to its parallax (~1 deg) elsewhere
        assert moon.separation(star).deg.min() >= limits.min_moon_separation_deg - 1.0, r


@pytest.mark.parametrize("late_s", [0.0, 240.0])
def test_three_visits_within_their_intervals_at_the_sites_that_start_soonest(late_s):
    b = book()
    b.new_plan(RUNS[0], H.start)
    t, _ = b.submit(cadence(n_visits=3, min_interval_s=2 * HOUR, max_interval_s=6 * HOUR),
                    H.start)
    assert t.state == TargetStatus.SCHEDULED and t.block_ids[0].endswith("/v1")
    records = observe(b, "c1", late_s=late_s)
    done = b.targets["c1"]
    assert done.state == TargetStatus.OBSERVED and done.visits_done == 3
    assert "3/3 visits done" in done.reason
    check_from_outside(done, records)
    # each visit a block of its own; the one planned after a late start still keeps the rule
    assert len({r.block_id for r in records}) == 3
    assert len({r.site for r in records}) > 1  # visit 2 went where it could start soonest


def test_a_visit_beyond_the_horizon_waits_pending_for_the_next_plan_and_survives_a_restart(
        tmp_path):
    path = tmp_path / "ledger.sqlite"
    t = cadence(n_visits=2, min_interval_s=26 * HOUR, max_interval_s=30 * HOUR)
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(RUNS[0], H.start)
        b.submit(t, H.start)
        first = result(b.blocks["c1"][0])
        ledger.record(first)
        waiting, changed = b.on_result(first, first.end)
        assert waiting.state == TargetStatus.PENDING and waiting.visits_done == 1
        assert "1/2 visits done" in waiting.reason and "not before" in waiting.reason
        assert changed == set() and b.blocks_for(first.site)  # the done visit stays in the plan
    with Ledger(path) as ledger:  # a restarted global scheduler: cadence state from the ledger
        b = book(ledger)
        assert repr(b.targets["c1"]) == repr(waiting)  # repr: NaN (not scheduled) == NaN
        b.new_plan(RUNS[1], DAYS[1].start)
        again = b.targets["c1"]
        assert again.state == TargetStatus.SCHEDULED and again.block_ids[0].endswith("/v2")
        second = result(b.blocks["c1"][0])
        b.on_result(second, second.end)
    assert b.targets["c1"].state == TargetStatus.OBSERVED
    check_from_outside(b.targets["c1"], [first, second])


def test_poor_visits_and_repeated_results_do_not_count():
    b = book()
    b.new_plan(RUNS[0], H.start)
    b.submit(cadence(n_visits=2, min_interval_s=2 * HOUR, max_interval_s=8 * HOUR), H.start)
    records = observe(b, "c1", poor=2)
    done = b.targets["c1"]
    assert done.state == TargetStatus.OBSERVED and done.visits_done == 2
    check_from_outside(done, records)
    # the poor visit 2 was planned again: the good one is a later block of its own
    rows = b.ledger.records()
    assert [r.quality_ok for r in rows] == [True, False, True]
    assert len({r.block_id for r in rows}) == 3
    # a re-sent result: the ledger keeps it once, and the book does not count it again
    assert not b.ledger.record(records[0])
    assert b.on_result(records[0], records[-1].end + 60.0) == (None, set())
    assert b.targets["c1"].visits_done == 2


def test_a_missed_maximum_interval_or_window_expires_naming_the_visits():
    b = book()
    b.new_plan(RUNS[0], H.start)
    b.submit(cadence(n_visits=3, min_interval_s=2 * HOUR, max_interval_s=3 * HOUR), H.start)
    first = result(b.blocks["c1"][0])
    b.on_result(first, first.end)
    # the site failed visit 2 after the last start the rule allowed: nothing later can keep it
    late = first.start + 3 * HOUR + 1.0
    failed = result(b.blocks["c1"][0], Outcome.FAILED)
    t, _ = b.on_result(failed, late)
    assert t.state == TargetStatus.PENDING and "cannot start by" in t.reason
    assert b.expire(late) == {first.site}  # the done visit's block leaves the plan too
    t = b.targets["c1"]
    assert t.state == TargetStatus.EXPIRED and "max_interval_s=10800" in t.reason
    assert "1/3 visits done" in t.reason
    # a window that ends between visits
    b.submit(cadence("c2", n_visits=2, min_interval_s=2 * HOUR, window_end=H.start + 8 * HOUR),
             H.start)
    one = result(b.blocks["c2"][0])
    b.on_result(one, one.end)
    b.expire(H.start + 8 * HOUR)
    assert b.targets["c2"].state == TargetStatus.EXPIRED
    assert "window ended with" in b.targets["c2"].reason and "/2 visits done" in \
        b.targets["c2"].reason


def test_no_visit_is_planned_so_late_that_the_later_visits_cannot_fit():
    b = book()
    b.new_plan(RUNS[0], H.start)
    n, gap = 3, 4 * HOUR
    t, _ = b.submit(cadence(n_visits=n, min_interval_s=gap, window_end=H.start + 14 * HOUR),
                    H.start)
    assert t.state == TargetStatus.SCHEDULED
    room = t.window_end - (n - 1) * gap - 600.0  # the last start leaving the later visits room
    for block in b.blocks["c1"]:
        # the site may start it later in its visible run, never past that room
        latest = H.start + (block.visible_slots[-1] + 1) * H.slot_s - (block.end - block.start)
        assert block.start <= latest <= room


def test_a_visit_replanned_while_under_way_counts_once_from_its_earlier_block():
    b = book()
    b.new_plan(RUNS[0], H.start)
    b.submit(cadence(n_visits=3, min_interval_s=2 * HOUR, max_interval_s=6 * HOUR), H.start)
    first = result(b.blocks["c1"][0])
    b.on_result(first, first.end)
    under_way = b.blocks["c1"][0]
    # a new plan from the start (it carries nothing) while visit 2 exposes: planned again
    b.new_plan(RUNS[0], under_way.start + 60.0)
    newer = b.blocks["c1"][0]
    assert newer.block_id != under_way.block_id and newer.block_id.endswith("/v2")
    assert b.on_result(result(under_way, quality_ok=False), under_way.start + 700.0) == (
        None, set())  # a poor copy of the old block: the newer attempt stands
    done = result(under_way)
    t, changed = b.on_result(done, done.end)
    assert t.visits_done == 2 and t.block_ids[0].endswith("/v3")
    assert newer.site in changed and newer.block_id not in {
        x.block_id for s in SITES for x in b.blocks_for(s.name)}
    assert b.on_result(done, done.end + 5.0) == (None, set())  # never counted twice
    assert b.targets["c1"].visits_done == 2
