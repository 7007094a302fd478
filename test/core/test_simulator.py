"""The offline simulator closes the loop: plan, dispatch, execute, ledger, feedback, metrics."""

from dataclasses import asdict

import numpy as np

from tasched_ros.core.config import load_run_config
from tasched_ros.core.model import Outcome
from tasched_ros.core.sim.simulator import Simulator
from tasched_ros.core.site.dispatch import dispatch_site
from tasched_ros.core.survey import audit
from tasched_ros.core.survey.audit import AuditSky, count_violations
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.metrics import survey_metrics
from tasched_ros.core.world.faults import simulate_faults


def small(*extra: str):
    return load_run_config(overrides=["inputs.site_set=n2", "inputs.fields=50", *extra])


def test_two_days_fill_the_ledger_without_violations(tmp_path):
    with Ledger(tmp_path / "l.sqlite") as ledger:
        sim = Simulator(small("simulation.days=2"), ledger)
        outcomes = list(sim.run())
        assert [o.day for o in outcomes] == [0, 1]
        for o in outcomes:
            h = o.planned.plan.horizon
            assert o.planned.plan.stats.status.name == "OPTIMAL"
            assert o.records and all(r.outcome == Outcome.COMPLETED for r in o.records)
            planned = {b.block_id for b in o.planned.plan.blocks}
            reserve = {r for r in o.records if "/reserve/" in r.block_id}
            assert {r.block_id for r in o.records} - {r.block_id for r in reserve} <= planned
            assert all(h.start <= r.start < r.end <= h.end for r in o.records)
        table = ledger.observations()
        assert len(table) == sum(len(o.records) for o in outcomes)
        assert count_violations(table, [o.planned.visibility for o in outcomes], sim.audit) == 0
        m = outcomes[-1].metrics
        assert m.n_violations == 0 and 0.5 < m.tar <= 1.0
        assert 21.0 < m.m5_median < 25.0  # z band, LSST-like
        # day 2 was planned with day 1's history: observed fields carry f > 0
        seen = np.array(sorted({r.field_id for r in outcomes[0].records}))
        assert (ledger.history(seen).count > 0).all()


def test_same_seed_same_schedule(tmp_path):
    runs = []
    for k in range(2):
        with Ledger(tmp_path / f"{k}.sqlite") as ledger:
            o = next(Simulator(small("simulation.weather=true", "simulation.seed=7"),
                               ledger).run(1))
            runs.append([(r.task_id, r.start, r.end, r.outcome) for r in o.records])
    assert runs[0] == runs[1]


def test_faults_move_work_and_report_misses(tmp_path):
    cfg = small("faults.mtbf_h=4", "faults.mttr_h=2", "simulation.seed=3")
    with Ledger(tmp_path / "f.sqlite") as ledger:
        sim = Simulator(cfg, ledger)
        o = next(sim.run(1))
        faults = simulate_faults(sim.sites, o.planned.plan.horizon, cfg.faults,
                                 cfg.simulation.seed)
        assert faults
        for r in o.records:  # nothing observed on a telescope while it is down
            for f in faults:
                if (f.site, f.telescope) == (r.site, r.telescope):
                    assert r.end <= f.start or r.start >= f.end or r.outcome == Outcome.ABORTED
        first = {(t.block_id, t.telescope) for q in o.queues.values() for n, tasks in
                 dispatch_site(q.site, q.blocks, q.horizon, available=q.available,
                               now=q.horizon.start).queues.items() for t in tasks}
        moved = [r for r in o.records if r.outcome == Outcome.COMPLETED
                 and "/reserve/" not in r.task_id and (r.block_id, r.telescope) not in first]
        assert moved, "a failed telescope's tasks should complete on another one"
        assert o.missed  # two telescopes down at once at a site, or nowhere to fit
        assert all("fault" in r.reason for r in o.records if r.outcome == Outcome.ABORTED)
        assert count_violations(ledger.observations(), [o.planned.visibility], sim.audit) == 0


def test_each_horizons_cumulative_metrics_are_the_ones_computed_from_scratch(tmp_path,
                                                                              monkeypatch):
    """The run's audit keeps every observation's sky verdict (issue #14): each is put on the sky
    once, and every horizon's metrics still equal a fresh computation over all records so far.

    Horizons a week apart with weather, as the year experiment's (poor and aborted ones too).
    """
    put_on_sky = []
    real = audit._audit_on_sky
    monkeypatch.setattr(audit, "_audit_on_sky",
                        lambda *args: (put_on_sky.extend(args[2]), real(*args))[1])
    cfg = small("simulation.days=15", "simulation.weather=true", "simulation.seed=4")
    with Ledger(tmp_path / "w.sqlite") as ledger:
        sim = Simulator(cfg, ledger)
        outcomes = [sim.run_horizon(day) for day in (0, 7, 14)]
        table = ledger.observations()
    assert len(put_on_sky) == len(set(put_on_sky)) == np.count_nonzero(
        table.outcome != Outcome.SKIPPED)
    assert outcomes[-1].metrics.n_poor > 0 and np.isfinite(outcomes[-1].metrics.uc_min)
    for k, o in enumerate(outcomes):
        scratch = survey_metrics(
            table.select(table.start < o.planned.plan.horizon.end), sim.fields.ids,
            [p.planned.visibility for p in outcomes[:k + 1]],
            {s.name: s.n_telescopes for s in sim.sites},
            sky=AuditSky(sim.sites, sim.fields, cfg.visibility))
        np.testing.assert_equal(asdict(o.metrics), asdict(scratch))
