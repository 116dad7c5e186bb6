"""rosbag2's BagMetadata (version 9, as Jazzy writes it): the YAML of the ``rosbag2`` MCAP
metadata record (key ``serialized_metadata``) and of a bag folder's ``metadata.yaml``.

Layout of rosbag2_storage ``yaml.hpp``: version, storage_identifier, duration, starting_time,
message_count, topics_with_message_count (topic_metadata: name, type, serialization_format,
offered_qos_profiles as a YAML list, type_description_hash; message_count),
compression_format, compression_mode, relative_file_paths, files (path, starting_time,
duration, message_count), custom_data, ros_distro.  MCAP chunk compression is not rosbag2's
file/message compression, so compression_format/mode stay empty as rosbag2 writes them with an
MCAP storage config.
"""

from __future__ import annotations

import dataclasses
import os
from pathlib import Path

import yaml

from ..files import replacing_text
from .qos import normalise_qos

METADATA_VERSION = 9
ROS_DISTRO = os.environ.get("ROS_DISTRO", "jazzy") or "jazzy"
METADATA_FILE = "metadata.yaml"
MESSAGE_ENCODING = "cdr"


@dataclasses.dataclass
class TopicStats:
    """One topic of a bag: what rosbag2 lists under topics_with_message_count."""
    name: str
    type: str
    offered_qos_profiles: list
    type_hash: str = ""
    message_count: int = 0


@dataclasses.dataclass
class FileStats:
    """One file of a bag: name (relative to the bag folder), log-time span and messages."""
    path: str
    start_ns: int | None
    end_ns: int | None
    message_count: int

    @property
    def duration_ns(self) -> int:
        if self.start_ns is None or self.end_ns is None:
            return 0
        return max(0, self.end_ns - self.start_ns)


def _span(files: list[FileStats]) -> tuple[int, int]:
    starts = [f.start_ns for f in files if f.start_ns is not None]
    ends = [f.end_ns for f in files if f.end_ns is not None]
    start = min(starts) if starts else 0
    return start, (max(ends) - start if ends else 0)


def bag_metadata(files: list[FileStats], topics: list[TopicStats]) -> dict:
    """The BagMetadata mapping of a bag made of ``files`` (in order)."""
    start, duration = _span(files)
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": sum(f.message_count for f in files),
        "topics_with_message_count": [
            {"topic_metadata": {
                "name": t.name,
                "type": t.type,
                "serialization_format": MESSAGE_ENCODING,
                "offered_qos_profiles": [normalise_qos(q) for q in t.offered_qos_profiles],
                "type_description_hash": t.type_hash or "",
            }, "message_count": int(t.message_count)}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [f.path for f in files],
        "files": [{"path": f.path,
                   "starting_time": {"nanoseconds_since_epoch": f.start_ns or 0},
                   "duration": {"nanoseconds": f.duration_ns},
                   "message_count": f.message_count} for f in files],
        "custom_data": {},
        "ros_distro": ROS_DISTRO,
    }


def serialized_metadata(file: FileStats, topics: list[TopicStats]) -> str:
    """``serialized_metadata`` of the ``rosbag2`` record of one MCAP file."""
    return yaml.safe_dump(bag_metadata([file], topics), default_flow_style=False,
                          sort_keys=False)


def write_metadata_yaml(folder: str | Path, files: list[FileStats],
                        topics: list[TopicStats]) -> Path:
    """``<folder>/metadata.yaml`` for a split bag, so ``ros2 bag info|play <folder>`` read it.
    Written to a temporary file and renamed: a reader never sees half of it."""
    path = Path(folder) / METADATA_FILE
    doc = {"rosbag2_bagfile_information": bag_metadata(files, topics)}
    with replacing_text(path) as fh:
        fh.write(yaml.safe_dump(doc, default_flow_style=False, sort_keys=False))
    return path
