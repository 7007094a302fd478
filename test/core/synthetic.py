"""Reproducible synthetic visibility for testing and benchmarking the global MILP.

Not astronomy: a site is dark for a contiguous 8-12 h window centred on its local midnight
(longitude-dependent UTC offset), a field rises for a few hours around its transit (set by
RA - longitude) if its declination is reachable from the site's latitude, some fields are never
visible and some sites are fully cloudy. That is the shape of the real masks, at any size, in
well under a second, with no astropy.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from tasched_ros.core.model import FieldCatalog, FieldHistory, Horizon, Site, Telescope, Visibility
from tasched_ros.core.sky.visibility import mean_over_visible

HORIZON_START = 1774008000.0  # 2026-03-20T12:00:00Z, the benchmark default


@dataclass(eq=False)
class Instance:
    sites: tuple[Site, ...]
    fields: FieldCatalog
    visibility: Visibility
    history: FieldHistory


def make_instance(n_sites: int, n_fields: int, *, seed: int = 0, telescopes: int = 2,
                  never_fraction: float = 0.05, cloudy_fraction: float = 0.1,
                  observed_fraction: float = 0.7) -> Instance:
    """Sites spread in longitude, fields uniform on the sphere, a partially observed history."""
    rng = np.random.default_rng(seed)
    horizon = Horizon(start=HORIZON_START)
    lon = (np.linspace(-180.0, 180.0, n_sites, endpoint=False) + rng.uniform(0, 10, n_sites))
    lat = rng.uniform(-35.0, 50.0, n_sites)
    sites = tuple(
        Site(f"s{i:02d}", f"site {i}", float(lon[i]), float(lat[i]), 1000.0,
             tuple(Telescope(f"t{k + 1}") for k in range(telescopes)))
        for i in range(n_sites))
    ids = np.arange(1, n_fields + 1, dtype=np.int64)
    ra = rng.uniform(0.0, 360.0, n_fields)
    dec = np.degrees(np.arcsin(rng.uniform(-1.0, 1.0, n_fields)))
    fields = FieldCatalog(ids, ra, dec, rng.integers(1, 4, n_fields).astype(np.float64))

    t_h = (horizon.slot_mids() - horizon.start) / 3600.0 + 12.0  # UTC hour of day
    def hours_from(centre: np.ndarray) -> np.ndarray:
        return np.abs((t_h - centre[..., None] + 12.0) % 24.0 - 12.0)

    midnight = (-lon / 15.0) % 24.0
    dark = hours_from(midnight) < rng.uniform(4.0, 6.0, n_sites)[:, None]
    dark &= (rng.random(n_sites) >= cloudy_fraction)[:, None]
    transit = (ra[None, :] - lon[:, None]) / 15.0 % 24.0
    reachable = np.abs(dec[None, :] - lat[:, None]) < 60.0
    half_width = 2.0 + 3.0 * np.cos(np.radians(dec[None, :] - lat[:, None])).clip(0.0)
    mask = (hours_from(transit) < half_width[..., None]) & dark[:, None, :]
    mask &= reachable[..., None]
    mask[:, rng.random(n_fields) < never_fraction, :] = False
    # 90 deg at transit, 30 deg where the field leaves its window: the airmass term's input
    altitude = 90.0 - 60.0 * hours_from(transit) / half_width[..., None]
    inv_airmass = mean_over_visible(np.sin(np.radians(altitude)), mask, horizon.slots_per_block)
    visibility = Visibility(horizon, tuple(s.name for s in sites), ids.copy(), mask,
                            inv_airmass, dark)

    observed = rng.random(n_fields) < observed_fraction
    count = np.where(observed, rng.integers(1, 40, n_fields), 0)
    history = FieldHistory(
        ids.copy(), count.astype(np.int64), count * 30.0,
        np.where(observed, horizon.start - rng.uniform(0.5, 20.0, n_fields) * 86400.0, np.nan))
    return Instance(sites, fields, visibility, history)


def hand_instance(mask: np.ndarray, *, telescopes: int = 1, priority: np.ndarray | None = None,
                  history: FieldHistory | None = None) -> Instance:
    """A hand-sized instance from an explicit ``mask[site, field, slot]`` (slots of 5 min)."""
    n_sites, n_fields, n_slots = mask.shape
    horizon = Horizon(start=HORIZON_START, duration_s=n_slots * 300.0)
    sites = tuple(Site(f"s{i}", f"site {i}", 15.0 * i, 0.0, 0.0,
                       tuple(Telescope(f"t{k + 1}") for k in range(telescopes)))
                  for i in range(n_sites))
    ids = np.arange(10, 10 + n_fields, dtype=np.int64)
    fields = FieldCatalog(ids, np.linspace(0, 300, n_fields), np.zeros(n_fields),
                          np.ones(n_fields) if priority is None else priority)
    # every block at the zenith: the airmass term is the same for everyone
    zenith = np.broadcast_to(1.0, (n_sites, n_fields, horizon.n_blocks))
    visibility = Visibility(horizon, tuple(s.name for s in sites), ids.copy(), mask, zenith,
                            mask.any(axis=1))
    return Instance(sites, fields, visibility, FieldHistory.empty(ids) if history is None
                    else history)
