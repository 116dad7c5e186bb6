"""A recording split into several MCAP files by size and/or duration (rosbag2's ``--max-bag-size``
/ ``--max-bag-duration``), with the folder's ``metadata.yaml`` (rosbag2 version 9) listing the
finished files, so ``ros2 bag info|play <folder>`` read the split recording as one bag.

Give each split recording a folder of its own: a folder holds one ``metadata.yaml``.
"""

from __future__ import annotations

import datetime as _dt
import time
from pathlib import Path

from .bag_metadata import FileStats, TopicStats, write_metadata_yaml
from .writer import MESSAGE_OVERHEAD, Rosbag2McapWriter


def start_time_name(prefix: str, t: float | None = None) -> str:
    """``<prefix>_YYYY_MM_DD-HH_MM_SS`` (local time, as rosbag2 names its bags)."""
    t = time.time() if t is None else t
    stamp = _dt.datetime.fromtimestamp(t).strftime("%Y_%m_%d-%H_%M_%S")
    return f"{prefix}_{stamp}" if prefix else stamp


class RotatingBagWriter:
    """A sequence of :class:`Rosbag2McapWriter` files, split by size and/or duration.

    File names: ``output_file`` for the first file if given (later ones ``<stem>_<n>.mcap``),
    else ``<output_dir>/<prefix>_<start time>.mcap`` (``_<n>`` appended on a name clash).
    ``max_file_size``: bytes (0 = no limit) of the finished file, checked before each message
    (data written + the open chunk + the summary to come); ``max_file_duration_s``: log-time
    span of one file (0 = no limit).  Once split, ``metadata.yaml`` in the files' folder lists
    the finished files (rewritten at each split and at :meth:`close`).
    """

    def __init__(self, output_dir: str | Path = ".", prefix: str = "rosbag2",
                 output_file: str | Path = "", max_file_size: int = 0,
                 max_file_duration_s: float = 0.0, wall_clock=time.time, **writer_kwargs):
        if max_file_size < 0 or max_file_duration_s < 0:
            raise ValueError("max_file_size and max_file_duration_s must be >= 0")
        self.output_dir = Path(output_dir)
        self.prefix = prefix
        self.output_file = Path(output_file) if output_file else None
        self.max_file_size = int(max_file_size)
        self.max_file_duration_ns = int(max_file_duration_s * 1e9)
        self._wall = wall_clock
        self._kw = writer_kwargs
        self._topics: dict[str, tuple] = {}
        self.files: list[Path] = []
        self.closed_stats: list[dict] = []
        self._finished: list[FileStats] = []
        self._topic_totals: dict[str, TopicStats] = {}
        self.writer: Rosbag2McapWriter | None = None
        self._open()

    def _next_path(self) -> Path:
        if self.output_file is not None:
            if not self.files:
                return self.output_file
            path = Path(f"{self.output_file.with_suffix('')}_{len(self.files)}.mcap")
        else:
            path = self.output_dir / (start_time_name(self.prefix, self._wall()) + ".mcap")
        n, candidate = 1, path
        while candidate.exists() or candidate in self.files:
            candidate = path.with_name(f"{path.stem}_{n}{path.suffix}")
            n += 1
        return candidate

    def _open(self):
        path = self._next_path()
        self.writer = Rosbag2McapWriter(path, **self._kw)
        self.files.append(path)
        for name, args in self._topics.items():
            self.writer.add_topic(name, *args)

    @property
    def path(self) -> Path:
        return self.writer.path

    def add_topic(self, name, type_name, offered_qos_profiles=(), type_description_hash=None,
                  definition=None):
        if name not in self._topics:
            self._topics[name] = (type_name, offered_qos_profiles, type_description_hash,
                                  definition)
        return self.writer.add_topic(name, type_name, offered_qos_profiles,
                                     type_description_hash, definition)

    def _finish_file(self):
        w = self.writer
        w.close()
        self._finished.append(w.file_stats())
        for t in w.topic_stats():
            total = self._topic_totals.setdefault(t.name, TopicStats(
                t.name, t.type, t.offered_qos_profiles, t.type_hash))
            total.message_count += t.message_count

    def _write_metadata_yaml(self):
        if len(self.files) > 1:
            write_metadata_yaml(self.files[0].parent, self._finished,
                                list(self._topic_totals.values()))

    def rotate(self):
        """Finishes the current file and opens the next one."""
        self._finish_file()
        self.closed_stats.append({"path": str(self.writer.path),
                                  "messages": self.writer.message_count})
        self._open()
        self._write_metadata_yaml()

    def write(self, topic: str, data: bytes, log_time: int, publish_time: int | None = None):
        w = self.writer
        if w.message_count:
            if self.max_file_size and (w.bytes_written + w.pending_bytes + MESSAGE_OVERHEAD
                                       + len(data) + w.close_overhead > self.max_file_size):
                self.rotate()
            elif (self.max_file_duration_ns and w.first_log_time is not None
                  and log_time - w.first_log_time >= self.max_file_duration_ns):
                self.rotate()
        self.writer.write(topic, data, log_time, publish_time)

    def flush_if_due(self, now=None) -> bool:
        return self.writer.flush_if_due(now)

    def flush(self):
        self.writer.flush()

    def close(self):
        if self.writer is not None and not self.writer.closed:
            self._finish_file()
            self._write_metadata_yaml()

    @property
    def message_count(self) -> int:
        return sum(s["messages"] for s in self.closed_stats) + self.writer.message_count
