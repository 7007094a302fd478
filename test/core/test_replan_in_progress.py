"""A re-plan never cuts or repeats the work in hand at its take-over instant.

Cerro Tololo is exposing a target of opportunity when ALMA's closure re-plans the rest of the
night: the global level (``SurveyLoop.replan``, then the ``TargetBook``'s new plan) and the
site (its dispatch of the re-plan at its start) are driven in-process as the nodes drive them.
The target's visit began before the take-over and ends after it: it must finish where it is,
count once, and the re-plan must plan it neither again nor elsewhere. The same night once more
with the global scheduler killed and started again while the visit exposes, just before the
re-plan: a new book on the ledger, the running plan sent again (the site takes a revision
above the one it holds only), then the re-plan -- the visit still finishes once, and its
result names a block the restarted scheduler sent (else the node refuses it).
"""

from __future__ import annotations

import math
import time
from dataclasses import replace

import pytest
import yaml
from pair_night import PAIR_SITES

from tasched_ros.core.config import load_run_config
from tasched_ros.core.loop.replan import ReplanWatch
from tasched_ros.core.loop.survey_loop import PlannedHorizon, SurveyLoop
from tasched_ros.core.loop.targets import RunningPlan, TargetBook
from tasched_ros.core.model import Fault, Horizon, Mode, Outcome, SchedulingBlock
from tasched_ros.core.planning.follow_up import carry_over
from tasched_ros.core.sim.simulator import conditions_lookup
from tasched_ros.core.site.dispatch import SiteQueues
from tasched_ros.core.site.revise import revise, take_over
from tasched_ros.core.site.site_run import SiteRunner
from tasched_ros.core.survey.ledger import Ledger
from tasched_ros.core.survey.targets import Target, TargetStatus


def site_blocks(book: TargetBook, planned: PlannedHorizon, site: str):
    """What the site's SitePlan carries: the follow-up blocks first, then the survey's."""
    return [*book.blocks_for(site), *planned.plan.for_site(site)]


@pytest.fixture(scope="module", params=["replan", "restart"])
def night(tmp_path_factory, request):
    """The pair night: ALMA out from 02:10, the target submitted at 03:00, the re-plan.

    ``restart``: the global scheduler restarted at the instant the re-plan falls due.
    """
    table = tmp_path_factory.mktemp("replan") / "sites.yaml"
    table.write_text(yaml.safe_dump(PAIR_SITES))
    cfg = load_run_config(None, [
        f"inputs.sites={table}", "inputs.site_set=pair", "inputs.fields=50",
        "horizon.start=2026-03-21T02:00:00Z", "horizon.hours=3", "simulation.seed=3",
        "replan.enabled=true"])
    sites = cfg.sites()
    with Ledger(":memory:") as ledger:
        loop = SurveyLoop(cfg, ledger, sites=sites)
        planned = loop.plan(0)
        horizon = planned.plan.horizon
        book = TargetBook(ledger, sites, survey=cfg.visibility, config=cfg.follow_up)
        running = RunningPlan(horizon, planned.planned.ephemeris, planned.forecast_open,
                              planned.plan.plan_id)
        book.new_plan(running, horizon.start)
        closed = horizon.start + 600.0
        faults = [Fault("alma", t.name, closed, horizon.end) for t in sites[0].telescopes]
        runners = {s.name: SiteRunner.start(
            take_over(None, s, site_blocks(book, planned, s.name), horizon,
                      available=[t.name for t in s.telescopes], at=horizon.start,
                      reserve_blocks=planned.reserves[s.name], config=cfg.dispatch),
            conditions_lookup(None, i, horizon, cfg.weather.seeing_median_arcsec),
            faults=faults, limits=cfg.sky_limits(s), quality=cfg.quality)
            for i, s in enumerate(sites)}
        out = {"alma": 0}

        submitted = horizon.start + 3600.0
        for r in runners.values():
            r.stop_at(submitted)
        target = Target("at1", "AT2026x", 150.0, -30.0, submitted, horizon.end, 10.0, 1500.0,
                        "r")
        scheduled, changed = book.submit(target, submitted, out)
        assert scheduled.state == TargetStatus.SCHEDULED and changed == {"cerro_tololo"}
        tololo = runners["cerro_tololo"]
        change = revise(tololo.run.state, site_blocks(book, planned, "cerro_tololo"), submitted)
        tololo.take_plan(change.queues, submitted)

        # the site's reports, the watch's rule: ALMA closed for closed_after_s re-plans
        watch = ReplanWatch(sites)
        watch.planned({}, horizon.start)
        watch.forecast(horizon, None)
        watch.report("cerro_tololo", ["t1", "t2"], horizon.start)
        watch.report("alma", [], closed)
        at = watch.next_due(submitted, horizon.end, cfg.replan)
        trigger = watch.due(at, cfg.replan)
        assert trigger.in_service["alma"] == 0
        for r in runners.values():
            r.stop_at(at)
        ledger.record_many([rec for r in runners.values() for rec in r.run.records])
        sent = set()  # block ids the (restarted) global scheduler sent: results of others refused
        if request.param == "restart":
            held = book.revisions["cerro_tololo"]  # the revision the site holds
            book = TargetBook(ledger, sites, survey=cfg.visibility, config=cfg.follow_up)
            book.new_plan(running, at, out)  # the running plan sent again
            resent = site_blocks(book, planned, "cerro_tololo")
            sent |= {b.block_id for s in sites for b in site_blocks(book, planned, s.name)}
            if book.revisions["cerro_tololo"] > held:
                change = revise(tololo.run.state, resent, at)
                tololo.take_plan(change.queues, at)
        request = loop.replan_request(0, at, 1, trigger.reason, trigger.in_service)
        replanned = loop.replan(0, request, planned, time.monotonic() + cfg.replan.deadline_s)
        sub = replanned.plan.horizon
        book.new_plan(RunningPlan(sub, replanned.planned.ephemeris, replanned.forecast_open,
                                  replanned.plan.plan_id), at, trigger.in_service)
        sent |= {b.block_id for s in sites for b in site_blocks(book, replanned, s.name)}
        before = {name: list(r.run.records) for name, r in runners.items()}
        for s in sites:  # each site dispatches the re-plan at its start
            runner = runners[s.name]
            runner.stop_at(sub.start)
            state: SiteQueues = runner.run.state
            runner.take_plan(take_over(state, s, site_blocks(book, replanned, s.name), sub,
                                       available=sorted(state.available), at=sub.start,
                                       reserve_blocks=replanned.reserves[s.name],
                                       config=cfg.dispatch), sub.start)
        for r in runners.values():
            r.advance(math.inf)
        records = [rec for r in runners.values() for rec in r.run.records]
        fresh = [rec for name, r in runners.items() for rec in r.run.records[len(before[name]):]]
        observed = None
        for rec in fresh:
            if rec.field_id == target.field_id:
                observed, _ = book.on_result(rec, rec.end, trigger.in_service)
        yield {"cfg": cfg, "scheduled": scheduled, "book": book, "sub": sub, "sent": sent,
               "records": records, "observed": observed, "target": target,
               "replanned": replanned}


def test_the_targets_visit_in_progress_at_the_take_over_finishes_once(night):
    sub, target = night["sub"], night["target"]
    visits = [r for r in night["records"] if r.field_id == target.field_id]
    assert len(visits) == 1, [(r.task_id, r.outcome.name, r.start, r.end) for r in visits]
    (visit,) = visits
    assert visit.start < sub.start < visit.end  # exposing when the re-plan took over
    assert visit.outcome == Outcome.COMPLETED and visit.quality_ok, visit.reason
    assert visit.block_id in night["scheduled"].block_ids  # the block it was planned in
    observed = night["observed"]
    assert observed is not None and observed.state == TargetStatus.OBSERVED
    assert observed.visits_done == 1
    assert visit.block_id in night["sent"]  # the (restarted) global scheduler stores it


def test_the_replan_does_not_plan_the_visit_again_nor_drop_it(night):
    """Its block is carried into the re-plan as it was: the same id, the same site."""
    book, scheduled = night["book"], night["scheduled"]
    carried = [b for s in ("alma", "cerro_tololo") for b in book.blocks_for(s)]
    assert [b.block_id for b in carried] == list(scheduled.block_ids)
    (block,) = carried
    sub = night["sub"]
    assert block.start == sub.start  # re-expressed on the re-plan's grid, inside its horizon
    assert all(0 <= s < sub.n_slots for s in block.visible_slots)


def test_no_visit_is_cut_at_the_take_over(night):
    """Survey tasks end with their block; the target's carries on: nothing aborted there."""
    sub = night["sub"]
    cut = [r for r in night["records"] if r.outcome == Outcome.ABORTED and r.end == sub.start]
    assert not cut, [(r.task_id, r.reason) for r in cut]


def test_only_a_block_begun_before_the_take_over_and_still_visible_is_carried():
    """Checked against the slot arithmetic by hand: 300 s slots, a re-plan 6 slots in."""
    day = Horizon(0.0, 36000.0, 300.0, 1800.0)
    sub = Horizon(1800.0, 34200.0, 300.0, 1800.0)
    begun = SchedulingBlock("too/a/x/900/v1", -1, 0.0, 0.0, "x", 0, 900.0, 2700.0,
                            tuple(range(3, 12)), 1.0, 1e6, Mode.FOLLOW_UP)
    carried = carry_over(begun, day, sub)
    assert carried.block_id == begun.block_id and carried.visible_slots == tuple(range(6))
    assert (carried.start, carried.end) == (1800.0, 3600.0)  # its 30 min, from the take-over
    later = replace(begun, start=1800.0, end=3600.0, visible_slots=tuple(range(6, 12)))
    assert carry_over(later, day, sub) is None  # begins under the re-plan: planned afresh
    over = replace(begun, visible_slots=(3, 4, 5))
    assert carry_over(over, day, sub) is None  # its visible run ended at the take-over
    odd = Horizon(1900.0, 34200.0, 300.0, 1800.0)
    assert carry_over(begun, day, odd) is None  # grids that do not line up
