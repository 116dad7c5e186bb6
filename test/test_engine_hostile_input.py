"""The engine fed hostile input: far stamps on /wave_height and /ship/imu never stall it, and
orientations that are no attitude are rejected, never scored or learnt (pure core, no DDS)."""

import math

import numpy as np
import pytest

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.physics.rotations import pitch_from_quaternion

from engine_fixtures import _sea, forrestal_kernel

G = 1500  #: first glitched sample (150 s of clean data before)


@pytest.fixture(scope="module")
def kernel():
    return forrestal_kernel()


@pytest.fixture(scope="module")
def sea():
    return _sea(200.0, seed=4)


def config():
    return StreamingConfig(method="kernel", min_history_s=18.0)


def predictions(engine, stamps, eta, clock=None):
    out = {}
    for i, (s, v) in enumerate(zip(stamps, eta)):
        for p in (engine.push(s, v) if clock is None else engine.push(s, v, clock[i])):
            if p.valid:
                out[round(p.stamp_s, 6)] = (p.pitch_rad, p.pitch_std_rad)
    return out


@pytest.mark.parametrize("n, offset, clocked", [
    (n, offset, clocked) for n in (1, 10, 100) for offset in (1e6, -60.0)
    for clocked in (False, True)] + [(10, 60.0, False), (10, -1e6, True)])
def test_far_wave_stamps_cost_no_more_than_the_samples_missing(kernel, sea, n, offset, clocked):
    """Each prediction after a run of far stamps is the one of an engine that never got those
    samples (a hole of n samples: bridged for 1, a new stream for 10 and 100)."""
    t, eta, _ = sea
    stamps = t.copy()
    stamps[G:G + n] += offset
    got = predictions(StreamingPredictor(kernel, config()), stamps, eta,
                      t if clocked else None)
    keep = np.r_[0:G, G + n:t.size]
    ref = predictions(StreamingPredictor(kernel, config()), t[keep], eta[keep])
    after = {k: v for k, v in ref.items() if k >= t[G + n] - 1e-6}
    assert after, "the reference makes predictions after the hole"
    assert set(k for k in got if k >= t[G + n] - 1e-6) == set(after)
    for k, (pitch, std) in after.items():
        assert got[k][0] == pytest.approx(pitch, abs=1e-12)
        assert got[k][1] == pytest.approx(std, rel=1e-9)
    if n == 1:  # bridged: a prediction at every grid step on, within 1 s of the good stamps
        assert all(round(x, 6) in got for x in t[G + n:G + n + 10])


def test_one_wave_stamp_9_s_ahead_costs_no_prediction(kernel, sea):
    t, eta, _ = sea
    stamps = t.copy()
    stamps[G] += 9.0
    got = predictions(StreamingPredictor(kernel, config()), stamps, eta)
    assert all(round(x, 6) in got for x in t[G + 1:])


def feed_with_pitch(engine, t, eta, pitch_stamps, pitch):
    """Waves with the pitch of the same instants just after each; the published std per
    grid step at the engine's horizon."""
    std = []
    for i in range(t.size):
        for p in engine.push(t[i], eta[i]):
            std.append((p.stamp_s, p.pitch_std_rad if p.valid else math.nan))
        engine.push_pitch(pitch_stamps[i], pitch[i])
    return np.array(std)


@pytest.mark.parametrize("n, offset", [(1, 1e6), (10, 1e6), (100, 60.0), (10, -60.0),
                                       (100, -1e6)])
def test_far_imu_stamps_do_not_stop_the_scoring(kernel, sea, n, offset):
    """After a run of far IMU stamps the pitch is scored again at once."""
    t, eta, pitch = sea
    ps = t.copy()
    ps[G:G + n] += offset
    eng = StreamingPredictor(kernel, config())
    scored = []
    for i in range(t.size):
        eng.push(t[i], eta[i])
        eng.push_pitch(ps[i], pitch[i])
        scored.append(eng.counters["pitch_scored"])
    resume = G + n
    assert scored[resume + 10] > scored[resume], "scored again within 1 s"
    assert scored[-1] - scored[resume] >= t.size - resume - 15


def unit(theta):
    return np.stack([np.zeros_like(theta), np.sin(theta / 2), np.zeros_like(theta),
                     np.cos(theta / 2)], 1)


@pytest.mark.parametrize("bad", ["nan", "1e200", "x3"])
def test_15_s_of_orientations_that_are_no_attitude_leave_the_std_alone(kernel, bad):
    """15 s of NaN, (0, 1e200, 0, 1e200) or 3x-scaled quaternions: rejected and counted; the
    std never exceeds twice its value before."""
    t, eta, pitch = _sea(460.0, seed=5)
    q = unit(pitch)
    i0, i1 = 3000, 3150
    if bad == "nan":
        q[i0:i1] = math.nan
    elif bad == "1e200":
        q[i0:i1] = (0.0, 1e200, 0.0, 1e200)
    else:
        q[i0:i1] *= 3.0
    measured = [pitch_from_quaternion(*map(float, row)) for row in q]  # as the node reads it
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel", residual_min_samples=300))
    std = feed_with_pitch(eng, t, eta, t, measured)
    before = np.nanmedian(std[(std[:, 0] > t[i0] - 30) & (std[:, 0] < t[i0]), 1])
    after = std[std[:, 0] >= t[i0], 1]
    assert np.all(np.isfinite(after))
    assert np.max(after) <= 2.0 * before
    c = eng.counters
    assert c["pitch_nan"] == i1 - i0 and c["pitch_rejected"] >= i1 - i0


def test_implausible_pitch_and_pitch_rate_are_counted_not_scored(kernel):
    t, eta, pitch = _sea(120.0, seed=6)
    y = np.array(pitch)
    y[600] = math.radians(45.0)  # beyond pitch_limit_rad
    y[700] = y[699] + math.radians(10.0)  # 100 deg/s against the sample before
    eng = StreamingPredictor(kernel, config())
    for i in range(t.size):
        eng.push(t[i], eta[i])
        eng.push_pitch(t[i], y[i])
    c = eng.counters
    assert (c["pitch_out_of_range"], c["pitch_rate"], c["pitch_nan"]) == (1, 1, 0)
    assert c["pitch_rejected"] == 2
