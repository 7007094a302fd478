"""What the monitor shows, folded from the graph's messages: plain code, no ROS.

The ``on_*`` methods take any object with the message's field names (a ROS message, a rosbags
dataclass from a bag, a test's namespace) and the wall time it arrived, so the same model serves
a live graph, a replayed bag and the tests. :meth:`MonitorState.rows` turns it into the table:
one row per site, then one per telescope of that site.
"""

from __future__ import annotations

import math
import threading
import time
from collections import Counter
from dataclasses import dataclass, field

#: ``TelescopeStatus.state`` values (the message's constants) by name.
STATES = ("IDLE", "SLEWING", "EXPOSING", "FAULT", "OFFLINE", "CLOSED")
#: ``ObservationResult.outcome`` values (the core's ``Outcome``).
OUTCOMES = ("COMPLETED", "FAILED", "ABORTED", "SKIPPED")
#: ``PlanStatistics.status`` values (the core's ``SolveStatus``).
SOLVE_STATUS = (
    "OPTIMAL",
    "FEASIBLE",
    "TIME_LIMIT_INCUMBENT",
    "GREEDY_FALLBACK",
    "INFEASIBLE",
    "EMPTY",
)


def seconds(stamp) -> float:
    """``builtin_interfaces/Time`` (anything with ``sec``, ``nanosec``) -> POSIX seconds."""
    return stamp.sec + stamp.nanosec * 1e-9


def name_of(names: tuple[str, ...], value: int) -> str:
    return names[value] if 0 <= value < len(names) else f"?{value}"


@dataclass
class TelescopeView:
    site: str
    telescope: str
    state: str = "?"
    task_id: str = ""
    reason: str = ""
    executing_revision: int = 0  # the queue revision the driver says it executes
    queue_revision: int = 0  # the latest queue the site scheduler published
    queue_task_ids: tuple[str, ...] = ()
    queue_plan_id: str = ""
    results: Counter = field(default_factory=Counter)
    sequence: int = 0  # TelescopeStatus.sequence of the last status
    lost: int = 0  # statuses the sequence says were published but never arrived
    last_heard: float = math.nan  # wall seconds

    @property
    def queue_position(self) -> str:
        """``k/n``: the current task's place in the latest queue (``-/n`` between tasks)."""
        n = len(self.queue_task_ids)
        if self.task_id in self.queue_task_ids:
            return f"{self.queue_task_ids.index(self.task_id) + 1}/{n}"
        return f"-/{n}"


@dataclass
class SiteView:
    site: str
    dome_open: bool | None = None
    cloud_fraction: float = math.nan
    seeing_arcsec: float = math.nan
    wind_m_s: float = math.nan
    humidity_percent: float = math.nan
    plan_id: str = ""
    plan_blocks: int = 0
    plan_heard: float = math.nan  # wall seconds the latest site plan arrived
    report: dict[str, int] = field(default_factory=dict)
    last_heard: float = math.nan
    telescopes: dict[str, TelescopeView] = field(default_factory=dict)

    def telescope(self, name: str) -> TelescopeView:
        return self.telescopes.setdefault(name, TelescopeView(self.site, name))


@dataclass(frozen=True)
class Row:
    """One line of the table, already as text (``silent`` marks it for the view)."""

    kind: str  # "site" or "telescope"
    cells: dict[str, str]
    silent: bool


COLUMNS = (
    "site",
    "telescope",
    "state",
    "task",
    "queue",
    "dome / weather",
    "results C/F/A/S",
    "plan",
    "heard",
)


def age(now: float, then: float) -> str:
    return "never" if math.isnan(then) else f"{max(now - then, 0.0):.0f} s ago"


def weather_text(s: SiteView) -> str:
    if s.dome_open is None:
        return "no conditions yet"
    dome = "open" if s.dome_open else "CLOSED"
    return (
        f'{dome}; cloud {s.cloud_fraction:.2f}, seeing {s.seeing_arcsec:.1f}", '
        f"wind {s.wind_m_s:.0f} m/s, RH {s.humidity_percent:.0f}%"
    )


def results_text(counts: Counter | dict[str, int]) -> str:
    return "/".join(str(counts.get(o, 0)) for o in OUTCOMES)


class MonitorState:
    """Every site and telescope heard of (or expected), updated message by message.

    Thread-safe: the ROS callbacks fold messages in while the view reads rows.
    """

    def __init__(
        self, expected: dict[str, tuple[str, ...]] | None = None, silent_after_s: float = 30.0
    ) -> None:
        self.silent_after_s = silent_after_s
        self.sites: dict[str, SiteView] = {}
        self.clock_s = math.nan
        self.plan_stats: str = ""
        self.n_results = 0
        self.lock = threading.Lock()
        for site, telescopes in (expected or {}).items():
            view = self.site(site)
            for t in telescopes:
                view.telescope(t)

    def site(self, name: str) -> SiteView:
        return self.sites.setdefault(name, SiteView(name))

    def _heard(self, site: str, now: float, telescope: str | None = None) -> SiteView:
        view = self.site(site)
        view.last_heard = now
        if telescope is not None:
            view.telescope(telescope).last_heard = now
        return view

    # -- messages ---------------------------------------------------------------------------

    def on_status(self, msg, now: float) -> None:
        with self.lock:
            t = self._heard(msg.site, now, msg.telescope).telescope(msg.telescope)
            t.state = name_of(STATES, int(msg.state))
            t.task_id, t.reason = msg.current_task_id, msg.reason
            t.executing_revision = int(msg.queue_revision)
            sequence = int(msg.sequence)
            if t.sequence and sequence > t.sequence + 1:  # lower: the driver restarted
                t.lost += sequence - t.sequence - 1
            t.sequence = sequence

    def on_queue(self, msg, now: float) -> None:
        with self.lock:
            t = self._heard(msg.site, now, msg.telescope).telescope(msg.telescope)
            t.queue_revision = int(msg.revision)
            t.queue_plan_id = msg.plan_id
            t.queue_task_ids = tuple(task.task_id for task in msg.tasks)

    def on_result(self, msg, now: float) -> None:
        """A telescope's own result topic; ``/observation_results`` repeats it, ignore that."""
        with self.lock:
            t = self._heard(msg.site, now, msg.telescope).telescope(msg.telescope)
            t.results[name_of(OUTCOMES, int(msg.outcome))] += 1
            self.n_results += 1

    def on_conditions(self, msg, now: float) -> None:
        with self.lock:
            s = self._heard(msg.site, now)
            s.dome_open = bool(msg.dome_open)
            s.cloud_fraction, s.seeing_arcsec = float(msg.cloud_fraction), float(msg.seeing_arcsec)
            s.wind_m_s, s.humidity_percent = float(msg.wind_speed_m_s), float(msg.humidity_percent)

    def on_site_plan(self, msg, now: float) -> None:
        """A site plan comes from the global scheduler: it says nothing about the site's health."""
        with self.lock:
            s = self.site(msg.site)
            s.plan_id, s.plan_blocks, s.plan_heard = msg.plan_id, len(msg.blocks), now

    def on_site_report(self, msg, now: float) -> None:
        with self.lock:
            s = self._heard(msg.site, now)
            s.report = {
                "COMPLETED": int(msg.n_completed),
                "FAILED": int(msg.n_failed),
                "ABORTED": int(msg.n_aborted),
                "SKIPPED": int(msg.n_skipped),
            }

    def on_plan_statistics(self, msg, now: float) -> None:
        with self.lock:
            self.plan_stats = (
                f"{msg.plan_id}: {msg.n_assigned} blocks, "
                f"{name_of(SOLVE_STATUS, int(msg.status))}, gap {msg.gap:.1e}, "
                f"solve {msg.solve_s:.2f} s"
            )

    def on_clock(self, msg, now: float) -> None:
        with self.lock:
            self.clock_s = seconds(msg.clock)

    # -- the table ------------------------------------------------------------------------------

    def silent(self, then: float, now: float) -> bool:
        return math.isnan(then) or now - then > self.silent_after_s

    def rows(self, now: float) -> list[Row]:
        with self.lock:
            out = []
            for name in sorted(self.sites):
                s = self.sites[name]
                if s.report:  # the site scheduler's own count for its plan, latched
                    results = results_text(s.report) + " (site report)"
                else:
                    heard = Counter()
                    for t in s.telescopes.values():
                        heard.update(t.results)
                    results = results_text(heard)
                plan = (
                    f"{s.plan_id} ({s.plan_blocks} blocks, {age(now, s.plan_heard)})"
                    if s.plan_id
                    else "no plan yet"
                )
                silent = self.silent(s.last_heard, now)
                out.append(
                    Row(
                        "site",
                        {
                            "site": name,
                            "telescope": "",
                            "state": "SILENT" if silent else "",
                            "task": "",
                            "queue": "",
                            "dome / weather": weather_text(s),
                            "results C/F/A/S": results,
                            "plan": plan,
                            "heard": age(now, s.last_heard),
                        },
                        silent,
                    )
                )
                for tname in sorted(s.telescopes):
                    t = s.telescopes[tname]
                    queue = (
                        f"{t.queue_position} rev {t.executing_revision}/{t.queue_revision}"
                        if t.queue_revision or t.executing_revision
                        else "no queue yet"
                    )
                    state = t.state + (f" ({t.reason})" if t.reason else "")
                    t_silent = self.silent(t.last_heard, now)
                    if t_silent:
                        state = "SILENT" if math.isnan(t.last_heard) else f"SILENT, was {state}"
                    out.append(
                        Row(
                            "telescope",
                            {
                                "site": name,
                                "telescope": tname,
                                "state": state,
                                "task": t.task_id or "-",
                                "queue": queue,
                                "dome / weather": "",
                                "results C/F/A/S": results_text(t.results),
                                "plan": t.queue_plan_id,
                                "heard": age(now, t.last_heard)
                                + (f", {t.lost} statuses lost" if t.lost else ""),
                            },
                            t_silent,
                        )
                    )
            return out

    def headline(self, now: float) -> str:
        with self.lock:
            clock = "no /clock" if math.isnan(self.clock_s) else "sim time " + _utc(self.clock_s)
            n_silent = sum(self.silent(s.last_heard, now) for s in self.sites.values())
            return (
                f"{len(self.sites)} sites, {n_silent} silent; {clock}; "
                f"{self.n_results} results; last plan: {self.plan_stats or 'none yet'}"
            )


def _utc(t: float) -> str:
    return time.strftime("%Y-%m-%d %H:%M:%S UTC", time.gmtime(t))
