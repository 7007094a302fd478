"""The model really solves: fast path, CBC and HiGHS agree with brute force and scipy's MILP;
the PuLP model is the same model, exports, reads back and solves to the same objective."""

import json
import os
import re
import warnings
from dataclasses import replace

import numpy as np
import pulp
import pytest
from scipy import optimize
from synthetic import hand_instance, make_instance

from tasched_ros.cli import plan as plan_cli
from tasched_ros.core.config import load_run_config, with_run_folder
from tasched_ros.core.errors import InputError
from tasched_ros.core.model import SolveStatus
from tasched_ros.core.planning import greedy, pulp_backend, pulp_model, solver_names, solvers
from tasched_ros.core.planning.global_plan import align_history, plan_horizon
from tasched_ros.core.planning.milp import MilpConfig, build_model
from tasched_ros.supervisor.night import process_specs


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
    assert fast.solver.startswith("ortools-mcf 9.") and fast.gap < 1e-6
    expected = scipy_optimum(model)
    assert fast.objective == pytest.approx(expected, rel=1e-7)
    for backend, name in (("cbc", "COIN_CMD (CBC 2.10.3)"), ("highs", "HiGHS 1."),
                          ("PULP_CBC_CMD", "PULP_CBC_CMD (CBC 2.10.3)"),
                          ("COIN_CMD", "COIN_CMD"), ("HiGHS", "HiGHS")):
        mip = solvers.solve(model, MilpConfig(lp_fast_path=False, solver=backend, mip_gap=1e-9))
        assert mip.status == SolveStatus.OPTIMAL, mip.detail
        assert mip.solver.startswith(name)  # the MILP's own answer, not the warm start kept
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


def plan_breaks(model, y, config):
    """Brute force over the chosen units, written from the rules, not from the model's rows."""
    nb = model.capacity.shape[1]
    g = max(config.min_revisit_blocks, 1)
    units = [(int(model.site[i]), int(model.field[i]), int(model.block[i]))
             for i in np.flatnonzero(y) for _ in range(int(y[i]))]
    bad = [i for i in range(model.n_y) if not 0 <= y[i] <= model.upper[i]]
    for s in range(model.capacity.shape[0]):
        for b in range(nb):
            if sum(1 for u in units if u[0] == s and u[2] == b) > model.capacity[s, b]:
                bad.append(("capacity", s, b))
    for f in {u[1] for u in units}:
        blocks = [u[2] for u in units if u[1] == f]
        if config.max_visits_per_field and len(blocks) > config.max_visits_per_field:
            bad.append(("visit cap", f))
        for b in range(nb):  # every window of g blocks, each holding <= max_per_block visits
            if sum(1 for k in blocks if b <= k < b + g) > model.max_per_block[f]:
                bad.append(("window", f, b))
    return bad


@pytest.mark.parametrize("seed", [1, 2, 3])
def test_greedy_never_breaks_caps_or_revisit_windows(seed):
    inst = make_instance(3, 30, seed=seed, telescopes=3)
    mpb = np.where(np.arange(30) % 7 == 0, 2, 1)  # a few fields may take two telescopes
    for extra in ({}, {"min_revisit_blocks": 2}, {"min_revisit_blocks": 4},
                  {"max_visits_per_field": 1}, {"max_visits_per_field": 3,
                                                "min_revisit_blocks": 3}):
        config = MilpConfig(**extra)
        model = model_of(inst, config, max_per_block=mpb)
        y = greedy.plan(model)
        assert y.sum() > 0 and plan_breaks(model, y, config) == [], extra


def test_greedy_spreads_visits_like_the_milp():
    """The repeat term steers greedy: its UNO (std of visits per field) is near the MILP's.

    Best coefficient first without it gave 1.3-1.7 here (one field 8-11 times) against the
    MILP's 0.49; this greedy 0.54.
    """
    inst = make_instance(2, 200, seed=2)
    for config in (MilpConfig(), MilpConfig(min_revisit_blocks=3)):
        model = model_of(inst, config)
        best, y = solvers.solve(model, config).y, greedy.plan(model)
        visits = [np.bincount(model.field, v, len(inst.fields)) for v in (best, y)]
        assert np.std(visits[1]) <= 1.25 * np.std(visits[0])
        assert visits[1].max() <= visits[0].max() + 1
        assert model.objective(y) >= 0.99 * model.objective(best)


def test_milp_solver_greedy_plans_through_the_config():
    inst = make_instance(2, 60, seed=4)
    config = load_run_config(None, ["milp.solver=greedy"]).milp
    model = model_of(inst, config)
    result = solvers.solve(model, config)
    assert result.solver == "greedy" and result.status == SolveStatus.FEASIBLE
    assert np.array_equal(result.y, greedy.plan(model))
    assert result.objective <= solvers.network_relaxation(model).best_bound <= result.best_bound
    assert 0.0 < result.gap < 1.0
    with pytest.raises(InputError, match="'greedy' for the greedy planner") as err:
        load_run_config(None, ["milp.solver=greedyy"])
    assert "greedyy" in str(err.value)


def test_airmass_term_steers_the_exact_flow_to_the_higher_field():
    mask = np.ones((1, 3, 12), bool)  # one telescope, two blocks, three equal fields
    inst = hand_instance(mask)
    inv_airmass = np.empty((1, 3, 2))
    inv_airmass[0] = np.sin(np.radians([35.0, 80.0, 60.0]))[:, None]
    inst.visibility = replace(inst.visibility, inv_airmass=inv_airmass)
    for w in (0.25, 2.0):
        config = MilpConfig(w_airmass=w)
        model = model_of(inst, config)
        c = model.c[:model.n_y]
        assert c[model.field == 1][0] - c[model.field == 0][0] == pytest.approx(
            w * (np.sin(np.radians(80.0)) - np.sin(np.radians(35.0))), rel=1e-6)
        result = solvers.solve(model, config)
        assert result.solver == solvers.FLOW_SOLVER and result.status == SolveStatus.OPTIMAL
        assert sorted(model.field[result.y > 0].tolist()) == [1, 2]  # the two highest
        assert result.objective == pytest.approx(brute_force(model, config), rel=1e-9)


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


def test_revisit_windows_are_rounded_from_the_flow_within_the_gap_or_solved_by_the_milp():
    inst = make_instance(4, 80, seed=7)
    config = MilpConfig(min_revisit_blocks=3, mip_gap=1e-9)
    model = model_of(inst, config)
    flow = solvers.network_relaxation(model)
    assert solvers.crowded_fields(model, flow.y).size  # the flow alone breaks the windows
    rounded = solvers.round_flow(model, flow, 1.0, deadline=float("inf"))
    assert not violations(model, rounded.y, config)
    assert rounded.objective <= flow.best_bound + 1e-9 and rounded.status == SolveStatus.OPTIMAL
    assert rounded.gap < 0.05
    timed_out = solvers.round_flow(model, flow, 1e-9, deadline=0.0)  # no re-solve: drop + fill
    assert not violations(model, timed_out.y, config) and timed_out.status == SolveStatus.FEASIBLE
    best = solvers.solve(model, config)  # rounding not within 1e-9: the PuLP MILP runs
    assert best.solver.startswith("COIN_CMD") and best.status == SolveStatus.OPTIMAL
    assert best.objective == pytest.approx(scipy_optimum(model), rel=1e-7)
    assert best.objective >= rounded.objective - 1e-9


def test_rounding_respects_windows_for_targets_of_opportunity_too():
    inst = make_instance(4, 60, seed=3, telescopes=3)
    config = MilpConfig(min_revisit_blocks=2)
    mpb = np.where(np.arange(60) % 5 == 0, 3, 1)  # every fifth field may take 3 telescopes
    model = model_of(inst, config, max_per_block=mpb)
    flow = solvers.network_relaxation(model)
    assert solvers.crowded_fields(model, flow.y).size and not solvers.feasible(model, flow.y)
    for deadline in (float("inf"), 0.0):
        rounded = solvers.round_flow(model, flow, 1e-3, deadline)
        assert solvers.feasible(model, rounded.y) and rounded.objective <= flow.best_bound + 1e-9


def test_greedy_keeps_and_fills_a_start():
    inst = make_instance(3, 40, seed=1)
    config = MilpConfig(min_revisit_blocks=2)
    model = model_of(inst, config)
    start = np.zeros(model.n_y, np.int64)
    start[np.argmin(model.c[:model.n_y])] = 1  # the worst candidate: greedy alone never takes it
    filled = greedy.plan(model, start)
    assert filled[np.argmin(model.c[:model.n_y])] == 1 and filled.sum() > 1
    assert not violations(model, filled, config)


def test_pulp_model_has_readable_names_and_the_same_objective():
    inst = make_instance(3, 30, seed=4)
    for config in (MilpConfig(), MilpConfig(min_revisit_blocks=3)):
        model = model_of(inst, config)
        built = pulp_model.to_pulp(model)
        names = [v.name for v in built.variables]
        site, field, block = model.site[0], model.field[0], model.block[0]
        assert names[0] == f"y_{model.site_names[site]}_{model.field_ids[field]}_b{block}"
        assert all(re.fullmatch(r"y_s\d+_\d+_b\d+", n) for n in names[:model.n_y])
        assert all(re.fullmatch(r"z_\d+_k\d+", n) for n in names[model.n_y:])
        rows = [c.name for c in built.problem.constraints()]
        assert len(rows) == model.n_constraints == len(set(rows))
        family = "gap_" if config.min_revisit_blocks else "once_"
        assert {r.split("_")[0] + "_" for r in rows} == {"cap_", family, "visits_"}
        flow = solvers.network_relaxation(model)
        assert built.objective_at(model.complete(flow.y)) == pytest.approx(flow.objective,
                                                                            rel=1e-12)
        built.problem.solve(solver_names.make_solver("COIN_CMD", msg=False, gapRel=0))
        assert pulp.value(built.problem.objective) == pytest.approx(scipy_optimum(model),
                                                                    rel=1e-7)


def test_exported_mps_reads_back_and_solves_to_the_plans_objective(tmp_path):
    inst = make_instance(3, 30, seed=4)
    for extra in ({}, {"min_revisit_blocks": 3, "mip_gap": 1e-9}):
        config = MilpConfig(export="mps", export_dir=str(tmp_path), **extra)
        planned = plan_horizon(inst.sites, inst.fields, inst.visibility, inst.history, config,
                               plan_id="p1")
        path = tmp_path / "p1.mps"
        assert str(path) in planned.stats.detail
        _, problem = pulp.LpProblem.fromMPS(str(path), sense=pulp.LpMaximize)
        problem.solve(solver_names.make_solver("COIN_CMD", msg=False, gapRel=0))
        assert pulp.value(problem.objective) == pytest.approx(planned.stats.objective, rel=1e-7)
    lp = plan_horizon(inst.sites, inst.fields, inst.visibility, inst.history,
                      MilpConfig(export="lp", export_dir=str(tmp_path)), plan_id="p2")
    text = (tmp_path / "p2.lp").read_text()
    assert "Maximize" in text and "cap_s00_b" in text and lp.stats.n_assigned


def test_a_run_folder_gets_the_models_when_export_is_on(tmp_path):
    on = with_run_folder(load_run_config(None, ["milp.export=lp"]), tmp_path)
    assert on.milp.export_dir == str(tmp_path / "models")
    assert with_run_folder(load_run_config(), tmp_path).milp.export_dir == ""
    given = load_run_config(None, ["milp.export=mps", "milp.export_dir=/elsewhere"])
    assert with_run_folder(given, tmp_path).milp.export_dir == "/elsewhere"
    small = ["inputs.site_set=n2", "inputs.fields=50"]
    for extra, expected in ((["milp.export=mps"], [f"milp.export_dir={tmp_path / 'models'}"]),
                            ([], [])):
        specs = process_specs(load_run_config(None, [*small, *extra]), "", [], tmp_path, 100.0)
        overrides = next(s for s in specs if s.name == "global_scheduler").params["overrides"]
        assert [o for o in overrides if o.startswith("milp.export_dir")] == expected


def test_tasched_plan_export_model_writes_a_model_pulp_solves_to_the_plans_objective(tmp_path):
    out, models = tmp_path / "plan", tmp_path / "models"
    small = ["--set", "inputs.site_set=n2", "--set", "inputs.fields=50"]
    assert plan_cli.main([*small, "--out", str(out), "--export-model", str(models)]) == 0
    stats = json.loads((out / "plan.json").read_text())["statistics"]
    _, problem = pulp.LpProblem.fromMPS(str(models / "plan-day0.mps"), sense=pulp.LpMaximize)
    problem.solve(pulp.HiGHS(msg=False, mip_rel_gap=0))
    assert pulp.value(problem.objective) == pytest.approx(stats["objective"], rel=1e-7)


def test_solver_names_any_available_pulp_solver_and_refuses_others_with_the_list():
    assert solver_names.canonical("cbc") == "COIN_CMD"
    assert solver_names.canonical("highs") == "HiGHS"
    for name in solver_names.available():
        assert MilpConfig(solver=name).solver == name
    missing = [n for n in pulp.listSolvers() if n not in solver_names.available()]
    for name in ["NO_SUCH_SOLVER", *missing[:1]]:
        with pytest.raises(InputError, match="available: PULP_CBC_CMD") as err:
            load_run_config(None, [f"milp.solver={name}"])
        assert name in str(err.value) and "milp" in str(err.value)


def test_the_default_cbc_is_pulps_bundled_binary_through_coin_cmd_without_a_warning():
    """PuLP 3.3 deprecates PULP_CBC_CMD: the shipped ``cbc`` runs the same binary (so the same
    plans) through COIN_CMD, which PuLP 4.0 keeps."""
    assert MilpConfig().solver == "cbc" and solver_names.canonical("cbc") == "COIN_CMD"
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        solver = solver_names.make_solver("COIN_CMD", msg=False)
    assert type(solver) is pulp.COIN_CMD
    assert os.path.samefile(solver.path, pulp.PULP_CBC_CMD.pulp_cbc_path)
    assert pulp_backend.version("cbc") == "COIN_CMD (CBC 2.10.3)"


def test_time_limit_seed_threads_and_warm_start_reach_the_solver():
    config = MilpConfig(mip_gap=0.01, threads=2, seed=7)
    cbc = pulp_backend.solver_kwargs("COIN_CMD", config, 5.0, warm=True)
    assert cbc["timeLimit"] == 5.0 and cbc["gapRel"] == 0.01 and cbc["threads"] == 2
    assert cbc["warmStart"] and "randomSeed 7" in cbc["options"]
    solver = solver_names.make_solver("COIN_CMD", **cbc)
    assert "ratio 0.01" in solver.getOptions() and "threads 2" in solver.getOptions()
    highs = pulp_backend.solver_kwargs("HiGHS", config, 5.0, warm=True)
    assert highs["random_seed"] == 7 and "warmStart" not in highs  # PuLP's HiGHS takes none


def test_a_solver_past_the_deadline_is_killed_and_the_flagged_warm_start_used():
    inst = make_instance(3, 40, seed=2)
    config = MilpConfig(min_revisit_blocks=3, time_limit_s=0.0, kill_grace_s=0.0)
    model = model_of(inst, config)
    result = solvers.solve(model, config)
    assert result.status == SolveStatus.GREEDY_FALLBACK
    assert "killed at the deadline" in result.detail and "rounding" in result.solver
    assert not violations(model, result.y, config) and result.objective > 0
    exact = solvers.solve(model_of(inst, MilpConfig()), replace(config, min_revisit_blocks=0,
                                                                 lp_fast_path=False))
    assert exact.status == SolveStatus.OPTIMAL and exact.solver.startswith("ortools-mcf")
    assert "killed at the deadline" in exact.detail  # the flow optimum, still proven
