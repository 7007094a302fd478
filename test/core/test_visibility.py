"""Visibility masks against astroplan's constraints and astropy's AltAz (same bundled IERS)."""

import warnings

import astropy.units as u
import numpy as np
import pytest
from astroplan import (
    AltitudeConstraint,
    AtNightConstraint,
    MoonIlluminationConstraint,
    MoonSeparationConstraint,
    Observer,
    moon_illumination,
)
from astropy.coordinates import AltAz, EarthLocation, SkyCoord, get_body, get_sun
from astropy.coordinates.errors import NonRotationTransformationWarning
from astropy.time import Time

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.fields import field_set
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.model import FieldCatalog, Horizon, Site, Telescope
from tasched_ros.core.sky.constraints import Limits
from tasched_ros.core.sky.ephemeris import compute_ephemeris, sample_times
from tasched_ros.core.sky.photometry import QualityConfig, QualityCut, assess
from tasched_ros.core.sky.visibility import (
    VisibilityConfig,
    compute_visibility,
    field_nodes,
    mean_over_visible,
    reachable,
    slot_runs,
)

START = 1774008000.0  # 2026-03-20T12:00Z, crossing UTC midnight
SITES = (Site("west155", "W", -155.48, 19.83, 4139.0, (Telescope("t1"),)),
         Site("east150", "E", 150.0, -31.3, 1164.0, (Telescope("t1"),)),
         Site("north52", "N", 9.81, 52.25, 114.0, (Telescope("t1"),)))
HORIZON = Horizon(START)


def catalog():
    """Shipped fields plus a northern circumpolar and a never-rising (from 52 N) field."""
    base = field_set(50)
    extra = FieldCatalog(np.array([-1, -2]), np.array([120.0, 40.0]), np.array([89.0, -80.0]),
                         np.array([1.0, 1.0]))
    return FieldCatalog(*(np.concatenate([getattr(base, k), getattr(extra, k)])
                          for k in ("ids", "ra_deg", "dec_deg", "priority")))


@pytest.fixture(scope="module")
def fields():
    return catalog()


@pytest.fixture(scope="module")
def ephemeris():
    return compute_ephemeris(SITES, HORIZON)


def observer(site):
    loc = EarthLocation.from_geodetic(site.lon_deg * u.deg, site.lat_deg * u.deg,
                                      site.height_m * u.m)
    return Observer(location=loc, pressure=0 * u.hPa)


def whole_slots(ok):
    """[..., edge/mid sample] -> [..., slot]: a slot counts only if both edges and middle do."""
    return ok[..., 0:-1:2] & ok[..., 1::2] & ok[..., 2::2]


def astroplan_mask(site, fields, constraints):
    """astroplan's verdict on every slot's two edges and middle, all three required."""
    targets = SkyCoord(fields.ra_deg * u.deg, fields.dec_deg * u.deg)
    times = Time(sample_times(HORIZON), format="unix")
    obs = observer(site)
    mask = np.ones((len(fields), times.size), dtype=bool)
    with warnings.catch_warnings():  # astroplan's own ICRS->GCRS separation warns
        warnings.simplefilter("ignore", NonRotationTransformationWarning)
        for c in constraints:
            mask &= np.asarray(c(obs, targets, times=times, grid_times_targets=True), dtype=bool)
    return whole_slots(mask)


def test_inverse_airmass_matches_astropy_and_keeps_circumpolar_and_never_rising(fields,
                                                                               ephemeris):
    vis = compute_visibility(SITES, fields, HORIZON, VisibilityConfig(), ephemeris=ephemeris)
    assert vis.mask.shape == (3, len(fields), HORIZON.n_slots)
    assert vis.inv_airmass.shape == (3, len(fields), HORIZON.n_blocks)
    np.testing.assert_array_equal(vis.field_ids, fields.ids)
    times = Time(HORIZON.slot_mids(), format="unix")
    for s, site in enumerate(SITES):
        frame = AltAz(obstime=times[None, :], location=observer(site).location, pressure=0 * u.hPa)
        ref = SkyCoord(fields.ra_deg[:, None] * u.deg, fields.dec_deg[:, None] * u.deg)
        sin_alt = np.sin(ref.transform_to(frame).alt.rad)
        expected = mean_over_visible(sin_alt, vis.mask[s], HORIZON.slots_per_block)
        assert np.abs(vis.inv_airmass[s] - expected).max() < 5e-6  # 1 arcsec of altitude
    north = SITES.index(SITES[2])
    up = vis.mask[north, -2].reshape(HORIZON.n_blocks, -1).any(axis=1)
    assert up.sum() > 0 and (vis.inv_airmass[north, -2][up] > 0.5).all()  # circumpolar
    assert not vis.mask[north, -1].any() and (vis.inv_airmass[north, -1] == 0).all()


CONFIGS = {
    "default": VisibilityConfig(),
    "airmass": VisibilityConfig(min_altitude_deg=0.0, max_airmass=1.5,
                                min_moon_separation_deg=0.0),
    "moon_up_window": VisibilityConfig(moon_illumination_min=0.0, moon_illumination_max=0.9,
                                       moon_up="up", min_moon_separation_deg=60.0),
    "bright_min": VisibilityConfig(moon_illumination_min=0.001, moon_up="up",
                                   min_altitude_deg=20.0),
}


def astroplan_constraints(cfg):
    out = [AtNightConstraint(max_solar_altitude=cfg.twilight_deg * u.deg),
           AltitudeConstraint(min=cfg.altitude_limit_deg * u.deg)]
    if cfg.min_moon_separation_deg:
        out.append(MoonSeparationConstraint(min=cfg.min_moon_separation_deg * u.deg))
    if cfg.moon_up == "up":
        mx = None if cfg.moon_illumination_max == 1 else cfg.moon_illumination_max
        out.append(MoonIlluminationConstraint(min=cfg.moon_illumination_min, max=mx))
    return out


@pytest.mark.parametrize("name", sorted(CONFIGS))
def test_mask_agrees_with_astroplan(fields, ephemeris, name):
    cfg = CONFIGS[name]
    vis = compute_visibility(SITES, fields, HORIZON, cfg, ephemeris=ephemeris)
    cells = agree = 0
    for s, site in enumerate(SITES):
        ref = astroplan_mask(site, fields, astroplan_constraints(cfg))
        cells += ref.size
        agree += int((ref == vis.mask[s]).sum())
    assert agree / cells >= 0.9999, (name, cells - agree)
    assert 0 < vis.mask.sum() < vis.mask.size  # the test exercises both outcomes


def test_reachable_never_drops_a_field_that_passes_some_sample(ephemeris):
    """The cheap bound against every sample's sin(altitude) by brute force, 800 fields."""
    k = np.arange(800) + 0.5
    lattice = FieldCatalog(np.arange(800), np.degrees(k * np.pi * (3 - np.sqrt(5))) % 360,
                           np.degrees(np.arcsin(k / 400 - 1)), np.ones(800))
    weights, at_nodes = field_nodes(lattice, ephemeris.t_unix)
    slots = np.r_[10:100, 103:104, 150:288]  # three runs, one of a single slot
    samples = np.unique(np.concatenate([2 * slots, 2 * slots + 1, 2 * slots + 2]))
    runs = slot_runs(slots)
    assert [r[:2] for r in runs] == [(10, 90), (103, 1), (150, 138)]
    for s in range(len(SITES)):
        frame = ephemeris.horizon_matrix[s][samples]
        v = np.einsum("tn,fnj->ftj", weights[samples], at_nodes.reshape(800, -1, 3))
        h = np.einsum("tij,ftj->fti", frame, v, optimize=True)
        h[..., 1] += ephemeris.diurab[s]
        best = (h[..., 2] / np.linalg.norm(h, axis=-1)).max(axis=1)
        for limit_deg in (0.0, 30.0, 60.0):
            sin_min = Limits.of(VisibilityConfig(min_altitude_deg=limit_deg), 150.0).sin_alt_min
            reach = reachable(at_nodes, frame[:, 2], weights[samples], runs, 8,
                              sin_min - abs(ephemeris.diurab[s]), 150.0)
            passes = best >= sin_min
            assert reach[passes].all(), (s, limit_deg)
            assert (~passes).sum() > 20 and (reach & ~passes).mean() < 0.03  # and it prunes


def test_no_visible_cell_in_daylight_and_no_warnings(fields):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        vis = compute_visibility(SITES, fields, HORIZON, VisibilityConfig(min_altitude_deg=0.0,
                                                                          min_moon_separation_deg=0))
    times = Time(sample_times(HORIZON), format="unix")
    for s, site in enumerate(SITES):
        frame = AltAz(obstime=times, location=observer(site).location, pressure=0 * u.hPa)
        sun = get_sun(times).transform_to(frame).alt.deg
        peak = np.maximum(np.maximum(sun[0:-1:2], sun[1::2]), sun[2::2])  # per slot
        assert not vis.mask[s][:, peak > -18].any()
        np.testing.assert_array_equal(vis.telescope_time[s], peak <= -18)
        assert vis.mask[s][:, peak < -19].any(axis=0).all()  # every dark slot shows some field


def test_forecast_closes_slots(fields, ephemeris):
    closed = np.ones((3, HORIZON.n_slots), dtype=bool)
    closed[1, 0:60] = False
    cfg = VisibilityConfig()
    vis = compute_visibility(SITES, fields, HORIZON, cfg, forecast_open=closed,
                             ephemeris=ephemeris)
    free = compute_visibility(SITES, fields, HORIZON, cfg, ephemeris=ephemeris)
    assert not vis.mask[1][:, 0:60].any() and not vis.telescope_time[1, 0:60].any()
    assert free.mask[1][:, 0:60].any()
    closed[1, 0:60] = True
    np.testing.assert_array_equal(vis.mask[[0, 2]], free.mask[[0, 2]])
    with pytest.raises(InputError, match="forecast_open"):
        compute_visibility(SITES, fields, HORIZON, cfg, forecast_open=closed[:2])
    with pytest.raises(InputError, match="ephemeris"):
        compute_visibility(SITES[:2], fields, HORIZON, cfg, ephemeris=ephemeris)


def test_moon_down_and_window_semantics(fields, ephemeris):
    down = compute_visibility(SITES, fields, HORIZON, VisibilityConfig(moon_up="down"),
                              ephemeris=ephemeris)
    up = compute_visibility(SITES, fields, HORIZON, VisibilityConfig(moon_up="up"),
                            ephemeris=ephemeris)
    risen = ephemeris.moon_alt_deg >= 0  # [site, edge/mid sample]
    up_all_slot, set_all_slot = whole_slots(risen), whole_slots(~risen)
    assert not down.mask.any(axis=1)[~set_all_slot].any()
    assert not up.mask.any(axis=1)[~up_all_slot].any()
    assert down.mask.any() and up.mask.any()
    illum = ephemeris.moon_illumination
    outside = VisibilityConfig(moon_illumination_min=illum.max() + 0.01)
    assert not compute_visibility(SITES, fields, HORIZON, outside, ephemeris=ephemeris).mask.any()


def test_config_is_validated():
    with pytest.raises(InputError, match="max_airmass"):
        VisibilityConfig(max_airmass=0.5)
    with pytest.raises(InputError, match="moon_illumination_min"):
        VisibilityConfig(moon_illumination_min=0.6, moon_illumination_max=0.5)
    with pytest.raises(InputError, match="sideways"):
        load_section(VisibilityConfig, {"moon_up": "sideways"}, "visibility")
    assert VisibilityConfig(max_airmass=2.0).altitude_limit_deg == pytest.approx(30.0)


def test_the_planners_quality_cut_drops_exactly_the_slots_the_moon_makes_poor(fields):
    """Near full moon (2026-04-02) the planner's mask is the survey mask less the slots whose
    middle fails the quality cut at the median seeing, judged with astropy's geometry (its
    AltAz and moon, astroplan's illumination) and photometry.assess; cells within 0.01 mag of
    the cut may go either way."""
    horizon = Horizon(Time("2026-04-01T12:00:00", scale="utc").unix)
    cut = QualityCut(QualityConfig(), 1.0)
    config = VisibilityConfig(min_altitude_deg=cut.floor_deg)
    ephemeris = compute_ephemeris(SITES, horizon)
    plain = compute_visibility(SITES, fields, horizon, config, ephemeris=ephemeris)
    planned = compute_visibility(SITES, fields, horizon, config, ephemeris=ephemeris,
                                 quality=cut)
    times = Time(horizon.slot_mids(), format="unix")
    dropped = 0
    for s, site in enumerate(SITES):
        frame = AltAz(obstime=times[None, :], location=observer(site).location,
                      pressure=0 * u.hPa)
        target = SkyCoord(fields.ra_deg[:, None] * u.deg,
                          fields.dec_deg[:, None] * u.deg).transform_to(frame)
        moon = get_body("moon", times, location=observer(site).location).transform_to(
            AltAz(obstime=times, location=observer(site).location, pressure=0 * u.hPa))
        sep = target.separation(moon[None, :]).deg
        q = assess(target.alt.deg, np.broadcast_to(moon.alt.deg, sep.shape), sep,
                   np.broadcast_to(moon_illumination(times), sep.shape), 1.0)
        near = np.abs(q.m5 - cut.threshold_m5) < 0.01
        expected = plain.mask[s] & q.ok
        assert (planned.mask[s] == expected)[~near].all(), site.name
        assert not (planned.mask[s] & ~plain.mask[s]).any()
        dropped += int((plain.mask[s] & ~planned.mask[s]).sum())
    assert dropped > 50  # the moon did make slots poor
    np.testing.assert_array_equal(planned.telescope_time, plain.telescope_time)
