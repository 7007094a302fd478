"""What a (simulated) telescope does with its tasks: slew, expose, read out, judge quality.

The offline simulator and the mock ROS telescope driver both call these functions, so a night
run through the node graph reproduces the offline schedule exactly: every time in a record is
derived from the task window, the slew model and the seeded conditions, never from when a
process happened to wake up. Timing is sequential (each slew starts where the last visit
ended); quality is judged in one vectorized batch.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, replace

import numpy as np

from ..model import ObservationRecord, ObservationTask, Outcome, Site, Telescope
from ..sky.astro import altaz_deg
from ..sky.ephemeris import moon_state
from ..sky.photometry import DEFAULT_QUALITY, QualityConfig, assess
from ..sky.sphere import angular_separation_deg
from .slew import slew_time_s

Pointing = tuple[float, float]
UNKNOWN_POINTING: Pointing = (float("nan"), float("nan"))


@dataclass(frozen=True)
class Conditions:
    """The sky a telescope meets at one moment (a SiteConditions message, or a weather trace)."""

    dome_open: bool = True
    cloud_fraction: float = 0.0
    seeing_arcsec: float = 1.0


@dataclass(frozen=True)
class Visit:
    """The timing of one task as executed: slew, then whole exposures until the window ends."""

    slew_s: float
    start: float
    end: float
    n_exposures: int


def plan_visit(task: ObservationTask, telescope: Telescope, pointing: Pointing,
               *, now: float | None = None) -> Visit:
    """Slew from ``pointing`` at the later of the task start and ``now``, then expose."""
    begin = task.start if now is None else max(task.start, now)
    distance = float(angular_separation_deg(pointing[0], pointing[1], task.ra_deg, task.dec_deg))
    slew = 0.0 if np.isnan(distance) else float(slew_time_s(telescope, distance))
    cycle = task.exposure_s + telescope.readout_s
    n = int(max(0.0, task.end - begin - slew) // cycle)
    return Visit(slew, begin + slew, begin + slew + n * cycle, n)


def judge(site: Site, telescope: Telescope, tasks: Sequence[ObservationTask],
          visits: Sequence[Visit], conditions: Sequence[Conditions], *,
          min_altitude_deg: float = 0.0,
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
            records.append(ObservationRecord(*base, Outcome.SKIPPED,
                                             reason="window too short for one exposure"))
        elif alt[i] < min_altitude_deg:
            records.append(ObservationRecord(*base, Outcome.FAILED,
                                             reason=f"field at altitude {alt[i]:.1f} deg"))
        else:
            records.append(ObservationRecord(
                *base, Outcome.COMPLETED, airmass=float(q.airmass[i]),
                seeing_arcsec=float(q.seeing_arcsec[i]),
                sky_mag_arcsec2=float(q.sky_mag_arcsec2[i]), m5=float(q.m5[i]),
                quality_ok=bool(q.ok[i])))
    return records


@dataclass
class Mount:
    """A telescope's state carried from visit to visit: where it points, when it is free."""

    pointing: Pointing = UNKNOWN_POINTING
    free_at: float = -np.inf


def next_visit(tasks: Sequence[ObservationTask], telescope: Telescope, mount: Mount,
               done: set[str]) -> tuple[ObservationTask, Visit] | None:
    """What the telescope does next: its next planned task, or a reserve in the idle time.

    A reserve (queue order = rank) runs only if its window is open and at least one exposure
    fits before the next planned task starts; it then exposes until that start at the latest.
    """
    planned = [t for t in tasks if not t.reserve and t.task_id not in done]
    upcoming = min(planned, key=lambda t: (t.start, t.task_id), default=None)
    idle_until = np.inf if upcoming is None else upcoming.start
    for reserve in (t for t in tasks if t.reserve and t.task_id not in done):
        begin = max(reserve.start, mount.free_at)
        cut = replace(reserve, end=min(reserve.end, idle_until))
        if begin < cut.end:
            visit = plan_visit(cut, telescope, mount.pointing, now=begin)
            if visit.n_exposures > 0:
                return cut, visit
    if upcoming is None:
        return None
    return upcoming, plan_visit(upcoming, telescope, mount.pointing, now=mount.free_at)


def run_queue(site: Site, telescope: Telescope, tasks: Sequence[ObservationTask],
              conditions_at: Callable[[float], Conditions], mount: Mount, done: set[str], *,
              until: float = np.inf, abort_at: float | None = None, abort_reason: str = "",
              min_altitude_deg: float = 0.0,
              quality: QualityConfig = DEFAULT_QUALITY) -> list[ObservationRecord]:
    """Execute the queue's visits that begin before ``until``, updating ``mount`` and ``done``.

    ``conditions_at(t)`` gives the :class:`Conditions` at a time. A visit still running at
    ``abort_at`` (a fault, the dome closing) ends there as ABORTED.
    """
    run, visits, conds = [], [], []
    while (step := next_visit(tasks, telescope, mount, done)) is not None:
        task, visit = step
        if visit.start - visit.slew_s >= until:
            break
        cond = conditions_at(visit.start)
        done.add(task.task_id)
        if task.reserve and not cond.dome_open:
            continue  # a spare is not reported as skipped
        run.append(task)
        visits.append(visit)
        conds.append(cond)
        if cond.dome_open and visit.n_exposures > 0:
            mount.pointing = (task.ra_deg, task.dec_deg)
            mount.free_at = visit.end
        else:
            mount.free_at = max(mount.free_at, visit.start)
    records = judge(site, telescope, run, visits, conds, min_altitude_deg=min_altitude_deg,
                    quality=quality)
    if abort_at is None:
        return records
    return [aborted(r, abort_at, abort_reason) for r in records]


def aborted(record: ObservationRecord, at: float, reason: str) -> ObservationRecord:
    """``record`` cut off at ``at`` (a fault, the dome closing): ABORTED if it was still running.

    Only a COMPLETED exposure ending after ``at`` is cut; other outcomes stand as judged.
    """
    if record.outcome != Outcome.COMPLETED or record.end <= at:
        return record
    return replace(record, outcome=Outcome.ABORTED, start=min(record.start, at), end=at,
                   reason=reason)
