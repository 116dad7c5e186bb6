"""``lso_display``: a live LSO display in the browser (stoplight, countdown, deck-motion charts).

``ros2 run ship_motion_predictor lso_display --ros-args --params-file config/lso_display.yaml``
then open the URL it prints (default http://127.0.0.1:8765/).

Inputs (the deck topic contract, docs/interfaces.md):
    ``/deck_motion_trajectory`` trajectory_msgs/msg/JointTrajectory, reliable depth 10:
        header.stamp = data instant t; joint_names include ``pitch`` (rad, bow-down +) and
        ``ramp_z`` (m, up); points[h].time_from_start = h dt, positions = values,
        effort = 1-sigma std.
    ``/landing_window`` diagnostic_msgs/msg/DiagnosticArray, reliable depth 10: the status
        named ``landing_window`` (level OK / WARN / ERROR = green / amber / red; key values
        state, reason, time_to_window_s, window_length_s, time_to_exceedance_s,
        trust_horizon_s, k_sigma, stamp_s; optional probability, probability_required).
        The forecast is drawn only up to the trust horizon; the probability ("P 0.93") is
        shown beside the countdown when it is a number in [0, 1].
    ``/diagnostics`` diagnostic_msgs/msg/DiagnosticArray, reliable depth 10: the predictor's
        status ``<name>: prediction``; its ``radar_*`` values (method radar) make the radar
        line (scan age, coverage, gain, look-ahead active; stale beyond
        ``radar_stale_after_s``), "no radar" without them.
    ``/ship/imu`` sensor_msgs/msg/Imu, best effort: measured pitch asin(2(w y - z x)).
    ``heave_topic`` (optional, e.g. ``/sim/heave`` in simulation) geometry_msgs/PointStamped
        point.z: measured heave, so the measured ramp motion is z - x theta rather than its
        pitch part -x theta.

The page (served by :mod:`ship_motion_predictor.display.server`, frames from
:class:`ship_motion_predictor.display.state.DisplayState`) is pushed ``update_rate_hz`` frames
per second over a WebSocket.  It fails closed: a landing-window or trajectory input older than
``stale_after_s`` (wall clock) shows NO-GO / STALE, and so does the page when frames stop.
``/diagnostics`` every ``diagnostics_period_s`` (1 s): status ``lso_display: server`` (url,
clients, frames sent, input ages).  Parameters are read-only (fixed at start-up).  Exit code 0
on SIGINT/SIGTERM, 2 for an invalid configuration or a port that cannot be bound.
"""

from __future__ import annotations

import math
import time

from diagnostic_msgs.msg import DiagnosticArray
from geometry_msgs.msg import PointStamped
from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
from sensor_msgs.msg import Imu
from trajectory_msgs.msg import JointTrajectory

from ..deck.deck_points import RAMP
from ..deck.landing_window import DEFAULT_LIMITS
from ..display.radar import DEFAULT_RADAR_STALE_AFTER_S
from ..display.state import DisplayConfig, DisplayState
from ..physics.rotations import pitch_from_quaternion
from .common import ConfigError, Diagnostics, NodeBase, Param, declare, run_node
from .deck_messages import TRAJECTORY_TOPIC, WINDOW_TOPIC, seconds, trajectory_arrays, window_status

NODE_NAME = "lso_display"
_LIM = {lim.name: lim for lim in DEFAULT_LIMITS}

PARAMS = [
    Param("port", 8765, "TCP port of the web page (0 = any free port, printed)", "",
          (0, 65535), read_only=True),
    Param("bind_address", "127.0.0.1", "address to serve on (127.0.0.1 = this machine only)",
          read_only=True),
    Param("update_rate_hz", 10.0, "frames pushed to the page per second", "Hz", (1.0, 60.0),
          read_only=True),
    Param("history_s", 60.0, "measured history shown left of now", "s", (5.0, 600.0),
          read_only=True),
    Param("forecast_s", 12.0, "forecast shown right of now (drawn only up to the trust "
          "horizon)", "s", (1.0, 60.0), read_only=True),
    Param("prediction_lag_s", 6.0, "draw the prediction made this long ago over the measured "
          "motion", "s", (0.0, 60.0), read_only=True),
    Param("stale_after_s", 1.0, "an input older than this (wall clock) shows NO-GO / STALE",
          "s", (0.1, 60.0), read_only=True),
    Param("band_k", 2.0, "forecast band +- k sigma", "", (0.0, 10.0), read_only=True),
    Param("ramp_x_m", RAMP.x_m, "ramp x from the CG (+ forward) for the measured ramp motion; "
          "as the predictor's", "m", (-1000.0, 1000.0), read_only=True),
    Param("pitch_limit_deg", round(math.degrees(_LIM["pitch"].upper), 9), "pitch limit "
          "drawn (+-); as the landing-window logic's", "deg", (0.01, 90.0), read_only=True),
    Param("ramp_z_limit_m", _LIM["ramp_z"].upper, "ramp displacement limit drawn (+-); as the "
          "landing-window logic's", "m", (0.01, 100.0), read_only=True),
    Param("heave_topic", "", "optional measured heave (PointStamped point.z, e.g. /sim/heave); "
          "empty = the measured ramp is the pitch part -x theta", read_only=True),
    Param("radar_stale_after_s", DEFAULT_RADAR_STALE_AFTER_S, "the radar line is stale (red) "
          "when the newest scan used is older than this (3 rotations of 2.5 s)", "s",
          (0.1, 600.0), read_only=True),
    Param("diagnostics_period_s", 1.0, "period of /diagnostics (wall clock)", "s", (0.1, 60.0),
          read_only=True),
]


class LsoDisplayNode(NodeBase):
    def __init__(self):
        super().__init__(NODE_NAME)
        p = self.p = declare(self, PARAMS)
        self.state = DisplayState(DisplayConfig(
            history_s=p["history_s"], forecast_s=p["forecast_s"],
            prediction_lag_s=p["prediction_lag_s"], stale_after_s=p["stale_after_s"],
            band_k=p["band_k"], ramp_x_m=p["ramp_x_m"],
            pitch_limit_deg=(-p["pitch_limit_deg"], p["pitch_limit_deg"]),
            ramp_z_limit_m=(-p["ramp_z_limit_m"], p["ramp_z_limit_m"]),
            radar_stale_after_s=p["radar_stale_after_s"]))
        from ..display.server import DisplayServer  # aiohttp: only where it is needed

        self.server = DisplayServer(self.state.snapshot, p["bind_address"], p["port"],
                                    p["update_rate_hz"], log=self.get_logger().warning)
        try:
            self.url = self.server.start()
        except OSError as exc:
            raise ConfigError(f"cannot serve on {p['bind_address']}:{p['port']}: {exc}") from None
        reliable = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        self.create_subscription(JointTrajectory, TRAJECTORY_TOPIC, self._on_trajectory, reliable)
        self.create_subscription(DiagnosticArray, WINDOW_TOPIC, self._on_window, reliable)
        self.create_subscription(DiagnosticArray, "/diagnostics", self._on_diagnostics, reliable)
        self.create_subscription(Imu, "/ship/imu", self._on_imu, qos_profile_sensor_data)
        if p["heave_topic"]:
            self.create_subscription(PointStamped, p["heave_topic"], self._on_heave, reliable)
        self.rejected = 0
        self.last_error = ""
        self.diag = Diagnostics(self, hardware_id=NODE_NAME)
        self.create_timer(p["diagnostics_period_s"], self._diagnostics)
        self.get_logger().info(f"LSO display at {self.url}")
        print(f"LSO display: {self.url}", flush=True)

    def _on_trajectory(self, msg: JointTrajectory) -> None:
        try:
            stamp, h, names, pos, eff = trajectory_arrays(msg)
        except ValueError as exc:
            self.rejected += 1
            self.last_error = f"{TRAJECTORY_TOPIC}: {exc}"
            return
        self.state.on_trajectory(stamp, h, names, pos, eff, time.monotonic())

    def _on_window(self, msg: DiagnosticArray) -> None:
        status = window_status(msg)
        if status is not None:
            self.state.on_window(*status, wall_s=time.monotonic())

    def _on_diagnostics(self, msg: DiagnosticArray) -> None:
        self.state.on_diagnostics([(st.name, {kv.key: kv.value for kv in st.values})
                                   for st in msg.status], time.monotonic())

    def _on_imu(self, msg: Imu) -> None:
        q = msg.orientation
        self.state.on_pitch(seconds(msg.header.stamp), pitch_from_quaternion(q.x, q.y, q.z, q.w),
                            time.monotonic())

    def _on_heave(self, msg: PointStamped) -> None:
        self.state.on_heave(seconds(msg.header.stamp), float(msg.point.z))

    def _diagnostics(self) -> None:
        ages = self.state.ages(time.monotonic())
        stale = [k for k in ("window", "trajectory") if ages[k] is None
                 or ages[k] > self.p["stale_after_s"]]
        level = Diagnostics.WARN if stale or self.server.last_error else Diagnostics.OK
        text = (f"serving {self.url}" + (f"; stale: {', '.join(stale)}" if stale else ""))
        values = {"url": self.url, "clients": self.server.clients,
                  "frames_sent": self.server.frames_sent, "rejected": self.rejected,
                  "last_error": self.last_error or self.server.last_error}
        values.update({f"{k}_age_s": (math.nan if v is None else float(v))
                       for k, v in ages.items()})
        self.diag.report(f"{self.get_name()}: server", level, text, values)

    def close(self) -> None:
        self.server.stop()


def main(args=None) -> int:
    return run_node(LsoDisplayNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
