"""Domain objects shared by every scheduling level.

Plain data only: no ROS, no I/O. Instants are UTC POSIX seconds (float) so that they
convert losslessly enough to ``builtin_interfaces/Time`` and to astropy ``Time(format="unix")``.
Per-field quantities are numpy columns so that visibility and scoring broadcast.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from enum import IntEnum

import numpy as np


@dataclass(frozen=True)
class Telescope:
    """One telescope of a site; the numbers drive slew/overhead timing in dispatch and drivers."""

    name: str
    fov_deg: float = 3.0
    filters: tuple[str, ...] = ("g", "r", "i", "z")
    slew_rate_deg_s: float = 2.0
    readout_s: float = 10.0
    settle_s: float = 5.0
    #: its own fault model (site table), else None: the run config's ``faults`` section
    mtbf_h: float | None = None
    mttr_h: float | None = None


@dataclass(frozen=True)
class Site:
    """An observatory. ``name`` is ROS-safe: it is the node namespace ``/<name>``."""

    name: str
    label: str
    lon_deg: float
    lat_deg: float
    height_m: float
    telescopes: tuple[Telescope, ...]

    @property
    def n_telescopes(self) -> int:
        return len(self.telescopes)


@dataclass(frozen=True, eq=False)
class FieldCatalog:
    """Sky fields as columns (ids unique, ra/dec in degrees ICRS, priority >= 0)."""

    ids: np.ndarray
    ra_deg: np.ndarray
    dec_deg: np.ndarray
    priority: np.ndarray

    def __len__(self) -> int:
        return int(self.ids.shape[0])

    def index_of(self, field_id: int) -> int:
        hits = np.flatnonzero(self.ids == field_id)
        if hits.size == 0:
            raise KeyError(f"unknown field id {field_id}")
        return int(hits[0])

    def subset(self, index: np.ndarray) -> FieldCatalog:
        return FieldCatalog(self.ids[index], self.ra_deg[index], self.dec_deg[index],
                            self.priority[index])


@dataclass(frozen=True)
class Horizon:
    """The planning window: aligned 5-minute slots grouped into aligned scheduling blocks."""

    start: float
    duration_s: float = 86400.0
    slot_s: float = 300.0
    block_s: float = 1800.0

    def __post_init__(self) -> None:
        if self.slot_s <= 0 or self.block_s % self.slot_s or self.duration_s % self.block_s:
            raise ValueError(
                f"horizon needs slot_s > 0 dividing block_s dividing duration_s, got "
                f"slot_s={self.slot_s} block_s={self.block_s} duration_s={self.duration_s}"
            )

    @property
    def end(self) -> float:
        return self.start + self.duration_s

    @property
    def n_slots(self) -> int:
        return int(round(self.duration_s / self.slot_s))

    @property
    def slots_per_block(self) -> int:
        return int(round(self.block_s / self.slot_s))

    @property
    def n_blocks(self) -> int:
        return self.n_slots // self.slots_per_block

    def slot_starts(self) -> np.ndarray:
        return self.start + self.slot_s * np.arange(self.n_slots, dtype=np.float64)

    def slot_mids(self) -> np.ndarray:
        return self.slot_starts() + 0.5 * self.slot_s

    def block_start(self, block: int) -> float:
        return self.start + block * self.block_s


@dataclass(eq=False)
class Visibility:
    """When each field is observable from each site, on the horizon's slot grid.

    ``mask[s, f, t]`` is the conjunction of every predictable constraint (sun, altitude/airmass,
    moon, forecast). ``telescope_time[s, t]`` marks the slots in which the site could observe at
    all (dark and not forecast closed) -- TAR's denominator counts those in which at least one
    field is observable. ``inv_airmass[s, f, b]`` is the mean ``sin(altitude)`` (= 1 / airmass)
    at the middles of block ``b``'s visible slots, 0 where none: the airmass term's input, kept
    per block rather than as a per-slot altitude (:mod:`.sky.visibility` says why float64).
    """

    horizon: Horizon
    site_names: tuple[str, ...]
    field_ids: np.ndarray
    mask: np.ndarray
    inv_airmass: np.ndarray
    telescope_time: np.ndarray

    def block_lengths(self) -> np.ndarray:
        """Visible slots of each (site, field, block): the paper's 'length of SB'."""
        s, f, _ = self.mask.shape
        spb = self.horizon.slots_per_block
        nb = self.horizon.n_blocks
        slots = self.mask[:, :, : nb * spb].reshape(s, f, nb, spb).view(np.uint8)
        lengths = slots[..., 0].astype(np.int16)
        for k in range(1, spb):  # one add per slot: 2.7x faster than a sum over the short axis
            lengths += slots[..., k]
        return lengths


class Mode(IntEnum):
    SURVEY = 0
    FOLLOW_UP = 1


@dataclass(frozen=True)
class SchedulingBlock:
    """One field assigned by the global level to one site's scheduling block."""

    block_id: str
    field_id: int
    ra_deg: float
    dec_deg: float
    site: str
    block_index: int
    start: float
    end: float
    visible_slots: tuple[int, ...]
    priority: float
    score: float
    mode: Mode = Mode.SURVEY
    filter: str = "r"
    exposure_s: float = 30.0
    n_telescopes: int = 1


class SolveStatus(IntEnum):
    OPTIMAL = 0
    FEASIBLE = 1
    TIME_LIMIT_INCUMBENT = 2
    GREEDY_FALLBACK = 3
    INFEASIBLE = 4
    EMPTY = 5


@dataclass
class PlanStatistics:
    """How big the model was, how long each phase took, and how optimal the answer is."""

    n_sites: int = 0
    n_fields: int = 0
    n_slots: int = 0
    n_candidates: int = 0
    n_variables: int = 0
    n_constraints: int = 0
    n_assigned: int = 0
    objective: float = 0.0
    best_bound: float = 0.0
    gap: float = 0.0
    visibility_s: float = 0.0
    build_s: float = 0.0
    solve_s: float = 0.0
    solver: str = ""
    status: SolveStatus = SolveStatus.EMPTY
    detail: str = ""


@dataclass
class GlobalPlan:
    plan_id: str
    horizon: Horizon
    blocks: list[SchedulingBlock]
    stats: PlanStatistics
    #: Planned from the observations ended by then (``None``: the horizon start). A re-plan
    #: reads what was known when it was decided, before its horizon: reloaded after a restart,
    #: it ranks its reserves on that same history.
    history_until: float | None = None

    def for_site(self, site: str) -> list[SchedulingBlock]:
        return [b for b in self.blocks if b.site == site]


@dataclass(frozen=True)
class ObservationTask:
    """One entry of a telescope queue: observe ``field_id`` between ``start`` and ``end``."""

    task_id: str
    block_id: str
    field_id: int
    ra_deg: float
    dec_deg: float
    site: str
    telescope: str
    start: float
    end: float
    reserve: bool = False
    filter: str = "r"
    exposure_s: float = 30.0
    priority: float = 1.0
    mode: Mode = Mode.SURVEY


class Outcome(IntEnum):
    COMPLETED = 0
    FAILED = 1
    ABORTED = 2
    SKIPPED = 3


NS_PER_S = 1_000_000_000


def ns_parts(seconds: float) -> tuple[int, int]:
    """(sec, nanosec) of ``seconds``, rounded to whole nanoseconds as a ROS time carries it."""
    sec, nanosec = divmod(round(seconds * NS_PER_S), NS_PER_S)
    return int(sec), int(nanosec)


def on_ns_grid(seconds: float) -> float:
    """``seconds`` as it comes back from a ROS time message (non-finite values unchanged).

    Results and faults cross the wire as ``builtin_interfaces/Time``; held on this grid in the
    core, the offline run holds the very float the graph reads back. One ulp apart (1 in 8 of
    a 20-site night's results), they moved a tie of the min-cost flow between two co-located
    sites, and the node graph's re-plan differed from the offline one. Idempotent.
    """
    if not math.isfinite(seconds):
        return seconds
    sec, nanosec = ns_parts(seconds)
    return sec + nanosec / NS_PER_S


@dataclass(frozen=True)
class ObservationRecord:
    """What a telescope reports for one task; the ledger stores exactly this."""

    task_id: str
    block_id: str
    field_id: int
    site: str
    telescope: str
    start: float
    end: float
    outcome: Outcome
    airmass: float = float("nan")
    seeing_arcsec: float = float("nan")
    sky_mag_arcsec2: float = float("nan")
    m5: float = float("nan")
    quality_ok: bool = True
    reason: str = ""

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", on_ns_grid(self.start))  # as the wire carries it
        object.__setattr__(self, "end", on_ns_grid(self.end))


@dataclass(eq=False)
class FieldHistory:
    """Per-field survey history feeding the uniformity score: f, T and t_l of eq. (3).

    ``count`` (f) and ``total_s`` (T, seconds) count good observations only; ``last_end`` (t_l)
    is NaN for a field never observed. ``weight`` >= 1 boosts fields that were missed or poor.
    """

    field_ids: np.ndarray
    count: np.ndarray
    total_s: np.ndarray
    last_end: np.ndarray
    weight: np.ndarray = field(default=None)  # type: ignore[assignment]

    def __post_init__(self) -> None:
        if self.weight is None:
            self.weight = np.ones(self.field_ids.shape[0])

    @classmethod
    def empty(cls, field_ids: np.ndarray) -> FieldHistory:
        n = field_ids.shape[0]
        return cls(field_ids.copy(), np.zeros(n, np.int64), np.zeros(n), np.full(n, np.nan))


@dataclass(frozen=True)
class Fault:
    """A telescope out of service over [start, end) (UTC POSIX seconds)."""

    site: str
    telescope: str
    start: float
    end: float

    def __post_init__(self) -> None:
        object.__setattr__(self, "start", on_ns_grid(self.start))  # the driver's status stamp
        object.__setattr__(self, "end", on_ns_grid(self.end))
