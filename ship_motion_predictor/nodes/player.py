"""``player``: replays a ROS 2 MCAP bag (ours or one recorded by rosbag2).

The recorded CDR bytes are published as they are, with the recorded timing scaled by ``rate``
and the recorded QoS, from a playback thread while the executor spins (parameter services,
``/diagnostics``); ``/clock`` carries bag time.  Parameters and exit codes: docs/nodes/player.md.
"""

from __future__ import annotations

import threading
import time

from rclpy.clock import Clock, ClockType
from rclpy.duration import Duration
from rclpy.qos import QoSProfile, ReliabilityPolicy

from ..bags import rosbag2 as rb
from .common import (
    ConfigError,
    Diagnostics,
    NodeBase,
    declare,
    is_message_class,
    message_class,
    run_node,
)
from .player_params import PARAMS, cross_check, parse_remaps, playback_qos

NODE_NAME = "player"
EXIT_BAD_BAG = 3  #: unreadable bag: missing, not ROS 2, truncated or damaged
MIN_LOOP_PERIOD_S = 0.01  #: a looped pass lasts at least this long (wall time)

class Player(NodeBase):
    def __init__(self):
        super().__init__(NODE_NAME)
        self.params = p = declare(self, PARAMS, cross_check, self._on_change)
        p["topics"] = [t for t in p["topics"] if t]
        remaps = parse_remaps(p["remap"])
        try:
            self.bag = rb.open_bag(p["bag_file"])
        except rb.BagError as exc:
            raise ConfigError(str(exc), code=EXIT_BAD_BAG) from None
        self.publishers_ = {}
        for topic, info in sorted(self.bag.topics.items()):
            if not rb.topic_selected(topic, p["topics"], p["topic_regex"], p["exclude_regex"]):
                continue
            try:
                cls = message_class(info.type)
            except (ImportError, AttributeError, ValueError) as exc:
                self.get_logger().warning(f"not playing {topic}: type {info.type!r} is not "
                                          f"installed here ({exc})")
                continue
            if not is_message_class(cls):
                self.bag.close()
                raise ConfigError(f"{p['bag_file']}: topic {topic} has type {info.type!r}, "
                                  "which names no ROS 2 message class")
            out = remaps.get(topic, topic)
            if out == "/clock" and p["publish_clock"]:
                # the recorded clock (wall or sim time of the recording) would interleave with
                # the bag time published here and step back by the recording's latencies
                self.get_logger().info(f"not playing {topic}: /clock carries bag time "
                                       "(publish_clock)")
                continue
            qos = playback_qos(info.offered_qos_profiles, p["qos_depth"])
            self.publishers_[topic] = self.create_publisher(cls, out, qos)
            self.get_logger().info(
                f"playing {topic}{' as ' + out if out != topic else ''} [{info.type}] "
                f"{info.message_count} messages ({qos.reliability.name.lower()}, "
                f"{qos.durability.name.lower()})")
        missing = [t for t in p["topics"] if t not in self.bag.topics]
        if missing:
            self.get_logger().warning(f"not in the bag: {', '.join(missing)}")
        if not self.publishers_:
            self.bag.close()
            raise ConfigError(f"nothing to play: no selected topic in {p['bag_file']} (it has "
                              f"{', '.join(sorted(self.bag.topics)) or 'no topics'})")
        self.clock_pub = None
        if p["publish_clock"]:
            from rosgraph_msgs.msg import Clock as ClockMsg

            self._clock_msg = ClockMsg
            self.clock_pub = self.create_publisher(
                ClockMsg, "/clock", QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
        self.state = "starting"
        self.published = 0
        self.passes = 0
        self.bag_time_ns = self.bag.start_time
        self._clock_ns = -1  # the last /clock published in this pass (it never steps back)
        self._timing = (time.monotonic(), self.bag.start_time, p["rate"])  # wall0, bag0, rate
        self._timing_lock = threading.Lock()  # for the writers; readers take the tuple
        self.diag = Diagnostics(self, hardware_id=str(p["bag_file"]))
        self.create_timer(1.0, self._diagnostics, clock=Clock(clock_type=ClockType.STEADY_TIME))
        self._thread = threading.Thread(target=self._run, name="playback", daemon=True)
        self._thread.start()

    # ---- parameters and timing (bag time <-> wall time; a rate change keeps the bag position)
    def _on_change(self, changed: dict) -> None:
        self.params.update(changed)
        if "rate" in changed:
            with self._timing_lock:
                now = time.monotonic()
                self._timing = (now, self._bag_at(now), float(changed["rate"]))

    def _bag_at(self, wall: float) -> int:
        wall0, bag0, rate = self._timing
        return bag0 + int((wall - wall0) * rate * 1e9)

    def _wall_at(self, bag_ns: int) -> float:
        wall0, bag0, rate = self._timing
        return wall0 + (bag_ns - bag0) / 1e9 / rate

    # ---- playback thread
    def _run(self) -> None:
        log = self.get_logger()
        try:
            self.stopping.wait(self.params["start_delay_s"])
            self._wait_for_subscribers()
            self.state = "playing"
            started = time.monotonic()
            while not self.stopping.is_set() and self._play_once():
                self.passes += 1
                if not self.params["loop"]:
                    break
                if self.passes == 1:
                    log.info("loop 1 done, starting again (further passes are counted in "
                             "/diagnostics, not logged)")
                # a bag spanning no time (one message) is played once a loop period, not
                # as fast as the CPU allows
                self.stopping.wait(self._loop_period_s() - (time.monotonic() - started))
                started = time.monotonic()
            if self.stopping.is_set():
                return
            self.state = "lingering"
            self._linger()
            self.state = "done"
            log.info(f"done: {self.published} messages from {self.params['bag_file']}")
            self.request_stop()
        except Exception as exc:  # noqa: BLE001 -- a chunk damaged in the middle, for example
            if not self.stopping.is_set():
                self.state = "failed"
                log.error(f"playback failed after {self.published} messages: {exc}")
                self.request_stop(EXIT_BAD_BAG)

    def _wait_for_subscribers(self) -> None:
        n = self.params["wait_for_subscribers"]
        if n <= 0:
            return
        self.state = "waiting for subscribers"
        deadline = time.monotonic() + self.params["wait_timeout_s"]
        while not self.stopping.is_set():
            short = [t for t, pub in self.publishers_.items() if pub.get_subscription_count() < n]
            if self.clock_pub is not None and self.clock_pub.get_subscription_count() < 1:
                short.append("/clock")  # a node on sim time has not matched yet
            if not short:
                return
            if time.monotonic() > deadline:
                self.get_logger().warning(
                    f"playing without {n} subscriber(s) on {', '.join(short)}")
                return
            self.stopping.wait(0.02)

    def _loop_period_s(self) -> float:
        """Wall time a pass takes at least: one mean message spacing of bag time (1 s for a
        bag spanning none) over the rate, and never under ``MIN_LOOP_PERIOD_S``."""
        span_s = (self.bag.end_time - self.bag.start_time) / 1e9
        n = self.bag.message_count
        spacing_s = span_s / (n - 1) if span_s > 0 and n > 1 else 1.0
        return max(spacing_s / self._timing[2], MIN_LOOP_PERIOD_S)

    def _publish_clock(self, t_ns: int) -> None:
        """Bag time on /clock; within a pass it never steps back (a message recorded out of
        log-time order is played at the clock already reached)."""
        t_ns = max(int(t_ns), self._clock_ns)
        if self.clock_pub is not None:
            msg = self._clock_msg()
            msg.clock.sec, msg.clock.nanosec = divmod(t_ns, 1_000_000_000)
            self.publish(self.clock_pub, msg)
        self._clock_ns = t_ns

    def _play_once(self) -> bool:
        """One pass through the bag; False if stopped."""
        p = self.params
        bag_t0 = self.bag.start_time + int(p["start_offset_s"] * 1e9)
        period = 1.0 / p["clock_frequency_hz"] if p["clock_frequency_hz"] > 0 else None
        with self._timing_lock:
            self._timing = (time.monotonic(), bag_t0, self._timing[2])
        self._clock_ns = -1  # a new pass starts the clock again at the bag's start
        self._publish_clock(bag_t0)
        next_clock = time.monotonic() + (period or 0)
        for topic, log_time, _pub_time, data in self.bag.messages(list(self.publishers_),
                                                                  start_time=bag_t0):
            while True:
                if self.stopping.is_set():
                    return False
                now = time.monotonic()
                target = self._wall_at(log_time)
                if now >= target:
                    break
                if period is not None and now >= next_clock:
                    self._publish_clock(self._bag_at(now))
                    next_clock += period * (int((now - next_clock) / period) + 1)
                    continue
                wake = min(target, next_clock) if period is not None else target
                time.sleep(min(max(wake - now, 0.0), 0.05))
            self._publish_clock(log_time)
            self.publish(self.publishers_[topic], data)
            self.published += 1
            self.bag_time_ns = log_time
        return True

    def _linger(self) -> None:
        timeout = self.params["linger_s"]
        if timeout <= 0:
            return
        for pub in self.publishers_.values():
            if pub.qos_profile.reliability == ReliabilityPolicy.RELIABLE:
                try:
                    pub.wait_for_all_acked(Duration(nanoseconds=int(timeout * 1e9)))
                except Exception:  # noqa: BLE001 - best effort only
                    pass

    # ---- executor side
    def _diagnostics(self) -> None:
        level = {"failed": Diagnostics.ERROR, "waiting for subscribers": Diagnostics.WARN,
                 "starting": Diagnostics.WARN}.get(self.state, Diagnostics.OK)
        span = max(self.bag.end_time - self.bag.start_time, 1)
        self.diag.report(f"{self.get_name()}: bag playback", level, self.state, {
            "bag_file": self.params["bag_file"], "state": self.state,
            "rate": self._timing[2], "loop": self.params["loop"], "passes": self.passes,
            "messages_published": self.published, "bag_messages": self.bag.message_count,
            "bag_time_s": self.bag_time_ns / 1e9,
            "progress": (self.bag_time_ns - self.bag.start_time) / span,
            "topics": ",".join(sorted(self.publishers_))})

    def close(self) -> None:
        self._thread.join(timeout=2.0)
        if self.state not in ("done", "failed"):
            self.get_logger().info(f"stopped after {self.published} messages")
        self.bag.close()


def main(args=None) -> int:
    return run_node(Player, args)


if __name__ == "__main__":
    raise SystemExit(main())
