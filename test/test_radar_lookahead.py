"""Method ``radar``: the field reconstruction, the gain and blend statistics, and the engine
with scans (accuracy against the probe path, runner independence, faults)."""

import math
from dataclasses import replace

import numpy as np
import pytest

from ship_motion_predictor.app.evaluation import score
from ship_motion_predictor.deck.forecast import deck_forecast
from ship_motion_predictor.engine.background import ThreadedRunner
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.predictions import published_heave_pitch_cov
from ship_motion_predictor.engine.radar_blend import Blend, CrossBlend
from ship_motion_predictor.engine.radar_field import (
    FieldGrid,
    GainEstimate,
    Normals,
    RadarFieldConfig,
    flat_prior,
    solve,
)
from ship_motion_predictor.engine.radar_forecast import Track, field_phasors, motion_rows
from ship_motion_predictor.engine.replay import RawHistory, replay
from ship_motion_predictor.engine.setup import EngineSetup, make_engine
from ship_motion_predictor.radar_cloud import RadarScan
from ship_motion_predictor.sim.simulator import TrialConfig, simulate
from ship_motion_predictor.sim.wave_radar import WaveRadar

DURATION_S = 300.0


def test_field_recovered_from_noise_free_points():
    cfg = RadarFieldConfig(n_frequencies=8, n_directions=3)
    grid = FieldGrid.about(cfg, 0.2)
    rng = np.random.default_rng(0)
    x_true = np.zeros(2 * grid.size)
    for j in (3, 10, 17):
        x_true[j], x_true[grid.size + j] = rng.normal(size=2)
    t, e, n = rng.uniform(0, 60, 3000), rng.uniform(-1500, 1500, 3000), \
        rng.uniform(-1500, 1500, 3000)
    rows = grid.rows(t, e, n)
    z = rows.astype(float) @ x_true
    nrm = Normals.empty(2 * grid.size).add(60.0, rows, z, 1e4, 1e9)
    sol = solve(nrm.ata, nrm.atz, flat_prior(grid, 10.0 * grid.size), 60.0)
    assert np.max(np.abs(sol.x - x_true)) < 1e-3
    # the elevation forecast along a track equals the truth, its std is small
    track = Track(60.0, 0.0, 0.0, 0.0, 10.0)
    G = motion_rows(field_phasors(grid, track, np.arange(0, 30, 1.0)), np.ones(grid.size))
    assert np.allclose(G @ sol.x, G @ x_true, atol=2e-3)
    assert np.all(np.sqrt(sol.variance(G)) < 0.01)


def test_gain_estimate_and_blend():
    rng = np.random.default_rng(1)
    g = GainEstimate(120.0, (0.5, 2.0))
    assert g.value is None
    p = rng.normal(size=400)
    g = g.update(1.0, 1.2 * p + 0.05 * rng.normal(size=400), p)
    assert g.value == pytest.approx(1.2, abs=0.02)
    b = Blend(2, 1e4, 100)
    for _ in range(2000):
        ea, er = rng.normal(scale=[1.0, 0.3])
        b.add(0, ea, er)
        b.add(1, er, ea)
    bw = b.weights(np.array([0.5, 0.5]))
    w, std = bw.w, bw.std
    assert w[0] > 0.85 and w[1] < 0.15  # the better one dominates
    assert np.all(std < 0.32)  # never worse than the better input
    # the same sums added per horizon or for several horizons at once, to the last bit
    b2, b3 = Blend(3, 50.0, 1), Blend(3, 50.0, 1)
    for ea, er in rng.normal(size=(20, 2, 3)):
        for c in range(3):
            b2.add(c, ea[c], er[c])
        b3.add(np.arange(3), ea, er)
    np.testing.assert_array_equal(b2.sums, b3.sums)


def test_cross_blend_measures_the_pitch_heave_error_covariance():
    rng = np.random.default_rng(4)
    n, lam = 40000, 1e5
    b_p, b_z, cross = Blend(1, lam, 100, lam), Blend(1, lam, 100, lam), CrossBlend(1, lam, 100)
    # probe-path and radar errors of pitch (a, r) and heave (b, q): correlated pairs
    cov = np.array([[1.0, 0.2, 0.6, 0.1], [0.2, 0.25, 0.1, 0.15],
                    [0.6, 0.1, 2.0, 0.3], [0.1, 0.15, 0.3, 0.5]])
    e = rng.multivariate_normal([0.1, 0.0, -0.2, 0.05], cov, size=n)
    for a, r, b, q in e:
        b_p.add(0, a, r)
        b_z.add(0, b, q)
        cross.add(np.array([0]), np.array([[a], [r]]), np.array([[b], [q]]))
    wp, wz = b_p.weights(np.zeros(1)), b_z.weights(np.zeros(1))
    # the blended errors' covariance, about their means
    ep = (1 - wp.w[0]) * e[:, 0] + wp.w[0] * e[:, 1]
    ez = (1 - wz.w[0]) * e[:, 2] + wz.w[0] * e[:, 3]
    want = np.cov(ep, ez)[0, 1]
    assert 0.5 < wp.w[0] < 1.0 and 0.5 < wz.w[0] < 1.0
    assert cross.covariance(wp, wz)[0] == pytest.approx(want, rel=0.1, abs=0.01)
    # not yet measured: NaN
    assert np.isnan(CrossBlend(1, lam, 100).covariance(wp, wz)[0])


@pytest.fixture(scope="module")
def trial():
    cfg = TrialConfig(duration_s=DURATION_S, seed=3, noise_m=0.05)
    tr = simulate(cfg)
    radar = WaveRadar(tr.sea)
    scans = [s.scan for s in radar.scans(DURATION_S)]
    t = cfg.start_stamp_ns * 1e-9 + tr.t_s
    return tr, t, scans, radar.sweep_s


def run(trial, method="radar", scans=None, runner=None, max_horizon_s=30.0, arrival_s=None,
        each=None, heave_noise_m=None, **config):
    """The engine on ``trial`` (its scans, or ``scans`` arriving at ``arrival_s``, default
    at the end of each sweep); ``each(engine, prediction)`` after every prediction; the true
    heave measured with white noise ``heave_noise_m`` (None: no heave); ``config``: more
    StreamingConfig fields."""
    tr, t, all_scans, sweep = trial
    scans = all_scans if scans is None else scans
    setup = EngineSetup(transfer_function=tr.sea.tf, speed_m_s=tr.config.speed_m_s,
                        probe_x_m=tr.sea.probe_x_m,
                        config=StreamingConfig(method=method, max_horizon_s=max_horizon_s,
                                               **config))
    eng = make_engine(setup, runner)
    arrival_s = [s.stamp_ns * 1e-9 + sweep for s in scans] if arrival_s is None else arrival_s
    heave = {}
    if heave_noise_m is not None:
        noise = np.random.default_rng(7).normal(scale=heave_noise_m, size=t.size)
        heave = dict(heave_t=t, heave_m=tr["heave"] + noise,
                     heave_var_m2=np.full(t.size, heave_noise_m**2))
    hist = RawHistory(t, tr["eta_probe"], t, tr["imu_pitch"], radar_scans=scans,
                      radar_arrival_s=arrival_s, **heave)
    preds = []

    def keep(p):
        preds.append(p)
        if each is not None:
            each(eng, p)

    replay(eng, hist, keep)
    return eng, preds


def rel_errors(trial, eng, preds, horizons):
    tr, t, _, _ = trial
    stamps = np.array([p.stamp_s for p in preds])
    traj = np.array([p.trajectory_rad for p in preds])
    valid = np.array([p.valid for p in preds])
    r = score(stamps, traj, valid, horizons, t, tr["pitch"], eng.config, t[0],
              score_from_s=150.0)
    return np.array(r["relative_rms_error"])


@pytest.fixture(scope="module")
def radar_run(trial):
    return run(trial)


def test_radar_beats_the_probe_path_far_ahead(trial, radar_run):
    eng, preds = radar_run
    horizons = (0.0, 3.0, 12.0, 20.0)
    radar = rel_errors(trial, eng, preds, horizons)
    probe = rel_errors(trial, *run(trial, "adaptive"), horizons)
    assert eng.method == "radar" and preds[-1].method == "radar"
    assert eng.counters["radar_scans_used"] >= 100
    assert radar[2] < 0.2 and radar[3] < 0.25  # the probe path: ~0.5 and ~0.7
    assert radar[2] < 0.5 * probe[2] and radar[3] < 0.5 * probe[3]
    assert np.all(radar[:2] < probe[:2] + 0.01)
    st = eng.status().radar
    assert st.active and st.trust_horizon_s > 20.0 and 0.7 < st.gain < 1.1


def test_measured_heave_gets_its_own_blend_and_the_deck_its_covariance(trial):
    eng, preds = run(trial, heave_noise_m=0.02, max_horizon_s=20.0)
    tr, t, _, _ = trial
    r = eng.radar
    c12 = int(np.flatnonzero(r.coarse * r.dt >= 12.0)[0])
    assert r.heave_blend.count[c12] > r.blend.min_samples and r.cross.count[c12] > 300
    assert r.heave_noise_var == pytest.approx(0.02**2)
    p = preds[-1]
    cov = p.measured_pitch_heave_cov
    assert cov is not None and np.all(np.isfinite(cov))
    sd = p.trajectory_std_rad * p.heave_trajectory_std_m
    assert np.all(np.abs(cov) <= 0.99 * sd + 1e-15)
    near = p.horizons_s <= r.settings.probe_only_s
    p0 = replace(p, measured_pitch_heave_cov=None)
    np.testing.assert_array_equal(cov[near], published_heave_pitch_cov(p0)[near])
    assert deck_forecast(p) is not None
    # the radar's heave is the better one far ahead: the blend takes it, and its error
    # against the true heave is well below the probe path's
    hs = p.horizons_s
    i12 = int(np.flatnonzero(hs >= 12.0)[0])
    late = [q for q in preds if q.valid and q.stamp_s - t[0] > 200.0]
    stamps = np.array([q.stamp_s for q in late])
    true12 = np.interp(stamps + hs[i12], t, tr["heave"])
    err = np.array([q.heave_trajectory_m[i12] for q in late]) - true12
    std = np.array([q.heave_trajectory_std_m[i12] for q in late])
    _, probe = run(trial, "adaptive", max_horizon_s=20.0)
    probe = [q for q in probe if q.valid and q.stamp_s - t[0] > 200.0]
    perr = np.array([q.heave_trajectory_m[i12] for q in probe]) - np.interp(
        np.array([q.stamp_s for q in probe]) + hs[i12], t, tr["heave"])
    assert r.heave_blend.weights(np.zeros(r.coarse.size)).w[c12] > 0.8
    assert np.sqrt(np.mean(err**2)) < 0.8 * np.sqrt(np.mean(perr**2))
    # its std from its measured errors (a short trial: few independent errors)
    assert 0.45 < np.mean(np.abs(err) <= std) < 0.85 and np.mean(np.abs(err) <= 2 * std) > 0.75


def test_threaded_runner_gives_the_same_numbers(trial, radar_run):
    eng, preds = radar_run
    runner = ThreadedRunner(hold=False)
    try:
        _, preds_t = run(trial, runner=runner)
    finally:
        runner.shutdown()
    assert len(preds_t) == len(preds)
    for a, b in zip(preds[::37], preds_t[::37]):
        np.testing.assert_array_equal(a.trajectory_rad, b.trajectory_rad)
        np.testing.assert_array_equal(a.trajectory_std_rad, b.trajectory_std_rad)


def test_radar_stops_and_resumes_without_a_gap(trial):
    _, _, scans, _ = trial
    stamp0 = scans[0].stamp_ns * 1e-9
    kept = [s for s in scans if not 150.0 <= s.stamp_ns * 1e-9 - stamp0 < 200.0]
    eng, preds = run(trial, scans=kept)
    t = np.array([p.stamp_s for p in preds]) - stamp0
    valid = np.array([p.valid for p in preds])
    first = np.argmax(valid)
    assert valid[first:].all()  # no gap: the probe path carries on
    assert np.all(np.diff(t[first:]) < 0.11)
    trust = np.array([p.trust_horizon_s if p.trust_horizon_s is not None else np.nan
                      for p in preds])
    assert np.all(trust[(t > 165.0) & (t < 200.0)] == 0.0)  # stale within max_age_s
    assert eng.counters["radar_stale"] > 300
    assert np.all(trust[(t > 240.0)] > 10.0)  # back within a minute


def test_bad_scans_are_counted_not_fatal(trial):
    _, _, scans, _ = trial
    empty = [RadarScan(s.stamp_ns, s.x, s.y, np.full_like(s.z, np.nan), s.t, s.quality)
             for s in scans[:40]]
    far = replace(scans[41], stamp_ns=scans[41].stamp_ns - int(5e12))  # 5000 s before
    eng, preds = run(trial, scans=empty + [far] + scans[42:80], max_horizon_s=12.0)
    assert eng.counters["radar_scans_shadowed"] == 40 and eng.counters["radar_scans_empty"] == 0
    assert eng.counters["radar_scans_far"] == 1
    assert preds[-1].valid and not math.isnan(preds[-1].pitch_rad)
