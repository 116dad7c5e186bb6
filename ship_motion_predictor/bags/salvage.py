"""Salvaging MCAP bags: :func:`recover` rebuilds a truncated or crashed file into a new one,
:func:`finish_in_place` closes a file whose writing failed (disk full, file size limit).

Both keep every complete record before the first damaged or partial one -- header, schemas,
channels, metadata, attachments, chunks (byte for byte) -- and then write what a finished file
has after its data section: a closing ``rosbag2`` metadata record (profile ros2), DataEnd and
the summary (schemas, channels, statistics, chunk/attachment/metadata indexes, summary offsets,
footer).  ``mcap.writer.Writer`` cannot append a summary to records it did not write itself,
so the summary is built here from mcap's record classes.  :func:`recover` checks each chunk's
CRC and writes fresh message indexes after it; :func:`finish_in_place` trusts the indexes the
writer wrote before its last good chunk boundary.
"""

from __future__ import annotations

import dataclasses
import errno
import io
import os
import struct
import zlib
from collections import Counter
from pathlib import Path

from mcap.data_stream import ReadDataStream, RecordBuilder
from mcap.opcode import Opcode
from mcap.records import (
    Attachment,
    AttachmentIndex,
    Channel,
    Chunk,
    ChunkIndex,
    DataEnd,
    Footer,
    Header,
    Message,
    MessageIndex,
    Metadata,
    MetadataIndex,
    Schema,
    Statistics,
    SummaryOffset,
)
from mcap.stream_reader import get_chunk_data_stream

from ..files import replacing
from .bag_metadata import FileStats, TopicStats, serialized_metadata
from .errors import BagError, BagWriteError
from .qos import parse_qos_yaml

MAGIC = b"\x89MCAP0\r\n"
PROFILE = "ros2"
_HEAD = struct.Struct("<BQ")
_MAX_RECORD = 1 << 40


@dataclasses.dataclass
class ChunkEntry:
    index: ChunkIndex
    counts: dict  # channel id -> messages


@dataclasses.dataclass
class Contents:
    """The good part of a data section, at its offsets in the output file."""
    header: Header | None = None
    schemas: dict = dataclasses.field(default_factory=dict)
    channels: dict = dataclasses.field(default_factory=dict)
    chunks: list = dataclasses.field(default_factory=list)
    metadata: list = dataclasses.field(default_factory=list)
    attachments: list = dataclasses.field(default_factory=list)
    loose: Counter = dataclasses.field(default_factory=Counter)  # messages outside chunks
    loose_times: list = dataclasses.field(default_factory=list)
    end: int = len(MAGIC)          # output offset after the last good record
    source_end: int = len(MAGIC)   # the same in the source
    stopped_at: str = "end of file (no footer)"

    def counts(self) -> Counter:
        total = Counter(self.loose)
        for c in self.chunks:
            total.update(c.counts)
        return total

    def span(self) -> tuple[int | None, int | None]:
        starts = [c.index.message_start_time for c in self.chunks] + self.loose_times
        ends = [c.index.message_end_time for c in self.chunks] + self.loose_times
        return (min(starts), max(ends)) if starts else (None, None)

    def drop_last_chunk(self) -> int:
        """Forgets the last chunk and what follows it; returns where it began."""
        at = self.chunks.pop().index.chunk_start_offset
        self.metadata = [m for m in self.metadata if m.offset < at]
        self.attachments = [a for a in self.attachments if a.offset < at]
        return at


def _opcode_name(opcode: int) -> str:
    return Opcode(opcode).name if opcode in Opcode._value2member_map_ else "record"


def _define(contents: Contents, opcode: int, stream: ReadDataStream) -> bool:
    """A schema or channel record (in or out of a chunk) goes to ``contents``; False if the
    record is neither."""
    if opcode == Opcode.SCHEMA:
        s = Schema.read(stream)
        contents.schemas.setdefault(s.id, s)
    elif opcode == Opcode.CHANNEL:
        c = Channel.read(stream)
        contents.channels.setdefault(c.id, c)
    else:
        return False
    return True


def _chunk_indexes(chunk: Chunk, contents: Contents) -> list[MessageIndex]:
    """Decompresses and CRC-checks a chunk; its schemas/channels go to ``contents``; returns
    fresh message indexes (log time, offset in the chunk's records) per channel."""
    stream, size = get_chunk_data_stream(chunk, validate_crc=True)
    entries: dict[int, list] = {}
    while stream.count < size:
        pos = stream.count
        opcode, length = stream.read1(), stream.read8()
        if opcode == Opcode.MESSAGE:
            m = Message.read(stream, length)
            entries.setdefault(m.channel_id, []).append((m.log_time, pos))
        elif not _define(contents, opcode, stream):
            stream.read(length)
    unknown = sorted(set(entries) - set(contents.channels))
    if unknown:
        raise BagError(f"messages on unknown channels {unknown}")
    return [MessageIndex(channel_id=cid, records=r) for cid, r in sorted(entries.items())]


def _take(contents: Contents, opcode: int, body: bytes, at: int, out, drop) -> None:
    """One complete record of the source: described in ``contents`` (at output offset
    ``at``) and, with ``out``, copied there."""
    stream = ReadDataStream(io.BytesIO(body))
    raw = _HEAD.pack(opcode, len(body)) + body
    if opcode == Opcode.HEADER:
        contents.header = Header.read(stream)
    elif _define(contents, opcode, stream):
        pass
    elif opcode == Opcode.CHUNK:
        chunk = Chunk.read(stream)
        entry = ChunkEntry(ChunkIndex(
            message_start_time=chunk.message_start_time, message_end_time=chunk.message_end_time,
            chunk_start_offset=at, chunk_length=len(raw), message_index_offsets={},
            message_index_length=0, compression=chunk.compression,
            compressed_size=len(chunk.data), uncompressed_size=chunk.uncompressed_size), {})
        if out is not None:
            b = RecordBuilder()
            for mi in _chunk_indexes(chunk, contents):
                entry.index.message_index_offsets[mi.channel_id] = at + len(raw) + b.count
                entry.counts[mi.channel_id] = len(mi.records)
                mi.write(b)
            indexes = b.end()
            entry.index.message_index_length = len(indexes)
            raw += indexes
        contents.chunks.append(entry)
    elif opcode == Opcode.MESSAGE_INDEX:
        if out is not None or not contents.chunks:
            return  # rebuilt after each copied chunk
        mi = MessageIndex.read(stream)
        last = contents.chunks[-1]
        last.index.message_index_offsets[mi.channel_id] = at
        last.index.message_index_length += len(raw)
        last.counts[mi.channel_id] = len(mi.records)
    elif opcode == Opcode.METADATA:
        md = Metadata.read(stream)
        if md.name in drop:
            return
        contents.metadata.append(MetadataIndex(offset=at, length=len(raw), name=md.name))
    elif opcode == Opcode.ATTACHMENT:
        a = Attachment.read(stream)
        contents.attachments.append(AttachmentIndex(
            offset=at, length=len(raw), log_time=a.log_time, create_time=a.create_time,
            data_size=len(a.data), name=a.name, media_type=a.media_type))
    elif opcode == Opcode.MESSAGE:
        m = Message.read(stream, len(body))
        contents.loose[m.channel_id] += 1
        contents.loose_times.append(m.log_time)
    else:
        return  # summary-section records or unknown opcodes: not part of the data
    if out is not None:
        out.write(raw)


def _scan(src, contents: Contents, out=None, end: int | None = None, drop=()) -> None:
    """Reads the data section of ``src`` (from after the magic, up to ``end``) into
    ``contents``, stopping at the first partial or damaged record; copies it to ``out``."""
    offset = len(MAGIC)
    src.seek(offset)
    while end is None or offset < end:
        head = src.read(_HEAD.size)
        if len(head) < _HEAD.size:
            if head:
                contents.stopped_at = f"truncated record at byte {offset}"
            return
        opcode, length = _HEAD.unpack(head)
        name = _opcode_name(opcode)
        body = src.read(length) if length < _MAX_RECORD else b""
        if len(body) < length:
            contents.stopped_at = f"truncated {name} at byte {offset}"
            return
        if opcode in (Opcode.DATA_END, Opcode.FOOTER):
            contents.stopped_at = "end of data section (file was complete)"
            return
        try:
            _take(contents, opcode, body, out.tell() if out is not None else offset, out, drop)
        except Exception as exc:  # noqa: BLE001 - any damage ends the good part
            contents.stopped_at = f"corrupt {name} at byte {offset} ({exc})"
            return
        offset += _HEAD.size + length
        contents.source_end = offset
        contents.end = out.tell() if out is not None else offset


def _closing_records(contents: Contents, path: Path) -> list[tuple[str, dict]]:
    """The ``rosbag2`` record describing ``contents`` (profile ros2 only)."""
    if contents.header is None or contents.header.profile != PROFILE:
        return []
    counts = contents.counts()
    topics = []
    for cid, ch in sorted(contents.channels.items()):
        schema = contents.schemas.get(ch.schema_id)
        try:
            qos = parse_qos_yaml(ch.metadata.get("offered_qos_profiles", ""))
        except ValueError:
            qos = []
        topics.append(TopicStats(ch.topic, schema.name if schema else "", qos,
                                 ch.metadata.get("topic_type_hash", ""), counts.get(cid, 0)))
    start, end = contents.span()
    file = FileStats(path.name, start, end, sum(counts.values()))
    return [("rosbag2", {"serialized_metadata": serialized_metadata(file, topics)})]


def write_tail(out, contents: Contents, records: list[tuple[str, dict]]) -> None:
    """Appends metadata ``records``, DataEnd and the summary section at ``out.tell()``."""
    b = RecordBuilder()
    base = out.tell()
    metadata = list(contents.metadata)
    for name, data in records:
        at = b.count
        Metadata(name=name, metadata=data).write(b)
        metadata.append(MetadataIndex(offset=base + at, length=b.count - at, name=name))
    DataEnd(data_section_crc=0).write(b)
    summary_start = b.count
    groups = []

    def group(opcode, items):
        if items:
            start = b.count
            for item in items:
                item.write(b)
            groups.append(SummaryOffset(group_opcode=opcode, group_start=base + start,
                                        group_length=b.count - start))

    counts = contents.counts()
    start, end = contents.span()
    group(Opcode.SCHEMA, [s for _, s in sorted(contents.schemas.items())])
    group(Opcode.CHANNEL, [c for _, c in sorted(contents.channels.items())])
    group(Opcode.STATISTICS, [Statistics(
        message_count=sum(counts.values()), schema_count=len(contents.schemas),
        channel_count=len(contents.channels), attachment_count=len(contents.attachments),
        metadata_count=len(metadata), chunk_count=len(contents.chunks),
        message_start_time=start or 0, message_end_time=end or 0,
        channel_message_counts={cid: counts.get(cid, 0) for cid in sorted(contents.channels)})])
    group(Opcode.CHUNK_INDEX, [c.index for c in contents.chunks])
    group(Opcode.ATTACHMENT_INDEX, contents.attachments)
    group(Opcode.METADATA_INDEX, metadata)
    offsets_start = b.count
    for g in groups:
        g.write(b)
    data = b.end()
    footer_head = struct.pack("<BQQQ", Opcode.FOOTER, 20, base + summary_start,
                              base + offsets_start)
    crc = zlib.crc32(footer_head, zlib.crc32(data[summary_start:]))
    Footer(summary_start=base + summary_start, summary_offset_start=base + offsets_start,
           summary_crc=crc).write(b)
    out.write(data + b.end() + MAGIC)


def finish_in_place(out, path: str | Path, schemas: dict, channels: dict) -> tuple:
    """Closes the file ``out`` (a :class:`writer.SyncedFile`) at its last good offset after a
    failed write; drops chunks from the end while the summary does not fit either.
    Returns (contents kept, finished, chunks dropped)."""
    contents = Contents()
    with open(path, "rb") as src:
        _scan(src, contents, end=out.good)
    if contents.header is None:  # not even the header was written
        try:
            out.truncate(0)
        except OSError:
            pass
        return contents, False, 0
    contents.schemas = {**schemas, **contents.schemas}
    contents.channels = {**channels, **contents.channels}
    good, dropped = contents.end, 0
    while True:
        try:
            out.truncate(good)
            write_tail(out, contents, _closing_records(contents, Path(path)))
            out.flush()
            return contents, True, dropped
        except OSError:
            if not contents.chunks:
                try:
                    out.truncate(good)
                except OSError:
                    pass
                return contents, False, dropped
            good = contents.drop_last_chunk()
            dropped += 1


def finish_after_error(out, path: Path, schemas: dict, channels: dict, exc: OSError,
                       lost: int) -> BagWriteError:
    """:func:`finish_in_place` after ``exc``; the error to raise, with what was kept."""
    kept, finished, dropped = finish_in_place(out, path, schemas, channels)
    n_kept = sum(kept.counts().values())
    stats = {"path": str(path), "messages_kept": n_kept, "chunks_kept": len(kept.chunks),
             "chunks_dropped_for_summary": dropped, "file_valid": finished,
             "file_size": out.offset, "messages_lost_in_failed_chunk": lost}
    reason = os.strerror(exc.errno) if exc.errno else str(exc)
    reason += {errno.EFBIG: " (file size limit, RLIMIT_FSIZE)",
               errno.ENOSPC: " (disk full)"}.get(exc.errno, "")
    state = (f"the file was finished at the last good chunk with {n_kept} messages in "
             f"{len(kept.chunks)} chunks" if finished else
             "the summary did not fit either: the file was cut at its last good chunk; "
             "run `ship-motion-predictor bag recover` on it")
    return BagWriteError(f"write to {path} failed: [Errno {exc.errno}] {reason}; {state}",
                         exc.errno, stats)


def recover(src: str | Path, dst: str | Path, metadata: dict | None = None) -> dict:
    """Rebuilds a valid MCAP file ``dst`` from a truncated/unfinished ``src``.

    Keeps the header, every schema, channel, metadata record, attachment and complete chunk
    (CRC-checked) up to the first damaged or partial record, with fresh message indexes,
    a fresh closing ``rosbag2`` record, statistics and summary.  Complete files are copied the
    same way; ``metadata`` ({name: {key: value}}) replaces or adds metadata records.  Returns
    stats: messages, chunks, topics (per-topic counts), bytes_read, bytes_kept, bytes_dropped,
    stopped_at (why the scan ended: 'end of data section', 'truncated CHUNK at byte N', ...).
    """
    src, dst = Path(src), Path(dst)
    if not src.is_file():
        raise BagError(f"bag file {src} does not exist (no such file)")
    if dst.exists() and dst.resolve() == src.resolve():
        raise BagError("recover needs a different output file than its input")
    metadata = metadata or {}
    contents = Contents()
    with open(src, "rb") as f:
        if f.read(len(MAGIC)) != MAGIC:
            raise BagError(f"{src} is not an MCAP file (bad magic): nothing to recover")
        size = f.seek(0, io.SEEK_END)
        with replacing(dst) as tmp, open(tmp, "wb") as out:
            out.write(MAGIC)
            _scan(f, contents, out, drop={"rosbag2", *metadata})
            if contents.header is None:
                raise BagError(f"{src}: its MCAP header is damaged: nothing to recover")
            out.truncate(contents.end)
            out.seek(contents.end)
            records = [(str(k), {str(a): str(b) for a, b in v.items()})
                       for k, v in metadata.items()]
            write_tail(out, contents, records + _closing_records(contents, dst))
    counts = contents.counts()
    return {"source": str(src), "output": str(dst), "messages": sum(counts.values()),
            "chunks": len(contents.chunks), "source_chunks": len(contents.chunks),
            "topics": {contents.channels[c].topic: n for c, n in sorted(counts.items())},
            "bytes_read": size, "bytes_kept": contents.source_end,
            "bytes_dropped": max(0, size - contents.source_end),
            "stopped_at": contents.stopped_at, "profile": contents.header.profile}
