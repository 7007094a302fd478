"""Region targets: a sky region as HEALPix probability, tiled into ranked pointings.

A gravitational-wave or neutrino alert localises its source as a probability map on HEALPix
pixels (a FITS file); an operator may also draw a polygon (uniform probability inside). Either
becomes a :class:`SkyRegion` -- probability on the NESTED pixels of one working level, chosen
from the telescopes' field of view so that a pointing holds ~50 pixel centres or more -- and
:func:`tile` picks pointings (the survey's field centres and/or an ad-hoc grid) by a
union-aware greedy: each next pointing is the one that adds the most probability not yet
covered by those before it. Ranking pointings by their own enclosed probability instead would
stack overlapping pointings on the peak (neighbours of the best field enclose almost as much,
but mostly the same pixels); the greedy choice is the classic (1 - 1/e)-approximation of the
maximum-coverage problem, which is NP-hard to solve exactly, and it gives pointings best
first, so a night that only observes the first k covers the most the greedy can with k.

A pointing covers the pixels whose centres lie within the field-of-view radius of it; the
covered probability of a set of observed pointings is that of the union of their pixels.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from functools import cached_property
from pathlib import Path

import astropy.units as u
import astropy_healpix as ah
import numpy as np
from astropy.io import fits
from scipy import sparse
from scipy.spatial import cKDTree

from ..errors import InputError

#: The map's least probable pixels beyond this share are dropped: a GW map is non-zero over the
#: whole sky, and its last 0.1 % would make every pixel (and every field) a candidate. Covered
#: probabilities are therefore those of the retained pixels: at most 0.001 below the map's.
CREDIBLE = 0.999
#: A pointing must add more than that dropped share: less is below what the region resolves.
MIN_GAIN = 1.0 - CREDIBLE
#: Candidates whose observability is asked at once (one visibility computation each batch).
USABLE_BATCH = 64
#: Working levels (nside 2**level): 3 = 7.3 deg pixels, 9 = 6.9 arcmin (3.1 M pixels).
MIN_LEVEL, MAX_LEVEL = 3, 9
#: healpy's UNSEEN marker of a pixel without data.
UNSEEN = -1.6375e30
#: A polygon must fit in a cap smaller than a hemisphere (its inside is then unambiguous).
MAX_POLYGON_RADIUS_DEG = 89.0
#: Finest flat map read (a 50 M-pixel file); finer alerts come as multi-order maps.
MAX_NSIDE = 2048
#: Pixel-vertex pairs the polygon test holds in memory at once (~ 100 MB of float64).
CHUNK = 4_000_000


@dataclass(frozen=True, eq=False)
class SkyRegion:
    """Probability on the NESTED pixels of HEALPix ``level`` (only the retained pixels).

    ``prob`` is normalised over the whole map, so it sums to at most 1 (the retained share).
    """

    level: int
    pixels: np.ndarray
    prob: np.ndarray
    source: str

    @property
    def nside(self) -> int:
        return 1 << self.level

    def xyz(self) -> np.ndarray:
        """Unit vectors of the pixel centres, shape (n, 3)."""
        return _xyz(self.pixels, self.level)

    @cached_property
    def tree(self) -> cKDTree:
        """The pixel centres' KD-tree, built once: each result of a pointing asks it again."""
        return cKDTree(self.xyz())


@dataclass(frozen=True)
class RegionSpec:
    """Where a region target's region comes from: a HEALPix map file or a polygon.

    Kept with the target in the ledger (:meth:`to_json`), so a restarted scheduler reads the
    same region again.
    """

    healpix_path: str = ""
    polygon_ra_deg: tuple[float, ...] = ()
    polygon_dec_deg: tuple[float, ...] = ()
    max_pointings: int = 0  # 0: the scheduler's default (follow_up.region_max_pointings)

    def load(self, level: int) -> SkyRegion:
        if self.healpix_path:
            return read_healpix(self.healpix_path, level)
        return polygon_region(self.polygon_ra_deg, self.polygon_dec_deg, level)

    def to_json(self) -> str:
        return json.dumps({"healpix_path": self.healpix_path,
                           "polygon_ra_deg": list(self.polygon_ra_deg),
                           "polygon_dec_deg": list(self.polygon_dec_deg),
                           "max_pointings": self.max_pointings})

    @classmethod
    def from_json(cls, text: str) -> RegionSpec:
        data = json.loads(text)
        return cls(healpix_path=data["healpix_path"],
                   polygon_ra_deg=tuple(data["polygon_ra_deg"]),
                   polygon_dec_deg=tuple(data["polygon_dec_deg"]),
                   max_pointings=int(data["max_pointings"]))


@dataclass(frozen=True, eq=False)
class Tiling:
    """Pointings of a region, in the greedy's order: ``gain[k]`` is what k adds to 0..k-1."""

    ra_deg: np.ndarray
    dec_deg: np.ndarray
    gain: np.ndarray
    enclosed: np.ndarray  # each pointing's own enclosed probability

    def __len__(self) -> int:
        return int(self.gain.shape[0])

    @property
    def total(self) -> float:
        """Probability of the union of all pointings."""
        return float(self.gain.sum())


def working_level(radius_deg: float) -> int:
    """The coarsest level whose pixels are at most a quarter of the field-of-view radius."""
    for level in range(MIN_LEVEL, MAX_LEVEL + 1):
        if ah.nside_to_pixel_resolution(1 << level).to_value("deg") <= radius_deg / 4.0:
            return level
    return MAX_LEVEL


def read_healpix(path: str | Path, level: int) -> SkyRegion:
    """A HEALPix probability map (FITS binary table) at ``level``; refused naming path and why.

    Reads ORDERING = NESTED or RING with NSIDE from the header (implicit full-sky or explicit
    PIXEL-column partial maps) and NUNIQ multi-order maps (UNIQ with PROBDENSITY per steradian
    or PROB). The probability column is ``PROB`` (else ``PROBDENSITY``, else the first one);
    UNSEEN and NaN pixels hold none; the map is normalised.
    """
    source = str(path)
    try:
        with fits.open(path, memmap=False) as hdus:
            table = next((h for h in hdus if isinstance(h, fits.BinTableHDU)), None)
            if table is None:
                raise InputError("no binary table HDU (not a HEALPix map)", source=source)
            header = table.header
            names = [n.upper() for n in table.columns.names]
            ordering = str(header.get("ORDERING", "")).strip().upper()
            if ordering == "NUNIQ" or "UNIQ" in names:
                return _multi_order(table.data, names, level, source)
            nside = int(header.get("NSIDE", 0))
            if nside > MAX_NSIDE:  # before its data is read: 2048 is 50 M pixels already
                raise InputError(f"NSIDE={nside} above {MAX_NSIDE}: send the multi-order "
                                 "(NUNIQ) map instead", source=source, value=nside)
            data = table.data
            column = next((n for n in ("PROB", "PROBDENSITY") if n in names),
                          names[0] if names[0] != "PIXEL" else names[-1])
            values = np.asarray(data[column], np.float64).ravel()
            pixels = (np.asarray(data["PIXEL"], np.int64).ravel() if "PIXEL" in names
                      else None)
    except InputError:
        raise
    except (OSError, ValueError, TypeError, KeyError, IndexError) as exc:
        raise InputError(f"cannot read a HEALPix map: {exc}", source=source, value=source) \
            from exc
    if ordering not in ("NESTED", "RING"):
        raise InputError(f"ORDERING={ordering!r} is not NESTED, RING or NUNIQ", source=source)
    if nside < 1 or nside & (nside - 1):
        raise InputError(f"NSIDE={nside} is not a power of 2", source=source, value=nside)
    npix = 12 * nside * nside
    if pixels is None:
        if values.size != npix:
            raise InputError(f"{values.size} values for NSIDE={nside} ({npix} pixels)",
                             source=source)
        pixels = np.arange(npix, dtype=np.int64)
    elif pixels.size != values.size or pixels.min(initial=0) < 0 \
            or pixels.max(initial=0) >= npix:
        raise InputError(f"PIXEL column does not index NSIDE={nside} pixels", source=source)
    if ordering == "RING":
        pixels = ah.core.ring_to_nested(pixels, nside)
    prob = _clean(values, source)
    if column == "PROBDENSITY":
        prob = prob * ah.nside_to_pixel_area(nside).to_value("sr")
    full = np.bincount(pixels, prob, minlength=npix)
    return _region(_resample(full, int(ah.nside_to_level(nside)), level), level, source)


def polygon_region(ra_deg: Sequence[float], dec_deg: Sequence[float], level: int) -> SkyRegion:
    """Uniform probability on the pixels whose centres are inside a spherical polygon.

    Edges are great-circle arcs between consecutive vertices (the last closes to the first).
    A pixel centre is inside when the boundary winds around it (the signed angles the edges
    subtend at it sum to +-2 pi); only centres in the polygon's bounding cap are tested, and
    that cap must be smaller than a hemisphere, so a point and its antipode are never both
    candidates. A polygon smaller than one pixel gets the pixel of its centre.
    """
    ra, dec = np.asarray(ra_deg, np.float64), np.asarray(dec_deg, np.float64)
    source = f"polygon of {ra.size} vertices"
    if ra.size < 3 or ra.size != dec.size or not (np.isfinite(ra).all()
                                                  and np.isfinite(dec).all()):
        raise InputError("needs >= 3 finite (ra, dec) vertices", source=source)
    vertices = _unit(ra, dec)
    centre = vertices.sum(axis=0)
    if np.linalg.norm(centre) < 1e-9:
        raise InputError("vertices balance around the sphere: no inside", source=source)
    centre /= np.linalg.norm(centre)
    radius = float(np.degrees(np.arccos(np.clip(vertices @ centre, -1.0, 1.0)).max()))
    if radius > MAX_POLYGON_RADIUS_DEG:
        raise InputError(f"a vertex is {radius:.1f} deg from the centre (> "
                         f"{MAX_POLYGON_RADIUS_DEG:g}: wider than a hemisphere)", source=source)
    nside = 1 << level
    pixels, points = _cap(centre, radius, level)
    inside = pixels[inside_polygon(points, vertices)]
    if inside.size == 0:
        lon, lat = math.atan2(centre[1], centre[0]), math.asin(centre[2])
        inside = np.atleast_1d(ah.lonlat_to_healpix(lon * _RAD, lat * _RAD, nside,
                                                    order="nested")).astype(np.int64)
    prob = np.full(inside.size, 1.0 / inside.size)
    return SkyRegion(level, np.asarray(inside, np.int64), prob, source)


def inside_polygon(points: np.ndarray, vertices: np.ndarray) -> np.ndarray:
    """Whether each unit vector of ``points`` (n, 3) is wound around by the polygon (v, 3)."""
    a, b = vertices, np.roll(vertices, -1, axis=0)
    normal, ab = np.cross(a, b).T, (a * b).sum(axis=1)
    step = max(1, CHUNK // len(vertices))
    out = np.zeros(len(points), bool)
    for lo in range(0, len(points), step):
        p = points[lo:lo + step]
        num = p @ normal                                   # p . (a x b)
        den = ab - (p @ a.T) * (p @ b.T)                   # a.b - (p.a)(p.b)
        out[lo:lo + step] = np.abs(np.arctan2(num, den).sum(axis=1)) > math.pi
    return out


def candidate_pointings(region: SkyRegion, radius_deg: float, mode: str,
                        fields_ra_deg: np.ndarray, fields_dec_deg: np.ndarray
                        ) -> tuple[np.ndarray, np.ndarray]:
    """Pointing centres to choose from: the survey's fields, an ad-hoc grid, or both.

    ``fields``: the catalogue's field centres (their survey images serve as references).
    ``grid``: the centres of the HEALPix pixels, at the coarsest level finer than the radius,
    that hold retained probability -- neighbouring grid pointings overlap, so the greedy can
    shift a pointing to where the probability is.
    """
    ra, dec = [], []
    if mode in ("fields", "fields+grid"):
        ra.append(np.asarray(fields_ra_deg, np.float64))
        dec.append(np.asarray(fields_dec_deg, np.float64))
    if mode in ("grid", "fields+grid"):
        coarse = next((lv for lv in range(region.level + 1)
                       if ah.nside_to_pixel_resolution(1 << lv).to_value("deg") <= radius_deg),
                      region.level)
        cells = np.unique(region.pixels >> (2 * (region.level - coarse)))
        lon, lat = ah.healpix_to_lonlat(cells, 1 << coarse, order="nested")
        ra.append(lon.to_value("deg"))
        dec.append(lat.to_value("deg"))
    return np.concatenate(ra), np.concatenate(dec)


def tile(region: SkyRegion, ra_deg: np.ndarray, dec_deg: np.ndarray, radius_deg: float,
         max_pointings: int, usable: Callable[[np.ndarray], np.ndarray] | None = None,
         only_usable: bool = False) -> Tiling:
    """Up to ``max_pointings`` of the candidates by the union-aware greedy (module docstring).

    ``usable(indices)`` says which candidates can be observed: the greedy takes those first
    and, unless ``only_usable``, goes on with the rest. It is asked lazily, for batches of
    the candidates the greedy would take next (the best usable one is the first usable in
    the order of gain). Stops early once no candidate adds more than :data:`MIN_GAIN`; ties
    go to the earlier candidate.
    """
    cover = _coverage(region, ra_deg, dec_deg, radius_deg)
    left = region.prob.copy()
    enclosed = cover @ region.prob
    known = np.zeros(enclosed.size, bool)  # usable asked
    ok = np.zeros(enclosed.size, bool)  # ... and the answer
    chosen: list[int] = []
    gains: list[float] = []
    stages = [True] if usable is None else [False] if only_usable else [False, True]
    for anything in stages:
        while len(chosen) < max_pointings:
            gain = cover @ left
            best = int(np.argmax(gain)) if anything else _best_usable(gain, known, ok, usable)
            if best < 0 or gain[best] <= MIN_GAIN:
                break
            chosen.append(best)
            gains.append(float(gain[best]))
            left[cover.indices[cover.indptr[best]:cover.indptr[best + 1]]] = 0.0
    at = np.asarray(chosen, np.intp)
    return Tiling(np.asarray(ra_deg, np.float64)[at], np.asarray(dec_deg, np.float64)[at],
                  np.asarray(gains), enclosed[at])


def _best_usable(gain: np.ndarray, known: np.ndarray, ok: np.ndarray,
                 usable: Callable[[np.ndarray], np.ndarray]) -> int:
    """The candidate of most gain (> MIN_GAIN) that ``usable`` accepts, or -1; asks in batches."""
    order = np.argsort(-gain, kind="stable")
    order = order[gain[order] > MIN_GAIN]
    while True:
        hit = np.flatnonzero(known[order] & ok[order])
        unknown = np.flatnonzero(~known[order])
        if hit.size and (not unknown.size or hit[0] < unknown[0]):
            return int(order[hit[0]])
        if not unknown.size:
            return -1
        batch = order[unknown[:USABLE_BATCH]]
        known[batch] = True
        ok[batch] = usable(batch)


def covered_probability(region: SkyRegion, ra_deg, dec_deg, radius_deg: float) -> float:
    """Probability of the union of the pixels the pointings cover."""
    cover = _coverage(region, np.atleast_1d(ra_deg), np.atleast_1d(dec_deg), radius_deg)
    return float(region.prob[np.unique(cover.indices)].sum())


def covered_curve(region: SkyRegion, ra_deg, dec_deg, radius_deg: float) -> np.ndarray:
    """The covered probability after each pointing in turn (of the union so far)."""
    cover = _coverage(region, np.atleast_1d(ra_deg), np.atleast_1d(dec_deg), radius_deg)
    hit = np.zeros(region.pixels.size, bool)
    out = np.zeros(cover.shape[0])
    for k in range(cover.shape[0]):
        hit[cover.indices[cover.indptr[k]:cover.indptr[k + 1]]] = True
        out[k] = region.prob[hit].sum()
    return out


# -- internals ----------------------------------------------------------------------------

_RAD = u.rad


def _cap(centre: np.ndarray, radius_deg: float, level: int) -> tuple[np.ndarray, np.ndarray]:
    """The pixels of ``level`` (and their centres' unit vectors) within a cap, coarse to fine.

    Level-3 cells whose centres are within the radius plus two cell sizes (a cell's corners
    are closer than that to its centre) hold every such pixel; only their children are tested.
    (astropy_healpix's cone search grows with the square of the pixel count: a minute for a
    40 deg cap at NSIDE 256.)
    """
    coarse = min(MIN_LEVEL, level)
    pad = 2.0 * ah.nside_to_pixel_resolution(1 << coarse).to_value("deg")
    cells = np.arange(12 * 4**coarse)
    near = _xyz(cells, coarse) @ centre >= math.cos(math.radians(min(180.0, radius_deg + pad)))
    k = 4 ** (level - coarse)
    pixels = (cells[near][:, None] * k + np.arange(k)).ravel()
    points = _xyz(pixels, level)
    keep = points @ centre >= math.cos(math.radians(radius_deg))
    return pixels[keep], points[keep]


def _xyz(pixels: np.ndarray, level: int) -> np.ndarray:
    return np.stack(ah.healpix_to_xyz(pixels, 1 << level, order="nested"), axis=1)


def _unit(ra_deg: np.ndarray, dec_deg: np.ndarray) -> np.ndarray:
    ra, dec = np.radians(ra_deg), np.radians(dec_deg)
    return np.stack([np.cos(dec) * np.cos(ra), np.cos(dec) * np.sin(ra), np.sin(dec)], axis=-1)


def _coverage(region: SkyRegion, ra_deg: np.ndarray, dec_deg: np.ndarray,
              radius_deg: float) -> sparse.csr_matrix:
    """(candidates x retained pixels) 1 where the pixel centre is within the radius."""
    centres = _unit(np.asarray(ra_deg, np.float64), np.asarray(dec_deg, np.float64))
    chord = 2.0 * math.sin(math.radians(radius_deg) / 2.0)
    hits = region.tree.query_ball_point(centres, chord)
    counts = np.fromiter((len(h) for h in hits), np.intp, len(hits))
    indptr = np.concatenate([[0], np.cumsum(counts)])
    indices = (np.concatenate([np.asarray(h, np.intp) for h in hits]) if counts.sum()
               else np.zeros(0, np.intp))
    return sparse.csr_matrix((np.ones(indices.size), indices, indptr),
                             shape=(len(hits), region.pixels.size))


def _clean(values: np.ndarray, source: str) -> np.ndarray:
    """Probabilities: UNSEEN/NaN hold none, negatives are refused."""
    values = np.where(np.isnan(values) | (values == UNSEEN), 0.0, values)
    if (values < 0).any():
        i = int(np.flatnonzero(values < 0)[0])
        raise InputError(f"negative probability {values[i]:g} at entry {i}", source=source,
                         value=float(values[i]))
    return values


def _resample(full: np.ndarray, from_level: int, level: int) -> np.ndarray:
    """A NESTED full-sky probability map from one level to another (sums kept)."""
    if from_level >= level:
        return full.reshape(-1, 4 ** (from_level - level)).sum(axis=1)
    k = 4 ** (level - from_level)
    return np.repeat(full / k, k)


def _multi_order(data, names: list[str], level: int, source: str) -> SkyRegion:
    """A NUNIQ multi-order map onto ``level``: coarser cells split, finer cells summed."""
    uniq = np.asarray(data["UNIQ"], np.int64)
    levels, ipix = ah.uniq_to_level_ipix(uniq)
    levels, ipix = np.asarray(levels, np.int64), np.asarray(ipix, np.int64)
    if "PROBDENSITY" in names:
        area = 4.0 * math.pi / (12.0 * 4.0 ** levels)
        prob = _clean(np.asarray(data["PROBDENSITY"], np.float64), source) * area
    elif "PROB" in names:
        prob = _clean(np.asarray(data["PROB"], np.float64), source)
    else:
        raise InputError(f"multi-order map without PROBDENSITY or PROB (columns {names})",
                         source=source)
    npix = 12 * 4 ** level
    fine = levels >= level
    full = np.zeros(npix)  # (a bincount of no cells would be integers)
    full += np.bincount(ipix[fine] >> (2 * (levels[fine] - level)), prob[fine], minlength=npix)
    for lv in np.unique(levels[~fine]).tolist():
        at = levels == lv
        k = 4 ** (level - lv)
        children = (ipix[at, None] * k + np.arange(k)).ravel()
        full += np.bincount(children, np.repeat(prob[at] / k, k), minlength=npix)
    return _region(full, level, source)


def _region(full: np.ndarray, level: int, source: str) -> SkyRegion:
    """The normalised map's most probable pixels holding :data:`CREDIBLE` of it."""
    total = full.sum()
    if not total > 0.0 or not math.isfinite(total):
        raise InputError(f"the map holds no probability (sum {total:g})", source=source)
    prob = full / total
    order = np.argsort(-prob, kind="stable")
    keep = int(np.searchsorted(np.cumsum(prob[order]), CREDIBLE)) + 1
    order = order[:keep]
    order = order[prob[order] > 0.0]
    return SkyRegion(level, order.astype(np.int64), prob[order], source)
