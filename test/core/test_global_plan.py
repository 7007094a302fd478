"""plan_horizon keeps every rule, says how optimal it is, and refuses bad input."""


import numpy as np
import pytest
from synthetic import hand_instance, make_instance

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.model import FieldHistory, Mode, SolveStatus
from tasched_ros.core.planning.global_plan import plan_horizon
from tasched_ros.core.planning.milp import MilpConfig


def plan(inst, config=None, **kw):
    return plan_horizon(inst.sites, inst.fields, inst.visibility, inst.history,
                        config or MilpConfig(), plan_id="p1", **kw)


def test_plan_keeps_capacity_visibility_and_reports_optimality():
    inst = make_instance(6, 120, seed=11)
    capacity = np.full((6, 48), 2)
    capacity[2] = 0  # site down
    result = plan(inst, capacity=capacity)
    st = result.stats
    assert st.status == SolveStatus.OPTIMAL and st.n_assigned == len(result.blocks) > 0
    assert st.gap < 1e-6 and st.best_bound >= st.objective
    assert st.n_candidates > st.n_assigned and st.n_variables >= st.n_candidates
    per_site_block = {}
    per_field_block = {}
    never = ~inst.visibility.mask.any(axis=(0, 2))
    spb = inst.visibility.horizon.slots_per_block
    for b in result.blocks:
        s = inst.visibility.site_names.index(b.site)
        f = inst.fields.index_of(b.field_id)
        assert s != 2 and not never[f]
        assert b.block_id == f"p1/{b.site}/b{b.block_index:03d}/f{b.field_id}"
        assert b.visible_slots and all(b.block_index * spb <= t < (b.block_index + 1) * spb
                                       and inst.visibility.mask[s, f, t] for t in b.visible_slots)
        per_site_block[b.site, b.block_index] = per_site_block.get((b.site, b.block_index), 0) + 1
        per_field_block[f, b.block_index] = per_field_block.get((f, b.block_index), 0) + 1
    assert max(per_site_block.values()) <= 2 and max(per_field_block.values()) == 1
    cloudy = {n for n, dark in zip(inst.visibility.site_names, inst.visibility.telescope_time,
                                   strict=True) if not dark.any()}
    assert not cloudy & {b.site for b in result.blocks}


def test_revisit_gap_and_visit_cap_hold_in_the_plan():
    inst = make_instance(3, 25, seed=4)
    result = plan(inst, MilpConfig(min_revisit_blocks=3, max_visits_per_field=2))
    assert result.stats.status == SolveStatus.OPTIMAL
    by_field = {}
    for b in result.blocks:
        by_field.setdefault(b.field_id, []).append(b.block_index)
    assert max(len(v) for v in by_field.values()) <= 2
    assert all(np.all(np.diff(sorted(v)) >= 3) for v in by_field.values())


def test_same_inputs_same_plan():
    inst = make_instance(4, 60, seed=9)
    for config in (MilpConfig(), MilpConfig(min_revisit_blocks=4, lp_fast_path=False)):
        a, b = plan(inst, config), plan(inst, config)
        assert [x.block_id for x in a.blocks] == [x.block_id for x in b.blocks]
        assert a.stats.objective == b.stats.objective


def test_deadline_returns_flagged_plan_in_time():
    inst = make_instance(10, 200, seed=1)
    # mip_gap 0: the flow rounding's small gap is not enough, the MILP must run and be stopped
    config = MilpConfig(min_revisit_blocks=3, time_limit_s=0.05, kill_grace_s=0.3, mip_gap=0.0)
    result = plan(inst, config)
    st = result.stats
    assert st.status in (SolveStatus.TIME_LIMIT_INCUMBENT, SolveStatus.GREEDY_FALLBACK)
    assert st.n_assigned > 0 and st.best_bound > st.objective and 0 < st.gap < 1


def test_never_observed_field_is_preferred():
    mask = np.ones((1, 2, 6), bool)  # one telescope, one block, two equal fields
    h = FieldHistory(np.array([10, 11]), np.array([0, 3]), np.array([0.0, 90.0]),
                     np.array([np.nan, 1.0]))
    inst = hand_instance(mask, history=h)
    assert [b.field_id for b in plan(inst).blocks] == [10]
    h.weight = np.array([1.0, 3.0])  # feedback: field 11 was missed, priority x 3
    assert [b.field_id for b in plan(inst, MilpConfig(w_priority=2.0)).blocks] == [11]


def test_target_of_opportunity_blocks_carry_mode_and_telescopes():
    mask = np.ones((1, 2, 6), bool)
    inst = hand_instance(mask, telescopes=3)
    result = plan(inst, max_per_block=np.array([3, 1]), modes=np.array([1, 0]))
    too = [b for b in result.blocks if b.field_id == 10]
    assert too[0].mode == Mode.FOLLOW_UP and too[0].n_telescopes == 2


def test_no_candidates_is_empty_not_an_error():
    inst = hand_instance(np.zeros((2, 3, 12), bool))
    result = plan(inst)
    assert result.blocks == [] and result.stats.status == SolveStatus.EMPTY


@pytest.mark.parametrize(("key", "value"), [("mip_gap", 2.0), ("solver", "gurobi"),
                                            ("time_limit_s", -1.0), ("w_priority", "high"),
                                            ("min_block_slots", 0)])
def test_bad_config_is_refused_by_name(key, value):
    with pytest.raises(InputError, match=key):
        load_section(MilpConfig, {key: value}, "scheduler.yaml: milp")


def test_bad_arrays_are_refused_by_name():
    inst = make_instance(2, 10)
    with pytest.raises(InputError, match="capacity"):
        plan(inst, capacity=np.ones((2, 5)))
    with pytest.raises(InputError, match="max_per_block, row 3"):
        plan(inst, max_per_block=np.array([1, 1, 1, -1, 1, 1, 1, 1, 1, 1]))
    with pytest.raises(InputError, match="visibility.site_names"):
        plan_horizon(inst.sites[::-1], inst.fields, inst.visibility, inst.history, MilpConfig())
