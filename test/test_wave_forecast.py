"""Kalman/AR wave extrapolation (ship_motion_predictor.wave_forecast)."""

import numpy as np
import pytest

from ship_motion_predictor.wave_forecast import (KalmanWaveForecaster, WaveForecastConfig,
                                                 autocovariance, build_state_space, burg,
                                                 noise_floor_variance)


def _run(eta, config, dt=0.1):
    """Feed a uniform record; return the forecaster and its forecasts at every step."""
    fc = KalmanWaveForecaster(dt, config)
    means = {}
    for k in range(eta.size):
        fc.step(eta[k], lambda n, k=k: eta[max(0, k - n + 1):k + 1])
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
