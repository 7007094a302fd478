"""Poor-quality results (COMPLETED, ``quality_ok`` false) in both paths: never a completion.

Survey: a poor visit counts in no metric, not in the MILP's history (eq. 3's f, T, t_l: its
uniformity term is a never-observed field's), and raises the field's weight for the next plan
-- also when a re-plan took over after it. Targets: a poor visit never makes a target
OBSERVED; it is planned again while its window lasts, and it expires unobserved. The
comparisons are against the same day without the poor visit, and the MILP's own objective
coefficients, not the functions under test.
"""

from __future__ import annotations

import math

import numpy as np

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.replan import replan_horizon, replan_id
from tasched_ros.core.loop.survey_loop import SurveyLoop
from tasched_ros.core.loop.targets import RunningPlan, TargetBook
from tasched_ros.core.model import ObservationRecord, Outcome, SchedulingBlock
from tasched_ros.core.planning.global_plan import align_history, check_inputs
from tasched_ros.core.planning.milp import build_model
from tasched_ros.core.sky.ephemeris import compute_ephemeris
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.targets import Target, TargetStatus

CONFIG = load_run_config(overrides=["inputs.site_set=n2", "inputs.fields=50"])


def visit(block: SchedulingBlock, quality_ok: bool) -> ObservationRecord:
    return ObservationRecord(f"{block.block_id}/t", block.block_id, block.field_id, block.site,
                             "t1", block.start, block.start + 300.0, Outcome.COMPLETED,
                             airmass=1.3, m5=21.0 if not quality_ok else 22.5,
                             quality_ok=quality_ok)


def day_with_a_replan(poor: bool):
    """Day 0 planned, re-planned from 6 h in; before that one field observed well and (if
    ``poor``) another poorly; closed with the re-plan, as the global scheduler does."""
    ledger = Ledger(":memory:")
    loop = SurveyLoop(CONFIG, ledger)
    first = loop.plan(0)
    sub = replan_horizon(first.plan.horizon, first.plan.horizon.start + 6 * 3600.0)
    last = loop.plan(0, horizon=sub, plan_id=replan_id(first.plan.plan_id, 1))
    early = sorted((b for b in first.plan.blocks if b.start < sub.start),
                   key=lambda b: (b.start, b.block_id))
    good = early[0]
    bad = next(b for b in early if b.field_id != good.field_id)
    ledger.record_many([visit(good, True)] + ([visit(bad, False)] if poor else []))
    # the blocks that ran: the first plan's up to the re-plan, then all of the re-plan's
    ran = [x for x in first.plan.blocks if x.start < sub.start] + list(last.plan.blocks)
    n_bad = sum(x.field_id == bad.field_id for x in ran)
    n_after_good = sum(x.field_id == good.field_id and x.start > good.start for x in ran)
    return loop, loop.close(0, last), good.field_id, bad.field_id, (n_bad, n_after_good)


def test_a_poor_survey_visit_counts_in_no_metric_nor_history_and_raises_the_weight():
    loop, closed, good, bad, (n_bad, n_after_good) = day_with_a_replan(poor=True)
    other, without = day_with_a_replan(poor=False)[:2]
    m, ref = closed.metrics, without.metrics
    assert (m.n_observations, m.n_poor, ref.n_poor) == (1, 1, 0)
    # (the violation audit checks every executed row, poor or not: not a completion metric)
    for name in ("uno", "ucot_min", "uc_min", "tar", "airmass_median", "airmass_std",
                 "m5_median", "m5_std", "n_observations", "n_uc_intervals"):
        a, b = getattr(m, name), getattr(ref, name)
        assert a == b or (math.isnan(a) and math.isnan(b)), name
    assert closed.feedback.n_poor == 1 and closed.feedback.n_good == 1
    # the next plan's history: the poor field as never observed, its weight raised
    day1 = CONFIG.horizon_at(1)
    ids = loop.fields.ids
    history = loop.ledger.history(ids, until=day1.start)
    at = {int(f): k for k, f in enumerate(ids)}
    assert history.count[at[bad]] == 0 and history.total_s[at[bad]] == 0.0
    assert math.isnan(history.last_end[at[bad]])
    assert history.count[at[good]] == 1
    # one poor visit, its other blocks missed -- the poor one in the first plan's part of the
    # day, which the weight loses if only the re-plan's blocks are folded; the good field
    # starts again from 1 at its good visit (its later blocks missed)
    fb = CONFIG.feedback
    expected = min((1 + fb.poor_boost) * (1 + fb.missed_boost) ** (n_bad - 1), fb.max_weight)
    assert history.weight[at[bad]] == expected
    assert history.weight[at[good]] == min((1 + fb.missed_boost) ** n_after_good, fb.max_weight)
    # ... and in the next MILP's objective: with the same weights, the coefficients are those
    # of the day without the poor visit (it is not in eq. 3's history); its raised weight
    # lifts the poor field's coefficients above what weight 1 would give
    _, vis = loop.planner.sky(day1, None)
    capacity, per_block, _ = check_inputs(loop.sites, loop.fields, vis, None, None, None)
    cfg = loop.planner.milp_config

    def coefficients(source: Ledger, weight: np.ndarray) -> np.ndarray:
        h = align_history(source.history(ids, until=day1.start), ids)
        model = build_model(vis, loop.fields.priority, weight, h, capacity, per_block, cfg)
        return model.c[:model.n_y][model.field == at[bad]]

    raised = coefficients(loop.ledger, history.weight)
    np.testing.assert_array_equal(raised, coefficients(other.ledger, history.weight))
    plain = coefficients(loop.ledger, np.where(np.arange(len(ids)) == at[bad], 1.0,
                                               history.weight))
    assert raised.size and (raised > plain).all()


SITES = load_run_config().sites()
H = load_run_config().horizon_at(0)


def test_a_poor_target_visit_is_never_observed_and_is_planned_again_while_its_window_lasts():
    b = TargetBook(Ledger(":memory:"), SITES, survey=load_run_config().visibility,
                   config=load_run_config().follow_up)
    b.new_plan(RunningPlan(H, compute_ephemeris(SITES, H)), H.start)
    t = Target(target_id="at1", name="AT", ra_deg=150.0, dec_deg=-20.0, window_start=H.start,
               window_end=H.end, priority=5.0, duration_s=600.0, filter="r")
    b.submit(t, H.start)
    starts = []
    while b.targets["at1"].state == TargetStatus.SCHEDULED:
        block = b.blocks["at1"][0]
        starts.append(block.start)
        rec = visit(block, False)
        assert b.ledger.record(rec)
        judged, changed = b.on_result(rec, rec.end)
        assert judged.state != TargetStatus.OBSERVED and judged.visits_done == 0
        assert block.site in changed  # its block was replaced
    assert len(starts) > 2 and starts == sorted(starts)
    assert b.targets["at1"].state == TargetStatus.PENDING  # no start left tonight
    b.expire(H.end)
    gone = b.targets["at1"]
    assert gone.state == TargetStatus.EXPIRED and "without a completed, quality-ok" in gone.reason
    # a target's visits are no survey coverage: its field id is negative, outside the catalogue
    assert all(r.field_id < 0 for r in b.ledger.records())
