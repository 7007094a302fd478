"""A target of opportunity through the node graph: SubmitTarget call -> new TelescopeQueue.

Starts the night's processes (the shipped config: 20 sites x 2 telescopes, 1000 fields) at a
sim speed, waits for every telescope's first queue, then submits ``--targets`` targets one
after the other (RA spread over the night sky, each its whole remaining horizon as window)
and prints, per target, the wall seconds from the service call to the first new queue
revision that holds its follow-up task, and the service's own answer time. Target: <= 1 s.
A site process that asks for a restart (exit status 75) is started again as tasched-night
would (``graph_bench.py``); the restart is printed, and the rows measured after it are marked.

Usage: ``.venv/bin/python bench/bench_too.py [--speed 1 --speed 2000] [--targets 5]
[--settle S] [--domain-id 185] [--set k=v ...]``.
"""

from __future__ import annotations

import os
import statistics
import time

from graph_bench import BenchGraph, BenchOptions

OPTIONS = BenchOptions(speeds=(1.0, 2000.0), domain_id=185, settle_s=0.0,
                       settle_help="wall seconds to wait after the first queues before "
                                   "submitting")


def trial(speed: float, n_targets: int, overrides: list[str], domain_id: int,
          settle_s: float) -> tuple[list[tuple], list[str]]:
    """One night at ``speed``: per target (target, site/telescope, call time, answer s, queue s,
    after a restart), and the trial's restarts.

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

    config = load_run_config(None, overrides)
    horizon = config.horizon_at(0)
    rows = []
    with BenchGraph("bench_too", config, overrides, speed, domain_id) as graph:
        with RosHarness("bench_too", domain_id=domain_id) as ros:
            clock = ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
            queues = {(s.name, t.name): ros.collect(TelescopeQueue,
                                                    names.queue_topic(s.name, t.name),
                                                    qos.TELESCOPE_QUEUE_QOS)
                      for s in config.sites() for t in s.telescopes}
            graph.wait_for_first_queues(queues)
            client = ros.node.create_client(SubmitTarget, names.SUBMIT_TARGET_SERVICE)
            client.wait_for_service(timeout_sec=30.0)  # discovery is not part of the figure
            graph.sleep(settle_s)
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
                graph.wait_for(future.done, 30.0, "the SubmitTarget answer")
                answered = time.perf_counter() - t0
                answer = future.result()
                if not answer.accepted or not answer.reason.startswith("SCHEDULED"):
                    rows.append((target_id, answer.reason[:60], called, answered,
                                 float("nan"), graph.restarted() > 0))
                    continue

                def arrived(target_id=target_id, held=held):
                    return [key for key, q in queues.items() if q and q[-1].revision
                            > held.get(key, 0)
                            and any(t.mode == SchedulingBlock.MODE_FOLLOW_UP
                                    and f"/{target_id}/" in t.block_id for t in q[-1].tasks)]
                try:
                    graph.wait_for(arrived, 30.0, f"a queue with {target_id}")
                    where, queued = "/".join(arrived()[0]), time.perf_counter() - t0
                except RosTimeout:  # e.g. its site was restarting: the next target still runs
                    where, queued = "no queue in 30 s", float("nan")
                rows.append((target_id, where, called, answered, queued,
                             graph.restarted() > 0))
                graph.sleep(0.5)
        return rows, graph.restart_lines()


def main() -> None:
    parser = OPTIONS.parser(__doc__)
    parser.add_argument("--targets", type=int, default=5)
    args = OPTIONS.parse(parser)
    for speed in args.speed:
        rows, restarts = trial(speed, args.targets, args.overrides, args.domain_id,
                               args.settle)
        print(f"\nspeed {speed:g}x ({' '.join(args.overrides) or 'shipped config'}, "
              f"first target {args.settle:g} s after the first queues, load "
              f"{os.getloadavg()[0]:.1f}):")
        print(f"{'target':<8} {'queue at':<22} {'called (unix s)':>16} {'answer s':>9} "
              f"{'queue s':>8}")
        for target_id, where, called, answered, queued, after_restart in rows:
            print(f"{target_id:<8} {where:<22} {called:16.3f} {answered:9.3f} {queued:8.3f}"
                  f"{' *' if after_restart else ''}")
        print("\n".join(restarts))
        times = [r[4] for r in rows if r[4] == r[4]]
        after = sum(r[5] for r in rows if r[4] == r[4])
        if times:
            print(f"median {statistics.median(times):.3f} s, max {max(times):.3f} s "
                  f"(call -> TelescopeQueue revision, wall"
                  f"{f'; {after} of {len(times)} after a restart' if after else ''})")


if __name__ == "__main__":
    main()
