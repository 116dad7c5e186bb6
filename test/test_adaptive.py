"""engine/adaptive: the online correction of the hybrid from the measured pitch.

A synthetic sea trial whose ship pitches with the model's RAO x 0.85 e^{0.25 i}; the prior is
the model's kernel on the probe record and on a perfect wave forecast (the true future record),
so the only thing to learn is the transfer-function error.
"""

import math
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import pytest
from engine_fixtures import ScaledPitch
from numpy.lib.stride_tricks import sliding_window_view

from ship_motion_predictor.engine.adaptive import AdaptiveConfig, AdaptiveCorrection
from ship_motion_predictor.engine.adaptive_regressors import (
    GridRing,
    hat_basis,
    interpolation_rows,
    kernel_rows,
    motion_bank,
)
from ship_motion_predictor.physics.kernel import pitch_kernel
from ship_motion_predictor.physics.transfer_function import forrestal
from ship_motion_predictor.sim.simulator import TrialConfig, simulate

DT, N, N_H, N_F = 0.1, 360, 121, 120
GAIN = 0.85 * np.exp(0.25j)


@pytest.fixture(scope="module")
def sea():
    """(eta, true pitch, model kernel, prior trajectories (n, N_H), first/last usable k)."""
    model = forrestal()
    cfg = TrialConfig(duration_s=900.0, noise_m=0.0, seed=3, imu_pitch_noise_deg=0.0,
                      imu_pitch_bias_deg=0.0)
    trial = simulate(cfg, tf=ScaledPitch(model, GAIN))
    K = pitch_kernel(model, cfg.speed_m_s, cfg.heading_rad, trial.sea.probe_x_m)
    past, fore = kernel_rows(lambda t: K(t)[:, None], np.arange(N_H), N, N_F, 0, DT, 1)
    eta = trial["eta_probe"]
    k0, k1 = N - 1, eta.size - N_F - 1
    ks = np.arange(k0, k1 + 1)
    window = sliding_window_view(eta, N)[ks - N + 1]  # oldest first, as kernel_rows
    future = sliding_window_view(eta, N_F)[ks + 1]  # column m - 1 = eta[k + m]
    prior = np.full((eta.size, N_H), np.nan)
    prior[ks] = window @ past.T + future @ fore.T
    return eta, trial["pitch"], K, prior, k0, k1


def run(sea, pitch=None, config=None, runner=None, steps=None, record=False):
    eta, truth, K, prior, k0, k1 = sea
    pitch = truth if pitch is None else pitch
    ad = AdaptiveCorrection(K, DT, N, N_H, N_F, config, runner=runner)
    out = np.full((eta.size, N_H), np.nan)
    outs = []
    for k in range(k0, (k1 if steps is None else min(k1, k0 + steps)) + 1):
        res = ad.step(k, eta[k - N + 1:k + 1], eta[k + 1:k + 1 + N_F], prior[k])
        out[k] = res.trajectory
        if record:
            outs.append(res)
        ad.push_pitch(k, pitch[k])
    return ad, out, outs


def rel(traj, truth, rows, h):
    e = traj[rows, h] - truth[rows + h]
    return math.sqrt(np.mean(e**2) / np.mean(truth[rows + h] ** 2))


@pytest.fixture(scope="module")
def learnt(sea):
    return run(sea)


def test_building_blocks():
    w = np.linspace(0.0, 3.0, 301)
    phi = hat_basis(w, [0.5, 1.0, 2.0])
    np.testing.assert_allclose(phi.sum(axis=0), 1.0)  # partition of unity, flat at the ends
    G = motion_bank([0.6, 0.9], 3.0, 120, DT)
    np.testing.assert_allclose(G.sum(axis=1), 0.0, atol=1e-12)  # no DC: a bias never enters
    M = interpolation_rows(121, 10, cubic=True)
    h = np.arange(121) * DT
    f = np.cos(0.65 * h)
    assert np.max(np.abs(M @ f[::10] - f)) < 6e-3  # 4-point Lagrange at 1 s, w_e = 0.65
    np.testing.assert_allclose(M[::10], np.eye(13), atol=1e-12)
    ring = GridRing(20)
    for g in range(10):
        ring.put(g, float(g), True)
    assert ring.complete(9, 10) and not ring.complete(9, 11)
    ring.invalidate(5)
    assert not ring.complete(9, 5) and ring.complete(9, 4)
    ring.put(12, 12.0, True)  # 10 and 11 missing
    assert not ring.complete(12, 2) and ring.complete(12, 1)
    np.testing.assert_array_equal(ring.last(9, 3), [7.0, 8.0, 9.0])


def test_equals_the_prior_with_no_data(sea):
    eta, truth, K, prior, k0, k1 = sea
    _, out, outs = run(sea, pitch=np.full(truth.shape, np.nan), steps=900, record=True)
    rows = np.arange(k0, k0 + 901)
    np.testing.assert_array_equal(out[rows], prior[rows])
    assert all(o.std is None and not o.active.any() for o in outs)
    # and with the pitch, until the first horizon has min_samples updates and beats the prior
    ad, out, _ = run(sea, steps=500)
    rows = np.arange(k0, k0 + 501)
    np.testing.assert_array_equal(out[rows], prior[rows])
    assert ad.status().state == "learning"


def test_converges_to_the_known_correction(sea, learnt):
    eta, truth, K, prior, k0, k1 = sea
    ad, out, _ = learnt
    rows = np.arange(k1 - 3000, k1 - N_H)  # the last 5 minutes
    for h in (0, 30, 60, 90):
        assert rel(prior, truth, rows, h) > 0.3  # the prior is 15 % / 0.25 rad off ...
        assert rel(out, truth, rows, h) < 0.1 * rel(prior, truth, rows, h), h  # ... not it
    s = ad.status(6.0)
    assert s.state == "adapted" and s.skill_vs_prior < 0.2
    assert s.effective_samples > 3000 and 0.2 < s.correction_size < 0.6
    # the transfer-function part alone (no pitch history: a NaN every 10 s < L = 12 s)
    holes = truth.copy()
    holes[::100] = np.nan
    ad_r, out_r, _ = run(sea, pitch=holes, config=AdaptiveConfig(fill_s=0.0))
    assert ad_r.status().counters["reduced_steps"] > 0.95 * (k1 - k0)
    for h in (0, 30, 60, 90):
        assert rel(out_r, truth, rows, h) < 0.3 * rel(prior, truth, rows, h), h


def test_rejects_outliers_in_the_measured_pitch(sea, learnt):
    eta, truth, K, prior, k0, k1 = sea
    rng = np.random.default_rng(1)
    bad = truth.copy()
    spikes = rng.choice(np.arange(k0 + 3000, k1), 60, replace=False)
    bad[spikes] += np.radians(5.0) * rng.choice([-1.0, 1.0], spikes.size)
    ad, out, _ = run(sea, pitch=bad)
    _, clean, _ = learnt
    rows = np.arange(k1 - 3000, k1 - N_H)
    for h in (0, 30, 60):
        assert rel(out, truth, rows, h) < 1.2 * rel(clean, truth, rows, h) + 0.005, h
    c = ad.status().counters
    assert c["pitch_outliers"] >= 50
    # without the rejection the spikes enter the pitch history and the model
    loose = AdaptiveConfig(outlier_sigma=1e9, huber_sigma=1e9)
    _, worse, _ = run(sea, pitch=bad, config=loose)
    assert rel(worse, truth, rows, 0) > 1.5 * rel(out, truth, rows, 0)


def test_frozen_imu_and_gaps_are_not_learnt_from(sea):
    eta, truth, K, prior, k0, k1 = sea
    frozen = truth.copy()
    a = k0 + 2000
    frozen[a:a + 600] = frozen[a]  # one minute of a frozen IMU
    frozen[a + 1500:a + 1530] = np.nan  # a 3-s gap
    ad, out, _ = run(sea, pitch=frozen, steps=4000)
    c = ad.status().counters
    assert c["pitch_frozen"] >= 590 and c["pitch_invalid"] == 30
    assert c["targets_missing"] >= 590 + 30
    assert c["reduced_steps"] >= 600 + 120  # no pitch history: the r-only model
    assert np.all(np.isfinite(out[k0:k0 + 4001]))


def test_falls_back_to_the_prior_when_the_ship_changes(sea):
    eta, truth, K, prior, k0, k1 = sea
    changed = truth.copy()
    a = k0 + 5000
    # from a on the ship pitches with (2 - g) x the model's RAO: the learnt correction now
    # doubles the error (the prior has a perfect forecast, so prior = the model's pitch)
    changed[a:k1 + 1] = 2.0 * prior[a:k1 + 1, 0] - truth[a:k1 + 1]
    ad, out, outs = run(sea, pitch=changed, record=True)
    active = np.array([o.active for o in outs])  # (step, coarse horizon)
    assert active[a - 1 - k0].all()  # adapted before the change
    far = ad.h_c >= 80  # 8..12 s: there the old correction is now worse than the prior
    off = np.flatnonzero(~active[a - k0:, far].any(axis=1))
    assert off.size and off[0] < 1200, off[:1]  # all fell back within 2 minutes
    assert ad.status().counters["fallbacks"] >= far.sum()
    k = a + off[0]
    unused = ~active[k - k0]
    np.testing.assert_array_equal(out[k][ad.h_c[unused]], prior[k][ad.h_c[unused]])
    # near horizons stay adapted: the measured-pitch history still makes them beat the prior
    rows = np.arange(a + 1200, k1 - N_H)
    assert rel(out, changed, rows, 10) < 0.8 * rel(prior, changed, rows, 10)


def test_honest_in_time(sea):
    eta, truth, K, prior, k0, k1 = sea
    ad = AdaptiveCorrection(K, DT, N, N_H, N_F)
    ad.step(k0, eta[k0 - N + 1:k0 + 1], eta[k0 + 1:k0 + 1 + N_F], prior[k0])
    with pytest.raises(ValueError, match="not due"):
        ad.update(k0)  # the pitch of k0 may not be learnt at k0 (d_u = 1 grid step)
    # pitch from instant g0 on changes nothing before grid sample g0 + d_p
    g0 = k0 + 4000
    other = truth.copy()
    other[g0:] = -truth[g0:]
    _, a, _ = run(sea, steps=4400)
    _, b, _ = run(sea, pitch=other, steps=4400)
    d_p = AdaptiveCorrection(K, DT, N, N_H, N_F).d_p
    np.testing.assert_array_equal(a[k0:g0 + d_p], b[k0:g0 + d_p])
    assert np.max(np.abs(a[g0 + d_p:k0 + 4401] - b[g0 + d_p:k0 + 4401])) > 1e-4


def test_background_runner_gives_the_same_numbers(sea):
    with ThreadPoolExecutor(max_workers=1) as pool:
        _, threaded, _ = run(sea, runner=pool, steps=3000)
    _, inline, _ = run(sea, steps=3000)
    np.testing.assert_array_equal(threaded, inline)
