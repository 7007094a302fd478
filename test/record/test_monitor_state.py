"""The monitor's state model: messages folded into rows, without ROS."""

from __future__ import annotations

from types import SimpleNamespace as Msg

from rich.console import Console

from tasched_ros.record.monitor.state import MonitorState
from tasched_ros.record.monitor.view import table


def stamp(t: float) -> Msg:
    return Msg(sec=int(t), nanosec=int(round((t - int(t)) * 1e9)))


def status(site, tel, state, task="", revision=0, reason="", sequence=0):
    return Msg(site=site, telescope=tel, state=state, current_task_id=task,
               queue_revision=revision, reason=reason, sequence=sequence)


def queue(site, tel, revision, task_ids, plan_id="plan-1"):
    return Msg(site=site, telescope=tel, revision=revision, plan_id=plan_id,
               tasks=[Msg(task_id=t) for t in task_ids])


def result(site, tel, outcome):
    return Msg(site=site, telescope=tel, outcome=outcome)


def by_key(state: MonitorState, now: float) -> dict[tuple[str, str], dict[str, str]]:
    return {(r.cells["site"], r.cells["telescope"]): {**r.cells, "silent": r.silent}
            for r in state.rows(now)}


def test_a_telescope_row_shows_state_task_and_queue_position():
    s = MonitorState()
    s.on_queue(queue("tug", "t1", 3, ["a", "b", "c"]), now=10.0)
    s.on_status(status("tug", "t1", 2, task="b", revision=3), now=11.0)
    row = by_key(s, 12.0)["tug", "t1"]
    assert row["state"] == "EXPOSING"
    assert row["task"] == "b"
    assert row["queue"] == "2/3 rev 3/3"
    assert row["plan"] == "plan-1"
    assert row["heard"] == "1 s ago"
    assert not row["silent"]


def test_a_newer_queue_than_the_driver_runs_shows_both_revisions():
    s = MonitorState()
    s.on_status(status("tug", "t1", 0, revision=3, reason="queue done"), now=0.0)
    s.on_queue(queue("tug", "t1", 4, ["x", "y"]), now=1.0)
    row = by_key(s, 1.0)["tug", "t1"]
    assert row["queue"] == "-/2 rev 3/4"
    assert row["state"] == "IDLE (queue done)"


def test_results_are_counted_per_telescope_and_summed_per_site():
    s = MonitorState()
    for tel, outcome in (("t1", 0), ("t1", 0), ("t1", 2), ("t2", 3), ("t2", 1)):
        s.on_result(result("alma", tel, outcome), now=5.0)
    rows = by_key(s, 5.0)
    assert rows["alma", "t1"]["results C/F/A/S"] == "2/0/1/0"
    assert rows["alma", "t2"]["results C/F/A/S"] == "0/1/0/1"
    assert rows["alma", ""]["results C/F/A/S"] == "2/1/1/1"
    assert "5 results" in s.headline(5.0)


def test_the_site_report_wins_over_the_results_heard():
    """The monitor may join late; the site scheduler's own counts cover the whole plan."""
    s = MonitorState()
    s.on_result(result("alma", "t1", 0), now=1.0)
    s.on_site_report(Msg(site="alma", n_completed=40, n_failed=1, n_aborted=2, n_skipped=3),
                     now=2.0)
    assert by_key(s, 2.0)["alma", ""]["results C/F/A/S"] == "40/1/2/3 (site report)"


def test_site_row_shows_dome_weather_and_plan_age():
    s = MonitorState()
    s.on_conditions(Msg(site="alma", dome_open=False, cloud_fraction=0.82, seeing_arcsec=1.31,
                        wind_speed_m_s=7.4, humidity_percent=61.0), now=100.0)
    s.on_site_plan(Msg(site="alma", plan_id="plan-20260320T1200Z", blocks=[1, 2, 3]), now=40.0)
    row = by_key(s, 100.0)["alma", ""]
    assert row["dome / weather"] == 'CLOSED; cloud 0.82, seeing 1.3", wind 7 m/s, RH 61%'
    assert row["plan"] == "plan-20260320T1200Z (3 blocks, 60 s ago)"


def test_silent_sites_are_flagged_and_expected_ones_listed_before_they_speak():
    s = MonitorState({"tug": ("t1",), "alma": ("t1", "t2")}, silent_after_s=30.0)
    rows = by_key(s, 0.0)
    assert set(rows) == {("alma", ""), ("alma", "t1"), ("alma", "t2"), ("tug", ""), ("tug", "t1")}
    assert all(r["silent"] for r in rows.values())
    assert rows["alma", ""]["state"] == "SILENT"
    assert rows["alma", ""]["heard"] == "never"
    s.on_status(status("alma", "t1", 0), now=100.0)
    rows = by_key(s, 120.0)
    assert not rows["alma", ""]["silent"] and not rows["alma", "t1"]["silent"]
    assert rows["alma", "t2"]["silent"] and rows["tug", ""]["silent"]
    assert by_key(s, 131.0)["alma", ""]["silent"]  # 31 s without a word
    assert by_key(s, 131.0)["alma", "t1"]["state"] == "SILENT, was IDLE"
    assert by_key(s, 131.0)["alma", "t2"]["state"] == "SILENT"
    assert "2 sites, 1 silent" in s.headline(120.0)


def test_a_site_plan_alone_does_not_make_a_site_heard():
    """Plans come from the global scheduler: a dead site still gets them."""
    s = MonitorState({"tug": ("t1",)})
    s.on_site_plan(Msg(site="tug", plan_id="p", blocks=[]), now=1.0)
    assert by_key(s, 1.0)["tug", ""]["silent"]


def test_gaps_in_the_status_sequence_count_as_lost_statuses():
    s = MonitorState()
    for seq in (1, 2, 5, 6, 9):
        s.on_status(status("tug", "t1", 0, sequence=seq), now=1.0)
    assert by_key(s, 1.0)["tug", "t1"]["heard"] == "0 s ago, 4 statuses lost"
    s.on_status(status("tug", "t1", 0, sequence=1), now=2.0)  # the driver restarted
    s.on_status(status("tug", "t1", 0, sequence=2), now=2.0)
    assert by_key(s, 2.0)["tug", "t1"]["heard"] == "0 s ago, 4 statuses lost"


def test_unknown_enum_values_are_shown_not_fatal():
    s = MonitorState()
    s.on_status(status("tug", "t1", 42), now=0.0)
    s.on_plan_statistics(Msg(plan_id="p", n_assigned=5, status=9, gap=0.0, solve_s=1.0), now=0)
    assert by_key(s, 0.0)["tug", "t1"]["state"] == "?42"
    assert "?9" in s.headline(0.0)


def test_clock_shows_sim_time_in_the_headline():
    s = MonitorState()
    s.on_clock(Msg(clock=stamp(1774008000.0)), now=0.0)
    assert "sim time 2026-03-20 12:00:00 UTC" in s.headline(0.0)


def test_the_rich_table_renders_every_row():
    s = MonitorState({"tug": ("t1", "t2")})
    s.on_status(status("tug", "t1", 3, reason="mount fault"), now=0.0)
    console = Console(width=200, record=True, color_system=None)
    console.print(table(s, 1.0))
    text = console.export_text()
    assert "FAULT (mount fault)" in text
    assert text.count("tug") == 3
    assert "SILENT" in text  # t2 never spoke
