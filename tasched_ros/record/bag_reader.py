"""Read a recorded night: ``(topic, t_ns, msg)`` decoded, from the bag's own definitions.

::

    from tasched_ros.record.bag_reader import read_messages, list_topics

    for m in read_messages("runs/<stamp>/bag", topics={"/observation_results"}):
        print(m.topic, m.t_ns, m.msg.field_id)

Decoding uses the message definitions embedded in the bag (rosbags ``AnyReader``), so a bag
reads without ``tasched_interfaces`` installed; messages are rosbags dataclasses with the ROS
field names (``msg.header.stamp.sec``, ...). ``t_ns`` is the log time: when the recorder
received the message, on the graph's ROS clock (sim time in a simulated night).
"""

from __future__ import annotations

from collections.abc import Collection, Iterator
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

from rosbags.highlevel import AnyReader, AnyReaderError
from rosbags.interfaces import Qos

METADATA = "metadata.yaml"


class BagError(ValueError):
    """A path that is not a readable bag, with what to do about it."""


@dataclass(frozen=True)
class BagMessage:
    """One recorded message."""

    topic: str
    msgtype: str
    t_ns: int  # log (receive) time, ROS clock
    msg: object  # a rosbags dataclass of ``msgtype``


@dataclass(frozen=True)
class TopicSummary:
    """A topic of a bag: its type, how many messages, the QoS its publishers offered."""

    topic: str
    msgtype: str
    count: int
    offered_qos: tuple[Qos, ...]

    @property
    def latched(self) -> bool:
        """True when every publisher offered transient_local durability (a latched topic)."""
        return bool(self.offered_qos) and all(
            q.durability.name == "TRANSIENT_LOCAL" for q in self.offered_qos
        )


def bag_dir(path: Path | str) -> Path:
    """The bag folder of ``path`` (a bag folder, its metadata.yaml, or a run folder's ``bag/``)."""
    path = Path(path)
    if path.name == METADATA or path.suffix == ".mcap":
        path = path.parent
    if not (path / METADATA).is_file() and (path / "bag" / METADATA).is_file():
        path = path / "bag"
    if not path.is_dir():
        raise BagError(f"{str(path)!r} is not a folder (expected a rosbag2 bag folder)")
    if not (path / METADATA).is_file():
        if any(path.glob("*.mcap")):
            raise BagError(
                f"{str(path)!r} has no {METADATA}: the recorder did not close it "
                f"(killed?); run `tasched-bag repair {path}`"
            )
        raise BagError(f"{str(path)!r} holds no rosbag2 bag ({METADATA} missing)")
    return path


@contextmanager
def open_reader(path: Path | str) -> Iterator[AnyReader]:
    """A rosbags AnyReader opened on a bag, closed on exit; BagError if it does not open."""
    reader = AnyReader([bag_dir(path)])
    try:
        reader.open()
    except AnyReaderError as exc:
        raise BagError(f"{str(path)!r}: {exc}") from exc
    try:
        yield reader
    finally:
        reader.close()


def read_messages(path: Path | str, topics: Collection[str] | None = None) -> Iterator[BagMessage]:
    """Every message of the bag (only ``topics`` if given), decoded, in log-time order."""
    with open_reader(path) as reader:
        wanted = [c for c in reader.connections if topics is None or c.topic in topics]
        for conn, t_ns, raw in reader.messages(connections=wanted):
            yield BagMessage(conn.topic, conn.msgtype, t_ns, reader.deserialize(raw, conn.msgtype))


def list_topics(path: Path | str) -> dict[str, TopicSummary]:
    """The topics of the bag by name (connections of one topic are merged)."""
    found: dict[str, TopicSummary] = {}
    with open_reader(path) as reader:
        for conn in reader.connections:
            have = found.get(conn.topic)
            qos = tuple(getattr(conn.ext, "offered_qos_profiles", ()))
            found[conn.topic] = TopicSummary(
                conn.topic,
                conn.msgtype,
                conn.msgcount + (have.count if have else 0),
                (have.offered_qos if have else ()) + qos,
            )
    return found
