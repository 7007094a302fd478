"""What a (simulated) telescope does with its tasks: slew, expose, read out, judge quality.

The offline simulator and the mock ROS telescope driver both step a
:class:`~.session.TelescopeSession` over these functions, so a night run through the node
graph reproduces the offline schedule exactly: every time in a record is
derived from the task window, the slew model and the seeded conditions, never from when a
process happened to wake up. Timing is sequential (each slew starts where the last visit
ended); quality is judged in one vectorized batch.

Before a visit exposes, every predictable constraint (sun, altitude/airmass, moon separation,
moon phase and position: :class:`SkyLimits`) is checked over each exposure's own interval,
at its start, its end and every <= 60 s between, with thresholds tightened by the
interpolation margin of :mod:`..sky.constraints`, so no instant of a recorded exposure breaks
one. A visit keeps its leading exposures that pass (shortened, with the reason), or is
SKIPPED with the reason when the first one fails. The weather is the dome's part: a closed dome
skips the visit, a closing one aborts it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..model import Mode, ObservationRecord, ObservationTask, Outcome, Site, Telescope
from ..sky.astro import altaz_deg
from ..sky.constraints import Limits, sample_sky
from ..sky.ephemeris import moon_state
from ..sky.photometry import DEFAULT_QUALITY, QualityConfig, assess
from ..sky.sphere import angular_separation_deg
from ..sky.visibility import VisibilityConfig
from .slew import slew_time_s

Pointing = tuple[float, float]
UNKNOWN_POINTING: Pointing = (float("nan"), float("nan"))


@dataclass(frozen=True)
class Conditions:
    """The sky a telescope meets at one moment (a SiteConditions message, or a weather trace)."""

    dome_open: bool = True
    cloud_fraction: float = 0.0
    seeing_arcsec: float = 1.0


#: Longest gap between the instants an exposure is checked at.
MAX_CHECK_STEP_S = 60.0


@dataclass(frozen=True)
class SkyLimits:
    """The predictable constraints a telescope at ``site`` checks before it exposes.

    A follow-up (ToO) task is checked against ``follow_up`` (the relaxed limits it was planned
    under: ``RunConfig.sky_limits`` gives both), any other against ``config``; without
    ``follow_up`` every task meets ``config``.
    """

    site: Site
    config: VisibilityConfig
    follow_up: VisibilityConfig | None = None

    def of(self, task: ObservationTask) -> VisibilityConfig:
        """The limits ``task`` is held to."""
        if task.mode == Mode.FOLLOW_UP and self.follow_up is not None:
            return self.follow_up
        return self.config

    def exposures(self, task: ObservationTask, start: float, n: int,
                  cycle_s: float) -> tuple[int, str]:
        """How many of ``n`` exposure cycles from ``start`` pass, in order; why the next fails.

        Each cycle (exposure and readout: the record's interval) is sampled at its edges and
        every <= :data:`MAX_CHECK_STEP_S` between; the thresholds carry the margin for that
        spacing, so a passing cycle passes at every instant.
        """
        steps = max(1, math.ceil(cycle_s / MAX_CHECK_STEP_S))
        spacing = cycle_s / steps
        t = start + spacing * np.arange(n * steps + 1)
        sky = sample_sky(self.site, task.ra_deg, task.dec_deg, t)
        config = self.of(task)
        broken = sky.broken(Limits.of(config, spacing))
        bad = np.flatnonzero(broken)
        if bad.size == 0:
            return n, ""
        first = int(bad[0])
        return max(0, (first - 1) // steps), sky.describe(first, int(broken[first]), config)


@dataclass(frozen=True)
class Visit:
    """The timing of one task as executed: slew, then whole exposures until the window ends.

    ``cut`` says why fewer exposures were taken than the window holds (a constraint fails).
    """

    slew_s: float
    start: float
    end: float
    n_exposures: int
    cut: str = ""


def plan_visit(task: ObservationTask, telescope: Telescope, pointing: Pointing,
               *, now: float | None = None, limits: SkyLimits | None = None) -> Visit:
    """Slew from ``pointing`` at the later of the task start and ``now``, then expose.

    With ``limits`` only the leading exposures within every constraint are taken.
    """
    begin = task.start if now is None else max(task.start, now)
    distance = float(angular_separation_deg(pointing[0], pointing[1], task.ra_deg, task.dec_deg))
    slew = 0.0 if np.isnan(distance) else float(slew_time_s(telescope, distance))
    cycle = task.exposure_s + telescope.readout_s
    start = begin + slew
    n = int(max(0.0, task.end - start) // cycle)
    cut = ""
    if limits is not None and n > 0:
        fit = n
        n, why = limits.exposures(task, start, n, cycle)
        cut = "" if n == fit else (f"{why}: {n} of {fit} exposures" if n else why)
    return Visit(slew, start, start + n * cycle, n, cut)


def judge(site: Site, telescope: Telescope, tasks: Sequence[ObservationTask],
          visits: Sequence[Visit], conditions: Sequence[Conditions], *,
          quality: QualityConfig = DEFAULT_QUALITY) -> list[ObservationRecord]:
    """Outcome and quality of executed visits, one batch of sky geometry for all of them."""
    if not tasks:
        return []
    ra = np.array([t.ra_deg for t in tasks])
    dec = np.array([t.dec_deg for t in tasks])
    mid = np.array([0.5 * (v.start + v.end) for v in visits])
    alt, _ = altaz_deg(site, ra, dec, mid)
    moon_ra, moon_dec, moon_alt, illum = moon_state(site, mid)
    q = assess(alt, moon_alt, angular_separation_deg(ra, dec, moon_ra, moon_dec), illum,
               np.array([c.seeing_arcsec for c in conditions]),
               np.array([t.filter for t in tasks]), np.array([t.exposure_s for t in tasks]),
               np.array([c.cloud_fraction for c in conditions]), config=quality)
    records = []
    for i, (task, visit, cond) in enumerate(zip(tasks, visits, conditions, strict=True)):
        base = (task.task_id, task.block_id, task.field_id, site.name, telescope.name,
                visit.start, visit.end)
        if not cond.dome_open:
            records.append(ObservationRecord(*base, Outcome.SKIPPED, reason="dome closed"))
        elif visit.n_exposures < 1:
            records.append(ObservationRecord(
                *base, Outcome.SKIPPED, reason=visit.cut or "window too short for one exposure"))
        else:
            records.append(ObservationRecord(
                *base, Outcome.COMPLETED, airmass=float(q.airmass[i]),
                seeing_arcsec=float(q.seeing_arcsec[i]),
                sky_mag_arcsec2=float(q.sky_mag_arcsec2[i]), m5=float(q.m5[i]),
                quality_ok=bool(q.ok[i]), reason=visit.cut))
    return records


@dataclass
class Mount:
    """A telescope's state carried from visit to visit: where it points, when it is free."""

    pointing: Pointing = UNKNOWN_POINTING
    free_at: float = -np.inf


def next_visit(tasks: Sequence[ObservationTask], telescope: Telescope, mount: Mount,
               done: set[str], *,
               limits: SkyLimits | None = None) -> tuple[ObservationTask, Visit] | None:
    """What the telescope does next: its next planned task, or a reserve in the idle time.

    A reserve (queue order = rank) runs only if its window is open and at least one exposure
    fits (within ``limits``) before the next planned task starts; it then exposes until that
    start at the latest.
    """
    planned = [t for t in tasks if not t.reserve and t.task_id not in done]
    upcoming = min(planned, key=lambda t: (t.start, t.task_id), default=None)
    idle_until = np.inf if upcoming is None else upcoming.start
    for reserve in (t for t in tasks if t.reserve and t.task_id not in done):
        begin = max(reserve.start, mount.free_at)
        cut = replace(reserve, end=min(reserve.end, idle_until))
        if begin < cut.end:
            visit = plan_visit(cut, telescope, mount.pointing, now=begin, limits=limits)
            if visit.n_exposures > 0:
                return cut, visit
    if upcoming is None:
        return None
    return upcoming, plan_visit(upcoming, telescope, mount.pointing, now=mount.free_at,
                                limits=limits)


def aborted(record: ObservationRecord, at: float, reason: str) -> ObservationRecord:
    """``record`` cut off at ``at`` (a fault, the dome closing): ABORTED if it was still running.

    Only a COMPLETED exposure ending after ``at`` is cut; other outcomes stand as judged. One
    cut before its exposure began (in its slew or settle) took no image, so it carries no
    quality: judged at its start, it would carry the sky of an instant the telescope never
    reached -- which a driver may not have heard of yet when it aborts, so its record took
    the default sky where the offline run's had the reported one (issue 11).
    """
    if record.outcome != Outcome.COMPLETED or record.end <= at:
        return record
    if record.start >= at:
        return replace(record, outcome=Outcome.ABORTED, start=at, end=at, airmass=math.nan,
                       seeing_arcsec=math.nan, sky_mag_arcsec2=math.nan, m5=math.nan,
                       quality_ok=False, reason=reason)
    return replace(record, outcome=Outcome.ABORTED, end=at, reason=reason)
