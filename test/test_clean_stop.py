"""A clean stop every time: each node, started as ``ros2 run`` starts it, under load,
stopped by SIGINT, SIGTERM and SIGINT to the process group (Ctrl-C under ``ros2 run``: the
``ros2`` parent and the node both get it), exits 0 with no traceback.

``SMP_STOP_REPEATS`` (default 3) stops per node and input mode; 50 for a long check.
"""

import math
import os
import random
import signal
import socket
import subprocess
import sys
import threading
import time
import tty

import pytest
from conftest import executable

rclpy = pytest.importorskip("rclpy")

from nmea_range_source import dbt as nmea_dbt  # noqa: E402
from test_predictor_node import RosProbe  # noqa: E402
from test_wave_sensor_node import free_udp_port  # noqa: E402

REPEATS = int(os.environ.get("SMP_STOP_REPEATS", "3"))
KINDS = ("SIGINT", "SIGTERM", "SIGINT to the group")
T0 = 1_767_225_600.0
#: ``ros2 run``'s own loop (ros2run.api.run_executable): keep waiting through KeyboardInterrupt
ROS2_RUN = ("import subprocess, sys\n"
            "p = subprocess.Popen(sys.argv[1:])\n"
            "while p.returncode is None:\n"
            "    try:\n        p.communicate()\n"
            "    except KeyboardInterrupt:\n        pass\n"
            "sys.exit(p.returncode)\n")


@pytest.fixture(scope="module")
def ros(ros_env):
    r = RosProbe("clean_stop_probe")
    yield r
    r.close()


class Load:
    """Publishes one configuration's input from a thread (rates in messages per second) and
    counts the node's output (``seen``)."""

    def __init__(self, ros, jobs, watch):
        self.ros, self.jobs, self.seen = ros, jobs, 0
        self._subs = [ros.node.create_subscription(cls, topic, self._count(accept), qos)
                      for topic, cls, qos, accept in watch]
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _count(self, accept):
        def cb(msg):
            if accept is None or accept(msg):
                self.seen += 1
        return cb

    def _run(self):
        t0 = time.monotonic()
        sent = [0] * len(self.jobs)
        while not self._stop.is_set():
            now = time.monotonic() - t0
            for i, (rate, send) in enumerate(self.jobs):
                due = int(now * rate)
                sent[i] = max(sent[i], due - int(0.1 * rate))  # a stalled test drops, not bursts
                while sent[i] < due:
                    send(sent[i])
                    sent[i] += 1
            time.sleep(0.0005)

    def close(self):
        self._stop.set()
        self._thread.join(5.0)
        for sub in self._subs:
            self.ros.node.destroy_subscription(sub)


def _imu_job(ros, topic, rate, stamp=None, pitch=0.1):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    pub = ros.node.create_publisher(Imu, topic, qos_profile_sensor_data)
    msg = Imu()
    msg.orientation.y, msg.orientation.w = math.sin(pitch / 2), math.cos(pitch / 2)
    msg.linear_acceleration.x, msg.linear_acceleration.z = -math.sin(pitch) * 9.81, \
        math.cos(pitch) * 9.81

    def send(k):
        ns = int(stamp(k) * 1e9) if stamp else ros.node.get_clock().now().nanoseconds
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        pub.publish(msg)
    return rate, send


def _wave_job(ros, rate):
    from geometry_msgs.msg import PointStamped

    pub = ros.node.create_publisher(PointStamped, "/wave_height", 50)
    msg = PointStamped()

    def send(k):
        t = T0 + 0.1 * k  # 10 Hz stamps sent at ``rate``: trial time runs rate/10 x wall
        us = int(round(t * 1e6))
        msg.header.stamp.sec, rest = divmod(us, 10**6)
        msg.header.stamp.nanosec = rest * 1000
        msg.point.z = 2.0 * math.sin(0.6 * 0.1 * k) + 0.5 * math.sin(1.3 * 0.1 * k)
        pub.publish(msg)
    return rate, send


def _range_job(ros, rate):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Range

    pub = ros.node.create_publisher(Range, "wave_sensor/range", qos_profile_sensor_data)
    msg = Range(min_range=0.2, max_range=60.0)

    def send(k):
        ns = ros.node.get_clock().now().nanoseconds - 50_000_000
        msg.header.stamp.sec, msg.header.stamp.nanosec = divmod(ns, 10**9)
        msg.range = 15.0 + math.sin(0.05 * k)
        pub.publish(msg)
    return rate, send


def _uint_job(ros, rate):
    from std_msgs.msg import UInt64

    pub = ros.node.create_publisher(UInt64, "/load", 100)
    return rate, lambda k: pub.publish(UInt64(data=k))


def _deck_job(ros, rate):
    """The deck contract (/deck_motion_trajectory + /landing_window) at ``rate``."""
    import numpy as np
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from trajectory_msgs.msg import JointTrajectory

    from ship_motion_predictor.deck.deck_points import JOINT_NAMES, DeckTrajectory
    from ship_motion_predictor.deck.landing_window import LandingWindow
    from ship_motion_predictor.nodes.deck_messages import trajectory_message, window_message

    rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
    pub_traj = ros.node.create_publisher(JointTrajectory, "/deck_motion_trajectory", rel)
    pub_window = ros.node.create_publisher(DiagnosticArray, "/landing_window", rel)
    h = np.arange(121) * 0.1
    traj = DeckTrajectory(h, JOINT_NAMES, np.zeros((h.size, 6)), np.full((h.size, 6), 0.01))
    call = LandingWindow("green", "within limits", 0.0, 6.0, 6.0, 9.0, 2.0)

    def send(k):
        t = T0 + 0.1 * k
        pub_traj.publish(trajectory_message(traj, t))
        pub_window.publish(window_message(call, t))
    return rate, send


READY = {"sea_simulator": "trial: ", "wave_sensor": "wave_sensor: input", "predictor": "tau_e",
         "recorder": "recording to", "player": "playing /", "lso_display": "LSO display at"}


class Config:
    """One node in one input mode: its arguments and load."""

    def __init__(self, name, ros, tmp):
        self.name, self.ros, self.tmp = name, ros, tmp
        self.exe = name.split("-")[0]
        self.ready = READY[self.exe]  # what the node logs once it is built
        self.cleanup = []

    def start_load(self) -> tuple[list, Load]:
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped
        from rclpy.qos import qos_profile_sensor_data
        from sensor_msgs.msg import Imu, Range

        ros, name = self.ros, self.name
        wave_out = [("/wave_height", PointStamped, 100, None)]
        sensor_args = ["-p", "warmup_s:=0.0", "-p", "publish_unsettled:=true"]
        if name == "sea_simulator":
            return (["-p", "rate_hz:=200.0", "-p", "time_scale:=2.0",
                     "-p", "publish_wave_height:=true"],
                    Load(ros, [], [("/wave_sensor/range", Range, qos_profile_sensor_data,
                                    None)]))
        if name == "wave_sensor-topics":
            return (sensor_args, Load(ros, [_imu_job(ros, "wave_sensor/imu", 1000),
                                            _range_job(ros, 100)], wave_out))
        if name == "wave_sensor-udp":
            port = free_udp_port()
            tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
            self.cleanup.append(tx.close)
            send = (500, lambda k: tx.sendto(nmea_dbt(15.0 + math.sin(0.05 * k)),
                                             ("127.0.0.1", port)))
            return (sensor_args + ["-p", "input_mode:=udp", "-p", "udp_host:=127.0.0.1",
                                   "-p", f"udp_port:={port}"],
                    Load(ros, [_imu_job(ros, "wave_sensor/imu", 500), send], wave_out))
        if name == "wave_sensor-serial":
            master, slave = os.openpty()
            tty.setraw(slave)
            os.set_blocking(master, False)
            self.cleanup += [lambda: os.close(master), lambda: os.close(slave)]

            def write(k):
                try:
                    os.write(master, nmea_dbt(15.0 + math.sin(0.05 * k)))
                except BlockingIOError:
                    pass  # nobody reading between two runs
            return (sensor_args + ["-p", "input_mode:=serial",
                                   "-p", f"serial_port:={os.ttyname(slave)}",
                                   "-p", "serial_baud:=115200"],
                    Load(ros, [_imu_job(ros, "wave_sensor/imu", 500), (500, write)],
                         wave_out))
        if name == "predictor":
            return (["-p", "diagnostics_period_s:=0.2"],
                    Load(ros, [_wave_job(ros, 200),
                               _imu_job(ros, "/ship/imu", 200, lambda k: T0 + 0.1 * k)],
                         [("/predicted_pitch", PoseWithCovarianceStamped, 100, None)]))
        if name == "recorder":
            def recording(msg):
                return any(s.name.startswith("recorder") and any(
                    kv.key == "messages_received" and kv.value != "0" for kv in s.values)
                    for s in msg.status)
            return (["-p", f"output_dir:={self.tmp}", "-p", "diagnostics_period_s:=0.2",
                     "-p", "discovery_period_s:=0.2", "-p", "fsync:=false"],
                    Load(ros, [_uint_job(ros, 1000)],
                         [("/diagnostics", DiagnosticArray, 50, recording)]))
        if name == "lso_display":
            def serving(msg):
                return any(st.name.startswith("lso_display") for st in msg.status)
            return (["-p", "port:=0", "-p", "diagnostics_period_s:=0.2"],
                    Load(ros, [_imu_job(ros, "/ship/imu", 500), _deck_job(ros, 10)],
                         [("/diagnostics", DiagnosticArray, 50, serving)]))
        if name == "player":
            bag = self.tmp / "trial.mcap"
            from ship_motion_predictor.app.cli import main as cli

            assert cli(["simulate", "--out", str(bag), "--duration-s", "60",
                        "--rate-hz", "100"]) == 0
            return (["-p", f"bag_file:={bag}", "-p", "loop:=true"],
                    Load(ros, [], [("/ship/imu", Imu, qos_profile_sensor_data, None)]))
        raise ValueError(name)


def _stop_once(cfg, args, load, kind, env, log_path, rng, again_s=None,
               again_n=1000) -> str | None:
    """Start, wait for output under load, signal; None if clean, else what went wrong.
    ``again_s``: send the same signal again every ``again_s``, at most ``again_n`` times,
    until the node has exited (Ctrl-C pressed again while it stops)."""
    cmd = [str(executable(cfg.exe)), "--ros-args", *args]
    if kind == "SIGINT to the group":
        cmd = [sys.executable, "-c", ROS2_RUN, *cmd]
    with open(log_path, "w") as log:
        proc = subprocess.Popen(cmd, env=env, stdout=log, stderr=subprocess.STDOUT,
                                start_new_session=True)
        try:
            seen0, end = load.seen, time.monotonic() + 60.0
            while proc.poll() is None and time.monotonic() < end and not (
                    cfg.ready in log_path.read_text() and load.seen >= seen0 + 5):
                time.sleep(0.02)
            if cfg.exe == "predictor" and rng.random() < 0.5:  # stop during a rebuild too
                _set_horizon_async(cfg.ros, 5.0 + rng.random())
            time.sleep(rng.uniform(0.0, 0.5))
            if proc.poll() is not None:
                return f"exited {proc.returncode} before the signal"
            if load.seen < seen0 + 5 or cfg.ready not in log_path.read_text():
                return "not up with output under load within 60 s"
            if kind == "SIGINT":
                send = lambda: proc.send_signal(signal.SIGINT)  # noqa: E731
            elif kind == "SIGTERM":
                send = lambda: proc.send_signal(signal.SIGTERM)  # noqa: E731
            else:
                send = lambda: os.killpg(proc.pid, signal.SIGINT)  # noqa: E731
            send()
            end = time.monotonic() + 20.0
            while again_s is not None and again_n > 0 and proc.poll() is None \
                    and time.monotonic() < end:
                time.sleep(again_s)
                again_n -= 1
                try:
                    send()
                except ProcessLookupError:  # exited in between
                    break
            try:
                code = proc.wait(max(0.1, end - time.monotonic()))
            except subprocess.TimeoutExpired:
                return "still running 20 s after the signal"
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
                proc.wait()
    out = log_path.read_text()
    if code != 0:
        return f"exit code {code}"
    if "Traceback" in out:
        return "traceback in the output"
    return None


def _set_horizon_async(ros, horizon):
    from rcl_interfaces.msg import Parameter, ParameterType, ParameterValue
    from rcl_interfaces.srv import SetParameters

    cli = ros.node.create_client(SetParameters, "/predictor/set_parameters")
    if cli.wait_for_service(timeout_sec=2.0):
        value = ParameterValue(type=ParameterType.PARAMETER_DOUBLE, double_value=horizon)
        cli.call_async(SetParameters.Request(parameters=[Parameter(name="horizon_s",
                                                                   value=value)]))


CONFIGS = ["sea_simulator", "wave_sensor-udp", "wave_sensor-topics", "wave_sensor-serial",
           "predictor", "recorder", "player", "lso_display"]


def _stops(config, ros, ros_env, tmp_path, seed, runs) -> list[str]:
    """Start ``config`` under load, stop it once per (label, kind, stop options) of ``runs``;
    the failures, each with the end of its log."""
    cfg = Config(config, ros, tmp_path)
    args, load = cfg.start_load()
    rng = random.Random(seed)
    failures = []
    try:
        for label, kind, options in runs:
            log_path = tmp_path / f"{config}-{label}.log"
            why = _stop_once(cfg, args, load, kind, ros_env, log_path, rng, **options)
            if why:
                failures.append(f"{label} ({kind}): {why}\n{log_path.read_text()[-3000:]}")
    finally:
        load.close()
        for f in cfg.cleanup:
            f()
    return failures


@pytest.mark.parametrize("config", CONFIGS)
def test_clean_stop_under_load(config, ros, ros_env, tmp_path):
    failures = _stops(config, ros, ros_env, tmp_path, f"{config}-{REPEATS}",
                      [(f"stop {i}", KINDS[i % len(KINDS)], {}) for i in range(REPEATS)])
    print(f"\n{config}: {REPEATS - len(failures)} of {REPEATS} stops clean")
    assert not failures, f"{len(failures)} of {REPEATS} stops failed:\n" + "\n".join(failures)


@pytest.mark.parametrize("config", CONFIGS)
def test_signals_again_while_stopping_are_ignored(config, ros, ros_env, tmp_path):
    """Ctrl-C pressed again (and again) while the node stops -- during ``close()`` or the
    interpreter's exit, where Python restores the default handlers: still exit 0 (not -2),
    no traceback.  The signal is repeated every 10-60 ms until the node has exited (three
    times to the group: ``ros2 run``'s own loop, copied in ROS2_RUN, can itself die of a
    KeyboardInterrupt landing between its ``try`` blocks)."""
    runs = [(f"again {i}", kind, {"again_s": 0.01 + 0.025 * i,
                                   "again_n": 3 if "group" in kind else 1000})
            for i, kind in enumerate(("SIGINT", "SIGINT to the group", "SIGTERM"))]
    failures = _stops(config, ros, ros_env, tmp_path, f"again-{config}", runs)
    assert not failures, "\n".join(failures)


def _catches(pid: int, sig: int) -> bool:
    try:
        with open(f"/proc/{pid}/status") as f:
            mask = next(int(line.split()[1], 16) for line in f if line.startswith("SigCgt:"))
    except (OSError, StopIteration):
        return False
    return bool(mask >> (sig - 1) & 1)


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM])
def test_stop_while_still_importing(ros_env, tmp_path, sig):
    """A signal before the node exists (Python still importing): exit 0 at once, no
    traceback.  Sent as soon as the process catches SIGTERM (Python alone does not)."""
    log_path = tmp_path / "early.log"
    with open(log_path, "w") as log:
        proc = subprocess.Popen([str(executable("predictor"))], env=ros_env, stdout=log,
                                stderr=subprocess.STDOUT, start_new_session=True)
        end = time.monotonic() + 20.0
        while not _catches(proc.pid, signal.SIGTERM) and proc.poll() is None \
                and time.monotonic() < end:
            time.sleep(0.001)
        proc.send_signal(sig)
        try:
            code = proc.wait(20.0)
        finally:
            if proc.poll() is None:
                os.killpg(proc.pid, signal.SIGKILL)
    out = log_path.read_text()
    assert code == 0 and "Traceback" not in out, out
    assert "tau_e" not in out, out  # it stopped before the node was built
