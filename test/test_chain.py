"""The live chain on sim time, as separate processes over real DDS.

1. sea_simulator -> wave_sensor (heave compensation) -> predictor, all on use_sim_time with the
   simulator's /clock at 8x real time;
2. sea_simulator (publish_wave_height) -> predictor, the chain without the driver.

Checks: predictions arrive at the grid rate (10 per trial second, consecutive data instants);
every predicted_pitch equals the offline streaming engine (``evaluation.stream_predictions``)
run on the /wave_height samples this test received (abs 1e-9 rad, std rel 1e-9: same
samples, same engine, same numbers); and the chain's predictions agree with the offline
evaluation of the trial itself -- exactly without the driver, within the heave compensation
error with it -- and the node's online skill matches the offline relative rms error.
"""

import math
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402,F401
from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped  # noqa: E402
from rclpy.qos import QoSProfile, ReliabilityPolicy  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from test_predictor_node import pitch_of, stamp_of, wait_until  # noqa: E402

from ship_motion_predictor.app.evaluation import evaluate, stream_predictions  # noqa: E402
from ship_motion_predictor.engine.config import DEFAULT_METHOD, StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.input_gate import snap_to_grid  # noqa: E402
from ship_motion_predictor.nodes.predictor import imu_pitch  # noqa: E402
from ship_motion_predictor.nodes.predictor_params import DEFAULT_MIN_HISTORY_S  # noqa: E402
from ship_motion_predictor.physics.kernel import heave_kernel, pitch_kernel  # noqa: E402
from ship_motion_predictor.physics.transfer_function import forrestal  # noqa: E402
from ship_motion_predictor.sim.simulator import DEFAULT_START_STAMP_NS, TrialConfig, simulate  # noqa: E402

T0 = DEFAULT_START_STAMP_NS * 1e-9
H = 6.0
SIM_TIME = ["-p", "use_sim_time:=true"]


def _kernel():
    tf = forrestal()
    return pitch_kernel(tf, TrialConfig().speed_m_s, 0.0, tf.default_probe_x_m())


def _heave_kernel():  # the node has K_z too (the warm start's std uses it)
    tf = forrestal()
    return heave_kernel(tf, TrialConfig().speed_m_s, 0.0, tf.default_probe_x_m())


def _node_config(**kw):
    """The predictor node's engine settings (its default method) at horizon H."""
    return StreamingConfig(method=DEFAULT_METHOD, horizon_s=H,
                           min_history_s=DEFAULT_MIN_HISTORY_S, **kw)


def _run_chain(start_node, probe, duration_s, with_driver, time_scale):
    waves = probe.collect(PointStamped, "/wave_height",
                          transform=lambda m: (stamp_of(m), m.point.z))
    poses = probe.collect(PoseWithCovarianceStamped, "/predicted_pitch",
                          transform=lambda m: (stamp_of(m), pitch_of(m),
                                               math.sqrt(m.pose.covariance[28])))
    imus = probe.collect(Imu, "/ship/imu", qos=QoSProfile(
        depth=1000, reliability=ReliabilityPolicy.BEST_EFFORT),
        transform=lambda m: (stamp_of(m), imu_pitch(m.orientation)))
    diags = probe.diagnostics("predictor")
    pred = start_node("predictor", "--ros-args", *SIM_TIME, "-p", f"horizon_s:={H}")
    driver = None
    if with_driver:
        driver = start_node("wave_sensor", "--ros-args", *SIM_TIME,
                            "-p", "highpass_corner_hz:=0.02", "-p", "warmup_s:=100.0")
    wait_until(lambda: diags, 30.0, "predictor up")
    sim_args = ["--ros-args", "-p", f"time_scale:={time_scale}", "-p",
                f"duration_s:={duration_s}", "-p", "publish_clock:=true",
                "-p", f"wait_for_subscribers:={1 if with_driver else 2}"]
    if not with_driver:
        sim_args += ["-p", "publish_wave_height:=true"]
    sim = start_node("sea_simulator", *sim_args)
    sim.proc.wait(duration_s / time_scale + 40)
    assert sim.proc.returncode == 0, sim.output()
    time.sleep(1.0)
    wait_until(lambda: diags and int(diags[-1][3]["received"]) == len(waves), 20.0,
               "the predictor to have every /wave_height sample the test has")
    for n in (pred, driver):
        if n is not None:
            assert n.proc.poll() is None, n.output()
            assert n.stop(signal.SIGINT) == 0
    return waves, poses, diags, imus


def _check_same_numbers(waves, poses, imus):
    """Per message: the node's numbers are the offline engine's on the same samples."""
    t, eta = np.array([w[1] for w in waves]).T
    t = np.array([snap_to_grid(x, 0.1) for x in t])  # as the node does
    tp, yp = np.array([w[1] for w in imus]).T
    stamps, traj, stds, valid, _ = stream_predictions(t, eta, _kernel(), _node_config(), tp, yp,
                                                      _heave_kernel())
    h = int(round(H / 0.1))
    expected = {round(s + H, 4): (traj[i, h], stds[i, h]) for i, s in enumerate(stamps)
                if valid[i]}
    got = {round(p[1][0], 4): p[1][1:] for p in poses}
    assert len(got) > 100 and set(got) == set(expected)
    for key, (value, std) in got.items():
        assert value == pytest.approx(expected[key][0], abs=1e-9)
        assert std == pytest.approx(expected[key][1], rel=1e-9)
    # the grid rate: one prediction per 0.1 s of data, consecutive
    s = np.array(sorted(got))
    assert np.all(np.abs(np.diff(s) - 0.1) < 1e-5)
    return s, np.array([got[k][0] for k in s])


def test_simulator_wave_sensor_predictor_chain(start_node, probe):
    duration, scale = 200.0, 8.0
    waves, poses, diags, imus = _run_chain(start_node, probe, duration, True, scale)
    s, values = _check_same_numbers(waves, poses, imus)
    # arrival rate: 10 Hz of trial time = 80 messages per wall second at 8x
    wall = np.array([p[0] for p in poses])
    rate = (len(wall) - 1) / (wall[-1] - wall[0])
    assert 0.7 * 10 * scale < rate < 1.3 * 10 * scale, rate
    # against the trial's own (ideal) probe record through the same engine: the difference is
    # the heave compensation error, small against the pitch
    trial = simulate(TrialConfig(duration_s=duration))
    tp, yp = np.array([m[1] for m in imus]).T  # the measured pitch the node had
    ideal = stream_predictions(T0 + trial.t_s, trial["eta_probe"], _kernel(), _node_config(),
                               tp, yp)
    ref = dict(zip(np.round(ideal[0] + H, 4), ideal[1][:, 60]))
    common = [k for k in s if k in ref and not math.isnan(ref[k])]
    assert len(common) > 0.9 * len(s)
    diff = np.array([values[np.searchsorted(s, k)] - ref[k] for k in common])
    pitch_rms = float(np.std(trial["pitch"]))
    wt, wz = np.array([w[1] for w in waves]).T
    wave_err = wz - np.interp(wt, T0 + trial.t_s, trial["eta_probe"])
    wave_rel = float(np.sqrt(np.mean(wave_err ** 2)) / np.std(trial["eta_probe"]))
    pitch_rel = float(np.sqrt(np.mean(diff ** 2)) / pitch_rms)
    print(f"chain via wave_sensor: wave rms error {wave_rel:.3f} of rms wave, predicted pitch "
          f"vs ideal record {pitch_rel:.3f} of rms pitch, {rate:.1f} predictions/wall s")
    # a faster-settling driver than the default (corner 0.02 Hz, 100 s warm-up: 5-7 % wave
    # error against ~1 % with the default 0.01 Hz / 200 s) to keep the test short
    assert wt[0] >= T0 + 99.9  # the driver withholds its warm-up
    assert wave_rel < 0.1
    assert pitch_rel < 0.15
    assert diags[-1][3]["validity"] == "valid"


def test_simulator_predictor_chain_matches_offline_evaluation(start_node, probe):
    duration, scale = 160.0, 10.0
    waves, poses, diags, imus = _run_chain(start_node, probe, duration, False, scale)
    s, values = _check_same_numbers(waves, poses, imus)
    # the test received the whole trial, so these are the offline numbers of the trial itself
    trial = simulate(TrialConfig(duration_s=duration))
    assert len(waves) == trial.t_s.size
    assert np.array([w[1][1] for w in waves]) == pytest.approx(trial["eta_probe"], abs=1e-12)
    # online skill (measured pitch from /ship/imu) = offline relative rms error, same window
    res = evaluate(T0 + trial.t_s, trial["eta_probe"], T0 + trial.t_s, trial["pitch"],
                   _kernel(), StreamingConfig(method=DEFAULT_METHOD, horizon_s=H),
                   horizons_s=[H])
    online = float(diags[-1][3]["skill_relative_rms_error"])
    print(f"online skill {online:.4f}, offline relative rms error "
          f"{res['relative_rms_error'][0]:.4f} at T = {H} s")
    assert int(diags[-1][3]["skill_samples"]) > 0.8 * len(poses)
    assert online == pytest.approx(res["relative_rms_error"][0], rel=0.15, abs=0.02)
