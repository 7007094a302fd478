"""The telescope stepper: on a clock it decides exactly what the offline run decides."""

import numpy as np
import pytest
from test_execution import SITE, T0, TEL, task, zenith_radec

from tasched_ros.core.model import Outcome
from tasched_ros.core.telescope.execution import Conditions, Mount, plan_visit
from tasched_ros.core.telescope.session import PHASES, Step, TelescopeSession, run_queue


def queue():
    ra, dec = zenith_radec(T0 + 900.0)
    return [task(2, ra, dec, T0 + 600, T0 + 1200), task(1, ra + 5, dec, T0, T0 + 600),
            task(3, ra - 8, dec, T0 + 1200, T0 + 1800),
            task(9, ra, dec, T0, T0 + 2400, reserve=True)]


def dome(t: float) -> Conditions:
    return Conditions(dome_open=not T0 + 1200 <= t < T0 + 1500, seeing_arcsec=0.8)


def test_stepping_on_a_clock_records_what_the_offline_run_records():
    offline = run_queue(SITE, TEL, queue(), dome, Mount(), set())
    session = TelescopeSession(SITE, TEL, queue(), Mount())
    news: list[tuple[str, str, float]] = []
    finished = []
    for now in np.arange(T0 - 60.0, T0 + 2600.0, 7.0):  # an uneven clock
        finished += session.advance(float(now), dome,
                                    listener=lambda p, s, t=now: news.append((p, s.task.task_id,
                                                                              t)))
    assert session.records(finished) == offline
    # k3 meets the closed dome (SKIPPED); the spare k9 then too (dropped, not reported)
    assert [(r.task_id, r.outcome) for r in offline] == [
        ("k1", Outcome.COMPLETED), ("k2", Outcome.COMPLETED), ("k3", Outcome.SKIPPED)]
    assert session.done == {"k1", "k2", "k3", "k9"}
    # each visit: "slew" (it moved), "expose" (dome open) and "done" once, each when its time came
    for phase, task_id, at in news:
        step = next(s for s in finished if s.task.task_id == task_id)
        mark = {"slew": step.begin, "expose": step.visit.start, "done": step.visit.end}[phase]
        assert mark <= at <= mark + 7.0, (phase, task_id)
    assert [(p, k) for p, k, _ in news if k == "k3"] == [("slew", "k3"), ("done", "k3")]


def test_a_visit_not_begun_at_an_abort_never_ran_and_one_begun_is_aborted():
    session = TelescopeSession(SITE, TEL, queue(), Mount())
    session.advance(T0 + 10.0, dome)
    assert session.current.task.task_id == "k1" and session.current.started
    record = session.abort(T0 + 10.0, "fault", dome)
    assert record.outcome == Outcome.ABORTED and record.end == T0 + 10.0
    assert session.done == {"k1"} and session.current is None
    session.advance(T0 + 10.0, dome)  # free from the abort: the spare fills the time to k2
    assert session.current.task.task_id == "k9" and not session.current.started
    assert session.abort(T0 + 10.0, "fault", dome) is None and session.done == {"k1"}


def test_phases_and_progress_follow_the_visit_timing():
    ra, dec = zenith_radec(T0)
    session = TelescopeSession(SITE, TEL, mount=Mount(pointing=(ra + 10.0, dec)))
    job = task(5, ra, dec, T0, T0 + 600)
    step = Step(job, plan_visit(job, TEL, session.mount.pointing, now=T0))
    v = step.visit
    edges = [step.begin, v.start - TEL.settle_s, v.start, v.end - TEL.readout_s]
    for phase, at in zip(PHASES, edges, strict=True):
        assert session.phase_at(step, at)[0] == phase
        assert session.phase_at(step, at)[1] == pytest.approx((at - T0) / (v.end - T0))
    assert session.phase_at(step, v.end + 60.0)[1] == 1.0


def test_a_visit_is_held_until_the_conditions_through_its_end_are_known():
    """The node may hear of a dome closing late: a visit's result waits for that report."""
    session = TelescopeSession(SITE, TEL, queue()[1:2], Mount())
    known_until = T0 + 300.0

    def reported(t: float) -> Conditions | None:
        return Conditions() if t <= known_until else None

    assert session.advance(T0 + 700.0, reported) == []  # k1 ended at T0 + 600, unreported
    assert session.current.task.task_id == "k1"
    known_until = T0 + 600.0
    assert [s.task.task_id for s in session.advance(T0 + 700.0, reported)] == ["k1"]


def test_an_abort_mid_slew_leaves_what_the_offline_abort_leaves():
    """The driver aborts a visit still slewing (its sky not met yet); offline met it at its
    begin: the record, the mount and so the next visit must agree."""
    ra, dec = zenith_radec(T0 + 900.0)
    tasks = [task(1, ra + 40.0, dec, T0, T0 + 600), task(2, ra, dec, T0 + 900, T0 + 1500)]
    at = T0 + 5.0  # k1's slew (40 deg at 2 deg/s, then settle) is under way

    def sky(t: float) -> Conditions:
        return Conditions(seeing_arcsec=0.8)

    offline_mount, offline_done = Mount(pointing=(ra, dec), free_at=T0), set()
    offline = run_queue(SITE, TEL, tasks, sky, offline_mount, offline_done, until=at,
                        abort_at=at, abort_reason="fault")
    session = TelescopeSession(SITE, TEL, tasks, Mount(pointing=(ra, dec), free_at=T0))
    session.advance(at, sky)
    assert session.current.started and session.current.condition is None  # slewing
    assert [session.abort(at, "fault", sky)] == offline
    assert offline[0].outcome == Outcome.ABORTED and offline[0].end == at
    assert offline[0].start == at  # it never exposed: no image, so no quality to judge
    assert not offline[0].quality_ok and all(np.isnan(
        [offline[0].airmass, offline[0].seeing_arcsec, offline[0].sky_mag_arcsec2,
         offline[0].m5]))
    assert session.mount == offline_mount and session.mount.pointing == (ra + 40.0, dec)
    after = run_queue(SITE, TEL, tasks, sky, offline_mount, offline_done)
    assert session.records(session.advance(T0 + 2000.0, sky)) == after
    assert [r.task_id for r in after] == ["k2"]


def test_an_aborted_visit_frees_the_telescope_at_the_abort_not_at_its_planned_end():
    """A new queue without the visit in hand stops it at its instant; the new queue's task
    begins in its window. Before, the mount stayed busy until the stopped visit's planned end:
    in a 20-site night a telescope repaired 45 min before its horizon's end idled through two
    blocks and skipped them, offline and in the node graph alike."""
    ra, dec = zenith_radec(T0)

    def sky(t: float) -> Conditions:
        return Conditions(seeing_arcsec=0.8)

    session = TelescopeSession(SITE, TEL, [task(1, ra, dec, T0, T0 + 2400)],
                               Mount(pointing=(ra, dec), free_at=T0))
    session.advance(T0 + 100.0, sky)
    assert session.current.task.task_id == "k1" and session.current.condition is not None
    record = session.take_queue([task(2, ra, dec, T0 + 200, T0 + 800)], T0 + 100.0, sky)
    assert record.outcome == Outcome.ABORTED and record.end == T0 + 100.0
    assert session.mount.free_at == T0 + 100.0
    session.advance(T0 + 250.0, sky)
    step = session.current
    assert step.task.task_id == "k2" and step.visit.start == T0 + 200 and step.visit.n_exposures


def test_a_spare_aborted_mid_slew_under_a_closed_dome_leaves_no_record_as_offline():
    ra, dec = zenith_radec(T0)
    spare = [task(9, ra + 40.0, dec, T0, T0 + 600, reserve=True)]
    at = T0 + 5.0  # the dome closes while the telescope slews to the spare

    def sky(t: float) -> Conditions:
        return Conditions(dome_open=t < at)

    offline = run_queue(SITE, TEL, spare, sky, Mount(pointing=(ra, dec), free_at=T0), set(),
                        until=at, abort_at=at, abort_reason="dome closed")
    session = TelescopeSession(SITE, TEL, spare, Mount(pointing=(ra, dec), free_at=T0))
    session.advance(at, sky)
    assert session.current.started
    assert offline == [] and session.abort(at, "dome closed", sky) is None


def test_a_late_queue_undoes_a_visit_begun_after_its_instant_as_offline():
    """A revision stamped at a fault reaches the driver after it began a visit under the old
    queue (the scenario night's ToO skipped, issue 11): the visit never ran, and the driver
    does what the new queue says from the stamp, as the offline run does at that instant."""
    ra, dec = zenith_radec(T0 + 900.0)
    k1, k2 = task(1, ra + 5, dec, T0, T0 + 600), task(2, ra, dec, T0 + 600, T0 + 1200)
    offline = TelescopeSession(SITE, TEL, [k1, k2], Mount())
    offline.advance(T0 + 600.0, dome, wait=False)  # k1 done; k2 begins at 600: not yet
    # the site moved k2 later and put k4 first, from T0 + 600
    k4 = task(4, ra - 3, dec, T0 + 600, T0 + 900)
    k2_later = task(2, ra, dec, T0 + 900, T0 + 1200)
    new = [k1, k4, k2_later]
    assert offline.take_queue(new, T0 + 600.0, dome) is None
    node = TelescopeSession(SITE, TEL, [k1, k2], Mount())
    node.advance(T0 + 650.0, dome)  # the clock ran on: k2 began under the old queue
    assert node.current.task.task_id == "k2" and node.current.started
    assert node.take_queue(new, T0 + 600.0, dome) is None  # undone, not aborted
    assert node.done == {"k1"} and node.mount == offline.mount
    a = offline.records(offline.advance(T0 + 2000.0, dome, wait=False))
    b = []
    for now in np.arange(T0 + 650.0, T0 + 2000.0, 7.0):
        b += node.advance(float(now), dome)
    assert node.records(b) == a and [r.task_id for r in a] == ["k4", "k2"]


@pytest.mark.parametrize("work_at", [T0 + 900.0, T0 + 600.0])
def test_a_spare_yields_to_a_new_queue_with_its_whole_exposures_as_offline(work_at):
    """A spare fills idle time: when a new queue gives its telescope work (a re-plan's
    take-over, a site-mate's tasks), it ends with the exposures it took before that work --
    at the revision's instant at the latest -- instead of being ABORTED (issue 11)."""
    ra, dec = zenith_radec(T0)
    spare = task(9, ra, dec, T0, T0 + 2400, reserve=True)
    at = T0 + 600.0
    work = task(5, ra + 10.0, dec, work_at, work_at + 600)
    offline = TelescopeSession(SITE, TEL, [spare], Mount(free_at=T0))
    offline.advance(at, dome)
    assert offline.take_queue([work], at, dome) is None  # no ABORTED record
    a = offline.records(offline.advance(T0 + 3000.0, dome, wait=False))
    node = TelescopeSession(SITE, TEL, [spare], Mount(free_at=T0))
    for now in np.arange(T0 - 60.0, at + 20.0, 7.0):  # the revision comes 20 s late
        assert node.advance(float(now), dome) == []
    assert node.take_queue([work], at, dome, "queue revision 2") is None
    b = []
    for now in np.arange(at + 20.0, T0 + 3000.0, 7.0):
        b += node.advance(float(now), dome)
    b = node.records(b)
    assert [(r.task_id, r.outcome) for r in a] == [("k9", Outcome.COMPLETED),
                                                   ("k5", Outcome.COMPLETED)]
    assert [r.task_id for r in b] == ["k9", "k5"] and [r.end for r in b] == [r.end for r in a]
    kept, cycle = a[0], spare.exposure_s + TEL.readout_s
    n = int((work_at - kept.start) // cycle)
    assert kept.end == kept.start + n * cycle <= work_at  # whole exposures, none past the work
    assert kept.end + cycle > work_at  # and every one that fits
    assert "yielded to" in kept.reason and f"{n} of" in kept.reason
    assert "yielded to queue revision 2" in b[0].reason
    assert a[1].start >= kept.end  # the work's slew starts where the spare left the mount


def test_a_spare_without_a_whole_exposure_before_the_new_work_is_aborted():
    ra, dec = zenith_radec(T0)
    spare = task(9, ra, dec, T0, T0 + 2400, reserve=True)
    session = TelescopeSession(SITE, TEL, [spare], Mount(pointing=(ra, dec), free_at=T0))
    session.advance(T0 + 20.0, dome)  # its first exposure (30 s + 10 s readout) is under way
    record = session.take_queue([task(5, ra, dec, T0 + 20.0, T0 + 600)], T0 + 20.0, dome)
    assert record.outcome == Outcome.ABORTED and record.end == T0 + 20.0
    assert "not in the new queue" in record.reason
