"""Task execution: slew and exposure timing, dome and altitude outcomes, batch quality."""

import numpy as np

from tasched_ros.core.model import ObservationTask, Outcome, Site, Telescope
from tasched_ros.core.sky.astro import altaz_deg
from tasched_ros.core.sky.sphere import angular_separation_deg
from tasched_ros.core.telescope.execution import Conditions, Mount, judge, plan_visit, run_queue

TEL = Telescope("t1", slew_rate_deg_s=2.0, readout_s=10.0, settle_s=5.0)
SITE = Site("paranal", "Paranal", -70.40, -24.63, 2669.0, (TEL,))
T0 = 1_773_000_000.0  # 2026-03-08T20:00Z: night at Paranal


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
    assert records[1].start == T0 + 600 + hop / 2.0 + 5.0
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


def test_low_field_fails_and_batch_equals_single():
    ra, dec = zenith_radec(T0)
    low = task(4, (ra + 180.0) % 360.0, -dec, T0, T0 + 600)
    high = task(5, ra, dec, T0, T0 + 600)
    visits = [plan_visit(x, TEL, (ra, dec)) for x in (low, high)]
    cond = [Conditions(), Conditions()]
    both = judge(SITE, TEL, [low, high], visits, cond, min_altitude_deg=20.0)
    assert both[0].outcome == Outcome.FAILED and "altitude" in both[0].reason
    single = judge(SITE, TEL, [high], visits[1:], cond[1:], min_altitude_deg=20.0)
    assert single[0] == both[1]
