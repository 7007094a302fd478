"""Greedy fallback plan: what the scheduler returns when the MILP has no incumbent in time.

Candidates are taken by objective coefficient, highest first (ties: lower candidate index, i.e.
site, field, block order), and each gets as many units as every row of the model still allows
and as long as the next unit of the field is still worth something (coefficient plus the
field's diminishing-returns value for that visit rank). One pass, so it is fast and
deterministic, and always feasible for the same rows the MILP has.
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
    order = np.lexsort((np.arange(model.n_y), -model.c[:model.n_y]))
    z_start = np.searchsorted(model.z_field, np.arange(n_fields + 1))
    z_value = model.c[model.n_y:].tolist()
    z_start_l = z_start.tolist()
    y = np.zeros(model.n_y, np.int64) if start is None else start.astype(np.int64)
    sb_all = model.site * nb + model.block
    cap_left = (model.capacity.ravel() - np.bincount(sb_all, y, model.capacity.size)
                ).astype(np.int64).tolist()
    visits = np.bincount(model.field, y, n_fields).astype(np.int64).tolist()
    visit_cap = model.visit_cap.tolist()
    per_block = model.max_per_block.tolist()
    occupied = np.bincount(model.field * nb + model.block, y, n_fields * nb
                           ).astype(np.int64).reshape(n_fields, nb)
    g = model.revisit_blocks if model.needs_branching else 1
    n_windows = max(nb - g + 1, 1)
    c_y = model.c.tolist()
    upper = model.upper.tolist()
    site, field, block = model.site.tolist(), model.field.tolist(), model.block.tolist()
    for i in order.tolist():
        f, b = field[i], block[i]
        sb = site[i] * nb + b
        room = min(int(upper[i]) - int(y[i]), cap_left[sb], visit_cap[f] - visits[f])
        row = occupied[f]
        for w in range(max(0, b - g + 1), min(b, n_windows - 1) + 1):
            room = min(room, per_block[f] - int(row[w:w + g].sum()))
        units = 0
        while units < room and c_y[i] + rank_value(z_value, z_start_l, f, visits[f] + units) > 0:
            units += 1
        if units:
            y[i] += units
            cap_left[sb] -= units
            visits[f] += units
            row[b] += units
    return y


def rank_value(z_value: list[float], z_start: list[int], f: int, rank: int) -> float:
    """Value of visit ``rank`` (0-based) of field ``f``; the last rank repeats."""
    lo, hi = z_start[f], z_start[f + 1]
    return z_value[min(lo + rank, hi - 1)] if hi > lo else 0.0
