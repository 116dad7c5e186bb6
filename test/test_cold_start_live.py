"""Cold start of the live graph: sea_simulator and wave_sensor started together with
their defaults at time scale 1 give the first /wave_height within 20 s, and the early samples
are accurate against the simulator's truth (/sim/wave_height_true); with the predictor started
at the same moment, the first /predicted_pitch comes within 45 s."""

import math
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from test_predictor_node import pitch_of, wait_until  # noqa: E402

from ship_motion_predictor.sensor.heave_compensation import COLD_START_S  # noqa: E402

BEST_EFFORT = QoSProfile(depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT)



def _ns(m) -> tuple[int, float]:
    return m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec, m.point.z


def test_default_mount_is_where_the_simulator_puts_it():
    import yaml
    from conftest import REPO

    from ship_motion_predictor.nodes.wave_sensor_params import DEFAULT_MOUNT_X_M
    from ship_motion_predictor.sim.simulator import SeaTrial

    assert DEFAULT_MOUNT_X_M == pytest.approx(SeaTrial().mount_x_m, abs=1e-6)
    config = yaml.safe_load((REPO / "config" / "wave_sensor.yaml").read_text())
    assert config["wave_sensor"]["ros__parameters"]["mount_x_m"] == DEFAULT_MOUNT_X_M


def test_first_wave_height_within_20_s_of_a_cold_start(start_node, probe):
    heights = probe.collect(PointStamped, "/wave_height", transform=_ns)
    truth = probe.collect(PointStamped, "/sim/wave_height_true", transform=_ns)
    diags = probe.diagnostics("wave_sensor")
    time.sleep(0.5)  # the probe's subscriptions exist before the nodes start
    t0 = time.monotonic()
    sim = start_node("sea_simulator")  # defaults: SS6, 20 kn, 10 Hz, time scale 1
    sensor = start_node("wave_sensor")  # defaults: lever arm 166.14 m, automatic warm-up
    wait_until(lambda: heights or sim.proc.poll() is not None
               or sensor.proc.poll() is not None, 30.0, "the first /wave_height")
    assert heights, sim.output() + sensor.output()
    first_s = heights[0][0] - t0
    print(f"first /wave_height {first_s:.1f} s after the start")
    assert first_s < 20.0, sim.output() + sensor.output()
    # the compensator started COLD_START_S of stamps before its first settled output
    start_ns = heights[0][1][0] - int(COLD_START_S * 1e9)
    end_ns = start_ns + int(30.0 * 1e9)
    wait_until(lambda: heights[-1][1][0] >= end_ns and truth and truth[-1][1][0] >= end_ns,
               40.0, "30 s of wave heights after the start")
    last = diags[-1][3] if diags else {}
    assert last.get("warmup_s") == f"{COLD_START_S:.1f}" and last["mount_x_m"] == "166.14", last
    true_at = dict(h[1] for h in truth)
    early = [(t, z) for _, (t, z) in heights if t <= end_ns]
    err = np.array([z - true_at[t] for t, z in early if t in true_at])
    # 30 - COLD_START_S s at 10 Hz, no loss to speak of
    assert len(err) > 0.95 * len(early) and len(early) >= 9.3 * (30.0 - COLD_START_S)
    rms = math.sqrt(float(np.mean(err ** 2)))
    wave_rms = float(np.std([z for _, (_, z) in truth]))
    print(f"rms error over the first {30 - COLD_START_S:.0f} s of output {rms:.3f} m "
          f"(rms wave {wave_rms:.2f} m)")
    # measured offline (test_cold_start): ~0.28 m at 12 s, 0.17 m at 20 s, 0.07 m at 45 s
    assert rms < 0.5
    for node in (sensor, sim):
        assert node.stop(signal.SIGINT) == 0, node.output()


def _pitch(m) -> tuple[int, float, float]:
    stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    return stamp, pitch_of(m), math.sqrt(max(m.pose.covariance[28], 0.0))


def _imu_pitch(m) -> tuple[int, float]:
    q = m.orientation
    stamp = m.header.stamp.sec * 1_000_000_000 + m.header.stamp.nanosec
    return stamp, math.asin(2.0 * (q.w * q.y - q.z * q.x))


#: the goal is 45 s; the margin is for a loaded 2-core machine (all three nodes start
#: at once and the predictor builds its kernel while the sensor warms up)
FIRST_PREDICTION_LIMIT_S = 45.0


def test_first_predicted_pitch_within_45_s_of_a_cold_start(start_node, probe):
    heights = probe.collect(PointStamped, "/wave_height", transform=_ns)
    preds = probe.collect(PoseWithCovarianceStamped, "/predicted_pitch", transform=_pitch)
    measured = probe.collect(Imu, "/ship/imu", qos=BEST_EFFORT, transform=_imu_pitch)
    time.sleep(0.5)  # the probe's subscriptions exist before the nodes start
    t0 = time.monotonic()
    nodes = [start_node("sea_simulator"), start_node("wave_sensor"), start_node("predictor")]

    def output():
        return "".join(n.output() for n in nodes)

    wait_until(lambda: preds or any(n.proc.poll() is not None for n in nodes), 60.0,
               "the first /predicted_pitch")
    assert preds and heights, output()
    first_wave_s, first_pred_s = heights[0][0] - t0, preds[0][0] - t0
    print(f"first /wave_height {first_wave_s:.1f} s, first /predicted_pitch {first_pred_s:.1f} s "
          "after the start")
    assert first_wave_s < 20.0, output()
    assert first_pred_s < FIRST_PREDICTION_LIMIT_S, output()
    # the first 30 s of predictions (stamped t + T, T = 6 s) against the measured pitch
    end_ns = preds[0][1][0] + 30_000_000_000
    wait_until(lambda: measured and measured[-1][1][0] >= end_ns, 50.0,
               "the measured pitch 30 s after the first prediction")
    pitch_at = dict(m[1] for m in measured)
    rows = [(p - pitch_at[t], s) for _, (t, p, s) in preds if t <= end_ns and t in pitch_at]
    assert len(rows) >= 250, (len(rows), output())  # 30 s at 10 Hz, little loss
    err, std = np.array(rows).T
    assert np.all(np.isfinite(std)) and np.all(std > 0)
    pitch_rms = float(np.std([m[1][1] for m in measured]))
    rms = math.sqrt(float(np.mean(err ** 2)))
    print(f"first 30 s of predictions: rms error {math.degrees(rms):.3f} deg, rms stated std "
          f"{math.degrees(math.sqrt(np.mean(std ** 2))):.3f} deg, rms pitch "
          f"{math.degrees(pitch_rms):.3f} deg, "
          f"{np.mean(np.abs(err) <= 2 * std):.2f} inside 2 sigma")
    assert rms < 0.8 * pitch_rms  # a forecast, not noise
    assert np.mean(np.abs(err) <= 2 * std) > 0.7  # the stated std is not overconfident
    for node in reversed(nodes):
        assert node.stop(signal.SIGINT) == 0, node.output()
