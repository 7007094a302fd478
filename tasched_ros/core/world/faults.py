"""Seeded random telescope faults: the MTBF / MTTR model, for the simulator and the mock drivers.

Each telescope alternates between up and down (an alternating renewal process): up-times are
exponential with mean ``mtbf_h``, repair times exponential with mean ``mttr_h``, starting up at
the horizon start (the day's maintenance leaves every telescope working). The means are the
``faults`` section's, or a telescope's own ``mtbf_h`` / ``mttr_h`` from the site table (an
older or a better-kept telescope: :func:`fault_rates`). Each telescope draws
from its own stream (seed, crc32 of ``site/telescope``), so the offline simulator, which draws
every telescope of the array, and a mock telescope driver, which draws only its own, get the
same outages; adding a telescope changes no other's.

Nobody plans with these: the offline site loop learns of a fault at its start, as the
site-scheduler node does from the driver's FAULT status (``core/site/site_run.py``).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..inputs.settings import Section, setting
from ..model import Fault, Horizon, Site, Telescope
from .weather import stream_rng

#: The stream index of faults in :func:`stream_rng` (weather uses 0 and 1).
FAULT_STREAM = 2


@dataclass(frozen=True)
class FaultConfig(Section):
    mtbf_h: float = setting(0.0, "mean time between failures of each telescope, hours of "
                            "horizon time (exponential up-times; 0: telescopes never fail); a "
                            "telescope's own mtbf_h in the site table overrides it",
                            lo=0.0, hi=1e6)
    mttr_h: float = setting(1.0, "mean time to repair a failed telescope, hours (exponential); "
                            "a telescope's own mttr_h in the site table overrides it",
                            lo=1e-3, hi=1e4)


def fault_rates(config: FaultConfig, telescope: Telescope) -> tuple[float, float]:
    """(mtbf_h, mttr_h) of ``telescope``: its own from the site table, else the section's."""
    return (config.mtbf_h if telescope.mtbf_h is None else telescope.mtbf_h,
            config.mttr_h if telescope.mttr_h is None else telescope.mttr_h)


def faults_modelled(config: FaultConfig, sites: Sequence[Site]) -> bool:
    """Whether any telescope of ``sites`` can fail (a positive MTBF of its own or the array's)."""
    return any(fault_rates(config, t)[0] > 0.0 for s in sites for t in s.telescopes)


def simulate_faults(sites: Sequence[Site], horizon: Horizon,
                    config: FaultConfig = FaultConfig(), seed: int = 0) -> list[Fault]:
    """Every telescope's outages over the horizon; the same seed gives the same faults.

    The offline simulator passes every site, a mock driver its own site with only itself:
    one telescope's outages depend on its name, its rates and the seed alone. Sorted by (site,
    telescope, start); the last outage is clipped to the horizon end.
    """
    faults: list[Fault] = []
    for site in sites:
        for tel in site.telescopes:
            mtbf_h, mttr_h = fault_rates(config, tel)
            if mtbf_h <= 0.0:
                continue
            rng = stream_rng(seed, f"{site.name}/{tel.name}", FAULT_STREAM)
            start, end = _outages(rng, horizon, 3600.0 * mtbf_h, 3600.0 * mttr_h)
            faults += [Fault(site.name, tel.name, a, b)
                       for a, b in zip(start.tolist(), end.tolist(), strict=True)]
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

    @property
    def label(self) -> str:
        return f"{self.site}/{self.telescope} {'fault' if self.down else 'repair'}"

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
