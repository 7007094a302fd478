"""The MTBF / MTTR fault model: seeded, per telescope, with the configured statistics."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.inputs.settings import load_section
from tasched_ros.core.inputs.sites import load_sites
from tasched_ros.core.model import Fault, Horizon, Site, Telescope
from tasched_ros.core.world.faults import (
    FaultConfig,
    FaultSchedule,
    fault_events,
    fault_rates,
    faults_modelled,
    simulate_faults,
)

DAY = Horizon(start=1_700_000_000.0)
LONG = Horizon(start=1_700_000_000.0, duration_s=400 * 86400.0)


def site(name: str, *telescopes: str | Telescope) -> Site:
    return Site(name, name, 0.0, 0.0, 0.0,
                tuple(Telescope(t) if isinstance(t, str) else t for t in telescopes))


TELS = (site("a", "t0", "t1", "t2"), site("b", "t0"))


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
    for s in TELS:
        for tel in s.telescopes:
            alone = simulate_faults([replace(s, telescopes=(tel,))], DAY, cfg, seed=5)
            assert alone == [f for f in array if (f.site, f.telescope) == (s.name, tel.name)]


def test_up_and_down_times_have_the_configured_means():
    cfg = FaultConfig(mtbf_h=20.0, mttr_h=2.0)
    faults = simulate_faults([site("a", "t0", "t1")], LONG, cfg, seed=3)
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


def test_a_telescope_of_the_site_table_has_its_own_rates_offline_and_alone(tmp_path):
    """An old telescope fails more often, a well-kept one never; the others keep the array's."""
    table = tmp_path / "sites.yaml"
    table.write_text("""
sites:
  - {name: a, lon_deg: 0, lat_deg: 0, height_m: 0,
     telescopes: [{name: old, mtbf_h: 2.0, mttr_h: 3.0}, {name: new, mtbf_h: 0},
                  {name: std}]}
""")
    (a,) = load_sites(table)
    cfg = FaultConfig(mtbf_h=20.0, mttr_h=2.0)
    assert [fault_rates(cfg, t) for t in a.telescopes] == [(2.0, 3.0), (0.0, 2.0), (20.0, 2.0)]
    faults = simulate_faults([a], LONG, cfg, seed=3)
    assert not [f for f in faults if f.telescope == "new"]
    for name, (up_h, down_h) in (("old", (2.0, 3.0)), ("std", (20.0, 2.0))):
        mine = [f for f in faults if f.telescope == name]
        starts, ends = np.array([f.start for f in mine]), np.array([f.end for f in mine])
        up = (starts - np.r_[LONG.start, ends[:-1]]).mean() / 3600.0
        down = (ends - starts)[:-1].mean() / 3600.0
        assert up == pytest.approx(up_h, rel=4 / np.sqrt(len(mine)))
        assert down == pytest.approx(down_h, rel=4 / np.sqrt(len(mine)))
        # a driver draws its telescope alone from the same table entry: the same outages
        alone = simulate_faults([replace(a, telescopes=(a.telescopes[[t.name for t in
                                 a.telescopes].index(name)],))], LONG, cfg, seed=3)
        assert alone == mine
    # the array's model off, one telescope's on: the graph still models faults
    assert faults_modelled(FaultConfig(), [a]) and not faults_modelled(FaultConfig(), TELS)


@pytest.mark.parametrize(("entry", "named"), [
    ("{name: x, mtbf_h: -1}", "mtbf_h: -1 is outside [0.0, 1000000.0]"),
    ("{name: x, mttr_h: 0}", "mttr_h: 0 is outside [0.001, 10000.0]"),
    ("{name: x, mtbf_h: often}", "mtbf_h: unsupported value 'often'"),
])
def test_a_bad_telescope_rate_is_refused_naming_the_telescope_and_value(tmp_path, entry, named):
    table = tmp_path / "sites.yaml"
    table.write_text(f"sites:\n  - {{name: a, lon_deg: 0, lat_deg: 0, height_m: 0, "
                     f"telescopes: [{entry}]}}\n")
    with pytest.raises(InputError) as refused:
        load_sites(table)
    assert named in str(refused.value) and "telescopes[0]" in str(refused.value)
