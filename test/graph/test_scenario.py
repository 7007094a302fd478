"""``tasched-night --scenario``: scripted disturbances fire at their sim times, outcomes kept.

One pair night at 500x with a fault and its repair, a target of opportunity placed while that
telescope is in FAULT, and a site process killed mid-visit (once it is back, the test sets the
sim clock to 2000x for the rest of the night); and the refusals of bad scenario files, before
any process starts.
"""

from __future__ import annotations

import contextlib
import json
import math
import subprocess
from pathlib import Path

import pytest
import yaml
from tasched_interfaces.msg import TelescopeStatus
from tasched_interfaces.srv import SubmitTarget
from test_late_and_fault import set_clock_speed

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.model import Outcome
from tasched_ros.core.sim.verify import simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.targets import TargetStatus
from tasched_ros.record.bag_reader import read_messages
from tasched_ros.ros.harness import RosHarness, RosTimeout
from tasched_ros.supervisor.night import Night, parse_args
from tasched_ros.supervisor.scenario import load_scenario

pytestmark = pytest.mark.ros

EVENTS = [
    {"at_s": 1800, "fault": "alma/t1", "reason": "scenario: mount encoder"},
    {"at_s": 2400, "target": {"target_id": "grb", "name": "GRB 261215A", "ra_deg": 150.0,
                              "dec_deg": -26.0, "duration_s": 300, "priority": 10,
                              "filter": "r"}},
    {"at_s": 3600, "repair": "alma/t1"},
    # mid-visit (Cerro Tololo's b002 runs 3600-5400): at 5400 the kill raced the results of
    # visits ending in the clock's last 50 s step before it
    {"at_s": 4500, "kill": "site_cerro_tololo"},
]
KILL_S = 4500.0
LAST_SPEED = 2000.0  # once the killed site is back: the night only has to end


def resumed_at(bag: Path, site: str) -> float:
    """Sim time of the first queue the restarted site process sent (a new queue epoch)."""
    first_epoch, resumed = None, math.inf
    for m in read_messages(bag, topics={f"/{site}/t1/queue"}):
        first_epoch = m.msg.epoch if first_epoch is None else first_epoch
        if m.msg.epoch != first_epoch:
            resumed = min(resumed, m.msg.header.stamp.sec + m.msg.header.stamp.nanosec * 1e-9)
    return resumed


def fault_span(bag: Path, site: str, tel: str) -> tuple[float, float]:
    """Stamps of the telescope's first FAULT status and of the next one in service."""
    out = back = math.inf
    for m in read_messages(bag, topics={f"/{site}/{tel}/status"}):
        stamp = m.msg.header.stamp.sec + m.msg.header.stamp.nanosec * 1e-9
        if m.msg.state == TelescopeStatus.FAULT:
            out = min(out, stamp)
        elif m.msg.state != TelescopeStatus.OFFLINE and out < stamp:
            back = min(back, stamp)
    return out, back


def redispatched(site_log: Path) -> bool:
    """The site process started again (its log goes on in one file) and dispatched its plan."""
    runs = site_log.read_text().split("site scheduler of ") if site_log.exists() else []
    return len(runs) >= 3 and " dispatched " in runs[2]


def test_a_scripted_night_fires_every_event_and_loses_nothing(pair_config, tmp_path, night):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"events": EVENTS}))
    out = tmp_path / "run"
    cmd = night(pair_config, out, "--no-report", "--scenario", str(scenario))
    cmd[cmd.index("--speed") + 1] = "500"
    site_log = out / "logs" / "site_cerro_tololo.log"
    with open(tmp_path / "night.log", "w") as log:
        proc = subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, text=True)
        try:
            with RosHarness("scenario_test") as ros, contextlib.suppress(RosTimeout):
                # the restarted site dispatched its plan again: the rest of the night at 2000x
                ros.wait_for(lambda: proc.poll() is not None or redispatched(site_log), 240.0,
                             "the restarted site's plan dispatched")
                if proc.poll() is None:
                    set_clock_speed(ros, LAST_SPEED)
            proc.wait(timeout=300)
        finally:
            if proc.poll() is None:
                proc.kill()
    stdout = (tmp_path / "night.log").read_text()
    assert proc.returncode == 0, stdout[-3000:]
    fired = {e["action"]: e for e in json.loads((out / "scenario.json").read_text())}
    assert fired["fault"]["outcome"] == "done" and fired["repair"]["outcome"] == "done"
    assert fired["target"]["outcome"] == "accepted as grb"
    assert fired["kill"]["outcome"].startswith("SIGKILL sent to pid")
    assert all(e["fired_wall_s"] is not None for e in fired.values())
    restarts = json.loads((out / "night.json").read_text())["restarts"]
    assert [(r["process"], r["status"]) for r in restarts] == [("site_cerro_tololo", -9)]
    start = load_run_config(pair_config).horizon_at(0).start
    offline = simulate_offline(load_run_config(pair_config)).table
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        grb = next(t for t in ledger.targets() if t.target_id == "grb")
        table = ledger.observations()
        planned = [b for p in ledger.plan_ids() for b in ledger.planned_blocks(p)
                   if b.site == "cerro_tololo"]
    assert grb.state == TargetStatus.OBSERVED, grb
    # Cerro Tololo: everything it had finished before the kill is in the ledger, and every
    # planned block has a result but those running or due while its process was dead (the
    # restart takes a few wall seconds: thousands of sim seconds at 500x). (ALMA's fault may
    # leave some of t1's work without room on t2: missed there, by design.)
    def before_kill(t) -> set[str]:
        return {i for i, site, end in zip(t.task_id, t.site, t.end, strict=True)
                if site == "cerro_tololo" and end <= start + KILL_S}
    assert before_kill(offline) <= before_kill(table)
    # the visits running at the kill (the offline run's) were cut: ABORTED, once each
    running = {i for i, site, a, b in zip(offline.task_id, offline.site, offline.start,
                                          offline.end, strict=True)
               if site == "cerro_tololo" and a < start + KILL_S < b}
    outcome = dict(zip(table.task_id, table.outcome, strict=True))
    assert running and {outcome.get(i) for i in running} == {Outcome.ABORTED}, (running, outcome)
    back = resumed_at(out / "bag", "cerro_tololo")
    down = [b.block_id for b in planned if b.end > start + KILL_S and b.start < back]
    lost = {b.block_id for b in planned} - set(table.block_id.tolist()) - set(down)
    assert not lost, (lost, back - start)
    # alma/t1 observed nothing while it was in FAULT: from the status saying so (the driver
    # takes the injected fault at its own clock, a step or two after 1800 under load) to the
    # status saying it is back
    down_at, back_in = fault_span(out / "bag", "alma", "t1")
    assert start + 1800.0 <= down_at < back_in and start + 3600.0 <= back_in
    on_t1 = [(s, e) for s, e, site, tel in zip(table.start, table.end, table.site,
                                                table.telescope, strict=True)
             if (site, tel) == ("alma", "t1")]
    assert not [r for r in on_t1 if r[0] < back_in and r[1] > down_at], (down_at, back_in, on_t1)


@pytest.mark.parametrize(("events", "named"), [
    ([{"at_s": 10, "kill": "nobody"}], "kill='nobody'"),
    ([{"at_s": 10, "fault": "alma/t9"}], "fault='alma/t9'"),
    ([{"at_s": -1, "repair": "alma/t1"}], "at_s=-1"),
    ([{"at_s": 10, "fault": "alma/t1", "kill": "site_alma"}], "one action"),
    ([{"at_s": 10, "target": {"name": "x", "ra": 1.0}}], "unknown field(s) ['ra']"),
    ([{"at_s": 10, "target": {"name": "x", "n_visits": "three"}}], "'three'"),
    ([{"at_s": 10, "cut": "alma", "for_s": 0}], "for_s=0"),
    ([{"at_s": 10, "target": {"name": "x", "region_polygon_ra_deg": 5.0}}], "not iterable"),
    ([{"at_s": 10, "repair": "alma/t1", "when": 3}], "unknown key(s) ['when']"),
])
def test_a_bad_scenario_is_refused_naming_the_event_and_value(tmp_path, events, named):
    path = tmp_path / "bad.yaml"
    path.write_text(yaml.safe_dump({"events": events}))
    with pytest.raises(InputError) as refused:
        load_scenario(path, processes={"site_alma", "global_scheduler"},
                      telescopes={"alma": ["t1", "t2"]})
    assert named in str(refused.value) and "event 1" in str(refused.value)


def test_a_cadence_target_event_carries_its_repeat_fields(tmp_path):
    """The repeat fields reach SubmitTarget as its types (the global scheduler judges them)."""
    path = tmp_path / "cadence.yaml"
    path.write_text(yaml.safe_dump({"events": [{"at_s": 600, "window_s": 20000, "target": {
        "name": "SN cad", "ra_deg": 150.0, "dec_deg": -26.0, "duration_s": 300,
        "n_visits": 3, "min_interval_s": 3600, "max_interval_s": 7200}}]}))
    (event,) = load_scenario(path, processes={"global_scheduler"},
                             telescopes={"alma": ["t1"]})
    request = SubmitTarget.Request(**event.options["request"])
    assert (request.n_visits, request.min_interval_s, request.max_interval_s) == (
        3, 3600.0, 7200.0)
    assert event.options["window_s"] == 20000


def test_a_region_target_event_carries_its_polygon(tmp_path):
    path = tmp_path / "region.yaml"
    path.write_text(yaml.safe_dump({"events": [{"at_s": 600, "target": {
        "name": "box", "region_polygon_ra_deg": [148, 152, 152, 148],
        "region_polygon_dec_deg": [-28, -28, -24, -24], "max_pointings": 3}}]}))
    (event,) = load_scenario(path, processes={"global_scheduler"},
                             telescopes={"alma": ["t1"]})
    request = SubmitTarget.Request(**event.options["request"])
    assert list(request.region_polygon_ra_deg) == [148.0, 152.0, 152.0, 148.0]
    assert list(request.region_polygon_dec_deg) == [-28.0, -28.0, -24.0, -24.0]
    assert request.max_pointings == 3 and request.region_healpix_path == ""


def test_a_scripted_cut_needs_private_hosts(pair_config, tmp_path):
    path = tmp_path / "cut.yaml"
    path.write_text(yaml.safe_dump({"events": [{"at_s": 10, "cut": "alma", "for_s": 60}]}))
    with pytest.raises(InputError, match="--hosts netns"):
        Night(parse_args(["--config", str(pair_config), "--out", str(tmp_path / "run"),
                          "--scenario", str(path)]))
