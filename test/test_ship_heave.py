"""Measured heave at the CG from the ship IMU (sensor/ship_heave.py): the streaming class and
the whole-record function agree, the estimate is drift-free (an accelerometer bias leaves no
trace once settled), settles in the stated time, restarts after a gap, refuses bad samples."""

import math

import numpy as np
import pytest

from ship_motion_predictor.sensor.ship_heave import (
    ImuHeave,
    ShipHeave,
    measured_heave,
    settled_heave,
)
from ship_motion_predictor.sim.simulator import TrialConfig, simulate


@pytest.fixture(scope="module")
def trial():
    return simulate(TrialConfig(duration_s=1500.0, seed=6))


def test_streaming_equals_the_whole_record_and_tracks_the_true_heave(trial):
    z, settled = measured_heave(trial.t_s, trial["orientation"], trial["cg_specific_force"])
    est = ShipHeave()
    stream = [est.add(t, q, f) for t, q, f in zip(trial.t_s[:3000], trial["orientation"][:3000],
                                                  trial["cg_specific_force"][:3000])]
    assert np.allclose(stream, z[:3000], rtol=0, atol=1e-12)
    err = z[settled] - trial["heave"][settled]
    assert float(np.sqrt(np.mean(err ** 2))) < 0.005  # 5 mm of 20 cm rms heave
    assert abs(float(np.mean(err))) < 0.002  # no drift: the mean error stays near zero


def test_settling_time_is_stated_and_honest(trial):
    est = ShipHeave(corner_hz=0.01)
    assert est.settling_s == pytest.approx(16.7 / (2 * math.pi * 0.01), rel=0.02)  # 266 s
    z, settled = measured_heave(trial.t_s, trial["orientation"], trial["cg_specific_force"])
    first = int(np.argmax(settled))
    assert trial.t_s[first] == pytest.approx(est.settling_s, abs=0.2)
    err = np.abs(z - trial["heave"])
    early = float(np.max(err[trial.t_s < 60.0]))
    late = float(np.max(err[first:]))
    assert early > 1.0 and late < 0.01  # metres at the start, millimetres once settled


def test_an_accelerometer_bias_leaves_no_drift(trial):
    f = trial["cg_specific_force"] + np.array([0.0, 0.0, 0.05])  # 0.05 m/s^2 on z
    z_b, settled = measured_heave(trial.t_s, trial["orientation"], f)
    z, _ = measured_heave(trial.t_s, trial["orientation"], trial["cg_specific_force"])
    diff = z_b - z  # the filter's response to a step of 0.05 m/s^2 at t = 0
    assert float(np.max(np.abs(diff[:100]))) > 1.0  # b / w_c^2 = 12.7 m at first
    assert float(np.max(np.abs(diff[settled]))) < 0.02
    assert float(np.max(np.abs(diff[trial.t_s > 1000.0]))) < 1e-3


def test_a_gap_restarts_and_bad_samples_are_refused(trial):
    est = ShipHeave(max_gap_s=1.0)
    q, f = trial["orientation"], trial["cg_specific_force"]
    for i in range(3000):
        est.add(trial.t_s[i], q[i], f[i])
    assert est.settled and est.restarts == 0
    est.add(trial.t_s[3000] + 5.0, q[3000], f[3000])  # 5 s later
    assert est.restarts == 1 and not est.settled
    with pytest.raises(ValueError, match="not after"):
        est.add(trial.t_s[3000], q[3000], f[3000])
    with pytest.raises(ValueError, match="not finite"):
        est.add(trial.t_s[3001] + 10.0, q[3001], [0.0, 0.0, math.nan])


def test_stated_error_variance_is_the_accelerometer_noise_through_the_filter():
    """With MRU 5 noise the stated error std is the noise density's through the filter (3.8
    cm; the actual error of a 20-min record, nearly all below 0.05 Hz, has ~25 degrees of
    freedom: within 35 %); with an ideal accelerometer it states (almost) nothing."""
    from ship_motion_predictor.sim.mru import MRU5_BIAS_M_S2, MRU5_NOISE_DENSITY

    for density in (MRU5_NOISE_DENSITY, 0.0):
        tr = simulate(TrialConfig(duration_s=1500.0, seed=4, imu_accel_noise_density=density,
                                  imu_accel_bias_m_s2=MRU5_BIAS_M_S2))
        t, z, var = settled_heave(tr.t_s, tr["imu_orientation"], tr["imu_specific_force"])
        truth = np.interp(t, tr.t_s, tr["heave"])
        actual = float(np.sqrt(np.mean((z - truth) ** 2)))
        stated = float(np.sqrt(np.mean(var)))
        if density:
            est = ShipHeave()
            sigma = density * math.sqrt(0.5 * tr.config.rate_hz)  # per-sample noise std
            for ti, q, f in zip(tr.t_s[:3000], tr["imu_orientation"][:3000],
                                tr["imu_specific_force"][:3000]):
                est.add(ti, q, f)
            assert math.sqrt(est.noise_variance) == pytest.approx(sigma, rel=0.1)
            assert stated == pytest.approx(sigma * math.sqrt(est.noise_gain(0.1)), rel=0.05)
            assert 0.03 < stated < 0.045 and actual == pytest.approx(stated, rel=0.35)
        else:
            assert actual < 0.01 and stated < 0.002


def test_imu_heave_gives_settled_samples_and_skips_or_counts_the_rest(trial):
    q, f = trial["orientation"], trial["cg_specific_force"]
    feed = ImuHeave()
    out = [feed.sample(float(t), q[i], f[i]) for i, t in enumerate(trial.t_s[:3000])]
    first = next(i for i, o in enumerate(out) if o is not None)
    assert trial.t_s[first] == pytest.approx(feed.estimate.settling_s, abs=0.2)
    assert all(o is not None for o in out[first:])  # none while settling, then every one
    t_s, z, var = settled_heave(trial.t_s[:3000], q[:3000], f[:3000])
    np.testing.assert_array_equal(t_s, trial.t_s[first:3000])
    np.testing.assert_array_equal(z, [o[0] for o in out[first:]])
    np.testing.assert_array_equal(var, [o[1] for o in out[first:]])
    t = float(trial.t_s[3000])
    assert feed.sample(t, q[3000], (0.0, 0.0, 0.0)) is None  # no specific force: skipped
    assert feed.sample(t, q[3000], f[3000], available=False) is None  # covariance[0] = -1
    assert feed.refused == 0 and feed.estimate.last_stamp_s == trial.t_s[2999]
    assert feed.sample(t, (0.0, 0.0, 0.0, 0.0), f[3000]) is None  # no rotation: refused
    assert feed.sample(float(trial.t_s[2999]) - 0.05, q[2999], f[2999]) is None  # backwards
    assert feed.refused == 2 and "not after" in feed.last_error
    assert feed.estimate.settled
    assert feed.sample(t - 60.0, q[2400], f[2400]) is None  # a restarted source: new estimate
    assert feed.refused == 2 and not feed.estimate.settled
