"""Which field is observable from which site in which slot: the predictable constraints.

A slot is usable only if every constraint holds over the *whole* slot, not just at its middle:
each is evaluated at the slot's two edges and its middle (:func:`.ephemeris.sample_times`)
against thresholds tightened by the interpolation margin for samples 150 s apart
(:mod:`.constraints` derives it: 1.9e-5 in sine, 4.5 arcsec of altitude at 30 deg), which
provably covers any extremum between the samples. Per slot and site (shared by all fields): sun
below ``twilight_deg``, moon phase/position window, forecast. Per (site, field, slot): altitude
(and airmass) limit and moon separation, by a vectorised product of each field's apparent
(CIRS) unit vector with the site's per-sample horizon matrix. Field CIRS vectors are computed at
nodes at most a day apart and interpolated linearly: precession, nutation and annual aberration
are that smooth (interpolation error < 0.01 arcsec). Everything is evaluated only in the slots the
site can use at all (dark, forecast open, moon window), the mask being False in the others
anyway, and only for the fields a cheap hourly bound cannot rule out there (:func:`reachable`:
about half of them at the defaults). The altitude is not kept per slot: its one reader, the
planner's airmass term, wants the mean sin(altitude) of each block's visible slot middles
(:func:`mean_over_visible`), taken here (:func:`block_mean_sin`, visible slots only; float64
[site, field, block]: 1.8 GiB at 100 sites x 50 000 fields instead of 5.4 GiB of float32 slot
altitudes). It is the sine of the float32-rounded altitude, bit for bit what the
planner computed from the per-slot array, so plans do not change: the exact sines differ by
< 1e-7, enough to flip the solver's choice between equally good plans.

Moon semantics: a slot is usable only if the illuminated fraction is inside
[``moon_illumination_min``, ``moon_illumination_max``] *and* the moon's position satisfies
``moon_up`` ("any"; "up": topocentric altitude >= 0; "down": < 0). The window applies whether
the moon is up or not, so "< 5 % or moon set" is not expressible; the appendix-A scenarios are
(max 0.05, any), (0.05..0.5, up), (0.5..1, up).

``astroplan_constraints`` names astroplan constraint classes (:mod:`.astroplan_constraints`):
those the core vectorises fold into the limits above (:attr:`VisibilityConfig.resolved`), the
others are evaluated by astroplan at the same edge and middle instants and ANDed into the mask.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Sequence
from dataclasses import dataclass
from functools import cached_property
from typing import Any

import numpy as np

from ..errors import InputError
from ..inputs.settings import Section, setting
from ..model import FieldCatalog, Horizon, Site, Visibility
from . import astro
from .astroplan_constraints import ConstraintEntry, astroplan_mask
from .constraints import Limits, margin
from .ephemeris import Ephemeris, compute_ephemeris
from .photometry import QualityCut

NODE_SPACING_S = 86400.0
#: Fields evaluated together: their [field, 3 x sample] block (7 MB at 24 h) stays in cache.
FIELD_CHUNK = 512
#: Multiply-adds per matrix product at most. OpenBLAS hands larger products to its threads,
#: which on a busy machine wait for each other: 10 sites x 10000 fields with 512-field
#: products took 4.3x the wall and 2.8x the CPU time of these (2 cores, load ~3).
SINGLE_THREAD_PRODUCT = 500_000
#: Samples between the instants at which :func:`reachable` bounds a field's altitude: an hour
#: at 5-minute slots, a margin of 0.011 in sine (0.7 deg at 30 deg).
REACH_STRIDE = 24


@dataclass(frozen=True)
class VisibilityConfig(Section):
    twilight_deg: float = setting(-18.0, "sun altitude at or below which a slot is dark (deg)",
                                  lo=-90.0, hi=90.0)
    min_altitude_deg: float = setting(30.0, "lowest usable field altitude (deg, inclusive)",
                                      lo=-90.0, hi=90.0)
    max_airmass: float = setting(0.0, "highest usable airmass sec(z); 0 = no airmass limit",
                                 lo=0.0, hi=100.0)
    min_moon_separation_deg: float = setting(30.0, "closest usable field-moon distance (deg); "
                                             "0 = no limit", lo=0.0, hi=180.0)
    moon_illumination_min: float = setting(0.0, "lowest usable moon illuminated fraction",
                                           lo=0.0, hi=1.0)
    moon_illumination_max: float = setting(1.0, "highest usable moon illuminated fraction",
                                           lo=0.0, hi=1.0)
    moon_up: str = setting("any", "moon position required: any, up (alt >= 0) or down",
                           choices=("any", "up", "down"))
    astroplan_constraints: tuple[ConstraintEntry, ...] = setting(
        (), "astroplan constraints ANDed in, a list of {class: AltitudeConstraint, min: 45}: "
        "the core's own fold into the limits above, others astroplan evaluates "
        "(docs/constraints.md)",
        item=ConstraintEntry.parse)

    def __post_init__(self) -> None:
        super().__post_init__()
        if 0.0 < self.max_airmass < 1.0:
            raise InputError("max_airmass must be 0 (off) or >= 1", source="max_airmass",
                             value=self.max_airmass)
        if self.moon_illumination_min > self.moon_illumination_max:
            raise InputError("moon_illumination_min exceeds moon_illumination_max",
                             source="moon_illumination_min", value=self.moon_illumination_min)
        self.resolved  # noqa: B018 -- refuse a bad fold on loading, not at the first plan

    @cached_property
    def resolved(self) -> VisibilityConfig:
        """This config with every entry the core vectorises folded into its own limits.

        Its ``astroplan_constraints`` keeps only the entries astroplan evaluates. Folding takes
        the stricter bound; an entry that cannot fold (a moon-up illumination window while
        ``moon_up`` is down, or windows that do not overlap) is left to astroplan.
        """
        if not self.astroplan_constraints:
            return self
        values = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        rest = []
        for entry in self.astroplan_constraints:
            limits = entry.core_limits()
            folded = None if limits is None else fold(values, limits)
            if folded is None:
                rest.append(entry)
                continue
            try:
                VisibilityConfig(**{**folded, "astroplan_constraints": ()})
            except InputError as exc:
                raise InputError(f"{entry.label()} as the core's limit: {exc}",
                                 source="visibility.astroplan_constraints",
                                 value=entry.label()) from exc
            values = folded
        if len(rest) == len(self.astroplan_constraints):  # nothing folds: already resolved
            return self
        return VisibilityConfig(**{**values, "astroplan_constraints": tuple(rest)})

    @property
    def altitude_limit_deg(self) -> float:
        """The stricter of the altitude limit and the airmass limit (plane-parallel sec z)."""
        if self.max_airmass == 0.0:
            return self.min_altitude_deg
        return max(self.min_altitude_deg, math.degrees(math.asin(1.0 / self.max_airmass)))


def fold(values: dict[str, Any], limits: dict[str, Any]) -> dict[str, Any] | None:
    """``values`` (VisibilityConfig fields) tightened by an entry's ``limits``, or ``None``."""
    out = dict(values)
    for key, value in limits.items():
        if key in ("min_altitude_deg", "min_moon_separation_deg", "moon_illumination_min"):
            out[key] = max(out[key], value)
        elif key in ("twilight_deg", "moon_illumination_max"):
            out[key] = min(out[key], value)
        elif key == "max_airmass":
            out[key] = value if out[key] == 0.0 else min(out[key], value)
        elif key == "moon_up":
            if out[key] not in ("any", value):
                return None
            out[key] = value
    if out["moon_illumination_min"] > out["moon_illumination_max"]:
        return None
    return out


def compute_visibility(sites: Sequence[Site], fields: FieldCatalog, horizon: Horizon,
                       config: VisibilityConfig, *, forecast_open: np.ndarray | None = None,
                       ephemeris: Ephemeris | None = None,
                       quality: QualityCut | None = None) -> Visibility:
    """Mask [site, field, slot], mean 1/airmass [site, field, block], dark+open [site, slot].

    With ``quality`` (the planner's) a slot is also dropped where a visit at its middle would
    fail the cut at the median seeing (:func:`drop_poor`); ``telescope_time`` does not change.
    """
    names = tuple(s.name for s in sites)
    n_slots = horizon.n_slots
    if ephemeris is None:
        ephemeris = compute_ephemeris(sites, horizon)
    elif ephemeris.site_names != names or ephemeris.horizon != horizon:
        raise InputError("ephemeris was computed for other sites or another horizon",
                         source="ephemeris", value=ephemeris.site_names)
    is_open = check_forecast(forecast_open, (len(sites), n_slots))
    limits = Limits.of(config, 0.5 * horizon.slot_s)
    dark = whole_slot(limits.dark(np.sin(np.radians(ephemeris.sun_alt_deg))))
    telescope_time = dark & is_open
    usable = telescope_time & whole_slot(moon_ok(ephemeris, limits))
    weights, at_nodes = field_nodes(fields, ephemeris.t_unix)
    n, n_coeff = weights.shape[0], at_nodes.shape[1]
    # chunks of whole products of `rows` fields, zero rows appended to fill the last one
    rows = min(2 ** int(math.log2(max(1, SINGLE_THREAD_PRODUCT // (3 * n * n_coeff)))),
               FIELD_CHUNK)
    chunk = min(FIELD_CHUNK, rows * -(-len(fields) // rows))
    at_nodes = np.concatenate([at_nodes, np.zeros((-len(fields) % chunk, n_coeff))])
    moon = astro.unit_vectors(np.radians(ephemeris.moon_ra_deg),
                              np.radians(ephemeris.moon_dec_deg))  # [site, sample, 3]
    mask = np.zeros((len(sites), len(fields), n_slots), dtype=bool)
    inv_airmass = np.zeros((len(sites), len(fields), horizon.n_blocks))
    entries = config.resolved.astroplan_constraints
    # Work arrays reused by every chunk: a fresh multi-megabyte array per chunk would cost
    # more in page faults than the arithmetic done in it.
    product_buffer = np.empty(chunk * 3 * n)
    sin_alt_buffer = np.empty(chunk * n)
    ok_buffer = np.empty(2 * chunk * n, bool)
    picked = np.empty_like(at_nodes)
    for s in range(len(sites)):
        # The samples read: the edges and middles of the slots the site can use at all (the
        # mask stays False in the others, and the airmass mean reads visible slots only).
        slots = np.flatnonzero(usable[s])
        if slots.size == 0:
            continue
        samples = np.unique(np.concatenate([2 * slots, 2 * slots + 1, 2 * slots + 2]))
        m = samples.shape[0]
        runs = slot_runs(slots)
        # Only the fields that can rise above the altitude limit at some sample (about half
        # of them at the defaults) are evaluated; the others' rows stay False and 0.
        kept = np.flatnonzero(reachable(
            at_nodes, ephemeris.horizon_matrix[s][samples, 2], weights[samples], runs, rows,
            limits.sin_alt_min - abs(ephemeris.diurab[s]), 0.5 * horizon.slot_s)[:len(fields)])
        if kept.size == 0:
            continue
        np.take(at_nodes, kept, axis=0, out=picked[:kept.size])
        picked[kept.size:] = 0.0
        # Rows east and up of the horizon matrix and the moon, times the interpolation
        # weights: one (node x 3, 3 x sample) matrix maps the node vectors of a field to its
        # east and up components and the cosine of its moon separation at those samples.
        frame = np.concatenate([ephemeris.horizon_matrix[s][samples, 1:],
                                moon[s][samples, None, :]], axis=1)
        basis = np.einsum("tqi,tn->qtni", frame, weights[samples]).reshape(3 * m, n_coeff).T
        extra = (astroplan_mask(sites[s], fields, entries, ephemeris.t_unix[samples])
                 if entries else None)  # astroplan's verdict at the same instants
        product = product_buffer[:chunk * 3 * m].reshape(chunk, 3 * m)
        sin_alt = sin_alt_buffer[:chunk * m].reshape(chunk, m)
        ok, sep_ok = ok_buffer[:2 * chunk * m].reshape(2, chunk, m)
        visible = np.empty((chunk, slots.size), bool)
        middle = np.searchsorted(samples, 2 * slots + 1)
        slot_block = slots // horizon.slots_per_block
        if quality is not None:  # the moon's light at each usable slot's middle
            moon_light = quality.moon_light(ephemeris.moon_alt_deg[s][2 * slots + 1],
                                            ephemeris.moon_illumination[2 * slots + 1])
        for lo in range(0, kept.size, chunk):
            these = kept[lo:lo + chunk]
            k = these.shape[0]
            whole = -(-k // rows) * rows
            np.matmul(picked[lo:lo + whole].reshape(-1, rows, n_coeff), basis,
                      out=product[:whole].reshape(-1, rows, 3 * m))
            east, up, cos_sep = product[:k, :m], product[:k, m:2 * m], product[:k, 2 * m:]
            # The frame is a rotation, so with the diurnal aberration d (< 1.6e-6) added to
            # east, |h| = sqrt(1 + 2 d east + d^2) = 1 + d east to 1e-12, and
            # sin(alt) = up / |h| = up - d up east (no north component needed).
            here = sin_alt[:k]
            np.multiply(up, east, out=here)
            here *= -ephemeris.diurab[s]
            here += up
            limits.altitude(here, out=ok[:k])
            ok[:k] &= limits.separation(cos_sep, out=sep_ok[:k])
            if extra is not None:
                ok[:k] &= extra[these]
            seen = visible[:k]
            for _, length, position, column in runs:  # a slot passes at 3 samples
                edges = ok[:k, position:position + 2 * length + 1]
                run = seen[:, column:column + length]
                np.logical_and(edges[:, 0:-1:2], edges[:, 1::2], out=run)
                run &= edges[:, 2::2]
            if quality is not None:
                drop_poor(seen, here, cos_sep, middle, moon_light, quality)
            for first, length, _, column in runs:
                mask[s, these, first:first + length] = seen[:, column:column + length]
            inv_airmass[s, these] = block_mean_sin(here, seen, middle, slot_block,
                                                   horizon.n_blocks)
    return Visibility(horizon, names, fields.ids.copy(), mask, inv_airmass, telescope_time)


def drop_poor(seen: np.ndarray, sin_alt: np.ndarray, cos_sep: np.ndarray, middle: np.ndarray,
              moon_light: np.ndarray, quality: QualityCut) -> None:
    """Clear the cells of ``seen`` [field, column] whose slot middle fails ``quality``'s cut.

    ``sin_alt``, ``cos_sep`` [field, sample position] as in :func:`compute_visibility`,
    ``middle[column]`` the slot's middle sample position, ``moon_light[column]``
    :meth:`.QualityCut.moon_light` there. Only slots with the moon up are looked at: with it
    down the sky is dark, and a dark visit above the planning altitude (at least the cut's
    floor) passes. One point per slot is enough for a preference the weather will blur
    anyway; the constraints proper are checked over the whole slot.
    """
    columns = np.flatnonzero(moon_light > 0.0)
    if columns.size == 0:
        return
    field, j = np.nonzero(seen[:, columns])
    column = columns[j]
    at = middle[column]
    poor = ~quality.passes(sin_alt[field, at], cos_sep[field, at], moon_light[column])
    seen[field[poor], column[poor]] = False


def slot_runs(slots: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Runs of consecutive ``slots`` (sorted): (first slot, length, sample position, column).

    A run of slots has consecutive samples: its slot ``j`` reads sample positions ``p + 2j``
    (edge), ``p + 2j + 1`` (middle) and ``p + 2j + 2`` (edge) of the site's sorted samples,
    where ``p`` = 2 x the slots before the run + the runs before it (each run adds one edge
    sample of its own). ``column`` is the run's first index in ``slots``.
    """
    starts = np.flatnonzero(np.diff(slots, prepend=-2) != 1)
    lengths = np.diff(starts, append=slots.shape[0])
    return [(int(slots[j]), int(n), 2 * int(j) + r, int(j))
            for r, (j, n) in enumerate(zip(starts, lengths, strict=True))]


def reachable(at_nodes: np.ndarray, up: np.ndarray, weights: np.ndarray,
              runs: list[tuple[int, int, int, int]], rows: int, sin_alt_min: float,
              sample_s: float) -> np.ndarray:
    """Per field (of ``at_nodes``): may it pass the altitude limit at some of a site's samples.

    ``up[t]``, ``weights[t]``: the horizon matrix's up row and the node weights at the site's
    samples, whose runs are ``runs`` (:func:`slot_runs`), ``sample_s`` apart. sin(altitude)
    is evaluated only every :data:`REACH_STRIDE` samples of each run and at its end; between
    them it cannot exceed the larger neighbour by more than :func:`.constraints.margin` of
    their spacing. So a field whose bound stays below ``sin_alt_min`` (the limit less the
    diurnal aberration term the exact pass adds) fails at every sample: its mask row is all
    False, and skipping it changes nothing. A bound, not a verdict: False only when certain.
    """
    positions = np.unique(np.concatenate(
        [np.append(np.arange(p, p + 2 * n, REACH_STRIDE), p + 2 * n) for _, n, p, _ in runs]))
    basis = np.einsum("ti,tn->nit", up[positions], weights[positions]).reshape(-1, positions.size)
    best = np.matmul(at_nodes.reshape(-1, rows, basis.shape[0]), basis).max(axis=2).ravel()
    return best + margin(REACH_STRIDE * sample_s) >= sin_alt_min


def block_mean_sin(sin_alt: np.ndarray, visible: np.ndarray, middle: np.ndarray,
                   slot_block: np.ndarray, n_blocks: int) -> np.ndarray:
    """[field, block] mean sine of the float32 altitude at the visible slot middles, 0 if none.

    ``sin_alt[field, position]`` at the site's samples, ``visible[field, column]`` per usable
    slot, ``middle[column]`` its middle's sample position, ``slot_block[column]`` its block.
    Only visible slots are evaluated (~a fifth of the usable ones at the defaults). The sine
    of the float32 altitude is what the planner read when the altitude was kept per slot, and
    the sums run in slot order from 0, as numpy's sum over a block's slots does, skipping only
    the zeros of invisible slots: bit for bit :func:`mean_over_visible` of those sines, so
    plans do not change (see the module's docstring).
    """
    n_fields, n_columns = visible.shape
    field, column = np.divmod(np.flatnonzero(visible), n_columns)  # 3x a 2-d np.nonzero here
    at = sin_alt.ravel()[field * sin_alt.shape[1] + middle[column]]
    alt = np.degrees(np.arcsin(np.clip(at, -1.0, 1.0)), out=np.empty(field.shape[0], np.float32))
    sines = np.sin(np.radians(alt, out=alt), out=alt)
    cell = field * n_blocks + slot_block[column]
    total = np.bincount(cell, weights=sines, minlength=n_fields * n_blocks)
    count = np.bincount(cell, minlength=n_fields * n_blocks)
    return (total / np.maximum(count, 1)).reshape(n_fields, n_blocks)


def mean_over_visible(values: np.ndarray, visible: np.ndarray, slots_per_block: int) -> np.ndarray:
    """[..., slot] -> [..., block]: mean of ``values`` over each block's visible slots (0 if none).

    A horizon is whole blocks (:class:`.Horizon` checks it), so the slots reshape to blocks.
    """
    shape = (*values.shape[:-1], values.shape[-1] // slots_per_block, slots_per_block)
    seen = visible.reshape(shape)
    total = np.where(seen, values.reshape(shape), 0.0).sum(axis=-1, dtype=np.float64)
    return total / np.maximum(seen.sum(axis=-1), 1)


def whole_slot(ok: np.ndarray) -> np.ndarray:
    """[..., sample] -> [..., slot]: a slot passes when its two edges and its middle pass."""
    return ok[..., 0:-1:2] & ok[..., 1::2] & ok[..., 2::2]


def field_nodes(fields: FieldCatalog, t_unix: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Geocentric CIRS unit vectors at nodes <= 1 day apart, and the samples' weights on them.

    ``weights[sample, node]`` interpolates linearly (two non-zero per sample, summing to 1);
    ``at_nodes[field, 3 * node + axis]``. A field's vector at sample ``t`` is ``weights[t]``
    applied to its node vectors, so the interpolation folds into the per-site product instead
    of a [sample, 3, field] array of interpolated vectors.
    """
    n_nodes = max(2, math.ceil((t_unix[-1] - t_unix[0]) / NODE_SPACING_S) + 1)
    nodes = np.linspace(t_unix[0], t_unix[-1], n_nodes)
    at_nodes = astro.cirs_vectors(fields.ra_deg[:, None], fields.dec_deg[:, None],
                                  astro.time_scales(nodes[None, :]))  # [field, node, 3]
    k = np.clip(np.searchsorted(nodes, t_unix, side="right") - 1, 0, n_nodes - 2)
    w = (t_unix - nodes[k]) / (nodes[k + 1] - nodes[k])
    weights = np.zeros((t_unix.shape[0], n_nodes))
    rows = np.arange(t_unix.shape[0])
    weights[rows, k] = 1.0 - w
    weights[rows, k + 1] = w
    return weights, at_nodes.reshape(len(fields), 3 * n_nodes)


def moon_ok(ephemeris: Ephemeris, limits: Limits) -> np.ndarray:
    """[site, sample]: illumination inside the window and the moon where ``moon_up`` wants it."""
    phase = limits.moon_phase(ephemeris.moon_illumination)[None, :]
    return phase & limits.moon_position(np.sin(np.radians(ephemeris.moon_alt_deg)))


def check_forecast(forecast_open: np.ndarray | None, shape: tuple[int, int]) -> np.ndarray:
    if forecast_open is None:
        return np.ones(shape, dtype=bool)
    is_open = np.asarray(forecast_open)
    if is_open.shape != shape or is_open.dtype != bool:
        raise InputError(f"forecast_open must be a bool array of shape {shape}",
                         source="forecast_open", value=f"{is_open.dtype}{list(is_open.shape)}")
    return is_open
