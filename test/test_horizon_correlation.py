"""The engine's analytic error covariance across horizons: its diagonal is the per-horizon
variance, its sample paths have that covariance, it is the same for the same input (live =
offline) and is built only when asked for."""

import numpy as np
import pytest
from engine_fixtures import _push_all, _sea, forrestal_kernel

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.engine.horizon_correlation import CHANNELS, SAMPLES, psd_factor
from ship_motion_predictor.physics import transfer_function as tfm
from ship_motion_predictor.physics.kernel import heave_kernel
from ship_motion_predictor.physics.units import knots_to_m_s


def last_prediction(method="hybrid"):
    tf = tfm.forrestal()
    kz = heave_kernel(tf, knots_to_m_s(20.0), 0.0, tf.default_probe_x_m())
    t, eta, _ = _sea(90.0, seed=2)
    eng = StreamingPredictor(forrestal_kernel(), StreamingConfig(method=method),
                             heave_kernel=kz)
    return _push_all(eng, t, eta)[-1]


@pytest.fixture(scope="module")
def pred():
    return last_prediction()


def test_diagonal_is_the_per_horizon_variance(pred):
    c = pred.error_correlation
    assert c._cov is None  # lazy: nothing computed until asked
    m = c.index.size
    d = np.diag(c.covariance)
    a, r = pred.analytic_error, pred.rate_error
    refs = dict(zip(CHANNELS, (a.heave_var, a.pitch_var, r.heave_var, r.pitch_var)))
    for i, name in enumerate(CHANNELS):
        np.testing.assert_allclose(d[i * m:(i + 1) * m], refs[name][c.index], rtol=0.03,
                                   err_msg=name)
    assert np.all(np.diff(c.index) > 0) and c.index[-1] == pred.horizons_s.size - 1


def test_neighbouring_horizons_are_correlated_and_paths_follow_the_covariance(pred):
    c = pred.error_correlation
    m = c.index.size
    cov = c.covariance[m:2 * m, m:2 * m]  # pitch
    sd = np.sqrt(np.diag(cov))
    rho = cov / np.outer(sd, sd)
    assert np.all(np.diag(rho, 1)[10:] > 0.9)  # 0.25 s apart, past the first seconds
    assert np.min(rho) < -0.3  # half an encounter period apart: opposite signs
    p = c.paths[:, 1, :]
    assert p.shape == (SAMPLES, m)
    np.testing.assert_allclose(np.std(p, axis=0) / sd, 1.0, atol=0.1)
    emp = np.corrcoef(p.T)
    assert np.max(np.abs(emp - rho)) < 0.15
    assert np.all(np.linalg.eigvalsh(c.covariance) > -1e-12 * np.max(np.diag(c.covariance)))


def test_the_same_input_gives_the_same_paths(pred):
    again = last_prediction().error_correlation
    np.testing.assert_array_equal(again.paths, pred.error_correlation.paths)


def test_psd_factor_keeps_the_diagonal():
    rng = np.random.default_rng(0)
    a = rng.standard_normal((6, 6))
    cov = a @ a.T
    cov[0, 5] = cov[5, 0] = 3 * np.sqrt(cov[0, 0] * cov[5, 5])  # not a covariance any more
    f = psd_factor(cov)
    np.testing.assert_allclose(np.diag(f @ f.T), np.diag(cov))
    assert np.min(np.linalg.eigvalsh(f @ f.T)) > -1e-9


def test_built_in_the_background_when_asked_the_same_numbers(pred):
    tf = tfm.forrestal()
    kz = heave_kernel(tf, knots_to_m_s(20.0), 0.0, tf.default_probe_x_m())
    t, eta, _ = _sea(90.0, seed=2)
    eng = StreamingPredictor(forrestal_kernel(),
                             StreamingConfig(method="hybrid", window_correlation=True),
                             heave_kernel=kz)
    eager = _push_all(eng, t, eta)[-1].error_correlation
    assert eager._cov is not None  # built by the derivation, before any use
    np.testing.assert_array_equal(eager.paths, pred.error_correlation.paths)
