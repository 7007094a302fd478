"""An automatic re-plan's content: a closed site's fields go elsewhere while observable.

The day is planned, then ALMA closes 4 h in and the rest of the horizon is re-planned from the
current plan (warm start) without it, as the global scheduler does on a trigger. Observability
of every re-planned block is checked with astropy directly (altitude and Sun at the block's
visible slots), not with the planner's visibility.
"""

from __future__ import annotations

import time

import astropy.units as u
import numpy as np
import pytest
from astropy.coordinates import AltAz, EarthLocation, SkyCoord, get_sun
from astropy.time import Time
from astropy.utils import iers

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.replan import (
    ReplanWatch,
    replan_capacity,
    replan_horizon,
    replan_id,
)
from tasched_ros.core.loop.survey_loop import SurveyLoop
from tasched_ros.core.model import SolveStatus
from tasched_ros.core.planning import greedy, solvers
from tasched_ros.core.planning.global_plan import start_vector
from tasched_ros.core.planning.milp import MilpConfig, build_model
from tasched_ros.core.survey.ledger import Ledger

iers.conf.auto_download = False
CLOSED = "alma"


@pytest.fixture(scope="module")
def replanned():
    cfg = load_run_config(None, ["inputs.site_set=n5", "inputs.fields=200",
                                 "replan.enabled=true"])
    with Ledger(":memory:") as ledger:
        loop = SurveyLoop(cfg, ledger)
        first = loop.plan(0)
        horizon = first.plan.horizon
        t = horizon.start + 4 * 3600.0
        watch = ReplanWatch(loop.sites)
        watch.planned({}, horizon.start)
        for s in loop.sites:
            watch.report(s.name, [] if s.name == CLOSED else [x.name for x in s.telescopes],
                         t - cfg.replan.closed_after_s)
        trigger = watch.due(t, cfg.replan)
        sub = replan_horizon(horizon, t)
        again = loop.plan(0, horizon=sub, plan_id=replan_id(first.plan.plan_id, 1),
                          capacity=replan_capacity(loop.sites, trigger.in_service, sub),
                          reason=f"replan: {trigger.reason}", start=first.plan.blocks)
        yield loop, first, again, trigger, t


def altitudes(blocks, sites) -> tuple[np.ndarray, np.ndarray]:
    """Field and Sun altitude (deg) at the middle visible slot of each block, by astropy."""
    by_name = {s.name: s for s in sites}
    slot_s = 300.0
    times, lon, lat, h, ra, dec = [], [], [], [], [], []
    for b in blocks:
        site = by_name[b.site]
        k = b.visible_slots[len(b.visible_slots) // 2]  # a slot of the plan's horizon
        per_block = round((b.end - b.start) / slot_s)
        times.append(b.start + (k - b.block_index * per_block + 0.5) * slot_s)
        lon.append(site.lon_deg)
        lat.append(site.lat_deg)
        h.append(site.height_m)
        ra.append(b.ra_deg)
        dec.append(b.dec_deg)
    when = Time(np.array(times), format="unix")
    where = EarthLocation.from_geodetic(np.array(lon) * u.deg, np.array(lat) * u.deg,
                                        np.array(h) * u.m)
    frame = AltAz(obstime=when, location=where)
    field = SkyCoord(np.array(ra) * u.deg, np.array(dec) * u.deg).transform_to(frame)
    sun = get_sun(when).transform_to(frame)
    return field.alt.deg, sun.alt.deg


def test_the_closed_sites_fields_are_picked_up_elsewhere_while_observable(replanned):
    loop, first, again, trigger, t = replanned
    assert trigger.in_service[CLOSED] == 0 and CLOSED in trigger.reason
    assert again.plan.plan_id.endswith("-replan1")
    assert again.plan.stats.detail.startswith(f"replan: automatic: {CLOSED} closed")
    assert not [b for b in again.plan.blocks if b.site == CLOSED]
    ahead = [b for b in first.plan.blocks if b.start >= again.plan.horizon.start]
    kept_elsewhere = {b.field_id for b in ahead if b.site != CLOSED}
    lost = {b.field_id for b in ahead if b.site == CLOSED} - kept_elsewhere
    picked = {b.field_id for b in again.plan.blocks} & lost
    assert len(lost) >= 10, "ALMA had work after 4 h to lose"
    assert len(picked) >= len(lost) // 2, (len(picked), len(lost))
    # the sites still observing keep their capacity busy: not fewer blocks than before there
    open_ahead = sum(b.n_telescopes for b in ahead if b.site != CLOSED)
    assert sum(b.n_telescopes for b in again.plan.blocks) >= open_ahead
    alt, sun = altitudes(again.plan.blocks, loop.sites)
    # the slot's middle is within half a slot of the planner's sample: 1.5 deg of motion
    assert alt.min() >= loop.config.visibility.min_altitude_deg - 1.5
    assert sun.max() <= loop.config.visibility.twilight_deg + 1.5


def test_the_warm_start_is_the_current_plan_made_feasible_and_filled(replanned):
    loop, first, again, trigger, _ = replanned
    sub = again.plan.horizon
    history = loop.ledger.history(loop.fields.ids, until=sub.start)
    capacity = replan_capacity(loop.sites, trigger.in_service, sub)
    config = MilpConfig(min_revisit_blocks=3)  # the windows: the flow is only a bound
    model = build_model(again.planned.visibility, loop.fields.priority, history.weight, history,
                        capacity, np.ones(len(loop.fields), np.int64), config)
    start = start_vector(model, first.plan.blocks, sub)
    ahead = [b for b in first.plan.blocks if b.start >= sub.start and b.site != CLOSED]
    assert start.sum() == sum(b.n_telescopes for b in ahead)  # every open block still ahead
    flow = solvers.network_relaxation(model)
    current = solvers.from_start(model, start, flow.best_bound, config.mip_gap)
    assert solvers.feasible(model, current.y) and current.solver == "current plan"
    kept = np.minimum(start, current.y).sum()  # the first plan had no windows: a few go
    assert 0.8 * start.sum() <= kept < start.sum() <= current.y.sum(), (kept, start.sum())
    assert current.objective >= model.objective(greedy.plan(model)) * 0.95
    assert current.objective <= flow.best_bound + 1e-9
    cold = solvers.solve(model, config)
    warm = solvers.solve(model, config, start=start)
    assert solvers.feasible(model, warm.y)
    assert warm.objective >= current.objective - 1e-9  # never worse than where it started
    assert warm.objective >= cold.objective - config.mip_gap * abs(flow.best_bound)


def test_a_replan_past_its_deadline_still_answers_in_time_and_flagged(replanned):
    """replan.deadline_s: the MILP gets what is left of it; past it the warm start goes out."""
    loop, first, again, trigger, _ = replanned
    sub = again.plan.horizon
    history = loop.ledger.history(loop.fields.ids, until=sub.start)
    capacity = replan_capacity(loop.sites, trigger.in_service, sub)
    # a gap no warm start meets: CBC would have to prove it, and has no time to
    config = MilpConfig(min_revisit_blocks=3, lp_fast_path=False, kill_grace_s=0.2,
                        mip_gap=1e-7)
    model = build_model(again.planned.visibility, loop.fields.priority, history.weight, history,
                        capacity, np.ones(len(loop.fields), np.int64), config)
    start = start_vector(model, first.plan.blocks, sub)
    t0 = time.monotonic()
    result = solvers.solve(model, config, start=start, deadline=t0 + 0.3)
    wall = time.monotonic() - t0
    assert wall < 0.3 + config.kill_grace_s + 2.0, wall  # the rounding and greedy: ~0.1 s
    # flagged either way: CBC killed (the warm start goes out) or stopped at its time limit
    # with an incumbent not proven within the gap (a fast machine gets that far in 0.3 s)
    assert result.status in (SolveStatus.GREEDY_FALLBACK, SolveStatus.TIME_LIMIT_INCUMBENT)
    if result.status == SolveStatus.GREEDY_FALLBACK:
        assert "kept the warm start" in result.detail
    assert solvers.feasible(model, result.y) and result.gap > config.mip_gap
