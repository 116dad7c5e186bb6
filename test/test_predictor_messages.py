"""The predictor's message helpers: the IMU's specific force read as the heave sensor takes
it, the heave skill's /diagnostics values."""

import math

import numpy as np
from sensor_msgs.msg import Imu

from ship_motion_predictor.engine.status import HorizonSkill
from ship_motion_predictor.nodes import predictor_messages as pm
from ship_motion_predictor.sensor.ship_heave import ImuHeave
from ship_motion_predictor.sim.simulator import TrialConfig, simulate


def test_imu_force_and_heave_values():
    msg = Imu()
    msg.orientation.y, msg.orientation.w = math.sin(0.05), math.cos(0.05)
    msg.linear_acceleration.z = 9.8
    q, f, available = pm.imu_force(msg)
    assert q == (0.0, math.sin(0.05), 0.0, math.cos(0.05)) and f == (0.0, 0.0, 9.8)
    assert available
    msg.linear_acceleration_covariance[0] = -1.0  # REP-145: not given
    assert not pm.imu_force(msg)[2]

    tr = simulate(TrialConfig(duration_s=300.0, seed=2))
    feed = ImuHeave()
    for t, qi, fi in zip(tr.t_s, tr["orientation"], tr["cg_specific_force"]):
        feed.sample(float(t), tuple(qi), tuple(fi))
    skill = HorizonSkill(6.0, 120, 0.4, 0.08, 0.7, -0.01)
    v = pm.heave_values(skill, feed)
    assert v["heave_settled"] is True and v["heave_samples"] == 120
    assert v["heave_relative_rms_error"] == 0.4 and v["heave_rms_error_m"] == 0.08
    assert v["heave_coverage_1sigma"] == 0.7 and v["heave_model_error_std_m"] == -0.01
    assert 0.0 <= v["heave_sensor_std_m"] < 0.002 and v["heave_imu_refused"] == 0
    fresh = pm.heave_values(HorizonSkill(6.0, 0, None, None, None, 0.0), ImuHeave())
    assert fresh["heave_settled"] is False and np.isnan(fresh["heave_coverage_1sigma"])
    assert np.isnan(fresh["heave_sensor_std_m"])
    assert pm.heave_values(None, feed) == {}  # no heave kernel
