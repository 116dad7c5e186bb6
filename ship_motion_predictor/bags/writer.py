"""The rosbag2-compatible MCAP writer, on ``mcap.writer.Writer``.

mcap's Writer does the file format (chunks, message and chunk indexes, CRCs, zstd/lz4, metadata
records, summary).  This module adds what ``ros2 bag record -s mcap`` (Jazzy) writes on top --
profile ``ros2``, ``ros2msg`` schemas, channel metadata ``offered_qos_profiles`` and
``topic_type_hash``, the ``rosbag2`` metadata record when the file is opened and again when it is
closed -- and what a recorder needs:

* chunks closed on time: after ``chunk_duration_s`` of wall time (checked on every write and by
  :meth:`flush_if_due` from a timer) or ``chunk_size`` bytes, by ``Writer.flush()``; mcap's own
  size policy is switched off (``chunk_size=sys.maxsize``) so every chunk passes there;
* crash safety: mcap writes into :class:`SyncedFile`, whose ``flush()`` (called by
  ``Writer.flush()``) fsyncs and marks the file good up to there.  After SIGKILL or power loss
  ``bag recover`` gets everything but the chunk still in memory;
* write errors (disk full; ``RLIMIT_FSIZE`` with SIGXFSZ ignored -> ``EFBIG``): the file is cut
  back to its last good chunk and finished there (:func:`salvage.finish_in_place`), then
  :class:`BagWriteError` is raised; the file stays valid.
"""

from __future__ import annotations

import errno
import os
import sys
import time
from collections import Counter
from collections.abc import Callable
from pathlib import Path

from mcap.data_stream import RecordBuilder
from mcap.records import Channel, Schema
from mcap.writer import LIBRARY_IDENTIFIER, CompressionType, Writer

from ..files import OutputFileError, open_new_regular
from . import messages
from .bag_metadata import MESSAGE_ENCODING, FileStats, TopicStats, serialized_metadata
from .errors import BagError, BagWriteError
from .qos import normalise_qos, parse_qos_yaml, qos_yaml
from .salvage import PROFILE, finish_after_error

SCHEMA_ENCODING = "ros2msg"
LIBRARY = f"ship_motion_predictor.bags {LIBRARY_IDENTIFIER}"
COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
               "": CompressionType.NONE, "none": CompressionType.NONE}
#: bytes a message adds to a chunk besides its data: record header + fields, index entry
MESSAGE_OVERHEAD = 9 + 22 + 16


class SyncedFile:
    """The stream mcap's Writer writes to: unbuffered ``os.write`` on a file descriptor.
    ``flush()`` (mcap calls it at the end of ``Writer.flush()``) fsyncs if asked to and marks
    everything written so far as complete (``good``)."""

    def __init__(self, path: Path, fsync: bool):
        self.fd = open_new_regular(path)  # a symlink, FIFO or device is refused
        self.fsync = fsync
        self.offset = 0
        self.good = 0

    def write(self, data) -> int:
        view = memoryview(data)
        while view:
            n = os.write(self.fd, view)
            if n <= 0:
                raise OSError(errno.EIO, "short write")
            self.offset += n
            view = view[n:]
        return len(data)

    def tell(self) -> int:
        return self.offset

    def flush(self) -> None:
        if self.fsync:
            os.fsync(self.fd)
        self.good = self.offset

    def truncate(self, offset: int) -> None:
        os.ftruncate(self.fd, offset)
        os.lseek(self.fd, offset, os.SEEK_SET)
        self.offset = offset

    def close(self) -> None:
        os.close(self.fd)


def _record_size(record) -> int:
    b = RecordBuilder()
    record.write(b)
    return b.count


class Rosbag2McapWriter:
    """Writes one rosbag2-compatible MCAP file.

    ``chunk_duration_s``: a chunk is closed once its first message is this old (wall time of
    ``clock``); ``chunk_size``: ... or once it holds this many bytes.  ``compression``: ``"zstd"``,
    ``"lz4"`` or ``""`` (none).  ``fsync``: fsync after every chunk (power-loss safety).
    """

    def __init__(self, path: str | Path, *, chunk_duration_s: float = 1.0,
                 chunk_size: int = 1024 * 1024, compression: str = "zstd", fsync: bool = True,
                 profile: str = PROFILE, library: str = LIBRARY,
                 clock: Callable[[], float] = time.monotonic):
        if chunk_duration_s <= 0:
            raise ValueError("chunk_duration_s must be > 0")
        if chunk_size <= 0:
            raise ValueError("chunk_size must be > 0")
        if compression not in COMPRESSION:
            raise ValueError(f"compression must be 'zstd', 'lz4' or '' (none), "
                             f"not {compression!r}")
        self.path = Path(path)
        self.chunk_duration_s = float(chunk_duration_s)
        self.chunk_size = int(chunk_size)
        self.compression = "" if compression == "none" else compression
        self._clock = clock
        self._rosbag2 = profile == PROFILE
        self.error: BagWriteError | None = None
        self.closed = False
        self._schemas: dict[int, Schema] = {}
        self._schema_ids: dict[str, int] = {}
        self._channels: dict[int, Channel] = {}
        self._cid: dict = {}                 # topic name or channel id -> channel id
        self._topics: dict[int, TopicStats] = {}
        self._counts: Counter = Counter()    # channel id -> messages written
        self.message_count = 0
        self.chunk_count = 0
        self.first_log_time: int | None = None
        self.last_log_time: int | None = None
        self._opened: float | None = None    # clock at the open chunk's first message
        self._pending_messages = 0
        self.pending_bytes = 0               # what the open chunk will add to the file
        self._summary_bytes = 0              # schema + channel records repeated in the summary
        self._overhead = (None, 0)           # (chunks, channels) -> close_overhead
        self.path.parent.mkdir(parents=True, exist_ok=True)
        try:
            self.stream = SyncedFile(self.path, fsync)
        except OutputFileError as exc:
            raise BagError(str(exc)) from exc
        except OSError as exc:
            raise BagError(f"cannot create bag file {self.path}: {exc}") from exc
        self._mcap = Writer(self.stream, chunk_size=sys.maxsize,
                            compression=COMPRESSION[compression])
        try:
            self._mcap.start(profile=profile, library=library)
            self._add_rosbag2_record()
            self.stream.flush()
        except OSError as exc:
            self._fail(exc)

    # ---- state
    @property
    def bytes_written(self) -> int:
        return self.stream.tell()

    @property
    def topics(self) -> dict[str, int]:
        return {t.name: cid for cid, t in self._topics.items()}

    def fileno(self) -> int:
        return self.stream.fd

    @property
    def close_overhead(self) -> int:
        """An upper bound of the bytes :meth:`close` adds besides the open chunk's records (that
        chunk's header and message index headers, the closing ``rosbag2`` record, DataEnd, the
        summary and footer), for size-based rotation.  MCAP record sizes in bytes."""
        n_ch = len(self._channels)
        key = (self.chunk_count, n_ch)
        if self._overhead[0] != key:
            chunk = 9 + 36 + len(self.compression) + 8 + 15 * n_ch
            chunk_index = 9 + 8 * 4 + 4 + 10 * n_ch + 8 + 4 + len(self.compression) + 16
            rosbag2 = 9 + 11 + 4 + 23 + len(self._rosbag2_yaml()) + 64 if self._rosbag2 else 0
            statistics = 9 + 46 + 10 * n_ch
            self._overhead = key, (chunk + rosbag2 + 13 + self._summary_bytes + statistics
                                   + (self.chunk_count + 1) * chunk_index + 3 * (9 + 40)
                                   + 6 * 26 + 29 + 8)
        return self._overhead[1]

    # ---- topics
    def add_topic(self, name: str, type_name: str, offered_qos_profiles=(),
                  type_description_hash: str | None = None, definition: str | None = None,
                  message_encoding: str = MESSAGE_ENCODING) -> int:
        """Registers a topic (schema + channel); returns its channel id.
        ``offered_qos_profiles``: list of profile dicts (:func:`qos.qos_profile`) or YAML."""
        if name in self._cid:
            return self._cid[name]
        if not name.startswith("/"):
            raise ValueError(f"topic names are absolute in rosbag2 files: {name!r}")
        if isinstance(offered_qos_profiles, str):
            profiles = parse_qos_yaml(offered_qos_profiles)
        else:
            profiles = [normalise_qos(p) for p in offered_qos_profiles]
        if type_description_hash is None:
            type_description_hash = messages.type_hash(type_name)
        sid = self._schema_ids.get(type_name)
        if sid is None:
            text = definition if definition is not None else messages.message_definition(
                type_name)
            sid = self._mcap.register_schema(type_name, SCHEMA_ENCODING, text.encode())
            self._schemas[sid] = Schema(id=sid, name=type_name, encoding=SCHEMA_ENCODING,
                                        data=text.encode())
            self._schema_ids[type_name] = sid
            self._grow(self._schemas[sid])
        metadata = {"offered_qos_profiles": qos_yaml(profiles),
                    "topic_type_hash": type_description_hash or ""}
        cid = self._mcap.register_channel(name, message_encoding, sid, metadata)
        self._channels[cid] = Channel(id=cid, topic=name, message_encoding=message_encoding,
                                      schema_id=sid, metadata=metadata)
        self._grow(self._channels[cid])
        self._cid[name] = self._cid[cid] = cid
        self._topics[cid] = TopicStats(name, type_name, profiles, type_description_hash or "")
        return cid

    def _grow(self, record) -> None:
        """A schema/channel record: in the next chunk and repeated in the summary."""
        size = _record_size(record)
        self.pending_bytes += size
        self._summary_bytes += size

    # ---- messages and chunks
    def write(self, topic: str | int, data: bytes, log_time: int,
              publish_time: int | None = None, sequence: int = 0):
        """Adds one serialised message (CDR bytes) to the open chunk."""
        if self.closed:
            raise self.error or BagError(f"bag {self.path} is closed")
        try:
            cid = self._cid[topic]
        except KeyError:
            raise KeyError(f"unknown topic {topic!r}: add_topic() first") from None
        log_time = int(log_time)
        publish_time = log_time if publish_time is None else int(publish_time)
        self._mcap.add_message(cid, log_time, data, publish_time, sequence & 0xFFFFFFFF)
        self._counts[cid] += 1
        self.message_count += 1
        if self.first_log_time is None or log_time < self.first_log_time:
            self.first_log_time = log_time
        if self.last_log_time is None or log_time > self.last_log_time:
            self.last_log_time = log_time
        now = self._clock()
        if self._opened is None:
            self._opened = now
        self._pending_messages += 1
        self.pending_bytes += MESSAGE_OVERHEAD + len(data)
        if self.pending_bytes >= self.chunk_size or now - self._opened >= self.chunk_duration_s:
            self.flush()

    def flush_if_due(self, now: float | None = None) -> bool:
        """Closes the open chunk if it is ``chunk_duration_s`` old; True if it did."""
        if self.closed or self._opened is None:
            return False
        if (self._clock() if now is None else now) - self._opened >= self.chunk_duration_s:
            self.flush()
            return True
        return False

    def flush(self):
        """Closes the open chunk (if it has messages): written with its indexes, fsync'ed."""
        if self.closed or not self._pending_messages:
            return
        try:
            self._mcap.flush()
        except OSError as exc:
            self._fail(exc, lost=self._pending_messages)
        self.chunk_count += 1
        self._opened = None
        self._pending_messages = 0
        self.pending_bytes = 0

    def add_metadata(self, name: str, data: dict):
        """A metadata record (written after the open chunk, indexed in the summary)."""
        self.flush()
        try:
            self._mcap.add_metadata(name, {str(k): str(v) for k, v in data.items()})
            self.stream.flush()
        except OSError as exc:
            self._fail(exc)

    # ---- rosbag2 record, closing, failure
    def file_stats(self) -> FileStats:
        """This file as rosbag2's metadata lists it (name, log-time span, messages)."""
        return FileStats(self.path.name, self.first_log_time, self.last_log_time,
                         self.message_count)

    def topic_stats(self) -> list[TopicStats]:
        return [TopicStats(t.name, t.type, t.offered_qos_profiles, t.type_hash,
                           self._counts[cid]) for cid, t in self._topics.items()]

    def _rosbag2_yaml(self) -> str:
        return serialized_metadata(self.file_stats(), self.topic_stats())

    def _add_rosbag2_record(self):
        if self._rosbag2:
            self._mcap.add_metadata("rosbag2", {"serialized_metadata": self._rosbag2_yaml()})

    def close(self):
        """Writes the last chunk, the closing ``rosbag2`` record and the summary."""
        if self.closed:
            if self.error is not None:
                raise self.error
            return
        self.flush()
        try:
            self._add_rosbag2_record()
            self._mcap.finish()
            self.stream.flush()
        except OSError as exc:
            self._fail(exc)
        self.closed = True
        try:
            self.stream.close()   # a deferred write error (NFS, EIO) shows here
        except OSError as exc:
            self.error = BagWriteError(f"bag {self.path}: closing failed: "
                                       f"{exc.strerror or exc}", exc.errno)
            raise self.error from exc

    def _fail(self, exc: OSError, lost: int = 0):
        """A write failed: finish the file at its last good chunk, raise BagWriteError."""
        if self.error is not None:
            raise self.error
        self.closed = True
        try:
            self.error = finish_after_error(self.stream, self.path, self._schemas,
                                            self._channels, exc, lost)
        finally:
            self.stream.close()
        raise self.error from exc

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        if not self.closed:
            self.close()
