"""predictor node: /deck_motion_trajectory and /landing_window over real DDS, each equal to the
deck forecast and landing-window call of the engine run offline on the same samples (the node's
settings, pitch fed before the wave of its instant as sent); a stale call when the input stops;
deck parameters live."""

import math
import signal
import time

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PointStamped  # noqa: E402
from sensor_msgs.msg import Imu  # noqa: E402
from test_predictor_node import RELIABLE, T0, imu, point, sea, wait_for_node, wait_until  # noqa: E402
from trajectory_msgs.msg import JointTrajectory  # noqa: E402

from ship_motion_predictor.deck.deck_points import JOINT_NAMES  # noqa: E402
from ship_motion_predictor.deck.forecast import WindowCaller  # noqa: E402
from ship_motion_predictor.engine.setup import make_engine  # noqa: E402
from ship_motion_predictor.nodes import predictor_params as pp  # noqa: E402
from ship_motion_predictor.nodes.deck_messages import (  # noqa: E402
    TRAJECTORY_TOPIC,
    WINDOW_TOPIC,
    seconds,
    trajectory_arrays,
    window_status,
)
from ship_motion_predictor.nodes.predictor_messages import imu_pitch  # noqa: E402


def _as_received(msg, value):
    """(stamp, value) as the node reads the message."""
    return seconds(msg.header.stamp), value


def offline_calls(waves, pitches):
    """The node's engine (its default parameters) fed as the test sends, with the node's
    window caller: {data instant: (deck trajectory or None, call)}."""
    p = {x.name: x.default for x in pp.PARAMS}
    engine = make_engine(pp.engine_setup(pp.settings(p, None)))
    caller, settings = WindowCaller(pp.deck_points(p), p["trust_threshold"]), pp.window_settings(p)
    out = {}
    for (tp, y), (tw, v) in zip(pitches, waves):
        engine.push_pitch(tp, y)
        for pred in engine.push(tw, v):
            out[round(pred.stamp_s, 4)] = caller.call(engine, pred, settings)
    return out


def test_deck_topics_equal_the_offline_calls_then_stale(start_node, probe):  # noqa: F811 (the fixture)
    node = start_node("predictor")
    pub = probe.node.create_publisher(PointStamped, "/wave_height", RELIABLE)
    pub_imu = probe.node.create_publisher(Imu, "/ship/imu", RELIABLE)
    trajs = probe.collect(JointTrajectory, TRAJECTORY_TOPIC)
    windows = probe.collect(DiagnosticArray, WINDOW_TOPIC)
    diags = probe.diagnostics("predictor")
    wait_for_node(probe, pub, diags, node.proc)
    wait_until(lambda: pub_imu.get_subscription_count() >= 1, 20.0, "imu subscription")

    t, eta, pitch = sea(110.0, seed=11, with_pitch=True)
    waves, pitches = [], []
    for i in range(t.size):
        m_imu, m_wave = imu(T0 + t[i], pitch[i]), point(T0 + t[i], eta[i])
        pitches.append(_as_received(m_imu, imu_pitch(m_imu.orientation)))
        waves.append(_as_received(m_wave, m_wave.point.z))
        pub_imu.publish(m_imu)  # pitch first, as offline_calls feeds it
        pub.publish(m_wave)
        time.sleep(0.01)
    def data_calls():  # the calls of grid steps (not the timer's stale ones)
        return [(w, m) for w, m in windows if "stale input" not in window_status(m)[2]]

    wait_until(lambda: len(data_calls()) >= t.size, 15.0, "a call per grid step")
    stop_wall = time.monotonic()
    n_sent = len(windows)
    expected = offline_calls(waves, pitches)
    # before any input the timer says so: stale, red
    assert all(window_status(m)[1] == 2 for w, m in windows if w < stop_wall - 12.0
               and "stale input" in window_status(m)[2])

    calls = {}
    for _, msg in data_calls():
        values, level, message = window_status(msg)
        calls[round(float(values["stamp_s"]), 4)] = (values, level, message)
    assert set(calls) == set(expected)
    states = {"green": 0, "amber": 0, "red": 0}
    for key, (values, level, message) in calls.items():
        call = expected[key][1]
        assert values == call.values() and level == call.level and message == call.reason
        states[call.state] += 1
    assert states["red"] > 0 and states["green"] + states["amber"] > 0, states
    assert any("refilling" in m for _, _, m in calls.values())

    with_traj = {k: v[0] for k, v in expected.items() if v[0] is not None}
    assert len(trajs) == len(with_traj) > 400  # valid predictions with heave (tau_e buffered)
    for _, msg in trajs:
        stamp, h, names, pos, std = trajectory_arrays(msg)
        ref = with_traj[round(stamp, 4)]
        assert tuple(names) == JOINT_NAMES and msg.header.frame_id == "base_link"
        np.testing.assert_allclose(h, ref.horizons_s, atol=1e-6)
        np.testing.assert_allclose(pos, ref.positions, rtol=1e-12, atol=1e-15)
        np.testing.assert_allclose(std, ref.std, rtol=1e-12, atol=1e-15)

    # the input stops: a red stale call within 2 s (diagnostics timer, 1 s)
    wait_until(lambda: any("stale input" in window_status(m)[2] for _, m in windows[n_sent:]),
               5.0, "a stale call")
    first_stale = next(w for w, m in windows[n_sent:] if "stale input" in window_status(m)[2])
    assert first_stale - stop_wall < 2.5
    # the next /diagnostics (1 s timer) says so too; the one before the stale call may not
    wait_until(lambda: diags[-1][3]["landing_window"] == "red", 3.0, "red in /diagnostics")
    assert float(diags[-1][3]["trust_horizon_s"]) > 0

    # deck parameters apply live, without an engine rebuild
    assert all(ok for ok, _ in probe.set_parameters("predictor", k_sigma=1.0,
                                                    ramp_z_limit_m=2.0))
    [(ok, reason)] = probe.set_parameters("predictor", window_rule="hopeful")
    assert not ok and "one of" in reason
    n = len(windows)
    pub.publish(point(T0 + t[-1] + 0.1, eta[-1]))
    wait_until(lambda: any(window_status(m)[0]["k_sigma"] == "1.0" for _, m in windows[n:]),
               5.0, "a call with k = 1")
    assert int(diags[-1][3]["reconfigurations"]) == 0
    assert math.isfinite(float(diags[-1][3]["trust_horizon_s"]))
    assert node.stop(signal.SIGINT) == 0
