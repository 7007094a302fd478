"""The sampled constraint check is exact: measured curvatures stay inside the bounds the margin
is built on, and every instant of every slot the planning mask passes is within every limit."""

import numpy as np
import pytest

from tasched_ros.core.inputs.fields import field_set
from tasched_ros.core.model import Horizon, Site, Telescope
from tasched_ros.core.sky.constraints import (
    CURVATURE,
    ILLUMINATION_CURVATURE,
    ROTATION_RAD_S,
    Limits,
    margin,
    sample_sky,
)
from tasched_ros.core.sky.visibility import VisibilityConfig, compute_visibility

START = 1774008000.0  # 2026-03-20T12:00Z
SITES = (Site("west155", "W", -155.48, 19.83, 4139.0, (Telescope("t1"),)),
         Site("south31", "S", 149.07, -31.27, 1164.0, (Telescope("t1"),)),
         Site("arctic78", "A", 15.6, 78.2, 500.0, (Telescope("t1"),)))


def second_derivative(f: np.ndarray, h: float) -> np.ndarray:
    return (f[2:] - 2.0 * f[1:-1] + f[:-2]) / h**2


@pytest.mark.parametrize("site", SITES, ids=lambda s: s.name)
def test_measured_curvatures_are_inside_the_bounds(site):
    h = 30.0
    t = START + np.arange(0.0, 2 * 86400.0, h)
    ra, dec = np.array([0.0, 90.0, 200.0, 300.0]), np.array([-60.0, 0.0, 45.0, 85.0])
    sky = sample_sky(site, ra[:, None], dec[:, None], t[None, :])
    n = t.size
    for name in ("sin_field", "cos_moon_sep"):
        curvature = np.abs(second_derivative(getattr(sky, name).reshape(4, n).T, h)).max()
        assert curvature <= CURVATURE, name
    sep_curvature = np.abs(second_derivative(sky.cos_moon_sep.reshape(4, n).T, h)).max()
    assert sep_curvature <= 1.2e-10  # the bound the docstring derives: 2 % of omega^2
    for name in ("sin_sun", "sin_moon"):
        body = getattr(sky, name)[:n]
        assert np.abs(second_derivative(body, h)).max() <= CURVATURE, name
    illum = sky.moon_illumination[:n]
    assert np.abs(second_derivative(illum, h)).max() <= ILLUMINATION_CURVATURE
    assert CURVATURE == pytest.approx(1.25 * ROTATION_RAD_S**2)
    assert margin(150.0) == pytest.approx(1.87e-5, rel=1e-2)


def test_every_instant_of_every_usable_slot_is_within_every_limit():
    horizon = Horizon(START)
    fields = field_set(50)
    config = VisibilityConfig(min_moon_separation_deg=40.0)
    vis = compute_visibility(SITES, fields, horizon, config)
    raw = Limits.of(config)
    offsets = np.arange(0.0, horizon.slot_s + 0.5, 10.0)  # 31 instants per slot, edges included
    edge_cells = 0
    for s, site in enumerate(SITES):
        f, slot = np.nonzero(vis.mask[s])
        # the usable cells next to an unusable one: where a mid-time check goes wrong
        padded = np.pad(vis.mask[s], ((0, 0), (1, 1)))
        edge = ~padded[f, slot] | ~padded[f, slot + 2]
        f, slot = f[edge], slot[edge]
        edge_cells += f.size
        t = horizon.start + slot[:, None] * horizon.slot_s + offsets[None, :]
        sky = sample_sky(site, fields.ra_deg[f][:, None], fields.dec_deg[f][:, None], t)
        assert not sky.broken(raw).any(), site.name
    assert edge_cells > 100  # rising, setting and twilight edges of 2 sites x 50 fields


def test_the_margin_is_what_separates_whole_slots_from_mid_times():
    """A mid-time-only mask passes slots the whole-slot mask refuses; never the reverse."""
    horizon = Horizon(START)
    fields = field_set(50)
    config = VisibilityConfig()
    vis = compute_visibility(SITES, fields, horizon, config)
    raw = Limits.of(config)
    mids = horizon.slot_mids()
    for s, site in enumerate(SITES):
        sky = sample_sky(site, fields.ra_deg[:, None], fields.dec_deg[:, None], mids[None, :])
        mid_ok = (sky.broken(raw) == 0).reshape(len(fields), -1)
        assert not (vis.mask[s] & ~mid_ok).any()
        if site.name != "arctic78":  # no astronomical night at 78 N in late March
            assert (mid_ok & ~vis.mask[s]).sum() > 0
