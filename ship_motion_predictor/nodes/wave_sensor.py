"""``wave_sensor``: the heave-compensating wave-probe driver node.

Range readings (``wave_sensor/range`` topic, or lines over UDP / a serial port, see
:mod:`ship_motion_predictor.sensor.transports`) and the mount IMU (``wave_sensor/imu``) go
through :class:`~ship_motion_predictor.sensor.heave_compensation.HeaveCompensator` (with
the lever arm ``mount_x_m`` and its cold start: output ~12 s after a start); the wave elevation
at the probe is published on ``/wave_height``.  Stamps far from the node clock (sim or wall) are
outliers.  Topics and parameters: docs/nodes/wave_sensor.md.
"""

from __future__ import annotations

import math
import threading
import time

from geometry_msgs.msg import PointStamped
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, Range

from ..sensor.heave_compensation import HeaveCompensator
from ..sensor.sensor_lines import REASONS
from ..sensor.transports import STAMP_REASONS, LineInput, SerialReader, UdpReader
from .common import Diagnostics, NodeBase, declare, run_node
from .wave_sensor_params import COMPENSATOR_PARAMS, INPUT_PARAMS, LINE_PARAMS, PARAMS, cross_check


class WaveSensorNode(NodeBase):
    def __init__(self):
        super().__init__("wave_sensor")
        self.cfg = declare(self, PARAMS, cross_check, self._on_change)
        self._lock = threading.RLock()
        self._epoch_ns = None  # reference for float seconds inside the compensator
        self.counts = {"published": 0, "withheld_warmup": 0, "range_msgs": 0, "imu_msgs": 0,
                       "out_of_range": 0}
        self.last_error = ""
        self._rate_ref = (time.monotonic(), 0, 0)
        self._rates = (0.0, 0.0)
        self._make_compensator()
        c = self.cfg
        self.lines = LineInput(c["line_format"], c["min_range_m"], c["max_range_m"],
                               c["csv_time_absolute"])
        self.pub = self.create_publisher(
            PointStamped, "/wave_height", QoSProfile(depth=50,
                                                     reliability=ReliabilityPolicy.RELIABLE))
        self.diag = Diagnostics(self)
        self.in_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=c["input_queue_depth"],
                                 reliability=ReliabilityPolicy.BEST_EFFORT)
        self.create_subscription(Imu, "wave_sensor/imu", self._on_imu, self.in_qos)
        self._range_sub = None
        self._reader = None
        self._start_input()
        self._diag_timer = self.create_timer(c["diagnostics_period_s"], self._diagnostics)
        self.get_logger().info(
            f"wave_sensor: input {self._input_name()}, mount {c['mount_height_m']} m, "
            f"heave filter corner {c['highpass_corner_hz']} Hz, warm-up "
            f"{self.comp.warmup_s:.0f} s")

    # -- configuration -----------------------------------------------------------------------
    def _make_compensator(self):
        c = self.cfg
        self.comp = HeaveCompensator(c["mount_height_m"], c["highpass_corner_hz"],
                                     None if c["warmup_s"] < 0 else c["warmup_s"],
                                     c["max_imu_gap_s"], c["max_range_wait_s"],
                                     mount_x_m=c["mount_x_m"])

    def _on_change(self, changed: dict):
        with self._lock:
            self.cfg.update(changed)
            c = self.cfg
            if changed.keys() & COMPENSATOR_PARAMS:
                old = self.comp
                self._make_compensator()
                self.comp.resets = old.resets + 1
                self.last_error = (f"heave filter restarted: "
                                   f"{sorted(changed.keys() & COMPENSATOR_PARAMS)}")
            elif "mount_height_m" in changed:
                self.comp.mount_height_m = float(c["mount_height_m"])
            if changed.keys() & LINE_PARAMS:
                self.lines.configure(c["line_format"], c["min_range_m"], c["max_range_m"],
                                     c["csv_time_absolute"])
        if changed.keys() & INPUT_PARAMS:
            self._stop_input()
            self._start_input()
        if "diagnostics_period_s" in changed:
            self.destroy_timer(self._diag_timer)
            self._diag_timer = self.create_timer(c["diagnostics_period_s"], self._diagnostics)
        self.get_logger().info(f"parameters set: {sorted(changed)}")

    # -- inputs ------------------------------------------------------------------------------
    def _input_name(self) -> str:
        c = self.cfg
        if c["input_mode"] == "udp":
            return f"udp://{c['udp_host']}:{c['udp_port']} ({c['line_format']})"
        if c["input_mode"] == "serial":
            return f"serial:{c['serial_port']}@{c['serial_baud']} ({c['line_format']})"
        return "topics wave_sensor/range"

    def _start_input(self):
        c = self.cfg
        if c["input_mode"] == "topics":
            self._range_sub = self.create_subscription(Range, "wave_sensor/range",
                                                       self._on_range, self.in_qos)
            return
        clock_ns = self.get_clock().now
        args = (self._on_data, self._error, lambda: clock_ns().nanoseconds)
        if c["input_mode"] == "udp":
            self._reader = UdpReader(c["udp_host"], c["udp_port"], *args)
        else:
            self._reader = SerialReader(c["serial_port"], c["serial_baud"], *args)
        self._reader.start()

    def _stop_input(self):
        if self._range_sub is not None:
            self.destroy_subscription(self._range_sub)
            self._range_sub = None
        if self._reader is not None:
            self._reader.stop()
            self._reader = None

    def close(self):
        self._stop_input()

    def _error(self, text: str):
        with self._lock:
            if text != self.last_error:
                self.get_logger().warning(text)
            self.last_error = text

    def _on_data(self, data: bytes, receive_ns: int, end_of_lines: bool):
        """Reader thread: device bytes -> readings -> compensation -> /wave_height."""
        with self._lock:
            for s in self.lines.feed(data, receive_ns, end_of_lines):
                self.counts["range_msgs"] += 1
                t = self._sec(s.stamp_ns)
                self._publish(self.comp.add_range(t, s.range_m, self._now(receive_ns)))

    def _on_range(self, msg: Range):
        r = float(msg.range)
        with self._lock:
            self.counts["range_msgs"] += 1
            lo = max(self.cfg["min_range_m"], msg.min_range if math.isfinite(msg.min_range)
                     else 0.0)
            hi = self.cfg["max_range_m"]
            if math.isfinite(msg.max_range) and msg.max_range > msg.min_range:
                hi = min(hi, msg.max_range)
            if math.isfinite(r) and not lo <= r <= hi:
                self.counts["out_of_range"] += 1
                self.last_error = f"out_of_range: range {r} m outside [{lo}, {hi}] m"
                return
            stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
            t = self._sec(stamp_ns)
            self._publish(self.comp.add_range(t, r, self._now()))

    def _on_imu(self, msg: Imu):
        now_ns = self.get_clock().now().nanoseconds
        stamp_ns = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec or now_ns
        q, f = msg.orientation, msg.linear_acceleration
        with self._lock:
            self.counts["imu_msgs"] += 1
            t = self._sec(stamp_ns)
            self._publish(self.comp.add_imu(t, (q.x, q.y, q.z, q.w), (f.x, f.y, f.z),
                                            self._now(now_ns)))

    # -- output ------------------------------------------------------------------------------
    def _sec(self, stamp_ns: int) -> float:
        """Stamp -> the compensator's seconds (from an epoch set by the first stamp)."""
        if self._epoch_ns is None:
            self._epoch_ns = (stamp_ns // 1_000_000_000 - 3600) * 1_000_000_000
        return (stamp_ns - self._epoch_ns) * 1e-9

    def _now(self, now_ns: int | None = None) -> float | None:
        """The node clock (sim or wall) in the compensator's seconds; None before it runs
        (sim time before the first /clock): stamps far from it are outliers."""
        now_ns = self.get_clock().now().nanoseconds if now_ns is None else now_ns
        return self._sec(now_ns) if now_ns > 0 and self._epoch_ns is not None else None

    def _publish(self, elevations):
        for e in elevations:
            if not e.settled and not self.cfg["publish_unsettled"]:
                self.counts["withheld_warmup"] += 1
                continue
            msg = PointStamped()
            ns = self._epoch_ns + int(round(e.t * 1e9))
            msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 1_000_000_000)
            msg.header.frame_id = self.cfg["frame_id"]
            msg.point.z = float(e.eta)
            self.publish(self.pub, msg)
            self.counts["published"] += 1

    def _diagnostics(self):
        with self._lock:
            values, state = self._diagnostic_values()
        rate_range, rate_imu = self._rates
        if state == "ok" and rate_range > 0 and rate_imu > 0:
            level, message = Diagnostics.OK, "compensating"
        elif state in ("no_imu", "reset") or rate_imu == 0:
            level, message = Diagnostics.ERROR, f"no IMU ({state})"
        elif rate_range == 0:
            level, message = Diagnostics.WARN, "no range readings"
        else:
            level, message = Diagnostics.WARN, state
        self.diag.report("wave_sensor: heave compensation", level, message, values,
                         hardware_id=self._input_name())

    def _diagnostic_values(self) -> tuple[dict, str]:
        now = time.monotonic()
        t0, n_r0, n_i0 = self._rate_ref
        n_r, n_i = self.counts["range_msgs"], self.counts["imu_msgs"]
        if now - t0 > 0:
            self._rates = ((n_r - n_r0) / (now - t0), (n_i - n_i0) / (now - t0))
        self._rate_ref = (now, n_r, n_i)
        devices = self.cfg["input_mode"] != "topics"
        state = self.comp.state
        values = {
            "input": self._input_name(),
            "input_open": self._reader.is_open if devices and self._reader
            else self._range_sub is not None,
            "range_rate_hz": f"{self._rates[0]:.2f}", "imu_rate_hz": f"{self._rates[1]:.2f}",
            "range_readings": n_r, "imu_samples": n_i,
            "published": self.counts["published"],
            "withheld_warmup": self.counts["withheld_warmup"],
            "compensation_state": state, "resets": self.comp.resets,
            "warmup_s": f"{self.comp.warmup_s:.1f}",
            "mount_height_m": str(self.cfg["mount_height_m"]),
            "mount_x_m": str(self.cfg["mount_x_m"]),
            "highpass_corner_hz": str(self.cfg["highpass_corner_hz"]),
        }
        if devices:
            counts = self.lines.counts
            values["lines_ok"] = counts["ok"]
            values["lines_skipped"] = counts["skipped"]
            values.update({reason: counts.get(reason, 0) for reason in REASONS + STAMP_REASONS})
        else:
            values["out_of_range"] = self.counts["out_of_range"]
        values.update({k: v for k, v in sorted(self.comp.counts.items())
                       if k not in ("imu_samples", "range_samples", "elevations")})
        errors = [e for e in (self.last_error, self.lines.last_error if devices else "",
                              self.comp.last_error) if e]
        values["last_error"] = errors[0] if errors else ""
        return values, state


def main(args=None) -> int:
    return run_node(WaveSensorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
