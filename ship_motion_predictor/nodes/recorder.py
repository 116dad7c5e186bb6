"""``recorder``: records ROS 2 topics into rosbag2-compatible MCAP files.

Raw subscriptions (the CDR bytes are written as received) with the QoS adapted to the
publishers' offers as rosbag2 does; crash safety and write errors:
:mod:`ship_motion_predictor.bags.rosbag2`.  Topics, parameters, timing: docs/nodes/recorder.md.
"""

from __future__ import annotations

import re
import signal
from functools import partial

from rclpy.clock import Clock, ClockType
from rclpy.qos import DurabilityPolicy, HistoryPolicy, QoSProfile, ReliabilityPolicy

from ..bags import messages as ros_messages
from ..bags import rosbag2 as rb
from .common import ConfigError, Diagnostics, NodeBase, Param, declare, message_class, run_node

NODE_NAME = "recorder"

# Every parameter is fixed at start-up: the writer, its rotation and the subscriptions are
# set up from them once.
_fixed = partial(Param, read_only=True)
PARAMS = [
    _fixed("output_dir", "recordings", "directory for the bag files, named "
           "<file_prefix>_<start time>.mcap"),
    _fixed("file_prefix", "ship_motion", "file name prefix (rosbag2 uses 'rosbag2')"),
    _fixed("output_file", "", "exact path of the (first) file instead of output_dir/prefix "
           "naming; later files after rotation get _<n> appended"),
    _fixed("topics", [], "topics to record (absolute names); unset/empty = all topics "
           "(subject to topic_regex / exclude_regex)"),
    _fixed("topic_regex", "", "record topics matching this regular expression (re.search)"),
    _fixed("exclude_regex", "", "do not record topics matching this regular expression"),
    _fixed("include_hidden_topics", False, "also record hidden topics (a name component "
           "starting with '_')"),
    _fixed("chunk_duration_s", 1.0, "a chunk is closed and written once it is this old: at "
           "most this much is lost on SIGKILL / power loss", "s", (0.01, 60.0)),
    _fixed("chunk_size_bytes", 1024 * 1024, "a chunk is closed once it holds this many "
           "uncompressed bytes", "B", (1024, 1 << 30)),
    _fixed("compression", "zstd", "chunk compression", "", None, ("zstd", "none", "")),
    _fixed("fsync", True, "fsync after every chunk (power-loss safety)"),
    _fixed("max_file_size_bytes", 0, "start a new file before this size is exceeded; 0 = no "
           "limit", "B", (0, 1 << 50)),
    _fixed("max_file_duration_s", 0.0, "start a new file after this much recorded time; 0 = no "
           "limit", "s", (0.0, 1e7)),
    _fixed("discovery_period_s", 1.0, "how often new topics are looked for", "s", (0.05, 60.0)),
    _fixed("qos_depth", 1000, "history depth of the recording subscriptions (absorbs "
           "bursts)", "", (1, 100000)),
    _fixed("diagnostics_period_s", 1.0, "period of /diagnostics status", "s", (0.1, 60.0)),
]


def cross_check(p: dict, _changed: dict) -> str | None:
    bad = [t for t in p["topics"] if t and not t.startswith("/")]
    if bad:
        return f"topics must be absolute names starting with '/': {bad}"
    for key in ("topic_regex", "exclude_regex"):
        try:
            re.compile(p[key])
        except re.error as exc:
            return f"{key} {p[key]!r} is not a regular expression: {exc}"
    if not p["output_dir"] and not p["output_file"]:
        return "give output_dir or output_file"
    return None


def _qos_dict(info) -> dict:
    q = info.qos_profile

    def ns(d):
        return int(d.nanoseconds) if d is not None else None

    return rb.qos_profile(
        history=int(q.history), depth=int(q.depth), reliability=int(q.reliability),
        durability=int(q.durability), deadline_ns=ns(q.deadline), lifespan_ns=ns(q.lifespan),
        liveliness=int(q.liveliness),
        liveliness_lease_duration_ns=ns(q.liveliness_lease_duration),
        avoid_ros_namespace_conventions=bool(q.avoid_ros_namespace_conventions))


def adapt_qos(profiles: list[dict], depth: int) -> QoSProfile:
    """rosbag2's Rosbag2QoS::adapt_request_to_offers."""
    reliable = bool(profiles) and all(p["reliability"] == "reliable" for p in profiles)
    transient = bool(profiles) and all(p["durability"] == "transient_local" for p in profiles)
    return QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                      reliability=(ReliabilityPolicy.RELIABLE if reliable
                                   else ReliabilityPolicy.BEST_EFFORT),
                      durability=(DurabilityPolicy.TRANSIENT_LOCAL if transient
                                  else DurabilityPolicy.VOLATILE))


def is_hidden(topic: str) -> bool:
    return any(part.startswith("_") for part in topic.split("/") if part)


class Recorder(NodeBase):
    def __init__(self):
        super().__init__(NODE_NAME)
        p = declare(self, PARAMS, cross_check)
        p["topics"] = [t for t in p["topics"] if t]
        self.params = p
        self.failed: rb.BagWriteError | None = None
        self.dropped = 0
        self._subs = {}
        self._skipped: dict[str, str] = {}
        self._received = 0
        self._before_clock: list = []  # (topic, bytes, source time) held until sim time starts
        try:
            self.bag = rb.RotatingBagWriter(
                output_dir=p["output_dir"], prefix=p["file_prefix"],
                output_file=p["output_file"], max_file_size=p["max_file_size_bytes"],
                max_file_duration_s=p["max_file_duration_s"],
                chunk_duration_s=p["chunk_duration_s"], chunk_size=p["chunk_size_bytes"],
                compression="" if p["compression"] == "none" else p["compression"],
                fsync=p["fsync"])
        except (rb.BagError, OSError, ValueError) as exc:
            raise ConfigError(f"cannot open the bag: {exc}") from None
        self._files_seen = 1
        self.get_logger().info(f"recording to {self.bag.path}")
        self.diag = Diagnostics(self)
        self._discover()
        # Steady-clock timers: on use_sim_time a ROS-time timer would not fire before /clock
        # arrives (no discovery, no chunk flushing) and would follow a paused or fast clock.
        steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(p["discovery_period_s"], self._discover, clock=steady)
        self.create_timer(max(0.005, min(0.25, p["chunk_duration_s"] / 4)), self._flush_timer,
                          clock=steady)
        self.create_timer(p["diagnostics_period_s"], self._publish_diagnostics, clock=steady)

    # ---- topics
    def _wanted(self, topic: str) -> bool:
        p = self.params
        if not p["include_hidden_topics"] and is_hidden(topic) and topic not in p["topics"]:
            return False
        return rb.topic_selected(topic, p["topics"], p["topic_regex"], p["exclude_regex"])

    def _discover(self):
        if self.failed is not None:
            return
        for topic, types in self.get_topic_names_and_types():
            if topic in self._subs or topic in self._skipped or not self._wanted(topic):
                continue
            if len(types) != 1:
                self._skip(topic, f"it has several types {types}")
                continue
            type_name = types[0]
            pubs = self.get_publishers_info_by_topic(topic)
            if not pubs:
                continue  # no publisher yet: nothing to adapt QoS to, look again later
            try:
                cls = message_class(type_name)
                definition = ros_messages.message_definition(type_name)
            except (ImportError, AttributeError, ValueError,
                    ros_messages.MessageDefinitionError) as exc:
                self._skip(topic, f"type {type_name} is not available here ({exc})")
                continue
            offered = [_qos_dict(i) for i in pubs]
            qos = adapt_qos(offered, self.params["qos_depth"])
            try:
                self.bag.add_topic(topic, type_name, offered, rb.type_hash(type_name), definition)
            except rb.BagWriteError as exc:
                self._write_failed(exc)
                return
            self._subs[topic] = self.create_subscription(
                cls, topic, self._callback(topic), qos, raw=True)
            self.get_logger().info(
                f"recording {topic} [{type_name}] ({qos.reliability.name.lower()}, "
                f"{qos.durability.name.lower()})")

    def _skip(self, topic, why):
        self._skipped[topic] = why
        self.get_logger().warning(f"not recording {topic}: {why}")

    def _callback(self, topic):
        clock = self.get_clock()

        last = [0]

        def cb(data, info):
            received = info.get("received_timestamp") or 0
            if received and not clock.ros_time_is_active:
                # receive time = when DDS got it (system clock, as the node clock off sim time),
                # not when the executor ran this callback (callbacks can be late and batched,
                # e.g. while a chunk is written): keeps order and intervals faithful.  Never
                # before the previous message of this topic, so per-topic order is kept.
                now = max(received, last[0])
                last[0] = now
            else:
                now = clock.now().nanoseconds  # sim time: /clock at the callback
            self._received += 1
            if self.failed is not None:
                self.dropped += 1
                return
            if now == 0:
                # on sim time before the first /clock: hold the message and write it at the
                # first clock time, so nothing is lost and log times never go back to 0
                self._before_clock.append((topic, data, info.get("source_timestamp") or 0))
                return
            pending, self._before_clock = self._before_clock, []
            try:
                for t, d, src in pending:
                    self.bag.write(t, d, now, src or now)
                self.bag.write(topic, data, now, info.get("source_timestamp") or now)
            except rb.BagWriteError as exc:
                self._write_failed(exc)
            self._note_rotation()

        return cb

    def _note_rotation(self):
        if len(self.bag.files) != self._files_seen:
            self._files_seen = len(self.bag.files)
            self.get_logger().info(f"new file {self.bag.path}")

    def _flush_timer(self):
        if self.failed is None:
            try:
                self.bag.flush_if_due()
            except rb.BagWriteError as exc:
                self._write_failed(exc)

    def _write_failed(self, exc: rb.BagWriteError):
        if self.failed is None:
            self.failed = exc
            lost = exc.stats.get("messages_lost_in_failed_chunk", 0)
            self.dropped += lost
            self.get_logger().error(f"RECORDING STOPPED: {exc}")
            self._publish_diagnostics()

    # ---- diagnostics
    def _publish_diagnostics(self):
        if self.failed is not None:
            level, message = Diagnostics.ERROR, f"write failed, recording stopped: {self.failed}"
        elif not self._subs:
            level, message = Diagnostics.WARN, "no topics to record yet"
        else:
            level, message = Diagnostics.OK, f"recording {len(self._subs)} topics"
        w = self.bag.writer
        self.diag.report(f"{self.get_name()}: bag recorder", level, message, {
            "file": self.bag.path, "files": len(self.bag.files),
            "messages_written": self.bag.message_count, "messages_received": self._received,
            "messages_dropped": self.dropped, "bytes_written": w.bytes_written,
            "chunks": w.chunk_count, "topics": ",".join(sorted(self._subs)),
            "skipped_topics": "; ".join(f"{k}: {v}" for k, v in sorted(self._skipped.items())),
        }, hardware_id=str(self.bag.path))

    def close(self) -> int:
        """Finish the bag: exit code 0, or 1 if recording had failed."""
        if self.failed is None:
            try:
                for topic, data, src in self._before_clock:  # /clock never came: stamp 0
                    self.bag.write(topic, data, 0, src)
                self._before_clock = []
                self.bag.close()
            except rb.BagWriteError as exc:
                self._write_failed(exc)
        if self.failed is None:
            self.get_logger().info(
                f"finished {', '.join(str(f) for f in self.bag.files)}: "
                f"{self.bag.message_count} messages")
            return 0
        self.get_logger().error(f"recording had failed: {self.failed}")
        return 1


def main(args=None) -> int:
    # Writes beyond RLIMIT_FSIZE must fail with EFBIG rather than kill the process.
    signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
    return run_node(Recorder, args)


if __name__ == "__main__":
    raise SystemExit(main())
