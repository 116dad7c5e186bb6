"""The engine fed hostile input: far stamps on /wave_height and /ship/imu never stall it, and
orientations that are no attitude are rejected, never scored or learnt (pure core, no DDS)."""

import math

import numpy as np
import pytest
from engine_fixtures import _sea, forrestal_kernel

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.physics.rotations import pitch_from_quaternion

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
    (n, offset, clocked) for n in (1, 10, 100) for offset in (1e6, 60.0, -60.0)
    for clocked in (False, True)] + [(10, -1e6, True)])
def test_far_wave_stamps_of_real_values_are_repaired_and_cost_no_prediction(
        kernel, sea, n, offset, clocked):
    """A sensor clock glitch (the values right, n stamps far): from the first good stamp on,
    each prediction is the one of an engine fed the right stamps; none is published late."""
    t, eta, _ = sea
    stamps = t.copy()
    stamps[G:G + n] += offset
    eng = StreamingPredictor(kernel, config())
    got = predictions(eng, stamps, eta, t if clocked else None)
    ref = predictions(StreamingPredictor(kernel, config()), t, eta)
    after = {k: v for k, v in ref.items() if k >= t[G + n] - 1e-6}
    assert set(k for k in got if k >= t[G] - 1e-6) == set(after)  # at once, none late
    for k, (pitch, std) in after.items():
        assert got[k][0] == pytest.approx(pitch, abs=1e-9)
        assert got[k][1] == pytest.approx(std, rel=1e-9)
    c = eng.counters
    assert (c["stamps_repaired"], c["stamp_outliers"], c["long_gaps"]) == (n, n, 0)


def test_far_wave_stamps_that_do_not_fill_their_gap_are_dropped(kernel, sea):
    """10 far stamps, then 15 samples lost: an outage; the stream restarts as without them."""
    t, eta, _ = sea
    stamps = t.copy()
    stamps[G:G + 10] += 60.0
    keep = np.r_[0:G + 10, G + 25:t.size]
    eng = StreamingPredictor(kernel, config())
    got = predictions(eng, stamps[keep], eta[keep])
    ref = predictions(StreamingPredictor(kernel, config()), t[np.r_[0:G, G + 25:t.size]],
                      eta[np.r_[0:G, G + 25:t.size]])
    assert set(got) == set(ref) and min(k for k in got if k > t[G]) > t[G + 25] + 17.0
    assert all(got[k][0] == pytest.approx(ref[k][0], abs=1e-9) for k in ref)
    assert eng.counters["stamps_repaired"] == 0 and eng.counters["long_gaps"] == 1


def test_a_real_forward_jump_of_the_wave_stamps_is_followed_after_confirm_s(kernel, sea):
    """Every stamp from G on 60 s ahead: a new time line after stamp_confirm_s (20 s), its
    samples kept: predictions at every step from then on, on the new line."""
    t, eta, _ = sea
    stamps = t.copy()
    stamps[G:] += 60.0
    eng = StreamingPredictor(kernel, config())
    got = predictions(eng, stamps, eta)
    new = sorted(k for k in got if k > t[G - 1] + 1.0)
    assert new[0] == pytest.approx(stamps[G] + config().stamp_confirm_s, abs=0.05)
    assert all(round(x, 6) in got for x in stamps[stamps >= new[0] - 1e-6])
    c = eng.counters
    assert (c["stamp_jumps"], c["stamps_repaired"], c["long_gaps"]) == (1, 0, 1)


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


@pytest.mark.parametrize("n, offset", [(n, offset) for n in (1, 10, 100)
                                       for offset in (1e6, 60.0, -60.0)] + [(100, -1e6)])
def test_far_imu_stamps_of_real_values_are_repaired_and_scored(kernel, sea, n, offset):
    """After a run of n far IMU stamps the pitch is scored as with the right stamps, the
    held ones included, and the predictions after it (their stds) are the same."""
    t, eta, pitch = sea
    ps = t.copy()
    ps[G:G + n] += offset
    cfg = StreamingConfig(method="kernel", min_history_s=18.0, residual_min_samples=300)
    eng, ref = StreamingPredictor(kernel, cfg), StreamingPredictor(kernel, cfg)
    got, want = feed_with_pitch(eng, t, eta, ps, pitch), feed_with_pitch(ref, t, eta, t, pitch)
    np.testing.assert_allclose(got, want, rtol=1e-9, atol=1e-12)
    assert np.isfinite(got[got[:, 0] > t[G] + 5.0, 1]).all()
    c = eng.counters
    assert c["pitch_scored"] == ref.counters["pitch_scored"]
    assert (c["pitch_stamps_repaired"], c["pitch_stamp_outliers"]) == (n, n)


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
