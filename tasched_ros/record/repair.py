"""What is in a bag's MCAP file, even a killed recorder's; and rewriting such a bag whole.

A recorder killed mid-night leaves an MCAP file without summary or footer and no
metadata.yaml, which neither rosbags nor the mcap library's seeking reader opens. The records
up to the last complete chunk are all there, though: :func:`scan` reads them in order with the
mcap library's stream reader and stops at the first incomplete record; :func:`repair` writes
them into a fresh, closed bag (rosbags writer: summary, index, metadata.yaml) in place of the
old file.
"""

from __future__ import annotations

import shutil
from collections.abc import Iterator
from dataclasses import dataclass, field
from pathlib import Path

from mcap.records import Channel, Chunk, Footer, Message, Schema
from mcap.stream_reader import StreamReader, breakup_chunk
from rosbags.interfaces import Qos
from rosbags.rosbag2.metadata import parse_qos
from rosbags.typesys import Stores, get_types_from_msg, get_typestore

from tasched_ros.record.bag_reader import METADATA, BagError
from tasched_ros.record.bag_writer import open_writer

QOS_KEY = "offered_qos_profiles"
HASH_KEY = "topic_type_hash"  # what rosbag2's own MCAP plugin writes; rosbags does not


@dataclass
class ScannedTopic:
    """One channel of the file: what it carries and how many of its messages are readable."""

    topic: str
    msgtype: str
    encoding: str
    definition: str
    offered_qos: list[Qos]
    type_hash: str
    count: int = 0


@dataclass
class Scan:
    """What an MCAP file holds, read record by record."""

    path: Path
    closed: bool = False  # the footer was reached: the writer closed the file
    stopped: str = ""  # why reading stopped before the footer, if it did
    chunks: int = 0
    messages: int = 0
    start_ns: int | None = None
    end_ns: int | None = None
    topics: dict[int, ScannedTopic] = field(default_factory=dict)

    @property
    def duration_ns(self) -> int:
        return 0 if self.start_ns is None or self.end_ns is None else self.end_ns - self.start_ns


def mcap_file(bag: Path | str) -> Path:
    """The one .mcap file of a bag folder (or the file itself)."""
    bag = Path(bag)
    if bag.suffix == ".mcap" and bag.is_file():
        return bag
    found = sorted(bag.glob("*.mcap")) if bag.is_dir() else []
    if len(found) != 1:
        what = "no" if not found else f"{len(found)}"
        raise BagError(f"{str(bag)!r}: {what} .mcap files (expected a one-file rosbag2 bag)")
    return found[0]


class Records:
    """The file's records in order, chunks opened; iteration ends at the first unreadable one.

    ``stopped`` then says why (empty when the file was read to its end), ``chunks`` counts the
    complete chunks read.
    """

    def __init__(self, path: Path) -> None:
        self.path = path
        self.stopped = ""
        self.chunks = 0

    def __iter__(self) -> Iterator[object]:
        with open(self.path, "rb") as stream:
            reader = StreamReader(stream, emit_chunks=True, validate_crcs=True)
            try:
                for record in reader.records:
                    if isinstance(record, Chunk):
                        inner = breakup_chunk(record, validate_crc=True)
                        self.chunks += 1
                        yield from inner
                    else:
                        yield record
            except Exception as exc:  # a truncated or torn record, whatever the reader says
                self.stopped = f"{type(exc).__name__} {exc}".strip()


def scan(path: Path) -> Scan:
    """Count what the file holds, up to its end or its first incomplete record."""
    result = Scan(path)
    schemas: dict[int, Schema] = {}
    reader = Records(path)
    for record in reader:
        if isinstance(record, Schema):
            schemas[record.id] = record
        elif isinstance(record, Channel) and record.id not in result.topics:
            result.topics[record.id] = topic_of(record, schemas.get(record.schema_id))
        elif isinstance(record, Message):
            result.messages += 1
            result.topics[record.channel_id].count += 1
            t = record.log_time
            result.start_ns = t if result.start_ns is None else min(result.start_ns, t)
            result.end_ns = t if result.end_ns is None else max(result.end_ns, t)
        elif isinstance(record, Footer):
            result.closed = True
    result.stopped, result.chunks = reader.stopped, reader.chunks
    return result


def topic_of(channel: Channel, schema: Schema | None) -> ScannedTopic:
    meta = channel.metadata
    return ScannedTopic(
        topic=channel.topic,
        msgtype=schema.name if schema else "",
        encoding=schema.encoding if schema else "",
        definition=schema.data.decode() if schema else "",
        offered_qos=parse_qos(meta.get(QOS_KEY, "")),
        type_hash=meta.get(HASH_KEY, ""),
    )


def type_hashes(topics: list[ScannedTopic]) -> dict[str, str]:
    """RIHS01 of every type, recomputed from the embedded ``ros2msg`` definitions."""
    store = get_typestore(Stores.EMPTY)
    types = {}
    for t in topics:
        types.update(get_types_from_msg(t.definition, t.msgtype))
    store.register(types)
    return {t.msgtype: t.type_hash or store.hash_rihs01(t.msgtype) for t in topics}


def repair(bag: Path | str) -> Scan:
    """Rewrite a bag that its recorder did not close; return the scan of what was kept.

    A bag that is closed (footer and metadata.yaml) is left alone.
    """
    path = mcap_file(bag)
    folder = path.parent
    found = scan(path)
    if found.closed and (folder / METADATA).is_file():
        return found
    if not found.topics:
        raise BagError(f"{str(path)!r}: no readable MCAP channel ({found.stopped or 'empty'})")
    topics = [t for t in found.topics.values() if t.encoding == "ros2msg"]
    if len(topics) != len(found.topics):
        raise BagError(f"{str(path)!r}: a channel without a ros2msg schema, cannot rewrite it")
    hashes = type_hashes(topics)
    work = folder / ".repair"
    shutil.rmtree(work, ignore_errors=True)
    work.mkdir()
    fresh = work / path.stem  # the writer names its file <folder name>.mcap
    writer = open_writer(fresh)
    conns = {
        cid: writer.add_connection(
            t.topic,
            t.msgtype,
            msgdef=t.definition,
            rihs01=hashes[t.msgtype],
            offered_qos_profiles=t.offered_qos,
        )
        for cid, t in found.topics.items()
    }
    for record in Records(path):
        if isinstance(record, Message):
            writer.write_timed(
                conns[record.channel_id], record.log_time, record.publish_time, record.data
            )
    writer.close()
    (fresh / path.name).replace(path)
    (fresh / METADATA).replace(folder / METADATA)
    shutil.rmtree(work)
    return scan(path)
