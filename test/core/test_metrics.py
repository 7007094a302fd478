"""The paper's metrics on hand-checkable and randomized inputs, against loop references."""

import statistics

import numpy as np
import pytest

from tasched_ros.core.errors import InputError
from tasched_ros.core.model import (
    Horizon,
    ObservationRecord,
    ObservationTask,
    Outcome,
    SchedulingBlock,
    Visibility,
)
from tasched_ros.core.survey.ledger import ObservationTable
from tasched_ros.core.survey.metrics import (
    available_time_s,
    cadence_intervals,
    planned_allocation_s,
    survey_metrics,
    task_allocation_s,
    time_allocated_ratio,
)

SLOT = 300.0


def visibility(start=0.0, n_slots=12, sites=("s1",), fields=(1, 2, 3), mask=None, open_=None):
    h = Horizon(start, n_slots * SLOT, SLOT, 1800.0)
    shape = (len(sites), len(fields), n_slots)
    mask = np.ones(shape, bool) if mask is None else mask
    open_ = np.ones((len(sites), n_slots), bool) if open_ is None else open_
    return Visibility(h, tuple(sites), np.array(fields), mask,
                      np.full(shape[:2] + (h.n_blocks,), 0.5), open_)


def records(rows):
    """rows: (field, start, end[, site, telescope, outcome, airmass, m5, quality_ok])."""
    defaults = ("s1", "t1", Outcome.COMPLETED, 1.2, 23.0, True)
    recs = []
    for i, r in enumerate(rows):
        field, start, end, site, tel, outcome, x, m5, ok = (*r, *defaults[len(r) - 3:])
        recs.append(ObservationRecord(f"k{i}", f"b{i}", field, site, tel, start, end, outcome,
                                      airmass=x, m5=m5, quality_ok=ok))
    return recs


def table(rows):
    return ObservationTable.from_records(records(rows))


def test_uno_ucot_count_every_survey_field_with_population_std():
    obs = table([(1, 0, 300), (1, 600, 900), (1, 1200, 2400), (2, 0, 600)])
    vis = visibility(n_slots=12)
    m = survey_metrics(obs, np.array([1, 2, 3]), [vis], {"s1": 3})
    assert m.uno == pytest.approx(statistics.pstdev([3, 1, 0]))
    assert m.ucot_min == pytest.approx(statistics.pstdev([30.0, 10.0, 0.0]))
    assert m.n_observations == 4 and m.n_violations == 1  # two t1 observations overlap


def test_uc_pools_every_interval_across_horizons():
    day = 86400.0
    obs = table([(1, 0, 300), (1, 1200, 1500), (1, 3000, 3300), (2, 600, 900),
                 (2, 2400, 2700), (1, day + 600, day + 900), (1, day + 900, day + 1200)])
    fid, gaps = cadence_intervals(obs)
    expected = {1: [900.0, 1500.0, day + 600 - 3300, 0.0], 2: [1500.0]}
    assert sorted(zip(fid.tolist(), gaps.tolist(), strict=True)) == sorted(
        (f, g) for f, gs in expected.items() for g in gs)
    vis = [visibility(0.0, n_slots=24, sites=("s1", "s2")),
           visibility(day, n_slots=24, sites=("s1", "s2"))]
    m = survey_metrics(obs, np.array([1, 2]), vis, {"s1": 1, "s2": 1})
    pooled = [g / 60 for gs in expected.values() for g in gs]
    assert m.uc_min == pytest.approx(statistics.pstdev(pooled)) and m.n_uc_intervals == 5
    means = [statistics.mean(gs) / 60 for gs in expected.values()]
    assert m.uc_field_mean_std_min == pytest.approx(statistics.pstdev(means))
    assert m.n_uc_fields == 2
    row = m.as_row()
    assert row["UC"] == f"{statistics.pstdev(pooled):.2f}" and row["UC intervals"] == "5"


def test_pooled_and_field_mean_readings_differ():
    # field 1: gaps 10 and 30 min, field 2: gaps 20 and 20 min -> same means, pooled spread
    obs = table([(1, 0, 60), (1, 660, 720), (1, 2520, 2580),
                 (2, 0, 60), (2, 1260, 1320), (2, 2520, 2580)])
    m = survey_metrics(obs, np.array([1, 2]), [visibility(sites=("s1",))], {"s1": 2})
    assert m.uc_min == pytest.approx(statistics.pstdev([10, 30, 20, 20]))
    assert m.uc_field_mean_std_min == pytest.approx(0.0) and m.n_uc_fields == 2


@pytest.mark.parametrize(("rows", "n"), [([(1, 0, 300)], 0), ([(1, 0, 300), (1, 900, 1200)], 1),
                                          ([(1, 0, 300), (2, 600, 900), (1, 900, 1200)], 1)])
def test_uc_is_not_a_number_below_two_intervals(rows, n):
    m = survey_metrics(table(rows), np.array([1, 2]), [visibility()], {"s1": 1})
    assert np.isnan(m.uc_min) and m.n_uc_intervals == n
    assert np.isnan(m.uc_field_mean_std_min)  # at most one field with an interval
    assert m.as_row()["UC"] == "n/a" and m.as_row()["UC field means"] == "n/a"


def test_poor_observations_count_in_no_metric():
    good = [(1, 0, 300), (1, 900, 1200), (1, 2100, 2400), (2, 300, 600)]
    poor = (1, 1500, 1800, "s1", "t2", Outcome.COMPLETED, 2.9, 19.0, False)
    args = (np.array([1, 2]), [visibility()], {"s1": 2})
    with_poor, without = survey_metrics(table([*good, poor]), *args), survey_metrics(
        table(good), *args)
    assert with_poor.n_poor == 1 and without.n_poor == 0
    assert with_poor.n_observations == without.n_observations == 4
    for name in ("uno", "ucot_min", "uc_min", "n_uc_intervals", "tar", "airmass_median",
                 "m5_std"):
        assert getattr(with_poor, name) == pytest.approx(getattr(without, name)), name
    assert with_poor.as_row()["Poor"] == "1"


def test_tar_counts_only_open_slots_with_a_visible_field():
    mask = np.zeros((2, 2, 12), bool)
    mask[0, 0, 2:8] = True  # s1: 6 slots with a field, 4 of them open
    mask[0, 1, 6:10] = True  # s1: overlaps the first field on 6..7, adds 8..9
    mask[1, 1, :] = True
    open_ = np.zeros((2, 12), bool)
    open_[0, 4:10] = True  # s1 open on 4..9 -> observable slots 4..9 = 6
    vis = visibility(sites=("s1", "s2"), fields=(1, 2), mask=mask, open_=open_)  # s2 closed
    avail = available_time_s([vis], {"s1": 2, "s2": 3})
    assert avail == {"s1": 2 * 6 * SLOT, "s2": 0.0}
    obs = table([(1, 4 * SLOT, 6 * SLOT, "s1", "t1"), (2, 6 * SLOT, 9 * SLOT, "s1", "t2"),
                 (1, 0, 300, "s1", "t2", Outcome.FAILED)])
    m = survey_metrics(obs, np.array([1, 2]), [vis], {"s1": 2, "s2": 3})
    assert m.tar == pytest.approx(5 / 12)
    assert m.tar_by_site["s1"] == pytest.approx(5 / 12) and np.isnan(m.tar_by_site["s2"])
    blocks = [SchedulingBlock("b0", 1, 0, 0, "s1", 0, 0, 1800, (4, 5), 1, 1, n_telescopes=2),
              SchedulingBlock("b1", 2, 0, 0, "s1", 1, 1800, 3600, (6, 7, 8), 1, 1)]
    planned = time_allocated_ratio(planned_allocation_s(blocks, SLOT), avail)
    assert planned.tar == pytest.approx(7 / 12) and planned.allocated_s == 7 * SLOT
    tasks = [ObservationTask("x", "b0", 1, 0, 0, "s1", "t1", 1200, 1800),
             ObservationTask("r", "", 2, 0, 0, "s1", "t2", 1800, 3000, reserve=True)]
    assert task_allocation_s(tasks) == {"s1": 600.0}


def test_quality_statistics_and_table_row():
    obs = table([(1, 0, 300, "s1", "t1", Outcome.COMPLETED, 1.1, 23.5),
                 (2, 300, 600, "s1", "t1", Outcome.COMPLETED, 1.5, 22.9),
                 (1, 600, 900, "s1", "t1", Outcome.COMPLETED, 1.3, np.nan),
                 (2, 900, 1200, "s1", "t1", Outcome.FAILED, 3.0, 20.0)])
    m = survey_metrics(obs, np.array([1, 2]), [visibility()], {"s1": 1})
    assert m.airmass_median == pytest.approx(1.3)
    assert m.airmass_std == pytest.approx(statistics.pstdev([1.1, 1.5, 1.3]))
    assert m.m5_median == pytest.approx(23.2) and m.m5_std == pytest.approx(0.3)
    row = m.as_row()
    assert row["TAR"] == f"{100 * 900 / 3600:.2f}%" and row["Airmass"] == "1.30, 0.16"
    assert list(row)[:5] == ["Airmass", "Limiting Magnitude", "UNO", "UCOT", "UC"]
    assert row["UC"] == "n/a" and row["UC intervals"] == "1"  # one field-1 interval only


def test_plans_evaluate_like_executions_and_strangers_are_refused():
    tasks = [ObservationTask(f"t{i}", "b", f, 0, 0, "s1", "t1", i * 600.0, i * 600.0 + 300)
             for i, f in enumerate([1, 2, 1])]
    m = survey_metrics(ObservationTable.from_tasks(tasks), np.array([1, 2]), [visibility()],
                       {"s1": 1})
    assert m.uno == pytest.approx(0.5) and m.n_violations == 0
    assert np.isnan(m.airmass_median)
    with pytest.raises(InputError, match="field 2, which is not in the survey"):
        survey_metrics(ObservationTable.from_tasks(tasks), np.array([1]), [visibility()],
                       {"s1": 1})
