"""The global MILP as a ``pulp.LpProblem`` with readable names, and its export to LP/MPS files.

Names, so that an astronomer can read the model or solve it elsewhere:

* ``y_<site>_<field id>_b<block>``: telescopes of the site on the field in that block;
* ``z_<field id>_k<k>``: the field's k-th visit of the horizon (k from 1);
* rows ``cap_<site>_b<block>``, ``once_<field id>_b<block>``, ``gap_<field id>_w<window
  start>`` and ``visits_<field id>`` (the families of :mod:`milp`).

PuLP replaces characters it cannot write (``-+[] ->/``) by ``_`` in names. The problem is built
from the sparse rows in one pass (one ``LpAffineExpression`` per row from a dict), which is what
keeps 20 sites x 1000 fields to about a second (``bench/bench_milp.py`` prints the figure).
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pulp

from .milp import CAPACITY, PER_BLOCK, WINDOW, MilpModel

FORMATS = ("lp", "mps")


@dataclass(eq=False)
class PulpModel:
    problem: pulp.LpProblem
    variables: list[pulp.LpVariable]  # the model's columns, in order (y first, then z)

    def set_initial(self, x: np.ndarray) -> None:
        """Initial values (a warm start) for every column; PuLP also reads them as values."""
        for var, value in zip(self.variables, x.tolist(), strict=True):
            var.setInitialValue(value)

    def values(self) -> np.ndarray:
        return np.array([v.varValue or 0.0 for v in self.variables])

    def objective_at(self, x: np.ndarray) -> float:
        """The PuLP objective evaluated at ``x`` (PuLP's own arithmetic, not ours)."""
        self.set_initial(x)
        return float(pulp.value(self.problem.objective) or 0.0)


def column_names(model: MilpModel) -> list[str]:
    sites = np.asarray(model.site_names, dtype=object)
    fids = model.field_ids.astype(str).astype(object)
    y = [f"y_{s}_{f}_b{b}" for s, f, b in zip(sites[model.site].tolist(),
                                              fids[model.field].tolist(),
                                              model.block.tolist(), strict=True)]
    z = [f"z_{f}_k{k + 1}" for f, k in zip(fids[model.z_field].tolist(),
                                           model.z_rank.tolist(), strict=True)]
    return y + z


def row_names(model: MilpModel) -> list[str]:
    nb = model.capacity.shape[1]
    n_windows = max(nb - model.revisit_blocks + 1, 1)
    sites = np.asarray(model.site_names, dtype=object)
    fids = model.field_ids.astype(str).astype(object)
    names = []
    for family, key in zip(model.row_family.tolist(), model.row_key.tolist(), strict=True):
        if family == CAPACITY:
            names.append(f"cap_{sites[key // nb]}_b{key % nb}")
        elif family == PER_BLOCK:
            names.append(f"once_{fids[key // nb]}_b{key % nb}")
        elif family == WINDOW:
            names.append(f"gap_{fids[key // n_windows]}_w{key % n_windows}")
    linked = np.unique(model.z_field)
    return names + [f"visits_{f}" for f in fids[linked].tolist()]


def to_pulp(model: MilpModel) -> PulpModel:
    """``max c x`` over the model's rows and bounds, y integer, z continuous."""
    prob = pulp.LpProblem("tasched_global", pulp.LpMaximize)
    upper = model.upper.tolist()
    variables = [prob.add_variable(name, 0, upper[j],
                                   pulp.LpInteger if j < model.n_y else pulp.LpContinuous)
                 for j, name in enumerate(column_names(model))]
    prob.setObjective(pulp.LpAffineExpression(dict(zip(variables, model.c.tolist(),
                                                       strict=True))))
    names = iter(row_names(model))
    for matrix, rhs, sense in ((model.a_ub, model.b_ub, pulp.LpConstraintLE),
                               (model.a_eq, model.b_eq, pulp.LpConstraintEQ)):
        indptr, indices, data = matrix.indptr, matrix.indices.tolist(), matrix.data.tolist()
        for i, b in enumerate(rhs.tolist()):
            lo, hi = indptr[i], indptr[i + 1]
            expr = pulp.LpAffineExpression(
                {variables[j]: a for j, a in zip(indices[lo:hi], data[lo:hi], strict=True)})
            prob.addConstraint(pulp.LpConstraint(expr, sense, rhs=b), next(names))
    return PulpModel(prob, variables)


def export(model: MilpModel, y: np.ndarray, objective: float, directory: Path, name: str,
           fmt: str) -> Path:
    """Write the model to ``directory/<name>.<fmt>`` (``lp`` or ``mps``) and return the path.

    ``y`` (with its ``objective``, as the solver path computed it) is checked against PuLP's
    own objective first: the exported model is the one that was solved.
    """
    if fmt not in FORMATS:
        raise ValueError(f"model format {fmt!r}: expected one of {FORMATS}")
    built = to_pulp(model)
    pulp_value = built.objective_at(model.complete(y))
    if not np.isclose(pulp_value, objective, rtol=1e-9, atol=1e-9):
        raise RuntimeError(f"PuLP values the plan {pulp_value!r}, the solver path "
                           f"{objective!r}: the formulations differ")
    directory.mkdir(parents=True, exist_ok=True)
    path = directory / f"{name}.{fmt}"
    if fmt == "lp":
        built.problem.writeLP(str(path))
    else:
        built.problem.writeMPS(str(path))
    return path
