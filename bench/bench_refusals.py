"""A flood of malformed results at a running site process: how fast it refuses, does it live.

Starts ``tasched-site`` (site scheduler + 2 mock drivers, the n2 test config) on its own ROS
domain, publishes ``--n`` ObservationResults with ``outcome=9`` on a telescope's result topic
as fast as rclpy publishes, then prints: the publish rate, how many the site refused and
counted (``rejected_messages`` in /diagnostics) and by when, how many refusal lines it
logged (at most one a second per topic), whether the process is still alive and still
answers GetSitePlan.

Usage: ``.venv/bin/python bench/bench_refusals.py [--n 5000] [--domain-id 143]``.
"""

from __future__ import annotations

import argparse
import tempfile
import time

from diagnostic_msgs.msg import DiagnosticArray
from tasched_interfaces.msg import ObservationResult
from tasched_interfaces.srv import GetSitePlan

from tasched_ros.ros import names, qos
from tasched_ros.ros.harness import RosHarness, console_script, start_process, stop_process
from tasched_ros.ros.timeconv import to_time_msg

OVERRIDES = ["inputs.site_set=n2", "inputs.fields=50", "horizon.hours=3"]
SITE, TEL = "subaru", "t1"


def rejected(diagnostics: list) -> int:
    for array in reversed(diagnostics):
        for status in array.status:
            if status.name == f"/{SITE}/site_scheduler":
                return int(next(kv.value for kv in status.values
                                if kv.key == "rejected_messages"))
    return -1


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--n", type=int, default=5000)
    parser.add_argument("--domain-id", type=int, default=143)
    args = parser.parse_args()
    cmd = [console_script("tasched-site"), "--ros-args", "-p", "use_sim_time:=true",
           "-p", f"overrides:={OVERRIDES!r}", "-p", f"site:={SITE}"]
    log = tempfile.TemporaryFile("w+")  # a pipe nobody reads would block the node's logging
    proc = start_process(cmd, args.domain_id, stdout=log)
    try:
        with RosHarness("refusal_bench", domain_id=args.domain_id) as ros:
            diags = ros.collect(DiagnosticArray, names.DIAGNOSTICS_TOPIC, qos.DIAGNOSTICS_QOS)
            pub = ros.publisher(ObservationResult, names.result_topic(SITE, TEL),
                                qos.TELESCOPE_RESULT_QOS, timeout=60.0)
            ros.wait_for(lambda: rejected(diags) == 0, 30, "the site's diagnostics")
            bad = ObservationResult(task_id="flood", block_id="b", site=SITE, telescope=TEL,
                                    outcome=9, start=to_time_msg(1.8e9),
                                    end=to_time_msg(1.8e9 + 30))
            t0 = time.monotonic()
            for _ in range(args.n):
                pub.publish(bad)
            t_pub = time.monotonic() - t0
            # keep_last 1000 on both sides: a burst beyond it may be dropped by DDS itself,
            # so wait until the count stops growing (diagnostics come once a wall second)
            counts = [(time.monotonic(), rejected(diags))]
            while len(counts) < 4 or counts[-1][1] != counts[-4][1]:
                time.sleep(1.0)
                counts.append((time.monotonic(), rejected(diags)))
            last_change = next(t for t, c in counts if c == counts[-1][1])
            t_all = last_change - t0
            answer = ros.call(GetSitePlan, names.get_site_plan_service(SITE),
                              GetSitePlan.Request(site=SITE))
            alive = proc.poll() is None
    finally:
        stop_process(proc)
        log.seek(0)
        lines = sum("refused" in line for line in log)
    seen = rejected(diags)
    print(f"published {args.n} bad results in {t_pub:.2f} s ({args.n / t_pub:.0f}/s)")
    print(f"the site refused and counted {seen} (the rest never reached it: keep_last 1000) "
          f"by {t_all:.2f} s, as diagnostics (once a wall second) showed")
    print(f"site process alive: {alive}; GetSitePlan answered: {answer is not None} "
          f"(found={answer.found}: no plan was sent); refusal lines logged: {lines}")


if __name__ == "__main__":
    main()
