"""The wave_sensor node over real DDS: UDP, serial (pty) and topic inputs, diagnostics,
parameter rejection, SIGTERM/SIGINT exit codes.  The node runs as its own process started
through the installed lib/ship_motion_predictor/wave_sensor executable."""

import math
import os
import signal
import socket
import threading
import time

import numpy as np
import pytest
from conftest import set_parameters

TILT = math.radians(6.0)  # static bow-down pitch of the mount in these tests
COS = math.cos(TILT)
G = 9.80665
#: the harness's mount rests tilted and its mount_height_m is the height at that rest: no
#: lever arm (with one, the static tilt would move the mount by -x sin(tilt))
NO_LEVER = ["-p", "mount_x_m:=0.0"]


def nmea(body: str, bad: bool = False) -> str:
    c = 0
    for ch in body:
        c ^= ord(ch)
    return f"${body}*{c ^ (0x5A if bad else 0):02X}\r\n"


def free_udp_port() -> int:
    s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    s.bind(("127.0.0.1", 0))
    port = s.getsockname()[1]
    s.close()
    return port


class Harness:
    """A test-side rclpy node: publishes a static tilted IMU at 50 Hz, collects outputs."""

    def __init__(self, rclpy):
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import Imu, Range

        self.rclpy = rclpy
        self.node = rclpy.create_node("wave_sensor_test_harness")
        self.heights, self.diags = [], []
        self.lock = threading.RLock()
        self.imu_pub = self.node.create_publisher(Imu, "wave_sensor/imu", qos_profile_sensor_data)
        self.range_pub = self.node.create_publisher(Range, "wave_sensor/range",
                                                    qos_profile_sensor_data)
        self.node.create_subscription(
            PointStamped, "/wave_height", self._on_height,
            QoSProfile(depth=100, reliability=ReliabilityPolicy.RELIABLE))
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, 50)
        self.imu_on = True
        self.node.create_timer(0.02, self._publish_imu)
        self.Imu, self.Range = Imu, Range
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def now_ns(self) -> int:
        return self.node.get_clock().now().nanoseconds

    def _publish_imu(self):
        if not self.imu_on:
            return
        m = self.Imu()
        ns = self.now_ns()
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)
        m.header.frame_id = "wave_sensor_imu"
        m.orientation.y, m.orientation.w = math.sin(TILT / 2), math.cos(TILT / 2)
        # resting, tilted bow-down: body-frame specific force = R^T (0, 0, g)
        m.linear_acceleration.x = -math.sin(TILT) * G
        m.linear_acceleration.z = math.cos(TILT) * G
        self.imu_pub.publish(m)

    def _on_height(self, msg):
        with self.lock:
            self.heights.append((msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec,
                                 msg.point.z, msg.header.frame_id, self.now_ns()))

    def _on_diag(self, msg):
        for st in msg.status:
            if st.name.startswith("wave_sensor"):
                with self.lock:
                    level = st.level if isinstance(st.level, int) else ord(st.level)
                    self.diags.append(({kv.key: kv.value for kv in st.values}, level,
                                       st.message))

    def wait(self, predicate, timeout=10.0, what="condition"):
        end = time.monotonic() + timeout
        while time.monotonic() < end:
            with self.lock:
                if predicate(self):
                    return
            time.sleep(0.05)
        with self.lock:
            raise AssertionError(f"timed out waiting for {what}; last diagnostics "
                                 f"{self.diags[-1] if self.diags else None}, "
                                 f"{len(self.heights)} heights")

    def last_diag(self):
        with self.lock:
            return self.diags[-1][0]

    def wait_ready(self, node, input_prefix, timeout=15.0):
        """Until this node's diagnostics (its input name) say: compensating, input open."""
        self.wait(lambda h: h.diags and h.diags[-1][0].get("input", "").startswith(input_prefix)
                  and h.diags[-1][0].get("compensation_state") == "ok"
                  and h.diags[-1][0].get("input_open") == "True", timeout,
                  f"wave_sensor ready on {input_prefix} (compensation ok, input open)")

    def set_params(self, node_name, **values):
        return set_parameters(self.node, node_name, **values)

    def close(self):
        self.executor.shutdown()
        self.node.destroy_node()


@pytest.fixture(scope="module")
def harness(ros_env):
    import rclpy

    rclpy.init()
    h = Harness(rclpy)
    yield h
    h.close()
    rclpy.try_shutdown()


def heights_after(h, t0_ns):
    with h.lock:
        return [x for x in h.heights if x[3] >= t0_ns]


def test_udp_nmea_lines_params_and_sigterm(start_node, harness):
    h = harness
    port = free_udp_port()
    node = start_node("wave_sensor", "--ros-args", "-p", "input_mode:=udp",
                      "-p", "udp_host:=127.0.0.1", "-p", f"udp_port:={port}",
                      "-p", "line_format:=nmea", "-p", "mount_height_m:=18.0",
                      "-p", "warmup_s:=0.0", "-p", "max_range_m:=40.0",
                      "-p", "diagnostics_period_s:=0.25", *NO_LEVER)
    h.wait_ready(node, f"udp://127.0.0.1:{port}")
    good = [10.0, 11.25, 12.5 + 0.5, 9.0, 8.5]
    datagrams = [
        nmea("SDDBT,32.8,f,10.00,M,5.47,F"),
        nmea("IIDBT,36.9,f,11.25,M,6.15,F"),
        nmea("SDDPT,12.5,0.5,50"),
        nmea("SDDBT,32.8,f,10.00,M,5.47,F", bad=True),  # bad checksum
        "$SDDBT,32.8,f,10.00,M,5.47,F\r\n",  # missing checksum
        "hello, wave sensor\r\n",  # malformed
        nmea("SDDBT,150,f,45.7,M,25,F"),  # out of range (> max_range_m 40)
        nmea("GPGGA,123519,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,"),
        # one datagram with three lines, one of them malformed, no final terminator
        nmea("SDDPT,9.0,0.0") + nmea("SDDBT,1,f,,M") + nmea("SDDPT,8.5,0.0").strip(),
    ]
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    t_send = h.now_ns()
    for d in datagrams:
        tx.sendto(d.encode(), ("127.0.0.1", port))
        time.sleep(0.03)
    h.wait(lambda h: len(heights_after(h, t_send)) >= len(good), 10, "5 wave heights")
    got = heights_after(h, t_send)
    assert len(got) == len(good)
    np.testing.assert_allclose([z for _, z, _, _ in got], [18.0 - r * COS for r in good],
                               atol=1e-6)
    assert all(f == "wave_probe" for _, _, f, _ in got)
    # stamped at receipt: after the send started, before it was received by the test
    assert all(t_send <= s <= r for s, _, _, r in got)

    h.wait(lambda h: h.diags[-1][0].get("lines_ok") == str(len(good)), 5, "diagnostic counts")
    d = h.last_diag()
    assert (d["bad_checksum"], d["missing_checksum"], d["malformed"], d["out_of_range"],
            d["unsupported_sentence"]) == ("1", "1", "2", "1", "1")
    assert d["compensation_state"] == "ok" and float(d["imu_rate_hz"]) > 20
    assert d["published"] == str(len(good))
    assert d["last_error"].startswith("malformed")  # the latest rejection: the short DBT

    # invalid values rejected with a reason; nothing changes
    r = h.set_params("wave_sensor", mount_height_m=-1.0)[0]
    assert not r.successful and "mount_height_m" in r.reason and "range" in r.reason
    r = h.set_params("wave_sensor", input_mode="carrier_pigeon")[0]
    assert not r.successful and "input_mode" in r.reason and "carrier_pigeon" in r.reason
    r = h.set_params("wave_sensor", min_range_m=45.0)[0]
    assert not r.successful and "min_range_m < max_range_m" in r.reason
    r = h.set_params("wave_sensor", serial_baud=1234)[0]
    assert not r.successful and "serial_baud" in r.reason
    r = h.set_params("wave_sensor", mount_height_m="high")[0]
    assert not r.successful
    # a valid live change takes effect on the next reading
    r = h.set_params("wave_sensor", mount_height_m=21.0, min_range_m=0.2)
    assert all(x.successful for x in r)
    t1 = h.now_ns()
    tx.sendto(nmea("SDDBT,32.8,f,10.00,M,5.47,F").encode(), ("127.0.0.1", port))
    h.wait(lambda h: heights_after(h, t1), 5, "height after the parameter change")
    assert heights_after(h, t1)[0][1] == pytest.approx(21.0 - 10.0 * COS, abs=1e-6)
    tx.close()
    assert node.stop(signal.SIGTERM) == 0, node.output()


def test_serial_csv_lines_absolute_time_and_sigint(start_node, harness):
    h = harness
    master, slave = os.openpty()
    try:
        name = os.ttyname(slave)
        node = start_node("wave_sensor", "--ros-args", "-p", "input_mode:=serial",
                          "-p", f"serial_port:={name}", "-p", "serial_baud:=9600",
                          "-p", "line_format:=csv", "-p", "mount_height_m:=15.0",
                          "-p", "warmup_s:=0.0", "-p", "max_range_m:=30.0",
                          "-p", "diagnostics_period_s:=0.25", *NO_LEVER)
        h.wait_ready(node, f"serial:{name}")
        t_send = h.now_ns()
        chunks = [b"time,range\r\n", b"# range finder v1.2\n", b"1.0,10.0\r\n",
                  b"2.0,abc\r\n", b"3.0\n", b"4.0,99.0\n", b"5.0,12", b".5\r\n",  # split read
                  b"\xff\xfe,1\n", b"6.0,7.75\n"]
        for c in chunks:
            os.write(master, c)
            time.sleep(0.03)
        good = [10.0, 12.5, 7.75]
        h.wait(lambda h: len(heights_after(h, t_send)) >= len(good), 10, "3 wave heights")
        got = heights_after(h, t_send)
        assert len(got) == len(good)
        np.testing.assert_allclose([z for _, z, _, _ in got], [15.0 - r * COS for r in good],
                                   atol=1e-6)
        assert all(t_send <= s <= r for s, _, _, r in got)
        h.wait(lambda h: h.diags[-1][0].get("lines_ok") == "3", 5, "diagnostic counts")
        d = h.last_diag()
        assert (d["malformed"], d["out_of_range"], d["not_ascii"], d["lines_skipped"]) == \
            ("2", "1", "1", "2")

        # CSV time as the stamp (absolute): the output is stamped exactly with it
        assert all(x.successful for x in h.set_params("wave_sensor", csv_time_absolute=True))
        t_csv = h.now_ns() - 300_000_000  # 0.3 s ago: inside the IMU history
        t1 = h.now_ns()
        os.write(master, f"{t_csv / 1e9:.6f},11.0\n".encode())
        h.wait(lambda h: heights_after(h, t1), 5, "height stamped with the CSV time")
        s, z, _, _ = heights_after(h, t1)[0]
        assert abs(s - t_csv) < 2_000 and z == pytest.approx(15.0 - 11.0 * COS, abs=1e-6)
        assert node.stop(signal.SIGINT) == 0, node.output()
    finally:
        os.close(master)
        os.close(slave)


def test_topic_input_stamps_values_imu_loss(start_node, harness):
    h = harness
    node = start_node("wave_sensor", "--ros-args", "-p", "mount_height_m:=19.0",
                      "-p", "warmup_s:=2.0", "-p", "diagnostics_period_s:=0.25", *NO_LEVER)
    h.wait_ready(node, "topics")
    # "ok" turns on the IMU's clock; the first range is stamped 0.1 s old, so it needs the
    # warm-up over 0.1 s earlier: two more diagnostics periods (0.5 s) make sure of it
    n_diags = len(h.diags)
    h.wait(lambda h: len(h.diags) >= n_diags + 2, 5, "two more diagnostics")
    from sensor_msgs.msg import Range

    sent = []
    t0 = h.now_ns()
    for _k, r in enumerate([10.0, 12.0, float("nan"), 55.0, 70.0, 14.0]):
        m = Range()
        ns = h.now_ns() - 100_000_000  # 0.1 s old: between IMU samples
        m.header.stamp.sec, m.header.stamp.nanosec = divmod(ns, 10**9)
        m.header.frame_id = "wave_sensor"
        m.radiation_type, m.min_range, m.max_range, m.range = Range.ULTRASOUND, 0.3, 60.0, r
        h.range_pub.publish(m)
        sent.append((ns, r))
        time.sleep(0.05)
    good = [(ns, r) for ns, r in sent if math.isfinite(r) and r <= 60.0]
    h.wait(lambda h: len(heights_after(h, t0)) >= len(good), 10, "4 wave heights")
    got = heights_after(h, t0)
    assert [s for s, _, _, _ in got] == [ns for ns, _ in good]  # stamp = the range's instant
    np.testing.assert_allclose([z for _, z, _, _ in got], [19.0 - r * COS for _, r in good],
                               atol=1e-6)
    # 55 m is inside both limits (60 m), 70 m is out of range, NaN is not finite
    h.wait(lambda h: h.diags[-1][0].get("out_of_range") == "1"
           and h.diags[-1][0].get("range_not_finite") == "1"
           and h.diags[-1][0].get("published") == "4", 5, "topic diagnostics")

    # IMU loss: the node reports it and recovers with a warm-up once the IMU is back
    h.imu_on = False
    h.wait(lambda h: h.diags[-1][1] == 2 and "no IMU" in h.diags[-1][2], 5, "ERROR on IMU loss")
    time.sleep(2.0)  # a gap well beyond max_imu_gap_s (1 s)
    h.imu_on = True
    h.wait(lambda h: h.diags[-1][0]["compensation_state"] == "warming_up", 5, "warm-up")
    h.wait(lambda h: h.diags[-1][0]["compensation_state"] == "ok", 6, "recovered")
    assert int(h.last_diag()["resets"]) >= 1 and h.last_diag()["reset_imu_gap"] == "1"
    assert node.stop(signal.SIGINT) == 0, node.output()


@pytest.mark.parametrize("args,reason", [
    (["-p", "input_mode:=carrier_pigeon"], "input_mode 'carrier_pigeon' is not one of"),
    (["-p", "mount_height_m:=-2.0"], "mount_height_m out of range"),
    (["-p", "line_format:=json"], "line_format 'json'"),
])
def test_invalid_startup_configuration_exits_with_reason(start_node, args, reason):
    node = start_node("wave_sensor", "--ros-args", *args)
    assert node.proc.wait(20) == 2
    assert reason in node.output()
