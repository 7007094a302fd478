"""Follow-up planning: the soonest start under the relaxed limits, n telescopes at once."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import Mode, Site, Telescope
from tasched_ros.core.planning.follow_up import (
    FollowUpConfig,
    held_telescopes,
    needed_slots,
    plan_target,
    plan_together,
)
from tasched_ros.core.sky.constraints import Limits, sample_sky
from tasched_ros.core.sky.visibility import VisibilityConfig
from tasched_ros.core.survey.targets import Target

CONFIG = load_run_config()
SITES = CONFIG.sites()
H = CONFIG.horizon_at(0)
SURVEY = CONFIG.visibility
FOLLOW = FollowUpConfig()


def target(**kw) -> Target:
    base = dict(target_id="at1", name="AT2026x", ra_deg=150.0, dec_deg=-20.0,
                window_start=H.start, window_end=H.end, priority=5.0, duration_s=600.0,
                filter="r")
    return Target(**{**base, **kw})


def passes(site, t: Target, start: float, end: float, limits: VisibilityConfig) -> bool:
    """Every instant 10 s apart over [start, end] is within ``limits`` (raw thresholds)."""
    times = np.arange(start, end + 1e-6, 10.0)
    return not sample_sky(site, t.ra_deg, t.dec_deg, times).broken(Limits.of(limits, 0)).any()


def test_the_choice_is_observable_and_no_site_could_start_earlier():
    t = target()
    choice = plan_target(t, SITES, H, H.start, survey=SURVEY, config=FOLLOW)
    assert len(choice.blocks) == 1
    b = choice.blocks[0]
    site = next(s for s in SITES if s.name == b.site)
    limits = FOLLOW.limits(SURVEY)
    assert b.mode == Mode.FOLLOW_UP and b.field_id < 0 and b.start == choice.start
    assert passes(site, t, b.start, b.end, limits)
    need = needed_slots(t, SITES, FOLLOW.exposure_s, H.slot_s)
    assert b.end - b.start == need * H.slot_s >= t.duration_s
    # brute force, sample by sample: no site holds an earlier slot-aligned run of that length
    for s in SITES:
        for k in range(int((b.start - H.start) // H.slot_s)):
            start = H.start + k * H.slot_s
            assert not passes(s, t, start, start + need * H.slot_s, limits), (s.name, k)


def test_relaxed_limits_reach_an_evening_target_and_never_daylight():
    # 40 deg east of the March sun: low in the evening twilight only
    t = target(ra_deg=40.0, dec_deg=10.0)
    relaxed = plan_target(t, SITES, H, H.start, survey=SURVEY, config=FOLLOW)
    strict = plan_target(t, SITES, H, H.start, survey=SURVEY,
                         config=FollowUpConfig(min_altitude_deg=SURVEY.min_altitude_deg,
                                               twilight_deg=SURVEY.twilight_deg))
    assert relaxed.blocks and not strict.blocks and "sun <= -18 deg" in strict.reason
    site = next(s for s in SITES if s.name == relaxed.sites[0])
    times = np.arange(relaxed.blocks[0].start, relaxed.blocks[0].end, 10.0)
    sun = sample_sky(site, t.ra_deg, t.dec_deg, times)
    assert not sun.broken(Limits.of(replace(SURVEY, twilight_deg=-12.0, min_altitude_deg=-90,
                                            min_moon_separation_deg=0), 0)).any()
    with pytest.raises(ValueError, match="twilight_deg"):
        FollowUpConfig(twilight_deg=5.0)


def test_more_telescopes_than_one_site_has_go_across_sites_at_one_start():
    t = target(n_telescopes=3)
    choice = plan_target(t, SITES, H, H.start, survey=SURVEY, config=FOLLOW)
    assert sum(b.n_telescopes for b in choice.blocks) == 3 and len(choice.blocks) == 2
    assert {b.start for b in choice.blocks} == {choice.start}
    limits = FOLLOW.limits(SURVEY)
    for b in choice.blocks:
        site = next(s for s in SITES if s.name == b.site)
        assert b.n_telescopes <= site.n_telescopes and passes(site, t, b.start, b.end, limits)


def test_two_telescopes_stay_at_one_site_and_sites_out_of_service_are_skipped():
    t = target(n_telescopes=2)
    first = plan_target(t, SITES, H, H.start, survey=SURVEY, config=FOLLOW)
    assert len(first.blocks) == 1 and first.blocks[0].n_telescopes == 2
    down = {first.sites[0]: 0}
    second = plan_target(t, SITES, H, H.start, survey=SURVEY, config=FOLLOW, in_service=down)
    assert second.sites and first.sites[0] not in second.sites
    assert second.start >= first.start


def test_never_observable_or_past_windows_say_why():
    north = [s for s in SITES if s.lat_deg > 20.0]
    never = plan_target(target(dec_deg=-85.0), north, H, H.start, survey=SURVEY, config=FOLLOW)
    assert not never.blocks and math.isnan(never.start)
    assert "never observable" in never.reason and "20 deg" in never.reason
    short = plan_target(target(window_end=H.start + 600.0, duration_s=500.0), SITES, H, H.start,
                        survey=SURVEY, config=FOLLOW)
    assert not short.blocks and "shorter than" in short.reason
    later = plan_target(target(window_start=H.end + 10.0, window_end=H.end + 9000.0), SITES, H,
                        H.start, survey=SURVEY, config=FOLLOW)
    assert not later.blocks and "outside this horizon" in later.reason


def test_targets_placed_together_leave_each_one_a_telescope():
    """A region's best pointing can go to either site, the second only to the southern one.

    One by one, the best takes the soonest start at the first site listed and the second is
    left sharing that site's one telescope (a visit's time in a window of one visit: one of
    the two is lost); placed together, each has a telescope at the window's start.
    """
    south = Site("south", "South", -70.0, -30.0, 2000.0, (Telescope("t1"),))
    north = Site("north", "North", -70.0, 19.0, 2000.0, (Telescope("t1"),))
    sites = [south, north]
    start = H.start + 16.5 * 3600.0  # local midnight at 70 W, RA 180 deg near the meridian
    best = target(target_id="r/p1", ra_deg=180.0, dec_deg=-10.0, priority=0.6,
                  window_start=start, window_end=start + 900.0)
    second = replace(best, target_id="r/p2", dec_deg=-75.0, priority=0.4)  # never up at 19 N
    kw = dict(survey=SURVEY, config=FOLLOW)
    assert needed_slots(best, sites, FOLLOW.exposure_s, H.slot_s) * H.slot_s == 900.0
    alone = plan_target(best, sites, H, start, **kw)
    after = plan_target(second, sites, H, start, held=held_telescopes(alone.blocks, sites, H),
                        **kw)
    assert alone.sites == after.sites == ("south",)
    together = plan_together([best, second], sites, H, start, **kw)
    assert [c.sites for c in together] == [("north",), ("south",)]
    limits = FOLLOW.limits(SURVEY)
    for t, choice in zip((best, second), together):
        b = choice.blocks[0]
        assert b.start == choice.start == start and b.mode == Mode.FOLLOW_UP
        assert passes(next(s for s in sites if s.name == b.site), t, b.start, b.end, limits)
