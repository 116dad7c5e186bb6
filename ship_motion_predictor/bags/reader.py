"""Reading rosbag2-style MCAP files (ours or rosbag2's) with ``mcap.reader``.

:class:`BagReader` checks the file first and raises one-line :class:`BagError`s: a missing
file, a folder, a file that is not MCAP, a truncated/unfinished one (no footer: run
``bag recover``), an MCAP file that is not a ROS 2 bag.
"""

from __future__ import annotations

import dataclasses
import os
import struct
from collections.abc import Iterable, Iterator
from pathlib import Path

import numpy as np
import yaml
from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Chunk
from mcap.stream_reader import get_chunk_data_stream
from zstandard import ZstdError

from . import messages
from .bag_metadata import MESSAGE_ENCODING
from .errors import BagError, NotRos2BagError, TruncatedBagError
from .qos import parse_qos_yaml
from .salvage import MAGIC, PROFILE

#: what reading a damaged file raises (bad records, chunk CRCs, compressed data)
DAMAGE = (McapError, ValueError, EOFError, struct.error, ZstdError)
_RECORD = struct.Struct("<BQ")  #: a record's opcode and content length
_MESSAGE = struct.Struct("<HIQ")  #: a message's channel id, sequence, log time
MESSAGE_OPCODE = int(Opcode.MESSAGE)


@dataclasses.dataclass
class TopicInfo:
    name: str
    type: str
    message_encoding: str
    offered_qos_profiles: list
    type_hash: str
    message_count: int
    channel_id: int


@dataclasses.dataclass
class TopicData:
    """One topic's messages: ROS type, log times (ns), CDR payloads, schema text."""
    type: str
    log_times: list
    payloads: list
    definition: str | None

    def decoder(self):
        """CDR decoder of the type (installed definition, else the bag's schema text)."""
        return messages.decoder(self.type, self.definition)


def _recover_hint(path: Path) -> str:
    return f"rebuild it with `ship-motion-predictor bag recover {path} --out FIXED.mcap`"


def check_file(path: Path) -> int:
    """The size of ``path`` if it looks like a finished MCAP file, else a BagError."""
    if not path.exists():
        raise BagError(f"bag file {path} does not exist (no such file)")
    if path.is_dir():
        mcaps = sorted(path.glob("*.mcap"))
        hint = f"; it holds {', '.join(m.name for m in mcaps)}" if mcaps else ""
        raise BagError(f"{path} is a directory, give the .mcap file inside it{hint}")
    with open(path, "rb") as f:
        head = f.read(len(MAGIC))
        size = f.seek(0, os.SEEK_END)
        tail = b""
        if size >= 2 * len(MAGIC):
            f.seek(size - len(MAGIC))
            tail = f.read(len(MAGIC))
    if head != MAGIC:
        raise BagError(f"{path} is not an MCAP file (bad magic {head!r})")
    if tail != MAGIC:
        raise TruncatedBagError(f"{path} is truncated or was not closed (no MCAP footer; the "
                                f"recorder was killed or the disk filled up?): "
                                f"{_recover_hint(path)}")
    return size


class BagReader:
    """An open ROS 2 bag file: ``topics`` (name -> :class:`TopicInfo`), statistics,
    ``metadata()``, ``messages()`` and ``raw(topic)``."""

    def __init__(self, path: str | Path, require_ros2: bool = True):
        self.path = Path(path)
        self.size = check_file(self.path)
        self._f = open(self.path, "rb")
        try:
            self._reader = make_reader(self._f, validate_crcs=True)
            self.header = self._reader.get_header()
            self.summary = self._reader.get_summary()
        except (*DAMAGE, OSError) as exc:
            self._f.close()
            raise TruncatedBagError(f"{self.path} is damaged ({exc}): "
                                    f"{_recover_hint(self.path)}") from None
        if self.summary is None:
            self._f.close()
            raise TruncatedBagError(f"{self.path} has no summary section: "
                                    f"{_recover_hint(self.path)}")
        self.topics: dict[str, TopicInfo] = {}
        stats = self.summary.statistics
        counts = stats.channel_message_counts if stats else {}
        for cid, ch in self.summary.channels.items():
            schema = self.summary.schemas.get(ch.schema_id)
            try:
                qos = parse_qos_yaml(ch.metadata.get("offered_qos_profiles", ""))
            except ValueError:
                qos = []
            self.topics[ch.topic] = TopicInfo(
                name=ch.topic, type=schema.name if schema else "",
                message_encoding=ch.message_encoding, offered_qos_profiles=qos,
                type_hash=ch.metadata.get("topic_type_hash", ""),
                message_count=int(counts.get(cid, 0)), channel_id=cid)
        if require_ros2 and not self.is_ros2:
            problems = []
            if self.header.profile != PROFILE:
                problems.append(f"profile {self.header.profile!r} (not 'ros2')")
            bad = sorted({t.message_encoding for t in self.topics.values()} - {MESSAGE_ENCODING})
            if bad:
                problems.append(f"message encoding {', '.join(map(repr, bad))} (not 'cdr')")
            self._f.close()
            raise NotRos2BagError(f"{self.path} is an MCAP file but not a ROS 2 bag: "
                                  + "; ".join(problems))

    @property
    def is_ros2(self) -> bool:
        return self.header.profile == PROFILE and all(
            t.message_encoding == MESSAGE_ENCODING for t in self.topics.values())

    @property
    def statistics(self):
        return self.summary.statistics

    @property
    def start_time(self) -> int:
        return self.statistics.message_start_time if self.statistics else 0

    @property
    def end_time(self) -> int:
        return self.statistics.message_end_time if self.statistics else 0

    @property
    def message_count(self) -> int:
        return self.statistics.message_count if self.statistics else 0

    def metadata(self) -> dict:
        """Metadata records by name (the last one of each name wins, as in rosbag2)."""
        try:
            return {m.name: dict(m.metadata) for m in self._reader.iter_metadata()}
        except DAMAGE as exc:
            raise BagError(f"{self.path}: cannot read its metadata records ({exc})") from None

    def messages(self, topics: Iterable[str] | None = None, start_time: int | None = None,
                 end_time: int | None = None) -> Iterator[tuple[str, int, int, bytes]]:
        """(topic, log_time, publish_time, data) in log-time order, log times in
        [start_time, end_time)."""
        topics = list(topics) if topics is not None else None
        try:
            for _schema, channel, msg in self._reader.iter_messages(
                    topics=topics, starting_at=start_time, ending_before=end_time,
                    log_time_order=True):
                yield channel.topic, msg.log_time, msg.publish_time, msg.data
        except DAMAGE as exc:
            raise BagError(f"{self.path} is damaged ({exc}): {_recover_hint(self.path)}") \
                from None

    def raw_topics(self, topics: Iterable[str] | None = None) -> dict[str, TopicData]:
        """The messages of ``topics`` (default: all), read in one pass; log-time order."""
        names = list(self.topics) if topics is None else list(topics)
        missing = [t for t in names if t not in self.topics]
        if missing:
            have = ", ".join(sorted(self.topics)) or "none"
            raise BagError(f"{self.path} has no topic {missing[0]} (topics: {have})")
        data = {name: TopicData(self.topics[name].type, [], [],
                                self._definition(self.topics[name])) for name in names}
        try:
            if self.summary.chunk_indexes:
                self._scan_chunks({self.topics[n].channel_id: data[n] for n in names})
            else:  # no index: mcap's linear reader
                for _s, channel, msg in self._reader.iter_messages(topics=names,
                                                                   log_time_order=False):
                    d = data[channel.topic]
                    d.log_times.append(msg.log_time)
                    d.payloads.append(msg.data)
        except DAMAGE as exc:
            raise BagError(f"{self.path} is damaged ({exc}): {_recover_hint(self.path)}") \
                from None
        for d in data.values():
            order = np.argsort(np.asarray(d.log_times, np.int64), kind="stable")
            if np.any(order != np.arange(order.size)):
                d.log_times = [d.log_times[i] for i in order]
                d.payloads = [d.payloads[i] for i in order]
        return data

    def _scan_chunks(self, wanted: dict[int, TopicData]) -> None:
        """The messages of the channels ``wanted`` (id -> TopicData), in file order (the
        order of mcap's reader without log-time ordering), straight from the chunk records
        (opcode, length, then channel id u16, sequence u32, log time u64, publish time u64,
        data), without a record object per message; chunk CRCs checked."""
        rec, head = _RECORD.unpack_from, _MESSAGE.unpack_from
        for ci in self.summary.chunk_indexes:
            ids = ci.message_index_offsets
            if ids and not any(c in wanted for c in ids):
                continue
            self._f.seek(ci.chunk_start_offset + 1 + 8)
            stream, size = get_chunk_data_stream(Chunk.read(ReadDataStream(self._f)),
                                                 validate_crc=True)
            buf = stream.read(size)
            pos = 0
            while pos < size:
                op, length = rec(buf, pos)
                end = pos + 9 + length
                if end > size:
                    raise McapError(f"a chunk record runs {end - size} bytes past its chunk")
                if op == MESSAGE_OPCODE:
                    cid, _seq, log_time = head(buf, pos + 9)
                    d = wanted.get(cid)
                    if d is not None:
                        d.log_times.append(log_time)
                        d.payloads.append(buf[pos + 31:end])
                pos = end

    def _definition(self, topic: TopicInfo) -> str | None:
        schema = self.summary.schemas.get(self.summary.channels[topic.channel_id].schema_id)
        return schema.data.decode() if schema and schema.encoding == "ros2msg" else None

    def close(self):
        self._f.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_bag(path: str | Path, require_ros2: bool = True) -> BagReader:
    return BagReader(path, require_ros2=require_ros2)


def info(path: str | Path) -> dict:
    """``bag info``: a JSON-able summary of one file (raises BagError for unreadable files)."""
    with BagReader(path, require_ros2=False) as bag:
        md = bag.metadata()
        ros_distro = ""
        serialized = md.get("rosbag2", {}).get("serialized_metadata", "")
        if serialized:
            try:
                ros_distro = str((yaml.safe_load(serialized) or {}).get("ros_distro", ""))
            except yaml.YAMLError:
                pass
        ros_distro = ros_distro or md.get("rosbag2", {}).get("ROS_DISTRO", "")
        return {
            "path": str(bag.path),
            "size_bytes": bag.size,
            "profile": bag.header.profile,
            "library": bag.header.library,
            "ros_distro": ros_distro,
            "is_ros2": bag.is_ros2,
            "message_count": bag.message_count,
            "start_time_ns": bag.start_time,
            "end_time_ns": bag.end_time,
            "duration_s": (bag.end_time - bag.start_time) / 1e9 if bag.message_count else 0.0,
            "chunk_count": len(bag.summary.chunk_indexes),
            "compression": sorted({ci.compression or "none"
                                   for ci in bag.summary.chunk_indexes}),
            "metadata_records": sorted(md),
            "topics": [{"name": t.name, "type": t.type, "message_count": t.message_count,
                        "serialization_format": t.message_encoding,
                        "offered_qos_profiles": t.offered_qos_profiles,
                        "type_hash": t.type_hash}
                       for t in sorted(bag.topics.values(), key=lambda t: t.name)],
        }
