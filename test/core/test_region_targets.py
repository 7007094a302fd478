"""Region targets in the TargetBook: pointings planned as targets, the region's state follows.

The covered probability is checked against astropy.coordinates ``separation`` of the pixel
centres (astropy_healpix), not against the tiling's own KD-tree.
"""

from __future__ import annotations

from dataclasses import replace

import astropy.units as u
import astropy_healpix as ah
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.targets import Refused, RunningPlan, TargetBook
from tasched_ros.core.model import ObservationRecord, Outcome
from tasched_ros.core.planning.follow_up import observable, plan_target
from tasched_ros.core.planning.region import RegionSpec, working_level
from tasched_ros.core.sky.ephemeris import compute_ephemeris
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.targets import Target, TargetStatus

CONFIG = load_run_config()
SITES = CONFIG.sites()
FIELDS = CONFIG.fields()
H = CONFIG.horizon_at(0)
RUNNING = RunningPlan(H, compute_ephemeris(SITES, H))
#: 150/-20 is observable in this horizon (test_targets.py); a 6 x 5 deg box around it
BOX = RegionSpec(polygon_ra_deg=(147.0, 153.0, 153.0, 147.0),
                 polygon_dec_deg=(-22.5, -22.5, -17.5, -17.5), max_pointings=4)


def region_target(spec: RegionSpec, target_id: str = "gw1", **kw) -> Target:
    base = dict(target_id=target_id, name="S260320a", ra_deg=0.0, dec_deg=0.0,
                window_start=H.start, window_end=H.end, priority=5.0, duration_s=300.0,
                filter="r", region=spec.to_json())
    return Target(**{**base, **kw})


def book(ledger: Ledger) -> TargetBook:
    return TargetBook(ledger, SITES, survey=CONFIG.visibility, config=CONFIG.follow_up,
                      fields=FIELDS)


def completed(p: Target) -> ObservationRecord:
    block = p.block_ids[0]
    return ObservationRecord(f"{block}/t1", block, p.field_id, block.split("/")[3], "t1",
                             p.start, p.start + 400, Outcome.COMPLETED)


def union_by_separation(spec: RegionSpec, pointings: list[Target], radius: float) -> float:
    """The box's covered share by astropy separation of the level's pixel centres."""
    region = spec.load(working_level(radius))
    lon, lat = ah.healpix_to_lonlat(region.pixels, region.nside, order="nested")
    pix = SkyCoord(lon, lat)
    hit = np.zeros(region.pixels.size, bool)
    for p in pointings:
        hit |= pix.separation(SkyCoord(p.ra_deg * u.deg, p.dec_deg * u.deg)).deg < radius
    return float(region.prob[hit].sum())


def test_a_region_is_tiled_into_pointings_that_live_as_targets(tmp_path):
    path = tmp_path / "ledger.sqlite"
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(RUNNING, H.start)
        parent, changed = b.submit(region_target(BOX), H.start)
        points = b.pointings("gw1")
        assert [p.target_id for p in points] == ["gw1/p1", "gw1/p2", "gw1/p3", "gw1/p4"]
        assert parent.state == TargetStatus.SCHEDULED and parent.block_ids == ()
        assert all(p.state == TargetStatus.SCHEDULED for p in points)
        assert changed == {s for p in points for s in p.sites}
        # priority follows the probability each adds; together they tile most of the box
        assert max(p.priority for p in points) == 5.0
        assert [p.priority for p in points] == pytest.approx(
            [5.0 * p.probability / max(q.probability for q in points) for p in points])
        assert parent.probability == pytest.approx(sum(p.probability for p in points))
        assert parent.probability == pytest.approx(union_by_separation(BOX, points, 1.5),
                                                   abs=1e-9)
        assert parent.covered_probability == 0.0 and parent.start == min(p.start
                                                                          for p in points)
        # one pointing observed: its share is covered, the region still SCHEDULED
        done, _ = b.on_result(completed(points[0]), H.start + 7200)
        assert done.state == TargetStatus.OBSERVED
        parent = b.targets["gw1"]
        assert parent.covered_probability == pytest.approx(
            union_by_separation(BOX, [points[0]], 1.5), abs=1e-9)
        assert parent.covered_probability == pytest.approx(points[0].probability)
        assert parent.state == TargetStatus.SCHEDULED and "1/4 pointings observed" in parent.reason
    # a restart reads the region again and goes on covering
    with Ledger(path) as ledger:
        b = book(ledger)
        assert repr(b.targets["gw1"]) == repr(parent)  # NaN fields: == would not hold
        b.new_plan(RUNNING, H.start + 7200)
        second = b.targets["gw1/p2"]
        b.on_result(completed(second), H.start + 9000)
        parent = b.targets["gw1"]
        assert parent.covered_probability == pytest.approx(
            union_by_separation(BOX, [points[0], second], 1.5), abs=1e-9)
        assert [c[2] for c in b.coverage("gw1")] == ["gw1/p1", "gw1/p2"]
        assert [c[1] for c in b.coverage("gw1")] == [points[0].start, second.start]
        assert b.coverage("gw1")[-1][3] == parent.covered_probability
        # cancelling the region cancels the pointings still open, and their blocks go
        cancelled, changed = b.cancel("gw1", "retracted", H.start + 9100)
        assert cancelled.state == TargetStatus.CANCELLED
        assert [p.state for p in b.pointings("gw1")] == [
            TargetStatus.OBSERVED, TargetStatus.OBSERVED, TargetStatus.CANCELLED,
            TargetStatus.CANCELLED]
        assert not any(x.block_id.startswith("too/gw1/p3") for s in SITES
                       for x in b.blocks_for(s.name))
        assert b.targets["gw1"].covered_probability == parent.covered_probability


def test_a_region_expires_with_its_pointings_and_bad_regions_are_refused(tmp_path):
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    b.submit(region_target(BOX, window_end=H.start + 20 * 3600), H.start)
    b.expire(H.start + 20 * 3600)
    assert b.targets["gw1"].state == TargetStatus.EXPIRED
    assert all(p.state == TargetStatus.EXPIRED for p in b.pointings("gw1"))
    missing = RegionSpec(healpix_path=str(tmp_path / "gone.fits"))
    with pytest.raises(Refused, match="gone.fits.*No such file"):
        b.submit(region_target(missing, "gw2"), H.start)
    with pytest.raises(Refused, match="not observable in its window: no pointing"):
        # near the March sun: never dark enough
        b.submit(region_target(RegionSpec(polygon_ra_deg=(0.0, 4.0, 2.0),
                                          polygon_dec_deg=(0.0, 0.0, 3.0)), "gw3"), H.start)
    assert "gw2" not in b.targets and "gw3" not in b.targets and not b.pointings("gw3")


def test_a_map_gone_after_a_restart_freezes_the_covered_probability_and_says_so(tmp_path):
    nside = 64
    lon, lat = ah.healpix_to_lonlat(np.arange(12 * nside**2), nside, order="nested")
    sep = SkyCoord(lon, lat).separation(SkyCoord(150.0 * u.deg, -20.0 * u.deg)).deg
    prob = np.exp(-0.5 * (sep / 2.0) ** 2)
    alert = tmp_path / "alert.fits"
    hdu = fits.BinTableHDU.from_columns([fits.Column("PROB", "E", array=prob)])
    hdu.header.update(ORDERING="NESTED", NSIDE=nside)
    hdu.writeto(alert)
    path = tmp_path / "ledger.sqlite"
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(RUNNING, H.start)
        spec = RegionSpec(healpix_path=str(alert), max_pointings=3)
        b.submit(region_target(spec), H.start)
        first = b.targets["gw1/p1"]
        b.on_result(completed(first), H.start + 7200)
        covered = b.targets["gw1"].covered_probability
        assert covered == pytest.approx(union_by_separation(spec, [first], 1.5), abs=1e-9)
        # one pointing withdrawn alone: the region goes on with the others
        b.cancel("gw1/p3", "clouded out", H.start + 7300)
        assert b.targets["gw1"].state == TargetStatus.SCHEDULED
    alert.unlink()
    with Ledger(path) as ledger:
        b = book(ledger)
        b.new_plan(RUNNING, H.start + 7400)
        b.on_result(completed(b.targets["gw1/p2"]), H.start + 9000)
        region = b.targets["gw1"]
    assert region.state == TargetStatus.OBSERVED  # p1, p2 observed, p3 cancelled
    assert region.covered_probability == covered
    assert "covered probability not updated" in region.reason and "alert.fits" in region.reason


def two_blob_map(path) -> str:
    """0.7 of the probability 3 deg from the March sun (never dark), 0.3 at 150/-20 (compact)."""
    nside = 64
    lon, lat = ah.healpix_to_lonlat(np.arange(12 * nside**2), nside, order="nested")
    sky = SkyCoord(lon, lat)
    prob = sum(w / s**2 * np.exp(-0.5 * (sky.separation(SkyCoord(ra * u.deg, dec * u.deg)).deg
                                         / s) ** 2)
               for ra, dec, s, w in ((3.0, 0.0, 2.0, 0.7), (150.0, -20.0, 0.4, 0.3)))
    hdu = fits.BinTableHDU.from_columns([fits.Column("PROB", "D", array=prob)])
    hdu.header.update(ORDERING="NESTED", NSIDE=nside)
    hdu.writeto(path)
    return str(path)


def test_observable_is_plan_targets_test_for_many_positions():
    rng = np.random.default_rng(5)
    ra, dec = rng.uniform(0, 360, 12), rng.uniform(-80, 60, 12)
    t = region_target(BOX, window_end=H.start + 10 * 3600)
    can = observable(t, ra, dec, SITES, H, H.start, survey=CONFIG.visibility,
                     config=CONFIG.follow_up, ephemeris=RUNNING.ephemeris)
    one_by_one = [bool(plan_target(replace(t, ra_deg=r, dec_deg=d, region=""), SITES, H,
                                   H.start, survey=CONFIG.visibility, config=CONFIG.follow_up,
                                   ephemeris=RUNNING.ephemeris).blocks)
                  for r, d in zip(ra, dec, strict=True)]
    assert can.tolist() == one_by_one and 0 < sum(one_by_one) < 12


def test_pointings_go_where_the_window_can_be_observed_first(tmp_path):
    spec = RegionSpec(healpix_path=two_blob_map(tmp_path / "two.fits"), max_pointings=8)
    observable_blob = SkyCoord(150.0 * u.deg, -20.0 * u.deg)

    def near_the_observable_blob(p: Target) -> bool:
        return SkyCoord(p.ra_deg * u.deg, p.dec_deg * u.deg).separation(
            observable_blob).deg < 10.0
    b = book(Ledger(":memory:"))
    b.new_plan(RUNNING, H.start)
    # the window ends in this horizon: only pointings it can observe, though the sun's blob
    # holds more
    b.submit(region_target(spec, "here"), H.start)
    assert all(near_the_observable_blob(p) and p.state == TargetStatus.SCHEDULED
               for p in b.pointings("here"))
    # a window beyond it: those first, then the rest of the map for a later horizon
    b.submit(region_target(spec, "later", window_end=H.end + 86400.0), H.start)
    near = [near_the_observable_blob(p) for p in b.pointings("later")]
    assert near == sorted(near, reverse=True) and any(near) and not all(near)
    assert all(p.state == TargetStatus.PENDING for p in b.pointings("later")
               if not near_the_observable_blob(p))
    # a pointing adds more than the map's dropped 0.1 % tail, or is not taken
    assert min(p.probability for p in b.pointings("later")) > 0.001

