"""astroplan's own schedulers on a run's inputs: what an astronomer would try first.

astroplan schedules one telescope at one site, so each site is scheduled on its own and the
sites' schedules are merged; a site's telescopes are scheduled one after another, each given the
fields the earlier ones left (an astroplan ``ObservingBlock`` is scheduled at most once). Every
field is one ``ObservingBlock`` of one exposure cycle (``quality.exposure_s`` plus the camera's
readout, the span our records cover per exposure) with the field's priority (astroplan schedules
the *lowest* number first, so it gets ``max - priority``), under the run's constraints in
astroplan's terms: ``AltitudeConstraint(min_altitude_deg)``, ``AtNightConstraint`` at
``twilight_deg`` (astronomical at -18) and ``MoonSeparationConstraint(min_moon_separation_deg)``.
The ``Transitioner`` slews at the telescope's rate. Each ``Schedule`` spans one night of the
site inside the horizon (a run of dark slots of our visibility). Each scheduled block becomes an
:class:`ObservationRecord` judged by the project's quality model (:func:`judge`), so airmass and
m5 come from the same functions as ours. The moon-phase window (``moon_illumination_*``,
``moon_up``) has no astroplan constraint here and is refused rather than silently ignored.
"""

from __future__ import annotations

import time
import warnings
from dataclasses import dataclass

import numpy as np

from ..core.config import RunConfig
from ..core.errors import InputError
from ..core.model import (
    FieldCatalog,
    Horizon,
    ObservationRecord,
    ObservationTask,
    Site,
)
from ..core.sky.visibility import VisibilityConfig
from ..core.telescope.execution import Conditions, Visit, judge

SCHEDULERS = ("priority", "sequential")


@dataclass(frozen=True)
class AstroplanNight:
    """One site's merged astroplan schedule over one horizon, and what it cost."""

    records: list[ObservationRecord]
    wall_s: float
    n_unscheduled: int


def check_supported(config: VisibilityConfig) -> None:
    """Refuse constraints astroplan is not given here: it gets the same ones as ours or none."""
    if (config.moon_illumination_min, config.moon_illumination_max,
            config.moon_up) != (0.0, 1.0, "any") or config.max_airmass \
            or config.astroplan_constraints:
        raise InputError("the astroplan baseline maps altitude, twilight and moon separation "
                         "only; leave the moon-phase window, max_airmass and "
                         "astroplan_constraints at their defaults",
                         source="visibility", value=str(config))


def schedule_site(kind: str, site: Site, fields: FieldCatalog, night: tuple[float, float],
                  config: RunConfig, *, time_resolution_s: float = 20.0) -> AstroplanNight:
    """One ``night`` (start, end) of every telescope of ``site``, by astroplan's ``kind``."""
    import astropy.units as u
    from astroplan import (
        AltitudeConstraint,
        AtNightConstraint,
        FixedTarget,
        MoonSeparationConstraint,
        Observer,
        ObservingBlock,
        PriorityScheduler,
        Schedule,
        SequentialScheduler,
        Transitioner,
    )
    from astropy.coordinates import EarthLocation, SkyCoord
    from astropy.time import Time

    if kind not in SCHEDULERS:
        raise InputError(f"unknown astroplan scheduler; known: {', '.join(SCHEDULERS)}",
                         source="scheduler", value=kind)
    vis = config.visibility
    check_supported(vis)
    started = time.perf_counter()
    observer = Observer(location=EarthLocation.from_geodetic(
        site.lon_deg * u.deg, site.lat_deg * u.deg, site.height_m * u.m), name=site.name)
    coords = SkyCoord(fields.ra_deg * u.deg, fields.dec_deg * u.deg)
    top = float(np.max(fields.priority, initial=0.0))
    index = {str(int(f)): i for i, f in enumerate(fields.ids.tolist())}
    constraints = [AltitudeConstraint(min=vis.min_altitude_deg * u.deg),
                   AtNightConstraint(max_solar_altitude=vis.twilight_deg * u.deg)]
    if vis.min_moon_separation_deg > 0:
        constraints.append(MoonSeparationConstraint(min=vis.min_moon_separation_deg * u.deg))
    chosen = {"priority": PriorityScheduler, "sequential": SequentialScheduler}[kind]
    left = list(range(len(fields)))
    records: list[ObservationRecord] = []
    for telescope in site.telescopes:
        cycle = config.quality.exposure_s + telescope.readout_s
        blocks = [ObservingBlock(FixedTarget(coords[i], name=str(int(fields.ids[i]))),
                                 cycle * u.s, top - float(fields.priority[i]),
                                 name=str(int(fields.ids[i]))) for i in left]
        scheduler = chosen(constraints=list(constraints), observer=observer,
                           transitioner=Transitioner(
                               slew_rate=telescope.slew_rate_deg_s * u.deg / u.s),
                           time_resolution=time_resolution_s * u.s)
        schedule = Schedule(Time(night[0], format="unix"), Time(night[1], format="unix"))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # astroplan warns per target off the IERS table
            scheduler(blocks, schedule)
        done = [b for b in schedule.observing_blocks]
        tasks = [_task(kind, site, telescope.name, fields, index[b.name], b, config, n)
                 for n, b in enumerate(done)]
        visits = [Visit(0.0, t.start, t.end, 1) for t in tasks]
        clear = Conditions(True, 0.0, config.weather.seeing_median_arcsec)
        records += judge(site, telescope, tasks, visits, [clear] * len(tasks),
                         quality=config.quality)
        taken = {index[b.name] for b in done}
        left = [i for i in left if i not in taken]
    return AstroplanNight(records, time.perf_counter() - started, len(left))


def _task(kind: str, site: Site, telescope: str, fields: FieldCatalog, i: int, block,
          config: RunConfig, n: int) -> ObservationTask:
    field_id = int(fields.ids[i])
    start = float(block.start_time.unix)
    task_id = f"astroplan-{kind}/{site.name}/{telescope}/{start:.0f}/{n}"
    return ObservationTask(task_id, task_id, field_id, float(fields.ra_deg[i]),
                           float(fields.dec_deg[i]), site.name, telescope, start,
                           float(block.end_time.unix), filter=config.quality.filter,
                           exposure_s=config.quality.exposure_s,
                           priority=float(fields.priority[i]))


def dark_runs(telescope_time: np.ndarray, horizon: Horizon) -> list[tuple[float, float]]:
    """(start, end) of each run of consecutive dark slots of one site: its nights in ``horizon``.

    A 24 h horizon from 12:00 UTC holds the end of one night and the start of the next at most
    sites; each is its own astroplan ``Schedule``, as an astronomer schedules a night.
    """
    dark = np.flatnonzero(telescope_time)
    if dark.size == 0:
        return []
    cuts = np.flatnonzero(np.diff(dark) > 1)
    firsts = np.concatenate([[dark[0]], dark[cuts + 1]])
    lasts = np.concatenate([dark[cuts], [dark[-1]]])
    return [(horizon.start + a * horizon.slot_s, horizon.start + (b + 1) * horizon.slot_s)
            for a, b in zip(firsts.tolist(), lasts.tolist(), strict=True)]
