"""Region targets' sky: HEALPix maps and polygons read onto pixels, and their tiling.

Every figure is checked against an independent path: pixel centres by astropy_healpix, angular
distances by astropy.coordinates ``separation``, polygon insides by a gnomonic projection (great
circles become straight lines) and matplotlib's planar point-in-polygon.
"""

from __future__ import annotations

import astropy.units as u
import astropy_healpix as ah
import numpy as np
import pytest
from astropy.coordinates import SkyCoord
from astropy.io import fits
from hypothesis import given, settings
from hypothesis import strategies as st
from matplotlib.path import Path as PlanarPath

from tasched_ros.core.errors import InputError
from tasched_ros.core.planning.region import (
    candidate_pointings,
    covered_curve,
    covered_probability,
    polygon_region,
    read_healpix,
    tile,
    working_level,
)

RADIUS = 4.0  # deg: working level 6 (0.92 deg pixels), small enough to brute-force the sky
LEVEL = 6
BLOBS = ((150.0, -20.0, 3.0, 0.7), (158.0, -26.0, 2.0, 0.3))  # ra, dec, sigma (deg), weight


def centres(level: int) -> SkyCoord:
    lon, lat = ah.healpix_to_lonlat(np.arange(12 * 4**level), 1 << level, order="nested")
    return SkyCoord(lon, lat)


def blob_map(level: int) -> np.ndarray:
    """Two Gaussian blobs on the NESTED pixels of ``level``, normalised."""
    sky = centres(level)
    prob = sum(w * np.exp(-0.5 * (sky.separation(SkyCoord(ra * u.deg, dec * u.deg)).deg / s)**2)
               for ra, dec, s, w in BLOBS)
    return prob / prob.sum()


def write_map(path, prob: np.ndarray, ordering: str = "NESTED", **header) -> str:
    nside = int(round(np.sqrt(prob.size / 12)))
    hdu = fits.BinTableHDU.from_columns([fits.Column("PROB", "D", array=prob)])
    hdu.header.update({"PIXTYPE": "HEALPIX", "ORDERING": ordering, "NSIDE": nside,
                       "INDXSCHM": "IMPLICIT", **header})
    hdu.writeto(path)
    return str(path)


@pytest.fixture(scope="module")
def flat():
    return blob_map(LEVEL)


def test_the_working_level_gives_a_pointing_about_fifty_pixels():
    assert working_level(RADIUS) == LEVEL
    assert working_level(1.5) == 8  # the shipped 3 deg field of view: 0.23 deg pixels
    assert working_level(0.01) == 9 and working_level(60.0) == 3  # clamped


def test_nested_ring_multi_order_and_finer_maps_read_alike(tmp_path, flat):
    nested = read_healpix(write_map(tmp_path / "n.fits", flat), LEVEL)
    # the retained pixels hold CREDIBLE of the map: the most probable ones
    assert 0.999 <= nested.prob.sum() <= 0.999 + nested.prob.max()
    assert np.allclose(nested.prob, flat[nested.pixels])
    assert flat[nested.pixels].min() >= np.delete(flat, nested.pixels).max()
    ring = np.empty_like(flat)
    ring[ah.core.nested_to_ring(np.arange(flat.size), 1 << LEVEL)] = flat * 7.0  # unnormalised
    same = read_healpix(write_map(tmp_path / "r.fits", ring, "RING"), LEVEL)
    assert np.array_equal(np.sort(same.pixels), np.sort(nested.pixels))
    assert np.allclose(same.prob.sum(), nested.prob.sum())
    # multi-order: level 5 cells (density per sr) and level 7 cells of the finer map
    fine = blob_map(LEVEL + 1)
    coarse = fine.reshape(-1, 16).sum(axis=1)  # level 5
    half = np.arange(coarse.size) < coarse.size // 2  # first half coarse, second half fine
    uniq = np.concatenate([ah.level_ipix_to_uniq(5, np.flatnonzero(half)),
                           ah.level_ipix_to_uniq(7, np.flatnonzero(np.repeat(~half, 16)))])
    density = np.concatenate([coarse[half] / ah.nside_to_pixel_area(32).to_value("sr"),
                              fine[np.repeat(~half, 16)]
                              / ah.nside_to_pixel_area(128).to_value("sr")])
    fits.BinTableHDU.from_columns([fits.Column("UNIQ", "K", array=uniq),
                                   fits.Column("PROBDENSITY", "D", array=density)],
                                  header=fits.Header({"ORDERING": "NUNIQ"})).writeto(
        tmp_path / "moc.fits")
    moc = read_healpix(tmp_path / "moc.fits", LEVEL)
    expect = fine.reshape(-1, 4).sum(axis=1)
    expect[np.repeat(half, 4)] = np.repeat(coarse[half] / 4, 4)
    assert np.allclose(moc.prob, expect[moc.pixels] / expect.sum())
    # cells all coarser than the working level: each split evenly
    fits.BinTableHDU.from_columns([fits.Column("UNIQ", "K", array=np.arange(4, 16)),
                                   fits.Column("PROB", "D", array=np.arange(1.0, 13.0))],
                                  header=fits.Header({"ORDERING": "NUNIQ"})).writeto(
        tmp_path / "coarse.fits")
    coarse_only = read_healpix(tmp_path / "coarse.fits", LEVEL)
    base = coarse_only.pixels >> (2 * LEVEL)  # the level-0 cell of each pixel
    assert np.allclose(coarse_only.prob, (base + 1.0) / 78.0 / 4**LEVEL)
    # a finer flat map summed onto the working level
    finer = read_healpix(write_map(tmp_path / "f.fits", fine), LEVEL)
    assert np.allclose(finer.prob, fine.reshape(-1, 4).sum(axis=1)[finer.pixels])


@pytest.mark.parametrize("make, why", [
    (lambda p: None, "No such file"),
    (lambda p: p.write_bytes(b"SIMPLE  = garbage" * 300), "cannot read a HEALPix map"),
    (lambda p: fits.PrimaryHDU(np.zeros(4)).writeto(p), "no binary table"),
    (lambda p: write_map(p, np.zeros(12 * 4**3)), "holds no probability"),
    (lambda p: write_map(p, -np.ones(12 * 4**3)), "negative probability -1"),
    (lambda p: write_map(p, np.ones(12 * 4**3), "SPIRAL"), "ORDERING='SPIRAL'"),
    (lambda p: write_map(p, np.ones(12 * 4**3 - 1)), "767 values for NSIDE=8"),
    (lambda p: write_map(p, np.ones(12 * 4**3), NSIDE=4096), "NSIDE=4096 above 2048"),
])
def test_a_bad_map_is_refused_naming_the_path_and_why(tmp_path, make, why):
    path = tmp_path / "bad.fits"
    make(path)
    with pytest.raises(InputError, match=why) as err:
        read_healpix(path, LEVEL)
    assert str(path) in str(err.value)


def brute_force_greedy(prob: np.ndarray, ra: np.ndarray, dec: np.ndarray, k: int):
    """Max-coverage greedy on the whole map, distances by astropy separation."""
    sky = centres(LEVEL)
    cover = np.array([sky.separation(SkyCoord(r * u.deg, d * u.deg)).deg < RADIUS
                      for r, d in zip(ra, dec, strict=True)])
    return cover, cover @ prob


def test_the_tiling_is_the_max_coverage_greedy_checked_by_brute_force(tmp_path, flat):
    region = read_healpix(write_map(tmp_path / "n.fits", flat), LEVEL)
    rng = np.random.default_rng(3)
    ra = 150.0 + rng.uniform(-12, 12, 60)
    dec = -22.0 + rng.uniform(-10, 10, 60)
    tiling = tile(region, ra, dec, RADIUS, 6)
    assert len(tiling) == 6
    cover, enclosed = brute_force_greedy(flat, ra, dec, 6)
    chosen = [int(np.flatnonzero((ra == r) & (dec == d))[0])
              for r, d in zip(tiling.ra_deg, tiling.dec_deg, strict=True)]
    assert np.allclose(tiling.enclosed, enclosed[chosen], atol=1e-3)
    # each step adds (within the dropped 0.1 % tail) the most any candidate could
    covered = np.zeros(flat.size, bool)
    for k, c in enumerate(chosen):
        gains = (cover & ~covered) @ flat
        assert gains[c] >= gains.max() - 1e-3
        assert tiling.gain[k] == pytest.approx(gains[c], abs=1e-3)
        covered |= cover[c]
        assert covered_probability(region, tiling.ra_deg[:k + 1], tiling.dec_deg[:k + 1],
                                   RADIUS) == pytest.approx(flat[covered].sum(), abs=1e-3)
        assert covered_curve(region, tiling.ra_deg, tiling.dec_deg, RADIUS)[k] == \
            pytest.approx(flat[covered].sum(), abs=1e-3)
    assert tiling.total == pytest.approx(flat[covered].sum(), abs=1e-3)
    assert np.all(np.diff(tiling.gain) <= 1e-12)  # best first
    # why greedy: the six best pointings by their own probability overlap and cover less
    naive = np.argsort(-enclosed)[:6]
    assert cover[naive].any(axis=0) @ flat < tiling.total - 0.05


def test_usable_candidates_come_first_and_are_asked_lazily(tmp_path, flat):
    region = read_healpix(write_map(tmp_path / "n.fits", flat), LEVEL)
    rng = np.random.default_rng(4)
    ra, dec = 150.0 + rng.uniform(-12, 12, 400), -22.0 + rng.uniform(-10, 10, 400)
    up = rng.random(400) < 0.3  # "observable"
    asked: list[int] = []

    def usable(at):
        asked.extend(at.tolist())
        return up[at]
    only = tile(region, ra, dec, RADIUS, 5, usable=usable, only_usable=True)
    # the same pointings as the greedy (checked by brute force above) over the usable alone
    eager = tile(region, ra[up], dec[up], RADIUS, 5)
    assert only.ra_deg.tolist() == eager.ra_deg.tolist()
    assert only.gain.tolist() == eager.gain.tolist()
    assert len(set(asked)) == len(asked) <= 3 * 64 < 400  # a few batches, each asked once
    both = tile(region, ra, dec, RADIUS, 8, usable=lambda at: up[at])
    firsts = [bool(up[np.flatnonzero((ra == r) & (dec == d))[0]])
              for r, d in zip(both.ra_deg, both.dec_deg, strict=True)]
    assert firsts[:5] == [True] * 5 and firsts == sorted(firsts, reverse=True)


def test_grid_and_field_candidates():
    region = polygon_region([140, 160, 160, 140], [-30, -30, -15, -15], LEVEL)
    fields_ra, fields_dec = np.array([150.0, 10.0]), np.array([-22.0, 60.0])
    ra, dec = candidate_pointings(region, RADIUS, "fields", fields_ra, fields_dec)
    assert ra.tolist() == [150.0, 10.0]
    grid_ra, grid_dec = candidate_pointings(region, RADIUS, "grid", fields_ra, fields_dec)
    # centres of the level-4 cells (3.7 deg <= the radius) that hold some of the region
    cells = ah.lonlat_to_healpix(grid_ra * u.deg, grid_dec * u.deg, 16, order="nested")
    assert set(cells.tolist()) == set((region.pixels >> 4).tolist())
    both = candidate_pointings(region, RADIUS, "fields+grid", fields_ra, fields_dec)
    assert both[0].size == grid_ra.size + 2


POLYGONS = {
    "concave": ([195.0, 215.0, 215.0, 205.0, 205.0, 195.0], [20.0, 20.0, 28.0, 28.0, 40.0, 40.0]),
    "across ra 0": ([350.0, 12.0, 5.0], [-10.0, -5.0, 12.0]),
    "around the pole": ([0.0, 90.0, 180.0, 270.0], [-75.0, -70.0, -75.0, -70.0]),
}


@pytest.mark.parametrize("name", POLYGONS)
def test_polygon_rasterisation_matches_a_gnomonic_brute_force(name):
    ra, dec = POLYGONS[name]
    region = polygon_region(ra, dec, LEVEL)
    # independent: project on the tangent plane at the vertices' mean direction, where the
    # great-circle edges are straight, and test every pixel centre of the front hemisphere
    vertices = SkyCoord(ra * u.deg, dec * u.deg)
    mean = vertices.cartesian.xyz.value.mean(axis=1)
    frame = SkyCoord(*mean, representation_type="cartesian").spherical
    centre = SkyCoord(frame.lon, frame.lat)
    sky = centres(LEVEL)

    def plane(c):
        off = c.transform_to(centre.skyoffset_frame())
        lon, lat = off.lon.rad, off.lat.rad
        return np.stack([np.tan(lon), np.tan(lat) / np.cos(lon)], axis=1)

    front = sky.separation(centre).deg < 90.0
    inside = np.zeros(sky.size, bool)
    inside[front] = PlanarPath(plane(vertices)).contains_points(plane(sky[front]))
    assert set(region.pixels.tolist()) == set(np.flatnonzero(inside).tolist())
    assert region.prob.sum() == pytest.approx(1.0) and np.ptp(region.prob) == 0.0


def test_bad_polygons_are_refused():
    with pytest.raises(InputError, match="wider than a hemisphere"):
        polygon_region([0, 120, 240], [0.5, 0.5, 0.5], LEVEL)
    with pytest.raises(InputError, match=">= 3 finite"):
        polygon_region([0, 1, float("nan")], [0, 1, 2], LEVEL)
    tiny = polygon_region([10.0, 10.01, 10.0], [5.0, 5.0, 5.01], LEVEL)  # inside one pixel
    assert tiny.pixels.size == 1 and tiny.prob.tolist() == [1.0]


@settings(max_examples=60, deadline=None)
@given(st.lists(st.tuples(st.floats(0.0, 359.999), st.floats(-90.0, 90.0)), min_size=3,
                max_size=8))
def test_any_polygon_on_the_sky_is_rasterised_or_refused_with_the_reason(vertices):
    """Whatever a request's vertices are (self-crossing, repeated, polar): a region or a no."""
    ra, dec = zip(*vertices, strict=True)
    try:
        region = polygon_region(ra, dec, LEVEL)
    except InputError as refused:
        assert "hemisphere" in str(refused) or "balance" in str(refused)
        return
    assert region.pixels.size == np.unique(region.pixels).size >= 1
    assert region.prob.sum() == pytest.approx(1.0)
    assert region.pixels.min() >= 0 and region.pixels.max() < 12 * 4**LEVEL

