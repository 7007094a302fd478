"""astroplan constraint classes in the run config: the core's own fold into its exact limits,
any other is astroplan's verdict on the slot grid, a bad entry is refused by name."""

import datetime
import json

import astropy.units as u
import numpy as np
import pytest
from astroplan import Constraint, LocalTimeConstraint, Observer
from astroplan.constraints import is_event_observable
from astropy.coordinates import EarthLocation, SkyCoord
from astropy.time import Time

from tasched_ros.core.config import load_run_config
from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.fields import field_set
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.model import Horizon, Site, Telescope
from tasched_ros.core.sky.constraints import Limits
from tasched_ros.core.sky.ephemeris import compute_ephemeris, sample_times
from tasched_ros.core.sky.visibility import VisibilityConfig, compute_visibility
from tasched_ros.experiments.astroplan_baseline import check_supported

HORIZON = Horizon(1774008000.0)  # 2026-03-20T12:00Z
SITES = (Site("west155", "W", -155.48, 19.83, 4139.0, (Telescope("t1"),)),
         Site("east150", "E", 150.0, -31.3, 1164.0, (Telescope("t1"),)))


class DecBand(Constraint):
    """A user's own constraint: the field's declination inside [lo, hi] degrees."""

    def __init__(self, lo, hi):
        self.lo, self.hi = lo, hi

    def compute_constraint(self, times, observer, targets):
        dec = targets.dec.deg
        return (dec >= self.lo) & (dec <= self.hi)


def config(*entries) -> VisibilityConfig:
    return load_section(VisibilityConfig, {"astroplan_constraints": list(entries)}, "test")


def whole_slots(ok):
    return ok[..., 0:-1:2] & ok[..., 1::2] & ok[..., 2::2]


@pytest.fixture(scope="module")
def fields():
    return field_set(50)


@pytest.fixture(scope="module")
def ephemeris():
    return compute_ephemeris(SITES, HORIZON)


@pytest.fixture(scope="module")
def plain(fields, ephemeris):
    return compute_visibility(SITES, fields, HORIZON, VisibilityConfig(), ephemeris=ephemeris)


def visibility(fields, ephemeris, cfg):
    return compute_visibility(SITES, fields, HORIZON, cfg, ephemeris=ephemeris)


def test_an_altitude_entry_is_the_min_altitude_setting(fields, ephemeris):
    entry = config({"class": "AltitudeConstraint", "min": 45})
    setting = VisibilityConfig(min_altitude_deg=45.0)
    assert entry.resolved.astroplan_constraints == () and entry.resolved.min_altitude_deg == 45
    got = visibility(fields, ephemeris, entry)
    np.testing.assert_array_equal(got.mask, visibility(fields, ephemeris, setting).mask)
    assert Limits.of(entry, 150.0) == Limits.of(setting, 150.0)  # execution and audit hold it


def test_fast_path_entries_fold_into_the_stricter_limit():
    cfg = config({"class": "AirmassConstraint", "max": 2.0},
                 {"class": "AtNightConstraint", "max_solar_altitude": -12},
                 {"class": "MoonSeparationConstraint", "min": 40},
                 {"class": "MoonIlluminationConstraint", "min": 0.2, "max": 0.8},
                 {"class": "AltitudeConstraint", "min": 20})  # looser than the 30 set: no change
    r = cfg.resolved
    assert r.astroplan_constraints == ()
    assert (r.max_airmass, r.twilight_deg, r.min_moon_separation_deg) == (2.0, -18.0, 40.0)
    assert (r.moon_illumination_min, r.moon_illumination_max, r.moon_up) == (0.2, 0.8, "up")
    assert r.min_altitude_deg == 30.0


def test_entries_the_core_cannot_express_stay_with_astroplan():
    slow = [{"class": "AltitudeConstraint", "min": 30, "max": 80},
            {"class": "MoonIlluminationConstraint", "max": 0.3},  # "or the moon has set"
            {"class": "AirmassConstraint", "max": 2.0, "min": 1.2},
            {"class": "LocalTimeConstraint", "min": "22:00"},
            {"class": "SunSeparationConstraint", "min": 60}]
    cfg = config(*slow)
    assert [e.name for e in cfg.resolved.astroplan_constraints] == [e["class"] for e in slow]
    down = load_section(VisibilityConfig, {"moon_up": "down", "astroplan_constraints": [
        {"class": "MoonIlluminationConstraint", "min": 0.1}]}, "test")
    assert down.resolved.moon_up == "down" and len(down.resolved.astroplan_constraints) == 1


def test_a_local_time_constraint_is_astroplans_own_verdict_on_the_grid(fields, ephemeris, plain):
    # astroplan 0.10 compares the UTC clock: 08-11 UTC is night at both sites
    cfg = config({"class": "LocalTimeConstraint", "min": "08:00", "max": "11:00"})
    got = visibility(fields, ephemeris, cfg)
    constraint = LocalTimeConstraint(min=datetime.time(8, 0), max=datetime.time(11, 0))
    times = Time(sample_times(HORIZON), format="unix")
    targets = SkyCoord(fields.ra_deg * u.deg, fields.dec_deg * u.deg)
    for s, site in enumerate(SITES):
        observer = Observer(location=EarthLocation.from_geodetic(
            site.lon_deg * u.deg, site.lat_deg * u.deg, site.height_m * u.m))
        met = is_event_observable([constraint], observer, targets, times=times)  # [field, t]
        np.testing.assert_array_equal(got.mask[s], plain.mask[s] & whole_slots(met))
    assert 0 < got.mask.sum() < plain.mask.sum()  # it removes slots and keeps some
    np.testing.assert_array_equal(got.telescope_time, plain.telescope_time)


def test_a_users_own_constraint_class_by_dotted_path(fields, ephemeris, plain):
    cfg = config({"class": "test_astroplan_constraints.DecBand", "lo": -30, "hi": 10})
    got = visibility(fields, ephemeris, cfg)
    band = (fields.dec_deg >= -30) & (fields.dec_deg <= 10)
    np.testing.assert_array_equal(got.mask, plain.mask & band[None, :, None])
    assert band.any() and not band.all()


def test_the_config_round_trips_through_json_and_stays_hashable():
    entries = [{"class": "LocalTimeConstraint", "min": "22:00", "max": "04:00"},
               {"class": "test_astroplan_constraints.DecBand", "lo": -30, "hi": [1, 2]}]
    cfg = load_run_config(None, [f"visibility.astroplan_constraints={json.dumps(entries)}"])
    data = json.loads(json.dumps(cfg.to_dict()))
    assert data["visibility"]["astroplan_constraints"] == [
        {"class": "LocalTimeConstraint", "min": "22:00:00", "max": "04:00:00"},
        {"class": "test_astroplan_constraints.DecBand", "lo": -30, "hi": [1, 2]}]
    again = load_section(VisibilityConfig, data["visibility"], "config.json")
    assert again == cfg.visibility and hash(again) == hash(cfg.visibility)


@pytest.mark.parametrize(("entry", "named"), [
    ({"class": "NoSuchConstraint"}, "unknown constraint class 'NoSuchConstraint'"),
    ({"class": "AltitudeConstraint", "minimum": 3}, "AltitudeConstraint has no argument "
                                                    "'minimum'; it takes min, max"),
    ({"class": "AltitudeConstraint", "min": "high"}, "AltitudeConstraint.min expects degrees"),
    ({"class": "AltitudeConstraint", "min": 30, "boolean_constraint": False}, "scores"),
    ({"class": "AltitudeConstraint", "min": 120}, "AltitudeConstraint(min=120.0) as the core's "
                                                  "limit"),
    ({"class": "MoonSeparationConstraint"}, "MoonSeparationConstraint needs min or max"),
    ({"class": "LocalTimeConstraint"}, "LocalTimeConstraint() refused"),
    ({"class": "LocalTimeConstraint", "min": 1320}, "quote it"),
    ({"class": "TimeConstraint", "min": "soon"}, "TimeConstraint.min expects instant"),
    ({"class": "json.dumps"}, "json.dumps is not an astroplan.Constraint subclass"),
    ({"class": "no_such_module.Thing"}, "No module named 'no_such_module'"),
    ({"class": "test_astroplan_constraints.DecBand", "lo": 1}, "DecBand(lo=1) refused"),
    ({"class": "test_astroplan_constraints.DecBand", "lo": {"a": 1}, "hi": 2}, "DecBand.lo"),
    ("AltitudeConstraint", "expected a mapping {class:"),
])
def test_a_bad_entry_is_refused_naming_it(entry, named):
    with pytest.raises(InputError, match="astroplan_constraints") as err:
        config(entry)
    assert named in str(err.value)


def test_the_astroplan_baseline_refuses_entries_it_would_not_apply():
    with pytest.raises(InputError, match="astroplan_constraints"):
        check_supported(config({"class": "AltitudeConstraint", "min": 45}))
