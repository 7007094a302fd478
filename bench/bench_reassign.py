"""Site-level near-real-time reassignment through the node graph: FAULT -> new queue revision.

Starts the night's processes on a small graph (default: the shipped config with the 2-site
set and 100 fields), waits for every telescope's first queue, then injects ``--faults``
faults one after the other through each driver's ``set_state`` service (SetTelescopeState
FAULT, then IDLE to repair it), sites and telescopes in turn, and prints per fault the wall
seconds from the service call to the first new TelescopeQueue revision on a site-mate of
the failed telescope (its pending work moved there), and from the repair call to the
telescope's own new revision (re-dispatched with it). Issue 11's limit: <= 0.1 s.
A site process that asks for a restart (exit status 75) is started again as tasched-night
would (``graph_bench.py``); the restart is printed, and the rows measured after it are marked.

The time is taken in the subscription callback of this process (``time.perf_counter`` when
the message is handed over), so it holds the driver's service, its status, the site's
reassignment and send, and DDS delivery both ways -- what an operator sees.

Usage: ``.venv/bin/python bench/bench_reassign.py [--speed 1] [--faults 10] [--domain-id 186]
[--settle S] [--set k=v ...]``.
"""

from __future__ import annotations

import os
import statistics
import time

from graph_bench import BenchGraph, BenchOptions

OPTIONS = BenchOptions(speeds=(1.0,), domain_id=186, settle_s=2.0,
                       settle_help="wall seconds to wait after the first queues before the "
                                   "first fault",
                       overrides=("inputs.site_set=n2", "inputs.fields=100"))


def trial(speed: float, n_faults: int, overrides: list[str], domain_id: int,
          settle_s: float) -> tuple[list[tuple[str, str, float, float, bool]], list[str]]:
    """One night at ``speed``: per injected event (site/telescope, event, answer s, queue s,
    after a restart), and the trial's restarts."""
    from rosgraph_msgs.msg import Clock
    from tasched_interfaces.msg import TelescopeQueue, TelescopeStatus
    from tasched_interfaces.srv import SetTelescopeState

    from tasched_ros.core.config import load_run_config
    from tasched_ros.ros import names, qos
    from tasched_ros.ros.harness import RosHarness, RosTimeout

    config = load_run_config(None, overrides)
    rows = []
    with BenchGraph("bench_reassign", config, overrides, speed, domain_id) as graph:
        with RosHarness("bench_reassign", domain_id=domain_id) as ros:
            # the clock starts once every node of the night subscribes, the supervisor's
            # monitor included: this process stands in for it
            ros.collect(Clock, names.CLOCK_TOPIC, qos.CLOCK_QOS)
            arrivals: dict[tuple[str, str], list[tuple[float, int]]] = {}
            for s in config.sites():
                for t in s.telescopes:
                    got = arrivals.setdefault((s.name, t.name), [])
                    ros.node.create_subscription(
                        TelescopeQueue, names.queue_topic(s.name, t.name),
                        lambda msg, got=got: got.append((time.perf_counter(), msg.revision)),
                        qos.TELESCOPE_QUEUE_QOS)
            graph.wait_for_first_queues(arrivals)
            clients = {key: ros.node.create_client(SetTelescopeState,
                                                   names.set_state_service(*key))
                       for key in arrivals}
            for client in clients.values():
                client.wait_for_service(timeout_sec=30.0)  # discovery is not part of the figure
            graph.sleep(settle_s)
            order = [k for s in config.sites() for k in arrivals if k[0] == s.name]
            for k in range(n_faults):
                if "global_scheduler" in graph.ended:  # its horizon is over: so is the night
                    print(f"the night ended after {k} of {n_faults} faults", flush=True)
                    break
                site, tel = order[k % len(order)]
                mates = [key for key in arrivals if key[0] == site and key[1] != tel]
                for event, state, watch in (("fault", TelescopeStatus.FAULT, mates),
                                            ("repair", TelescopeStatus.IDLE, [(site, tel)])):
                    held = {key: len(arrivals[key]) for key in watch}
                    request = SetTelescopeState.Request(site=site, telescope=tel, state=state,
                                                        reason=f"bench {event} {k}")
                    t0 = time.perf_counter()
                    future = clients[(site, tel)].call_async(request)
                    graph.wait_for(future.done, 30.0, "the SetTelescopeState answer")
                    answered = time.perf_counter() - t0
                    if not future.result().success:
                        rows.append((f"{site}/{tel}", f"{event} refused", answered, float("nan"),
                                     graph.restarted() > 0))
                        continue
                    try:
                        graph.wait_for(lambda held=held: any(len(arrivals[key]) > n
                                                             for key, n in held.items()),
                                       5.0, f"a new queue revision after the {event}")
                        first = min(arrivals[key][n][0] for key, n in held.items()
                                    if len(arrivals[key]) > n)
                        rows.append((f"{site}/{tel}", event, answered, first - t0,
                                     graph.restarted() > 0))
                    except RosTimeout:  # nothing pending to move: no queue changed
                        rows.append((f"{site}/{tel}", f"{event}, no change", answered,
                                     float("nan"), graph.restarted() > 0))
                    graph.sleep(0.5)
        return rows, graph.restart_lines()


def main() -> None:
    parser = OPTIONS.parser(__doc__)
    parser.add_argument("--faults", type=int, default=10)
    args = OPTIONS.parse(parser)
    for speed in args.speed:
        rows, restarts = trial(speed, args.faults, args.overrides, args.domain_id, args.settle)
        print(f"\nspeed {speed:g}x ({' '.join(args.overrides) or 'shipped config'}), load "
              f"{os.getloadavg()[0]:.1f}:")
        print(f"{'telescope':<22} {'event':<18} {'answer s':>9} {'queue s':>8}")
        for where, event, answered, queued, after_restart in rows:
            print(f"{where:<22} {event:<18} {answered:9.3f} {queued:8.3f}"
                  f"{' *' if after_restart else ''}")
        print("\n".join(restarts))
        for event in ("fault", "repair"):
            times = [q for _, e, _, q, _ in rows if e == event]
            after = sum(r for _, e, _, _, r in rows if e == event)
            if times:
                print(f"{event}: n {len(times)}, median {statistics.median(times) * 1e3:.1f} ms, "
                      f"max {max(times) * 1e3:.1f} ms (call -> TelescopeQueue revision, wall"
                      f"{f'; {after} of {len(times)} after a restart' if after else ''})")


if __name__ == "__main__":
    main()
