"""Follow-up planning: the soonest start under the relaxed limits, n telescopes at once."""

from __future__ import annotations

import math
from dataclasses import replace

import numpy as np
import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import Mode
from tasched_ros.core.planning.follow_up import FollowUpConfig, needed_slots, plan_target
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
