"""One site through one horizon, offline: execute queues, react to faults and the dome.

An event loop over the moments that change the site (a telescope fails or returns, the dome
closes or opens): before each event every telescope runs the tasks that start before it; the
event then goes through the same reassignment functions the site-scheduler node calls.
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass, field, replace

import numpy as np

from ..model import Fault, ObservationRecord, ObservationTask
from ..sky.photometry import DEFAULT_QUALITY, QualityConfig
from ..telescope.execution import Conditions, Mount, SkyLimits
from ..telescope.session import run_queue
from .dispatch import SiteQueues
from .reassign import close_site, reassign, reopen, restore

# Order of simultaneous events: returns before failures, the dome last.
_UP, _DOWN, _OPEN, _CLOSE, _END = range(5)


@dataclass
class SiteRun:
    state: SiteQueues
    records: list[ObservationRecord] = field(default_factory=list)
    missed: list[ObservationTask] = field(default_factory=list)
    mounts: dict[str, Mount] = field(default_factory=dict)


def site_events(state: SiteQueues, faults: Sequence[Fault],
                dome_open: np.ndarray | None) -> list[tuple[float, int, str]]:
    """(time, kind, telescope) of every change during the horizon, in order."""
    h = state.horizon
    events = [(f.start, _DOWN, f.telescope) for f in faults if f.site == state.site.name]
    events += [(f.end, _UP, f.telescope) for f in faults
               if f.site == state.site.name and f.end < h.end]
    if dome_open is not None:
        change = np.flatnonzero(np.diff(dome_open.astype(np.int8), prepend=1))
        events += [(h.start + i * h.slot_s, _OPEN if dome_open[i] else _CLOSE, "")
                   for i in change.tolist()]
    return sorted(e for e in events if h.start <= e[0] < h.end) + [(h.end, _END, "")]


def run_site(state: SiteQueues, conditions_at: Callable[[float], Conditions], *,
             faults: Sequence[Fault] = (), dome_open: np.ndarray | None = None,
             limits: SkyLimits | None = None,
             quality: QualityConfig = DEFAULT_QUALITY) -> SiteRun:
    """Execute ``state``'s queues through the horizon; ``dome_open[slot]`` is the actual dome.

    Every exposure is checked against ``limits`` (see :func:`run_queue`).
    """
    start = Mount(free_at=state.horizon.start)
    run = SiteRun(state, mounts={t.name: replace(start) for t in state.site.telescopes})
    done: set[str] = set()
    for t, kind, who in site_events(state, faults, dome_open):
        for telescope in state.site.telescopes:
            name = telescope.name
            if name not in run.state.available:
                continue
            aborts = kind == _CLOSE or (kind == _DOWN and who == name)
            reason = "dome closed" if kind == _CLOSE else f"telescope {name} fault"
            run.records += run_queue(state.site, telescope, run.state.queues.get(name, ()),
                                     conditions_at, run.mounts[name], done, until=t,
                                     abort_at=t if aborts else None, abort_reason=reason,
                                     limits=limits, quality=quality)
        if kind == _DOWN and who in run.state.available:
            change = reassign(run.state, who, t)
            run.state, run.missed = change.queues, run.missed + change.missed
        elif kind == _UP and who not in run.state.available:
            run.state = restore(run.state, who, t)
        elif kind == _CLOSE:
            change = close_site(run.state, t)
            run.state, run.missed = change.queues, run.missed + change.missed
        elif kind == _OPEN:
            run.state = reopen(run.state, t)
    return run
