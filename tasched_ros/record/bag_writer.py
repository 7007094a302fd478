"""A rosbag2 bag with MCAP storage, written by ``rosbags`` as messages arrive.

What ``rosbags.rosbag2.Writer`` lacks for a recorder is added here, nothing else:

* a message's *publish* time next to its log (receive) time -- MCAP keeps both, rosbags writes
  the log time twice;
* :meth:`BagWriter.flush`: the pending chunk is closed and the file flushed now, so a recorder
  killed later leaves every message up to that point readable (``tasched-bag repair``).

Memory stays flat: rosbags keeps one pending chunk (<= 1 MiB) plus ~150 bytes of index per
chunk already on disk.
"""

from __future__ import annotations

from collections.abc import Sequence
from io import BytesIO
from pathlib import Path

import yaml
from rosbags.interfaces import Connection, ConnectionExtRosbag2, Qos
from rosbags.rosbag2 import StoragePlugin, Writer
from rosbags.rosbag2.enums import CompressionFormat, CompressionMode
from rosbags.rosbag2.metadata import dump_qos_v9
from rosbags.rosbag2.storage_mcap import (
    McapWriter,
    write_record,
    write_uint16,
    write_uint32,
    write_uint64,
)

from tasched_ros.record.typestore import BagTypes

#: rosbag2 bag format version that Jazzy writes (and ``ros2 bag info`` reads).
BAG_VERSION = 9
MCAP_MESSAGE = 0x05
CHUNK_LIMIT = 2**20  # bytes of pending chunk, as rosbags


class TimedMcapWriter(McapWriter):
    """rosbags' MCAP storage writer, taking the publish time of each message as well."""

    def write_timed(self, connection: Connection, log_ns: int, publish_ns: int, data) -> None:
        """Append one Message record (rosbags' ``write`` with a distinct publish time)."""
        self.message_start_time = min(log_ns, self.message_start_time)
        self.message_end_time = max(log_ns, self.message_end_time)
        self.channel_stats[connection.id] += 1
        chunk = self.chunk
        chunk.message_start_time = min(log_ns, chunk.message_start_time)
        chunk.message_end_time = max(log_ns, chunk.message_end_time)
        chunk.msgs[connection.id].append((log_ns, chunk.bio.tell()))
        rec = BytesIO()
        write_uint16(rec, connection.id)
        write_uint32(rec, 0)  # sequence
        write_uint64(rec, log_ns)
        write_uint64(rec, max(0, publish_ns))
        rec.write(data)
        write_record(chunk.bio, MCAP_MESSAGE, rec)
        if chunk.bio.tell() > CHUNK_LIMIT:
            self.flush()

    def flush(self) -> None:
        """Close the pending chunk if it holds a message, and push the file to the OS."""
        if self.chunk.msgs:
            self.close_chunk()
        self.bio.flush()


class TimedWriter(Writer):
    """rosbags' rosbag2 Writer on :class:`TimedMcapWriter` storage."""

    STORAGE_PLUGINS = {**Writer.STORAGE_PLUGINS, StoragePlugin.MCAP: TimedMcapWriter}

    def write_timed(self, connection: Connection, log_ns: int, publish_ns: int, data) -> None:
        """:meth:`Writer.write` with a publish time (what rosbag2 calls send_timestamp)."""
        storage = self.storage
        if not isinstance(storage, TimedMcapWriter):
            raise RuntimeError(f"bag {self.path} is not open for writing")
        storage.write_timed(connection, log_ns, publish_ns, data)
        self.counts[connection.id] += 1
        self.min_timestamp = min(log_ns, self.min_timestamp)
        self.max_timestamp = max(log_ns, self.max_timestamp)

    def close(self) -> None:
        """:meth:`Writer.close` (same metadata, fields and layout), dumped by PyYAML's C emitter.

        rosbags dumps the metadata twice with ruamel's pure-Python emitter: ~10 ms per topic,
        4 s for a 20-site night's 190 topics on an idle machine -- longer, on a loaded one,
        than the supervisor's grace between SIGINT and SIGKILL. Compression here is only ever
        none or per chunk (:func:`open_writer`), so the file needs no rewrite.
        """
        storage = self.storage
        if storage is None:
            raise RuntimeError(f"bag {self.path} is not open for writing")
        count = sum(self.counts.values())
        start = self.min_timestamp if count else 0
        duration = max(0, self.max_timestamp - self.min_timestamp) if count else 0
        info = {
            "version": self.version,
            "storage_identifier": self.storage_plugin.name.lower(),
            "relative_file_paths": [storage.path.name],
            "duration": {"nanoseconds": duration},
            "starting_time": {"nanoseconds_since_epoch": start},
            "message_count": count,
            "topics_with_message_count": [
                {
                    "topic_metadata": {
                        "name": c.topic,
                        "type": c.msgtype,
                        "serialization_format": c.ext.serialization_format,
                        "offered_qos_profiles": dump_qos_v9(c.ext.offered_qos_profiles),
                        "type_description_hash": c.digest,
                    },
                    "message_count": self.counts[c.id],
                }
                for c in self.connections
                if isinstance(c.ext, ConnectionExtRosbag2)
            ],
            "compression_format": "",  # per-chunk compression is the storage's own business
            "compression_mode": "",
            "files": [
                {
                    "path": storage.path.name,
                    "starting_time": {"nanoseconds_since_epoch": start},
                    "duration": {"nanoseconds": duration},
                    "message_count": count,
                }
            ],
            "custom_data": self.custom_data or None,
            "ros_distro": "rosbags",
        }
        storage.close(self.version, dump_yaml(info).strip())
        self.storage = None
        tmp = self.metapath.with_suffix(".yaml.tmp")
        tmp.write_text(dump_yaml({"rosbag2_bagfile_information": info}), "utf8")
        tmp.replace(self.metapath)


def dump_yaml(data: object) -> str:
    """Block-style YAML by libyaml (what rosbags writes, ~30x faster)."""
    return yaml.dump(data, Dumper=yaml.CSafeDumper, default_flow_style=False)


def open_writer(path: Path, compress: bool = True) -> TimedWriter:
    """A new bag folder ``path`` open for writing (rosbags refuses one that exists)."""
    writer = TimedWriter(path, version=BAG_VERSION, storage_plugin=StoragePlugin.MCAP)
    if compress:  # zstd chunks: MCAP readers (rosbag2, Foxglove, mcap) all decompress them
        writer.set_compression(CompressionMode.STORAGE, CompressionFormat.ZSTD)
    writer.open()
    return writer


class BagWriter:
    """One bag being recorded: topics added when discovered, serialized messages appended."""

    def __init__(self, path: Path | str, types: BagTypes | None = None, compress: bool = True):
        self.path = Path(path)
        self.types = types or BagTypes()
        self.writer = open_writer(self.path, compress)
        self.closed = False

    def add_topic(self, topic: str, msgtype: str, offered_qos: Sequence[Qos]) -> Connection:
        """A connection for ``topic`` with its type's embedded definition and publishers' QoS."""
        msgdef, rihs01 = self.types.definition(msgtype)
        return self.writer.add_connection(
            topic, msgtype, msgdef=msgdef, rihs01=rihs01, offered_qos_profiles=list(offered_qos)
        )

    def write(self, connection: Connection, log_ns: int, publish_ns: int, data) -> None:
        """Append one CDR-serialized message as it came off the wire."""
        self.writer.write_timed(connection, log_ns, publish_ns, data)

    def flush(self) -> None:
        """Make everything written so far survive a kill (closes the pending chunk)."""
        storage = self.writer.storage
        if isinstance(storage, TimedMcapWriter):
            storage.flush()

    def close(self) -> None:
        """Write the MCAP summary and metadata.yaml; idempotent."""
        if not self.closed:
            self.closed = True
            self.writer.close()

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
