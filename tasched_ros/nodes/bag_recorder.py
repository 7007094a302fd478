"""``/bag_recorder``: every topic of the graph into a rosbag2 bag (MCAP storage), as it runs.

* **Discovery**: once a (steady) second the graph's topics are listed; a topic with a publisher
  and a known message type gets a raw subscription (serialized CDR, written as-is, no
  deserialize/serialize round trip) and a bag connection carrying its type definition and the
  QoS its publishers offer. A topic that appears mid-night is recorded from then on. Hidden
  topics (a name token starting with ``_``: the actions' plumbing) are left out, as rosbag2
  does, unless ``include_hidden``.
* **QoS**: best effort if any publisher is best effort (a reliable subscriber would hear
  nothing from it), transient_local if every publisher is (their latched messages arrive even
  if sent before the recorder joined). A publisher that joins later and cannot be heard by the
  current subscription gets the topic re-subscribed with the weaker QoS.
* **Times**: log time = the recorder's ROS clock when the message arrived; publish time = its ROS
  clock at the wall instant the publisher sent it (DDS source timestamp), from a short history
  of (wall, ROS) pairs. Both are sim time in a simulated night.
* **Streaming**: chunks of <= 1 MiB go to disk as they fill, and every ``flush_s`` wall seconds
  whatever is pending; a killed recorder loses at most that much (``tasched-bag repair``).
"""

from __future__ import annotations

import bisect
import resource
import signal
import sys
import threading
import time
from collections import deque
from collections.abc import Sequence
from dataclasses import dataclass
from typing import NoReturn

import rclpy
from rclpy.exceptions import ParameterException
from rclpy.executors import SingleThreadedExecutor
from rclpy.node import Node
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy
from rclpy.signals import SignalHandlerOptions
from rclpy.subscription import Subscription
from rclpy.topic_or_service_is_hidden import topic_or_service_is_hidden
from rosbags.interfaces import Connection

from tasched_ros.nodes.common import OK, WARN, Diagnostics, steady_timer
from tasched_ros.record.bag_writer import BagWriter
from tasched_ros.record.typestore import BagTypes, UnknownTypeError
from tasched_ros.ros import env, names
from tasched_ros.ros.bag_types import message_class, to_bag_qos
from tasched_ros.ros.event_handlers import WithoutEventHandlers
from tasched_ros.ros.params import ParameterError, declare
from tasched_ros.ros.participant import first_node
from tasched_ros.ros.runner import EXIT_BAD_PARAMETER, exit_status, tear_down

#: History depth of every recording subscription: room for a burst between two takes.
RECORD_DEPTH = 1000
#: After SIGINT/SIGTERM: stop once nothing arrived for this long (wall s), at most DRAIN_MAX_S.
DRAIN_IDLE_S = 0.5
DRAIN_MAX_S = 3.0
#: Messages held while a sim-time ROS clock still reads 0 (before the first /clock).
EARLY_LIMIT = 10_000
#: (wall, ROS) samples kept to map a publisher's send instant onto the ROS clock.
TIMELINE_SAMPLES = 4096


def subscription_qos(offered: Sequence[QoSProfile]) -> QoSProfile:
    """The strongest subscription QoS that every one of the ``offered`` profiles can serve."""
    best_effort = any(p.reliability == ReliabilityPolicy.BEST_EFFORT for p in offered)
    latched = bool(offered) and all(
        p.durability == DurabilityPolicy.TRANSIENT_LOCAL for p in offered
    )
    return QoSProfile(
        history=HistoryPolicy.KEEP_LAST,
        depth=RECORD_DEPTH,
        reliability=ReliabilityPolicy.BEST_EFFORT if best_effort else ReliabilityPolicy.RELIABLE,
        durability=DurabilityPolicy.TRANSIENT_LOCAL if latched else DurabilityPolicy.VOLATILE,
    )


def serves(offered: QoSProfile, requested: QoSProfile) -> bool:
    """True when a publisher offering ``offered`` is heard by a ``requested`` subscription."""
    reliable_ok = not (
        requested.reliability == ReliabilityPolicy.RELIABLE
        and offered.reliability == ReliabilityPolicy.BEST_EFFORT
    )
    durable_ok = not (
        requested.durability == DurabilityPolicy.TRANSIENT_LOCAL
        and offered.durability == DurabilityPolicy.VOLATILE
    )
    return reliable_ok and durable_ok


class RosTimeline:
    """The ROS time that was current at a past wall instant, from recent (wall, ROS) samples."""

    def __init__(self, size: int = TIMELINE_SAMPLES) -> None:
        self.wall: deque[int] = deque(maxlen=size)
        self.ros: deque[int] = deque(maxlen=size)

    def note(self, wall_ns: int, ros_ns: int) -> None:
        """Record that the ROS clock read ``ros_ns`` at ``wall_ns`` (kept only when it moved)."""
        if not self.ros or (ros_ns != self.ros[-1] and wall_ns >= self.wall[-1]):
            self.wall.append(wall_ns)
            self.ros.append(ros_ns)

    def at(self, wall_ns: int) -> int:
        """ROS time at ``wall_ns``: the last sample not after it (the first if all are)."""
        k = bisect.bisect_right(self.wall, wall_ns) - 1
        return self.ros[max(k, 0)]


@dataclass
class Recording:
    """One recorded topic: its bag connection and current subscription."""

    topic: str
    msgtype: str
    connection: Connection
    qos: QoSProfile
    subscription: Subscription
    count: int = 0
    bytes: int = 0


class BagRecorder(WithoutEventHandlers, Node):
    """The recorder; see the module docstring."""

    def __init__(self, **kwargs) -> None:
        super().__init__(names.BAG_RECORDER_NODE, **kwargs)
        output = declare(
            self, "output", "", "bag folder to create, must not exist ('' = bag_<UTC stamp>)"
        )
        poll_s = declare(
            self, "poll_s", 1.0, "wall s between discovery polls", float_range=(0.05, 60.0)
        )
        flush_s = declare(
            self, "flush_s", 2.0, "wall s between flushes to disk", float_range=(0.1, 600.0)
        )
        self.hidden = declare(
            self, "include_hidden", False, "also record hidden topics (actions' _action/...)"
        )
        output = output or time.strftime("bag_%Y%m%dT%H%M%SZ", time.gmtime())
        try:
            self.bag = BagWriter(output, BagTypes())
        except Exception as exc:  # rosbags refuses an existing folder, the OS a bad path
            raise ParameterError(self.get_name(), "output", str(exc)) from exc
        self.recordings: dict[str, Recording] = {}
        self.refused: dict[str, str] = {}  # topic -> why it is not recorded
        self.timeline = RosTimeline()
        self.early: list[tuple[Recording, bytes]] = []
        # a host that spins this node in another thread may still run a callback while it
        # is destroyed: a write and the close must not interleave (a torn MCAP chunk)
        self.writing = threading.Lock()
        self.closed = False
        self.discover_timer = steady_timer(self, poll_s, self.discover)
        self.flush_timer = steady_timer(self, flush_s, self.bag.flush)
        self.diagnostics = Diagnostics(self, self.diagnose)
        self.discover()

    def discover(self) -> None:
        """Subscribe to every topic with a publisher; re-subscribe where QoS no longer serves."""
        for topic, types in self.get_topic_names_and_types():
            if topic in self.refused or (topic_or_service_is_hidden(topic) and not self.hidden):
                continue
            offered = [p.qos_profile for p in self.get_publishers_info_by_topic(topic)]
            if not offered:
                continue
            have = self.recordings.get(topic)
            if have is None:
                self.start(topic, types[0], offered)
                if len(types) > 1:
                    self.get_logger().warning(f"{topic} has types {types}: recording {types[0]}")
            elif not all(serves(p, have.qos) for p in offered):
                self.resubscribe(have, subscription_qos(offered))

    def start(self, topic: str, msgtype: str, offered: Sequence[QoSProfile]) -> None:
        try:
            cls = message_class(msgtype)
            connection = self.bag.add_topic(topic, msgtype, [to_bag_qos(p) for p in offered])
        except (ValueError, UnknownTypeError) as exc:
            self.refused[topic] = f"{msgtype}: {exc}"
            self.get_logger().warning(f"not recording {topic}: {self.refused[topic]}")
            return
        qos = subscription_qos(offered)
        rec = Recording(topic, msgtype, connection, qos, self.subscribe(cls, topic, qos))
        self.recordings[topic] = rec

    def subscribe(self, cls: type, topic: str, qos: QoSProfile) -> Subscription:
        return self.create_subscription(
            cls,
            topic,
            lambda raw, info: self.on_message(topic, raw, info),
            qos,
            raw=True,
        )

    def resubscribe(self, rec: Recording, qos: QoSProfile) -> None:
        """Replace the subscription by one with ``qos``, keeping what the old one holds.

        The old subscription can hold messages DDS delivered but the executor has not taken
        yet (the discovery timer runs first when both are ready): they are taken and written
        before it goes, or they would be lost with it.
        """
        self.get_logger().info(f"{rec.topic}: a publisher needs weaker QoS, re-subscribing")
        old = rec.subscription
        rec.qos = qos
        rec.subscription = self.subscribe(message_class(rec.msgtype), rec.topic, qos)
        with old.handle:
            while (taken := old.handle.take_message(old.msg_type, old.raw)) is not None:
                self.on_message(rec.topic, *taken)
        self.destroy_subscription(old)

    def on_message(self, topic: str, raw: bytes, info: dict) -> None:
        with self.writing:
            if not self.closed:  # else the bag is closed: the node is going
                self.record(self.recordings[topic], raw, info)

    def record(self, rec: Recording, raw: bytes, info: dict) -> None:
        rec.count += 1
        rec.bytes += len(raw)
        ros_ns = self.get_clock().now().nanoseconds
        if ros_ns == 0 and len(self.early) < EARLY_LIMIT:
            # sim time before the first /clock: stamp these with the first real ROS time
            self.early.append((rec, raw))
            return
        for early, data in self.early:
            self.bag.write(early.connection, ros_ns, ros_ns, data)
        self.early.clear()
        wall_ns = time.time_ns()
        self.timeline.note(wall_ns, ros_ns)
        if self.get_clock().ros_time_is_active:
            publish_ns = self.timeline.at(int(info.get("source_timestamp", wall_ns)))
        else:  # the ROS clock is the system clock, like DDS's source timestamp
            publish_ns = int(info.get("source_timestamp", ros_ns))
        self.bag.write(rec.connection, ros_ns, publish_ns, raw)

    def received(self) -> int:
        """Messages received so far, all topics."""
        return sum(r.count for r in self.recordings.values())

    def diagnose(self):
        counts = {r.topic: r.count for r in self.recordings.values()}
        return (
            WARN if self.refused else OK,
            f"recording {len(self.recordings)} topics to {self.bag.path}",
            {
                "topics": len(counts),
                "messages": sum(counts.values()),
                "bytes": sum(r.bytes for r in self.recordings.values()),
                "not_recorded": "; ".join(f"{t} ({why})" for t, why in self.refused.items()),
            },
        )

    def destroy_node(self) -> None:
        """Close the bag (:meth:`release`) before the node goes."""
        self.release()
        super().destroy_node()

    def release(self) -> None:
        """Close the bag: MCAP summary, metadata.yaml (once)."""
        if self.closed:
            return
        with self.writing:
            for rec, data in self.early:  # the clock never ran: ROS time 0 is the truth
                self.bag.write(rec.connection, 0, 0, data)
            self.bag.close()
            self.closed = True
        # print, not the logger: after SIGINT the context (and /rosout) is gone already
        total = self.received()
        use = resource.getrusage(resource.RUSAGE_SELF)
        print(
            f"bag {self.bag.path} closed: {total} messages on {len(self.recordings)} topics; "
            f"CPU {use.ru_utime + use.ru_stime:.1f} s, max RSS {use.ru_maxrss / 1024:.0f} MB",
            flush=True,
        )


def main(args: Sequence[str] | None = None) -> NoReturn:
    """Entry point of ``tasched-bag-recorder`` (it ends the process: :func:`.runner.tear_down`).

    Not :func:`~tasched_ros.ros.runner.run_node`: a single-threaded executor (every callback
    here is serialized anyway; the thread pool only cost CPU), and on SIGINT/SIGTERM the
    recorder first drains what DDS already delivered -- spinning until nothing arrived for
    ``DRAIN_IDLE_S`` (at most ``DRAIN_MAX_S``) -- then closes the bag. A recorder that lagged
    behind a loaded graph so loses nothing it had been sent.
    """
    argv = list(sys.argv if args is None else args)
    env.apply_defaults()
    rclpy.init(args=argv, signal_handler_options=SignalHandlerOptions.NO)
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    executor = SingleThreadedExecutor()
    node = None
    status = 0
    try:
        node = first_node(BagRecorder)
        executor.add_node(node)
        while not stop.is_set() and rclpy.ok():
            executor.spin_once(timeout_sec=0.2)
        drain(executor, node)
    except (ParameterError, ParameterException) as exc:
        print(f"tasched-bag-recorder: error: {exc}", file=sys.stderr, flush=True)
        status = EXIT_BAD_PARAMETER
    except BaseException as exc:  # noqa: BLE001  (a bug: its traceback and status 1, as ever)
        status = exit_status(exc)
    executor.shutdown()
    tear_down([] if node is None else [node], status)


def drain(executor: SingleThreadedExecutor, node: BagRecorder) -> None:
    """Spin until no message arrived for DRAIN_IDLE_S (at most DRAIN_MAX_S)."""
    deadline = time.monotonic() + DRAIN_MAX_S
    seen, idle_since = node.received(), time.monotonic()
    while time.monotonic() < deadline and time.monotonic() - idle_since < DRAIN_IDLE_S:
        executor.spin_once(timeout_sec=0.05)
        if node.received() != seen:
            seen, idle_since = node.received(), time.monotonic()


if __name__ == "__main__":
    raise SystemExit(main())
