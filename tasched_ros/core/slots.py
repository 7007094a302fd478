"""Arithmetic on a horizon's slot grid, shared by every level: boundaries, ranges, runs.

Windows everywhere in the core are whole slots; these helpers convert between slot indices and
UTC POSIX seconds and find the contiguous runs of a per-slot mask.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .model import Horizon, ObservationTask


def slot_time(horizon: Horizon, slot: int) -> float:
    """UTC POSIX seconds of slot boundary ``slot``."""
    return horizon.start + int(slot) * horizon.slot_s


def first_slot(horizon: Horizon, now: float) -> int:
    """First slot boundary at or after ``now`` (a task in progress restarts there)."""
    k = np.ceil((now - horizon.start) / horizon.slot_s - 1e-9)
    return int(np.clip(k, 0, horizon.n_slots))


def slot_range(horizon: Horizon, task: ObservationTask) -> slice:
    """The slots a task window covers."""
    s0 = int(round((task.start - horizon.start) / horizon.slot_s))
    s1 = int(round((task.end - horizon.start) / horizon.slot_s))
    return slice(max(s0, 0), min(s1, horizon.n_slots))


def visible_run(horizon: Horizon, visible_slots: Sequence[int], first: int) -> tuple[int, int]:
    """Longest contiguous run [lo, hi) of ``visible_slots`` at or after slot ``first``."""
    mask = np.zeros(horizon.n_slots, dtype=bool)
    mask[np.asarray(visible_slots, dtype=np.int64)] = True
    mask[:first] = False
    lo, hi = longest_runs(mask[None, :])
    return int(lo[0]), int(hi[0])


def longest_runs(mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per row, [start, stop) of the longest run of True (earliest on ties; 0, 0 when none)."""
    rows, n = mask.shape
    padded = np.zeros((rows, n + 2), dtype=np.int8)
    padded[:, 1:-1] = mask
    step = np.diff(padded, axis=1)
    r, begin = np.nonzero(step == 1)
    _, stop = np.nonzero(step == -1)
    lo = np.zeros(rows, dtype=np.int64)
    hi = np.zeros(rows, dtype=np.int64)
    if r.size:
        order = np.lexsort((begin, -(stop - begin), r))
        head = order[np.r_[True, r[order][1:] != r[order][:-1]]]
        lo[r[head]] = begin[head]
        hi[r[head]] = stop[head]
    return lo, hi
