"""The constraint audit reads the sky at each executed instant, never the planning mask."""

import astropy.units as u
import numpy as np
from astropy.coordinates import AltAz, EarthLocation, SkyCoord, get_sun
from astropy.time import Time

from tasched_ros.core.model import (
    FieldCatalog,
    Horizon,
    ObservationRecord,
    Outcome,
    Site,
    Telescope,
    Visibility,
)
from tasched_ros.core.sky.constraints import Broken, sample_sky
from tasched_ros.core.sky.visibility import VisibilityConfig
from tasched_ros.core.survey import audit
from tasched_ros.core.survey.audit import (
    MAX_STEP_S,
    AuditSky,
    audit_instants,
    count_violations,
    find_violations,
)
from tasched_ros.core.survey.ledger import ObservationTable
from tasched_ros.core.survey.metrics import survey_metrics

SITE = Site("paranal", "Paranal", -70.40, -24.63, 2669.0, (Telescope("t1"), Telescope("t2")))
DAY = 1_773_000_000.0  # 2026-03-08T20:00Z; evening twilight ends near 00:30Z at Paranal
NO_MOON = VisibilityConfig(min_moon_separation_deg=0.0)


def sun_deg(t):
    return np.degrees(np.arcsin(sample_sky(SITE, 0.0, 0.0, t).sin_sun))


def end_of_twilight() -> float:
    """The instant (+-1 s) the sun sinks through -18 deg in the evening after DAY."""
    t = DAY + np.arange(0.0, 8 * 3600.0, 1.0)
    sun = sun_deg(t)
    return float(t[np.flatnonzero((sun[:-1] > -18.0) & (sun[1:] <= -18.0))[0] + 1])


def high_field(t: float) -> tuple[float, float]:
    """An ICRS direction about 80 deg high at ``t`` (meridian, 5 deg south of the zenith)."""
    ra, dec = np.meshgrid(np.arange(0, 360, 1.0), np.arange(-40, -10, 1.0))
    sin_alt = sample_sky(SITE, ra.ravel(), dec.ravel(), t).sin_field
    k = np.argmin(np.abs(sin_alt - np.sin(np.radians(80.0))))
    return float(ra.flat[k]), float(dec.flat[k])


def catalog(*radec) -> FieldCatalog:
    ra, dec = np.array(radec, dtype=float).T
    return FieldCatalog(np.arange(1, len(radec) + 1), ra, dec, np.ones(len(radec)))


def horizon_visibility(horizon: Horizon, fields: FieldCatalog) -> Visibility:
    """A visibility whose mask says *everything* is observable: the audit must not read it."""
    shape = (1, len(fields), horizon.n_slots)
    return Visibility(horizon, (SITE.name,), fields.ids, np.ones(shape, bool),
                      np.full(shape[:2] + (horizon.n_blocks,), 0.5), np.ones(shape[::2], bool))


def record(i, field, start, end, tel="t1", site="paranal", outcome=Outcome.COMPLETED):
    return ObservationRecord(f"k{i}", f"b{i}", field, site, tel, start, end, outcome)


def test_an_exposure_starting_two_minutes_before_the_end_of_twilight_is_caught():
    dark = end_of_twilight()
    start = dark - 120.0
    # The slot grid puts the exposure 20 s into a slot whose middle is already dark: a check
    # at slot mid-times (the old mask) accepts it.
    horizon = Horizon(start - 20.0 - 3600.0 * 6, duration_s=86400.0)
    mids = horizon.slot_mids()
    covered = mids[(mids + 150.0 > start) & (mids - 150.0 < start + 1800.0)]
    assert (sun_deg(covered) <= -18.0).all()
    ra, dec = high_field(dark + 900.0)
    fields = catalog((ra, dec))
    sky = AuditSky((SITE,), fields, NO_MOON)
    table = ObservationTable.from_records([record(0, 1, start, start + 1800.0),
                                           record(1, 1, dark + 1900.0, dark + 3700.0)])
    vis = horizon_visibility(horizon, fields)
    found = find_violations(table, [vis], sky)
    assert found.broken.tolist() == [0] and found.count == 1
    assert found.flags.tolist() == [int(Broken.SUN)] and found.first_at[0] == start
    assert found.why[0].startswith("sun at -17.") and "(twilight -18)" in found.why[0]
    assert "broken: task k0" in found.describe(table)[0]
    metrics = survey_metrics(table, fields.ids, [vis], {"paranal": 2}, sky=sky)
    assert metrics.n_violations == 1
    # the same exposure started 2 minutes *after* twilight passes
    late = ObservationTable.from_records([record(0, 1, dark + 120.0, dark + 1920.0)])
    assert count_violations(late, [vis], sky) == 0


def test_instants_cover_start_end_and_at_most_a_minute_between():
    start, end = np.array([0.0, 100.0, 500.0]), np.array([30.0, 100.0, 761.0])
    row, t = audit_instants(start, end)
    for r in range(3):
        mine = t[row == r]
        assert mine[0] == start[r] and mine[-1] == end[r]
        assert (np.diff(mine) <= MAX_STEP_S).all()
    assert np.bincount(row).tolist() == [2, 2, 6]


def test_timing_rules_and_unknown_names_are_found_too():
    horizon = Horizon(DAY, duration_s=86400.0)
    dark = end_of_twilight()
    ra, dec = high_field(dark + 3600.0)
    fields = catalog((ra, dec))
    sky = AuditSky((SITE,), fields, NO_MOON)
    t0 = dark + 1800.0
    table = ObservationTable.from_records([
        record(0, 1, t0, t0 + 600.0),
        record(1, 1, t0 + 300.0, t0 + 900.0),  # overlaps k0 on t1
        record(2, 1, t0 + 300.0, t0 + 900.0, tel="t2"),  # other telescope: fine
        record(3, 7, t0, t0 + 60.0, tel="t2"),  # field 7 unknown
        record(4, 1, t0, t0 + 60.0, site="nowhere"),
        record(5, 1, horizon.end - 60.0, horizon.end + 60.0, tel="t2"),  # leaves the horizon
        record(6, 1, t0 - 7200.0, t0 - 6000.0, tel="t2", outcome=Outcome.SKIPPED),  # no time
    ])
    found = find_violations(table, [horizon_visibility(horizon, fields)], sky)
    assert found.overlap.tolist() == [1] and found.unknown.tolist() == [3, 4]
    assert found.outside.tolist() == [5]
    assert found.broken.tolist() == [5]  # and it runs into daylight the next day
    assert found.count == 4
    timing_only = find_violations(table, [horizon_visibility(horizon, fields)], None)
    assert timing_only.count == 2 and timing_only.broken.size == 0


def random_exposures(n: int = 40) -> tuple[ObservationTable, FieldCatalog, Visibility]:
    """``n`` exposures of random length around one night, one field and telescope each."""
    rng = np.random.default_rng(5)
    dark = end_of_twilight()
    start = dark + rng.uniform(-3600.0, 10 * 3600.0, n)
    end = start + rng.uniform(60.0, 2400.0, n)
    fields = FieldCatalog(np.arange(1, n + 1), rng.uniform(0, 360, n), rng.uniform(-90, 30, n),
                          np.ones(n))
    table = ObservationTable.from_records(
        [record(i, i + 1, s, e, tel=f"t{i}") for i, (s, e) in enumerate(zip(start, end))])
    return table, fields, horizon_visibility(Horizon(DAY, duration_s=86400.0), fields)


def test_sun_and_altitude_verdicts_agree_with_astropy_on_random_exposures():
    table, fields, vis = random_exposures()
    start, end, n = table.start, table.end, len(table)
    ra, dec = fields.ra_deg, fields.dec_deg
    found = find_violations(table, [vis], AuditSky((SITE,), fields, NO_MOON))
    row, t = audit_instants(start, end)
    loc = EarthLocation.from_geodetic(SITE.lon_deg * u.deg, SITE.lat_deg * u.deg,
                                      SITE.height_m * u.m)
    frame = AltAz(obstime=Time(t, format="unix"), location=loc, pressure=0 * u.hPa)
    sun = get_sun(frame.obstime).transform_to(frame).alt.deg
    alt = SkyCoord(ra[row] * u.deg, dec[row] * u.deg).transform_to(frame).alt.deg
    bad = (sun > -18.0) | (alt < 30.0)
    expected = np.unique(row[bad])
    assert 5 < expected.size < n - 5  # both verdicts occur
    assert found.broken.tolist() == expected.tolist()


def test_a_sky_audits_each_observation_once_and_reads_its_verdict_back(monkeypatch):
    """A run audits all its observations again after every horizon (cumulative metrics): the
    :class:`AuditSky` keeps each one's verdict, and what it reads back is what a fresh one finds.
    """
    table, fields, vis = random_exposures()
    scratch = find_violations(table, [vis], AuditSky((SITE,), fields, NO_MOON))
    sky = AuditSky((SITE,), fields, NO_MOON)
    find_violations(table.select(np.arange(len(table)) < 25), [vis], sky)  # a first horizon
    assert len(sky.verdicts) == 25
    put_on_sky = []
    real = audit._audit_on_sky
    monkeypatch.setattr(audit, "_audit_on_sky",
                        lambda *args: (put_on_sky.extend(args[2]), real(*args))[1])
    found = find_violations(table, [vis], sky)
    assert len(put_on_sky) == 15 and len(sky.verdicts) == 40  # the other 15, once
    assert scratch.broken.size > 5 and len(set(scratch.flags.tolist())) > 1
    for name in ("broken", "flags", "first_at", "why", "outside", "unknown", "overlap"):
        np.testing.assert_equal(getattr(found, name), getattr(scratch, name), err_msg=name)
    put_on_sky.clear()
    assert find_violations(table, [vis], sky).count == scratch.count and not put_on_sky
    # an observation reported again with another end is another exposure on the sky
    table.end[0] += 600.0
    again = find_violations(table, [vis], sky)
    assert len(put_on_sky) == 1 and len(sky.verdicts) == 41
    fresh = find_violations(table, [vis], AuditSky((SITE,), fields, NO_MOON))
    np.testing.assert_equal(again.broken, fresh.broken)
