"""A telescope working through its queue, one decision at a time: the offline run and the node.

:class:`TelescopeSession` is the one stepper of the telescope level. The offline site loop
(:func:`run_queue`) and the ROS driver node both advance it: offline straight through to the
next event, the node on the ROS clock, waiting for each instant of a visit (its start, where
the conditions are read, and its end, where it is judged) to come. Every decision (which task
next, whether it runs under the sky of its start, where the mount points after it, what an
abort leaves) is taken here, so the two runs record the same visits by construction; the clock
only decides when a result becomes known.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..model import ObservationRecord, ObservationTask, Outcome, Site, Telescope
from ..sky.photometry import DEFAULT_QUALITY, QualityConfig
from .execution import Conditions, Mount, SkyLimits, Visit, aborted, judge, next_visit

#: The phases of a visit, in order (the ExecuteObservation feedback names them).
PHASES = ("slew", "settle", "expose", "readout")


@dataclass
class Step:
    """One visit in hand: ``started`` once its slew began, ``condition`` read at its start."""

    task: ObservationTask
    visit: Visit
    started: bool = False
    condition: Conditions | None = None
    #: the mount as it was before this visit began: a visit undone (it began after the instant
    #: a new queue applies from) leaves the mount as if it never ran
    mount_before: Mount | None = None

    @property
    def begin(self) -> float:
        """When the telescope starts to move for it."""
        return self.visit.start - self.visit.slew_s

    @property
    def last_instant(self) -> float:
        """The visit's last moment (in its last slot, not the next one's first)."""
        return max(self.visit.start, self.visit.end - 1e-6)

    @property
    def exposes(self) -> bool:
        """Whether it takes light: the dome was open at its start and an exposure fits."""
        return bool(self.condition and self.condition.dome_open and self.visit.n_exposures > 0)


#: What :meth:`TelescopeSession.advance` tells its listener: ("slew" | "expose" | "done", step).
Listener = Callable[[str, Step], None]


@dataclass
class TelescopeSession:
    """One telescope's queue, mount and done-set, advanced visit by visit."""

    site: Site
    telescope: Telescope
    tasks: Sequence[ObservationTask] = ()
    mount: Mount = field(default_factory=Mount)
    done: set[str] = field(default_factory=set)
    limits: SkyLimits | None = None
    quality: QualityConfig = DEFAULT_QUALITY
    current: Step | None = None

    def advance(self, now: float, conditions_at: Callable[[float], Conditions | None], *,
                wait: bool = True, listener: Listener | None = None) -> list[Step]:
        """Carry the queue to ``now``: begin every visit that begins before it; the finished.

        ``conditions_at(t)`` is the sky at ``t``, or None while it is not known yet (then the
        session waits). With ``wait`` a visit reads the conditions only once ``now`` reached
        its start and finishes only at its end, once the conditions up to its end are known
        (the clock-driven node: a dome closing reported late still aborts it); without, a
        begun visit is decided at once (offline, where the conditions are a known trace).
        """
        finished = []
        while True:
            if self.current is None:
                chosen = next_visit(self.tasks, self.telescope, self.mount, self.done,
                                    limits=self.limits)
                if chosen is None:
                    return finished
                self.current = Step(*chosen)
            step = self.current
            if not step.started:
                if step.begin >= now:
                    return finished
                step.started = True
                step.mount_before = replace(self.mount)
                self.done.add(step.task.task_id)
                if listener and step.visit.slew_s > 0:
                    listener("slew", step)
            if step.condition is None:
                cond = None if wait and now < step.visit.start else conditions_at(step.visit.start)
                if cond is None:
                    return finished
                if not self.meet(step, cond):
                    self.current = None  # a spare is not reported as skipped
                    continue
                if listener and step.exposes:
                    listener("expose", step)
            if wait and (now < step.visit.end or conditions_at(step.last_instant) is None):
                return finished  # a dome closing reported late must still abort it
            self.current = None
            finished.append(step)
            if listener:
                listener("done", step)

    def next_instant(self) -> float | None:
        """When :meth:`advance` next has work: the visit in hand moves, meets the sky or ends.

        A clock-driven driver wakes there, so a result is out at its visit's end (the sim
        clock may hold just past it for a re-plan, which must read it) rather than at a
        periodic tick up to a tick's sim time later. ``None``: nothing in hand.
        """
        step = self.current
        if step is None:
            return None
        if not step.started:
            return step.begin
        return step.visit.start if step.condition is None else step.visit.end

    def meet(self, step: Step, condition: Conditions) -> bool:
        """``step`` meets the sky of its start; False when it is dropped (a spare, dome closed).

        The mount then points at the field and is busy until the visit ends if it exposed;
        otherwise it is free again from the visit's start.
        """
        step.condition = condition
        if step.task.reserve and not condition.dome_open:
            return False
        if step.exposes:
            self.mount.pointing = (step.task.ra_deg, step.task.dec_deg)
            self.mount.free_at = step.visit.end
        else:
            self.mount.free_at = max(self.mount.free_at, step.visit.start)
        return True

    def records(self, steps: Sequence[Step]) -> list[ObservationRecord]:
        """The judged records of finished ``steps`` (one vectorized batch)."""
        return judge(self.site, self.telescope, [s.task for s in steps],
                     [s.visit for s in steps], [s.condition for s in steps],
                     quality=self.quality)

    def abort(self, at: float, reason: str,
              conditions_at: Callable[[float], Conditions]) -> ObservationRecord | None:
        """Stop the visit in hand at ``at``: its ABORTED record if it had begun by then.

        A visit that had not begun at ``at`` never ran (as offline): its task is not done. One
        stopped before it met its sky (mid-slew) meets it now, as the offline run's did when it
        began: the mount points where :meth:`meet` leaves it (at the field, if it would have
        exposed), and a spare under a closed dome leaves no record. The telescope is free from
        ``at`` on: before, it stayed busy until the stopped visit's planned end, and a
        telescope given a new queue (or repaired) idled through the next tasks' windows.
        """
        step, self.current = self.current, None
        if step is None or not step.started:
            return None
        if step.begin >= at:
            self._undo(step)
            return None
        if step.condition is None and not self.meet(step, conditions_at(step.visit.start)):
            return None
        self.mount.free_at = min(self.mount.free_at, at)
        return self.abort_record(step, at, reason, conditions_at)

    def take_queue(self, tasks: Sequence[ObservationTask], at: float,
                   conditions_at: Callable[[float], Conditions],
                   queue: str = "the new queue") -> ObservationRecord | None:
        """A new queue revision that applies from ``at``; the visit in hand's ABORTED record.

        The site built the revision from what had begun by ``at``. A visit begun before it
        carries on if its task is still queued; a spare that is not yields (:meth:`_yield`); any
        other is aborted at ``at``. One begun at or after ``at`` (under the old queue, because
        the revision came late) never ran, as offline, where the queue changes at ``at``
        before anything later begins: it is undone and the next visit is chosen from the new
        queue -- else the telescope would expose a task the site has moved, while the site
        plans other work into that time. ``queue`` names the revision in the abort's reason.
        """
        self.tasks = tuple(tasks)
        step = self.current
        if step is None:
            return None
        if not step.started or step.begin >= at:
            self.current = None
            if step.started:
                self._undo(step)
            return None
        if any(task.task_id == step.task.task_id for task in tasks):
            return None
        if step.task.reserve and self._yield(step, at, queue):
            return None
        return self.abort(at, f"task {step.task.task_id} not in {queue}", conditions_at)

    def _yield(self, step: Step, at: float, queue: str) -> bool:
        """Shorten the spare in hand to its whole exposures before the new queue's work.

        A spare fills idle time and its length is only that idle time's (:func:`next_visit`
        cuts it at the next planned start), so a new queue that gives the telescope work
        re-cuts it there -- at ``at`` at the latest when that work is due already -- instead of
        aborting the exposures it has taken (before, a spare running across a re-plan's
        take-over ended ABORTED). False when no whole exposure fits: it is aborted then. The
        cut depends on the visit's timing only, so the offline run (its visit met at once) and
        the driver (met at its start) shorten it alike.
        """
        visit = step.visit
        planned = [t.start for t in self.tasks if not t.reserve and t.task_id not in self.done]
        until = max(at, min(planned, default=visit.end))
        cycle = step.task.exposure_s + self.telescope.readout_s
        n = min(visit.n_exposures, int((until - visit.start) // cycle))
        if n < 1:
            return False
        if n < visit.n_exposures:
            step.visit = replace(visit, end=visit.start + n * cycle, n_exposures=n,
                                 cut=f"yielded to {queue}: {n} of {visit.n_exposures} exposures")
            if step.condition is not None:  # met: the mount is busy until the visit's end
                self.mount.free_at = step.visit.end
        return True

    def _undo(self, step: Step) -> None:
        """Take back a visit that never ran: its task is not done, the mount as before it."""
        self.done.discard(step.task.task_id)
        if step.mount_before is not None:
            self.mount.pointing = step.mount_before.pointing
            self.mount.free_at = step.mount_before.free_at

    def abort_record(self, step: Step, at: float, reason: str,
                     conditions_at: Callable[[float], Conditions]) -> ObservationRecord:
        """The record of ``step`` stopped at ``at``: ABORTED if it was still exposing."""
        if step.condition is None:
            step.condition = conditions_at(step.visit.start)
        return aborted(self.records([step])[0], at, reason)

    def phase_marks(self, step: Step) -> tuple[float, float, float, float]:
        """The instants ``step`` enters settle, expose and readout, and its end."""
        visit, tel = step.visit, self.telescope
        return (visit.start - tel.settle_s * (visit.slew_s > 0), visit.start,
                visit.end - tel.readout_s * (visit.n_exposures > 0), visit.end)

    def phase_at(self, step: Step, t: float) -> tuple[str, float]:
        """(phase, progress in [0, 1]) of ``step`` at ``t``, from the visit's own timing."""
        visit = step.visit
        phase = PHASES[sum(t >= m for m in self.phase_marks(step)[:3])]
        span = max(visit.end - step.begin, 1e-9)
        return phase, min(1.0, max(0.0, (t - step.begin) / span))


def run_queue(site: Site, telescope: Telescope, tasks: Sequence[ObservationTask],
              conditions_at: Callable[[float], Conditions], mount: Mount, done: set[str], *,
              until: float = np.inf, abort_at: float | None = None, abort_reason: str = "",
              limits: SkyLimits | None = None,
              quality: QualityConfig = DEFAULT_QUALITY) -> list[ObservationRecord]:
    """Execute the queue's visits that begin before ``until``, updating ``mount`` and ``done``.

    ``conditions_at(t)`` gives the :class:`Conditions` at a time. A visit still running at
    ``abort_at`` (a fault, the dome closing) ends there as ABORTED. Every exposure is checked
    against ``limits`` (None: timing only, no sky check).
    """
    session = TelescopeSession(site, telescope, tasks, mount, done, limits, quality)
    records = session.records(session.advance(until, conditions_at, wait=False))
    if abort_at is None:
        return records
    cut = [aborted(r, abort_at, abort_reason) for r in records]
    if any(r.outcome == Outcome.ABORTED for r in cut):  # stopped there: free from then on
        mount.free_at = min(mount.free_at, abort_at)
    return cut
