"""Heave through K_z (Eqs. 29-32) and the joint heave-pitch error covariance of the engine."""

import math

import numpy as np
import pytest
from engine_fixtures import DT, _push_all, _sea, forrestal_kernel
from test_engine import _OracleForecaster

from ship_motion_predictor.deck.deck_points import RAMP
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.engine.replay import RawHistory, replay
from ship_motion_predictor.engine.setup import EngineSetup, make_engine
from ship_motion_predictor.physics import transfer_function as tfm
from ship_motion_predictor.physics.kernel import heave_kernel, motion_kernel, pitch_kernel
from ship_motion_predictor.physics.units import knots_to_m_s
from ship_motion_predictor.sim.simulator import TrialConfig, simulate


def _k_z():
    tf = tfm.forrestal()
    return heave_kernel(tf, knots_to_m_s(20.0), 0.0, tf.default_probe_x_m())


@pytest.fixture(scope="module")
def quiet_trial():
    """SS6, 20 kn, head seas, long-crested, no probe noise, 15 min."""
    return simulate(TrialConfig(noise_m=0.0, duration_s=900.0, seed=3))


def _setup(trial, **config):
    return EngineSetup(transfer_function=trial.sea.tf, speed_m_s=trial.config.speed_m_s,
                       heading_rad=trial.config.heading_rad, probe_x_m=trial.sea.probe_x_m,
                       config=StreamingConfig(**config))


_CACHE = {}


def _predictions(trial, **config):
    """The valid predictions (100 s in, 12 s before the end) of the engine over ``trial``
    (cached per trial and settings)."""
    key = (id(trial), tuple(sorted(config.items())))
    if key not in _CACHE:
        _CACHE[key] = _run(trial, **config)
    return _CACHE[key]


def _run(trial, **config):
    engine = make_engine(_setup(trial, **config))
    preds = []
    replay(engine, RawHistory(trial.t_s, trial["eta_probe"], np.zeros(0), np.zeros(0)),
           preds.append)
    t0 = trial.t_s[0] + 100.0
    return [p for p in preds if p.valid and t0 <= p.stamp_s <= trial.t_s[-1] - 12.0]


def test_pitch_kernel_is_the_motion_kernel_of_pitch():
    tf = tfm.forrestal()
    a = pitch_kernel(tf, 10.0, 0.3, 166.0)
    b = motion_kernel(tf, "pitch", 10.0, 0.3, 166.0)
    t = np.linspace(-10, 50, 301)
    np.testing.assert_array_equal(a(t), b(t))
    assert a.motion == "pitch" and heave_kernel(tf, 10.0, 0.3, 166.0).motion == "heave"
    with pytest.raises(ValueError, match="motion"):
        motion_kernel(tf, "roll", 10.0, 0.0, 166.0)


def test_heave_kernel_area_is_the_long_wave_response():
    # sum K_z dt over all t = T_z(w_e -> 0) = 1: the ship rides on long waves (a wrong
    # factor of 2 pi, a ramp to 0 below the table or a pitch column would break it)
    k = _k_z()
    t = np.arange(-200.0, 300.0, 0.1)
    assert k(t).sum() * 0.1 == pytest.approx(1.0, abs=2e-3)
    frac = k.energy_fractions(0.0)
    assert frac.beyond_effective_length < 0.01  # tau_e = 36 s holds for heave too


def test_two_sided_heave_convolution_reproduces_the_simulated_heave(quiet_trial):
    """Eq. (29): z(t) = sum_s K_z(s) dt eta_m(t - s) over all s (non-causal part too)."""
    tr = quiet_trial
    k = heave_kernel(tr.sea.tf, tr.config.speed_m_s, 0.0, tr.sea.probe_x_m)
    s = np.arange(-60.0, 80.0, DT)
    w = k(s) * DT
    full = np.convolve(tr["eta_probe"], w)[600:600 + tr.t_s.size]  # s[0] = -60 s = 600 steps
    sl = slice(1000, tr.t_s.size - 1000)
    err = full[sl] - tr["heave"][sl]
    assert np.sqrt(np.mean(err ** 2)) < 0.01 * np.std(tr["heave"][sl])


def test_engine_heave_at_zero_horizon_against_the_simulator(quiet_trial):
    """The truncated K_z (Eq. 39 at T = 0) on a noise-free trial: close to the simulator's
    heave, and its error as large as the analytic std says (the dropped non-causal part)."""
    tr = quiet_trial
    preds = _predictions(tr, method="kernel", model_error_fraction=0.0)
    st = np.array([p.stamp_s for p in preds])
    z = np.array([p.heave_trajectory_m[0] for p in preds])
    truth = np.interp(st, tr.t_s, tr["heave"])
    err = z - truth
    assert np.corrcoef(z, truth)[0, 1] > 0.9
    assert np.sqrt(np.mean(err ** 2)) < 0.45 * np.std(truth)
    stated = np.sqrt(np.mean([p.heave_trajectory_std_m[0] ** 2 for p in preds]))
    assert stated / np.sqrt(np.mean(err ** 2)) == pytest.approx(1.0, abs=0.25)
    assert all(p.heave_m == p.heave_trajectory_m[60] for p in preds[:50])


def _ramp_errors(trial, preds):
    """Per prediction and horizon: ramp displacement error, its stated variance; ramp
    velocity error (finite differences over h, as deck_trajectory) and its stated variance."""
    x = RAMP.x_m
    st = np.array([p.stamp_s for p in preds])
    tt = st[:, None] + np.arange(preds[0].horizons_s.size) * DT
    z = np.array([p.heave_trajectory_m for p in preds])
    th = np.array([p.trajectory_rad for p in preds])
    ramp = z - x * th
    true = np.interp(tt, trial.t_s, trial["heave"]) - x * np.interp(tt, trial.t_s,
                                                                     trial["pitch"])
    true_v = (np.interp(tt, trial.t_s, trial["heave_rate"])
              - x * np.interp(tt, trial.t_s, trial["pitch_rate"]))
    var = np.array([p.heave_trajectory_std_m ** 2 - 2 * x * p.pitch_heave_cov
                    + x ** 2 * p.trajectory_std_rad ** 2 for p in preds])
    r = [p.rate_error for p in preds]
    var_v = np.array([e.heave_var - 2 * x * e.heave_pitch_cov + x ** 2 * e.pitch_var for e in r])
    return ramp - true, var, np.gradient(ramp, DT, axis=1, edge_order=2) - true_v, var_v


@pytest.mark.parametrize("method", ["kernel", "hybrid"])
def test_ramp_variance_from_the_joint_covariance_matches_its_errors(quiet_trial, method):
    """var(z - x theta) = var_z - 2 x cov + x^2 var_theta against the empirical error
    variance of the ramp's displacement and velocity (x = -150.9 m)."""
    preds = _predictions(quiet_trial, method=method, model_error_fraction=0.0)
    e, var, ev, var_v = _ramp_errors(quiet_trial, preds)
    ratio = np.sqrt(var.mean(axis=0) / np.mean(e ** 2, axis=0))
    ratio_v = np.sqrt(var_v.mean(axis=0) / np.mean(ev ** 2, axis=0))
    tol = 0.1 if method == "kernel" else 0.15
    for T in (6.0, 8.0, 10.0, 12.0):  # horizons where the ramp error is not a cancellation
        i = int(round(T / DT))
        assert ratio[i] == pytest.approx(1.0, abs=tol), (T, ratio[i])
        assert ratio_v[i] == pytest.approx(1.0, abs=tol), (T, ratio_v[i])
    # short horizons: heave and pitch errors nearly cancel at the ramp (correlation ~ -0.96);
    # the stated std stays on the safe side there and within 45 %
    assert np.all((ratio > 0.85) & (ratio < 1.45)) and np.all((ratio_v > 0.85) & (ratio_v < 1.45))


def test_joint_covariance_is_a_covariance_and_pitch_std_as_without_heave(quiet_trial):
    preds = _predictions(quiet_trial, method="hybrid", model_error_fraction=0.0)
    for p in preds[::200]:
        for c in (p.analytic_error, p.rate_error):
            assert np.all(np.abs(c.heave_pitch_cov) <= np.sqrt(c.heave_var * c.pitch_var))
            assert np.all(c.heave_var > 0) and np.all(c.pitch_var > 0)
        np.testing.assert_allclose(p.analytic_error.pitch_var, p.trajectory_std_rad ** 2,
                                   rtol=1e-12)  # no measured pitch: std = analytic
        np.testing.assert_array_equal(p.pitch_heave_cov, p.analytic_error.heave_pitch_cov)
        assert math.isfinite(p.heave_std_m) and p.heave_std_m == p.heave_trajectory_std_m[60]


@pytest.mark.parametrize("method", ["kernel", "hybrid"])
def test_pitch_is_bit_identical_with_and_without_heave(method):
    """Heave is a second set of weight rows on the same window and state: pitch, its std
    (model-error term included) and the online skill do not change."""
    t, eta, pitch = _sea(400.0, seed=5)
    k, kz = forrestal_kernel(), _k_z()
    out = []
    for hk in (None, kz):
        eng = StreamingPredictor(k, StreamingConfig(method=method, residual_min_samples=50),
                                 heave_kernel=hk)
        preds = []
        for ti, ei, pi in zip(t, eta, pitch):
            preds += eng.push(ti, ei)
            eng.push_pitch(ti, pi)
        out.append((preds, eng.online_skill()))
    (a, sa), (b, sb) = out
    assert [p.valid for p in a] == [p.valid for p in b] and sum(p.valid for p in a) > 3000
    np.testing.assert_array_equal([p.trajectory_rad for p in a], [p.trajectory_rad for p in b])
    np.testing.assert_array_equal([p.trajectory_std_rad for p in a],
                                  [p.trajectory_std_rad for p in b])
    assert sa == sb or np.array_equal(np.array(sa.rms_error_rad, float),
                                      np.array(sb.rms_error_rad, float), equal_nan=True)
    assert a[-1].heave_m is None and a[-1].rate_error is None
    assert b[-1].heave_trajectory_m.shape == b[-1].trajectory_rad.shape
    refill = b[0]
    assert not refill.valid and math.isnan(refill.heave_m)
    assert np.isnan(refill.heave_trajectory_m).all() and refill.rate_error is None


@pytest.mark.parametrize("noncausal", [True, False])
def test_hybrid_heave_with_perfect_forecast_is_the_full_k_z(noncausal):
    """The forecast term of heave uses the same Kalman state as pitch (C_z = W_f,z G); by
    default it also applies K_z(-5 s < s < 0) to the forecast (``heave_forecast_noncausal``:
    K_z's non-causal part is large), else the causal K_z as pitch."""
    t, eta, _ = _sea(80.0, seed=3)
    kz = _k_z()
    eng = StreamingPredictor(forrestal_kernel(), StreamingConfig(
        method="hybrid", heave_forecast_noncausal=noncausal), heave_kernel=kz)
    real = eng.forecaster
    oracle = _OracleForecaster(np.concatenate([eta, np.zeros(200)]), real.n_fine, real.n_cov)
    eng.forecaster = eng.work.forecaster = oracle  # the engine and its background work
    preds = _push_all(eng, t[:600], eta[:600])
    n, n_nc = int(round(36.0 / DT)), int(round(5.0 / DT)) if noncausal else 0
    for k in (400, 599):
        for h in (0, 30, 60):  # h + n_nc <= n_fine: the whole non-causal span is forecast
            s = np.arange(-n_nc, h + n)
            full = (kz(s * DT) * DT) @ eta[k + h - s]
            assert preds[k].heave_trajectory_m[h] == pytest.approx(full, rel=1e-9, abs=1e-13)


def test_reconfigure_keeps_heave_and_a_new_kernel_alone_drops_it():
    t, eta, _ = _sea(60.0, seed=6)
    tf = tfm.forrestal()
    eng = StreamingPredictor(forrestal_kernel(), StreamingConfig(method="kernel"),
                             heave_kernel=_k_z())
    _push_all(eng, t[:400], eta[:400])
    eng.reconfigure(horizon_s=3.0, method="hybrid")
    assert eng.heave_kernel is not None
    p = eng.push(t[400], eta[400])[0]
    assert p.valid and p.heave_m == p.heave_trajectory_m[30]
    v30 = knots_to_m_s(30.0)
    eng.reconfigure(kernel=pitch_kernel(tf, v30, 0.0, tf.default_probe_x_m()))
    assert eng.heave_kernel is None and eng.push(t[401], eta[401])[0].heave_m is None
    kz30 = heave_kernel(tf, v30, 0.0, tf.default_probe_x_m())
    eng.reconfigure(kernel=pitch_kernel(tf, v30, 0.0, tf.default_probe_x_m()), heave_kernel=kz30)
    assert eng.heave_kernel is kz30 and eng.push(t[402], eta[402])[0].heave_m is not None
