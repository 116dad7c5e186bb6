"""Heave scored online against the measured heave (engine/motion_residuals.py): exact scores
with the sensor's error variance taken out, the signed model-error term and its floor, pitch
untouched (bit-identical with and without heave), the analytic heave std kept exactly
without a measured heave, live (sample by sample, as the node) = replay, and the heave std's
calibration on a short-crested trial."""

import math
from dataclasses import replace

import numpy as np
import pytest
from engine_fixtures import feed_as_the_node, measured_heave, run_trial

from ship_motion_predictor.app.evaluation import heave_score
from ship_motion_predictor.app.ship_record import ShipRecord
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.motion_residuals import HEAVE_COUNTERS
from ship_motion_predictor.engine.residuals import OnlineResiduals
from ship_motion_predictor.engine.setup import EngineSetup, make_engine
from ship_motion_predictor.sim.mru import MRU5_BIAS_M_S2, MRU5_NOISE_DENSITY
from ship_motion_predictor.sim.simulator import TrialConfig, simulate

DT = 0.1


def _residuals(floor, n_h=3):
    cfg = StreamingConfig(residual_time_constant_s=1e12, residual_min_samples=5,
                          pitch_max_lag_s=0.0)
    counters = {k: 0 for k in HEAVE_COUNTERS}
    return OnlineResiduals(cfg, n_h, counters, names=HEAVE_COUNTERS,
                           shrink_floor=floor), counters


@pytest.mark.parametrize("error_std", [0.6, 2.0])
def test_scores_take_out_the_sensor_variance_and_the_term_is_signed_with_a_floor(error_std):
    """Predictions of variance v = 1 scored against a measurement of stated error variance
    r = 0.1: the term is E[e^2 - r] - E[v] exactly (negative for small errors), the published
    variance max(v + term, 0.5 v); the pitch rule (no floor) clips the term at 0."""
    rng = np.random.default_rng(3)
    n, n_h, r = 400, 3, 0.1
    y = rng.normal(0.0, 1.0, n)  # the measured values of grid instants 0..n-1
    traj = np.array([[y[min(k + h, n - 1)] + error_std * rng.normal() for h in range(n_h)]
                     for k in range(n)])
    var, std = np.ones(n_h), np.ones(n_h)
    for floor in (0.5, None):
        res, counters = _residuals(floor)
        for k in range(n):
            res.fold(k)
            res.keep(k, traj[k], var, std)
            res.push_pitch(k * DT, y[k], r)
        assert counters["heave_received"] == n and counters["heave_scored"] == n
        res.fold(n + 1)
        for h in range(n_h):
            e = traj[:n - h, h] - y[h:]
            term = np.mean(e ** 2 - r) - 1.0
            want = term if floor is not None else max(term, 0.0)
            assert res.model_err[h] == pytest.approx(want, rel=1e-6, abs=1e-9)
            sk = res.online_skill(np.arange(n_h) * DT)
            assert sk.rms_error_rad[h] == pytest.approx(math.sqrt(np.mean(e ** 2 - r)), rel=1e-6)
            assert sk.model_error_std_rad[h] == pytest.approx(
                math.copysign(math.sqrt(abs(want)), want), rel=1e-6)
        pub = res.published_std(var, std)
        if floor is None:
            want = np.sqrt(var + np.maximum(res.model_err, 0.0))
        else:
            want = np.sqrt(np.maximum(var + res.model_err, 0.5 * var))
        np.testing.assert_allclose(pub, want, rtol=1e-12)
        if error_std < 1.0:  # small errors: the term shrinks the std, to the floor here
            assert np.all(res.model_err < -0.5) == (floor is not None)
            assert np.allclose(pub, math.sqrt(0.5) if floor is not None else 1.0)
        else:
            assert np.all(pub > 1.7)  # sqrt(1 + 4 - 0.1 - 1) = 1.97 expected


def test_bad_heave_samples_are_counted_never_scored():
    res, counters = _residuals(0.5)
    res.keep(0, np.zeros(3), np.ones(3), np.ones(3))
    assert res.push_pitch(0.0, 0.1, 0.01) == 1
    for t, z, r in ((0.0, 0.2, 0.0), (0.1, math.nan, 0.0), (math.inf, 0.0, 0.0),
                    (0.2, 0.0, math.nan)):
        assert res.push_pitch(t, z, r) == 0
    assert counters["heave_rejected"] == 4 and counters["heave_scored"] == 1


@pytest.fixture(scope="module")
def trial():
    """SS6, 20 kn, head seas, short-crested s = 2, 5 cm probe noise, an MRU 5 accelerometer
    (noise and bias), 15 min."""
    return simulate(TrialConfig(spreading_s=2.0, noise_m=0.05, duration_s=900.0, seed=11,
                                imu_accel_noise_density=MRU5_NOISE_DENSITY,
                                imu_accel_bias_m_s2=MRU5_BIAS_M_S2))


def _setup(trial, method="hybrid"):
    return EngineSetup(transfer_function=trial.sea.tf, speed_m_s=trial.config.speed_m_s,
                       heading_rad=trial.config.heading_rad, probe_x_m=trial.sea.probe_x_m,
                       config=StreamingConfig(method=method)).resolved()


def _run(trial, ship, method="hybrid"):
    return run_trial(make_engine(_setup(trial, method)), trial, ship)


@pytest.fixture(scope="module")
def runs(trial):
    return {"without": _run(trial, ShipRecord()), "with": _run(trial, measured_heave(trial))}


def test_pitch_bit_identical_and_heave_std_analytic_without_measured_heave(runs):
    (s0, tr0, sd0, v0), p0, e0 = runs["without"]
    (s1, tr1, sd1, v1), p1, e1 = runs["with"]
    for a, b in ((s0, s1), (tr0, tr1), (sd0, sd1), (v0, v1)):
        np.testing.assert_array_equal(a, b)  # pitch: values and stds bit for bit
    assert e0.counters["pitch_scored"] == e1.counters["pitch_scored"] > 0
    assert e0.counters["heave_received"] == 0 and e1.counters["heave_scored"] > 3000
    valid = [i for i, p in enumerate(p0) if p.valid and p.heave_trajectory_m is not None]
    assert len(valid) > 5000
    changed = 0
    for i in valid:
        a, b = p0[i], p1[i]
        np.testing.assert_array_equal(a.heave_trajectory_m, b.heave_trajectory_m)
        # without measured heave: exactly the analytic std (the engine's before)
        np.testing.assert_array_equal(a.heave_trajectory_std_m,
                                      np.sqrt(a.analytic_error.heave_var))
        assert a.heave_std_m == a.heave_trajectory_std_m[60]
        changed += not np.array_equal(a.heave_trajectory_std_m, b.heave_trajectory_std_m)
    assert changed > 3000  # with it: the learnt term, from the first ~300 s settled on


def test_live_sample_by_sample_equals_replay(trial, runs):
    """The node's order (per IMU sample: pitch, then ImuHeave's heave) gives the heave std and
    skill of the offline replay (RawHistory) bit for bit."""
    engine = make_engine(_setup(trial))
    preds = feed_as_the_node(engine, trial)
    _, offline, e1 = runs["with"]
    assert len(preds) == len(offline)
    for a, b in zip(preds, offline):
        if a.valid and a.heave_trajectory_std_m is not None:
            np.testing.assert_array_equal(a.heave_trajectory_std_m, b.heave_trajectory_std_m)
    assert engine.residuals.heave.online_skill(engine.horizons_s) == \
        e1.residuals.heave.online_skill(e1.horizons_s)
    st = engine.status().heave_skill
    assert st.samples == e1.status().heave_skill.samples > 3000


def test_heave_std_calibrated_on_a_short_crested_trial(trial, runs):
    """The analytic heave std (long-crested assumption) is far too narrow at s = 2: fed the
    measured heave, 1/2-sigma coverage against the true heave comes near 68/95 % at 0-9 s
    once the sensor has settled and the term has its samples (scored from 450 s)."""
    hs = [0.0, 3.0, 6.0, 9.0]
    cov = {}
    for name, ((stamps, _, _, valid), preds, engine) in runs.items():
        z = np.array([p.heave_trajectory_m for p in preds])
        zs = np.array([p.heave_trajectory_std_m for p in preds])
        r = heave_score(stamps, z, valid, hs, trial.t_s, trial["heave"], engine.config,
                        float(trial.t_s[0]), zs, score_from_s=450.0)
        cov[name] = (np.array(r["heave_coverage_1sigma"]), np.array(r["heave_coverage_2sigma"]))
    c1, c2 = cov["with"]
    assert np.all(np.abs(c1 - 0.68) <= 0.08) and np.all(np.abs(c2 - 0.95) <= 0.04), (c1, c2)
    assert np.all(cov["without"][0][:3] < 0.5) and cov["without"][1][0] < 0.7  # the problem


def test_heave_shrink_floor_is_checked():
    with pytest.raises(ValueError, match="heave_shrink_floor"):
        replace(StreamingConfig(), heave_shrink_floor=0.0)
