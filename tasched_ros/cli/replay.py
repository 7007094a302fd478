"""``tasched-replay BAG [--rate R]``: publish a recorded night back onto DDS, with ``/clock``.

Every topic of the bag gets a publisher of its type; topics their recorded publishers offered
latched (transient_local) are offered latched again, so a tool that joins late still gets the
last site plan or queue. Messages go out as recorded (serialized bytes, no decoding), at their
log times scaled by ``--rate`` (bag seconds per wall second: a simulated night recorded at 2000x
replays in the same wall time with ``--rate 2000``). ``/clock`` is not replayed from the bag but
published afresh at ``--clock-hz`` with the playback time, so nodes with ``use_sim_time`` follow
the replay. Runs on the environment's ``ROS_DOMAIN_ID`` with localhost discovery unless set.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from rosgraph_msgs.msg import Clock

from ..record.bag_reader import BagError, open_reader
from ..ros import qos
from ..ros.bag_types import message_class, replay_qos
from ..ros.harness import RosHarness
from ..ros.timeconv import ns_to_time_msg

CLOCK_TOPIC = "/clock"
EXIT_BAD_INPUT = 2


def positive(text: str) -> float:
    value = float(text)
    if not value > 0:
        raise argparse.ArgumentTypeError(f"must be > 0, got {text!r}")
    return value


def non_negative(text: str) -> float:
    value = float(text)
    if not value >= 0:
        raise argparse.ArgumentTypeError(f"must be >= 0, got {text!r}")
    return value


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(prog="tasched-replay", description=__doc__.split("\n")[0])
    parser.add_argument("bag", type=Path, help="bag folder (or a run folder holding bag/)")
    parser.add_argument("--rate", type=positive, default=1.0,
                        help="bag seconds per wall second (default 1)")
    parser.add_argument("--clock-hz", type=non_negative, default=10.0,
                        help="/clock messages per wall second (default 10, 0 = none)")
    parser.add_argument("--delay", type=non_negative, default=1.0,
                        help="wall seconds between creating the publishers and the first "
                             "message, for subscribers to match (default 1)")
    parser.add_argument("--linger", type=non_negative, default=2.0,
                        help="wall seconds to keep the latched topics offered after the last "
                             "message (default 2)")
    parser.add_argument("--topic", dest="topics", action="append", default=None,
                        help="replay only this topic (repeatable; default all)")
    return parser.parse_args(argv)


class Player:
    """The publishers of one replay and the playback clock."""

    def __init__(self, node, connections, rate: float, clock_hz: float) -> None:
        self.node, self.rate = node, rate
        self.clock_period = 1.0 / clock_hz if clock_hz > 0 else None
        self.clock_pub = (node.create_publisher(Clock, CLOCK_TOPIC, qos.CLOCK_QOS)
                          if self.clock_period else None)
        self.pubs = {}
        for c in connections:
            if c.topic in self.pubs or c.topic == CLOCK_TOPIC:
                continue
            offered = list(getattr(c.ext, "offered_qos_profiles", ()))
            self.pubs[c.topic] = node.create_publisher(
                message_class(c.msgtype), c.topic, replay_qos(offered))
        self.bag_t0 = self.wall_t0 = 0.0
        self.last_clock_wall = float("-inf")

    def start(self, bag_t0_ns: int) -> None:
        self.bag_t0, self.wall_t0 = bag_t0_ns, time.monotonic()

    def bag_now_ns(self) -> int:
        return int(self.bag_t0 + (time.monotonic() - self.wall_t0) * self.rate * 1e9)

    def publish_clock(self) -> None:
        if self.clock_pub is not None:
            self.clock_pub.publish(Clock(clock=ns_to_time_msg(self.bag_now_ns())))
            self.last_clock_wall = time.monotonic()

    def wait_until(self, t_ns: int) -> None:
        """Sleep until bag time ``t_ns``, publishing /clock on the way."""
        while True:
            due = self.wall_t0 + (t_ns - self.bag_t0) / (self.rate * 1e9)
            now = time.monotonic()
            if self.clock_period and now - self.last_clock_wall >= self.clock_period:
                self.publish_clock()
            if now >= due:
                return
            step = due - now
            if self.clock_period:
                step = min(step, self.last_clock_wall + self.clock_period - now)
            time.sleep(max(step, 0.0))

    def linger(self, seconds: float) -> None:
        end = time.monotonic() + seconds
        while time.monotonic() < end:
            time.sleep(min(self.clock_period or seconds, max(end - time.monotonic(), 0.0)))
            self.publish_clock()


def play(args: argparse.Namespace) -> int:
    count, t_last = 0, None
    with open_reader(args.bag) as reader:
        wanted = [c for c in reader.connections
                  if c.topic != CLOCK_TOPIC and (args.topics is None or c.topic in args.topics)]
        if args.topics is not None:
            missing = sorted(set(args.topics) - {c.topic for c in wanted})
            if missing:
                raise BagError(f"topics not in the bag: {', '.join(missing)}")
        with RosHarness("bag_replay") as ros:
            player = Player(ros.node, wanted, args.rate, args.clock_hz)
            print(f"tasched-replay: {len(player.pubs)} topics from {args.bag} at x{args.rate:g}",
                  flush=True)
            time.sleep(args.delay)
            started = time.monotonic()
            for conn, t_ns, raw in reader.messages(connections=wanted):
                if count == 0:
                    player.start(t_ns)
                player.wait_until(t_ns)
                player.pubs[conn.topic].publish(bytes(raw))
                count, t_last = count + 1, t_ns
            wall = time.monotonic() - started
            span = 0.0 if t_last is None else (t_last - player.bag_t0) / 1e9
            print(f"tasched-replay: {count} messages, {span:.0f} bag s in {wall:.1f} wall s; "
                  f"latched topics offered {args.linger:g} s more", flush=True)
            player.linger(args.linger)
    return 0


def main(argv: list[str] | None = None) -> int:
    """Entry point of ``tasched-replay``."""
    args = parse_args(argv)
    try:
        return play(args)
    except (BagError, ValueError) as exc:
        print(f"tasched-replay: error: {exc}", file=sys.stderr)
        return EXIT_BAD_INPUT
    except KeyboardInterrupt:
        return 130


if __name__ == "__main__":
    raise SystemExit(main())
