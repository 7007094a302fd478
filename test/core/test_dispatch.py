"""Site dispatch: blocks -> per-telescope queues, slew-aware, from ``now`` on."""

from __future__ import annotations

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.model import (
    FieldCatalog,
    Horizon,
    SchedulingBlock,
    Site,
    Telescope,
    Visibility,
)
from tasched_ros.core.planning.reserves import reserve_candidates
from tasched_ros.core.site.dispatch import (
    DispatchConfig,
    SiteQueues,
    dispatch_site,
    take_reserve,
)
from tasched_ros.core.sky.sphere import angular_separation_deg
from tasched_ros.core.slots import longest_runs
from tasched_ros.core.telescope.slew import slew_time_s, visit_overhead_s

H = Horizon(start=1_700_000_000.0, duration_s=4 * 3600.0)
SPB = H.slots_per_block


def make_site(n: int = 2) -> Site:
    return Site("obs", "Obs", 0.0, 0.0, 0.0, tuple(Telescope(f"t{i}") for i in range(n)))


def block(field: int, index: int, slots=None, ra: float = 0.0, dec: float = 0.0,
          score: float = 1.0, n_telescopes: int = 1) -> SchedulingBlock:
    slots = range(index * SPB, (index + 1) * SPB) if slots is None else slots
    return SchedulingBlock(f"plan/{index}/{field}", field, ra, dec, "obs", index,
                           H.block_start(index), H.block_start(index + 1), tuple(slots), 1.0,
                           score, n_telescopes=n_telescopes)


def slot(t: float) -> int:
    return int(round((t - H.start) / H.slot_s))


def planned(q: SiteQueues) -> list:
    return [t for n in q.queues for t in q.planned(n)]


def assert_valid(q: SiteQueues, now: float) -> None:
    """No overlaps per telescope, on the slot grid, nothing before now, planned before reserves."""
    for name, queue in q.queues.items():
        tasks = q.planned(name)
        assert all(t.telescope == name for t in queue)
        assert [t.reserve for t in queue] == sorted(t.reserve for t in queue)
        for a, b in zip(tasks, tasks[1:], strict=False):
            assert a.end <= b.start
        for t in queue:
            assert t.start >= now and t.end > t.start
            assert (t.start - H.start) % H.slot_s == 0 and (t.end - H.start) % H.slot_s == 0


def test_one_field_per_telescope_covers_its_longest_visible_run():
    gap_slots = [0, 1, 3, 4, 5]  # run 3..5 is the longest
    q = dispatch_site(make_site(), [block(1, 0, gap_slots), block(2, 0)], H,
                      available={"t0", "t1"}, now=H.start)
    tasks = {t.field_id: t for t in planned(q)}
    assert (slot(tasks[1].start), slot(tasks[1].end)) == (3, 6)
    assert (slot(tasks[2].start), slot(tasks[2].end)) == (0, SPB)
    assert tasks[1].telescope != tasks[2].telescope
    assert tasks[1].task_id == f"plan/0/1/{tasks[1].telescope}"
    assert not q.unassigned and not q.expired
    assert_valid(q, H.start)


def test_now_drops_past_windows_and_restarts_running_ones_at_next_slot():
    now = H.block_start(1) + 0.5 * H.slot_s  # half-way into the first slot of block 1
    q = dispatch_site(make_site(1), [block(1, 0), block(2, 1), block(3, 2)], H,
                      available={"t0"}, now=now)
    assert [b.field_id for b in q.expired] == [1]
    tasks = {t.field_id: t for t in planned(q)}
    assert slot(tasks[2].start) == SPB + 1 and slot(tasks[2].end) == 2 * SPB
    assert slot(tasks[3].start) == 2 * SPB
    assert_valid(q, now)


def test_down_telescopes_and_intervals_are_skipped():
    down = {"t1": ((H.block_start(1), H.block_start(2)),)}
    blocks = [block(1, 0), block(2, 0), block(3, 1), block(4, 1)]
    q = dispatch_site(make_site(3), blocks, H, available={"t0", "t1"}, down=down, now=H.start)
    assert "t2" not in q.queues
    by_tel = {(t.telescope, t.field_id) for t in planned(q)}
    assert not any(tel == "t1" and f in (3, 4) for tel, f in by_tel)
    assert all(tel in ("t0", "t1") for tel, _ in by_tel)
    # block 1 has two fields but only t0 is up: they share it
    shared = sorted((slot(t.start), slot(t.end)) for t in planned(q) if t.field_id in (3, 4))
    assert shared[0][1] == shared[1][0] and shared[0][0] == SPB and shared[1][1] == 2 * SPB
    assert_valid(q, H.start)


def test_matching_follows_current_pointing():
    site = make_site(2)
    blocks = [block(1, 0, ra=100.0), block(2, 0, ra=10.0)]
    q = dispatch_site(site, blocks, H, available={"t0", "t1"}, now=H.start,
                      pointing={"t0": (12.0, 0.0), "t1": (98.0, 0.0)})
    got = {t.field_id: t.telescope for t in planned(q)}
    assert got == {1: "t1", 2: "t0"}


def test_split_block_order_cuts_slew_against_input_order():
    # one telescope, four fields in one block; the input (score) order zig-zags across the sky
    ras = [0.0, 90.0, 10.0, 80.0]
    blocks = [block(i, 0, ra=ra, score=10.0 - i) for i, ra in enumerate(ras)]
    site = make_site(1)
    q = dispatch_site(site, blocks, H, available={"t0"}, now=H.start, pointing={"t0": (0.0, 0.0)},
                      config=DispatchConfig(min_task_slots=1))
    tasks = q.planned("t0")
    assert sorted(t.field_id for t in tasks) == [0, 1, 2, 3]
    assert slot(tasks[0].start) == 0 and slot(tasks[-1].end) == SPB

    def path(order):
        ra = np.array([0.0] + [ras[i] for i in order])
        hops = angular_separation_deg(ra[:-1], 0, ra[1:], 0)
        return float(slew_time_s(site.telescopes[0], hops).sum())

    assert path([t.field_id for t in tasks]) < path([0, 1, 2, 3])
    assert_valid(q, H.start)


def test_split_respects_each_fields_visible_slots():
    # field 1 visible only in the first half, field 2 only in the second: order is forced
    blocks = [block(2, 0, slots=range(3, 6), ra=0.0, score=5.0), block(1, 0, slots=range(0, 3),
                                                                         ra=50.0)]
    q = dispatch_site(make_site(1), blocks, H, available={"t0"}, now=H.start,
                      pointing={"t0": (0.0, 0.0)})
    spans = {t.field_id: (slot(t.start), slot(t.end)) for t in q.planned("t0")}
    assert spans == {1: (0, 3), 2: (3, 6)}


def test_no_split_leaves_extra_fields_unassigned():
    blocks = [block(1, 0, score=3.0), block(2, 0, score=2.0), block(3, 0, score=1.0)]
    q = dispatch_site(make_site(2), blocks, H, available={"t0", "t1"}, now=H.start,
                      config=DispatchConfig(split_blocks=False))
    assert [b.field_id for b in q.unassigned] == [3]
    assert sorted(t.field_id for t in planned(q)) == [1, 2]


def test_too_many_fields_for_the_slots_are_unassigned():
    blocks = [block(i, 0, score=10.0 - i) for i in range(4)]
    q = dispatch_site(make_site(1), blocks, H, available={"t0"}, now=H.start,
                      config=DispatchConfig(min_task_slots=2))
    assert len(q.planned("t0")) == 3 and len(q.unassigned) == 1
    assert all(t.end - t.start >= 2 * H.slot_s for t in q.planned("t0"))


def test_multi_telescope_block_goes_to_distinct_telescopes():
    q = dispatch_site(make_site(3), [block(1, 0, n_telescopes=2)], H,
                      available={"t0", "t1", "t2"}, now=H.start)
    tels = sorted(t.telescope for t in planned(q))
    assert len(tels) == 2 and len(set(tels)) == 2


def test_random_plans_keep_invariants_and_account_for_every_block():
    rng = np.random.default_rng(7)
    blocks = []
    for index in range(H.n_blocks):
        for f in range(int(rng.integers(0, 6))):
            lo = index * SPB + int(rng.integers(0, SPB))
            hi = int(rng.integers(lo, (index + 1) * SPB)) + 1
            blocks.append(block(100 * index + f, index, range(lo, hi),
                                ra=float(rng.uniform(0, 360)), dec=float(rng.uniform(-60, 60)),
                                score=float(rng.random())))
    now = H.start + 2000.0
    down = {"t2": ((H.start + 3600.0, H.start + 7000.0),)}
    q = dispatch_site(make_site(3), blocks, H, available={"t0", "t1", "t2"}, now=now, down=down)
    assert_valid(q, now)
    placed = {t.block_id for t in planned(q)}
    left = {b.block_id for b in q.unassigned + q.expired}
    assert placed.isdisjoint(left) and placed | left == {b.block_id for b in blocks}
    for t in planned(q):
        b = next(b for b in blocks if b.block_id == t.block_id)
        assert set(range(slot(t.start), slot(t.end))) <= set(b.visible_slots)
    again = dispatch_site(make_site(3), blocks, H, available=["t2", "t1", "t0"], now=now,
                          down=down)
    assert again.queues == q.queues


def reserve_inputs():
    ids = np.array([1, 2, 3, 4, 5, 6])
    fields = FieldCatalog(ids, np.linspace(0, 50, 6), np.zeros(6), np.ones(6))
    mask = np.zeros((1, 6, H.n_slots), dtype=bool)
    mask[0, :, 4:30] = True
    mask[0, 5, :] = False  # field 6 never visible
    mask[0, 3, 10:12] = False  # field 4: longest run 12..30
    vis = Visibility(H, ("obs",), ids, mask, np.zeros(mask.shape[:2] + (H.n_blocks,)),
                     mask.any(axis=1))
    scores = np.array([9.0, 1.0, 5.0, 7.0, 3.0, 99.0])
    return fields, vis, scores


def reserves_for(site, planned, now, n_per_telescope=1):
    fields, vis, scores = reserve_inputs()
    return reserve_candidates(site, planned, H, now, vis, 0, fields, scores, n_per_telescope, 1)


def test_reserves_are_best_unplanned_visible_fields_dealt_without_repeats():
    now = H.start + 2 * H.slot_s
    site = make_site(2)
    q = dispatch_site(site, [block(1, 1)], H, available={"t0", "t1"}, now=now,
                      reserve_blocks=reserves_for(site, [block(1, 1)], now),
                      config=DispatchConfig(n_reserve=1))
    reserves = {n: q.reserves(n) for n in q.queues}
    # field 1 is planned, field 6 never visible: best remaining are 4 (7.0) then 3 (5.0)
    assert [t.field_id for t in reserves["t0"]] == [4]
    assert [t.field_id for t in reserves["t1"]] == [3]
    r4 = reserves["t0"][0]
    assert (slot(r4.start), slot(r4.end)) == (12, 30) and r4.reserve
    assert r4.task_id == "obs/reserve/4/t0/0"
    assert all(queue[-1].reserve for queue in q.queues.values())
    assert len(planned(q)) == 1
    assert_valid(q, now)


def test_reserves_skip_fields_planned_at_other_sites():
    elsewhere = SchedulingBlock("b/other/4", 4, 0.0, 0.0, "other", 1, H.start + 1800,
                                H.start + 3600, (6, 7), 1.0, 1.0)
    got = [b.field_id for b in reserves_for(make_site(2), [block(1, 1), elsewhere], H.start)]
    assert 4 not in got and 1 not in got
    assert got == [3, 5]


def test_take_reserve_prefers_own_then_borrows_and_consumes():
    site = make_site(2)
    q = dispatch_site(site, [], H, available={"t0", "t1"}, now=H.start,
                      reserve_blocks=reserves_for(site, [], H.start),
                      config=DispatchConfig(n_reserve=1))
    t = H.start + 5 * H.slot_s + 10.0  # t1's own reserve (field 4) is not visible yet
    assert [r.field_id for r in q.reserves("t0")] == [1]
    assert [r.field_id for r in q.reserves("t1")] == [4]
    q2, got = take_reserve(q, "t1", t)
    assert got is not None and got.field_id == 1 and got.telescope == "t1" and got.start == t
    assert q2.reserves("t0") == [] and q.reserves("t0") != []
    q3, again = take_reserve(q2, "t0", t)
    assert again is None and q3 is q2
    q4, own = take_reserve(q2, "t1", H.start + 20 * H.slot_s)
    assert own is not None and own.field_id == 4 and q4.reserves("t1") == []


def test_bad_inputs_name_the_value():
    site = make_site(1)
    other = SchedulingBlock("x", 1, 0, 0, "elsewhere", 0, H.start, H.start + 1800, (0,), 1, 1)
    with pytest.raises(InputError, match="row 1.*elsewhere"):
        dispatch_site(site, [block(1, 0), other], H, available={"t0"}, now=H.start)
    with pytest.raises(InputError, match="visible slot 999"):
        dispatch_site(site, [block(1, 0, slots=[999])], H, available={"t0"}, now=H.start)
    with pytest.raises(InputError, match="unknown telescope 'zz'"):
        dispatch_site(site, [], H, available={"zz"}, now=H.start)
    fields, vis, scores = reserve_inputs()
    with pytest.raises(InputError, match="scores"):
        reserve_candidates(site, [], H, H.start, vis, 0, fields, scores[:3], 1, 2)
    with pytest.raises(InputError, match="n_reserve"):
        load_section(DispatchConfig, {"n_reserve": -1}, "site.yaml")


def test_longest_runs_rows():
    mask = np.array([[0, 1, 1, 0, 1, 1, 1], [0, 0, 0, 0, 0, 0, 0], [1, 1, 0, 1, 1, 0, 0]], bool)
    lo, hi = longest_runs(mask)
    assert lo.tolist() == [4, 0, 0] and hi.tolist() == [7, 0, 2]


def test_slew_model():
    tel = Telescope("t", slew_rate_deg_s=2.0, settle_s=5.0, readout_s=10.0)
    assert angular_separation_deg(0.0, 0.0, 90.0, 0.0) == pytest.approx(90.0)
    assert angular_separation_deg(10.0, 89.999, 190.0, 89.999) == pytest.approx(0.002, abs=1e-6)
    assert float(slew_time_s(tel, 0.0)) == 0.0
    assert float(slew_time_s(tel, 20.0)) == pytest.approx(15.0)
    assert float(visit_overhead_s(tel, 20.0, n_exposures=3)) == pytest.approx(45.0)
