"""Deck points: positions, z - x theta, grid velocity, and the std from the joint covariance."""

import math

import numpy as np
import pytest

from ship_motion_predictor.deck.deck_points import (
    DEFAULT_POINTS,
    FORRESTAL_LENGTH_M,
    GLIDE_SLOPE_RAD,
    JOINT_NAMES,
    RAMP,
    RAMP_TO_TOUCHDOWN_M,
    TOUCHDOWN,
    DeckPoint,
    JointCovariance,
    MotionForecast,
    deck_trajectory,
    grid_derivative,
    mean_frequency,
    point_motion,
)
from ship_motion_predictor.physics.units import FOOT_M

DT = 0.1
H = np.arange(0, 121) * DT  # 0 .. 12 s


def _cov(n, vz=0.0, vth=0.0, c=0.0):
    return JointCovariance(np.full(n, vz), np.full(n, vth), np.full(n, c))


def test_default_points_are_aft_and_ordered():
    assert RAMP.x_m == pytest.approx(-0.5 * FORRESTAL_LENGTH_M) == pytest.approx(-150.9)
    assert RAMP.x_m < TOUCHDOWN.x_m < 0
    # 230 ft up a 9-degree angled deck: 69.2 m forward of the ramp along the keel
    assert TOUCHDOWN.x_m - RAMP.x_m == pytest.approx(230 * FOOT_M * math.cos(math.radians(9)))
    assert TOUCHDOWN.x_m == pytest.approx(-81.66, abs=0.01)
    # the 14.1 ft nominal hook-to-ramp clearance is 230 ft at the 3.5 deg glide slope
    assert RAMP_TO_TOUCHDOWN_M * math.tan(GLIDE_SLOPE_RAD) / FOOT_M == pytest.approx(14.1, abs=0.1)


def test_bow_down_pitch_raises_the_ramp_and_lowers_the_bow():
    theta = 0.01  # rad, bow down (REP-103)
    assert point_motion(0.0, theta, RAMP.x_m) == pytest.approx(1.509)
    assert point_motion(0.0, theta, 100.0) == pytest.approx(-1.0)
    assert point_motion(0.5, 0.0, RAMP.x_m) == pytest.approx(0.5)  # heave moves every point


def test_joint_names_match_the_topic_contract():
    n = H.size
    f = MotionForecast(H, np.zeros(n), np.zeros(n), _cov(n), _cov(n))
    traj = deck_trajectory(f)
    assert traj.names == JOINT_NAMES == (
        "pitch", "heave", "ramp_z", "touchdown_z", "ramp_vz", "touchdown_vz")
    assert traj.positions.shape == traj.std.shape == (n, 6)


def test_sine_motion_displacement_and_velocity():
    """Heave A sin(w t), pitch B sin(w t + phi): exact z_p; the grid velocity within its
    second-order truncation error (a first-order difference would be off by ~w dt / 2 = 3 %)."""
    w, a, b, phi = 0.7, 1.5, math.radians(1.2), 0.8
    t0 = 3.3
    z = a * np.sin(w * (t0 + H))
    th = b * np.sin(w * (t0 + H) + phi)
    n = H.size
    traj = deck_trajectory(MotionForecast(H, z, th, _cov(n)), error_mean_frequency_rad_s=w)
    for p in DEFAULT_POINTS:
        zp = a * np.sin(w * (t0 + H)) - p.x_m * b * np.sin(w * (t0 + H) + phi)
        wp = a * w * np.cos(w * (t0 + H)) - p.x_m * b * w * np.cos(w * (t0 + H) + phi)
        np.testing.assert_allclose(traj.value(f"{p.name}_z"), zp, rtol=0, atol=1e-12)
        amp = float(np.abs(wp).max())
        err = np.abs(traj.value(f"{p.name}_vz") - wp)
        assert err[1:-1].max() < 1.2 * (w * DT) ** 2 / 6 * amp  # central differences
        assert err.max() < 1.2 * (w * DT) ** 2 / 3 * amp  # one-sided 2nd order at the ends
    np.testing.assert_allclose(traj.value("pitch"), th)
    np.testing.assert_allclose(traj.value("heave"), z)


def test_point_std_from_the_joint_covariance():
    vz, vth, c = 0.04, (0.002) ** 2, 0.5 * math.sqrt(0.04 * 0.002**2)
    n = H.size
    traj = deck_trajectory(MotionForecast(H, np.zeros(n), np.zeros(n), _cov(n, vz, vth, c)))
    for p in DEFAULT_POINTS:
        a = np.array([1.0, -p.x_m])
        C = np.array([[vz, c], [c, vth]])
        expect = math.sqrt(a @ C @ a)  # var(z - x theta) = a^T C a
        np.testing.assert_allclose(traj.std_of(f"{p.name}_z"), expect, rtol=1e-12)
    # aft point, positive heave-pitch correlation: larger than the uncorrelated std
    uncorrelated = math.sqrt(vz + RAMP.x_m**2 * vth)
    assert traj.std_of("ramp_z")[0] > uncorrelated * 1.05
    np.testing.assert_allclose(traj.std_of("pitch"), math.sqrt(vth))
    np.testing.assert_allclose(traj.std_of("heave"), math.sqrt(vz))


def test_point_variance_matches_monte_carlo():
    rng = np.random.default_rng(3)
    C = np.array([[0.09, -0.0004], [-0.0004, 4e-6]])
    s = rng.multivariate_normal([0, 0], C, size=400_000)
    for x in (RAMP.x_m, TOUCHDOWN.x_m, 60.0):
        mc = np.var(s[:, 0] - x * s[:, 1])
        cov = JointCovariance(np.array([C[0, 0]]), np.array([C[1, 1]]), np.array([C[0, 1]]))
        assert cov.point_variance(x)[0] == pytest.approx(mc, rel=0.01)


def test_not_a_covariance_is_refused():
    n = H.size
    with pytest.raises(ValueError, match="covariance"):
        deck_trajectory(MotionForecast(H, np.zeros(n), np.zeros(n), _cov(n, 1.0, 1.0, 1.01)))
    with pytest.raises(ValueError, match="uniform"):
        h = H.copy()
        h[5] += 0.01
        deck_trajectory(MotionForecast(h, np.zeros(n), np.zeros(n), _cov(n)))


def test_velocity_std_sources():
    n = H.size
    err, rate = _cov(n, 0.01, 1e-6, 0.0), _cov(n, 0.02, 4e-6, 1e-5)
    with_rate = deck_trajectory(MotionForecast(H, np.zeros(n), np.zeros(n), err, rate))
    x = RAMP.x_m
    np.testing.assert_allclose(with_rate.std_of("ramp_vz"),
                               math.sqrt(0.02 - 2 * x * 1e-5 + x * x * 4e-6))
    w = 0.6
    by_freq = deck_trajectory(MotionForecast(H, np.zeros(n), np.zeros(n), err),
                              error_mean_frequency_rad_s=w)
    np.testing.assert_allclose(by_freq.std_of("ramp_vz"), w * by_freq.std_of("ramp_z"))
    unknown = deck_trajectory(MotionForecast(H, np.zeros(n), np.zeros(n), err))
    assert np.all(np.isnan(unknown.std_of("touchdown_vz")))


def test_mean_frequency():
    t = np.arange(0, 36 * 20, DT)  # whole periods of both components
    w1, w2, a1, a2 = 2 * math.pi / 9, 2 * math.pi / 12, 1.0, 0.7
    x = a1 * np.sin(w1 * t) + a2 * np.cos(w2 * t + 0.3)
    expect = math.sqrt((a1**2 * w1**2 + a2**2 * w2**2) / (a1**2 + a2**2))
    assert mean_frequency(x, DT) == pytest.approx(expect, rel=2e-3)
    assert math.isnan(mean_frequency(np.ones(10), DT))


def test_grid_derivative_short_inputs():
    assert np.all(np.isnan(grid_derivative([1.0], DT)))
    np.testing.assert_allclose(grid_derivative([0.0, 1.0], 0.5), [2.0, 2.0])


def test_custom_points():
    n = H.size
    f = MotionForecast(H, np.ones(n), np.full(n, 0.01), _cov(n))
    traj = deck_trajectory(f, points=(DeckPoint("bow", 150.0),))
    assert traj.names == ("pitch", "heave", "bow_z", "bow_vz")
    np.testing.assert_allclose(traj.value("bow_z"), 1.0 - 1.5)
