"""A site's own verdict on whether it hears the graph: plain Python, wall times passed in.

A participant that hears nothing cannot be told so from outside without guessing (a loaded
machine delays everyone's diagnostics), so the site process judges itself from two signals:

* its ROS time: in simulation it moves only while ``/clock`` arrives;
* the global scheduler's heartbeat (``/global_scheduler/heartbeat``, latched, once a wall
  second and at each plan), which carries the global's ROS time and its last plan id.

Verdicts, on the steady clock: the clock is *deaf* when the heartbeat's ROS time kept moving
for ``deaf_after_s`` wall seconds after the process's own stopped (both stop together while the
sim clock holds for a plan, so a hold is no verdict); the global is *silent* when no heartbeat
came for ``deaf_after_s`` since the last one, or since discovery showed its heartbeat publisher
(a global not discovered yet is starting or away, no verdict: under load two dozen processes
started at once take well over ten seconds to discover each other, and a reader matched on the
site's side is not yet matched on the global's). In simulation a process that still hears
``/clock`` hears the graph: its silence counts from its last /clock too. The site then pulls its
plan from the global scheduler (``/global_scheduler/get_site_plan``); a silent global whose
pull goes unanswered, or a deaf clock, means the participant itself is dead: the process exits
with :data:`EXIT_RESTART` and its supervisor starts it again (``tasched-night`` once, systemd
with ``Restart=on-failure``).

Before the sim clock starts none of that can move: the clock waits for every site's /clock
subscription, and the global's heartbeat stands with it. Two verdicts cover that wait, each
after ``START_GRACE`` times ``deaf_after_s`` of it (discovery under load is slow, and a
restart then costs the night nothing but the restart):

* *unseen*: the sim clock's latched list of the nodes it still waits for
  (``/sim_clock/waiting_for``) names this process's site scheduler -- the process hears the
  graph but the graph does not see it (seen with a discovery server: an active site whose
  endpoints the server never had, and a clock that waited for it for five minutes);
* *unheard*: no /clock since the process became active, a plan pull unanswered and nothing
  heard lately (no heartbeat for ``deaf_after_s``, no answer to a pull and no change of that
  list within the grace) -- it hears nothing at all, not even that list. A process that heard
  either lately hears the graph, the clock just waits for others (seen in netns starts with
  150 ms links: a site restarted 13 s after its last pull was answered "no plan yet", one slow
  answer; seven sites restarted 22-24 s after activation while the list they heard still named
  the global scheduler, not discovered yet, and the start took 128 s).

A pull unanswered for as long while the heartbeat is heard is a verdict too: the global does
not see the process's requests (seen: a site that pulled the plan its heartbeat named for two
minutes, never answered). Once it reports, the heartbeat's ``heard_sites`` (the sites whose
SiteReport the global heard lately) says whether the global hears it: a site the heartbeat
has left out for as long while it reported and still hears the heartbeat is *unlisted*, its
writers unseen (seen with a discovery server: a site whose reports never reached the global
and the clock, and one whose results never reached the ledger, while it heard the heartbeat
and its plan).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

#: Exit status of a process that asks its supervisor for a restart (sysexits EX_TEMPFAIL).
EXIT_RESTART = 75
#: Multiples of ``deaf_after_s`` a site waits for the sim clock's start before it judges itself.
START_GRACE = 2.0


@dataclass
class Liveness:
    """What the process heard, and when (``time.monotonic()`` seconds)."""

    deaf_after_s: float
    sim_time: bool = False  # ROS time is /clock: its moving means data arrives
    global_seen_wall: float = math.nan  # discovery first showed the heartbeat's publisher
    clock_moved_wall: float = math.nan  # this process's ROS time last moved (sim time only)
    ros_s: float = math.nan
    beat_ros_s: float = math.nan
    beat_moved_wall: float = math.nan
    beat_ahead_since: float = math.nan  # the global's clock moved first after this one stopped
    beat_wall: float = math.nan
    beat_plan_id: str = ""
    unanswered_since: float = math.nan  # a pull sent and not answered (nan: none pending)
    answered_wall: float = math.nan  # the last pull the global answered (found or not)
    active_wall: float = math.nan  # the process began to take part (activation)
    unseen_since: float = math.nan  # the sim clock's waiting list has named this process since
    list_wall: float = math.nan  # the sim clock's waiting list last arrived (it changed)
    reported_wall: float = math.nan  # the process sent its first report
    unlisted_since: float = math.nan  # heartbeats since then leave it out of heard_sites

    def active(self, wall: float) -> None:
        """The process takes part from now on (call at activation or any time after)."""
        if math.isnan(self.active_wall):
            self.active_wall = wall

    def clock_waits(self, for_me: bool, wall: float) -> None:
        """The sim clock's latest waiting list names this process (``for_me``) or not."""
        self.list_wall = wall
        if not for_me:
            self.unseen_since = math.nan
        elif math.isnan(self.unseen_since):
            self.unseen_since = wall

    def clock(self, ros_s: float, wall: float) -> None:
        """The process's ROS time now (call once a wall second or more often)."""
        if ros_s != self.ros_s:
            self.ros_s, self.beat_ahead_since = ros_s, math.nan
            if ros_s > 0.0:
                self.clock_moved_wall = wall

    def global_seen(self, wall: float) -> None:
        """Discovery shows the global scheduler's heartbeat publisher (call while it does)."""
        if math.isnan(self.global_seen_wall):
            self.global_seen_wall = wall

    def reported(self, wall: float) -> None:
        """The process sent a report (the global should list it as heard from now on)."""
        if math.isnan(self.reported_wall):
            self.reported_wall = wall

    def listed(self, heard: bool, wall: float) -> None:
        """A heartbeat with ``heard_sites`` arrived; ``heard``: it names this site."""
        if heard or math.isnan(self.reported_wall):
            self.unlisted_since = math.nan
        elif math.isnan(self.unlisted_since):
            self.unlisted_since = wall

    def heartbeat(self, ros_s: float, plan_id: str, wall: float) -> None:
        """A heartbeat arrived: the global's ROS time and last plan id."""
        self.beat_wall, self.beat_plan_id = wall, plan_id
        if math.isnan(self.beat_ros_s):  # the first one only says where the global's clock is
            self.beat_ros_s = ros_s
        elif ros_s != self.beat_ros_s:
            self.beat_ros_s = ros_s
            # only a move past this process's own time says /clock reaches others and not it: a
            # loaded global scheduler catching up to where the held clock stands is behind, not
            # ahead (seen: "stuck at 1774095300 ... moved on to 1774095300", a healthy site
            # restarted). Not yet any ROS time here (nan) counts as behind everything.
            if not ros_s <= self.ros_s:
                self.beat_moved_wall = wall
                if math.isnan(self.beat_ahead_since):
                    self.beat_ahead_since = wall

    def pull_sent(self, wall: float) -> None:
        if math.isnan(self.unanswered_since):
            self.unanswered_since = wall

    def pull_answered(self, wall: float) -> None:
        self.unanswered_since, self.answered_wall = math.nan, wall

    def heard_lately(self, wall: float) -> bool:
        """A heartbeat within ``deaf_after_s``, a pull's answer or the list within the grace.

        The start's pulls go once per ``deaf_after_s``: an answer within the grace means the
        latest pull is the first unanswered one, a slow answer rather than a deaf process. The
        waiting list is published as it changes: one heard within the grace means the start
        is moving and this process hears it, while a slow global is not discovered yet.
        """
        return self.beat_heard(wall) or any(  # never heard: nan, no comparison holds
            wall - heard < self.grace_s for heard in (self.answered_wall, self.list_wall))

    def clock_stuck_s(self) -> float:
        """Wall seconds the global's clock has been moving while this process's stood still."""
        if math.isnan(self.beat_ahead_since):
            return 0.0
        return self.beat_moved_wall - self.beat_ahead_since

    def silent_s(self, wall: float) -> float:
        """Wall seconds since the last heartbeat, or since the global was discovered (else 0).

        In simulation, since the last /clock if that came later.
        """
        since = self.global_seen_wall if math.isnan(self.beat_wall) else self.beat_wall
        if self.sim_time and not math.isnan(self.clock_moved_wall):
            since = max(since, self.clock_moved_wall)  # max(nan, x) is nan: not seen, no verdict
        return 0.0 if math.isnan(since) else wall - since

    def unanswered_s(self, wall: float) -> float:
        return 0.0 if math.isnan(self.unanswered_since) else wall - self.unanswered_since

    def unseen_s(self, wall: float) -> float:
        """Wall seconds the sim clock has been waiting for this process (0: it is not)."""
        return 0.0 if math.isnan(self.unseen_since) else wall - self.unseen_since

    @property
    def grace_s(self) -> float:
        """Wall seconds each verdict of the start and of being unseen waits (``START_GRACE``)."""
        return START_GRACE * self.deaf_after_s

    def beat_heard(self, wall: float) -> bool:
        """A heartbeat came within the last ``deaf_after_s``: this process hears the global."""
        return wall - self.beat_wall < self.deaf_after_s

    def unlisted_s(self, wall: float) -> float:
        """Wall seconds the heartbeats heard lately have left this reporting site out."""
        if math.isnan(self.unlisted_since) or not self.beat_heard(wall):
            return 0.0  # listed, never left out, or the heartbeat itself is not heard lately
        return wall - self.unlisted_since

    def no_clock_s(self, wall: float) -> float:
        """Wall seconds active in simulation without any /clock yet (0 once one came)."""
        if not self.sim_time or not math.isnan(self.clock_moved_wall) or math.isnan(
                self.active_wall):
            return 0.0
        return wall - self.active_wall

    def start_overdue(self, wall: float) -> bool:
        """No /clock for ``START_GRACE`` x ``deaf_after_s`` since activation: time to probe."""
        return self.deaf_after_s > 0.0 and self.no_clock_s(wall) > self.grace_s

    def restart_reason(self, wall: float, pull_timeout_s: float) -> str:
        """Why the process should be restarted now ('' = it should not; never if disabled)."""
        if self.deaf_after_s <= 0.0:
            return ""
        stuck = self.clock_stuck_s()
        if stuck > self.deaf_after_s:
            return (f"ROS time stuck at {self.ros_s:.0f} for {stuck:.0f} wall s while the "
                    f"global scheduler's moved on to {self.beat_ros_s:.0f}: /clock is not heard")
        silent, unanswered = self.silent_s(wall), self.unanswered_s(wall)
        if silent > self.deaf_after_s and unanswered > pull_timeout_s:
            return (f"no heartbeat from the global scheduler for {silent:.0f} wall s and "
                    f"get_site_plan unanswered for {unanswered:.0f} s")
        unseen = self.unseen_s(wall)
        if unseen > self.grace_s:
            return (f"the sim clock has waited {unseen:.0f} wall s for this site's /clock "
                    f"subscription: the graph does not see this process's endpoints")
        if unanswered > self.grace_s and self.beat_heard(wall):
            return (f"get_site_plan unanswered for {unanswered:.0f} wall s while the global "
                    f"scheduler's heartbeat is heard: it does not see this process's requests")
        unlisted = self.unlisted_s(wall)
        if unlisted > self.grace_s:
            return (f"the global scheduler's heartbeat has left this site out of the sites it "
                    f"hears for {unlisted:.0f} wall s while it reported: the graph does not see "
                    f"this process's endpoints")
        if (self.start_overdue(wall) and unanswered > pull_timeout_s
                and not self.heard_lately(wall)):
            return (f"no /clock in {self.no_clock_s(wall):.0f} wall s since activation and "
                    f"get_site_plan unanswered for {unanswered:.0f} s")
        return ""
