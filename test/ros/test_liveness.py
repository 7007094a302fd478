"""The site's verdict on what it hears (tasched_ros.ros.liveness): no ROS, wall times given."""

from __future__ import annotations

from tasched_ros.ros.liveness import Liveness


def test_a_clock_hold_is_no_verdict_but_a_clock_heard_by_the_global_only_is():
    live = Liveness(deaf_after_s=10.0)
    for wall in range(30):  # the sim clock holds: both ROS times stand still
        live.clock(100.0, float(wall))
        live.heartbeat(100.0, "p1", float(wall))
    assert live.restart_reason(30.0, pull_timeout_s=2.0) == ""
    for wall in range(30, 42):  # the global's clock runs on, this process's does not
        live.clock(100.0, float(wall))
        live.heartbeat(100.0 + 60.0 * wall, "p1", float(wall))
    assert live.clock_stuck_s() == 41.0 - 30.0  # since the global's clock moved on, not the hold
    assert "ROS time stuck at 100" in live.restart_reason(42.0, pull_timeout_s=2.0)
    live.clock(101.0, 42.0)  # this process hears /clock again
    assert live.clock_stuck_s() == 0.0


def test_a_global_catching_up_to_the_held_clock_is_behind_not_ahead():
    live = Liveness(deaf_after_s=10.0)
    live.heartbeat(1000.0, "p1", 0.0)
    for wall in range(1, 40):  # held at 2000 here; the loaded global's heartbeat creeps up to it
        live.clock(2000.0, float(wall))
        live.heartbeat(min(1000.0 + 40.0 * wall, 2000.0), "p1", float(wall))
    assert live.clock_stuck_s() == 0.0 and live.restart_reason(40.0, 2.0) == ""
    for wall in range(40, 52):  # then it runs past this process's time: now that is a verdict
        live.clock(2000.0, float(wall))
        live.heartbeat(2000.0 + 60.0 * (wall - 39), "p1", float(wall))
    assert live.clock_stuck_s() == 51.0 - 40.0
    assert "ROS time stuck at 2000" in live.restart_reason(52.0, 2.0)


def test_no_heartbeat_is_a_verdict_only_once_the_global_was_discovered_and_a_pull_unanswered():
    live = Liveness(deaf_after_s=10.0)
    live.pull_sent(0.0)
    assert live.silent_s(100.0) == 0.0 and live.restart_reason(100.0, 2.0) == ""  # not up yet
    live.pull_answered(0.0)
    live.global_seen(1.0)
    live.global_seen(5.0)  # the first sighting counts
    assert live.silent_s(11.0) == 10.0 and live.restart_reason(11.0, 2.0) == ""
    live.pull_sent(11.0)
    live.pull_sent(12.0)  # a second pull does not reset how long the first went unanswered
    assert live.restart_reason(13.0, 2.0) == ""
    assert "no heartbeat from the global scheduler for 13 wall s" in live.restart_reason(14.0, 2.0)
    live.pull_answered(14.0)  # the global answers: it is there, the topic is what is lost
    assert live.restart_reason(15.0, 2.0) == ""


def test_a_heartbeat_resets_the_silence_and_zero_disables_restarts():
    live = Liveness(deaf_after_s=10.0)
    live.heartbeat(5.0, "", 20.0)
    live.pull_sent(20.0)
    assert live.silent_s(25.0) == 5.0 and live.restart_reason(25.0, 2.0) == ""
    off = Liveness(deaf_after_s=0.0)
    off.global_seen(0.0)
    off.pull_sent(1.0)
    assert off.restart_reason(1000.0, 2.0) == ""


def test_in_simulation_a_process_that_hears_the_clock_is_not_silent():
    live = Liveness(deaf_after_s=10.0, sim_time=True)
    live.global_seen(0.0)
    live.pull_sent(0.0)
    for wall in range(1, 30):  # /clock arrives, the heartbeat does not (yet)
        live.clock(100.0 * wall, float(wall))
    assert live.silent_s(30.0) == 1.0 and live.restart_reason(30.0, 2.0) == ""
    assert "no heartbeat" in live.restart_reason(41.0, 2.0)  # then nothing at all


def test_before_the_clock_starts_an_unseen_site_and_an_unheard_one_ask_for_a_restart():
    # the sim clock waits for every site: no ROS time moves, so neither verdict above can come
    seen = Liveness(deaf_after_s=10.0, sim_time=True)
    seen.active(0.0)
    seen.clock_waits(True, 1.0)  # the clock's list names it: the graph does not see it
    seen.clock_waits(True, 15.0)  # the first naming counts
    assert seen.restart_reason(21.0, 2.0) == ""  # START_GRACE x deaf_after_s = 20 s
    assert "the sim clock has waited 21 wall s" in seen.restart_reason(22.0, 2.0)
    seen.clock_waits(False, 22.0)  # the clock sees it now
    assert seen.restart_reason(23.0, 2.0) == ""

    unheard = Liveness(deaf_after_s=10.0, sim_time=True)
    unheard.active(5.0)
    assert not unheard.start_overdue(25.0) and unheard.start_overdue(25.5)  # time to pull
    unheard.pull_sent(25.5)
    assert unheard.restart_reason(27.0, 2.0) == ""  # the pull may still be answered
    assert "no /clock in 23 wall s since activation" in unheard.restart_reason(28.0, 2.0)
    unheard.pull_answered(28.5)  # the global answers: the process is heard, the start is late
    assert unheard.restart_reason(60.0, 2.0) == ""
    unheard.pull_sent(38.5)  # the next pull is slow: one unanswered after an answer is no verdict
    assert unheard.restart_reason(48.0, 2.0) == ""
    assert "no /clock in 44 wall s" in unheard.restart_reason(49.0, 2.0)  # 20.5 s unheard
    unheard.clock_waits(False, 50.0)  # the clock's list changed: the start moves, it hears it
    assert unheard.restart_reason(69.0, 2.0) == ""
    assert "no /clock in 66 wall s" in unheard.restart_reason(71.0, 2.0)
    unheard.clock(1000.0, 61.0)  # a /clock came: this verdict is over for good
    unheard.pull_sent(62.0)
    assert unheard.no_clock_s(100.0) == 0.0 and not unheard.start_overdue(100.0)


def test_the_start_verdicts_need_sim_time_and_an_active_process():
    real = Liveness(deaf_after_s=10.0)  # wall time: a site may wait days for a global
    real.active(0.0)
    real.pull_sent(0.0)
    assert real.no_clock_s(1000.0) == 0.0 and real.restart_reason(1000.0, 2.0) == ""
    idle = Liveness(deaf_after_s=10.0, sim_time=True)  # never activated (paused)
    idle.pull_sent(0.0)
    assert idle.restart_reason(1000.0, 2.0) == ""


def test_a_reporting_site_the_heartbeat_leaves_out_asks_for_a_restart():
    live = Liveness(deaf_after_s=10.0, sim_time=True)
    live.listed(False, 0.0)  # before its first report, being left out is no news
    assert live.unlisted_s(5.0) == 0.0
    live.reported(1.0)
    for wall in range(2, 24):  # it hears /clock and the heartbeat, which never names it
        live.clock(float(wall), float(wall))
        live.heartbeat(float(wall), "p1", float(wall))
        live.listed(False, float(wall))
    assert live.unlisted_s(22.0) == 20.0 and live.restart_reason(22.0, 2.0) == ""
    assert "left this site out of the sites it hears for 21 wall s" in live.restart_reason(
        23.0, 2.0)
    live.listed(True, 23.5)  # listed again: over
    assert live.restart_reason(24.0, 2.0) == ""

    quiet = Liveness(deaf_after_s=10.0, sim_time=True)  # no heartbeat lately: not this verdict
    quiet.reported(0.0)
    quiet.heartbeat(1.0, "p1", 1.0)
    quiet.listed(False, 1.0)
    assert quiet.unlisted_s(30.0) == 0.0


def test_a_pull_unanswered_while_the_heartbeat_is_heard_asks_for_a_restart():
    live = Liveness(deaf_after_s=10.0, sim_time=True)
    live.pull_sent(0.0)  # the heartbeat names a plan the site lacks; the pulls go unanswered
    for wall in range(22):
        live.clock(float(wall), float(wall))
        live.heartbeat(float(wall), "p2", float(wall))
    assert live.restart_reason(20.0, 2.0) == ""
    assert "get_site_plan unanswered for 21 wall s while" in live.restart_reason(21.0, 2.0)
    live.pull_answered(21.0)
    assert live.restart_reason(21.5, 2.0) == ""
