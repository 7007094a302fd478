"""Task execution: slew and exposure timing, dome outcomes, every constraint checked over each
exposure (shortened or skipped with the reason), batch quality."""

import numpy as np

from tasched_ros.core.config import RunConfig
from tasched_ros.core.model import Mode, ObservationTask, Outcome, Site, Telescope, on_ns_grid
from tasched_ros.core.sky.astro import altaz_deg
from tasched_ros.core.sky.constraints import sample_sky
from tasched_ros.core.sky.ephemeris import moon_state
from tasched_ros.core.sky.sphere import angular_separation_deg
from tasched_ros.core.sky.visibility import VisibilityConfig
from tasched_ros.core.telescope.execution import (
    Conditions,
    Mount,
    SkyLimits,
    judge,
    next_visit,
    plan_visit,
)
from tasched_ros.core.telescope.session import run_queue

TEL = Telescope("t1", slew_rate_deg_s=2.0, readout_s=10.0, settle_s=5.0)
SITE = Site("paranal", "Paranal", -70.40, -24.63, 2669.0, (TEL,))
T0 = 1_773_000_000.0  # 2026-03-08T20:00Z: night at Paranal
NIGHT = T0 + 6 * 3600.0  # 02:00Z, dark from about 00:30Z to 09:13Z
LIMITS = SkyLimits(SITE, VisibilityConfig())  # twilight -18, altitude 30, moon 30 deg
NO_MOON = SkyLimits(SITE, VisibilityConfig(min_moon_separation_deg=0.0))


def crossing(values: np.ndarray, t: np.ndarray, level: float) -> float:
    """The first instant of ``t`` at which ``values`` passes ``level`` upwards."""
    return float(t[np.flatnonzero((values[:-1] <= level) & (values[1:] > level))[0] + 1])


def dawn() -> float:
    """End of the astronomical night after T0 at Paranal (sun rising through -18 deg), +-1 s."""
    def sun_deg(t):
        return np.degrees(np.arcsin(sample_sky(SITE, 0.0, 0.0, t).sin_sun))

    coarse = NIGHT + np.arange(0.0, 10 * 3600.0, 60.0)
    fine = crossing(sun_deg(coarse), coarse, -18.0) - 60.0 + np.arange(0.0, 61.0, 1.0)
    return crossing(sun_deg(fine), fine, -18.0)


def task(i: int, ra: float, dec: float, start: float, end: float, **kw) -> ObservationTask:
    return ObservationTask(f"k{i}", f"b{i}", i, ra, dec, "paranal", "t1", start, end, **kw)


def zenith_radec(t: float) -> tuple[float, float]:
    """A direction near the zenith at ``t`` (found numerically on a coarse grid)."""
    ra, dec = np.meshgrid(np.arange(0, 360, 2.0), np.arange(-60, 12, 2.0))
    alt, _ = altaz_deg(SITE, ra, dec, t)
    k = np.argmax(alt)
    return float(ra.flat[k]), float(dec.flat[k])


def test_visit_timing_follows_slew_and_whole_exposures():
    t = task(1, 10.0, -20.0, T0, T0 + 600.0, exposure_s=30.0)
    v = plan_visit(t, TEL, (10.0, 0.0))
    assert v.slew_s == 20.0 / 2.0 + 5.0
    assert v.start == T0 + 15.0
    assert v.n_exposures == int((600.0 - 15.0) // 40.0)
    assert v.end == v.start + 40.0 * v.n_exposures <= t.end
    assert plan_visit(t, TEL, (float("nan"), float("nan"))).slew_s == 0.0


def test_queue_runs_in_order_and_outcomes_follow_conditions():
    ra, dec = zenith_radec(T0 + 900.0)
    tasks = [task(2, ra, dec, T0 + 600, T0 + 1200), task(1, ra + 5, dec, T0, T0 + 600),
             task(3, ra, dec, T0 + 1200, T0 + 1800),
             task(9, ra, dec, T0, T0 + 2400, reserve=True)]

    def conditions(t: float) -> Conditions:
        return Conditions(dome_open=t < T0 + 1200, seeing_arcsec=0.8)

    mount = Mount()
    records = run_queue(SITE, TEL, tasks, conditions, mount, set())
    assert [r.task_id for r in records] == ["k1", "k2", "k3"]
    assert [r.outcome for r in records] == [Outcome.COMPLETED, Outcome.COMPLETED, Outcome.SKIPPED]
    hop = float(angular_separation_deg(ra + 5, dec, ra, dec))
    assert records[1].start == on_ns_grid(T0 + 600 + hop / 2.0 + 5.0)  # as the wire carries it
    good = records[0]
    assert 1.0 <= good.airmass < 1.1 and 20.0 < good.m5 < 25.0 and good.quality_ok
    assert mount.pointing == (ra, dec) and mount.free_at == T0 + 1200  # k3 skipped at its start

    # With the dome open after k3, the spare k9 fills the idle rest of its window.
    done: set[str] = set()
    records = run_queue(SITE, TEL, tasks, lambda t: Conditions(), Mount(), done)
    assert [r.task_id for r in records] == ["k1", "k2", "k3", "k9"]
    assert records[3].start >= records[2].end and records[3].end <= T0 + 2400
    assert done == {"k1", "k2", "k3", "k9"}

    again = run_queue(SITE, TEL, tasks[:1], conditions, Mount(), set(), abort_at=T0 + 300,
                      abort_reason="fault")
    assert again[0].outcome == Outcome.ABORTED and again[0].end == T0 + 300


def test_low_field_is_skipped_with_the_reason_and_batch_equals_single():
    ra, dec = zenith_radec(NIGHT)
    low = task(4, (ra + 180.0) % 360.0, -dec, NIGHT, NIGHT + 600)
    high = task(5, ra, dec, NIGHT, NIGHT + 600)
    visits = [plan_visit(x, TEL, (ra, dec), limits=NO_MOON) for x in (low, high)]
    assert visits[0].n_exposures == 0 and visits[0].cut.startswith("field at -")
    assert visits[1].n_exposures == 600 // 40 and visits[1].cut == ""  # no slew
    cond = [Conditions(), Conditions()]
    both = judge(SITE, TEL, [low, high], visits, cond)
    assert both[0].outcome == Outcome.SKIPPED and "(limit 30.00)" in both[0].reason
    assert both[1].outcome == Outcome.COMPLETED and both[1].reason == ""
    single = judge(SITE, TEL, [high], visits[1:], cond[1:])
    assert single[0] == both[1]


def test_a_visit_running_into_dawn_is_shortened_to_the_exposures_before_it():
    end = dawn()
    ra, dec = zenith_radec(end - 1800.0)
    window = task(6, ra, dec, end - 600.0, end + 600.0)  # dawn in the middle of its window
    visit = plan_visit(window, TEL, (ra, dec), limits=NO_MOON)
    untimed = plan_visit(window, TEL, (ra, dec))
    assert untimed.end > end and visit.n_exposures < untimed.n_exposures
    assert end - 40.0 - 5.0 <= visit.end <= end  # the last cycle that ends before dawn
    assert visit.cut.startswith("sun at -1") and "(twilight -18)" in visit.cut
    assert visit.cut.endswith(
        f"{visit.n_exposures} of {untimed.n_exposures} exposures")
    dense = sample_sky(SITE, ra, dec, np.arange(visit.start, visit.end + 0.5, 1.0))
    assert np.degrees(np.arcsin(dense.sin_sun)).max() <= -18.0
    record = judge(SITE, TEL, [window], [visit], [Conditions()])[0]
    assert record.outcome == Outcome.COMPLETED and record.end == visit.end
    assert record.reason == visit.cut
    late = task(7, ra, dec, end + 60.0, end + 660.0)  # after dawn: nothing to take
    skipped = judge(SITE, TEL, [late], [plan_visit(late, TEL, (ra, dec), limits=NO_MOON)],
                    [Conditions()])[0]
    assert skipped.outcome == Outcome.SKIPPED and skipped.reason.startswith("sun at")


def test_a_setting_field_and_a_near_moon_are_caught_too():
    t = NIGHT + np.arange(0.0, 7 * 3600.0, 5.0)
    ra, dec = zenith_radec(NIGHT - 2 * 3600.0)  # culminated before NIGHT: it sets in the night
    sky = sample_sky(SITE, ra, dec, t)
    sets = float(t[np.flatnonzero(sky.sin_field < np.sin(np.radians(30.0)))[0]])
    assert sets < NIGHT + 6 * 3600.0
    setting = task(8, ra, dec, sets - 300.0, sets + 300.0)
    visit = plan_visit(setting, TEL, (ra, dec), limits=NO_MOON)
    assert 0 < visit.n_exposures < 14 and visit.end <= sets and "field at 29.9" in visit.cut
    moon_ra, moon_dec, _, _ = moon_state(SITE, NIGHT)  # apparent place: within 0.4 deg of ICRS
    near = task(9, float(moon_ra), float(moon_dec), NIGHT, NIGHT + 600.0)
    only_moon = VisibilityConfig(min_altitude_deg=-90.0, twilight_deg=90.0)
    visit = plan_visit(near, TEL, (ra, dec), limits=SkyLimits(SITE, only_moon))
    assert visit.n_exposures == 0 and visit.cut.startswith("moon 0.")


def test_a_reserve_is_only_chosen_where_its_exposures_pass():
    end = dawn()
    ra, dec = zenith_radec(end - 1800.0)
    spare = task(10, ra, dec, end + 60.0, end + 1800.0, reserve=True)
    mount = Mount(free_at=end + 60.0)
    assert next_visit([spare], TEL, mount, set()) is not None  # timing alone would take it
    assert next_visit([spare], TEL, mount, set(), limits=LIMITS) is None


def test_a_follow_up_task_meets_the_follow_up_limits_and_a_survey_task_the_survey_ones():
    """One check for the offline run and the driver: RunConfig.sky_limits picks by task mode."""
    ra, dec = np.meshgrid(np.arange(0, 360, 2.0), np.arange(-88, 60, 2.0))
    alt = np.stack([altaz_deg(SITE, ra, dec, t)[0] for t in (NIGHT, NIGHT + 600.0)])
    moon_ra, moon_dec, _, _ = moon_state(SITE, NIGHT)
    far = angular_separation_deg(ra, dec, float(moon_ra), float(moon_dec)) > 60.0
    k = np.flatnonzero(((alt > 23.0) & (alt < 28.0)).all(axis=0).ravel() & far.ravel())[0]
    low = (float(ra.flat[k]), float(dec.flat[k]))  # 23-28 deg up: under 30, over 20
    limits = RunConfig().sky_limits(SITE)
    survey = task(11, *low, NIGHT, NIGHT + 600.0)
    too = task(12, *low, NIGHT, NIGHT + 600.0, mode=Mode.FOLLOW_UP)
    assert limits.of(survey) == RunConfig().visibility and limits.of(too).min_altitude_deg == 20.0
    records = run_queue(SITE, TEL, [survey, too], lambda t: Conditions(), Mount(), set(),
                        limits=limits)
    assert records[0].outcome == Outcome.SKIPPED and "(limit 30.00)" in records[0].reason
    assert records[1].outcome == Outcome.COMPLETED and records[1].reason == ""
    # without a follow-up relaxation every task meets the survey's limits
    plain = SkyLimits(SITE, RunConfig().visibility)
    assert plan_visit(too, TEL, low, limits=plain).n_exposures == 0
