"""Checks of every message a node receives, before anything is converted or stored.

Each ``*_problem`` function returns ``''`` for a message the node may use, else one sentence
naming the first bad field and its value (``"outcome=9 not one of COMPLETED=0, ..."``). The
nodes log that sentence, count it in their diagnostics (``rejected_messages``) and drop the
message: a malformed message from another process must never be stored nor end a node
(docs/interfaces.md, "Validation"). The rules here are the contract's; the conversions in
:mod:`tasched_ros.ros.convert` assume them.
"""

from __future__ import annotations

import math
import os
import re
from collections.abc import Collection, Iterable, Mapping

from tasched_interfaces.msg import (
    ObservationResult,
    ObservationTask,
    PlanStatistics,
    SchedulingBlock,
    SiteConditions,
    SitePlan,
    SiteReport,
    TelescopeQueue,
    TelescopeStatus,
)
from tasched_interfaces.srv import SubmitTarget

from tasched_ros.ros.timeconv import from_time_msg

Check = tuple[bool, str]
MAX_ID_CHARS = 200
#: SubmitTarget limits (docs/interfaces.md, "SubmitTarget").
TARGET_ID = re.compile(r"^[A-Za-z0-9][A-Za-z0-9_.:-]{0,63}$")
MAX_NAME_CHARS = 200
MAX_TARGET_PRIORITY = 1000.0
MAX_DAYS_AHEAD = 30.0
MAX_VISITS = 100
MAX_POINTINGS = 500  # follow_up.region_max_pointings' upper limit
MAX_VERTICES = 100  # a polygon up to a hemisphere: ~400 k pixel centres x vertices to test
MAX_PATH_CHARS = 4096


def first_problem(checks: Iterable[Check]) -> str:
    """The message of the first failed check ('' if every check holds); checks run lazily."""
    return next((problem for ok, problem in checks if not ok), "")


def constants(msg_type: type, prefix: str = "") -> dict[int, str]:
    """The uint8 constants of a message type, value -> name (``TelescopeStatus`` -> states)."""
    return {
        v: k
        for k, v in vars(msg_type).items()
        if k.isupper() and k.startswith(prefix) and isinstance(v, int) and not k.startswith("_")
    }


OUTCOMES = constants(ObservationResult)
STATES = constants(TelescopeStatus)
MODES = constants(ObservationTask, "MODE_")
STAT_STATUSES = constants(PlanStatistics)


def one_of(name: str, value: int, allowed: dict[int, str]) -> Check:
    listed = ", ".join(f"{n}={v}" for v, n in sorted(allowed.items()))
    return value in allowed, f"{name}={value} not one of {listed}"


def equals(name: str, value: str, wanted: str) -> Check:
    return value == wanted, f"{name}={value!r}, expected {wanted!r}"


def an_id(name: str, value: str) -> Iterable[Check]:
    yield bool(value), f"{name} is empty"
    yield len(value) <= MAX_ID_CHARS, f"{name} has {len(value)} characters (> {MAX_ID_CHARS})"


def finite(name: str, value: float, low: float = -math.inf, high: float = math.inf) -> Check:
    return math.isfinite(value) and low <= value <= high, f"{name}={value} not in [{low}, {high}]"


def window(prefix: str, start_msg, end_msg, *, strict: bool) -> Iterable[Check]:
    """A [start, end] pair of ``builtin_interfaces/Time``: set (not 1970) and ordered."""
    start, end = from_time_msg(start_msg), from_time_msg(end_msg)
    yield start > 0, f"{prefix}start={start} is unset (0 = 1970)"
    ordered = end > start if strict else end >= start
    yield ordered, f"{prefix}end={end} {'not after' if strict else 'before'} start={start}"


def sky(prefix: str, ra_deg: float, dec_deg: float) -> Iterable[Check]:
    ok = math.isfinite(ra_deg) and 0.0 <= ra_deg < 360.0
    yield ok, f"{prefix}ra_deg={ra_deg} not in [0, 360)"
    yield finite(f"{prefix}dec_deg", dec_deg, -90.0, 90.0)


def result_problem(
    msg: ObservationResult,
    telescopes: Mapping[str, Collection[str]],
    *,
    known_tasks: Collection[str] | None = None,
    known_blocks: Collection[str] | None = None,
    known_fields: Collection[int] | None = None,
) -> str:
    """An ObservationResult of a site -> telescopes we serve, of a task/block/field we know."""

    def checks() -> Iterable[Check]:
        yield from an_id("task_id", msg.task_id)
        yield from an_id("block_id", msg.block_id)
        sites = ", ".join(sorted(telescopes))
        yield msg.site in telescopes, f"site={msg.site!r} not one of {sites}"
        tels = telescopes[msg.site]
        yield (
            msg.telescope in tels,
            f"telescope={msg.telescope!r} not one of {', '.join(sorted(tels))} at {msg.site}",
        )
        yield one_of("outcome", msg.outcome, OUTCOMES)
        yield from window("", msg.start, msg.end, strict=False)
        if known_tasks is not None:
            yield msg.task_id in known_tasks, f"task_id={msg.task_id!r} was never queued here"
        if known_blocks is not None:
            yield msg.block_id in known_blocks, f"block_id={msg.block_id!r} of no plan sent"
        if known_fields is not None:
            yield msg.field_id in known_fields, f"field_id={msg.field_id} not in the catalogue"
        for name in ("airmass", "seeing_arcsec", "sky_brightness_mag_arcsec2",
                     "limiting_mag_5sigma"):
            value = getattr(msg, name)
            yield not math.isinf(value), f"{name}={value} (NaN if unknown, never infinite)"

    return first_problem(checks())


def task_problem(
    task: ObservationTask, site: str, telescope: str, filters: Collection[str]
) -> str:
    """One queued task for ``site``/``telescope``, with a filter the telescope has."""
    where = f"task {task.task_id!r}: "

    def checks() -> Iterable[Check]:
        yield from an_id("task_id", task.task_id)
        yield from an_id(where + "block_id", task.block_id)
        yield equals(where + "site", task.site, site)
        yield equals(where + "telescope", task.telescope, telescope)
        yield from window(where, task.start, task.end, strict=True)
        yield from sky(where + "field.", task.field.ra_deg, task.field.dec_deg)
        known = ", ".join(sorted(filters))
        yield task.filter in filters, f"{where}filter={task.filter!r} not one of {known}"
        yield finite(where + "exposure_s", task.exposure_s, 1e-3, 86400.0)
        yield finite(where + "priority", task.priority, 0.0, 1e9)
        yield one_of(where + "mode", task.mode, MODES)

    return first_problem(checks())


def queue_problem(
    msg: TelescopeQueue, site: str, telescope: str, filters: Collection[str]
) -> str:
    """A TelescopeQueue for this telescope whose every task is usable (ids unique)."""
    ids = [t.task_id for t in msg.tasks]
    dup = next((i for i in ids if ids.count(i) > 1), None)
    head = (
        equals("site", msg.site, site),
        equals("telescope", msg.telescope, telescope),
        (dup is None, f"task_id={dup!r} appears twice"),
    )
    return first_problem(head) or next(
        (p for t in msg.tasks if (p := task_problem(t, site, telescope, filters))), ""
    )


def block_problem(block: SchedulingBlock, site: str, start: float, end: float) -> str:
    """One SchedulingBlock of ``site`` inside the horizon [start, end]."""
    where = f"block {block.block_id!r}: "

    def checks() -> Iterable[Check]:
        yield from an_id("block_id", block.block_id)
        yield equals(where + "site", block.site, site)
        yield from window(where, block.start, block.end, strict=True)
        b0, b1 = from_time_msg(block.start), from_time_msg(block.end)
        yield start <= b0 and b1 <= end, f"{where}[{b0}, {b1}] outside the horizon"
        yield from sky(where + "field.", block.field.ra_deg, block.field.dec_deg)
        yield bool(block.filter), f"{where}filter is empty"
        yield finite(where + "exposure_s", block.exposure_s, 1e-3, 86400.0)
        yield finite(where + "priority", block.priority, 0.0, 1e9)
        yield finite(where + "score", block.score)
        yield block.n_telescopes >= 1, f"{where}n_telescopes={block.n_telescopes} not >= 1"
        yield one_of(where + "mode", block.mode, MODES)

    return first_problem(checks())


def plan_problem(msg: SitePlan, site: str) -> str:
    """A SitePlan for ``site`` with a valid slot grid and blocks inside its horizon."""
    start, end = from_time_msg(msg.horizon_start), from_time_msg(msg.horizon_end)

    def checks() -> Iterable[Check]:
        yield equals("site", msg.site, site)
        yield from an_id("plan_id", msg.plan_id)
        yield from window("horizon_", msg.horizon_start, msg.horizon_end, strict=True)
        yield finite("slot_s", msg.slot_s, 1.0, 86400.0)
        grid = msg.block_s % msg.slot_s == 0 and (end - start) % msg.block_s == 0
        yield (
            math.isfinite(msg.block_s) and msg.block_s > 0 and grid,
            f"block_s={msg.block_s} must be a multiple of slot_s={msg.slot_s} dividing "
            f"the horizon ({end - start} s)",
        )

    return first_problem(checks()) or next(
        (
            p
            for b in (*msg.blocks, *msg.reserve_blocks)
            if (p := block_problem(b, site, start, end))
        ),
        "",
    )


def status_problem(msg: TelescopeStatus, site: str, telescope: str) -> str:
    """A TelescopeStatus of this telescope with a known state."""
    return first_problem(
        (
            equals("site", msg.site, site),
            equals("telescope", msg.telescope, telescope),
            one_of("state", msg.state, STATES),
        )
    )


def conditions_problem(msg: SiteConditions, site: str) -> str:
    """SiteConditions of ``site``: stamped, fractions and seeing physical."""
    return first_problem(
        (
            equals("site", msg.site, site),
            (from_time_msg(msg.header.stamp) > 0, "header.stamp is unset (0 = 1970)"),
            finite("cloud_fraction", msg.cloud_fraction, 0.0, 1.0),
            finite("seeing_arcsec", msg.seeing_arcsec, 0.01, 100.0),
        )
    )


def report_problem(msg: SiteReport, sites: Collection[str]) -> str:
    """A SiteReport of a site of the run."""
    return first_problem(
        (
            (msg.site in sites, f"site={msg.site!r} not a site of this run"),
            (from_time_msg(msg.header.stamp) > 0, "header.stamp is unset (0 = 1970)"),
        )
    )


def stats_problem(msg: PlanStatistics) -> str:
    """PlanStatistics with a plan id and a known status (the sim clock releases holds on it)."""
    return first_problem(
        (
            *an_id("plan_id", msg.plan_id),
            one_of("status", msg.status, STAT_STATUSES),
            (from_time_msg(msg.header.stamp) > 0, "header.stamp is unset (0 = 1970)"),
        )
    )


def target_problem(
    req: SubmitTarget.Request,
    *,
    filters: Collection[str],
    max_telescopes: int,
    now: float,
    taken_ids: Collection[str],
) -> str:
    """The first problem of a SubmitTarget request ('' if none), naming field and value.

    ``now`` is the scheduler's time (0 = unknown: no window can be judged, so none is taken);
    ``taken_ids`` the ids already stored (a second submission under one id is refused).
    """
    start, end = from_time_msg(req.window_start), from_time_msg(req.window_end)
    ahead = MAX_DAYS_AHEAD * 86400.0

    def checks() -> Iterable[Check]:
        tid = req.target_id
        yield (
            not tid or bool(TARGET_ID.match(tid)),
            f"target_id={tid[:80]!r} must match {TARGET_ID.pattern} (no '/', at most 64)",
        )
        yield tid not in taken_ids, f"target_id={tid!r} already submitted"
        yield bool(req.name.strip()), f"name={req.name!r} is empty"
        yield len(req.name) <= MAX_NAME_CHARS, (
            f"name has {len(req.name)} characters (> {MAX_NAME_CHARS})"
        )
        if not is_region(req):  # a region's ra/dec are ignored
            yield from sky("", req.ra_deg, req.dec_deg)
        yield now > 0.0, "the scheduler does not know the time yet (no /clock): retry"
        yield end > start, f"window_end={end} not after window_start={start}"
        yield end > now, f"window_end={end} is in the past (now {now:.0f})"
        yield start <= now + ahead, (
            f"window_start={start} more than {MAX_DAYS_AHEAD:g} days ahead (now {now:.0f})"
        )
        yield (
            math.isfinite(req.duration_s) and 0.0 < req.duration_s <= end - start,
            f"duration_s={req.duration_s} not in (0, window length {end - start:.0f} s]",
        )
        yield (
            math.isfinite(req.priority) and 0.0 < req.priority <= MAX_TARGET_PRIORITY,
            f"priority={req.priority} not in (0, {MAX_TARGET_PRIORITY:g}]",
        )
        yield 1 <= req.n_telescopes <= max_telescopes, (
            f"n_telescopes={req.n_telescopes} not in [1, {max_telescopes}] (the array's "
            "telescopes)"
        )
        known = ", ".join(sorted(filters))
        yield req.filter in filters, f"filter={req.filter!r} unknown (known: {known})"
        yield from cadence_checks(req, end - start)
        yield from region_checks(req)

    return first_problem(checks())


def cadence_checks(req: SubmitTarget.Request, window_s: float) -> Iterable[Check]:
    """The repeat fields: n visits whose starts keep [min, max] apart must fit the window.

    A visit is planned once the previous one's result is in, so a maximum interval shorter
    than a visit could never be kept; intervals without repeats are a caller's mistake.
    """
    n, lo, hi = req.n_visits, req.min_interval_s, req.max_interval_s
    yield n <= MAX_VISITS, f"n_visits={n} not in [0, {MAX_VISITS}] (0 or 1: one visit)"
    yield math.isfinite(lo) and lo >= 0.0, f"min_interval_s={lo} not finite and >= 0"
    yield math.isfinite(hi) and hi >= 0.0, f"max_interval_s={hi} not finite and >= 0 (0: no limit)"
    if n <= 1:
        yield lo == 0.0 and hi == 0.0, (
            f"min_interval_s={lo}, max_interval_s={hi} given for one visit (n_visits={n}): "
            "intervals need n_visits >= 2"
        )
        return
    yield hi == 0.0 or hi >= lo, f"max_interval_s={hi} < min_interval_s={lo}"
    yield hi == 0.0 or hi >= req.duration_s, (
        f"max_interval_s={hi} shorter than one visit (duration_s={req.duration_s})"
    )
    need = (n - 1) * lo + req.duration_s
    yield need <= window_s, (
        f"window of {window_s:.0f} s too short for n_visits={n} at min_interval_s={lo} "
        f"(needs {need:.0f} s)"
    )


def is_region(req: SubmitTarget.Request) -> bool:
    return bool(req.region_healpix_path or len(req.region_polygon_ra_deg)
                or len(req.region_polygon_dec_deg))


def region_checks(req: SubmitTarget.Request) -> Iterable[Check]:
    """A map or a polygon, not both; vertices paired, >= 3 and on the sky; a readable file.

    The map's content is the global scheduler's to judge when it reads it (the refusal then
    names the path and why).
    """
    path, ra, dec = req.region_healpix_path, req.region_polygon_ra_deg, req.region_polygon_dec_deg
    yield req.max_pointings <= MAX_POINTINGS, (
        f"max_pointings={req.max_pointings} not in [0, {MAX_POINTINGS}] (0: the default)"
    )
    if not is_region(req):
        yield req.max_pointings == 0, f"max_pointings={req.max_pointings} without a region"
        return
    yield not (path and (len(ra) or len(dec))), (
        f"region_healpix_path={path[:120]!r} and a polygon of {len(ra)} vertices: give one"
    )
    if path:
        yield len(path) <= MAX_PATH_CHARS, f"region_healpix_path has {len(path)} characters"
        yield os.path.isfile(path) and os.access(path, os.R_OK), (
            f"region_healpix_path={path[:120]!r} is not a readable file on the global "
            "scheduler's host"
        )
        return
    yield len(ra) == len(dec), (
        f"region_polygon_ra_deg has {len(ra)} vertices, region_polygon_dec_deg {len(dec)}"
    )
    yield 3 <= len(ra) <= MAX_VERTICES, (
        f"region polygon has {len(ra)} vertices, not in [3, {MAX_VERTICES}]"
    )
    for i, (r, d) in enumerate(zip(ra, dec, strict=True)):
        yield from sky(f"region_polygon vertex {i}: ", r, d)
