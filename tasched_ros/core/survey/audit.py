"""The constraint audit of executed observations, from the sky at their own instants.

Every observation that took telescope time (all outcomes but SKIPPED) is put on the sky at its
recorded start, its end and every <= :data:`MAX_STEP_S` between, and each sample is checked
against the raw thresholds of the run's :class:`VisibilityConfig` (sun below twilight, field
above the altitude/airmass limit, moon separation, moon phase window, moon up/down), with
positions from :mod:`..sky.constraints` -- never from the planning mask, so an exposure that
crosses a constraint between two slot samples, or a mask that is itself wrong, shows here.
The forecast is a planning input, not a sky constraint: the dome's real state is the
execution's to respect (a closing dome aborts the exposure). Also flagged: observations not
within one horizon, of a site or field the run does not know, and overlapping ones of one
telescope.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from ..model import FieldCatalog, Outcome, Site, Visibility
from ..sky.constraints import Limits, sample_sky
from ..sky.visibility import VisibilityConfig
from .ledger import ObservationTable, lookup

#: Longest gap between two audited instants of one observation.
MAX_STEP_S = 60.0
_EPS_S = 1e-6  # instants within a microsecond of a slot edge sit on it


#: What :class:`AuditSky` keeps of an audited observation: (site, field, start, end) ->
#: (:class:`Broken` flags, 0 if none; first breaking instant, NaN if none; it, described).
Verdicts = dict[tuple[str, int, float, float], tuple[int, float, str]]


@dataclass(frozen=True, eq=False)
class AuditSky:
    """What puts an observation on the sky: the run's sites, fields and constraints.

    ``verdicts`` keeps each audited observation's sky verdict, which depends on nothing but
    its site, field, start and end under these constraints: a run's metrics are cumulative,
    so after every horizon all its observations so far are audited again, and putting each on
    the sky once instead makes the audit of a run linear in its observations (the year
    experiment's per-horizon audit had grown to 40 s by week 52). It holds about as much as the
    observation table the metrics read anyway. One :class:`AuditSky` per run: the cache is only
    as valid as the sites, fields and config it was filled under.
    """

    sites: Sequence[Site]
    fields: FieldCatalog
    config: VisibilityConfig
    verdicts: Verdicts = field(default_factory=dict, repr=False)


@dataclass(eq=False)
class Violations:
    """Row indices (into the audited table) of observations breaking each rule.

    ``broken``: some audited instant breaks a constraint; ``flags`` (the union of
    :class:`..sky.constraints.Broken` over its instants), ``first_at`` (first breaking instant)
    and ``why`` (that instant, described) are aligned with it. ``outside``: not within one
    horizon; ``unknown``: site or field unknown to the run; ``overlap``: starts before an
    earlier observation of the same telescope ended (the later one is listed).
    """

    broken: np.ndarray
    flags: np.ndarray
    first_at: np.ndarray
    why: list[str]
    outside: np.ndarray
    unknown: np.ndarray
    overlap: np.ndarray

    @property
    def count(self) -> int:
        rows = np.concatenate([self.broken, self.outside, self.unknown, self.overlap])
        return int(np.unique(rows).size)

    def describe(self, table: ObservationTable, limit: int = 20) -> list[str]:
        def head(row: int) -> str:
            return (f"task {table.task_id[row]} field {table.field_id[row]} "
                    f"{table.site[row]}/{table.telescope[row]} "
                    f"{table.start[row]:.0f}..{table.end[row]:.0f}")

        lines = [f"broken: {head(r)}: {w}" for r, w in
                 zip(self.broken[:limit].tolist(), self.why[:limit], strict=False)]
        for kind in ("outside", "unknown", "overlap"):
            lines += [f"{kind}: {head(r)}" for r in getattr(self, kind)[:limit].tolist()]
        return lines


def horizon_of(start: np.ndarray, end: np.ndarray,
               visibilities: Sequence[Visibility]) -> np.ndarray:
    """Index of the horizon (``visibilities`` sorted by start) holding [start, end], or -1."""
    starts = np.array([v.horizon.start for v in visibilities] + [np.inf])
    ends = np.array([v.horizon.end for v in visibilities] + [-np.inf])
    h = np.searchsorted(starts, start + _EPS_S, side="right") - 1
    inside = (h >= 0) & (start >= starts[h] - _EPS_S) & (end <= ends[h] + _EPS_S)
    return np.where(inside, h, -1)


def audit_instants(start: np.ndarray, end: np.ndarray,
                   max_step_s: float = MAX_STEP_S) -> tuple[np.ndarray, np.ndarray]:
    """(row, instant) of each observation's start, end and evenly spaced instants between."""
    steps = np.maximum(1, np.ceil((end - start) / max_step_s - 1e-9)).astype(np.int64)
    row = np.repeat(np.arange(start.size), steps + 1)
    first = np.repeat(np.cumsum(steps + 1) - (steps + 1), steps + 1)
    k = np.arange(row.size) - first
    return row, start[row] + (end - start)[row] * k / steps[row]


def find_violations(table: ObservationTable, visibilities: Sequence[Visibility],
                    sky: AuditSky | None) -> Violations:
    """Audit every observation that took telescope time (all outcomes but SKIPPED).

    ``sky`` None audits the horizon and overlap rules only (synthetic tables off the sky).
    """
    visibilities = sorted(visibilities, key=lambda v: v.horizon.start)
    rows = np.flatnonzero(table.outcome != Outcome.SKIPPED)
    outside = rows[horizon_of(table.start[rows], table.end[rows], visibilities) < 0]
    none = np.zeros(0, np.intp)
    if sky is None:
        return Violations(none, np.zeros(0, np.int64), np.zeros(0), [], np.sort(outside), none,
                          _overlaps(table, rows))
    names = np.array([s.name for s in sky.sites], dtype=str)
    site_at, site_ok = lookup(names, table.site[rows].astype(str))
    field_at, field_ok = lookup(np.asarray(sky.fields.ids, np.int64), table.field_id[rows])
    known = site_ok & field_ok
    broken, flags, first_at, why = [], [], [], []
    for s in np.unique(site_at[known]).tolist():
        mine = known & (site_at == s)
        r = rows[mine]
        keys = list(zip([sky.sites[s].name] * r.size, table.field_id[r].tolist(),
                        table.start[r].tolist(), table.end[r].tolist(), strict=True))
        fresh = [k for k, key in enumerate(keys) if key not in sky.verdicts]
        if fresh:
            _audit_on_sky(sky, s, [keys[k] for k in fresh], field_at[mine][fresh])
        verdicts = [sky.verdicts[key] for key in keys]
        hit = np.flatnonzero([v[0] for v in verdicts])
        broken.append(r[hit])
        flags.append(np.array([verdicts[k][0] for k in hit.tolist()], np.int64))
        first_at.append(np.array([verdicts[k][1] for k in hit.tolist()], np.float64))
        why += [verdicts[k][2] for k in hit.tolist()]
    order = np.argsort(np.concatenate([none, *broken]), kind="stable")
    return Violations(
        broken=np.concatenate([none, *broken])[order],
        flags=np.concatenate([np.zeros(0, np.int64), *flags])[order],
        first_at=np.concatenate([np.zeros(0), *first_at])[order],
        why=[why[i] for i in order.tolist()],
        outside=np.sort(outside), unknown=np.sort(rows[~known]), overlap=_overlaps(table, rows))


def _audit_on_sky(sky: AuditSky, s: int, keys: Sequence[tuple[str, int, float, float]],
                  field_at: np.ndarray) -> None:
    """Put the observations ``keys`` of site ``s`` on the sky and file their verdicts.

    ``field_at``: each one's position in ``sky.fields``.
    """
    start, end = (np.array([key[i] for key in keys], np.float64) for i in (2, 3))
    which, t = audit_instants(start, end)
    samples = sample_sky(sky.sites[s], sky.fields.ra_deg[field_at][which],
                         sky.fields.dec_deg[field_at][which], t)
    per_sample = samples.broken(Limits.of(sky.config))
    n = len(keys)
    flags, first_at, why = np.zeros(n, np.int64), np.full(n, np.nan), [""] * n
    bad = np.flatnonzero(per_sample)
    if bad.size:
        hit, first = np.unique(which[bad], return_index=True)  # first bad instant per row
        flags[hit] = np.bitwise_or.reduceat(per_sample[bad], first)
        first_at[hit] = t[bad[first]]
        for k, i in zip(hit.tolist(), bad[first].tolist(), strict=True):
            why[k] = samples.describe(i, int(per_sample[i]), sky.config)
    for k, key in enumerate(keys):
        sky.verdicts[key] = (int(flags[k]), float(first_at[k]), why[k])


def _overlaps(table: ObservationTable, rows: np.ndarray) -> np.ndarray:
    if rows.size == 0:
        return rows
    scope = np.char.add(np.char.add(table.site[rows].astype(str), "/"),
                        table.telescope[rows].astype(str))
    _, group = np.unique(scope, return_inverse=True)
    order = np.lexsort((table.start[rows], group))
    g, start, end = group[order], table.start[rows][order], table.end[rows][order]
    span = float(end.max() - start.min()) + 1.0 if end.size else 1.0
    offset = g * span  # group-wise running maximum of earlier ends via one accumulate
    prior_end = np.maximum.accumulate(end - start.min() + offset) - offset + start.min()
    clash = (g[1:] == g[:-1]) & (start[1:] < prior_end[:-1] - _EPS_S)
    return np.sort(rows[order[1:][clash]])


def count_violations(table: ObservationTable, visibilities: Sequence[Visibility],
                     sky: AuditSky | None) -> int:
    return find_violations(table, visibilities, sky).count

