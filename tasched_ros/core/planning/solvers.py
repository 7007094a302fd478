"""Solving the global MILP: exact network fast path, CBC/HiGHS backends, a hard deadline.

* Fast path (``lp_fast_path``): without revisit windows the model is a min-cost flow
  (source -> field (visit-rank arcs) -> (field, block) -> (site, block) -> sink, plus a bypass
  arc for unused capacity), whose LP has integral vertices. OR-Tools' network solver finds an
  integral optimum exactly on costs scaled to integers (2^30 / max |c|); the rounding is
  accounted for in ``best_bound``. With revisit windows the same flow is a relaxation: its value
  is a valid bound, and if its plan happens to respect the windows it is optimal.
* MILP: CBC (the binary PuLP bundles; our MPS is written from the sparse matrix with numpy) or
  HiGHS through PuLP (run in a spawned child). Both are killed at ``time_limit_s`` +
  ``kill_grace_s`` (CBC gets SIGINT first, which makes it write its incumbent). On expiry the
  incumbent, else the greedy plan, is returned, flagged; the gap is taken against the best bound
  known (solver's or the flow relaxation's).
"""

from __future__ import annotations

import multiprocessing
import os
import re
import signal
import subprocess
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from ortools.graph.python import min_cost_flow
from scipy import sparse

from ..model import SolveStatus
from . import greedy
from .milp import MilpConfig, MilpModel

COST_SCALE_BITS = 30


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


def solve(model: MilpModel, config: MilpConfig) -> SolveResult:
    """Best plan within the deadline, always with a bound and a status saying how good it is."""
    deadline = time.monotonic() + config.time_limit_s
    if model.n_y == 0:
        return SolveResult(np.zeros(0, np.int64), 0.0, 0.0, SolveStatus.EMPTY, "none",
                           "no candidate (site, field, block)")
    flow = network_relaxation(model)
    exact = not model.needs_branching or feasible(model, flow.y)
    if config.lp_fast_path and exact:
        return flow
    fallback = greedy.plan(model)
    bound = flow.best_bound
    if config.solver == "cbc":
        mip = solve_cbc(model, config, deadline)
    else:
        mip = solve_highs(model, config, deadline)
    if mip is None:
        return SolveResult(fallback, model.objective(fallback), bound, SolveStatus.GREEDY_FALLBACK,
                           "greedy", f"{config.solver} had no incumbent at the deadline")
    mip.best_bound = min(mip.best_bound, bound)
    greedy_value = model.objective(fallback)
    if mip.status == SolveStatus.TIME_LIMIT_INCUMBENT and greedy_value > mip.objective:
        return SolveResult(fallback, greedy_value, mip.best_bound, SolveStatus.GREEDY_FALLBACK,
                           "greedy", "greedy beat the incumbent")
    return mip


def feasible(model: MilpModel, y: np.ndarray, tol: float = 1e-6) -> bool:
    x = model.complete(y)
    return bool(np.all(model.a_ub @ x <= model.b_ub + tol)
                and np.all(np.abs(model.a_eq @ x - model.b_eq) <= tol))


def network_relaxation(model: MilpModel) -> SolveResult:
    """Min-cost flow optimum of the model without revisit windows (exact for integer costs)."""
    n_fields = model.visit_cap.shape[0]
    nb = model.capacity.shape[1]
    fb, fb_node = np.unique(model.field * nb + model.block, return_inverse=True)
    sb, sb_node = np.unique(model.site * nb + model.block, return_inverse=True)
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
    return SolveResult(y, objective, objective + slack, SolveStatus.OPTIMAL, "ortools-mcf",
                       "exact min-cost flow")


def write_mps(model: MilpModel, path: Path) -> None:
    """Free MPS of ``min -c x`` with y integer, vectorized apart from one join of the lines."""
    a = sparse.vstack([model.a_ub, model.a_eq]).tocsc()
    a.sort_indices()
    n_ub = model.a_ub.shape[0]
    n_rows = a.shape[0]
    n = model.n_variables
    counts = np.diff(a.indptr) + 1
    col = np.repeat(np.arange(n), counts)
    first = np.concatenate([[0], np.cumsum(counts)[:-1]])
    row_name = np.empty(col.shape[0], object)
    row_name[first] = "obj"
    rest = np.ones(col.shape[0], bool)
    rest[first] = False
    row_name[rest] = np.char.add("r", a.indices.astype(str))
    value = np.empty(col.shape[0])
    value[first] = -model.c
    value[rest] = a.data
    lines = [f" x{j} {r} {v!r}" for j, r, v in zip(col.tolist(), row_name.tolist(),
                                                  value.tolist(), strict=True)]
    cut = int(first[model.n_y]) if model.n_y < n else len(lines)
    row_types = np.where(np.arange(n_rows) < n_ub, " L r", " E r")
    rhs = np.concatenate([model.b_ub, model.b_eq])
    text = "\n".join([
        "NAME tasched", "ROWS", " N obj",
        *np.char.add(row_types, np.arange(n_rows).astype(str)).tolist(),
        "COLUMNS", " M1 'MARKER' 'INTORG'", *lines[:cut], " M2 'MARKER' 'INTEND'", *lines[cut:],
        "RHS", *[f" rhs r{i} {b!r}" for i, b in enumerate(rhs.tolist())],
        "BOUNDS", *[f" UP bnd x{j} {u!r}" for j, u in enumerate(model.upper.tolist())],
        "ENDATA", ""])
    path.write_text(text)


CBC_STATUS = {"Optimal": SolveStatus.OPTIMAL, "Stopped": SolveStatus.TIME_LIMIT_INCUMBENT}


def solve_cbc(model: MilpModel, config: MilpConfig, deadline: float) -> SolveResult | None:
    """CBC in a subprocess that is interrupted at the deadline; None if no incumbent."""
    from pulp.apis.coin_api import pulp_cbc_path

    with tempfile.TemporaryDirectory(prefix="tasched_cbc_") as tmp:
        mps, sol, log = Path(tmp, "m.mps"), Path(tmp, "m.sol"), Path(tmp, "m.log")
        write_mps(model, mps)
        remaining = deadline - time.monotonic()
        if remaining <= 0:
            return None
        args = [pulp_cbc_path, str(mps), "-timeMode", "elapsed", "-sec", f"{remaining:.3f}",
                "-ratio", repr(config.mip_gap), "-threads", str(config.threads),
                "-randomCbcSeed", str(config.seed), "-randomSeed", str(config.seed),
                "-solve", "-solution", str(sol)]
        with log.open("w") as out:
            proc = subprocess.Popen(args, stdout=out, stderr=subprocess.STDOUT,
                                    stdin=subprocess.DEVNULL)
            killed = wait_or_stop(proc, deadline, config.kill_grace_s)
        return read_cbc(model, sol, log.read_text(), killed)


def wait_or_stop(proc: subprocess.Popen, deadline: float, grace: float) -> bool:
    """Wait for the deadline; then SIGINT (CBC writes its incumbent), then SIGKILL."""
    try:
        proc.wait(timeout=max(deadline - time.monotonic(), 0.0))
        return False
    except subprocess.TimeoutExpired:
        proc.send_signal(signal.SIGINT)
    try:
        proc.wait(timeout=grace)
    except subprocess.TimeoutExpired:
        proc.kill()
        proc.wait()
    return True


def read_cbc(model: MilpModel, sol: Path, log: str, killed: bool) -> SolveResult | None:
    if not sol.exists() or sol.stat().st_size == 0:
        return None
    lines = sol.read_text().splitlines()
    head = lines[0].split()[0] if lines else ""
    if head not in CBC_STATUS:
        return None
    y = np.zeros(model.n_y, np.int64)
    parts = [ln.replace("**", " ").split() for ln in lines[1:] if ln.strip()]
    for _, name, value, *_ in parts:
        if name.startswith("x") and int(name[1:]) < model.n_y:
            y[int(name[1:])] = round(float(value))
    status = SolveStatus.TIME_LIMIT_INCUMBENT if killed else CBC_STATUS[head]
    objective = model.objective(y)
    bound = cbc_bound(log)
    if bound is None:
        bound = objective if status == SolveStatus.OPTIMAL and "gap" not in log.lower() else np.inf
    return SolveResult(y, objective, bound, status, "cbc",
                       "interrupted at the deadline" if killed else lines[0])


def cbc_bound(log: str) -> float | None:
    """CBC's best possible value (it minimises -c, so negate), or None if it printed none."""
    hits = re.findall(r"best possible (-?[\d.e+-]+)|Lower bound:\s+(-?[\d.e+-]+)", log)
    if not hits:
        return None
    possible, lower = hits[-1]
    return -float(possible or lower)


def solve_highs(model: MilpModel, config: MilpConfig, deadline: float) -> SolveResult | None:
    """HiGHS through PuLP in a spawned child process, killed at the deadline."""
    ctx = multiprocessing.get_context("spawn")
    parent, child = ctx.Pipe(duplex=False)
    seconds = deadline - time.monotonic()
    proc = ctx.Process(target=highs_child, args=(model, config, seconds, child), daemon=True)
    proc.start()
    child.close()
    remaining = deadline + config.kill_grace_s - time.monotonic()
    answer = parent.recv() if parent.poll(max(remaining, 0.0)) else None
    if proc.is_alive():
        proc.kill()
    proc.join()
    if answer is None:
        return None
    y, optimal, bound = answer
    status = SolveStatus.OPTIMAL if optimal else SolveStatus.TIME_LIMIT_INCUMBENT
    return SolveResult(y, model.objective(y), bound, status, "highs")


def highs_child(model: MilpModel, config: MilpConfig, seconds: float, pipe) -> None:
    import highspy
    import pulp

    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)  # HiGHS prints its banner regardless of msg
    prob, cols = to_pulp(model)
    solver = pulp.HiGHS(msg=False, timeLimit=max(seconds, 0.01), gapRel=config.mip_gap,
                        threads=config.threads, random_seed=config.seed)
    prob.solve(solver)
    highs = prob.solverModel
    if highs.getInfo().primal_solution_status != highspy.SolutionStatus.kSolutionStatusFeasible:
        pipe.send(None)
        return
    y = np.array([round(v.value() or 0.0) for v in cols[:model.n_y]], np.int64)
    optimal = highs.getModelStatus() == highspy.HighsModelStatus.kOptimal
    pipe.send((y, optimal, -float(highs.getInfo().mip_dual_bound)))  # PuLP passes min -c
    os._exit(0)


def to_pulp(model: MilpModel):
    """The model as a PuLP problem, one LpAffineExpression per sparse row."""
    import pulp

    prob = pulp.LpProblem("tasched", pulp.LpMaximize)
    cols = [pulp.LpVariable(f"x{j}", 0, float(u), pulp.LpInteger if j < model.n_y else
                            pulp.LpContinuous) for j, u in enumerate(model.upper.tolist())]
    prob += pulp.LpAffineExpression(zip(cols, model.c.tolist(), strict=True))
    for matrix, rhs, sense in ((model.a_ub, model.b_ub, pulp.LpConstraintLE),
                               (model.a_eq, model.b_eq, pulp.LpConstraintEQ)):
        for i in range(matrix.shape[0]):
            lo, hi = matrix.indptr[i], matrix.indptr[i + 1]
            expr = pulp.LpAffineExpression(
                zip([cols[j] for j in matrix.indices[lo:hi]], matrix.data[lo:hi].tolist(),
                    strict=True))
            prob += pulp.LpConstraint(expr, sense, rhs=float(rhs[i]))
    return prob, cols
