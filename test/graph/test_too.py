"""Targets of opportunity on the graph run as separate processes (real DDS).

Ten minutes into the pair night a target near the zenith of both sites is submitted: the
global scheduler plans it, sends the chosen site a new SitePlan revision, the site puts the
follow-up task at the front of a telescope's queue (a new TelescopeQueue revision) and the
driver observes it -- a COMPLETED result with its task id in the ledger, the target OBSERVED.
A second target is cancelled and leaves the queues; a third wants two telescopes and gets
both of one site at one start, both COMPLETED; a fourth asks for three visits 20 to 40 min
apart (cadence) and gets them, each planned when the last one's result came in; a region (a
HEALPix map the test writes) is tiled into two pointings that are observed, its covered
probability growing in the run folder; a duplicate id and a target that never rises are
refused with the reason. After the night a restarted global scheduler reads the targets'
states back from the ledger (the cadence target OBSERVED, 3 of 3 visits done). The night runs
at 500x until the cadence target's third visit is queued, then at 2000x (the sim clock's speed
is settable mid-night): nothing is asked of the graph after that but to observe what it holds.
"""

from __future__ import annotations

import contextlib
import csv
import time
from dataclasses import replace

import astropy.units as u
import astropy_healpix as ah
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import SchedulingBlock, TargetState, TelescopeQueue
from tasched_interfaces.srv import CancelTarget, GetTargetState, SubmitTarget
from test_late_and_fault import set_clock_speed, start

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import Outcome
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness, RosTimeout
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg
from tasched_ros.supervisor.night import child_environment, process_specs
from tasched_ros.supervisor.procgroup import ProcessGroup

pytestmark = pytest.mark.ros
SPEED = 500.0  # the 3 h horizon lasts ~22 s wall
LAST_SPEED = 2000.0  # once the cadence target's last visit is queued: nothing more to ask
CLOCK_RATE_HZ = 10.0  # as tasched-night: at 50 Hz every node wakes 50 times a wall second
SITES = ("alma", "cerro_tololo")
TELESCOPES = ("t1", "t2")


CADENCE = dict(n_visits=3, min_interval_s=1200.0, max_interval_s=2400.0)


def request(target_id: str, start: float, end: float, *, dec: float = -26.0,
            duration_s: float = 300.0, n_telescopes: int = 1,
            **repeats: float) -> SubmitTarget.Request:
    return SubmitTarget.Request(
        target_id=target_id, name=f"AT {target_id}", ra_deg=150.0, dec_deg=dec,
        window_start=to_time_msg(start), window_end=to_time_msg(end), priority=10.0,
        duration_s=duration_s, filter="r", n_telescopes=n_telescopes, **repeats)


def alert_map(path) -> str:
    """A GW-like HEALPix map (NESTED, NSIDE 64): a 1.5 deg Gaussian at 150/-26 (the zenith)."""
    nside = 64
    lon, lat = ah.healpix_to_lonlat(np.arange(12 * nside**2), nside, order="nested")
    sep = SkyCoord(lon, lat).separation(SkyCoord(150.0 * u.deg, -26.0 * u.deg)).deg
    prob = np.exp(-0.5 * (sep / 1.5) ** 2)
    hdu = fits.BinTableHDU.from_columns([fits.Column("PROB", "E", array=prob / prob.sum())])
    hdu.header.update(PIXTYPE="HEALPIX", ORDERING="NESTED", NSIDE=nside, INDXSCHM="IMPLICIT")
    hdu.writeto(path)
    return str(path)


def front(queue: TelescopeQueue, now: float):
    """The first planned task of ``queue`` not begun at ``now`` (a visit in progress ends)."""
    ahead = [t for t in queue.tasks if from_time_msg(t.start) >= now and not t.reserve]
    return min(ahead, key=lambda t: from_time_msg(t.start), default=None)


@pytest.fixture(scope="module")
def scenario(pair_config, tmp_path_factory, ros_domain_id):
    run = tmp_path_factory.mktemp("too") / "run"
    config = load_run_config(pair_config)
    horizon = config.horizon_at(0)
    specs = {s.name: s for s in process_specs(config, str(pair_config), [], run, SPEED,
                                              clock_rate_hz=CLOCK_RATE_HZ, watcher="/too_test")}
    group = ProcessGroup(child_environment(ros_domain_id), run / "logs")
    seen: dict[str, object] = {"run": run, "horizon": horizon}
    try:
        for spec in specs.values():
            start(group, spec, run / "params")
        with RosHarness("too_test") as ros:
            clock = ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
            queues = {(s, t): ros.collect(TelescopeQueue, names.queue_topic(s, t),
                                          qos.TELESCOPE_QUEUE_QOS)
                      for s in SITES for t in TELESCOPES}
            ros.wait_for(lambda: all(queues.values()), 60.0, "every telescope's first queue")
            ros.wait_for(lambda: clock and from_time_msg(clock[-1].clock) > horizon.start
                         + 600.0, 30.0, "sim time 10 min into the horizon")
            now = from_time_msg(clock[-1].clock)
            revisions = {k: q[-1].revision for k, q in queues.items()}
            sent = time.monotonic()
            seen["too1"] = answer = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                                             request("too1", now, horizon.end))
            assert answer.accepted, answer.reason

            def revised():
                return [k for k, q in queues.items() if q[-1].revision > revisions[k]
                        and any(t.mode == SchedulingBlock.MODE_FOLLOW_UP for t in q[-1].tasks)]
            ros.wait_for(revised, 10.0, "a telescope queue revision with the follow-up task")
            seen["latency_wall_s"] = time.monotonic() - sent
            key = revised()[0]
            seen["too1_queue"] = queues[key][-1]
            seen["too1_now"] = from_time_msg(clock[-1].clock)
            seen["too1_key"] = key

            seen["duplicate"] = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                                         request("too1", now, horizon.end))
            seen["never"] = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                                     request("north", now, horizon.end, dec=85.0))
            # a later window, then withdrawn: its task leaves the queue it was put in
            late = request("too2", horizon.start + 7200.0, horizon.end)
            seen["too2"] = answer = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE, late)
            assert answer.accepted, answer.reason

            def holding(target_id):
                return [k for k, q in queues.items()
                        if any(f"/{target_id}/" in t.block_id for t in q[-1].tasks)]
            ros.wait_for(lambda: holding("too2"), 10.0, "a queue holding too2")
            seen["cancel"] = ros.call(CancelTarget, names.CANCEL_TARGET_SERVICE,
                                      CancelTarget.Request(target_id="too2",
                                                           reason="retracted"))
            ros.wait_for(lambda: not holding("too2"), 10.0, "too2 gone from every queue")
            # two telescopes at once (the pair's sites have two each: one site takes both)
            now = from_time_msg(clock[-1].clock)
            seen["too3"] = answer = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                                             request("too3", now, horizon.end, n_telescopes=2))
            assert answer.accepted, answer.reason
            ros.wait_for(lambda: len(holding("too3")) == 2, 10.0, "two queues holding too3")
            seen["too3_tasks"] = [t for k in holding("too3") for t in queues[k][-1].tasks
                                  if "/too3/" in t.block_id]
            # three visits, each planned from the result of the one before (from an hour in,
            # clear of the other targets' visits)
            seen["cadence"] = answer = ros.call(
                SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                request("cad", horizon.start + 3600.0, horizon.end, **CADENCE))
            assert answer.accepted, answer.reason
            # a region: two pointings of the map, each a follow-up task of a queue
            region = request("gw1", from_time_msg(clock[-1].clock), horizon.end)
            region.region_healpix_path = alert_map(run.parent / "gw1.fits")
            region.max_pointings = 2
            # below too1's 10: a tie of scores would let the site re-place too1 behind p1
            # on another telescope (test_a_target_reaches_a_queue... follows its first task)
            region.priority = 5.0
            seen["gw1"] = answer = ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE, region)
            assert answer.accepted, answer.reason
            ros.wait_for(lambda: holding("gw1/p1") and holding("gw1/p2"), 10.0,
                         "queues holding both pointings of gw1")

            def last_visit_queued() -> bool:
                return any(t.block_id.startswith("too/cad/") and t.block_id.endswith("/v3")
                           for q in queues.values() for t in q[-1].tasks)
            with contextlib.suppress(RosTimeout):  # if never, the cadence test says so
                ros.wait_for(last_visit_queued, 60.0, "the cadence target's third visit queued")
                set_clock_speed(ros, LAST_SPEED)
            ros.wait_for(lambda: "global_scheduler" in group.exited(), 90.0,
                         "the global scheduler to finish the night")
        group.stop(grace_s=3.0)
        # a new global scheduler on the same ledger knows every target's state (the night is
        # closed: it would exit at once with exit_when_done, so it stays up to answer)
        restart = ProcessGroup(child_environment(ros_domain_id), run / "logs_restart")
        try:
            spec = specs["global_scheduler"]
            start(restart, replace(spec, params={**spec.params, "exit_when_done": False}),
                  run / "params_restart")
            with RosHarness("too_restart") as ros:
                seen["after_restart"] = {
                    tid: ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                                  GetTargetState.Request(target_id=tid), timeout=30.0,
                                  resend_s=3.0)  # a first answer to a new client can be lost
                    for tid in ("too1", "too2", "north", "cad", "gw1")}
        finally:
            restart.stop(grace_s=3.0)
    finally:
        group.stop(grace_s=3.0)
    print(f"SubmitTarget -> TelescopeQueue revision: {seen['latency_wall_s']:.3f} s wall")
    return seen


def test_a_target_reaches_a_queue_at_the_front_and_is_observed(scenario):
    queue, now = scenario["too1_queue"], scenario["too1_now"]
    first = front(queue, now)
    assert first is not None and first.mode == SchedulingBlock.MODE_FOLLOW_UP
    assert "/too1/" in first.block_id
    assert (queue.site, queue.telescope) == scenario["too1_key"]
    with Ledger(scenario["run"] / "ledger.sqlite", read_only=True) as ledger:
        table = ledger.observations()
        targets = {t.target_id: t for t in ledger.targets()}
    mine = table.task_id == first.task_id
    assert mine.any() and (table.outcome[mine] == Outcome.COMPLETED).all()
    assert targets["too1"].state.name == "OBSERVED"
    assert first.block_id in targets["too1"].block_ids


def test_duplicates_and_targets_that_never_rise_are_refused_with_the_reason(scenario):
    assert not scenario["duplicate"].accepted
    assert "already submitted" in scenario["duplicate"].reason
    never = scenario["never"]
    assert not never.accepted and "never observable" in never.reason


def test_a_cancelled_target_leaves_the_queues_and_stays_cancelled_after_a_restart(scenario):
    cancel = scenario["cancel"]
    assert cancel.accepted, cancel.reason
    assert cancel.state.state == TargetState.CANCELLED and cancel.state.reason == "retracted"
    after = scenario["after_restart"]
    assert after["too2"].found and after["too2"].state.state == TargetState.CANCELLED
    assert after["too1"].found and after["too1"].state.state == TargetState.OBSERVED
    assert not after["north"].found  # refused targets are not kept


def test_two_telescopes_observe_a_target_at_once(scenario):
    tasks = scenario["too3_tasks"]
    assert len({(t.site, t.telescope) for t in tasks}) == 2 and len({t.site for t in tasks}) == 1
    assert len({(from_time_msg(t.start), from_time_msg(t.end)) for t in tasks}) == 1
    with Ledger(scenario["run"] / "ledger.sqlite", read_only=True) as ledger:
        table = ledger.observations()
    for t in tasks:
        mine = table.task_id == t.task_id
        assert mine.any() and (table.outcome[mine] == Outcome.COMPLETED).all(), t.task_id


def test_a_cadence_target_is_observed_three_times_at_its_intervals(scenario):
    after = scenario["after_restart"]["cad"]
    assert after.found and after.state.state == TargetState.OBSERVED, after.state.reason
    assert (after.state.n_visits, after.state.visits_done) == (3, 3)
    with Ledger(scenario["run"] / "ledger.sqlite", read_only=True) as ledger:
        table = ledger.observations()
    good = ((table.outcome == Outcome.COMPLETED) & table.quality_ok
            & [b.startswith("too/cad/") for b in table.block_id])
    blocks = table.block_id[good]
    assert sorted(b.rsplit("/", 1)[1] for b in blocks) == ["v1", "v2", "v3"], list(blocks)
    starts = sorted(table.start[good])
    gaps = [b - a for a, b in zip(starts, starts[1:])]
    print(f"cadence visits at {[round(s - starts[0]) for s in starts]} s, gaps {gaps}")
    assert all(CADENCE["min_interval_s"] <= g <= CADENCE["max_interval_s"] for g in gaps), gaps


def test_a_region_is_covered_pointing_by_pointing(scenario):
    with Ledger(scenario["run"] / "ledger.sqlite", read_only=True) as ledger:
        targets = {t.target_id: t for t in ledger.targets()}
    region = scenario["after_restart"]["gw1"]
    assert region.found and list(region.state.pointing_ids) == ["gw1/p1", "gw1/p2"]
    pointings = [targets[p] for p in region.state.pointing_ids]
    assert all(p.state.name == "OBSERVED" for p in pointings), [p.reason for p in pointings]
    assert region.state.state == TargetState.OBSERVED, region.state.reason
    # both observed: covered is all the tiling holds, each pointing what it adds
    assert region.state.covered_probability == pytest.approx(targets["gw1"].probability)
    assert region.state.covered_probability == pytest.approx(sum(p.probability
                                                                 for p in pointings))
    assert 0.3 < region.state.covered_probability < 1.0
    with open(scenario["run"] / "targets" / "gw1.coverage.csv") as f:
        rows = list(csv.DictReader(f))
    assert sorted(r["pointing_id"] for r in rows) == ["gw1/p1", "gw1/p2"]
    covered = [float(r["covered_probability"]) for r in rows]
    assert covered == sorted(covered) and covered[-1] == pytest.approx(
        region.state.covered_probability, abs=1e-6)
    assert [float(r["time_s"]) for r in rows] == sorted(float(r["time_s"]) for r in rows)
    print(f"region gw1: covered {covered} at {[r['time_utc'] for r in rows]}")

