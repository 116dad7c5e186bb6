"""The composed engine: Eq. (39) FIR, hybrid identities, bounded memory, reconfiguration, timing."""

import time

import numpy as np
import pytest
from engine_fixtures import DT, _push_all, _sea, forrestal_kernel

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.physics import transfer_function as tfm
from ship_motion_predictor.physics.kernel import pitch_kernel
from ship_motion_predictor.physics.units import knots_to_m_s


@pytest.fixture(scope="module")
def kernel():
    return forrestal_kernel()


def test_kernel_method_is_eq39_fir(kernel):
    t, eta, _ = _sea(60.0)
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel", horizon_s=6.0))
    preds = _push_all(eng, t, eta)
    assert len(preds) == t.size
    assert [p.valid for p in preds].index(True) == 359  # tau_e = 36 s of history
    p = preds[500]
    for T in (0.0, 3.0, 6.0, 12.0):
        w = kernel.predictor_weights(T, DT)
        expect = w @ eta[500 - np.arange(w.size)]
        assert p.trajectory_rad[int(round(T / DT))] == pytest.approx(expect, rel=1e-10,
                                                                    abs=1e-15)
    assert p.pitch_rad == p.trajectory_rad[60] and p.horizon_s == pytest.approx(6.0)
    assert p.stamp_s == pytest.approx(t[500]) and p.method == "kernel"
    assert np.all(p.trajectory_std_rad > 0)


class _OracleForecaster:
    """Stands in for the Kalman forecaster: its 'state' is the true future grid samples."""

    def __init__(self, future, n_fine, n_cov):
        self.future, self.n_fine, self.n_cov = future, n_fine, n_cov
        self.version, self.refits, self._k, self._filters = 1, 0, -1, []
        gain = np.eye(n_fine)

        class _M:
            pass
        self.model = _M()
        self.model.gain = gain
        self.model.error_cov = np.zeros((n_cov, n_cov))

    ready = True

    def reset(self):
        self._k = -1

    def step(self, eta, history):
        self._k += 1

    @property
    def x(self):
        return self.future[self._k + 1:self._k + 1 + self.n_fine]


def test_hybrid_with_perfect_forecast_is_full_causal_kernel(kernel):
    t, eta, _ = _sea(80.0, seed=3)
    eng = StreamingPredictor(kernel, StreamingConfig(method="hybrid"))
    real = eng.forecaster
    oracle = _OracleForecaster(np.concatenate([eta, np.zeros(200)]), real.n_fine, real.n_cov)
    eng.forecaster = eng.work.forecaster = oracle  # the engine and its background work
    preds = _push_all(eng, t[:600], eta[:600])
    n = int(round(36.0 / DT))
    for k in (400, 520, 599):
        p = preds[k]
        assert p.valid
        for h in (0, 30, 60, 90, 120):
            kd = kernel(np.arange(h + n) * DT) * DT  # K(s) dt, s = 0 .. T + tau_e - dt
            full = kd @ eta[k + h - np.arange(h + n)]  # Eq. (36)-(37), causal, untruncated
            assert p.trajectory_rad[h] == pytest.approx(full, rel=1e-9, abs=1e-14)
        # a perfect forecast removes the whole forecast part of the variance
        assert p.trajectory_std_rad[120] < preds[k].trajectory_std_rad[0] * 3


def test_hybrid_noncausal_with_perfect_forecast_is_full_kernel(kernel):
    """forecast_noncausal: the perfect-forecast hybrid also applies K(s < 0) (Eq. 35 undone)
    over the forecast span: theta(t+T) = sum_{s > -5 s} K(s) dt eta(t + T - s)."""
    t, eta, _ = _sea(80.0, seed=3)
    eng = StreamingPredictor(kernel, StreamingConfig(method="hybrid", forecast_noncausal=True))
    real = eng.forecaster
    oracle = _OracleForecaster(np.concatenate([eta, np.zeros(200)]), real.n_fine, real.n_cov)
    eng.forecaster = eng.work.forecaster = oracle  # the engine and its background work
    preds = _push_all(eng, t[:600], eta[:600])
    n, n_nc = int(round(36.0 / DT)), int(round(5.0 / DT))
    for k in (400, 599):
        p = preds[k]
        for h in (0, 30, 60):  # h + n_nc <= n_fine: the whole non-causal span is forecast
            s = np.arange(-n_nc, h + n)
            full = (kernel(s * DT) * DT) @ eta[k + h - s]
            assert p.trajectory_rad[h] == pytest.approx(full, rel=1e-9, abs=1e-14)


def test_hybrid_with_zero_forecast_window_is_kernel(kernel):
    from ship_motion_predictor.engine.wave_forecast import WaveForecastConfig
    t, eta, _ = _sea(60.0, seed=4)
    hy = StreamingPredictor(kernel, StreamingConfig(method="hybrid",
                                                    wave=WaveForecastConfig(horizon_s=0.0)))
    ke = StreamingPredictor(kernel, StreamingConfig(method="kernel"))
    a, b = _push_all(hy, t, eta)[-1], _push_all(ke, t, eta)[-1]
    assert a.valid and b.valid
    np.testing.assert_allclose(a.trajectory_rad, b.trajectory_rad, rtol=1e-12, atol=1e-16)


def test_memory_bounded_over_hours(kernel):
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel"))
    rng = np.random.default_rng(8)
    n = int(3 * 3600 / DT)  # three hours at 10 Hz
    tt = np.arange(n) * DT
    ee = np.cos(0.8 * tt) + 0.1 * rng.standard_normal(n)
    ring0, mem = eng.buffer.ring.size, None
    for i in range(n):
        eng.push(tt[i], ee[i])
        if i == int(600 / DT):
            mem = eng.memory_elements()
    assert eng.buffer.ring.size == ring0 and eng.memory_elements() == mem
    assert eng.counters["grid_samples"] == n


def test_hybrid_memory_constant_and_refits(kernel):
    t, eta, _ = _sea(900.0, seed=9)
    eng = StreamingPredictor(kernel, StreamingConfig(method="hybrid"))
    _push_all(eng, t[:3000], eta[:3000])
    mem = eng.memory_elements()
    refits = eng.forecaster.refits
    _push_all(eng, t[3000:], eta[3000:])
    assert eng.memory_elements() == mem
    assert eng.forecaster.refits - refits == pytest.approx(600 / 20, abs=1)


def test_reconfigure_horizon_method_kernel(kernel):
    t, eta, _ = _sea(80.0, seed=10)
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel", horizon_s=6.0))
    _push_all(eng, t[:500], eta[:500])
    eng.reconfigure(horizon_s=3.0)
    p = eng.push(t[500], eta[500])[0]
    assert p.horizon_s == pytest.approx(3.0) and p.pitch_rad == p.trajectory_rad[30]
    tf = tfm.forrestal()
    k30 = pitch_kernel(tf, knots_to_m_s(30.0), 0.0, tf.default_probe_x_m())
    eng.reconfigure(kernel=k30, method="hybrid")
    p = eng.push(t[501], eta[501])[0]
    assert p.method == "hybrid" and p.valid  # history is kept, the wave model refits at once
    w = k30.predictor_weights(12.0, DT)
    ref = StreamingPredictor(k30, StreamingConfig(method="kernel"))
    q = _push_all(ref, t[:502], eta[:502])[-1]
    assert q.trajectory_rad[120] == pytest.approx(w @ eta[501 - np.arange(w.size)], rel=1e-10)
    assert eng.counters["reconfigurations"] == 2


def test_step_time(kernel, capsys):
    """Per-sample cost of push (a grid step per sample at 10 Hz), after warm-up."""
    t, eta, _ = _sea(400.0, seed=11)
    res = {}
    for method in ("kernel", "hybrid"):
        eng = StreamingPredictor(kernel, StreamingConfig(method=method))
        _push_all(eng, t[:500], eta[:500])
        dts = []
        for ti, ei in zip(t[500:], eta[500:]):
            t0 = time.perf_counter()
            eng.push(ti, ei)
            dts.append(time.perf_counter() - t0)
        us = np.array(dts) * 1e6
        res[method] = (np.median(us), np.percentile(us, 99))
    with capsys.disabled():
        print("\nstep time us (median, p99):",
              {m: (round(a, 1), round(b, 1)) for m, (a, b) in res.items()})
    assert res["kernel"][0] < 200.0 and res["hybrid"][0] < 200.0


def test_one_wave_stamp_a_day_ahead_does_not_stall_the_engine():
    """One /wave_height sample stamped a day ahead used to keep it refilling."""
    from ship_motion_predictor.engine.engine import StreamingPredictor
    from ship_motion_predictor.physics.kernel import pitch_kernel
    from ship_motion_predictor.physics.transfer_function import forrestal

    tf = forrestal()
    kernel = pitch_kernel(tf, 10.29, 0.0, tf.default_probe_x_m())
    clean, bad = (StreamingPredictor(kernel, StreamingConfig(method="kernel"))
                  for _ in range(2))
    t = np.arange(0.0, 120.0, 0.1)
    eta = np.sin(2 * np.pi * 0.1 * t)
    # the held sample is re-stamped into its gap when the next one comes: its prediction
    # is made then (for an instant past, not returned), the later ones as with the right stamp
    ref = [p for i in range(t.size) for p in clean.push(t[i], eta[i]) if i != 500]
    out = []
    for i in range(t.size):
        out += bad.push(t[i] + (86400.0 if i == 500 else 0.0), eta[i])
        bad.push_pitch(t[i] + (86400.0 if i == 700 else 0.0), 0.01 * eta[i])
    assert bad.counters["stamp_outliers"] == 1 and bad.counters["backwards"] == 0
    assert bad.counters["pitch_stamp_outliers"] == 1 and bad.counters["pitch_rejected"] == 0
    assert [p.stamp_s for p in out] == [p.stamp_s for p in ref]
    assert sum(p.valid for p in out) == sum(p.valid for p in ref) > 800
    np.testing.assert_allclose([p.pitch_rad for p in out], [p.pitch_rad for p in ref],
                               rtol=0, atol=1e-12)
    assert bad.counters["stamps_repaired"] == 1 and bad.counters["pitch_stamps_repaired"] == 1
