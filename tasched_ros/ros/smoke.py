"""``tasched-smoke``: a tiny end-to-end round over real DDS, printing what it did.

Stands in for ``make night`` until the night simulation exists. It starts ``tasched-echo`` as a
separate process (params from ``share/tasched_ros/config/smoke.yaml``), then from this process
publishes a SitePlan and a TelescopeQueue, reads their echoes, fetches the plan back through
the GetSitePlan service, runs one ExecuteObservation goal, and checks that a late subscriber
still receives the latched plan. Exits 0 if every step worked.
"""

from __future__ import annotations

import os
import sys
import time
from collections.abc import Sequence
from pathlib import Path

from ament_index_python.packages import get_package_share_directory
from tasched_interfaces import msg as tmsg
from tasched_interfaces import srv as tsrv
from tasched_interfaces.action import ExecuteObservation

from tasched_ros.ros import env, qos
from tasched_ros.ros.harness import (
    RosHarness,
    console_script,
    start_process,
    stop_process,
)
from tasched_ros.ros.timeconv import to_time_msg


def _plan(now: float) -> tmsg.SitePlan:
    start = now - now % 1800.0
    plan = tmsg.SitePlan(
        site="smoke_site", plan_id=f"smoke-{int(start)}", slot_s=300.0, block_s=1800.0
    )
    plan.header.stamp = to_time_msg(now)
    plan.horizon_start = to_time_msg(start)
    plan.horizon_end = to_time_msg(start + 3 * 1800.0)
    for k, (field_id, ra, dec) in enumerate([(101, 150.1, 2.2), (102, 210.8, -12.5)]):
        plan.blocks.append(
            tmsg.SchedulingBlock(
                block_id=f"{plan.plan_id}-b{k}",
                field=tmsg.SkyField(id=field_id, ra_deg=ra, dec_deg=dec, priority=1.0),
                site=plan.site,
                block_index=k,
                start=to_time_msg(start + k * 1800.0),
                end=to_time_msg(start + (k + 1) * 1800.0),
                visible_slots=[6 * k + s for s in range(6)],
                priority=1.0,
                score=0.8 - 0.1 * k,
                mode=tmsg.SchedulingBlock.MODE_SURVEY,
                filter="r",
                exposure_s=30.0,
                n_telescopes=1,
            )
        )
    return plan


def _task(block: tmsg.SchedulingBlock) -> tmsg.ObservationTask:
    return tmsg.ObservationTask(
        task_id=f"{block.block_id}-t0",
        block_id=block.block_id,
        field=block.field,
        site=block.site,
        telescope="tel_1",
        start=block.start,
        end=block.end,
        filter=block.filter,
        exposure_s=block.exposure_s,
        priority=block.priority,
        mode=block.mode,
    )


def run() -> int:
    """Do the smoke round; return the exit status."""
    domain = os.environ.get("ROS_DOMAIN_ID", "0")
    ns = f"/smoke_{os.getpid()}"
    params = Path(get_package_share_directory("tasched_ros"), "config", "smoke.yaml")
    print(
        f"smoke: ROS_AUTOMATIC_DISCOVERY_RANGE={os.environ[env.DISCOVERY_RANGE_VAR]} "
        f"ROS_DOMAIN_ID={domain} namespace={ns}"
    )
    cmd = [console_script("tasched-echo"), "--ros-args", "--params-file", str(params)]
    proc = start_process([*cmd, "-r", f"__ns:={ns}"])
    print(f"smoke: started tasched-echo (pid {proc.pid}) with {params}")
    t0 = time.monotonic()
    try:
        with RosHarness("tasched_smoke") as ros:
            plan = _plan(time.time())
            got = ros.collect(tmsg.SitePlan, f"{ns}/out/site_plan", qos.SITE_PLAN_QOS)
            pub = ros.publisher(tmsg.SitePlan, f"{ns}/in/site_plan", qos.reliable_stream(10))
            ros.wait_for(lambda: ros.node.count_publishers(f"{ns}/out/site_plan"), 15.0, "echo")
            pub.publish(plan)
            ros.wait_for(lambda: plan in got, 10.0, "the echoed SitePlan")
            print(
                f"smoke: SitePlan {plan.plan_id} with {len(plan.blocks)} blocks "
                "went out and came back intact"
            )

            queue = tmsg.TelescopeQueue(
                site=plan.site,
                telescope="tel_1",
                plan_id=plan.plan_id,
                revision=1,
                tasks=[_task(b) for b in plan.blocks],
            )
            qgot = ros.collect(tmsg.TelescopeQueue, f"{ns}/out/telescope_queue", qos.latched())
            qpub = ros.publisher(
                tmsg.TelescopeQueue, f"{ns}/in/telescope_queue", qos.reliable_stream(10)
            )
            ros.wait_for(
                lambda: ros.node.count_publishers(f"{ns}/out/telescope_queue"), 10.0, "echo"
            )
            qpub.publish(queue)
            ros.wait_for(lambda: queue in qgot, 10.0, "the echoed TelescopeQueue")
            print(
                f"smoke: TelescopeQueue revision {queue.revision} "
                f"with {len(queue.tasks)} tasks echoed"
            )

            answer = ros.call(
                tsrv.GetSitePlan,
                f"{ns}/srv/get_site_plan",
                tsrv.GetSitePlan.Request(site=plan.site),
            )
            if not (answer.found and answer.plan == plan):
                raise AssertionError("GetSitePlan did not return the published plan")
            print(f"smoke: GetSitePlan(site={plan.site}) returned plan {answer.plan.plan_id}")

            result, feedback = ros.run_action(
                ExecuteObservation,
                f"{ns}/execute_observation",
                ExecuteObservation.Goal(task=queue.tasks[0]),
            )
            phases = " -> ".join(f"{f.phase}({f.progress:.2f})" for f in feedback)
            outcome = {0: "COMPLETED", 1: "FAILED", 2: "ABORTED", 3: "SKIPPED"}[
                result.result.outcome
            ]
            print(
                f"smoke: ExecuteObservation {queue.tasks[0].task_id}: {phases}; "
                f"outcome {outcome}, "
                f"airmass {result.result.airmass}, seeing {result.result.seeing_arcsec} arcsec"
            )

            late = ros.collect(tmsg.SitePlan, f"{ns}/out/site_plan", qos.SITE_PLAN_QOS)
            ros.wait_for(lambda: late, 10.0, "the latched plan on a late subscriber")
            print(f"smoke: a late subscriber received the latched plan {late[-1].plan_id}")
    except Exception as exc:  # noqa: BLE001
        print(f"smoke: FAILED: {exc}", file=sys.stderr)
        print(stop_process(proc), file=sys.stderr)
        return 1
    out = stop_process(proc)
    print(f"smoke: tasched-echo stopped (exit {proc.returncode}); its log:")
    for line in out.strip().splitlines():
        print(f"    {line}")
    print(f"smoke: all steps passed in {time.monotonic() - t0:.1f} s over DDS (localhost only)")
    return 0


def main(args: Sequence[str] | None = None) -> int:
    """Entry point of ``tasched-smoke``."""
    del args
    return run()


if __name__ == "__main__":
    raise SystemExit(main())
