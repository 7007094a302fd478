"""One site through one horizon, offline: execute queues, react to faults and the dome.

An event loop over the moments that change the site (a telescope fails or returns, the dome
closes or opens): before each event every telescope runs the tasks that start before it; the
event then goes through the same reassignment functions the site-scheduler node calls, and the
changed queues go to the telescopes as the node's new revisions go to the drivers. Nothing is
known before its instant: a fault is met when it begins, as the node meets the FAULT status.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..model import Fault, ObservationRecord, ObservationTask
from ..sky.photometry import DEFAULT_QUALITY, QualityConfig
from ..telescope.execution import Conditions, Mount, SkyLimits
from ..telescope.session import TelescopeSession
from .dispatch import SiteQueues
from .reassign import close_site, reassign, reopen, restore

# Order of simultaneous events: returns before failures, the dome last.
_UP, _DOWN, _OPEN, _CLOSE, _END = range(5)


@dataclass
class SiteRun:
    state: SiteQueues
    records: list[ObservationRecord] = field(default_factory=list)
    missed: list[ObservationTask] = field(default_factory=list)
    mounts: dict[str, Mount] = field(default_factory=dict)


def site_events(state: SiteQueues, faults: Sequence[Fault],
                dome_open: np.ndarray | None) -> list[tuple[float, int, str]]:
    """(time, kind, telescope) of every change during the horizon, in order."""
    h = state.horizon
    events = [(f.start, _DOWN, f.telescope) for f in faults if f.site == state.site.name]
    events += [(f.end, _UP, f.telescope) for f in faults
               if f.site == state.site.name and f.end < h.end]
    if dome_open is not None:
        change = np.flatnonzero(np.diff(dome_open.astype(np.int8), prepend=1))
        events += [(h.start + i * h.slot_s, _OPEN if dome_open[i] else _CLOSE, "")
                   for i in change.tolist()]
    return sorted(e for e in events if h.start <= e[0] < h.end) + [(h.end, _END, "")]


def run_site(state: SiteQueues, conditions_at: Callable[[float], Conditions], *,
             faults: Sequence[Fault] = (), dome_open: np.ndarray | None = None,
             limits: SkyLimits | None = None,
             quality: QualityConfig = DEFAULT_QUALITY) -> SiteRun:
    """Execute ``state``'s queues through the horizon; ``dome_open[slot]`` is the actual dome.

    Each telescope is one :class:`TelescopeSession` for the whole horizon, carried from event
    to event as the driver node carries it on its clock: a visit still running at an event
    stays in hand (a later fault or closing aborts it), and one the event stops is aborted at
    the event's instant. Every exposure is checked against ``limits`` (see :func:`run_queue`).
    """
    runner = SiteRunner.start(state, conditions_at, faults=faults, dome_open=dome_open,
                              limits=limits, quality=quality)
    runner.advance(math.inf)
    return runner.run


@dataclass(eq=False)
class SiteRunner:
    """:func:`run_site` stopped at any instant, to take a new plan there and go on.

    The offline run steps every site together to the instant a re-plan is due, as the node
    graph's sites stand at the global scheduler's re-plan, then hands each its new queues
    (:meth:`take_plan`, the site-scheduler node's dispatch of a new SitePlan).
    """

    run: SiteRun
    sessions: dict[str, TelescopeSession]
    events: list[tuple[float, int, str]]
    conditions_at: Callable[[float], Conditions]
    done: int = 0  # events handled
    dome_is_open: bool = True

    @classmethod
    def start(cls, state: SiteQueues, conditions_at: Callable[[float], Conditions], *,
              faults: Sequence[Fault] = (), dome_open: np.ndarray | None = None,
              limits: SkyLimits | None = None,
              quality: QualityConfig = DEFAULT_QUALITY) -> SiteRunner:
        """The site at its horizon start, nothing run yet (see :func:`run_site`)."""
        start = Mount(free_at=state.horizon.start)
        run = SiteRun(state, mounts={t.name: replace(start) for t in state.site.telescopes})
        sessions = {t.name: TelescopeSession(state.site, t, tuple(state.queues.get(t.name, ())),
                                             run.mounts[t.name], limits=limits, quality=quality)
                    for t in state.site.telescopes}
        return cls(run, sessions, site_events(state, faults, dome_open), conditions_at)

    def advance(self, until: float) -> None:
        """Handle every event at or before ``until`` (``inf``: through the horizon's end)."""
        run, sessions, conditions_at = self.run, self.sessions, self.conditions_at
        while self.done < len(self.events) and self.events[self.done][0] <= until:
            t, kind, who = self.events[self.done]
            self.done += 1
            for name, session in sessions.items():
                if name not in run.state.available:
                    continue
                # the last event decides what is begun at once, as the driver's clock runs on
                run.records += session.records(session.advance(t, conditions_at,
                                                               wait=kind != _END))
                if kind == _CLOSE or (kind == _DOWN and who == name):
                    reason = "dome closed" if kind == _CLOSE else f"telescope {name} fault"
                    run.records += _some(session.abort(t, reason, conditions_at))
            if kind == _DOWN and who in run.state.available:
                change = reassign(run.state, who, t)
                run.state, run.missed = change.queues, run.missed + change.missed
            elif kind == _UP and who not in run.state.available:
                run.state = restore(run.state, who, t)
                mount = sessions[who].mount  # back in service from t, as the driver at set IDLE
                mount.free_at = max(mount.free_at, t)
            elif kind == _CLOSE:
                self.dome_is_open = False
                change = close_site(run.state, t)
                run.state, run.missed = change.queues, run.missed + change.missed
            elif kind == _OPEN:
                self.dome_is_open = True
                run.state = reopen(run.state, t)
            self.hand_queues(t)

    def stop_at(self, t: float) -> None:
        """Every event up to ``t``, and the telescopes' visits carried to ``t``.

        Where the node graph's sim clock holds for a re-plan: what ended by ``t`` has its
        record (the re-plan's history), a visit begun before ``t`` is in hand.
        """
        self.advance(t)
        run = self.run
        for name, session in self.sessions.items():
            if name in run.state.available:
                run.records += session.records(session.advance(t, self.conditions_at))

    def take_plan(self, state: SiteQueues, t: float) -> None:
        """Go on from ``t`` (:meth:`stop_at` there) with ``state``, a new plan's dispatch.

        As the node: a closed dome closes the new queues at once, and each queue that changed
        reaches its telescope from ``t``.
        """
        run = self.run
        run.state = state
        if not self.dome_is_open:
            change = close_site(state, state.horizon.start)
            run.state, run.missed = change.queues, run.missed + change.missed
        self.hand_queues(t)

    def reported(self) -> list[tuple[float, tuple[str, ...]]]:
        """What the site's reports say it has in service (:func:`site_reports`)."""
        return site_reports(self.run.state, self.events)

    def hand_queues(self, t: float) -> None:
        for name, session in self.sessions.items():
            self.run.records += _some(_new_queue(session, self.run.state, name, t,
                                                 self.conditions_at))


def site_reports(state: SiteQueues,
                 events: Sequence[tuple[float, int, str]]) -> list[tuple[float, tuple[str, ...]]]:
    """(time, telescopes) a SiteReport names in service at the start and after each event.

    The telescopes not out with a fault while the dome is open, none while it is closed: what
    the site-scheduler node's reports carry (``telescopes_available``), from the same events.
    """
    h, names = state.horizon, [t.name for t in state.site.telescopes]
    down: set[str] = set()
    dome = True
    out = [(h.start, tuple(names))]
    for t, kind, who in events:
        if kind == _END:
            break
        if kind in (_DOWN, _UP):
            down = down | {who} if kind == _DOWN else down - {who}
        else:
            dome = kind == _OPEN
        out.append((t, tuple(n for n in names if dome and n not in down)))
    return out


def _some(record: ObservationRecord | None) -> list[ObservationRecord]:
    return [] if record is None else [record]


def _new_queue(session: TelescopeSession, state: SiteQueues, name: str, t: float,
               conditions_at: Callable[[float], Conditions]) -> ObservationRecord | None:
    """Hand ``name``'s queue to its session if it changed, as a new revision reaches a driver.

    :meth:`TelescopeSession.take_queue` decides what the visit in hand does: the driver's rule.
    """
    tasks = tuple(state.queues.get(name, ()))
    if tasks == tuple(session.tasks):
        return None
    return session.take_queue(tasks, t, conditions_at)
