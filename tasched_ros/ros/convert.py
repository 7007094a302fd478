"""Conversions between the core dataclasses (tasched_ros.core.model) and tasched_interfaces.

Enumerations convert by value; ``test/ros/test_contract.py`` checks the message constants and the
core enums agree name by name.
"""

from __future__ import annotations

from tasched_interfaces.msg import ObservationResult, ObservationTask, PlanStatistics, SkyField
from tasched_interfaces.msg import SchedulingBlock as SchedulingBlockMsg

from tasched_ros.core import model
from tasched_ros.ros.timeconv import from_time_msg, to_time_msg


def sky_field(field_id: int, ra_deg: float, dec_deg: float, priority: float) -> SkyField:
    """Build a SkyField message."""
    return SkyField(
        id=int(field_id), ra_deg=float(ra_deg), dec_deg=float(dec_deg), priority=float(priority)
    )


def block_to_msg(
    block: model.SchedulingBlock, field_priority: float | None = None
) -> SchedulingBlockMsg:
    """Core SchedulingBlock -> message (``field.priority`` defaults to the block priority)."""
    prio = block.priority if field_priority is None else field_priority
    return SchedulingBlockMsg(
        block_id=block.block_id,
        field=sky_field(block.field_id, block.ra_deg, block.dec_deg, prio),
        site=block.site,
        block_index=int(block.block_index),
        start=to_time_msg(block.start),
        end=to_time_msg(block.end),
        visible_slots=[int(s) for s in block.visible_slots],
        priority=float(block.priority),
        score=float(block.score),
        mode=int(block.mode),
        filter=block.filter,
        exposure_s=float(block.exposure_s),
        n_telescopes=int(block.n_telescopes),
    )


def block_from_msg(msg: SchedulingBlockMsg) -> model.SchedulingBlock:
    """Message -> core SchedulingBlock."""
    return model.SchedulingBlock(
        block_id=msg.block_id,
        field_id=int(msg.field.id),
        ra_deg=msg.field.ra_deg,
        dec_deg=msg.field.dec_deg,
        site=msg.site,
        block_index=int(msg.block_index),
        start=from_time_msg(msg.start),
        end=from_time_msg(msg.end),
        visible_slots=tuple(int(s) for s in msg.visible_slots),
        priority=msg.priority,
        score=msg.score,
        mode=model.Mode(msg.mode),
        filter=msg.filter,
        exposure_s=msg.exposure_s,
        n_telescopes=int(msg.n_telescopes),
    )


def task_to_msg(task: model.ObservationTask) -> ObservationTask:
    """Core ObservationTask -> message."""
    return ObservationTask(
        task_id=task.task_id,
        block_id=task.block_id,
        field=sky_field(task.field_id, task.ra_deg, task.dec_deg, task.priority),
        site=task.site,
        telescope=task.telescope,
        start=to_time_msg(task.start),
        end=to_time_msg(task.end),
        reserve=bool(task.reserve),
        filter=task.filter,
        exposure_s=float(task.exposure_s),
        priority=float(task.priority),
        mode=int(task.mode),
    )


def task_from_msg(msg: ObservationTask) -> model.ObservationTask:
    """Message -> core ObservationTask."""
    return model.ObservationTask(
        task_id=msg.task_id,
        block_id=msg.block_id,
        field_id=int(msg.field.id),
        ra_deg=msg.field.ra_deg,
        dec_deg=msg.field.dec_deg,
        site=msg.site,
        telescope=msg.telescope,
        start=from_time_msg(msg.start),
        end=from_time_msg(msg.end),
        reserve=bool(msg.reserve),
        filter=msg.filter,
        exposure_s=msg.exposure_s,
        priority=msg.priority,
        mode=model.Mode(msg.mode),
    )


def record_to_msg(record: model.ObservationRecord) -> ObservationResult:
    """Core ObservationRecord -> ObservationResult (header left for the publisher to stamp)."""
    return ObservationResult(
        task_id=record.task_id,
        block_id=record.block_id,
        field_id=int(record.field_id),
        site=record.site,
        telescope=record.telescope,
        start=to_time_msg(record.start),
        end=to_time_msg(record.end),
        outcome=int(record.outcome),
        airmass=float(record.airmass),
        seeing_arcsec=float(record.seeing_arcsec),
        sky_brightness_mag_arcsec2=float(record.sky_mag_arcsec2),
        limiting_mag_5sigma=float(record.m5),
        quality_ok=bool(record.quality_ok),
        reason=record.reason,
    )


def record_from_msg(msg: ObservationResult) -> model.ObservationRecord:
    """ObservationResult -> core ObservationRecord."""
    return model.ObservationRecord(
        task_id=msg.task_id,
        block_id=msg.block_id,
        field_id=int(msg.field_id),
        site=msg.site,
        telescope=msg.telescope,
        start=from_time_msg(msg.start),
        end=from_time_msg(msg.end),
        outcome=model.Outcome(msg.outcome),
        airmass=msg.airmass,
        seeing_arcsec=msg.seeing_arcsec,
        sky_mag_arcsec2=msg.sky_brightness_mag_arcsec2,
        m5=msg.limiting_mag_5sigma,
        quality_ok=bool(msg.quality_ok),
        reason=msg.reason,
    )


_STAT_COUNTS = (
    "n_sites",
    "n_fields",
    "n_slots",
    "n_candidates",
    "n_variables",
    "n_constraints",
    "n_assigned",
)
_STAT_FLOATS = ("objective", "best_bound", "gap", "visibility_s", "build_s", "solve_s")


def stats_to_msg(stats: model.PlanStatistics, plan_id: str) -> PlanStatistics:
    """Core PlanStatistics -> message (header left for the publisher to stamp)."""
    msg = PlanStatistics(plan_id=plan_id, solver=stats.solver, detail=stats.detail)
    for name in _STAT_COUNTS:
        setattr(msg, name, int(getattr(stats, name)))
    for name in _STAT_FLOATS:
        setattr(msg, name, float(getattr(stats, name)))
    msg.status = int(stats.status)
    return msg


def stats_from_msg(msg: PlanStatistics) -> model.PlanStatistics:
    """Message -> core PlanStatistics."""
    values = {name: int(getattr(msg, name)) for name in _STAT_COUNTS}
    values.update({name: float(getattr(msg, name)) for name in _STAT_FLOATS})
    return model.PlanStatistics(
        **values, solver=msg.solver, status=model.SolveStatus(msg.status), detail=msg.detail
    )
