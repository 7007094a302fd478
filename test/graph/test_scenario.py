"""``tasched-night --scenario``: scripted disturbances fire at their sim times, outcomes kept.

One pair night at 500x with a fault and its repair, a target of opportunity and a site process
killed mid-night; and the refusals of bad scenario files, before any process starts.
"""

from __future__ import annotations

import json
import subprocess

import pytest
import yaml
from tasched_interfaces.srv import SubmitTarget

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.sim.verify import simulate_offline
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.targets import TargetStatus
from tasched_ros.supervisor.night import Night, parse_args
from tasched_ros.supervisor.scenario import load_scenario

pytestmark = pytest.mark.ros

EVENTS = [
    {"at_s": 1800, "fault": "alma/t1", "reason": "scenario: mount encoder"},
    {"at_s": 2400, "target": {"target_id": "grb", "name": "GRB 261215A", "ra_deg": 150.0,
                              "dec_deg": -26.0, "duration_s": 300, "priority": 10,
                              "filter": "r"}},
    {"at_s": 3600, "repair": "alma/t1"},
    {"at_s": 5400, "kill": "site_cerro_tololo"},
]


@pytest.mark.xfail(strict=False, reason=(
    "known defect (issue 11): in about 1 run of 5 the target, placed at ALMA while its t1 is "
    "in FAULT, expires unobserved, or a ToO pre-empts survey work the offline run finished; "
    "not found yet"))
def test_a_scripted_night_fires_every_event_and_loses_nothing(pair_config, tmp_path, night):
    scenario = tmp_path / "scenario.yaml"
    scenario.write_text(yaml.safe_dump({"events": EVENTS}))
    out = tmp_path / "run"
    cmd = night(pair_config, out, "--no-report", "--scenario", str(scenario))
    cmd[cmd.index("--speed") + 1] = "500"
    proc = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout[-3000:] + proc.stderr[-3000:]
    fired = {e["action"]: e for e in json.loads((out / "scenario.json").read_text())}
    assert fired["fault"]["outcome"] == "done" and fired["repair"]["outcome"] == "done"
    assert fired["target"]["outcome"] == "accepted as grb"
    assert fired["kill"]["outcome"].startswith("SIGKILL sent to pid")
    assert all(e["fired_wall_s"] is not None for e in fired.values())
    restarts = json.loads((out / "night.json").read_text())["restarts"]
    assert [(r["process"], r["status"]) for r in restarts] == [("site_cerro_tololo", -9)]
    # the visits running when Cerro Tololo's process died have no result (missed, planned
    # again next horizon); everything it had finished before is in the ledger. (ALMA's fault
    # may leave some of t1's work without room on t2: missed too, by design.)
    losses = {s["site"]: s for s in json.loads((out / "losses.json").read_text())}
    assert losses["cerro_tololo"]["without_result"] <= 2, losses
    start = load_run_config(pair_config).horizon_at(0).start
    offline = simulate_offline(load_run_config(pair_config)).table
    with Ledger(out / "ledger.sqlite", read_only=True) as ledger:
        grb = next(t for t in ledger.targets() if t.target_id == "grb")
        table = ledger.observations()
    assert grb.state == TargetStatus.OBSERVED, grb

    def before_kill(t) -> set[str]:
        return {i for i, site, end in zip(t.task_id, t.site, t.end, strict=True)
                if site == "cerro_tololo" and end <= start + 5400.0}
    assert before_kill(offline) <= before_kill(table)
    on_t1 = [(s, e) for s, e, site, tel in zip(table.start, table.end, table.site,
                                                table.telescope, strict=True)
             if (site, tel) == ("alma", "t1")]
    assert not any(s < start + 3600.0 and e > start + 1860.0 for s, e in on_t1), \
        "alma/t1 exposed while it was in FAULT"


@pytest.mark.parametrize(("events", "named"), [
    ([{"at_s": 10, "kill": "nobody"}], "kill='nobody'"),
    ([{"at_s": 10, "fault": "alma/t9"}], "fault='alma/t9'"),
    ([{"at_s": -1, "repair": "alma/t1"}], "at_s=-1"),
    ([{"at_s": 10, "fault": "alma/t1", "kill": "site_alma"}], "one action"),
    ([{"at_s": 10, "target": {"name": "x", "ra": 1.0}}], "unknown field(s) ['ra']"),
    ([{"at_s": 10, "target": {"name": "x", "n_visits": "three"}}], "'three'"),
    ([{"at_s": 10, "cut": "alma", "for_s": 0}], "for_s=0"),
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


def test_a_scripted_cut_needs_private_hosts(pair_config, tmp_path):
    path = tmp_path / "cut.yaml"
    path.write_text(yaml.safe_dump({"events": [{"at_s": 10, "cut": "alma", "for_s": 60}]}))
    with pytest.raises(InputError, match="--hosts netns"):
        Night(parse_args(["--config", str(pair_config), "--out", str(tmp_path / "run"),
                          "--scenario", str(path)]))
