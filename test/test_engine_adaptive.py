"""engine: method 'adaptive' -- the streaming engine's hybrid corrected online.

A sea trial of a ship whose pitch RAO is the model's x 0.85 e^{0.25 i},
SS6, 20 kn head seas, 5 cm probe noise, the realistic ship IMU (0.02 deg noise + slow bias);
the engine sees the probe record and the measured pitch in stamp order, as in replay.
"""

import math

import numpy as np
import pytest
from engine_fixtures import ScaledPitch

from ship_motion_predictor.engine.background import ThreadedRunner
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.engine.replay import RawHistory, replay
from ship_motion_predictor.physics.kernel import pitch_kernel
from ship_motion_predictor.physics.transfer_function import forrestal
from ship_motion_predictor.physics.wave_spectrum import SEA_STATES
from ship_motion_predictor.sim.simulator import TrialConfig, simulate

GAIN = 0.85 * np.exp(0.25j)
HORIZONS = (0.0, 3.0, 6.0, 9.0)


def make_trial(duration_s, seed=1):
    hs, tp = SEA_STATES[6]
    cfg = TrialConfig(hs_m=hs, tp_s=tp, noise_m=0.05, duration_s=duration_s, seed=seed)
    model = forrestal()
    trial = simulate(cfg, tf=ScaledPitch(model, GAIN))
    kernel = pitch_kernel(model, cfg.speed_m_s, cfg.heading_rad, model.default_probe_x_m())
    return trial, kernel


def run(trial, kernel, method, pitch=None, runner=None):
    """(engine, trajectories (n, n_h), stds (n, n_h)); row i = the prediction stamped t_s[i].
    ``pitch``: the measured pitch fed (default the trial's IMU; False: none, no IMU)."""
    eng = StreamingPredictor(kernel, StreamingConfig(method=method), runner)
    t = trial.t_s
    traj = np.full((t.size, eng.n_h), np.nan)
    std = traj.copy()
    k0 = int(round(t[0] / eng.dt))

    def keep(p):
        if p.valid:
            i = int(round(p.stamp_s / eng.dt)) - k0
            traj[i], std[i] = p.trajectory_rad, p.trajectory_std_rad
        if runner is not None:
            runner.release()

    pitch = trial["imu_pitch"] if pitch is None else pitch
    t_pitch = t if pitch is not False else np.zeros(0)
    pitch = pitch if pitch is not False else np.zeros(0)
    replay(eng, RawHistory(t, trial["eta_probe"], t_pitch, pitch), keep, trailing_pitch=False)
    return eng, traj, std


def rel_error(traj, truth, rows, h):
    rows = rows[(rows + h < truth.size) & np.isfinite(traj[rows, h])]
    e = traj[rows, h] - truth[rows + h]
    return float(np.sqrt(np.mean(e**2) / np.mean(truth[rows + h] ** 2)))


@pytest.fixture(scope="module")
def mismatch():
    trial, kernel = make_trial(960.0)
    return trial, kernel, run(trial, kernel, "hybrid"), run(trial, kernel, "adaptive")


def test_starts_as_the_hybrid_exactly(mismatch):
    """No training phase: until a horizon has earned its place, adaptive == hybrid."""
    trial, _, (_, h_traj, h_std), (_, a_traj, a_std) = mismatch
    first = int(np.flatnonzero(np.isfinite(h_traj[:, 0]))[0])
    early = slice(first, first + 550)  # 55 s: no horizon has its 600 targets yet
    assert np.isfinite(a_traj[early]).all()
    assert np.array_equal(a_traj[early], h_traj[early])
    assert np.array_equal(a_std[early], h_std[early])
    assert not np.array_equal(a_traj[first + 2000:], h_traj[first + 2000:])


def test_learns_the_transfer_function_error(mismatch):
    """Scored on the second half against the TRUE pitch (relative rms error)."""
    trial, _, (_, h_traj, _), (eng, a_traj, _) = mismatch
    truth = trial["pitch"]
    rows = np.arange(truth.size // 2, truth.size)
    hyb = [rel_error(h_traj, truth, rows, int(h * 10)) for h in HORIZONS]
    ada = [rel_error(a_traj, truth, rows, int(h * 10)) for h in HORIZONS]
    assert min(hyb[:3]) > 0.30, hyb  # the model really is wrong
    assert ada[0] < 0.04 and ada[1] < 0.05 and ada[2] < 0.16 and ada[3] < 0.25, ada
    assert all(a < 0.7 * h for a, h in zip(ada, hyb)), (ada, hyb)
    st = eng.status().adaptive
    assert st.state == "adapted" and st.active_horizons == 13
    assert st.skill_vs_prior < 0.6 and st.correction_size > 0.1
    assert st.counters["fallbacks"] == 0


def test_std_stays_calibrated(mismatch):
    """68 % / 95 % +- 10 points against the measured pitch, every horizon, second half."""
    trial, _, _, (_, a_traj, a_std) = mismatch
    y = trial["imu_pitch"]
    rows = np.arange(y.size // 2, y.size)
    for h in HORIZONS:
        i = int(h * 10)
        r = rows[(rows + i < y.size) & np.isfinite(a_traj[rows, i])]
        z = np.abs(a_traj[r, i] - y[r + i]) / a_std[r, i]
        assert 0.58 <= np.mean(z <= 1) <= 0.78 and 0.92 <= np.mean(z <= 2) <= 0.99, \
            (h, np.mean(z <= 1))


def test_bad_motion_data_does_not_wreck_the_model(mismatch):
    """Spikes (30 of 5 deg) and a frozen IMU (40 s): rejected and counted, and the second
    half is scored as well as with clean data."""
    trial, kernel, _, (_, a_traj, _) = mismatch
    y = trial["imu_pitch"].copy()
    rng = np.random.default_rng(5)
    spikes = rng.choice(np.arange(3000, 9000), 30, replace=False)
    y[spikes] += math.radians(5.0) * rng.choice([-1.0, 1.0], 30)
    y[6000:6400] = y[6000]  # frozen
    eng, b_traj, _ = run(trial, kernel, "adaptive", pitch=y)
    c = eng.status().adaptive.counters
    # a 5-deg spike in one 0.1 s step is 50 deg/s: the engine's pitch gate rejects it first
    spiked = c["pitch_outliers"] + eng.counters["pitch_rate"]
    assert spiked >= 25 and c["pitch_frozen"] >= 390, (c, eng.counters["pitch_rate"])
    truth = trial["pitch"]
    rows = np.arange(7000, truth.size)
    for h in HORIZONS:
        i = int(h * 10)
        assert np.isfinite(b_traj[rows[:-i or None], i]).all()
        assert rel_error(b_traj, truth, rows, i) < 1.15 * rel_error(a_traj, truth, rows, i) \
            + 0.005, h


@pytest.fixture(scope="module")
def short_trial():
    return make_trial(300.0, seed=2)


def test_honest_in_time(short_trial):
    """No prediction uses pitch measured after it was made: change the pitch from instant
    t_cut on and every prediction made at or before t_cut stays bit-identical."""
    trial, kernel = short_trial
    _, a, sa = run(trial, kernel, "adaptive")
    cut = 2000
    y = trial["imu_pitch"].copy()
    y[cut:] = 0.8 * y[cut:] + 0.01
    _, b, sb = run(trial, kernel, "adaptive", pitch=y)
    assert np.array_equal(a[:cut + 1], b[:cut + 1], equal_nan=True)
    assert np.array_equal(sa[:cut + 1], sb[:cut + 1], equal_nan=True)
    assert not np.allclose(a[cut + 2:], b[cut + 2:], equal_nan=True)  # pitch is used


def test_without_measured_pitch_it_is_the_hybrid(short_trial):
    """No /ship/imu (a bag or a live graph without it): no error, nothing learnt, and every
    prediction and std is the hybrid's, bit for bit, over the whole record."""
    trial, kernel = short_trial
    eng, a, sa = run(trial, kernel, "adaptive", pitch=False)
    _, h, sh = run(trial, kernel, "hybrid", pitch=False)
    assert np.isfinite(a[-1]).all()
    assert np.array_equal(a, h, equal_nan=True) and np.array_equal(sa, sh, equal_nan=True)
    st = eng.status().adaptive
    assert st.state == "prior" and st.active_horizons == 0
    assert st.counters["pitch_received"] == 0  # "prior": no update ever made
    _, b, _ = run(trial, kernel, "adaptive")  # with the IMU the same trial is corrected
    assert not np.allclose(a[2500:], b[2500:], equal_nan=True)


def test_threaded_runner_gives_the_same_numbers(short_trial):
    """Live (learning jobs on the node's worker thread) = offline."""
    trial, kernel = short_trial
    _, a, sa = run(trial, kernel, "adaptive")
    runner = ThreadedRunner(hold=True)
    try:
        _, b, sb = run(trial, kernel, "adaptive", runner=runner)
    finally:
        runner.shutdown()
    assert np.array_equal(a, b, equal_nan=True) and np.array_equal(sa, sb, equal_nan=True)


def test_a_rebuilt_engine_keeps_what_was_learnt(mismatch):
    """The node's rebuild (engine/rebuild.py): the same kernel keeps all of the learning
    state; another kernel (a new speed) keeps half of the evidence and earns its place again."""
    trial, kernel, _, (eng, _, _) = mismatch
    same = StreamingPredictor(kernel, StreamingConfig(method="adaptive"))
    same.continue_from(eng)
    assert same.adaptive.state is eng.adaptive.state
    tf = forrestal()
    faster = StreamingPredictor(pitch_kernel(tf, 12.0, 0.0, tf.default_probe_x_m()),
                                StreamingConfig(method="adaptive"))
    faster.continue_from(eng)
    st = faster.adaptive.state
    np.testing.assert_allclose(st.n, 0.5 * eng.adaptive.state.n)
    np.testing.assert_allclose(st.b, 0.5 * eng.adaptive.state.b)
    assert not st.active.any()
    assert faster.counters["reconfigurations"] == eng.counters["reconfigurations"] + 1


def test_reconfigure_switches_the_correction_on_and_off(short_trial):
    _, kernel = short_trial
    eng = StreamingPredictor(kernel, StreamingConfig(method="hybrid"))
    assert eng.adaptive is None and eng.status().adaptive is None
    eng.reconfigure(method="adaptive")
    assert eng.adaptive is not None and eng.status().adaptive.state == "prior"
    eng.reconfigure(method="kernel")
    assert eng.adaptive is None
    with pytest.raises(ValueError, match="transfer function"):
        StreamingPredictor(lambda s: np.zeros_like(s), StreamingConfig(method="adaptive"))
