"""The model really solves: fast path, CBC and HiGHS agree with brute force and scipy's MILP."""

import numpy as np
import pytest
from scipy import optimize
from synthetic import hand_instance, make_instance

from tasched_ros.core.model import SolveStatus
from tasched_ros.core.planning import greedy, solvers
from tasched_ros.core.planning.global_plan import align_history
from tasched_ros.core.planning.milp import MilpConfig, build_model


def model_of(inst, config, capacity=None, max_per_block=None):
    n_sites, n_blocks = len(inst.sites), inst.visibility.horizon.n_blocks
    default = np.full((n_sites, n_blocks), inst.sites[0].n_telescopes)
    cap = default if capacity is None else capacity
    mpb = np.ones(len(inst.fields), np.int64) if max_per_block is None else max_per_block
    h = align_history(inst.history, inst.fields.ids)
    return build_model(inst.visibility, inst.fields.priority, h.weight, h, cap, mpb, config)


def violations(model, y, config):
    """Every rule checked from the candidate arrays, independently of the sparse rows."""
    nb = model.capacity.shape[1]
    bad = []
    if np.any(y > model.upper[: model.n_y]) or np.any(y < 0):
        bad.append("bounds")
    if np.any(np.bincount(model.site * nb + model.block, y, model.capacity.size)
              > model.capacity.ravel()):
        bad.append("capacity")
    per_fb = np.bincount(model.field * nb + model.block, y, model.max_per_block.size * nb)
    if np.any(per_fb.reshape(-1, nb) > model.max_per_block[:, None]):
        bad.append("field per block")
    visits = per_fb.reshape(-1, nb)
    if config.max_visits_per_field and np.any(visits.sum(1) > config.max_visits_per_field):
        bad.append("visits")
    g = config.min_revisit_blocks
    for row in visits[:, :] if g >= 2 else []:
        hit = np.flatnonzero(row)
        if np.any(np.diff(hit) < g):
            bad.append("revisit")
    return bad


def brute_force(model, config):
    """Best objective over every 0/1 vector, with the rules written as pairwise/group checks."""
    n, nb = model.n_y, model.capacity.shape[1]
    y = ((np.arange(2**n)[:, None] >> np.arange(n)) & 1).astype(float)
    ok = np.ones(len(y), bool)
    for key, limit in ((model.site * nb + model.block, model.capacity.ravel()),
                       (model.field * nb + model.block, np.repeat(model.max_per_block, nb))):
        groups = (key[:, None] == np.arange(limit.size)).astype(float)
        ok &= np.all(y @ groups <= limit, axis=1)
    per_field = y @ (model.field[:, None] == np.arange(model.visit_cap.size)).astype(float)
    if config.max_visits_per_field:
        ok &= np.all(per_field <= config.max_visits_per_field, axis=1)
    g = config.min_revisit_blocks
    if g >= 2:
        same = model.field[:, None] == model.field[None, :]
        close = np.abs(model.block[:, None] - model.block[None, :]) < g
        conflict = (same & close & ~np.eye(n, dtype=bool)).astype(float)
        ok &= np.einsum("ij,jk,ik->i", y, conflict, y) == 0
    return max(model.objective(row) for row in y[ok])


@pytest.mark.parametrize("extra", [{}, {"min_revisit_blocks": 2}, {"max_visits_per_field": 1},
                                   {"w_repeat": 0.0}])
def test_hand_sized_optimum_matches_brute_force(extra):
    rng = np.random.default_rng(3)
    mask = np.zeros((2, 3, 24), bool)  # 2 sites, 3 fields, 4 blocks of 6 slots
    mask[0, :, 0:12] = True
    mask[1, :, 8:24] = rng.random((3, 16)) < 0.5
    inst = hand_instance(mask, priority=np.array([1.0, 2.0, 3.0]))
    config = MilpConfig(**extra)
    model = model_of(inst, config)
    assert 10 <= model.n_y <= 15
    expected = brute_force(model, config)
    for cfg in (config, MilpConfig(**extra, lp_fast_path=False)):
        result = solvers.solve(model, cfg)
        assert result.status == SolveStatus.OPTIMAL
        assert not violations(model, result.y, cfg)
        assert result.objective == pytest.approx(expected, abs=1e-6)
        assert result.best_bound >= result.objective - 1e-9


def scipy_optimum(model):
    constraints = [optimize.LinearConstraint(model.a_ub, -np.inf, model.b_ub)]
    if model.a_eq.shape[0]:
        constraints.append(optimize.LinearConstraint(model.a_eq, model.b_eq, model.b_eq))
    integrality = np.zeros(model.n_variables)
    integrality[: model.n_y] = 1
    res = optimize.milp(-model.c, constraints=constraints, integrality=integrality,
                        bounds=optimize.Bounds(0, model.upper))
    assert res.success
    return -res.fun


def test_fast_path_cbc_and_highs_agree_with_scipy_milp():
    inst = make_instance(3, 40, seed=5)
    config = MilpConfig()
    model = model_of(inst, config)
    fast = solvers.solve(model, config)
    assert fast.solver == "ortools-mcf" and fast.gap < 1e-6
    expected = scipy_optimum(model)
    assert fast.objective == pytest.approx(expected, rel=1e-7)
    for backend in ("cbc", "highs"):
        mip = solvers.solve(model, MilpConfig(lp_fast_path=False, solver=backend, mip_gap=1e-9))
        assert mip.solver == backend and mip.status == SolveStatus.OPTIMAL
        assert mip.objective == pytest.approx(expected, rel=1e-7)
        assert not violations(model, mip.y, config)


def test_revisit_gap_milp_matches_scipy_and_is_respected():
    inst = make_instance(3, 30, seed=2)
    config = MilpConfig(min_revisit_blocks=3, mip_gap=1e-9)
    model = model_of(inst, config)
    assert model.needs_branching
    result = solvers.solve(model, config)
    assert not violations(model, result.y, config)
    assert result.objective == pytest.approx(scipy_optimum(model), rel=1e-7)
    relaxed = solvers.network_relaxation(model)
    assert relaxed.best_bound >= result.objective - 1e-9


def test_greedy_is_feasible_and_no_better_than_optimum():
    inst = make_instance(4, 80, seed=7)
    for config in (MilpConfig(), MilpConfig(min_revisit_blocks=4, max_visits_per_field=2)):
        model = model_of(inst, config)
        y = greedy.plan(model)
        assert y.sum() > 0 and not violations(model, y, config)
        assert model.objective(y) <= solvers.network_relaxation(model).best_bound + 1e-9


def test_target_of_opportunity_takes_several_telescopes():
    mask = np.zeros((1, 2, 6), bool)
    mask[0, :, :] = True
    inst = hand_instance(mask, telescopes=3, priority=np.array([1.0, 1.0]))
    config = MilpConfig(w_repeat=0.0)
    model = model_of(inst, config, max_per_block=np.array([3, 1]))
    result = solvers.solve(model, config)
    assert sorted(result.y.tolist()) == [1, 2]  # three telescopes: ToO takes two, survey one
    model = model_of(inst, config, max_per_block=np.array([3, 0]))
    assert solvers.solve(model, config).y.tolist() == [3]


def test_mps_round_trip_through_cbc_keeps_bounds():
    mask = np.ones((1, 1, 6), bool)
    inst = hand_instance(mask, telescopes=2)
    config = MilpConfig(lp_fast_path=False)
    model = model_of(inst, config, max_per_block=np.array([2]))
    assert solvers.solve(model, config).y.tolist() == [2]  # an integer column with ub 2
