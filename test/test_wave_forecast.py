"""Kalman/AR wave extrapolation (ship_motion_predictor.engine.wave_forecast)."""

import numpy as np
import pytest

from ship_motion_predictor.engine import wave_forecast
from ship_motion_predictor.engine.wave_forecast import (
    KalmanWaveForecaster,
    WaveForecastConfig,
    autocovariance,
    build_state_space,
    burg,
    burg_segments,
    fit_ar_model,
    fpe_factor,
    noise_floor_variance,
)
from ship_motion_predictor.physics.wave_spectrum import SEA_STATES
from ship_motion_predictor.sim.simulator import TrialConfig, simulate


def _run(eta, config, dt=0.1):
    """Feed a uniform record; return the forecaster and its forecasts at every step."""
    fc = KalmanWaveForecaster(dt, config)
    means = {}
    for k in range(eta.size):
        fc.step(eta[k], lambda n, k=k, eta=eta: eta[max(0, k - n + 1):k + 1])
        if fc.ready:
            means[k] = fc.forecast()
    return fc, means


def test_burg_recovers_ar2():
    rng = np.random.default_rng(0)
    a_true = np.array([1.6, -0.8])
    e = rng.standard_normal(20000)
    x = np.zeros_like(e)
    for t in range(2, x.size):
        x[t] = a_true @ x[t - 2:t][::-1] + e[t]
    a, q = burg(x, 2)
    np.testing.assert_allclose(a, a_true, atol=0.02)
    assert q == pytest.approx(1.0, rel=0.05)


def test_two_sinusoids_forecast_near_exact_several_seconds_out():
    dt = 0.1
    t = np.arange(0, 400, dt)
    eta = 0.8 * np.cos(0.7 * t + 0.3) + 0.5 * np.cos(1.13 * t + 1.0)
    fc, means = _run(eta, WaveForecastConfig())
    assert fc.refits >= 10  # refitted periodically (every 20 s after the first fit)
    worst = 0.0
    for k in range(1500, eta.size - 121, 37):
        mean, std = means[k]
        for lead_s in (2.0, 4.0, 6.0, 8.0):
            m = int(round(lead_s / dt))
            worst = max(worst, abs(mean[m - 1] - eta[k + m]))
    assert worst < 0.01  # m, against amplitudes 0.8 + 0.5


def test_forecast_error_std_matches_observed_error_on_ar_process():
    """On data that is exactly AR on the coarse step, the model std is the true error std."""
    rng = np.random.default_rng(1)
    d, dt = 5, 0.1
    n_c = 6000
    x = np.zeros(n_c)
    e = rng.standard_normal(n_c)
    for t in range(2, n_c):  # AR(2) resonance of period ~8 s on the 0.5 s step
        x[t] = 1.8 * np.cos(2 * np.pi / 16) * x[t - 1] - 0.9 * x[t - 2] + e[t]
    fine = np.interp(np.arange(n_c * d) * dt, np.arange(n_c) * d * dt, x)
    cfg = WaveForecastConfig(order=8, measurement_noise_m=0.0)
    fc = KalmanWaveForecaster(dt, cfg)
    errs, stds = [], []
    for k in range(fine.size - 40):
        fc.step(fine[k], lambda n, k=k: fine[max(0, k - n + 1):k + 1])
        if fc.ready and k > 3000 and k % d == 0 and k % 7 == 0:
            mean, std = fc.forecast()
            errs.append(mean[19] - fine[k + 20])  # 2 s = 4 coarse steps
            stds.append(std[19])
    ratio = np.sqrt(np.mean(np.square(errs))) / np.mean(stds)
    assert 0.85 < ratio < 1.15


def test_noise_floor_and_autocovariance():
    rng = np.random.default_rng(2)
    dt = 0.1
    t = np.arange(0, 300, dt)
    x = np.cos(0.8 * t) + 0.05 * rng.standard_normal(t.size)
    assert noise_floor_variance(x, dt, 3.0) == pytest.approx(0.05 ** 2, rel=0.15)
    r = autocovariance(x, 100)
    assert r[0] == pytest.approx(np.var(x), rel=1e-9)
    assert r[int(round(np.pi / 0.8 / dt))] == pytest.approx(-0.5, abs=0.05)  # half period


def test_state_space_gain_reproduces_ar_recursion():
    """G rows H F^l interpolated: on the coarse leads it is the AR recursion exactly."""
    a = np.array([1.2, -0.5, 0.1])
    ss = build_state_space(a, 1.0, 0.0, 5, 60, 60)
    x = np.array([0.3, -0.2, 0.5])
    hist = list(x[::-1])
    for _ in range(12):
        hist.append(a @ np.array(hist[-3:][::-1]))
    coarse = np.array(hist[3:])
    np.testing.assert_allclose(ss.gain[4::5] @ x, coarse, rtol=1e-12, atol=1e-12)


def test_reset_forgets_model_and_refits():
    dt = 0.1
    t = np.arange(0, 100, dt)
    eta = np.cos(0.7 * t)
    fc, _ = _run(eta, WaveForecastConfig())
    assert fc.ready
    fc.reset()
    assert not fc.ready
    with pytest.raises(RuntimeError):
        fc.forecast()


def test_burg_segments_pools_and_reduces_to_burg():
    rng = np.random.default_rng(3)
    x = rng.standard_normal(500)
    a1, q1 = burg(x, 4)
    a2, q2 = burg_segments([x], 4)
    np.testing.assert_array_equal(a1, a2)
    assert q1 == q2
    a_true = np.array([1.6, -0.8])
    segs = []
    for _s in range(4):  # four short records of one AR(2) process
        e = rng.standard_normal(3000)
        y = np.zeros_like(e)
        for t in range(2, y.size):
            y[t] = a_true @ y[t - 2:t][::-1] + e[t]
        segs.append(y)
    a, q = burg_segments(segs, 2)
    np.testing.assert_allclose(a, a_true, atol=0.02)
    assert q == pytest.approx(1.0, rel=0.05)


def test_upsampled_input_forecast_does_not_depend_on_phase():
    """A 2.5 Hz record interpolated onto a 0.2 s grid (decimation 2): half the grid samples
    are interpolated.  The pooled fit makes the forecast equally good whichever phase the
    refits fall on (a single-phase fit on the interpolated samples was about twice worse)."""
    rng = np.random.default_rng(4)
    w = np.sort(rng.uniform(0.8, 2.5, 200))
    a = np.sqrt(2 * 1e-3 / w ** 4)
    ph = rng.uniform(0, 2 * np.pi, w.size)
    t_raw = np.arange(0, 1200, 0.4)
    raw = np.cos(np.outer(t_raw, w) + ph) @ a + 0.005 * rng.standard_normal(t_raw.size)
    fine = np.interp(np.arange(0, 1199.6, 0.2), t_raw, raw)
    errs = []
    for offset in (0, 1):  # the record starts on a raw or on an interpolated sample
        x = fine[offset:]
        fc = KalmanWaveForecaster(0.2, WaveForecastConfig(order=32, decimation=2, horizon_s=2))
        e, p = [], []
        for k in range(x.size - 5):
            fc.step(x[k], lambda n, k=k, x=x: x[max(0, k - n + 1):k + 1])
            if fc.ready and k > 1500 and (k + offset) % 2 == 0:  # origins on raw samples
                e.append(fc.forecast()[0][4] - x[k + 5])
                p.append(x[k] - x[k + 5])
        errs.append(np.sqrt(np.mean(np.square(e))) / np.std(x))
        assert errs[-1] < 0.5 * np.sqrt(np.mean(np.square(p))) / np.std(x)
    assert max(errs) / min(errs) < 1.2



def _young_model_calibration(lead):
    """rms error / rms std and the share inside 1 sigma of a model fitted once on the first
    36 s of a simulated probe record (never refitted), over the next 124 s, 8 seeds."""
    errs, stds = [], []
    for seed in range(1, 9):
        x = simulate(TrialConfig(duration_s=160.0, noise_m=0.05, seed=seed)).data
        eta, truth = x["eta_probe"], x["eta_probe_true"]
        fc = KalmanWaveForecaster(0.1, WaveForecastConfig(refit_interval_s=1e6))
        for k in range(eta.size - lead):
            fc.step(eta[k], lambda n, k=k, eta=eta: eta[max(0, k - n + 1):k + 1])
            if fc.ready and k % 7 == 0:
                mean, std = fc.forecast()
                errs.append(mean[lead - 1] - truth[k + lead])
                stds.append(std[lead - 1])
    e, s = np.array(errs), np.array(stds)
    return np.sqrt(np.mean(e ** 2) / np.mean(s ** 2)), np.mean(np.abs(e) <= s)


def test_young_model_error_carries_the_final_prediction_error_factor(monkeypatch):
    """A model fitted on 36 s states its real error (Akaike's FPE on N samples per phase):
    at 3 / 6 / 9 s leads 1.05 / 0.94 / 0.91 x, 65-70 % inside 1 sigma; with the in-sample
    innovation variance alone 1.6-1.8 x and 41-46 %."""
    assert fpe_factor(90, 44) == pytest.approx(3.0)
    assert fpe_factor(1500, 44) == pytest.approx(1545 / 1455)
    with pytest.raises(ValueError):
        fpe_factor(45, 44)
    for lead in (30, 60, 90):
        ratio, inside = _young_model_calibration(lead)
        assert 0.8 < ratio < 1.2 and 0.6 < inside < 0.78, (lead, ratio, inside)
    monkeypatch.setattr(wave_forecast, "fpe_factor", lambda n, p: 1.0)
    ratio, inside = _young_model_calibration(60)
    assert ratio > 1.4 and inside < 0.5  # what the test guards against


def _two_fitted_models():
    """An SS6 probe record (m), two AR models fitted to overlapping parts of it, the order."""
    hs, tp = SEA_STATES[6]
    trial = simulate(TrialConfig(hs_m=hs, tp_s=tp, noise_m=0.05, duration_s=200.0, seed=4))
    eta = trial["eta_probe"]
    cfg = WaveForecastConfig()
    models = [fit_ar_model(eta[:1200], 0.1, cfg, 120, 170),
              fit_ar_model(eta[300:1600], 0.1, cfg, 120, 170)]
    return eta, models, cfg.order


def test_phase_filter_is_filterpy_to_the_last_bit():
    """PhaseFilter does filterpy's KalmanFilter predict/update (same operations, same order):
    the same state and covariance, bit for bit, over a fitted model and a model swap."""
    kalman = pytest.importorskip("filterpy.kalman")
    eta, models, p = _two_fitted_models()
    ours, ref = wave_forecast.PhaseFilter(p), kalman.KalmanFilter(dim_x=p, dim_z=1)
    for kf in (ours, ref):
        kf.F, kf.Q, kf.H, kf.R = models[0].F, models[0].Q, models[0].H, np.array([[models[0].r]])
        kf.P = models[0].p0.copy()
        kf.x = eta[1200 - 4 * p:1200:4][::-1].reshape(p, 1).copy()
    for i, z in enumerate(eta[1200::4]):
        if i == 60:
            for kf in (ours, ref):
                kf.F, kf.Q, kf.R = models[1].F, models[1].Q, np.array([[models[1].r]])
        for kf in (ours, ref):
            kf.predict()
            kf.update(z)
        assert np.array_equal(ours.x, ref.x) and np.array_equal(ours.P, ref.P)


def test_phase_filter_step_shares_the_covariance_to_the_last_bit():
    """step() is predict() + update() bit for bit; filters holding one covariance under the
    same matrices compute its step once (P does not depend on the data)."""
    eta, models, p = _two_fitted_models()
    shared = [wave_forecast.PhaseFilter(p) for _ in range(2)]
    alone = [wave_forecast.PhaseFilter(p) for _ in range(2)]

    def use(m, filters, R):
        for kf in filters:
            kf.F, kf.Q, kf.H, kf.R = m.F, m.Q, m.H, R

    R0 = np.array([[models[0].r]])
    use(models[0], shared, R0)
    for kf in alone:
        use(models[0], [kf], np.array([[models[0].r]]))
        kf.P = models[0].p0.copy()
    shared[0].P = models[0].p0.copy()
    shared[1].share_covariance(shared[0])
    for o, (a, b) in enumerate(zip(shared, alone)):
        a.x = eta[1200 - 4 * p - o:1200 - o:4][::-1].reshape(p, 1).copy()
        b.x = a.x.copy()
    computed = 0
    for i, z in enumerate(eta[1200::4]):
        if i == 30:
            use(models[1], shared, np.array([[models[1].r]]))
            for kf in alone:
                kf.F, kf.Q, kf.R = models[1].F, models[1].Q, np.array([[models[1].r]])
        for j in range(2):
            before = shared[j]._cov.next
            shared[j].step(z + 0.01 * j)
            computed += shared[j]._cov is not (before[5] if before else None)
            alone[j].predict()
            alone[j].update(z + 0.01 * j)
            assert np.array_equal(shared[j].x, alone[j].x)
            assert np.array_equal(shared[j].P, alone[j].P)
    assert shared[0]._cov is shared[1]._cov
    assert computed == len(eta[1200::4])  # one covariance step per pair of filter steps
