"""The global scheduler's one entry point: sites, fields, visibility and history -> GlobalPlan."""

from __future__ import annotations

import time
import uuid
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..model import (
    FieldCatalog,
    FieldHistory,
    GlobalPlan,
    Horizon,
    Mode,
    PlanStatistics,
    SchedulingBlock,
    Site,
    Visibility,
)
from .milp import MilpConfig, MilpModel, build_model
from .pulp_model import export
from .solvers import solve


def plan_horizon(sites: Sequence[Site], fields: FieldCatalog, visibility: Visibility,
                 history: FieldHistory, config: MilpConfig, *, capacity: np.ndarray | None = None,
                 max_per_block: np.ndarray | None = None, modes: np.ndarray | None = None,
                 plan_id: str | None = None, start: Sequence[SchedulingBlock] | None = None,
                 deadline: float | None = None) -> GlobalPlan:
    """Assign fields to every site's scheduling blocks over ``visibility.horizon``.

    ``capacity[s, b]``: telescopes available (default: the site's telescope count; 0 = down or
    forecast closed). ``max_per_block[f]``: telescopes one field may take in one block (default
    1; n for a target of opportunity). ``modes[f]``: :class:`Mode` copied to its blocks.
    ``SchedulingBlock.score`` is the block's objective coefficient (see :mod:`scoring`);
    ``n_telescopes`` how many telescopes of the site observe it. With ``config.export`` the
    horizon's PuLP model is written to ``<export_dir>/<plan_id>.<lp|mps>``, after checking that
    PuLP values the returned plan as the solver path did. A re-plan passes the plan it replaces
    as ``start`` (its blocks on this horizon's grid are the warm start, :func:`start_vector`)
    and its wall ``deadline`` (monotonic), which cuts ``config.time_limit_s`` short.
    """
    horizon = visibility.horizon
    plan_id = plan_id or uuid.uuid4().hex[:12]
    capacity, max_per_block, modes = check_inputs(sites, fields, visibility, capacity,
                                                  max_per_block, modes)
    aligned = align_history(history, fields.ids)
    started = time.perf_counter()
    model = build_model(visibility, fields.priority, aligned.weight, aligned, capacity,
                        max_per_block, config)
    built = time.perf_counter()
    warm = None if start is None else start_vector(model, start, horizon)
    result = solve(model, config, start=warm, deadline=deadline)
    solved = time.perf_counter()
    detail = result.detail
    if config.export != "none":
        path = export(model, result.y, result.objective, Path(config.export_dir or "models"),
                      plan_id, config.export)
        detail += f"; model written to {path}"

    chosen = np.flatnonzero(result.y > 0)
    blocks = []
    for i in chosen.tolist():
        s, f, b = int(model.site[i]), int(model.field[i]), int(model.block[i])
        slots = np.flatnonzero(visibility.mask[s, f, b * horizon.slots_per_block:
                                               (b + 1) * horizon.slots_per_block])
        name = visibility.site_names[s]
        field_id = int(fields.ids[f])
        blocks.append(SchedulingBlock(
            block_id=f"{plan_id}/{name}/b{b:03d}/f{field_id}", field_id=field_id,
            ra_deg=float(fields.ra_deg[f]), dec_deg=float(fields.dec_deg[f]), site=name,
            block_index=b, start=horizon.block_start(b), end=horizon.block_start(b + 1),
            visible_slots=tuple((slots + b * horizon.slots_per_block).tolist()),
            priority=float(fields.priority[f]), score=float(model.c[i]), mode=Mode(modes[f]),
            n_telescopes=int(result.y[i])))
    stats = PlanStatistics(
        n_sites=len(sites), n_fields=len(fields), n_slots=horizon.n_slots,
        n_candidates=model.n_y, n_variables=model.n_variables,
        n_constraints=model.n_constraints, n_assigned=len(blocks), objective=result.objective,
        best_bound=result.best_bound, gap=result.gap, build_s=built - started,
        solve_s=solved - built, solver=result.solver, status=result.status, detail=detail)
    return GlobalPlan(plan_id, horizon, blocks, stats)


def start_vector(model: MilpModel, blocks: Sequence[SchedulingBlock],
                 horizon: Horizon) -> np.ndarray:
    """``y`` of ``blocks`` (a current plan) on ``model``'s candidates; the rest of them 0.

    A block counts by (site, field, start) on this horizon's grid, so a re-plan's model (the
    rest of the horizon) picks up the blocks still ahead; blocks before it, at a site without
    capacity or no longer visible are not candidates and drop out.
    """
    nb, n_fields = model.capacity.shape[1], model.field_ids.shape[0]
    site_of = {name: i for i, name in enumerate(model.site_names)}
    order = np.argsort(model.field_ids, kind="stable")
    keys = (model.site * n_fields + model.field) * nb + model.block  # ascending: nonzero order
    y = np.zeros(model.n_y, np.int64)
    for b in blocks:
        k = round((b.start - horizon.start) / horizon.block_s)
        f = order[np.searchsorted(model.field_ids, b.field_id, sorter=order).clip(0, n_fields - 1)]
        if b.site not in site_of or not 0 <= k < nb or model.field_ids[f] != b.field_id:
            continue
        i = int(np.searchsorted(keys, (site_of[b.site] * n_fields + f) * nb + k))
        if i < model.n_y and keys[i] == (site_of[b.site] * n_fields + f) * nb + k:
            y[i] += b.n_telescopes
    return np.minimum(y, model.upper[:model.n_y].astype(np.int64))


def check_inputs(sites: Sequence[Site], fields: FieldCatalog, visibility: Visibility,
                 capacity: np.ndarray | None, max_per_block: np.ndarray | None,
                 modes: np.ndarray | None) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Refuse misaligned inputs by name; fill the defaults."""
    names = tuple(s.name for s in sites)
    if names != tuple(visibility.site_names):
        raise InputError(f"visibility is for sites {visibility.site_names}, plan for {names}",
                         source="visibility.site_names", value=visibility.site_names)
    if not np.array_equal(fields.ids, visibility.field_ids):
        raise InputError("visibility field ids differ from the catalog's",
                         source="visibility.field_ids", value=visibility.field_ids)
    shape = (len(sites), visibility.horizon.n_blocks)
    if capacity is None:
        capacity = np.repeat(np.array([s.n_telescopes for s in sites], np.int64)[:, None],
                             shape[1], axis=1)
    capacity = per_item(capacity, shape, "capacity")
    max_per_block = per_item(np.ones(len(fields), np.int64) if max_per_block is None
                             else max_per_block, (len(fields),), "max_per_block")
    modes = per_item(np.zeros(len(fields), np.int64) if modes is None else modes,
                     (len(fields),), "modes")
    bad_mode = ~np.isin(modes, [m.value for m in Mode])
    if bad_mode.any():
        row = int(np.flatnonzero(bad_mode)[0])
        raise InputError("unknown mode", source="modes", row=row, value=int(modes[row]))
    return capacity, max_per_block, modes


def per_item(values: np.ndarray, shape: tuple[int, ...], name: str) -> np.ndarray:
    """A non-negative integer array of the expected shape, or an InputError naming the entry."""
    arr = np.asarray(values)
    if arr.shape != shape:
        raise InputError(f"expected shape {shape}, got {arr.shape}", source=name, value=arr.shape)
    bad = ~np.isfinite(arr.astype(np.float64)) | (arr < 0) | (arr != np.round(arr))
    if bad.any():
        row = int(np.flatnonzero(bad.ravel())[0])
        raise InputError("expected a non-negative integer", source=name, row=row,
                         value=arr.ravel()[row])
    return arr.astype(np.int64)


def align_history(history: FieldHistory, ids: np.ndarray) -> FieldHistory:
    """History rows in catalog order; fields it does not know are treated as never observed."""
    if np.array_equal(history.field_ids, ids):
        return history
    if history.field_ids.shape[0] == 0:
        return FieldHistory.empty(ids)
    order = np.argsort(history.field_ids, kind="stable")
    src = order[np.searchsorted(history.field_ids, ids, sorter=order).clip(0, order.shape[0] - 1)]
    known = history.field_ids[src] == ids
    return FieldHistory(ids.copy(), np.where(known, history.count[src], 0),
                        np.where(known, history.total_s[src], 0.0),
                        np.where(known, history.last_end[src], np.nan),
                        np.where(known, history.weight[src], 1.0))
