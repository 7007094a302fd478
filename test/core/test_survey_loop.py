"""The per-horizon loop the simulator and the node share: plan, then close into the books."""

import numpy as np
import pytest

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.replan import replan_horizon
from tasched_ros.core.loop.survey_loop import SurveyLoop, plan_id_for
from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.summary import horizon_summary
from tasched_ros.core.world.weather import forecast_open, simulate_weather


def config(*extra: str):
    return load_run_config(overrides=["inputs.site_set=n2", "inputs.fields=50", *extra])


@pytest.fixture
def ledger():
    with Ledger(":memory:") as led:
        yield led


def completed(block, telescope: str) -> ObservationRecord:
    return ObservationRecord(f"{block.block_id}/t", block.block_id, block.field_id, block.site,
                             telescope, block.start, block.start + 60.0, Outcome.COMPLETED,
                             airmass=1.2, m5=22.5, quality_ok=True)


def test_plan_records_the_plan_and_ships_reserves_for_every_site(ledger):
    loop = SurveyLoop(config("inputs.fields=200"), ledger)  # more fields than the plan takes
    planned = loop.plan(0)
    horizon = loop.config.horizon_at(0)
    assert planned.day == 0 and planned.plan.horizon == horizon
    assert planned.plan.plan_id == plan_id_for(horizon)
    assert planned.weather is None and planned.forecast_open is None
    assert set(planned.reserves) == {s.name for s in loop.sites}
    assert all(planned.reserves.values())
    planned_fields = {b.field_id for b in planned.plan.blocks}
    assert not planned_fields & {b.field_id for r in planned.reserves.values() for b in r}
    recorded = {b.block_id for b in ledger.missed_blocks(planned.plan.plan_id)}
    assert recorded == {b.block_id for b in planned.plan.blocks}  # stored, none observed yet


def test_the_forecast_is_the_days_weather_and_a_replan_sees_its_rest(ledger):
    cfg = config("simulation.weather=true", "simulation.seed=5")
    loop = SurveyLoop(cfg, ledger)
    day = loop.plan(1)
    trace = simulate_weather([s.name for s in loop.sites], cfg.horizon_at(1), cfg.weather, 6)
    expected = forecast_open(trace, cfg.weather, 6)
    np.testing.assert_array_equal(day.weather.dome_open, trace.dome_open)
    np.testing.assert_array_equal(day.forecast_open, expected)
    sub = replan_horizon(day.plan.horizon, day.plan.horizon.start + 7200.0)
    capacity = np.ones((len(loop.sites), sub.n_blocks), np.int64)
    again = loop.plan(1, horizon=sub, plan_id="r1", capacity=capacity, reason="replan: test")
    np.testing.assert_array_equal(again.forecast_open, expected[:, -sub.n_slots:])
    assert again.plan.plan_id == "r1" and again.plan.stats.detail.startswith("replan: test; ")
    assert all(b.start >= sub.start for b in again.plan.blocks)


def test_close_folds_the_last_plan_and_counts_the_first_plans_visibility(ledger):
    loop = SurveyLoop(config(), ledger)
    first = loop.plan(0)
    sub = replan_horizon(first.plan.horizon, first.plan.horizon.start + 6 * 3600.0)
    last = loop.plan(0, horizon=sub, plan_id="day0-replan")
    done = last.plan.blocks[:3]
    first_telescope = {s.name: s.telescopes[0].name for s in loop.sites}
    ledger.record_many([completed(b, first_telescope[b.site]) for b in done])
    closed = loop.close(0, last)
    assert loop.visibilities == [first.planned.visibility]
    assert (closed.feedback.n_good, closed.feedback.n_missed) == (3, len(last.plan.blocks) - 3)
    assert closed.metrics.n_observations == 3
    horizon = loop.config.horizon_at(0)
    assert closed.summary == horizon_summary(ledger, 0, horizon, last.plan, closed.metrics,
                                             closed.feedback)
    assert closed.summary["plan_id"] == "day0-replan"
    assert closed.summary["horizon_start"] == horizon.start  # the day, not the replan
    # the next day plans from the history the close left behind
    seen = np.array(sorted({b.field_id for b in done}))
    assert (ledger.history(seen, until=loop.config.horizon_at(1).start).count > 0).all()


def test_a_new_loop_on_the_ledger_resumes_at_the_first_day_not_closed(ledger):
    """What a restarted global scheduler does: the day closed with its replan counts as closed,
    its visibility comes back for the metrics, and the next day plans as it would have."""
    cfg = config("simulation.days=3")
    loop = SurveyLoop(cfg, ledger)
    assert loop.resume(3) == 0 and loop.visibilities == []
    first = loop.plan(0)
    sub = replan_horizon(first.plan.horizon, first.plan.horizon.start + 6 * 3600.0)
    loop.close(0, loop.plan(0, horizon=sub, plan_id=f"{first.plan.plan_id}-replan1"))
    again = SurveyLoop(cfg, ledger)
    assert again.resume(3) == 1
    assert len(again.visibilities) == 1
    np.testing.assert_array_equal(again.visibilities[0].mask, first.planned.visibility.mask)
    np.testing.assert_array_equal(again.visibilities[0].telescope_time,
                                  first.planned.visibility.telescope_time)
    assert again.plan(1).plan.blocks == loop.plan(1).plan.blocks
    assert not ledger.day_closed(plan_id_for(cfg.horizon_at(1)))


def test_reconfigure_plans_with_the_new_settings(ledger):
    loop = SurveyLoop(config(), ledger)
    changed = config("milp.time_limit_s=7.5", "quality.exposure_s=45")
    loop.reconfigure(changed)
    assert loop.config is changed and loop.planner.milp_config.time_limit_s == 7.5
    assert {b.exposure_s for b in loop.plan(0).plan.blocks} == {45.0}


def test_reserves_are_survey_visits_in_the_surveys_filter_and_exposure(ledger):
    """A spare is observed as the planned blocks are: it once kept the block's default (r,
    30 s) while the survey observed in z, and the telescope judged it in r."""
    loop = SurveyLoop(config("inputs.fields=500", "quality.filter=i", "quality.exposure_s=45"),
                      ledger)
    planned = loop.plan(0)
    reserves = [b for blocks in planned.reserves.values() for b in blocks]
    assert reserves and {(b.filter, b.exposure_s) for b in reserves} == {("i", 45.0)}
    assert {(b.filter, b.exposure_s) for b in planned.plan.blocks} == {("i", 45.0)}


def test_at_an_altitude_limit_of_0_the_plan_keeps_above_where_a_visit_can_pass_the_cut(ledger):
    """``milp.quality_floor``: the plan's blocks stay above the altitude below which no moonless
    visit at the median seeing passes the quality cut (altitudes from astropy, not the core's
    visibility); the metrics still count observable time against the survey's 0 deg."""
    import astropy.units as u
    from astropy.coordinates import AltAz, EarthLocation, SkyCoord
    from astropy.time import Time

    from tasched_ros.core.sky.photometry import assess, good_altitude_deg

    def lowest_altitudes(loop, planned):
        sites = {s.name: s for s in loop.sites}
        horizon, lows = planned.plan.horizon, []
        for b in planned.plan.blocks:
            s = sites[b.site]
            t = horizon.start + (np.array(b.visible_slots) + 0.5) * horizon.slot_s
            frame = AltAz(obstime=Time(t, format="unix"), pressure=0 * u.hPa,
                          location=EarthLocation.from_geodetic(s.lon_deg * u.deg,
                                                               s.lat_deg * u.deg,
                                                               s.height_m * u.m))
            lows.append(SkyCoord(b.ra_deg * u.deg, b.dec_deg * u.deg).transform_to(frame)
                        .alt.deg.min())
        return np.array(lows)

    cfg = config("visibility.min_altitude_deg=0")
    floor = good_altitude_deg(cfg.quality, cfg.weather.seeing_median_arcsec)
    below = np.array([floor - 0.05, floor])  # the cut itself, just below and at the floor
    ok = assess(below, np.full(2, -90.0), np.full(2, 180.0), np.zeros(2),
                np.full(2, cfg.weather.seeing_median_arcsec), config=cfg.quality).ok
    assert 15.0 < floor < 30.0 and ok.tolist() == [False, True]

    on = SurveyLoop(cfg, ledger)
    with Ledger(":memory:") as other:
        off = SurveyLoop(config("visibility.min_altitude_deg=0", "milp.quality_floor=false"),
                         other)
        planned_on, planned_off = on.plan(0), off.plan(0)
        assert lowest_altitudes(on, planned_on).min() >= floor - 0.01
        assert (lowest_altitudes(off, planned_off) < floor - 1.0).sum() > 5  # it did plan them
        assert np.array_equal(on.metric_visibility(0, planned_on.planned).telescope_time,
                              planned_off.planned.visibility.telescope_time)
