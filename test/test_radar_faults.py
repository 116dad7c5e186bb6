"""Method ``radar`` when the radar fails: it stops, its scans are all shadowed, its gain
drifts, a scan is stamped far off.  Every grid instant keeps a valid prediction (the probe
path); the trust horizon and the std follow within a rotation; the look-ahead is back
within a minute; every fault is counted in the engine's status (/diagnostics)."""

from dataclasses import replace

import numpy as np
import pytest
from test_radar_lookahead import rel_errors, run

from ship_motion_predictor.app.evaluation import score
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.radar_lookahead import RadarSettings
from ship_motion_predictor.sim.simulator import TrialConfig, simulate
from ship_motion_predictor.sim.wave_radar import RadarConfig, WaveRadar

DURATION_S = 140.0
FAULT_S, BACK_S = 60.0, 80.0  #: trial s: the fault from the scan stamped FAULT_S to BACK_S
ROTATION_S = RadarConfig().rotation_period_s
CFG = StreamingConfig()
DT, DELAY_S, LAG_S = CFG.grid_dt_s, CFG.background_delay_s, RadarSettings().scan_lag_s
#: once the radar fails, the trust horizon is 0 within this (s from the first scan it
#: does not deliver): a rotation, the engine's background delay and a grid step
FALLBACK_S = ROTATION_S + DELAY_S + DT
RESUME_S = 60.0  #: the look-ahead is back (active, trust > 0) within this of the first scan


def make_trial(duration_s, gain=None):
    """(trial, wave stamps, scans, sweep); ``gain(trial s)``: the radar's gain per scan."""
    cfg = TrialConfig(duration_s=duration_s, seed=3, noise_m=0.05)
    tr = simulate(cfg)
    radar = WaveRadar(tr.sea)
    scans = []
    for n in range(radar.scan_count(duration_s)):
        if gain is not None:
            radar.config.gain = float(gain(radar.stamp_s(n)))
        scans.append(radar.scan(n).scan)
    return tr, cfg.start_stamp_ns * 1e-9 + tr.t_s, scans, radar.sweep_s


@pytest.fixture(scope="module")
def trial():
    return make_trial(DURATION_S)


@pytest.fixture(scope="module")
def probe_path(trial):
    """The probe path alone (method ``adaptive``): stamp -> prediction."""
    _, preds = run(trial, "adaptive")
    return {p.stamp_s: p for p in preds}


def trial_s(trial, scan):
    return scan.stamp_ns * 1e-9 - trial[1][0]


def faulted(trial, fault):
    """The trial's scans with ``fault`` from FAULT_S to BACK_S."""
    out = []
    for s in trial[2]:
        if not FAULT_S <= trial_s(trial, s) < BACK_S:
            out.append(s)
        elif fault == "all NaN":
            out.append(replace(s, z=np.full_like(s.z, np.nan)))
        elif fault == "quality 0":
            out.append(replace(s, quality=np.zeros_like(s.quality)))
    return out


def run_with_status(trial, scans, **kw):
    """(engine, predictions, trial s, trust horizons, RadarStatus per prediction)."""
    status = []
    eng, preds = run(trial, scans=scans,
                     each=lambda e, p: status.append(e.radar.status(p.stamp_s)), **kw)
    t = np.array([p.stamp_s for p in preds]) - trial[1][0]
    trust = np.array([np.nan if p.trust_horizon_s is None else p.trust_horizon_s
                      for p in preds])
    return eng, preds, t, trust, status


def assert_gap_free(preds, t):
    valid = np.array([p.valid for p in preds])
    first = int(np.argmax(valid))
    assert first > 0 and valid[first:].all()
    np.testing.assert_allclose(np.diff(t[first:]), DT, atol=1e-6)
    assert all(np.all(np.isfinite(p.trajectory_rad)) and
               np.all(np.isfinite(p.trajectory_std_rad)) for p in preds[first:])


@pytest.mark.parametrize("fault", ["stopped", "all NaN", "quality 0"])
def test_radar_fault_falls_back_within_a_rotation_and_resumes(trial, probe_path, fault):
    eng, preds, t, trust, status = run_with_status(trial, faulted(trial, fault))
    assert_gap_free(preds, t)
    assert np.all(trust[(t > FAULT_S - 10) & (t < FAULT_S)] > 10.0)  # active before
    # trust 0 within a rotation + the background delay, not before the scan was due
    drop = t[(t >= FAULT_S) & (trust == 0)][0]
    assert LAG_S < drop - FAULT_S <= FALLBACK_S + 1e-6
    # from then on until the radar is back: the probe path, bit for bit (its std too)
    out = (t >= drop) & (t < BACK_S)
    assert np.all(trust[out] == 0) and not any(status[i].active for i in np.nonzero(out)[0])
    for i in np.nonzero(out)[0]:
        p, a = preds[i], probe_path[preds[i].stamp_s]
        np.testing.assert_array_equal(p.trajectory_rad, a.trajectory_rad)
        np.testing.assert_array_equal(p.trajectory_std_rad, a.trajectory_std_rad)
    # back within a minute, and active from then on
    back = np.nonzero((t >= BACK_S) & (trust > 0))[0]
    assert back.size and t[back[0]] - BACK_S <= RESUME_S
    assert status[back[0]].active and np.all(trust[back[0]:] > 0)
    assert np.all(trust[t > BACK_S + 30] > 10.0)
    # counted: the probe path alone at every instant without a fresh field
    c = eng.status().counters
    lost = sum(1 for s in trial[2] if FAULT_S <= trial_s(trial, s) < BACK_S)
    assert lost == 8
    assert c["radar_stale"] == int(np.sum(trust[t > 40.0] == 0))
    if fault == "stopped":
        assert c["radar_scans_missing"] == lost and c["radar_scans_shadowed"] == 0
    else:
        assert c["radar_scans_shadowed"] == lost and c["radar_scans_missing"] == 0
        i = np.nonzero(t < BACK_S)[0][-1]
        assert status[i].coverage == 0.0
    i = np.nonzero(t < BACK_S + LAG_S)[0][-1]  # the newest scan used: before the fault
    assert status[i].age_s > BACK_S - FAULT_S
    assert c["radar_scans_far"] == 0 and c["radar_scans_late"] == 0


def window_scores(trial, eng, preds, t_from, t_to, horizons):
    """(relative rms error, 1-sigma share) per horizon of the predictions made in
    [t_from, t_to) trial s."""
    tr, t = trial[0], trial[1]
    stamps = np.array([p.stamp_s for p in preds])
    sel = (stamps - t[0] >= t_from) & (stamps - t[0] < t_to)
    r = score(stamps[sel], np.array([p.trajectory_rad for p in preds])[sel],
              np.array([p.valid for p in preds])[sel], horizons, t, tr["pitch"], eng.config,
              t[0], np.array([p.trajectory_std_rad for p in preds])[sel])
    return np.array(r["relative_rms_error"]), np.array(r["coverage_1sigma"])


def test_after_a_long_outage_the_look_ahead_returns_rebuilt():
    """2 min without scans: the normal equations and the gain evidence have faded; the
    look-ahead returns within a minute, as accurate and as calibrated as before."""
    off_s, back_s = 60.0, 180.0
    trial = make_trial(back_s + 90.0)
    scans = [s for s in trial[2] if not off_s <= trial_s(trial, s) < back_s]
    eng, preds, t, trust, status = run_with_status(trial, scans)
    assert_gap_free(preds, t)
    back = t[(t >= back_s) & (trust > 0)][0]
    assert back - back_s <= RESUME_S and np.all(trust[t >= back] > 0)
    rel, c1 = window_scores(trial, eng, preds, back, back + 20.0, (12.0, 20.0))
    # measured 0.04 / 0.06, 1-sigma 0.77 / 0.68 (uninterrupted: 0.05 / 0.07); a gain
    # estimate taken while the field rebuilt went to its bound 2: 0.32 / 0.39, 0.2 / 0.07
    assert np.all(rel < 0.12) and np.all(c1 > 0.5), (rel, c1)
    gains = [s.gain for s, ts in zip(status, t) if ts >= back_s and s.gain is not None]
    assert all(0.8 < g < 1.2 for g in gains)


def test_one_lost_scan_costs_at_most_a_rotation(trial):
    lost_s = FAULT_S + 5 * ROTATION_S
    scans = [s for s in trial[2] if trial_s(trial, s) != lost_s]
    eng, preds, t, trust, _ = run_with_status(trial, scans)
    assert_gap_free(preds, t)
    assert eng.status().counters["radar_scans_missing"] == 1
    off = t[(t > 40.0) & (trust == 0)]
    assert off.size == 0 or (off[0] - lost_s <= FALLBACK_S + 1e-6 and
                             off[-1] - off[0] <= ROTATION_S + DELAY_S + 1e-6)


def test_far_stamped_scans_are_dropped_and_never_used(trial):
    scans, sweep = trial[2], trial[3]
    arrival = [s.stamp_ns * 1e-9 + sweep for s in scans]
    far = {10: int(1e15), 30: -int(100e9)}  # index -> stamp offset, ns (+1e6 s, -100 s)
    bad_scans, bad_arrival = [], []
    for i, (s, a) in enumerate(zip(scans, arrival)):
        bad_scans.append(s)
        bad_arrival.append(a)
        if i in far:  # a copy of scan i, stamped far off, arriving just after it
            bad_scans.append(replace(s, stamp_ns=s.stamp_ns + far[i]))
            bad_arrival.append(a + 0.01)
    eng, preds = run(trial, scans=bad_scans, arrival_s=bad_arrival)
    ref, ref_preds = run(trial)
    assert len(preds) == len(ref_preds)
    for p, q in zip(preds, ref_preds):
        assert p.valid == q.valid and p.trust_horizon_s == q.trust_horizon_s
        np.testing.assert_array_equal(p.trajectory_rad, q.trajectory_rad)
        np.testing.assert_array_equal(p.trajectory_std_rad, q.trajectory_std_rad)
        np.testing.assert_array_equal(p.heave_trajectory_m, q.heave_trajectory_m)
    c, r = eng.status().counters, ref.status().counters
    assert c["radar_scans_far"] == 2 and c["radar_scans"] == r["radar_scans"] + 2
    assert {k: v for k, v in c.items() if k not in ("radar_scans_far", "radar_scans")} == \
        {k: v for k, v in r.items() if k not in ("radar_scans_far", "radar_scans")}
    assert eng.status().radar.gain == ref.status().radar.gain


GAIN_FROM_S, GAIN_RAMP_S, GAIN_END = 60.0, 600.0, 1.3  #: 1.0 -> 1.3 over 10 min
#: |g_hat / g - 1| from GAIN_CHECK_S on (the estimate's 120-s memory lags the drift: measured
#: 0.92-0.93 over the ramp, 0.97-0.98 with a constant gain; a held estimate: 0.77 at the end)
GAIN_TOL = 0.1
GAIN_CHECK_S = 180.0


def drifting_gain(ts):
    return 1.0 + (GAIN_END - 1.0) * np.clip((ts - GAIN_FROM_S) / GAIN_RAMP_S, 0.0, 1.0)


def test_gain_estimate_follows_a_drift():
    duration = GAIN_FROM_S + GAIN_RAMP_S + 60.0
    trial = make_trial(duration, drifting_gain)
    seen = []

    def each(e, p):
        ts = p.stamp_s - trial[1][0]
        if round(ts / DT) % 100 == 0:  # every 10 s
            seen.append((ts, e.radar.status(p.stamp_s).gain))

    eng, preds = run(trial, each=each)
    assert_gap_free(preds, np.array([p.stamp_s for p in preds]) - trial[1][0])
    ts, g = np.array([(a, b if b is not None else np.nan) for a, b in seen]).T
    late = ts >= GAIN_CHECK_S
    ratio = g[late] / drifting_gain(ts[late])
    assert np.all(np.abs(ratio - 1.0) <= GAIN_TOL), np.round(ratio, 3)
    assert g[-1] > 1.15  # it followed, not held the start
    assert eng.status().radar.gain == pytest.approx(g[-1], abs=0.02)
    rel = rel_errors(trial, eng, preds, (12.0, 20.0))
    assert rel[0] < 0.12 and rel[1] < 0.12  # kept its skill (constant gain: 0.05-0.06)
