"""A target of opportunity through the node graph: SubmitTarget call -> new TelescopeQueue.

Starts the night's processes (the shipped config: 20 sites x 2 telescopes, 1000 fields) at a
sim speed, waits for every telescope's first queue, then submits ``--targets`` targets one
after the other (RA spread over the night sky, each its whole remaining horizon as window)
and prints, per target, the wall seconds from the service call to the first new queue
revision that holds its follow-up task, and the service's own answer time. Target: <= 1 s.

Usage: ``.venv/bin/python bench/bench_too.py [--speed 1 --speed 2000] [--targets 5]
[--settle S] [--domain-id 185] [--set k=v ...]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path


def trial(speed: float, n_targets: int, overrides: list[str], domain_id: int,
          settle_s: float) -> list[tuple]:
    """One night at ``speed``: (target, site/telescope, call time, answer s, queue s) per target.

    The call's wall time (unix s) matches the processes' log stamps, whose lines split the
    path: the global scheduler's worker wait, plan and send, the site's revise and send.

    ``settle_s`` wall seconds pass between the first queues and the first target: the site
    processes' start-up work (their drivers' first visits) is then behind them.
    """
    from rosgraph_msgs.msg import Clock
    from tasched_interfaces.msg import SchedulingBlock, TelescopeQueue
    from tasched_interfaces.srv import SubmitTarget

    from tasched_ros.core.config import load_run_config
    from tasched_ros.ros import names, qos
    from tasched_ros.ros.harness import RosHarness, RosTimeout
    from tasched_ros.ros.timeconv import from_time_msg, to_time_msg
    from tasched_ros.supervisor.night import (
        child_environment,
        executable,
        process_specs,
        write_params,
    )
    from tasched_ros.supervisor.procgroup import ProcessGroup

    config = load_run_config(None, overrides)
    horizon = config.horizon_at(0)
    run = Path(tempfile.mkdtemp(prefix=f"bench_too_{speed:g}x_"))
    print(f"{speed:g}x: the processes' logs in {run / 'logs'}", flush=True)
    group = ProcessGroup(child_environment(domain_id), run / "logs")
    rows = []
    try:
        for spec in process_specs(config, "", overrides, run, speed):
            path = write_params(spec, run / "params")
            group.start(spec.name, [executable(spec.executable), "--ros-args", "--params-file",
                                    str(path)])
        with RosHarness("bench_too", domain_id=domain_id) as ros:
            clock = ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
            queues = {(s.name, t.name): ros.collect(TelescopeQueue,
                                                    names.queue_topic(s.name, t.name),
                                                    qos.TELESCOPE_QUEUE_QOS)
                      for s in config.sites() for t in s.telescopes}
            try:
                ros.wait_for(lambda: all(queues.values()), 300.0, "every telescope's queue")
            except RosTimeout:  # a site that never got its plan: measure at the others
                print("no queue yet at", [k for k, q in queues.items() if not q], flush=True)
            client = ros.node.create_client(SubmitTarget, names.SUBMIT_TARGET_SERVICE)
            client.wait_for_service(timeout_sec=30.0)  # discovery is not part of the figure
            time.sleep(settle_s)
            for k in range(n_targets):
                now = from_time_msg(clock[-1].clock)
                target_id = f"bench{k}"
                held = {key: q[-1].revision for key, q in queues.items() if q}
                request = SubmitTarget.Request(
                    target_id=target_id, name=target_id, ra_deg=(90.0 + 47.0 * k) % 360.0,
                    dec_deg=-30.0 + 12.0 * k, window_start=to_time_msg(now),
                    window_end=to_time_msg(horizon.end), priority=10.0, duration_s=300.0,
                    filter="r", n_telescopes=1)
                called, t0 = time.time(), time.perf_counter()  # wall: to match the logs
                future = client.call_async(request)
                ros.wait_for(future.done, 30.0, "the SubmitTarget answer")
                answered = time.perf_counter() - t0
                answer = future.result()
                if not answer.accepted or not answer.reason.startswith("SCHEDULED"):
                    rows.append((target_id, answer.reason[:60], called, answered,
                                 float("nan")))
                    continue

                def arrived(target_id=target_id, held=held):
                    return [key for key, q in queues.items() if q and q[-1].revision
                            > held.get(key, 0)
                            and any(t.mode == SchedulingBlock.MODE_FOLLOW_UP
                                    and f"/{target_id}/" in t.block_id for t in q[-1].tasks)]
                ros.wait_for(arrived, 30.0, f"a queue with {target_id}")
                rows.append((target_id, "/".join(arrived()[0]), called, answered,
                             time.perf_counter() - t0))
                time.sleep(0.5)
    finally:
        group.stop(grace_s=3.0)
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speed", type=float, action="append",
                        help="sim speed (repeatable; default 1 and 2000)")
    parser.add_argument("--targets", type=int, default=5)
    parser.add_argument("--domain-id", type=int, default=185)
    parser.add_argument("--settle", type=float, default=0.0,
                        help="wall seconds to wait after the first queues before submitting")
    parser.add_argument("--set", dest="overrides", action="append", default=[])
    args = parser.parse_args()
    os.environ["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    os.environ["ROS_DOMAIN_ID"] = str(args.domain_id)
    for speed in args.speed or [1.0, 2000.0]:
        rows = trial(speed, args.targets, args.overrides, args.domain_id, args.settle)
        print(f"\nspeed {speed:g}x ({' '.join(args.overrides) or 'shipped config'}, "
              f"first target {args.settle:g} s after the first queues):")
        print(f"{'target':<8} {'queue at':<22} {'called (unix s)':>16} {'answer s':>9} "
              f"{'queue s':>8}")
        for target_id, where, called, answered, queued in rows:
            print(f"{target_id:<8} {where:<22} {called:16.3f} {answered:9.3f} {queued:8.3f}")
        times = [r[4] for r in rows if r[4] == r[4]]
        if times:
            print(f"median {statistics.median(times):.3f} s, max {max(times):.3f} s "
                  f"(call -> TelescopeQueue revision, wall)")


if __name__ == "__main__":
    main()
