"""The deck forecast of an engine prediction: values and stds from the joint heave-pitch
covariance, the model-error scaling of the pitch rate, refilling and pitch-only engines; the
window caller's trust horizon (skill threshold and std check, refreshed once per second)."""

import math
from dataclasses import replace

import numpy as np
import pytest
from engine_fixtures import _push_all, _sea, forrestal_kernel

from ship_motion_predictor.deck.deck_points import JOINT_NAMES, RAMP, TOUCHDOWN
from ship_motion_predictor.deck.forecast import WindowCaller, deck_forecast, motion_forecast
from ship_motion_predictor.deck.landing_window import RED, WindowSettings, assess
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.engine.status import OnlineSkill
from ship_motion_predictor.physics import transfer_function as tfm
from ship_motion_predictor.physics.kernel import heave_kernel
from ship_motion_predictor.physics.units import knots_to_m_s


@pytest.fixture(scope="module")
def preds():
    tf = tfm.forrestal()
    kz = heave_kernel(tf, knots_to_m_s(20.0), 0.0, tf.default_probe_x_m())
    t, eta, _ = _sea(90.0, seed=2)
    eng = StreamingPredictor(forrestal_kernel(), StreamingConfig(method="hybrid"),
                             heave_kernel=kz)
    return _push_all(eng, t, eta)


def test_deck_trajectory_of_a_prediction(preds):
    p = preds[-1]
    assert p.valid
    traj = deck_forecast(p)
    assert traj.names == JOINT_NAMES and traj.positions.shape == (p.horizons_s.size, 6)
    np.testing.assert_array_equal(traj.value("pitch"), p.trajectory_rad)
    np.testing.assert_array_equal(traj.value("heave"), p.heave_trajectory_m)
    for pt in (RAMP, TOUCHDOWN):
        np.testing.assert_allclose(traj.value(f"{pt.name}_z"),
                                   p.heave_trajectory_m - pt.x_m * p.trajectory_rad)
        var = (p.heave_trajectory_std_m ** 2 - 2 * pt.x_m * p.pitch_heave_cov
               + pt.x_m ** 2 * p.trajectory_std_rad ** 2)
        np.testing.assert_allclose(traj.std_of(f"{pt.name}_z") ** 2, var, rtol=1e-9)
        r = p.rate_error  # no measured pitch here: no model-error term, no scaling
        var_v = r.heave_var - 2 * pt.x_m * r.heave_pitch_cov + pt.x_m ** 2 * r.pitch_var
        np.testing.assert_allclose(traj.std_of(f"{pt.name}_vz") ** 2, var_v, rtol=1e-9)
        assert np.all(np.isfinite(traj.std_of(f"{pt.name}_vz")))
    z = traj.value("ramp_z")
    np.testing.assert_allclose(traj.value("ramp_vz")[1:-1], (z[2:] - z[:-2]) / 0.2)


def test_pitch_model_error_scales_the_pitch_rate_variance(preds):
    p = preds[-1]
    inflated = replace(p, trajectory_std_rad=2.0 * p.trajectory_std_rad)
    f, g = motion_forecast(p), motion_forecast(inflated)
    np.testing.assert_allclose(g.error.pitch_var, 4.0 * f.error.pitch_var)
    np.testing.assert_allclose(g.rate_error.pitch_var, 4.0 * f.rate_error.pitch_var,
                               rtol=1e-9)
    np.testing.assert_array_equal(g.rate_error.heave_var, f.rate_error.heave_var)
    np.testing.assert_array_equal(g.error.heave_pitch_cov, f.error.heave_pitch_cov)


def test_a_published_pitch_std_below_the_analytic_keeps_a_covariance_matrix(preds):
    """``adaptive`` publishes the rms of its own errors, which can be below the analytic std:
    the heave-pitch covariance then shrinks with it (its correlation kept), the rate's pitch
    variance stays the analytic one; a larger published std leaves the covariance alone."""
    p = preds[-1]
    for scale in (0.2, 0.5, 2.0):
        q = replace(p, trajectory_std_rad=scale * p.trajectory_std_rad)
        f = motion_forecast(q)
        f.error.check(p.horizons_s.size)  # raised for scale < 1 before
        expect = p.pitch_heave_cov * min(scale, 1.0)
        np.testing.assert_allclose(f.error.heave_pitch_cov, expect, rtol=1e-12)
        np.testing.assert_allclose(f.rate_error.pitch_var,
                                   p.rate_error.pitch_var * max(scale, 1.0) ** 2, rtol=1e-9)
        traj = deck_forecast(q)
        assert np.all(np.isfinite(traj.std_of("ramp_z")))


def test_a_published_heave_std_from_measured_heave_scales_the_heave_rate(preds):
    """The heave std learnt from the measured heave (larger or smaller than the analytic) sets
    the heave variance and, by the same factor, the heave-rate variance; a smaller one shrinks
    the covariances with it (correlation kept), a larger one leaves them alone; the analytic
    one (no measured heave) gives the forecast exactly as before."""
    p = preds[-1]
    base = motion_forecast(p)
    np.testing.assert_array_equal(base.rate_error.heave_var, p.rate_error.heave_var)
    np.testing.assert_array_equal(base.error.heave_pitch_cov, p.pitch_heave_cov)
    for scale in (0.75, 1.5):
        q = replace(p, heave_trajectory_std_m=scale * p.heave_trajectory_std_m)
        f = motion_forecast(q)
        f.error.check(p.horizons_s.size)
        f.rate_error.check(p.horizons_s.size)
        np.testing.assert_allclose(f.error.heave_var, scale ** 2 * p.heave_trajectory_std_m ** 2)
        np.testing.assert_allclose(f.rate_error.heave_var, scale ** 2 * p.rate_error.heave_var,
                                   rtol=1e-9)
        shrink = min(scale, 1.0)
        np.testing.assert_allclose(f.error.heave_pitch_cov, p.pitch_heave_cov * shrink,
                                   rtol=1e-9)
        np.testing.assert_allclose(f.rate_error.heave_pitch_cov,
                                   p.rate_error.heave_pitch_cov * shrink, rtol=1e-9)
        np.testing.assert_array_equal(f.rate_error.pitch_var, base.rate_error.pitch_var)
        assert np.all(np.isfinite(deck_forecast(q).std_of("ramp_vz")))


def test_refilling_prediction_is_nan_and_red(preds):
    p = preds[0]
    assert not p.valid
    traj = deck_forecast(p)
    assert np.isnan(traj.positions).all() and np.isnan(traj.std).all()
    call = assess(traj, WindowSettings(), trust_horizon_s=12.0)
    assert call.state == RED


def test_no_heave_kernel_no_deck_forecast():
    t, eta, _ = _sea(40.0, seed=2)
    p = _push_all(StreamingPredictor(forrestal_kernel(), StreamingConfig(method="kernel")),
                  t, eta)[-1]
    assert p.valid and deck_forecast(p) is None
    assert assess(deck_forecast(p), WindowSettings(), 12.0).reason == "no deck trajectory"
    assert math.isnan(assess(None, WindowSettings(), 12.0).time_to_window_s)


class SkillEngine:
    """An engine stand-in whose online skill is a given one (counts the look-ups)."""

    def __init__(self, skill):
        self.skill = skill
        self.calls = 0

    def online_skill(self, pending=True):
        assert pending is False  # the caller reads only the folded scores
        self.calls += 1
        return self.skill


HS = [0.0, 2.0, 4.0, 6.0, 8.0, 10.0]


def skill(err):
    return OnlineSkill(HS, [0.1, 0.2, 0.3, 0.35, 0.4, 0.45], rms_error_rad=err,
                       stated_std_rad=[1.0] * 6, model_error_std_rad=[0.0] * 6,
                       samples=[500] * 6)


def test_trust_needs_skill_and_a_std_that_covers_the_error():
    calibrated = SkillEngine(skill([1.0] * 6))
    assert WindowCaller().trust(calibrated, 0.0) == 10.0
    assert WindowCaller(trust_threshold=0.32).trust(calibrated, 0.0) == 4.0
    too_small = SkillEngine(skill([1.0, 1.1, 1.19, 1.3, 1.0, 1.0]))  # 1.3 > 1.2 at 6 s
    assert WindowCaller().trust(too_small, 0.0) == 4.0
    assert WindowCaller(max_std_ratio=None).trust(too_small, 0.0) == 10.0
    assert WindowCaller(max_std_ratio=1.5).trust(too_small, 0.0) == 10.0


def test_trust_is_refreshed_once_per_second_of_data():
    engine = SkillEngine(skill([1.0] * 6))
    caller = WindowCaller()
    assert caller.trust(engine, 100.0) == 10.0
    engine.skill = skill([2.0] * 6)  # the std no longer covers any horizon
    assert caller.trust(engine, 100.9) == 10.0 and engine.calls == 1
    assert caller.trust(engine, 101.0) == 0.0 and engine.calls == 2


def test_a_heave_std_below_the_analytic_keeps_a_covariance(preds):
    """Method radar publishes a heave std below the analytic one: the heave-pitch covariance
    shrinks with it (correlation kept), so the deck trajectory exists."""
    p = preds[-1]
    lower = replace(p, heave_trajectory_std_m=0.3 * p.heave_trajectory_std_m)
    f, g = motion_forecast(p), motion_forecast(lower)
    np.testing.assert_allclose(g.error.heave_pitch_cov, 0.3 * f.error.heave_pitch_cov,
                               rtol=1e-9)
    assert np.all(np.abs(g.error.heave_pitch_cov)
                  <= np.sqrt(g.error.heave_var * g.error.pitch_var) * (1 + 1e-12))
    assert deck_forecast(lower) is not None
