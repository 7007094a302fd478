"""Where and when the conformance kit observes: a dark stretch and two fields within all limits.

The kit must give a driver tasks it can really execute, or a conformant driver would skip them
for good reasons. It searches the run's first day, every 15 min from the first horizon start,
for a stretch of ``span_s`` in which two fields near the zenith (a few degrees apart, so the
driver slews between them) pass every predictable constraint the telescope checks before it
exposes (:class:`SkyLimits`: sun, altitude/airmass, moon) for every exposure.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tasched_ros.core.config import RunConfig
from tasched_ros.core.errors import InputError
from tasched_ros.core.model import ObservationTask, Site, Telescope
from tasched_ros.core.sky.sphere import angular_separation_deg
from tasched_ros.core.telescope.execution import SkyLimits

SEARCH_STEP_S = 900.0
#: RA offsets from the local sidereal time and Dec offsets from the latitude tried, degrees.
OFFSETS = ((0.0, 0.0), (8.0, 0.0), (-8.0, 0.0), (0.0, 8.0), (0.0, -8.0), (16.0, 0.0))


@dataclass(frozen=True)
class Scene:
    """The kit's stage: from ``start`` for ``span_s`` both ``fields`` (ra, dec) pass.

    ``below`` (opposite the zenith) is under the horizon: a task on it must be skipped.
    """

    site: Site
    telescope: Telescope
    start: float
    span_s: float
    fields: tuple[tuple[float, float], tuple[float, float]]
    below: tuple[float, float]
    filter: str
    exposure_s: float

    @property
    def cycle_s(self) -> float:
        """One exposure and its readout: the unit a visit fills its window with."""
        return self.exposure_s + self.telescope.readout_s


def local_sidereal_deg(lon_deg: float, t_unix: float) -> float:
    """Mean local sidereal time, degrees (good to a fraction of a degree: enough to aim)."""
    jd = t_unix / 86400.0 + 2440587.5
    return float((280.46061837 + 360.98564736629 * (jd - 2451545.0) + lon_deg) % 360.0)


def find_scene(config: RunConfig, site_name: str, telescope_name: str,
               span_s: float = 6000.0) -> Scene:
    """The first stretch of the run's first day where two near-zenith fields pass every limit."""
    site = next((s for s in config.sites() if s.name == site_name), None)
    if site is None:
        raise InputError("no such site in the config", source="--site", value=site_name)
    tel = next((t for t in site.telescopes if t.name == telescope_name), None)
    if tel is None:
        raise InputError(f"no such telescope at {site_name}", source="--telescope",
                         value=telescope_name)
    limits = SkyLimits(site, config.visibility)
    exposure = float(config.quality.exposure_s)
    cycle = exposure + tel.readout_s
    n = int(span_s // cycle)
    first = config.horizon_at(0).start
    for k in range(int(86400 // SEARCH_STEP_S)):
        start = first + k * SEARCH_STEP_S
        lst = local_sidereal_deg(site.lon_deg, start + span_s / 2)
        good = []
        for d_ra, d_dec in OFFSETS:
            ra = (lst + d_ra) % 360.0
            dec = float(np.clip(site.lat_deg + d_dec, -89.0, 89.0))
            task = ObservationTask("scene", "scene", 0, ra, dec, site.name, tel.name, start,
                                   start + span_s, filter=tel.filters[0], exposure_s=exposure)
            if limits.exposures(task, start, n, cycle)[0] == n:
                good.append((ra, dec))
        pairs = [(a, b) for a in good for b in good
                 if float(angular_separation_deg(a[0], a[1], b[0], b[1])) >= 5.0]
        below = ((lst + 180.0) % 360.0, -site.lat_deg)
        task = ObservationTask("below", "below", 0, *below, site.name, tel.name, start,
                               start + span_s, filter=tel.filters[0], exposure_s=exposure)
        if pairs and limits.exposures(task, start, 1, cycle)[0] == 0:
            return Scene(site, tel, start, span_s, pairs[0], below, tel.filters[0], exposure)
    raise InputError(f"no {span_s:.0f} s stretch of the first day where a field near the "
                     "zenith passes every limit (a polar summer?)", source="--site",
                     value=site_name)
