"""The MTBF / MTTR fault model: seeded, per telescope, with the configured statistics."""

from __future__ import annotations

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.model import Fault, Horizon
from tasched_ros.core.world.faults import (
    FaultConfig,
    FaultSchedule,
    fault_events,
    simulate_faults,
)

DAY = Horizon(start=1_700_000_000.0)
LONG = Horizon(start=1_700_000_000.0, duration_s=400 * 86400.0)
TELS = {"a": ["t0", "t1", "t2"], "b": ["t0"]}


def test_no_faults_by_default_and_the_same_seed_gives_the_same_faults():
    assert simulate_faults(TELS, DAY, seed=1) == []
    cfg = FaultConfig(mtbf_h=6.0, mttr_h=1.0)
    faults = simulate_faults(TELS, DAY, cfg, seed=1)
    assert faults and faults == simulate_faults(TELS, DAY, cfg, seed=1)
    assert faults != simulate_faults(TELS, DAY, cfg, seed=2)


def test_a_telescope_draws_its_own_faults_whatever_else_is_simulated():
    """A mock driver draws only its own telescope: it must get the simulator's outages."""
    cfg = FaultConfig(mtbf_h=4.0, mttr_h=0.5)
    array = simulate_faults(TELS, DAY, cfg, seed=5)
    for site, names in TELS.items():
        for name in names:
            alone = simulate_faults({site: [name]}, DAY, cfg, seed=5)
            assert alone == [f for f in array if (f.site, f.telescope) == (site, name)]


def test_up_and_down_times_have_the_configured_means():
    cfg = FaultConfig(mtbf_h=20.0, mttr_h=2.0)
    faults = simulate_faults({"a": ["t0", "t1"]}, LONG, cfg, seed=3)
    for name in ("t0", "t1"):
        mine = [f for f in faults if f.telescope == name]
        starts = np.array([f.start for f in mine])
        ends = np.array([f.end for f in mine])
        assert np.all(starts[1:] > ends[:-1])  # alternating: never two at once
        assert LONG.start < starts[0] and ends[-1] <= LONG.end
        up = starts - np.r_[LONG.start, ends[:-1]]  # from the start (all up) or a repair
        down = (ends - starts)[:-1]  # the last may be clipped by the horizon end
        n = len(mine)  # about 400 days * 24 h / 22 h = 436
        assert up.mean() / 3600.0 == pytest.approx(20.0, rel=4 / np.sqrt(n))
        assert down.mean() / 3600.0 == pytest.approx(2.0, rel=4 / np.sqrt(n))
        availability = 1 - (ends - starts).sum() / LONG.duration_s
        assert availability == pytest.approx(20.0 / 22.0, abs=0.02)


def test_the_schedule_hands_out_each_start_and_end_once_in_order():
    faults = (Fault("a", "t0", 100.0, 160.0), Fault("a", "t0", 300.0, 400.0))
    schedule = FaultSchedule(faults)
    assert schedule.due(99.0) == []
    assert schedule.due(170.0) == [(100.0, True), (160.0, False)]
    assert schedule.due(170.0) == []
    assert schedule.due(300.0) == [(300.0, True)]
    assert schedule.due(1e9) == [(400.0, False)]
    assert FaultSchedule().due(1e9) == []
    assert FaultSchedule(faults).next_at() == 100.0 and schedule.next_at() is None


def test_fault_events_and_what_a_site_report_must_show_to_have_taken_one_in():
    h = Horizon(start=0.0, duration_s=3600.0)
    faults = [Fault("a", "t1", 500.0, 3600.0), Fault("a", "t0", 100.0, 200.0)]
    events = fault_events(faults, h)
    assert [(e.at, e.telescope, e.down) for e in events] == [
        (100.0, "t0", True), (200.0, "t0", False), (500.0, "t1", True)]  # clipped: no end
    out, back = events[0], events[1]
    assert not out.taken_in(["t0", "t1"]) and out.taken_in(["t1"])
    assert not back.taken_in(["t1"]) and back.taken_in(["t0", "t1"])
    assert back.taken_in([])  # dome closed or every telescope out: nobody observes meanwhile


def test_bad_values_are_refused():
    with pytest.raises(InputError, match="mtbf_h"):
        load_section(FaultConfig, {"mtbf_h": -1.0}, "run.yaml")
    with pytest.raises(InputError, match="mttr_h"):
        FaultConfig(mttr_h=0.0)
