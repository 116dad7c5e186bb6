"""Heave compensation: gravity removal, the drift-free filter, streaming, SS6 accuracy, 1-h
drift."""

import math

import numpy as np
import pytest

from ship_motion_predictor.physics.rotations import quaternion_rotation, quaternion_rotations
from ship_motion_predictor.physics.units import G, knots_to_m_s
from ship_motion_predictor.sensor.heave_compensation import (
    HeaveCompensator,
    HeaveFilter,
    vertical_acceleration,
)
from ship_motion_predictor.sim.kinematic_mount import KinematicMount

LEVEL = (0.0, 0.0, 0.0, 1.0)


def pitch_quat(theta):
    """Rotation about +y (REP-103: positive = bow down)."""
    return (0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2))


def test_rotation_conventions():
    r = quaternion_rotation(pitch_quat(math.radians(10)))
    bow = r @ [1.0, 0.0, 0.0]
    assert bow[2] == pytest.approx(-math.sin(math.radians(10)))  # bow-down pitch lowers the bow
    q = np.array([pitch_quat(0.3), (0.1, 0.2, 0.3, 0.9), LEVEL])
    for qi, ri in zip(q, quaternion_rotations(q)):
        np.testing.assert_allclose(ri, quaternion_rotation(qi), atol=1e-12)
    with pytest.raises(ValueError):
        quaternion_rotation((0, 0, 0, 0))


def test_gravity_removed_at_rest_level_and_tilted():
    a, c = vertical_acceleration(LEVEL, (0, 0, G))
    assert (a, c) == (pytest.approx(0.0, abs=1e-12), 1.0)
    th = math.radians(12)
    r = quaternion_rotation(pitch_quat(th))
    f_body = r.T @ np.array([0.0, 0.0, G])  # resting, tilted: gravity reaction in body axes
    a, c = vertical_acceleration(pitch_quat(th), f_body)
    assert a == pytest.approx(0.0, abs=1e-12) and c == pytest.approx(math.cos(th))
    a, _ = vertical_acceleration(pitch_quat(th), r.T @ np.array([0.5, 0.0, G + 1.5]))
    assert a == pytest.approx(1.5)


@pytest.mark.parametrize("freq", [0.05, 0.1, 0.2])
def test_filter_matches_its_documented_response(freq):
    f = HeaveFilter(0.01)
    fs, w = 50.0, 2 * math.pi * freq
    t = np.arange(0, 900, 1 / fs)
    z_true = np.sin(w * t)
    z = np.array([f.step(ti, -w * w * math.sin(w * ti)) for ti in t])
    h = f.response(freq)
    tail = t > 600
    expect = abs(h) * np.sin(w * t + np.angle(h))
    np.testing.assert_allclose(z[tail], expect[tail], atol=2e-4)
    if freq >= 0.1:  # the wave band: < 1 % error, < 0.6 deg phase
        assert abs(1 - h) < 0.01 and abs(np.degrees(np.angle(h))) < 0.6
        assert np.max(np.abs(z[tail] - z_true[tail])) < 0.01


def test_filter_irregular_sample_times_are_exact():
    rng = np.random.default_rng(3)
    t = np.cumsum(rng.uniform(0.01, 0.03, 40000))
    w = 2 * math.pi * 0.12
    f = HeaveFilter(0.01)
    z = np.array([f.step(ti, -w * w * math.sin(w * ti)) for ti in t])
    h = f.response(0.12)
    tail = t > 500
    np.testing.assert_allclose(z[tail], (abs(h) * np.sin(w * t + np.angle(h)))[tail], atol=5e-4)


def test_accelerometer_bias_gives_no_displacement():
    f = HeaveFilter(0.01)
    z = [f.step(t, 0.05) for t in np.arange(0, 1800, 0.05)]
    # a pure double integral would reach 0.05 * 1800^2 / 2 = 81 km; a 2nd-order high-pass
    # on displacement would settle at 0.05 / w_c^2 = 1.3 m
    assert max(abs(v) for v in z) < 40 and abs(z[-1]) < 1e-3


def test_settling_time_scales_with_corner():
    t1, t2 = HeaveFilter(0.01).settling_time(), HeaveFilter(0.02).settling_time()
    assert 150 < t1 < 260 and t2 == pytest.approx(t1 / 2, rel=0.01)


def _run(comp, sig_imu, sig_rng, bias=0.0, noise=0.0, seed=0):
    rng = np.random.default_rng(seed)
    out = []
    ti, tr = sig_imu["t"], sig_rng["t"]
    f = sig_imu["specific_force"] + [0.0, 0.0, bias]
    if noise:
        f = f + rng.normal(0, noise, f.shape)
    j = 0
    for i in range(len(ti)):
        while j < len(tr) and tr[j] <= ti[i]:
            out += comp.add_range(tr[j], sig_rng["range"][j])
            j += 1
        out += comp.add_imu(ti[i], sig_imu["orientation"][i], f[i])
    return out


def test_ss6_20kn_rms_error_below_5_percent():
    km = KinematicMount(hs_m=5.0, tp_s=12.4, speed_m_s=knots_to_m_s(20), mount_height_m=20.0)
    ti = np.arange(0, 1500, 0.02)  # 50 Hz IMU
    tr = np.arange(0.0137, 1500, 0.1)  # 10 Hz range, offset from the IMU grid
    imu, rng = km.sample(ti), km.sample(tr)
    comp = HeaveCompensator(20.0, corner_hz=0.01)
    out = _run(comp, imu, rng)
    assert len(out) == len(tr) and comp.state == "ok"
    settled = [e for e in out if e.settled]
    assert settled[0].t >= comp.warmup_s
    t = np.array([e.t for e in settled])
    eta = np.array([e.eta for e in settled])
    truth = km.sample(t)["eta_probe_true"]
    rms_wave = np.sqrt(np.mean(truth**2))
    rms_err = np.sqrt(np.mean((eta - truth) ** 2))
    mount_rms = np.std(imu["mount_z"])
    print(f"SS6 20 kn: rms wave {rms_wave:.3f} m, mount {mount_rms:.3f} m, "
          f"rms error {rms_err * 1000:.1f} mm = {100 * rms_err / rms_wave:.2f} %")
    assert mount_rms > 0.5 * rms_wave  # the mount really moves: compensation matters
    uncompensated = np.sqrt(np.mean((20.0 - rng["range"][tr >= t[0]] - truth) ** 2))
    assert uncompensated > 0.5 * rms_wave
    assert rms_err < 0.05 * rms_wave


def test_no_drift_over_an_hour_with_bias_and_noise():
    # bias 0.03 m/s^2 (3 mg), white noise 1 mm/s^2 per 20 Hz sample = 0.22 mm/s^2/sqrt(Hz)
    # (about 23 ug/sqrt(Hz), a motion-reference-unit grade accelerometer)
    km = KinematicMount(speed_m_s=knots_to_m_s(20), n=80, seed=7)
    ti = np.arange(0, 3600, 0.05)  # 20 Hz IMU
    tr = np.arange(0.031, 3600, 0.2)
    imu, rng = km.sample(ti), km.sample(tr)
    comp = HeaveCompensator(20.0, corner_hz=0.01)
    out = _run(comp, imu, rng, bias=0.03, noise=0.001, seed=1)
    t = np.array([e.t for e in out])
    err = np.array([e.eta for e in out]) - km.sample(t)["eta_probe_true"]
    rms_wave = np.std(km.sample(t)["eta_probe_true"])
    win = [err[(t >= a) & (t < a + 600)] for a in (600, 3000)]
    first, last = (np.sqrt(np.mean(w**2)) for w in win)
    print(f"1 h: rms error 600-1200 s {first * 1000:.1f} mm, 3000-3600 s {last * 1000:.1f} mm, "
          f"mean last {np.mean(win[1]) * 1000:.1f} mm")
    assert last < 0.05 * rms_wave and abs(np.mean(win[1])) < 0.01
    assert last < 1.5 * first + 0.005


def test_tilt_corrected_and_range_interpolated_between_imu_samples():
    th = math.radians(8)
    q = pitch_quat(th)
    f = quaternion_rotation(q).T @ np.array([0, 0, G])
    comp = HeaveCompensator(15.0, warmup_s=0.0)
    assert comp.add_range(0.05, 10.0) == []  # waits for the IMU to cover t = 0.05
    out = comp.add_imu(0.0, q, f)
    assert out == [] or out[0].t == 0.05
    out = comp.add_imu(0.1, q, f)
    assert len(out) == 1 and out[0].t == 0.05
    assert out[0].eta == pytest.approx(15.0 - 10.0 * math.cos(th))
    assert out[0].settled and comp.state == "ok"


def test_displacement_linearly_interpolated_to_range_instant():
    comp = HeaveCompensator(10.0, warmup_s=0.0)
    comp.add_imu(0.0, LEVEL, (0, 0, G))
    comp.add_imu(0.02, LEVEL, (0, 0, G + 100.0))  # kick
    comp.add_imu(0.04, LEVEL, (0, 0, G))
    z = comp._hz  # displacement at the IMU stamps
    out = comp.add_range(0.03, 2.0)
    assert out[0].mount_z == pytest.approx(0.5 * (z[1] + z[2]))
    assert out[0].eta == pytest.approx(8.0 + out[0].mount_z)


def test_nan_gap_and_backwards_stamps_reset_and_recover():
    comp = HeaveCompensator(10.0, warmup_s=1.0, max_imu_gap_s=0.5, max_range_wait_s=0.3)
    assert comp.state == "no_imu"
    for k in range(60):
        comp.add_imu(0.02 * k, LEVEL, (0, 0, G))
    assert comp.state == "ok"
    assert comp.add_imu(0.5, LEVEL, (0, 0, G)) == []  # backwards
    assert comp.counts["imu_stamp_not_increasing"] == 1
    comp.add_range(1.19, 3.0)  # pending
    comp.add_imu(1.2, LEVEL, (0, 0, float("nan")))
    assert comp.state == "reset" and comp.counts["reset_imu_invalid"] == 1
    assert comp.counts["range_dropped_reset"] == 1 and "not finite" in comp.last_error
    out = []
    for k in range(61, 200):
        out += comp.add_imu(0.02 * k, LEVEL, (0, 0, G))
        if k % 5 == 0:
            out += comp.add_range(0.02 * k - 0.001, 3.0)
    assert comp.state == "ok" and out and all(e.eta == pytest.approx(7.0) for e in out)
    assert not out[0].settled and out[-1].settled
    comp.add_imu(0.02 * 199 + 0.3, LEVEL, (0, 0, G))  # 0.3 s: lost samples, bridged
    assert comp.counts["imu_gap_bridged"] == 1 and comp.state == "ok" and comp.resets == 1
    comp.add_imu(10.0, LEVEL, (0, 0, G))  # 6 s gap
    assert comp.counts["reset_imu_gap"] == 1 and comp.state == "warming_up"
    assert comp.resets == 2
    # ranges the IMU never covers are dropped after max_range_wait_s
    comp.add_range(10.5, 3.0)
    comp.add_range(10.9, 3.0)
    assert comp.counts.get("range_no_imu") == 1
    assert comp.add_range(9.0, 3.0) == [] and comp.counts["range_before_imu"] == 1
    assert comp.add_range(11.0, float("inf")) == [] and comp.counts["range_not_finite"] == 1
    with pytest.raises(ValueError):
        HeaveCompensator(-1.0)


def _sim_errors(duration_s, rate_hz=10.0, corner_hz=0.01, seed=1):
    from ship_motion_predictor.sim.simulator import SeaTrial, TrialConfig

    sea = SeaTrial(TrialConfig(hs_m=5.0, tp_s=12.4, speed_m_s=knots_to_m_s(20.0),
                               heading_rad=0.0, duration_s=duration_s, rate_hz=rate_hz,
                               seed=seed))
    t = np.arange(int(duration_s * rate_hz)) / rate_hz
    d = sea.sample(t)
    comp = HeaveCompensator(sea.mount_height_m, corner_hz=corner_hz)
    out = []
    for i in range(t.size):  # IMU and range on the simulator's common grid
        out += comp.add_imu(t[i], d["orientation"][i], d["mount_specific_force"][i])
        out += comp.add_range(t[i], d["range"][i])
    assert len(out) == t.size
    te = np.array([e.t for e in out])
    idx = np.rint(te * rate_hz).astype(int)
    err = np.array([e.eta for e in out]) - d["eta_probe_true"][idx]
    settled = np.array([e.settled for e in out])
    return te[settled], err[settled], d, sea, comp


def test_simulator_ss6_20kn_below_5_percent_and_no_drift_over_an_hour():
    t, err, d, sea, comp = _sim_errors(3600.0)
    rms_wave = np.sqrt(np.mean(d["eta_probe_true"] ** 2))
    rms_err = np.sqrt(np.mean(err**2))
    unc = np.sqrt(np.mean((sea.mount_height_m - d["range"] - d["eta_probe_true"]) ** 2))
    first, last = (np.sqrt(np.mean(err[(t >= a) & (t < a + 600)] ** 2)) for a in (300, 3000))
    print(f"simulator SS6 20 kn 1 h: rms wave {rms_wave:.3f} m, uncompensated error "
          f"{unc:.3f} m, compensated {rms_err * 1000:.1f} mm = {100 * rms_err / rms_wave:.2f} %;"
          f" 300-900 s {first * 1000:.1f} mm, 3000-3600 s {last * 1000:.1f} mm")
    assert unc > 0.5 * rms_wave
    assert rms_err < 0.05 * rms_wave
    assert last < 0.05 * rms_wave and last < 1.5 * first and abs(np.mean(err[t > 3000])) < 0.01


def test_one_imu_stamp_a_day_ahead_does_not_stall_the_compensator():
    """One IMU message stamped a day ahead used to reject every later sample."""
    km = KinematicMount(n=40, seed=3)
    t = np.arange(0.0, 60.0, 0.1)
    d = km.sample(t)
    comp = HeaveCompensator(km.mount_height_m, warmup_s=0.0)
    out = []
    for i in range(t.size):
        stamp = t[i] + (86400.0 if i == 100 else 0.0)
        out += comp.add_imu(stamp, d["orientation"][i], d["specific_force"][i])
        out += comp.add_range(t[i] + (86400.0 if i == 200 else 0.0), d["range"][i])
    assert comp.counts["imu_stamp_outlier"] == 1 and comp.counts["range_stamp_outlier"] == 1
    assert "imu_stamp_not_increasing" not in comp.counts
    assert len(out) == t.size - 1  # every range but the outlier
    assert comp.state == "ok"
