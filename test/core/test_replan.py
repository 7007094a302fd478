"""What a replan covers: the rest of the horizon on its block grid, the telescopes in service."""

import numpy as np

from tasched_ros.core.loop.replan import replan_capacity, replan_horizon
from tasched_ros.core.model import Horizon, Site, Telescope

H = Horizon(1000.0, 4 * 1800.0, 300.0, 1800.0)


def test_starts_at_the_next_block_boundary_and_keeps_the_grid():
    sub = replan_horizon(H, H.start + 1.0)
    assert (sub.start, sub.end, sub.slot_s, sub.block_s) == (H.start + 1800.0, H.end, 300.0,
                                                             1800.0)
    assert sub.n_blocks == 3
    assert replan_horizon(H, H.start + 1800.0).start == H.start + 1800.0  # on a boundary


def test_a_time_before_the_horizon_replans_all_of_it():
    sub = replan_horizon(H, H.start - 5000.0)
    assert (sub.start, sub.duration_s) == (H.start, H.duration_s)


def test_nothing_is_left_in_the_last_block_or_after_the_end():
    assert replan_horizon(H, H.end - 1.0) is None
    assert replan_horizon(H, H.end + 3600.0) is None


def test_capacity_is_the_telescopes_in_service_every_one_where_unknown():
    sites = [Site(name, name, 0.0, 0.0, 0.0, tuple(Telescope(f"t{k}") for k in range(n)))
             for name, n in (("a", 2), ("b", 3))]
    sub = replan_horizon(H, H.start + 1.0)
    capacity = replan_capacity(sites, {"a": 1}, sub)
    assert capacity.dtype == np.int64 and capacity.shape == (2, 3)
    assert capacity.tolist() == [[1, 1, 1], [3, 3, 3]]
