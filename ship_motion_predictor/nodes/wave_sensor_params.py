"""The wave_sensor's parameters: the spec and the cross-checks (docs/nodes/wave_sensor.md)."""

from __future__ import annotations

import socket

from ..physics.transfer_function import forrestal
from .common import Param

MODES = ("topics", "udp", "serial")
FORMATS = ("nmea", "csv")
BAUDS = (1200, 2400, 4800, 9600, 19200, 38400, 57600, 115200, 230400, 460800, 921600)
INPUT_PARAMS = {"input_mode", "udp_host", "udp_port", "serial_port", "serial_baud"}
LINE_PARAMS = {"line_format", "min_range_m", "max_range_m", "csv_time_absolute"}
COMPENSATOR_PARAMS = {"highpass_corner_hz", "warmup_s", "max_imu_gap_s", "max_range_wait_s",
                      "mount_x_m"}
#: the probe of the built-in carrier (L/2 + 50 ft), where sea_simulator puts the mount
DEFAULT_MOUNT_X_M = round(forrestal().default_probe_x_m(), 6)

PARAMS = [
    Param("input_mode", "topics", "range input (the IMU always comes from wave_sensor/imu)",
          choices=MODES),
    Param("line_format", "nmea", "device line format in udp/serial modes", choices=FORMATS),
    Param("udp_host", "0.0.0.0", "udp mode: local IPv4 address to bind"),
    Param("udp_port", 10110, "udp mode: local port to bind", "", (1, 65535)),
    Param("serial_port", "/dev/ttyUSB0", "serial mode: device path (pyserial)"),
    Param("serial_baud", 4800, "serial mode: baud rate", "", (1200, 921600), choices=BAUDS),
    Param("csv_time_absolute", False, "csv lines: stamp with the CSV time (s since the epoch "
          "of the node clock) instead of the receive time"),
    Param("mount_height_m", 20.0, "height of the range sensor above the calm waterline at rest "
          "(level, when mount_x_m != 0)", "m", (0.0, 200.0)),
    Param("mount_x_m", DEFAULT_MOUNT_X_M, "x of the sensor mount from the CG (REP-103, forward +"
          "): the attitude gives the rigid-body heave and a cold start; 0 = the filter alone",
          "m", (-1000.0, 1000.0)),
    Param("min_range_m", 0.2, "readings below this range are out of range", "m", (0.0, 500.0)),
    Param("max_range_m", 60.0, "readings above this range are out of range", "m",
          (0.0, 500.0)),
    Param("highpass_corner_hz", 0.01, "corner of the drift-free heave filter (5 poles); lower = "
          "less wave-band phase error, longer warm-up", "Hz", (0.002, 0.05)),
    Param("warmup_s", -1.0, "output withheld this long after a filter (re)start; < 0 = "
          "automatic: 12 s with mount_x_m != 0, else the filter's 1 % settling time (~2 / corner)",
          "s", (-1.0, 7200.0)),
    Param("publish_unsettled", False, "publish readings during the warm-up too"),
    Param("max_imu_gap_s", 1.0, "IMU gap that resets the heave filter (shorter gaps are "
          "bridged)", "s", (0.01, 60.0)),
    Param("max_range_wait_s", 0.5, "how long a range waits for the IMU to cover its instant",
          "s", (0.01, 10.0)),
    Param("input_queue_depth", 50, "history depth of the best-effort wave_sensor/range and "
          "wave_sensor/imu subscriptions", "", (1, 10000), read_only=True),
    Param("frame_id", "wave_probe", "frame_id of /wave_height"),
    Param("diagnostics_period_s", 1.0, "period of /diagnostics", "s", (0.1, 60.0)),
]


def cross_check(cfg: dict, _changed: dict) -> str | None:
    if not cfg["min_range_m"] < cfg["max_range_m"]:
        return (f"need 0 <= min_range_m < max_range_m, got {cfg['min_range_m']} and "
                f"{cfg['max_range_m']}")
    if cfg["input_mode"] == "serial" and not cfg["serial_port"].strip():
        return "serial_port is empty"
    if cfg["input_mode"] == "udp":
        try:
            socket.inet_aton(cfg["udp_host"])
        except OSError:
            return f"udp_host {cfg['udp_host']!r} is not an IPv4 address"
    if not cfg["frame_id"].strip():
        return "frame_id is empty"
    return None
