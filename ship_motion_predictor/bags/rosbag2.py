"""rosbag2-compatible MCAP files without rosbag2 or rclpy: the one import for nodes and tools.

Files written here are what ``ros2 bag record -s mcap`` (Jazzy) writes, so ``ros2 bag info``,
``ros2 bag play``, Foxglove, ``rosbags`` and ``mcap`` read them.  The parts:

* :mod:`.writer` -- :class:`Rosbag2McapWriter` on ``mcap.writer.Writer`` (QoS and type-hash
  channel metadata, ``rosbag2`` records, chunks closed on time and fsync'ed, valid files after
  write errors); :mod:`.rotation` -- :class:`RotatingBagWriter` and the split folder's
  ``metadata.yaml``;
* :mod:`.reader` -- :class:`BagReader` / :func:`open_bag` on ``mcap.reader``, :func:`info`;
* :mod:`.salvage` -- :func:`recover` (``bag recover``);
* :mod:`.qos`, :mod:`.bag_metadata` -- rosbag2's QoS and BagMetadata YAML (version 9);
  :mod:`.messages` -- definitions, type hashes, CDR.
"""

from __future__ import annotations

import re
from collections.abc import Iterable

from .bag_metadata import METADATA_VERSION, ROS_DISTRO  # noqa: F401
from .errors import BagError, BagWriteError, NotRos2BagError, TruncatedBagError  # noqa: F401
from .messages import type_hash  # noqa: F401
from .qos import INFINITE_NS, QOS_KEYS, duration_ns, parse_qos_yaml, qos_profile, qos_yaml  # noqa: F401
from .reader import BagReader, TopicInfo, info, open_bag  # noqa: F401
from .rotation import RotatingBagWriter, start_time_name  # noqa: F401
from .salvage import MAGIC, PROFILE, recover  # noqa: F401
from .writer import LIBRARY, MESSAGE_ENCODING, SCHEMA_ENCODING, Rosbag2McapWriter  # noqa: F401


def topic_selected(name: str, topics: Iterable[str] = (), regex: str = "",
                   exclude_regex: str = "") -> bool:
    """rosbag2 rules: explicit list or regex (re.search) select; none of them = all topics;
    exclude_regex (re.search) removes."""
    topics = list(topics)
    if topics or regex:
        ok = name in topics or (bool(regex) and re.search(regex, name) is not None)
    else:
        ok = True
    return ok and not (exclude_regex and re.search(exclude_regex, name))
