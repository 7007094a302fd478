"""SubmitTarget refuses bad requests naming the field and value, accepts a good one.

Before any plan runs an accepted target is PENDING; with the plan it is planned (test/graph).
"""

from __future__ import annotations

import math
import time

import pytest
from diagnostic_msgs.msg import DiagnosticArray
from nodegraph import OVERRIDES, node_params
from rclpy.parameter import Parameter
from rclpy.qos import DurabilityPolicy, QoSProfile, ReliabilityPolicy
from rosgraph_msgs.msg import Clock
from tasched_interfaces.msg import (
    ObservationResult,
    PlanStatistics,
    SiteConditions,
    SitePlan,
    SiteReport,
    TargetState,
)
from tasched_interfaces.srv import GetTargetState, Replan, SubmitTarget

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.nodes.common import now_s
from tasched_ros.nodes.global_scheduler import GlobalScheduler
from tasched_ros.nodes.site_scheduler import SiteScheduler
from tasched_ros.ros import names, qos
from tasched_ros.ros.convert import record_to_msg
from tasched_ros.ros.harness import RosHarness, console_script, start_process
from tasched_ros.ros.liveness import EXIT_RESTART
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg

pytestmark = pytest.mark.ros

GOOD = dict(
    name="AT2026abc",
    ra_deg=150.0,
    dec_deg=-20.0,
    window_start=to_time_msg(1.8e9),
    window_end=to_time_msg(1.8e9 + 3600),
    priority=2.0,
    duration_s=120.0,
    filter="r",
    n_telescopes=1,
)
NOW = 1.8e9 - 86400.0  # the scheduler's clock: the GOOD window opens a day later
DAY = 86400.0
BAD = [
    ({"ra_deg": 360.0}, "ra_deg=360.0"),
    ({"dec_deg": -91.0}, "dec_deg=-91.0"),
    ({"window_end": to_time_msg(1.8e9)}, "window_end="),
    ({"duration_s": 0.0}, "duration_s=0.0"),
    ({"duration_s": 7200.0}, "duration_s=7200.0"),
    ({"priority": -1.0}, "priority=-1.0"),
    ({"priority": 1e300}, "priority=1e+300"),
    ({"priority": math.nan}, "priority=nan"),
    ({"n_telescopes": 0}, "n_telescopes=0"),
    ({"n_telescopes": 255}, "n_telescopes=255 not in [1, 4]"),  # n2: 2 sites x 2
    ({"filter": "Q"}, "filter='Q'"),
    ({"name": ""}, "name='' is empty"),
    ({"name": "x" * 100_000}, "name has 100000 characters"),
    ({"window_start": to_time_msg(NOW - 31 * DAY), "window_end": to_time_msg(NOW - 30 * DAY)},
     "is in the past"),
    ({"window_start": to_time_msg(NOW + 300 * DAY), "window_end": to_time_msg(NOW + 301 * DAY)},
     "more than 30 days ahead"),
    ({"target_id": "a/../b"}, "target_id='a/../b' must match"),
    # cadence: each bad value named; the GOOD window (3600 s) holds 3 visits 1200 s apart
    ({"n_visits": 101}, "n_visits=101 not in [0, 100]"),
    ({"n_visits": 3, "min_interval_s": math.nan}, "min_interval_s=nan"),
    ({"n_visits": 3, "min_interval_s": -1.0}, "min_interval_s=-1.0"),
    ({"n_visits": 3, "max_interval_s": math.inf}, "max_interval_s=inf"),
    ({"n_visits": 3, "min_interval_s": 600.0, "max_interval_s": 300.0},
     "max_interval_s=300.0 < min_interval_s=600.0"),
    ({"n_visits": 3, "max_interval_s": 60.0}, "max_interval_s=60.0 shorter than one visit"),
    ({"n_visits": 4, "min_interval_s": 1200.0}, "too short for n_visits=4 at min_interval_s"),
    ({"n_visits": 1, "min_interval_s": 600.0}, "intervals need n_visits >= 2"),
    # regions: a map or a polygon, each value named
    ({"region_healpix_path": "/no/such/map.fits"},
     "region_healpix_path='/no/such/map.fits' is not a readable file"),
    ({"region_healpix_path": "/no/such/map.fits", "region_polygon_ra_deg": [1.0, 2.0, 3.0],
      "region_polygon_dec_deg": [0.0, 0.0, 1.0]}, "and a polygon of 3 vertices: give one"),
    ({"region_polygon_ra_deg": [1.0, 2.0, 3.0], "region_polygon_dec_deg": [0.0, 1.0]},
     "region_polygon_ra_deg has 3 vertices, region_polygon_dec_deg 2"),
    ({"region_polygon_ra_deg": [1.0, 2.0], "region_polygon_dec_deg": [0.0, 1.0]},
     "region polygon has 2 vertices"),
    ({"region_polygon_ra_deg": [1.0, math.nan, 3.0], "region_polygon_dec_deg": [0.0, 0.0, 1.0]},
     "region_polygon vertex 1: ra_deg=nan"),
    ({"region_polygon_ra_deg": [1.0, 2.0, 3.0], "region_polygon_dec_deg": [0.0, 0.0, 95.0]},
     "region_polygon vertex 2: dec_deg=95.0"),
    ({"max_pointings": 5}, "max_pointings=5 without a region"),
    ({"region_polygon_ra_deg": [1.0, 2.0, 3.0], "region_polygon_dec_deg": [0.0, 0.0, 1.0],
      "max_pointings": 501}, "max_pointings=501 not in [0, 500]"),
]
#: a 4 x 4 deg box at the GOOD position (ra/dec of a region request are ignored)
BOX = dict(ra_deg=math.nan, region_polygon_ra_deg=[148.0, 152.0, 152.0, 148.0],
           region_polygon_dec_deg=[-22.0, -22.0, -18.0, -18.0], max_pointings=3)


def test_submit_target_and_replan_answers(graph, tmp_path):
    node = graph.add(GlobalScheduler, parameter_overrides=node_params())
    early = graph.ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(**GOOD))
    assert not early.accepted and "does not know the time" in early.reason
    graph.run_clock(NOW, lambda t: now_s(node) > 0)
    for change, named in BAD:
        answer = graph.ros.call(
            SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(**{**GOOD, **change})
        )
        assert not answer.accepted and named in answer.reason, (change, answer.reason)
    ok = graph.ros.call(
        SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(target_id="t-1", **GOOD)
    )
    assert ok.accepted and ok.target_id == "t-1", ok.reason
    # what SubmitTarget did: the target is stored, readable back, waiting for a horizon
    known = graph.ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                           GetTargetState.Request(target_id="t-1"))
    assert known.found and known.state.target_id == "t-1" and known.state.name == GOOD["name"]
    assert known.state.state == TargetState.PENDING and not known.state.sites
    assert from_time_msg(known.state.updated) == pytest.approx(now_s(node), abs=120.0)
    assert known.state.n_visits == 1 and known.state.visits_done == 0
    unknown = graph.ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                             GetTargetState.Request(target_id="t-2"))
    assert not unknown.found
    repeats = dict(n_visits=3, min_interval_s=1200.0, max_interval_s=1800.0)
    ok = graph.ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                        SubmitTarget.Request(target_id="t-3", **GOOD, **repeats))
    assert ok.accepted, ok.reason
    cadence = graph.ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                             GetTargetState.Request(target_id="t-3"))
    assert (cadence.state.n_visits, cadence.state.visits_done) == (3, 0)
    again = graph.ros.call(
        SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(target_id="t-1", **GOOD)
    )
    assert not again.accepted and "target_id='t-1' already submitted" in again.reason
    replan = graph.ros.call(Replan, names.REPLAN_SERVICE, Replan.Request(from_now=True))
    # the clock stands a month past the only horizon: refused whichever phase the global is in
    # by now (closing it, or still running it with nothing left of it)
    assert not replan.accepted and ("no horizon running" in replan.reason
                                    or "nothing left of the horizon" in replan.reason)
    # a region is tiled at once: its pointings are targets, waiting for the plan like t-1
    box = graph.ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE,
                         SubmitTarget.Request(target_id="r-1", **{**GOOD, **BOX}))
    assert box.accepted, box.reason
    region = graph.ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                            GetTargetState.Request(target_id="r-1")).state
    assert list(region.pointing_ids) == ["r-1/p1", "r-1/p2", "r-1/p3"]
    assert region.state == TargetState.PENDING and region.covered_probability == 0.0
    first = graph.ros.call(GetTargetState, names.GET_TARGET_STATE_SERVICE,
                           GetTargetState.Request(target_id="r-1/p1"))
    assert first.found and first.state.state == TargetState.PENDING
    # a file that is not a HEALPix map: refused by the scheduler that reads it, naming it
    junk = tmp_path / "alert.fits"
    junk.write_bytes(b"not a FITS file at all" * 200)
    bad = graph.ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(
        target_id="r-2", **{**GOOD, "region_healpix_path": str(junk)}))
    assert not bad.accepted and f"{junk}: cannot read a HEALPix map" in bad.reason, bad.reason


def test_plan_goes_out_at_the_horizon_start_and_replan_replaces_it(graph):
    config = load_run_config(None, OVERRIDES)
    h = config.horizon_at(0)
    node = graph.add(GlobalScheduler, parameter_overrides=node_params())
    stats = graph.ros.collect(PlanStatistics, names.PLAN_STATISTICS_TOPIC, qos.PLAN_STATISTICS_QOS)
    deep = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE,
                      durability=DurabilityPolicy.TRANSIENT_LOCAL)
    plans = graph.ros.collect(SitePlan, names.site_plan_topic("subaru"), deep)
    graph.run_clock(h.start - 600, lambda t: t >= h.start - 60, step_s=60.0)
    time.sleep(1.0)  # planned ahead by now, but not published before the horizon starts
    assert not stats and not plans
    t = graph.run_clock(h.start, lambda t: stats and plans, step_s=0.0)  # either comes first
    assert t == h.start and stats[0].plan_id == plans[0].plan_id
    assert stats[0].status == PlanStatistics.OPTIMAL
    graph.run_clock(h.start, lambda t: t >= h.start + 3600, step_s=600.0)
    answer = graph.ros.call(Replan, names.REPLAN_SERVICE,
                            Replan.Request(reason="test", from_now=True))
    assert answer.accepted and answer.plan_id.endswith("-replan1"), answer.reason
    graph.ros.wait_for(lambda: len(plans) >= 2, 20, "the replanned SitePlan")
    new = plans[-1]
    assert new.plan_id == answer.plan_id and "replan: test" in stats[-1].detail
    assert all(from_time_msg(b.start) >= h.start + 3600 for b in new.blocks)
    # a target where a planned field is up: no site runs here, so its visit never reports;
    # the node's once-a-second tick plans it again once the planned end + a block + grace pass
    up = new.blocks[0].field
    ok = graph.ros.call(SubmitTarget, names.SUBMIT_TARGET_SERVICE, SubmitTarget.Request(
        target_id="quiet", **{**GOOD, "ra_deg": up.ra_deg, "dec_deg": up.dec_deg,
                              "window_start": to_time_msg(h.start),
                              "window_end": to_time_msg(h.end)}))
    assert ok.accepted and ok.reason.startswith("SCHEDULED"), ok.reason
    (silent,) = node.book.blocks["quiet"]
    due = silent.end + h.block_s + config.follow_up.result_grace_s
    graph.run_clock(h.start + 3600, lambda t: t >= due, step_s=300.0)
    graph.ros.wait_for(lambda: "no result of" in node.book.targets["quiet"].reason, 10,
                       "the silent visit planned again")
    again = node.book.targets["quiet"]
    assert silent.block_id not in again.block_ids and again.reason.startswith(
        f"no result of {silent.block_id} by {due:.0f}"), again.reason
    there = graph.ros.collect(SitePlan, names.site_plan_topic(silent.site), deep)
    graph.ros.wait_for(lambda: there and silent.block_id not in {
        b.block_id for b in there[-1].blocks}, 10, "its site's revision without the old block")


def test_a_site_that_stops_reporting_is_silent_until_it_reports_again(graph):
    """No SiteReport for site_silent_after_s: none of its telescopes count (a replan leaves it
    out) and the diagnostics name it; its next report brings it back."""
    node = graph.add(GlobalScheduler, parameter_overrides=node_params(
        Parameter("site_silent_after_s", value=1.5)))
    sites = [s.name for s in load_run_config(None, OVERRIDES).sites()]
    pubs = {s: graph.ros.publisher(SiteReport, names.site_report_topic(s), qos.SITE_REPORT_QOS)
            for s in sites}
    diagnostics = graph.ros.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC,
                                    qos.DIAGNOSTICS_QOS)

    def report(site: str) -> None:
        msg = SiteReport(site=site, plan_id="p", telescopes_available=["t1", "t2"])
        msg.header.stamp = to_time_msg(NOW)
        pubs[site].publish(msg)

    def silent_in_diagnostics() -> str | None:
        for array in diagnostics[-3:]:
            for status in array.status:
                values = {kv.key: kv.value for kv in status.values}
                if "silent_sites" in values:
                    return values["silent_sites"]
        return None

    quiet, talking = sites
    for site in sites:
        report(site)
    graph.ros.wait_for(lambda: len(node.reports) == 2, 10, "both sites' reports")
    assert node.in_service() == {quiet: 2, talking: 2}
    deadline = time.monotonic() + 3.0
    while time.monotonic() < deadline:  # only one site keeps talking
        report(talking)
        time.sleep(0.3)
    assert node.in_service() == {quiet: 0, talking: 2}
    graph.ros.wait_for(lambda: silent_in_diagnostics() == quiet, 10, "the silent site named")
    report(quiet)
    graph.ros.wait_for(lambda: node.in_service() == {quiet: 2, talking: 2}, 10, "it is back")


def test_a_global_scheduler_that_never_hears_a_running_clock_asks_for_a_restart(ros_domain_id):
    """deaf_after_s (tasched-night sets it on a restart): a /clock publisher is in the graph
    but no time ever arrives -- the process exits 75 for its supervisor."""
    cmd = [console_script("tasched-global-scheduler"), "--ros-args", "-p", "use_sim_time:=true",
           "-p", f"overrides:={OVERRIDES!r}".replace("'", '"'), "-p", "deaf_after_s:=2.0"]
    with RosHarness("silent_clock", domain_id=ros_domain_id) as ros:
        ros.node.create_publisher(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)  # never publishes
        proc = start_process(cmd, ros_domain_id)
        try:
            out, _ = proc.communicate(timeout=60)
        finally:
            if proc.poll() is None:
                proc.kill()
    assert proc.returncode == EXIT_RESTART, out[-2000:]
    assert "ROS time stuck at 0" in out and "/clock has a publisher" in out


def test_a_dome_closed_longer_than_the_limit_triggers_a_replan_that_reaches_the_sites(graph):
    """replan.enabled, the global and both site schedulers over DDS: tug's dome shuts (its
    conditions), so its reports list no telescope; after closed_after_s of sim time the global
    re-plans the rest of the horizon on its own and every site dispatches the new plan (in this
    3 h horizon only subaru has night: where the fields go is test/core/test_event_replan.py)."""
    h = load_run_config(None, OVERRIDES).horizon_at(0)
    node = graph.add(GlobalScheduler, parameter_overrides=node_params(
        Parameter("replan.enabled", value=True), Parameter("replan.closed_after_s", value=900.0),
        Parameter("replan.min_interval_s", value=0.0)))
    assert node.config.replan.enabled and node.config.replan.closed_after_s == 900.0
    sites = {s: graph.add(SiteScheduler, namespace=names.site_ns(s),
                          parameter_overrides=node_params(Parameter("site", value=s)))
             for s in ("subaru", "tug")}
    stats = graph.ros.collect(PlanStatistics, names.PLAN_STATISTICS_TOPIC, qos.PLAN_STATISTICS_QOS)
    dome = graph.ros.publisher(SiteConditions, names.site_conditions_topic("tug"),
                               qos.SITE_CONDITIONS_QOS)
    t = graph.run_clock(h.start, lambda t: all(s.progress for s in sites.values()), step_s=0.0)
    shut = SiteConditions(site="tug", dome_open=False, cloud_fraction=1.0, seeing_arcsec=1.0)
    shut.header.stamp = to_time_msg(t)  # the site reports it at its time: the clock's, t
    dome.publish(shut)
    graph.ros.wait_for(lambda: node.reports.get("tug") is not None
                       and not node.reports["tug"].telescopes_available, 10, "tug closed")
    t = graph.run_clock(t, lambda t: t >= h.start + 840.0, step_s=60.0)
    time.sleep(0.5)
    assert len(stats) == 1, "closed 14 min of the 15: no re-plan yet"
    graph.run_clock(t, lambda t: all(s.progress.plan.plan_id == stats[-1].plan_id != stats[0]
                                     .plan_id for s in sites.values()), step_s=60.0)
    assert stats[-1].plan_id.endswith("-replan1")
    assert "replan: automatic: tug closed for 1" in stats[-1].detail  # 15 min, or a step more
    held = {name: s.progress.plan for name, s in sites.items()}
    assert not held["tug"].blocks and held["subaru"].blocks
    assert min(from_time_msg(b.start) for b in held["subaru"].blocks) >= h.start + 900.0
    assert node.watch.assumed == {"subaru": 2, "tug": 0}


def replanning_global(graph):
    """The 3 h horizon, a global scheduler re-planning on a telescope out 600 s, its stats."""
    h = load_run_config(None, OVERRIDES).horizon_at(0)
    node = graph.add(GlobalScheduler, parameter_overrides=node_params(
        Parameter("replan.enabled", value=True), Parameter("replan.closed_after_s", value=3600.0),
        Parameter("replan.out_of_service_after_s", value=600.0),
        Parameter("replan.min_interval_s", value=0.0)))
    stats = graph.ros.collect(PlanStatistics, names.PLAN_STATISTICS_TOPIC, qos.PLAN_STATISTICS_QOS)
    return h, node, stats


def test_a_replan_reads_every_report_of_its_instant(graph):
    """Reports of one sim instant come milliseconds apart (a telescope back as its site's dome
    shuts again). A re-plan read from the first alone was one the sim clock -- and offline,
    which read the instant's reports together -- did not make (seen: a 2-day 5-site weather
    and fault night whose clock then waited 20 s at each of 15 re-plans): the global
    scheduler waits settle_s after the last report, as after the last result."""
    h, node, stats = replanning_global(graph)
    writers = {s: graph.ros.publisher(SiteReport, names.site_report_topic(s), qos.SITE_REPORT_QOS)
               for s in ("tug", "subaru")}
    graph.run_clock(h.start, lambda t: stats, step_s=0.0)
    plan_id = stats[0].plan_id

    def report(t: float, *available: str, site: str = "tug") -> None:
        msg = SiteReport(site=site, plan_id=plan_id, telescopes_available=list(available))
        msg.header.stamp = to_time_msg(t)
        writers[site].publish(msg)
        graph.ros.wait_for(lambda: node.reports.get(site) is not None and from_time_msg(
            node.reports[site].header.stamp) == t and list(
            node.reports[site].telescopes_available) == list(available), 10, f"{available}")

    t0, t = h.start + 300.0, h.start + 1200.0
    graph.set_time(t0)
    report(t0, "t1", "t2", site="subaru")
    report(t0)  # tug's dome shuts: nothing in service, closed for less than closed_after_s
    graph.set_time(t)
    report(t, "t1")  # its dome opens, t2 not back: alone, "tug/t2 out for 15 min"
    graph.set_time(t + 1e-6)  # a step at once (ROS time moved): the first report alone
    time.sleep(0.2)
    report(t)  # the dome shuts again at the same instant: closed, as planned
    time.sleep(2.5)  # settle_s (0.5 s) after it, and a fallback step (1 s)
    assert len(stats) == 1, stats[-1].detail
    t2 = h.start + h.block_s  # a block boundary: a re-plan due there takes over there
    graph.set_time(t2)
    report(t2, "t1")  # open again for good: t2 out since t0, for 25 min -> re-plan
    # another site's sign of life, stamped where the sim clock holds (just past the instant),
    # and a step there: the re-plan still falls due at t2, not a microsecond later (the next
    # block, where the offline run's takes over)
    graph.set_time(t2 + 1e-6)
    report(t2 + 1e-6, "t1", "t2", site="subaru")
    graph.ros.wait_for(lambda: len(stats) == 2, 10, "the re-plan")
    assert "tug/t2 out for 25 min" in stats[-1].detail, stats[-1].detail
    assert from_time_msg(stats[-1].header.stamp) == t2  # the re-plan's horizon start


def test_a_replan_waits_settle_s_from_its_instant_for_a_result_still_on_its_way(graph,
                                                                                 monkeypatch):
    """A loaded site's result of the last moments before a re-plan's instant can come after the
    clock reached that instant (seen: 0.47 s after a 20-site night's re-plan was made, which
    then differed from the offline run's). Quiet counts from when the re-plan fell due at the
    earliest: the re-plan waits settle_s (0.5 s) and reads the result, as offline does."""
    h, node, stats = replanning_global(graph)
    tug = graph.ros.publisher(SiteReport, names.site_report_topic("tug"), qos.SITE_REPORT_QOS)
    results = graph.ros.publisher(ObservationResult, names.OBSERVATION_RESULTS_TOPIC,
                                  qos.OBSERVATION_RESULTS_KEPT_QOS)  # as a site writes them
    graph.run_clock(h.start, lambda t: stats, step_s=0.0)
    t0, t = h.start + 300.0, h.start + 900.0
    graph.set_time(t0)
    report = SiteReport(site="tug", plan_id=stats[0].plan_id, telescopes_available=["t1"])
    report.header.stamp = to_time_msg(t0)
    tug.publish(report)  # t2 out from t0: out_of_service_after_s later, at t, a re-plan is due
    graph.ros.wait_for(lambda: node.reports.get("tug") is not None, 10, "tug's report")
    time.sleep(1.0)  # old news by the time the re-plan falls due
    block = next(b for b in node.work.plan.plan.blocks if b.site == "subaru")
    done = ObservationRecord(f"{block.block_id}/t1", block.block_id, block.field_id, "subaru",
                             "t1", t - 600.0, t - 1.0, Outcome.COMPLETED, airmass=1.1,
                             seeing_arcsec=1.0, sky_mag_arcsec2=21.0, m5=22.5)
    ledger, read = node.loop.ledger, []
    history = ledger.history
    monkeypatch.setattr(ledger, "history", lambda *a, **k: (
        read.append(len(ledger.observations())), history(*a, **k))[1])
    graph.set_time(t)
    time.sleep(0.2)  # the clock is at the re-plan's instant: the site's result comes late
    results.publish(record_to_msg(done))
    graph.ros.wait_for(lambda: len(stats) == 2, 10, "the re-plan")
    assert "tug/t2 out for 10 min" in stats[-1].detail, stats[-1].detail
    assert read == [1], "the re-plan read the history before the result of its instant was in"


def test_a_restart_after_a_replan_sends_the_replan_again(graph, tmp_path):
    """SIGKILL-like restart on the same ledger after a Replan: the new process sends the
    horizon's latest plan (the replan, as the ledger kept it), not the day's first one."""
    h = load_run_config(None, OVERRIDES).horizon_at(0)
    ledger = Parameter("ledger_path", value=str(tmp_path / "ledger.sqlite"))
    first = graph.add(GlobalScheduler, parameter_overrides=node_params(ledger))
    stats = graph.ros.collect(PlanStatistics, names.PLAN_STATISTICS_TOPIC, qos.PLAN_STATISTICS_QOS)
    t = graph.run_clock(h.start, lambda t: stats, step_s=0.0)
    t = graph.run_clock(t, lambda t: t >= h.start + 1800.0, step_s=600.0)
    answer = graph.ros.call(Replan, names.REPLAN_SERVICE,
                            Replan.Request(reason="before the restart", from_now=True))
    assert answer.accepted, answer.reason
    graph.ros.wait_for(lambda: stats[-1].plan_id == answer.plan_id, 30, "the replan")
    sent = first.plan_pubs["tug"].last
    graph.ros.executor.remove_node(first)
    graph.nodes.remove(first)
    first.destroy_node()
    again = graph.add(GlobalScheduler, parameter_overrides=node_params(ledger))
    assert again.n_replans == 1 and again.resumed_replan == answer.plan_id
    graph.run_clock(t, lambda t: again.phase == "running", step_s=0.0)
    assert again.work.plan.plan.plan_id == answer.plan_id
    resent = again.plan_pubs["tug"].last
    assert resent.plan_id == answer.plan_id and resent.horizon_start == sent.horizon_start
    assert [b.block_id for b in resent.blocks] == [b.block_id for b in sent.blocks]
    answer = graph.ros.call(Replan, names.REPLAN_SERVICE, Replan.Request(from_now=True))
    assert answer.plan_id.endswith("-replan2"), answer.plan_id  # numbering goes on
