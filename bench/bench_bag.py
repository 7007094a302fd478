"""Bag writing: throughput and memory of the recorder's writer over a long synthetic night.

Writes site-plan-sized and result-sized CDR messages (real tasched_interfaces definitions)
through :class:`BagWriter` with a flush every ``--flush-every`` messages (the recorder flushes on
a wall timer), sampling the process's RSS; then reads the bag back with rosbags. Prints a
markdown table. Memory should stay flat: only the pending chunk (<= 1 MiB) and ~150 bytes of
index per chunk are held. Usage: ``.venv/bin/python bench/bench_bag.py [--messages 500000]``.
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path[:0] = [str(ROOT)]

from rosbags.typesys import Stores, get_typestore  # noqa: E402

from tasched_ros.record.bag_reader import read_messages  # noqa: E402
from tasched_ros.record.bag_writer import BagWriter  # noqa: E402
from tasched_ros.record.typestore import BagTypes  # noqa: E402

RESULT = "tasched_interfaces/msg/ObservationResult"
CLOCK = "rosgraph_msgs/msg/Clock"


def rss_mb() -> float:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmRSS:"):
            return int(line.split()[1]) / 1024
    return float("nan")


def payloads(types: BagTypes) -> dict[str, bytes]:
    store = types.store
    jazzy = get_typestore(Stores.ROS2_JAZZY)
    t = jazzy.types["builtin_interfaces/msg/Time"]
    result = store.types[RESULT]
    header = jazzy.types["std_msgs/msg/Header"](stamp=t(sec=1, nanosec=0), frame_id="")
    msg = result(header=header, task_id="task-000123", block_id="blk-42", field_id=123,
                 site="alma", telescope="t1", start=t(sec=1, nanosec=0), end=t(sec=2, nanosec=0),
                 outcome=0, airmass=1.2, seeing_arcsec=0.9, sky_brightness_mag_arcsec2=21.0,
                 limiting_mag_5sigma=22.5, quality_ok=True, reason="")
    clock = jazzy.types[CLOCK](clock=t(sec=1, nanosec=0))
    return {RESULT: bytes(store.serialize_cdr(msg, RESULT)),
            CLOCK: bytes(jazzy.serialize_cdr(clock, CLOCK))}


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    parser.add_argument("--messages", type=int, default=500_000)
    parser.add_argument("--flush-every", type=int, default=2000)
    args = parser.parse_args()
    types = BagTypes()
    data = payloads(types)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / "bag"
        samples = []
        t0 = time.perf_counter()
        with BagWriter(path, types) as bag:
            conns = {name: bag.add_topic(f"/topic_{k}", name, []) for k, name in enumerate(data)}
            names = list(data)
            for k in range(args.messages):
                name = names[k % 2]
                bag.write(conns[name], k * 1_000_000, k * 1_000_000, data[name])
                if (k + 1) % args.flush_every == 0:
                    bag.flush()
                if k % (args.messages // 10) == 0:
                    samples.append(rss_mb())
        write_s = time.perf_counter() - t0
        size = (path / "bag.mcap").stat().st_size
        t0 = time.perf_counter()
        read = sum(1 for _ in read_messages(path))
        read_s = time.perf_counter() - t0
    print("| messages | write s | msgs/s | MB on disk | RSS MB at 0%..90% | read back s |")
    print("|---|---|---|---|---|---|")
    print(f"| {args.messages} | {write_s:.2f} | {args.messages / write_s:,.0f} | "
          f"{size / 1e6:.1f} | {' '.join(f'{s:.0f}' for s in samples)} | {read_s:.2f} "
          f"({read} decoded) |")


if __name__ == "__main__":
    main()
