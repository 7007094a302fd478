"""Seeded random telescope faults: the MTBF / MTTR model, for the simulator and the mock drivers.

Each telescope alternates between up and down (an alternating renewal process): up-times are
exponential with mean ``mtbf_h``, repair times exponential with mean ``mttr_h``, starting up at
the horizon start (the day's maintenance leaves every telescope working). Each telescope draws
from its own stream (seed, crc32 of ``site/telescope``), so the offline simulator, which draws
every telescope of the array, and a mock telescope driver, which draws only its own, get the
same outages; adding a telescope changes no other's.

Nobody plans with these: the offline site loop learns of a fault at its start, as the
site-scheduler node does from the driver's FAULT status (``core/site/site_run.py``).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..inputs.settings import Section, setting
from ..model import Fault, Horizon
from .weather import stream_rng

#: The stream index of faults in :func:`stream_rng` (weather uses 0 and 1).
FAULT_STREAM = 2


@dataclass(frozen=True)
class FaultConfig(Section):
    mtbf_h: float = setting(0.0, "mean time between failures of each telescope, hours of "
                            "horizon time (exponential up-times; 0: telescopes never fail)",
                            lo=0.0, hi=1e6)
    mttr_h: float = setting(1.0, "mean time to repair a failed telescope, hours (exponential)",
                            lo=1e-3, hi=1e4)

    @property
    def enabled(self) -> bool:
        return self.mtbf_h > 0.0


def simulate_faults(site_telescopes: Mapping[str, Sequence[str]], horizon: Horizon,
                    config: FaultConfig = FaultConfig(), seed: int = 0) -> list[Fault]:
    """Every telescope's outages over the horizon; the same seed gives the same faults.

    Sorted by (site, telescope, start); the last outage is clipped to the horizon end.
    """
    if not config.enabled:
        return []
    faults: list[Fault] = []
    for site, telescopes in site_telescopes.items():
        for tel in telescopes:
            rng = stream_rng(seed, f"{site}/{tel}", FAULT_STREAM)
            start, end = _outages(rng, horizon, 3600.0 * config.mtbf_h, 3600.0 * config.mttr_h)
            faults += [Fault(site, tel, a, b) for a, b in zip(start.tolist(), end.tolist(),
                                                              strict=True)]
    return faults


def _outages(rng: np.random.Generator, horizon: Horizon, up_s: float,
             down_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(starts, ends) of the outages starting in the horizon, from alternating draws.

    Draws (up, down) pairs in batches until their sum passes the horizon end; a batch extends
    the stream, so the outages do not depend on the batch size.
    """
    batch = 4 + 2 * math.ceil(horizon.duration_s / (up_s + down_s))
    pairs = np.empty((0, 2))
    while pairs.sum() <= horizon.duration_s:
        pairs = np.vstack([pairs, rng.standard_exponential((batch, 2)) * (up_s, down_s)])
    ends = horizon.start + np.cumsum(pairs.sum(axis=1))
    starts = ends - pairs[:, 1]
    keep = starts < horizon.end
    return starts[keep], np.minimum(ends[keep], horizon.end)


@dataclass(frozen=True)
class FaultEvent:
    """A telescope going out of service (``down``) or coming back, at ``at``."""

    at: float
    site: str
    telescope: str
    down: bool

    def taken_in(self, telescopes_available: Collection[str]) -> bool:
        """Whether a SiteReport listing ``telescopes_available`` shows the site reacted.

        Out: the telescope is no longer listed. Back: it is listed again, or nothing is (the
        dome is closed or every telescope is out: no other telescope is observing either).
        """
        listed = self.telescope in telescopes_available
        return not listed if self.down else listed or not telescopes_available


def fault_events(faults: Sequence[Fault], horizon: Horizon) -> list[FaultEvent]:
    """Every fault's start and, inside the horizon, its end, in time order.

    A fault clipped at the horizon end has no end event: nothing is left to observe then.
    """
    events = [FaultEvent(f.start, f.site, f.telescope, True) for f in faults]
    events += [FaultEvent(f.end, f.site, f.telescope, False)
               for f in faults if f.end < horizon.end]
    return sorted(events, key=lambda e: (e.at, e.down))


@dataclass
class FaultSchedule:
    """One telescope's simulated faults as timed events, each handed out once.

    The mock driver asks it for the events its clock has passed: ``(instant, down)``, ``down``
    True at a fault's start and False at its end, in time order.
    """

    faults: tuple[Fault, ...] = ()
    handed: int = 0
    events: list[tuple[float, bool]] = field(init=False)

    def __post_init__(self) -> None:
        self.events = sorted([(f.start, True) for f in self.faults]
                             + [(f.end, False) for f in self.faults])

    def next_at(self) -> float | None:
        """The instant of the next event not handed out yet."""
        return self.events[self.handed][0] if self.handed < len(self.events) else None

    def due(self, now: float) -> list[tuple[float, bool]]:
        """The events at or before ``now`` not handed out yet."""
        times = np.array([t for t, _ in self.events])
        stop = int(np.searchsorted(times, now, side="right")) if times.size else 0
        out, self.handed = self.events[self.handed:stop], max(self.handed, stop)
        return out
