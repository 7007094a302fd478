"""The MILP through PuLP's solver API, in a child process that is killed at the deadline.

``pulp.getSolver(name, timeLimit=, gapRel=, threads=, msg=False, ...)`` (through
:func:`~.solver_names.make_solver`) with the remaining time, ``mip_gap`` and ``threads`` of
:class:`MilpConfig`, the seed where the solver has an option for it (:data:`SEED_OPTIONS`), and
a warm start (initial values of every column) where it takes one.
The child builds the ``LpProblem`` itself (a PuLP model does not pickle cheaply) and runs in its
own session, so the kill at ``deadline + kill_grace_s`` also takes any solver binary it started
(CBC, HiGHS_CMD, ...): a solver that ignores its time limit cannot hold the plan up. The solver's
own ``timeLimit`` is what is left of the deadline once the child has built the problem, less
twice the build time (PuLP writes the model file before and reads the solution after the solver
runs), so that a time-limited incumbent normally arrives before the kill.

The bound: PuLP reports no MIP bound in general. HiGHS' is read from its API; for any other
solver a proven-optimal answer (within ``gapRel``) has ``bound <= objective + gapRel * root``,
and the root relaxation is at most the flow bound, so ``objective + gapRel * flow bound`` is
used; a time-limited incumbent gets the flow bound. Either way the caller takes the minimum
with the flow bound.
"""

from __future__ import annotations

import contextlib
import inspect
import os
import pickle
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from .milp import MilpConfig, MilpModel
from .solver_names import canonical, make_solver

HANDOVER_FACTOR = 2.0

# The seed, for the solvers whose PuLP interface has a way to pass it (others: no seed).
SEED_OPTIONS = {
    "PULP_CBC_CMD": lambda seed: {"options": [f"randomSeed {seed}", f"randomCbcSeed {seed}"]},
    "COIN_CMD": lambda seed: {"options": [f"randomSeed {seed}", f"randomCbcSeed {seed}"]},
    "HiGHS": lambda seed: {"random_seed": seed},
}


@dataclass
class PulpAnswer:
    """What the child reports: the plan (None: no solution), whether it is proven, checks."""

    y: np.ndarray | None
    proven: bool = False
    solver_bound: float | None = None
    warm_value: float | None = None  # PuLP's objective at the warm start, to check ours
    detail: str = ""


def takes_warm_start(solver_class: type) -> bool:
    """PuLP's solver interfaces with a ``warmStart`` argument (CBC, Gurobi, CPLEX, ...)."""
    return "warmStart" in inspect.signature(solver_class.__init__).parameters


def solver_kwargs(name: str, config: MilpConfig, seconds: float, warm: bool) -> dict:
    kwargs = dict(msg=False, timeLimit=max(seconds, 0.01), gapRel=config.mip_gap,
                  threads=config.threads)
    if warm and takes_warm_start(type(make_solver(name, msg=False))):
        kwargs["warmStart"] = True
    kwargs.update(SEED_OPTIONS.get(name, lambda seed: {})(config.seed))
    return kwargs


def solve(model: MilpModel, config: MilpConfig, deadline: float,
          warm: np.ndarray | None) -> PulpAnswer:
    """The PuLP solver's answer by ``deadline + kill_grace_s`` (monotonic clock).

    The child is ``python -m`` this module in a new session (so nothing depends on the
    caller's ``__main__``, and the kill reaches the solver binary too), fed by a pickle on
    stdin and answering by a pickle on stdout.
    """
    name = canonical(config.solver)
    root = str(Path(__file__).resolve().parents[3])
    env = {**os.environ, "PYTHONPATH": os.pathsep.join(
        [root, *filter(None, [os.environ.get("PYTHONPATH")])])}
    with tempfile.TemporaryDirectory(prefix="tasched_milp_") as tmp:
        err_path = Path(tmp, "stderr")
        payload = pickle.dumps((model, config, name, deadline, warm, tmp))
        with err_path.open("wb") as err:
            proc = subprocess.Popen([sys.executable, "-m", __name__], stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, stderr=err, env=env,
                                    start_new_session=True)
            try:
                out, _ = proc.communicate(
                    payload, timeout=max(deadline + config.kill_grace_s - time.monotonic(), 0))
            except subprocess.TimeoutExpired:
                with contextlib.suppress(ProcessLookupError):  # it may end meanwhile
                    os.killpg(proc.pid, signal.SIGKILL)
                proc.communicate()
                return PulpAnswer(None, detail=f"{name} killed at the deadline")
        if proc.returncode != 0 or not out:
            lines = err_path.read_text(errors="replace").strip().splitlines() or ["no output"]
            return PulpAnswer(None, detail=f"{name} child failed: {lines[-1]}")
    return PulpAnswer(**pickle.loads(out))


def child_main() -> None:
    """Entry of the child: answer on the original stdout, solver output to /dev/null."""
    answer = os.fdopen(os.dup(1), "wb")
    os.dup2(os.open(os.devnull, os.O_WRONLY), 1)
    result = child_solve(*pickle.load(sys.stdin.buffer))
    pickle.dump(vars(result), answer)
    answer.flush()


def child_solve(model: MilpModel, config: MilpConfig, name: str, deadline: float,
                warm: np.ndarray | None, tmp_dir: str) -> PulpAnswer:
    import pulp

    from .pulp_model import to_pulp

    started = time.monotonic()
    built = to_pulp(model)
    warm_value = built.objective_at(warm) if warm is not None else None
    # what follows the solver's own limit (PuLP writes the file, reads the solution back) costs
    # about what building did; leave that much so the incumbent gets home before the kill
    seconds = deadline - time.monotonic() - HANDOVER_FACTOR * (time.monotonic() - started)
    solver = make_solver(name, **solver_kwargs(name, config, seconds, warm is not None))
    if hasattr(solver, "tmpDir"):
        solver.tmpDir = tmp_dir  # removed by the parent, also after a kill
    prob = built.problem
    try:
        prob.solve(solver)
    except pulp.PulpSolverError as err:
        return PulpAnswer(None, warm_value=warm_value, detail=f"{name}: {err}")
    detail = f"{name}: {pulp.LpStatus[prob.status]}, {pulp.LpSolution[prob.sol_status]}"
    if prob.sol_status not in (pulp.LpSolutionOptimal, pulp.LpSolutionIntegerFeasible):
        return PulpAnswer(None, warm_value=warm_value, detail=detail)
    y = np.rint(built.values()[:model.n_y]).astype(np.int64)
    return PulpAnswer(y, prob.sol_status == pulp.LpSolutionOptimal,
                      highs_bound(prob) if name == "HiGHS" else None, warm_value, detail)


def highs_bound(problem) -> float | None:
    """HiGHS' MIP dual bound (PuLP hands it ``min -c``, hence the sign)."""
    highs = getattr(problem, "solverModel", None)
    return None if highs is None else -float(highs.getInfo().mip_dual_bound)


@cache
def version(config_solver: str) -> str:
    """``<PuLP name> <solver version>`` for PlanStatistics.solver."""
    import pulp

    name = canonical(config_solver)
    if name == "HiGHS":
        import highspy

        return (f"{name} {highspy.HIGHS_VERSION_MAJOR}.{highspy.HIGHS_VERSION_MINOR}."
                f"{highspy.HIGHS_VERSION_PATCH}")
    if name in ("PULP_CBC_CMD", "COIN_CMD"):
        path = make_solver(name, msg=False).path
        out = subprocess.run([path, "-quit"], capture_output=True, text=True, timeout=10,
                             stdin=subprocess.DEVNULL).stdout
        words = [ln.split()[1] for ln in out.splitlines() if ln.startswith("Version:")]
        return f"{name} (CBC {words[0]})" if words else name
    return f"{name} (PuLP {pulp.__version__})"


if __name__ == "__main__":
    child_main()
