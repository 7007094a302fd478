"""Solving the global MILP: exact network fast path, then the PuLP MILP, under a hard deadline.

* Fast path (``lp_fast_path``): without revisit windows the model is a min-cost flow
  (source -> field (visit-rank arcs) -> (field, block) -> (site, block) -> sink, plus a bypass
  arc for unused capacity), whose LP has integral vertices. OR-Tools' network solver finds an
  integral optimum exactly on costs scaled to integers (2^30 / max |c|); the rounding is
  accounted for in ``best_bound``. With revisit windows the same flow is a relaxation: its value
  is a valid bound, and if its plan happens to respect the windows it is optimal; otherwise it
  is rounded (:func:`round_flow`: per field keep the best visits that respect the windows, then
  fill the freed capacity greedily), and the rounding is accepted when it is within
  ``mip_gap`` of the flow bound.
* MILP (otherwise, or always with ``lp_fast_path: false``): the model as a ``pulp.LpProblem``
  solved by the configured PuLP solver in a child process killed at the deadline
  (:mod:`pulp_backend`), warm-started from the flow plan or its rounding. PuLP's objective at
  that warm start must equal ours (a check of the two formulations). Without a solver answer
  the warm start is returned, flagged; the gap is taken against the best bound known
  (the solver's or the flow relaxation's).
* ``milp.solver: greedy``: the greedy plan (:mod:`greedy`) alone, with a bound that costs no
  solve (:func:`capacity_bound`), so its gap is honest if loose.
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass, replace

import numpy as np
import ortools
from ortools.graph.python import min_cost_flow

from ..model import SolveStatus
from . import greedy, pulp_backend
from .milp import MilpConfig, MilpModel
from .solver_names import GREEDY

COST_SCALE_BITS = 30
FLOW_SOLVER = f"ortools-mcf {ortools.__version__}"


@dataclass
class SolveResult:
    y: np.ndarray
    objective: float
    best_bound: float
    status: SolveStatus
    solver: str
    detail: str = ""

    @property
    def gap(self) -> float:
        return relative_gap(self.objective, self.best_bound)


def relative_gap(objective: float, bound: float) -> float:
    """``(bound - objective) / |bound|`` (maximisation), 0 when both vanish."""
    return max(bound - objective, 0.0) / max(abs(bound), 1e-12) if bound or objective else 0.0


def solve(model: MilpModel, config: MilpConfig, *, start: np.ndarray | None = None,
          deadline: float | None = None) -> SolveResult:
    """Best plan within the deadline, always with a bound and a status saying how good it is.

    ``start`` (a re-plan's current plan as ``y``, :func:`from_start`) is one more warm start:
    accepted as it is when within ``mip_gap`` of the flow bound, else the PuLP MILP starts from
    the better of it and the flow's plan. ``deadline`` (monotonic) cuts ``time_limit_s`` short.
    """
    t0 = time.monotonic()
    deadline = min(t0 + config.time_limit_s, math.inf if deadline is None else deadline)
    if model.n_y == 0:
        return SolveResult(np.zeros(0, np.int64), 0.0, 0.0, SolveStatus.EMPTY, "none",
                           "no candidate (site, field, block)")
    if config.solver == GREEDY:
        return solve_greedy(model)
    flow = network_relaxation(model)
    exact = not model.needs_branching or feasible(model, flow.y)
    if exact and config.lp_fast_path:
        return flow
    warms = [flow] if exact else []
    if start is not None:
        current = from_start(model, start, flow.best_bound, config.mip_gap)
        if config.lp_fast_path and current.gap <= config.mip_gap:
            return current
        warms.append(current)
    if not exact:
        rounded = round_flow(model, flow, config.mip_gap, deadline - (deadline - t0) / 4)
        if config.lp_fast_path and rounded.gap <= config.mip_gap:
            return rounded
        warms.append(rounded)
    return solve_milp(model, config, deadline, max(warms, key=lambda w: w.objective))


def from_start(model: MilpModel, start: np.ndarray, bound: float, mip_gap: float) -> SolveResult:
    """The current plan ``start`` made feasible for ``model`` and filled up, greedily.

    A re-plan has fewer telescopes than the plan it replaces: of the current plan's units the
    greedy keeps the most valuable that still fit (``start`` bounds each candidate), then fills
    the capacity left (a closed site's fields picked up elsewhere) as :func:`greedy.plan` does.
    """
    upper = model.upper.copy()
    upper[:model.n_y] = np.minimum(upper[:model.n_y], start)
    kept = greedy.plan(replace(model, upper=upper))
    y = greedy.plan(model, kept)
    objective = model.objective(y)
    gap = relative_gap(objective, bound)
    return SolveResult(y, objective, max(bound, objective),
                       SolveStatus.OPTIMAL if gap <= mip_gap else SolveStatus.FEASIBLE,
                       "current plan", f"the current plan: {int(kept.sum())} of its "
                       f"{int(start.sum())} unit(s) kept, {int((y - kept).sum())} added greedily, "
                       f"{gap:.1e} below the flow bound")


def solve_greedy(model: MilpModel) -> SolveResult:
    """The greedy plan as the horizon's answer (``milp.solver: greedy``), FEASIBLE."""
    y = greedy.plan(model)
    objective = model.objective(y)
    bound = capacity_bound(model)
    return SolveResult(y, objective, max(bound, objective), SolveStatus.FEASIBLE, GREEDY,
                       f"greedy planner (milp.solver), {relative_gap(objective, bound):.1e} "
                       f"below the capacity bound")


def capacity_bound(model: MilpModel) -> float:
    """A valid upper bound without a solve: each telescope-block earns at most its best ``c``.

    Every unit of ``y`` fills one unit of its (site, block) capacity, repeat values are <= 0
    and the per-field rows only remove plans, so ``sum capacity[s, b] * max(c of (s, b), 0)``
    bounds the objective (loosely: it ignores that a field fills one block once).
    """
    nb = model.capacity.shape[1]
    best = np.zeros(model.capacity.size)
    np.maximum.at(best, model.site * nb + model.block, model.c[:model.n_y])
    return float(model.capacity.ravel() @ best)


def solve_milp(model: MilpModel, config: MilpConfig, deadline: float,
               warm: SolveResult) -> SolveResult:
    """The PuLP solver's plan, warm-started from ``warm``, or ``warm`` itself, flagged."""
    answer = pulp_backend.solve(model, config, deadline, model.complete(warm.y))
    if answer.warm_value is not None and not np.isclose(answer.warm_value, warm.objective,
                                                        rtol=1e-9, atol=1e-9):
        raise RuntimeError(f"the PuLP model values the warm start {answer.warm_value!r}, "
                           f"the sparse model {warm.objective!r}: the formulations differ")
    solver = pulp_backend.version(config.solver)
    if answer.y is None or not feasible(model, answer.y):
        why = answer.detail if answer.y is None else f"{answer.detail}: an infeasible plan"
        return SolveResult(warm.y, warm.objective, warm.best_bound, fallback_status(warm),
                           warm.solver, f"{why}; kept the warm start ({warm.detail})")
    objective = model.objective(answer.y)
    bound = warm.best_bound
    if answer.solver_bound is not None:
        bound = min(bound, answer.solver_bound)
    elif answer.proven:  # its stopping rule: bound - objective <= gapRel * root <= gapRel * flow
        bound = min(bound, objective + config.mip_gap * abs(warm.best_bound))
    if objective < warm.objective - 1e-9 * max(1.0, abs(warm.objective)):  # PuLP's 12 digits
        return SolveResult(warm.y, warm.objective, max(bound, warm.objective),
                           fallback_status(warm), warm.solver,
                           f"{answer.detail} worse than the warm start ({warm.detail})")
    status = SolveStatus.OPTIMAL if answer.proven else SolveStatus.TIME_LIMIT_INCUMBENT
    return SolveResult(answer.y, objective, max(bound, objective), status, solver,
                       answer.detail)


def fallback_status(warm: SolveResult) -> SolveStatus:
    """The exact flow optimum stays OPTIMAL; a rounding not proven within the gap is flagged."""
    return warm.status if warm.status == SolveStatus.OPTIMAL else SolveStatus.GREEDY_FALLBACK


def round_flow(model: MilpModel, flow: SolveResult, mip_gap: float,
               deadline: float) -> SolveResult:
    """A plan respecting the revisit windows, from the flow optimum that may not.

    The flow's violations are near-ties: a field visited in two adjacent blocks where two
    blocks ``g`` apart are worth almost as much. So each field the flow visits twice within
    ``g = revisit_blocks`` -- and with it every other field it visits twice, the ones that
    collide next once capacity moves -- is restricted to one residue class of blocks modulo
    ``g`` (the one of its best visit), which no two visits can violate and which is still a
    network, and the flow is solved again, until no field violates (20 x 1000, g = 3: 2 re-solves
    and 8e-5 below the bound on synthetic masks, 4 re-solves and 2e-9 on the shipped config's
    masks with weights 1/1/1). At ``deadline`` the violating fields keep their best visits that
    respect the windows and the freed capacity is filled greedily. OPTIMAL when proven within
    ``mip_gap`` of the (unrestricted) flow bound, else FEASIBLE.
    """
    g = model.revisit_blocks
    upper = model.upper.copy()
    phase = np.full(model.visit_cap.shape[0], -1)
    current, rounds = flow, 0
    while (bad := crowded_fields(model, current.y)).size and time.monotonic() < deadline:
        visits = np.bincount(model.field, current.y, phase.shape[0])
        bad = np.union1d(bad, np.flatnonzero((visits >= 2) & (phase < 0)))
        phase[bad] = best_block(model, current.y, bad) % g
        restricted = phase[model.field] >= 0
        upper[:model.n_y][restricted & (model.block % g != phase[model.field])] = 0
        current = network_relaxation(replace(model, upper=upper))
        rounds += 1
    y = current.y if not bad.size else greedy.plan(model, keep_spaced(model, current.y))
    objective = model.objective(y)
    gap = relative_gap(objective, flow.best_bound)
    return SolveResult(y, objective, flow.best_bound,
                       SolveStatus.OPTIMAL if gap <= mip_gap else SolveStatus.FEASIBLE,
                       f"{FLOW_SOLVER} + rounding", f"flow rounded to the revisit windows in "
                       f"{rounds} re-solves, {gap:.1e} below the flow bound")


def crowded_fields(model: MilpModel, y: np.ndarray) -> np.ndarray:
    """Fields with more than ``max_per_block`` visits in some ``revisit_blocks`` window."""
    n_fields, nb, g = model.visit_cap.shape[0], model.capacity.shape[1], model.revisit_blocks
    per_block = np.bincount(model.field * nb + model.block, y, n_fields * nb)
    cum = np.concatenate([np.zeros((n_fields, 1)), per_block.reshape(n_fields, nb).cumsum(1)],
                         axis=1)
    windows = cum[:, min(g, nb):] - cum[:, :max(nb - g + 1, 1)]
    return np.flatnonzero((windows > model.max_per_block[:, None]).any(axis=1))


def best_block(model: MilpModel, y: np.ndarray, fields: np.ndarray) -> np.ndarray:
    """Block of each field's highest-valued visit in ``y``."""
    chosen = np.flatnonzero((y > 0) & np.isin(model.field, fields))
    chosen = chosen[np.lexsort((model.block[chosen], -model.c[chosen], model.field[chosen]))]
    first = np.unique(model.field[chosen], return_index=True)[1]
    return model.block[chosen[first]]


def keep_spaced(model: MilpModel, y: np.ndarray) -> np.ndarray:
    """``y`` with, per field, its best visits kept while they stay ``revisit_blocks`` apart."""
    g = model.revisit_blocks
    y = y.copy()
    chosen = np.flatnonzero(y > 0)
    chosen = chosen[np.lexsort((model.block[chosen], -model.c[chosen], model.field[chosen]))]
    kept: dict[int, list[int]] = {}
    for i, f, b in zip(chosen.tolist(), model.field[chosen].tolist(),
                       model.block[chosen].tolist(), strict=True):
        blocks = kept.setdefault(f, [])
        if all(abs(b - k) >= g for k in blocks):
            blocks.append(b)
        else:
            y[i] = 0
    return y


def feasible(model: MilpModel, y: np.ndarray, tol: float = 1e-6) -> bool:
    x = model.complete(y)
    return bool(np.all(model.a_ub @ x <= model.b_ub + tol)
                and np.all(np.abs(model.a_eq @ x - model.b_eq) <= tol))


def network_relaxation(model: MilpModel) -> SolveResult:
    """Min-cost flow optimum of the model without revisit windows (exact for integer costs)."""
    n_fields = model.visit_cap.shape[0]
    nb = model.capacity.shape[1]
    fb, fb_node = unique_keys(model.field * nb + model.block)
    sb, sb_node = unique_keys(model.site * nb + model.block)
    source, sink = 0, 1
    field0, fb0 = 2, 2 + n_fields
    sb0 = fb0 + fb.shape[0]
    c_z = model.c[model.n_y:]
    if model.z_field.shape[0]:
        s_tail, s_head = np.zeros_like(model.z_field), field0 + model.z_field
        s_cap, s_value = model.upper[model.n_y:], c_z
    else:
        s_tail, s_head = np.zeros(n_fields, np.int64), field0 + np.arange(n_fields)
        s_cap, s_value = model.visit_cap.astype(np.float64), np.zeros(n_fields)
    sb_cap = model.capacity.ravel()[sb].astype(np.float64)
    supply = int(sb_cap.sum())
    tails = [s_tail, field0 + fb // nb, fb0 + fb_node, sb0 + np.arange(sb.shape[0]), [source]]
    heads = [s_head, fb0 + np.arange(fb.shape[0]), sb0 + sb_node, np.ones(sb.shape[0]), [sink]]
    caps = [s_cap, model.max_per_block[fb // nb], model.upper[:model.n_y], sb_cap, [supply]]
    values = [s_value, np.zeros(fb.shape[0]), model.c[:model.n_y], np.zeros(sb.shape[0]), [0.0]]
    top = max(float(np.abs(model.c).max(initial=0.0)), 1e-300)
    scale = 2.0**COST_SCALE_BITS / top
    mcf = min_cost_flow.SimpleMinCostFlow()
    mcf.add_arcs_with_capacity_and_unit_cost(
        np.concatenate(tails).astype(np.int64), np.concatenate(heads).astype(np.int64),
        np.concatenate(caps).astype(np.int64),
        np.rint(-np.concatenate(values) * scale).astype(np.int64))
    mcf.set_node_supply(source, supply)
    mcf.set_node_supply(sink, -supply)
    if mcf.solve() != mcf.OPTIMAL:
        raise RuntimeError("min-cost flow of a feasible network did not solve")
    first = s_tail.shape[0] + fb.shape[0]
    y = np.asarray(mcf.flows(np.arange(first, first + model.n_y)), np.int64)
    objective = model.objective(y)
    # every unit of flow crosses one z (or source) arc and one y arc, each rounded by <= 1/(2s)
    slack = 2.0 * supply / scale
    return SolveResult(y, objective, objective + slack, SolveStatus.OPTIMAL, FLOW_SOLVER,
                       "exact min-cost flow")


def unique_keys(key: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``np.unique(key, return_inverse=True)`` of non-negative integer keys, without a sort.

    The keys index (site or field) x block cells, so a table of that size replaces the sort
    (0.23 of the 2.7 s of the flow at 50 sites x 10000 fields went to ``np.unique``).
    """
    seen = np.zeros(int(key.max(initial=-1)) + 1, bool)
    seen[key] = True
    return np.flatnonzero(seen), (np.cumsum(seen) - 1)[key]
