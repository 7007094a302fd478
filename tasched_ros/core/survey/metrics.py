"""The paper's survey metrics (section 5.2) and the constraint audit of executed observations.

Interpretations where the paper is vague are argued in ``docs/metrics.md``:

* UNO, UCOT: population std (``np.std``) over *all* survey fields, never-observed ones
  counting 0 -- a field the survey never reached is the worst non-uniformity.
* UC: std of all intervals (start of an observation minus end of the same field's previous
  one), pooled over fields, over every horizon so far (cumulative, as UNO, UCOT and TAR are);
  n/a (NaN) below two intervals, where a std says nothing. Beside it, the spread of the
  per-field mean intervals, the other reading of the paper's sentence.
* Only good observations count (COMPLETED with ``quality_ok``): a poor image is not an
  observation of the field for the survey (the paper removes them, Fig. 9); they are counted.
* TAR: allocated telescope time over the telescope time in which at least one field was
  observable: per site, telescopes x slots with ``telescope_time`` and any field's ``mask``.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..errors import InputError
from ..model import ObservationTask, Outcome, SchedulingBlock, Visibility
from .audit import AuditSky, count_violations, horizon_of
from .ledger import ObservationTable, lookup


def field_index(field_ids: np.ndarray, observed: np.ndarray) -> np.ndarray:
    """Position of each observed field in the survey's ``field_ids``; strangers are refused."""
    at, known = lookup(np.asarray(field_ids, dtype=np.int64), observed)
    if not known.all():
        bad = int(observed[~known][0])
        raise InputError(f"observation of field {bad}, which is not in the survey",
                         source="field_ids", value=bad)
    return at


def per_field_totals(table: ObservationTable,
                     field_ids: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(number of observations, observed seconds) per survey field."""
    idx = field_index(field_ids, table.field_id)
    n = np.asarray(field_ids).shape[0]
    counts = np.bincount(idx, minlength=n)
    seconds = np.bincount(idx, weights=table.end - table.start, minlength=n)
    return counts, seconds


def cadence_intervals(table: ObservationTable) -> tuple[np.ndarray, np.ndarray]:
    """(field, seconds) of each observation's start minus the end of its field's previous one.

    Previous by start time (then end), over every row given, whatever horizon it lies in.
    """
    order = np.lexsort((table.end, table.start, table.field_id))
    fid = table.field_id[order]
    same = fid[1:] == fid[:-1]
    return fid[1:][same], (table.start[order][1:] - table.end[order][:-1])[same]


@dataclass(frozen=True)
class Cadence:
    """The paper's UC (section 5.2) in two readings, each with the count it rests on."""

    uc_s: float  # std of every interval, pooled over fields (NaN below 2 intervals)
    n_intervals: int
    field_mean_std_s: float  # std over fields of each field's mean interval (NaN below 2)
    n_fields: int  # fields with at least one interval


def cadence(table: ObservationTable) -> Cadence:
    fid, gaps = cadence_intervals(table)
    ids, index = np.unique(fid, return_inverse=True)
    means = np.bincount(index, weights=gaps, minlength=ids.size) / np.bincount(index)
    return Cadence(_spread(gaps), int(gaps.size), _spread(means), int(ids.size))


def by_start(visibilities: Iterable[Visibility]) -> list[Visibility]:
    return sorted(visibilities, key=lambda v: v.horizon.start)


def _std(values: np.ndarray) -> float:
    return float(np.std(values)) if values.size else float("nan")


def _spread(values: np.ndarray) -> float:
    """Population std of at least two values; NaN (reported "n/a") for fewer."""
    return float(np.std(values)) if values.size >= 2 else float("nan")


# -- time allocated ratio -----------------------------------------------------------------

def available_time_s(visibilities: Iterable[Visibility],
                     n_telescopes: Mapping[str, int]) -> dict[str, float]:
    """Per site: telescopes x seconds of slots open to observing with some field visible."""
    out: dict[str, float] = {}
    for vis in visibilities:
        open_slots = (vis.telescope_time & vis.mask.any(axis=1)).sum(axis=1)
        for site, n_slots in zip(vis.site_names, open_slots.tolist(), strict=True):
            seconds = n_telescopes.get(site, 0) * n_slots * vis.horizon.slot_s
            out[site] = out.get(site, 0.0) + seconds
    return out


def _sum_by_site(sites: Sequence[str], seconds: np.ndarray) -> dict[str, float]:
    names, inverse = np.unique(np.asarray(sites, dtype=str), return_inverse=True)
    totals = np.bincount(inverse.ravel(), weights=seconds, minlength=names.size)
    return dict(zip(names.tolist(), totals.tolist(), strict=True))


def planned_allocation_s(blocks: Sequence[SchedulingBlock], slot_s: float) -> dict[str, float]:
    """Per site: telescope-seconds a global plan allocates (its blocks' visible slots)."""
    seconds = np.array([b.n_telescopes * len(b.visible_slots) * slot_s for b in blocks])
    return _sum_by_site([b.site for b in blocks], seconds)


def task_allocation_s(tasks: Iterable[ObservationTask]) -> dict[str, float]:
    """Per site: telescope-seconds of dispatched, non-reserve tasks."""
    planned = [t for t in tasks if not t.reserve]
    return _sum_by_site([t.site for t in planned], np.array([t.end - t.start for t in planned]))


def executed_allocation_s(table: ObservationTable,
                          visibilities: Sequence[Visibility]) -> dict[str, float]:
    """Per site: telescope-seconds of COMPLETED observations, clipped to the horizons."""
    visibilities = by_start(visibilities)
    done = table.completed()
    ends = np.array([v.horizon.end for v in visibilities] + [np.inf])
    h = horizon_of(done.start, done.start, visibilities)
    seconds = np.where(h >= 0, np.minimum(done.end, ends[h]) - done.start, 0.0)
    return _sum_by_site(done.site, seconds)


@dataclass(frozen=True)
class TimeAllocation:
    """TAR overall and per site (NaN where a site had no available time)."""

    tar: float
    by_site: dict[str, float]
    allocated_s: float
    available_s: float


def time_allocated_ratio(allocated_s: Mapping[str, float],
                         available_s: Mapping[str, float]) -> TimeAllocation:
    by_site = {s: (allocated_s.get(s, 0.0) / a if a > 0 else float("nan"))
               for s, a in available_s.items()}
    total_alloc = float(sum(allocated_s.get(s, 0.0) for s in available_s))
    total_avail = float(sum(available_s.values()))
    tar = total_alloc / total_avail if total_avail > 0 else float("nan")
    return TimeAllocation(tar, by_site, total_alloc, total_avail)


# -- the summary ----------------------------------------------------------------------------

@dataclass(frozen=True)
class SurveyMetrics:
    """One column of the paper's Tables 2-6 (times in minutes; NaN where undefined)."""

    uno: float
    ucot_min: float
    uc_min: float
    tar: float
    airmass_median: float
    airmass_std: float
    m5_median: float
    m5_std: float
    n_observations: int  # good ones: COMPLETED with quality_ok
    n_violations: int
    n_uc_intervals: int
    uc_field_mean_std_min: float
    n_uc_fields: int
    n_poor: int  # COMPLETED without quality_ok, left out of every metric
    tar_by_site: dict[str, float] = field(default_factory=dict)

    def as_row(self) -> dict[str, str]:
        return {
            "Airmass": f"{_num(self.airmass_median)}, {_num(self.airmass_std)}",
            "Limiting Magnitude": f"{_num(self.m5_median)}, {_num(self.m5_std)}",
            "UNO": _num(self.uno),
            "UCOT": _num(self.ucot_min),
            "UC": _num(self.uc_min),
            "UC intervals": str(self.n_uc_intervals),
            "UC field means": _num(self.uc_field_mean_std_min),
            "TAR": "n/a" if not np.isfinite(self.tar) else f"{100.0 * self.tar:.2f}%",
            "Observations": str(self.n_observations),
            "Poor": str(self.n_poor),
            "Violations": str(self.n_violations),
        }


def _num(value: float) -> str:
    return f"{value:.2f}" if np.isfinite(value) else "n/a"


def _median_std(values: np.ndarray) -> tuple[float, float]:
    finite = values[np.isfinite(values)]
    return (float(np.median(finite)), _std(finite)) if finite.size else (np.nan, np.nan)


def good_observations(table: ObservationTable) -> ObservationTable:
    """COMPLETED with ``quality_ok``: what the survey got, and all the metrics count."""
    return table.select((table.outcome == Outcome.COMPLETED) & table.quality_ok)


def survey_metrics(table: ObservationTable, field_ids: np.ndarray,
                   visibilities: Sequence[Visibility], n_telescopes: Mapping[str, int], *,
                   allocated_s: Mapping[str, float] | None = None,
                   sky: AuditSky | None = None) -> SurveyMetrics:
    """Metrics of the good observations of ``table`` (cumulative over the given horizons).

    TAR uses the executed time unless ``allocated_s`` (e.g. :func:`planned_allocation_s`)
    is given. Violations: :func:`.audit.find_violations` on every non-skipped row, each
    constraint at every instant from the sky (``sky``: the run's sites, fields and
    visibility config; without it only the horizon and overlap rules are checked).
    """
    visibilities = by_start(visibilities)
    done = good_observations(table)
    counts, seconds = per_field_totals(done, field_ids)
    uc = cadence(done)
    if allocated_s is None:
        allocated_s = executed_allocation_s(done, visibilities)
    tar = time_allocated_ratio(allocated_s, available_time_s(visibilities, n_telescopes))
    x_med, x_std = _median_std(done.airmass)
    m5_med, m5_std = _median_std(done.m5)
    return SurveyMetrics(
        uno=_std(counts), ucot_min=_std(seconds) / 60.0, uc_min=uc.uc_s / 60.0,
        tar=tar.tar, airmass_median=x_med, airmass_std=x_std, m5_median=m5_med, m5_std=m5_std,
        n_observations=len(done), n_violations=count_violations(table, visibilities, sky),
        n_uc_intervals=uc.n_intervals, uc_field_mean_std_min=uc.field_mean_std_s / 60.0,
        n_uc_fields=uc.n_fields, n_poor=int(np.count_nonzero(
            (table.outcome == Outcome.COMPLETED) & ~table.quality_ok)),
        tar_by_site=tar.by_site)
