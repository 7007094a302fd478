"""Greedy plan: the MILP's fallback without an incumbent in time, and ``milp.solver: greedy``.

It maximises the MILP's own objective one unit at a time, always taking the unit of highest
*marginal* value that every row of the model still allows: candidate coefficient plus the value
of the field's next visit rank (:func:`scoring.repeat_penalty`, decreasing). So a field's
second visit competes with every other field's first, as in the MILP, instead of the best
fields taking every block they can before any other field is considered (the earlier
best-coefficient-first pass served 7-9 fields a night). Rows respected: site capacity, the
field's per-block limit and revisit windows, its visit cap (``visit_cap``) and the candidate's
bound; a unit worth nothing (value <= 0) is never taken.

Lazy greedy without a heap: marginal values only fall as a field gains visits, so every
(candidate, rank) pair is valued once, all pairs are sorted by value (numpy), and a pair is
acted on only when its rank is the field's current visit count. A pair met at another count is
stale: a pair of the candidate at the current count either comes later (the field has more
visits) or was already met and refused -- a refusal is final, since rows only fill up and
values only fall. Ties: candidate index (site, field, block order), then rank. Deterministic.
Cost: one stable sort of up to ``repeat_levels`` pairs per candidate and one Python pass that
refuses most pairs at the first test (their telescope-block is full).
"""

from __future__ import annotations

import numpy as np

from .milp import MilpModel


def plan(model: MilpModel, start: np.ndarray | None = None) -> np.ndarray:
    """Feasible integer ``y`` for ``model``, built greedily.

    A feasible ``start`` is kept and filled up: the rounding of the flow relaxation re-uses
    the capacity it freed this way.
    """
    n_fields, nb = model.visit_cap.shape[0], model.capacity.shape[1]
    y = np.zeros(model.n_y, np.int64) if start is None else start.astype(np.int64)
    candidate, rank = ranked_pairs(model)
    sb_all = model.site * nb + model.block
    cap_left = (model.capacity.ravel() - np.bincount(sb_all, y, model.capacity.size)
                ).astype(np.int64).tolist()
    visits = np.bincount(model.field, y, n_fields).astype(np.int64).tolist()
    visit_cap = model.visit_cap.tolist()
    per_block = model.max_per_block.tolist()
    occupied = np.bincount(model.field * nb + model.block, y, n_fields * nb
                           ).astype(np.int64).reshape(n_fields, nb).tolist()
    g = model.revisit_blocks if model.needs_branching else 1
    n_windows = max(nb - g + 1, 1)
    last_rank = last_ranks(model).tolist()
    upper = model.upper[:model.n_y].astype(np.int64).tolist()
    y_list = y.tolist()
    block = model.block.tolist()
    free = int(np.asarray(cap_left)[np.unique(sb_all)].sum())  # on blocks with candidates
    for i, k, f, sb in zip(candidate.tolist(), rank.tolist(), model.field[candidate].tolist(),
                           sb_all[candidate].tolist(), strict=True):
        if cap_left[sb] <= 0:  # the usual refusal first: it is the cheapest
            continue
        n = visits[f]
        if n != k and not (k == last_rank[f] and n > k):  # the last rank takes every further
            continue
        b = block[i]
        room = min(upper[i] - y_list[i], cap_left[sb], visit_cap[f] - n)
        row = occupied[f]
        for w in range(max(0, b - g + 1), min(b, n_windows - 1) + 1):
            room = min(room, per_block[f] - sum(row[w:w + g]))
        # a target of opportunity's further units are worth the next ranks' values: take one,
        # unless the field is at its last rank, whose value every further unit keeps
        units = room if k == last_rank[f] else min(room, 1)
        if units <= 0:
            continue
        y_list[i] += units
        cap_left[sb] -= units
        visits[f] += units
        row[b] += units
        free -= units
        if free <= 0:
            break  # every telescope-block is taken
    return np.asarray(y_list, np.int64)


def last_ranks(model: MilpModel) -> np.ndarray:
    """Per field, the highest visit rank (0-based) with its own value; 0 without z columns."""
    last = np.zeros(model.visit_cap.shape[0], np.int64)
    np.maximum.at(last, model.z_field, model.z_rank)
    return last


def ranked_pairs(model: MilpModel) -> tuple[np.ndarray, np.ndarray]:
    """Every (candidate, visit rank) pair worth more than nothing, best value first.

    Rank ``k`` of candidate ``i`` is worth ``c[i]`` plus the value of the ``k``-th z column of
    its field (none: 0); ranks run up to the field's last z rank, which stands for every visit
    after it.
    """
    n_fields = model.visit_cap.shape[0]
    z_start = np.searchsorted(model.z_field, np.arange(n_fields + 1))
    n_ranks = np.maximum(np.diff(z_start), 1)[model.field]
    candidate = np.repeat(np.arange(model.n_y), n_ranks)
    rank = np.arange(candidate.shape[0]) - np.repeat(np.cumsum(n_ranks) - n_ranks, n_ranks)
    z_value = np.append(model.c[model.n_y:], 0.0)
    has_z = np.diff(z_start)[model.field[candidate]] > 0
    z_column = np.where(has_z, z_start[model.field[candidate]] + rank, z_value.shape[0] - 1)
    value = model.c[candidate] + z_value[z_column]
    worth = np.flatnonzero(value > 0.0)  # a pair worth nothing is never taken
    order = worth[np.argsort(-value[worth], kind="stable")]  # built in (candidate, rank) order
    return candidate[order], rank[order]
