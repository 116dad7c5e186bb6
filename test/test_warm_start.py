"""Warm start: predictions from min_history_s of probe history, the missing kernel in the std."""

import numpy as np
import pytest

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.engine.warm_start import warm_plan
from ship_motion_predictor.physics.kernel import pitch_kernel
from ship_motion_predictor.physics.transfer_function import forrestal
from ship_motion_predictor.physics.units import knots_to_m_s
from ship_motion_predictor.sensor.heave_compensation import COLD_START_S
from ship_motion_predictor.sim.simulator import TrialConfig, simulate


@pytest.fixture(scope="module")
def trial():
    tr = simulate(TrialConfig(hs_m=5.0, tp_s=12.4, speed_m_s=knots_to_m_s(20),
                              duration_s=1000.0, noise_m=0.05, seed=4))
    tf = forrestal()
    return tr, pitch_kernel(tf, knots_to_m_s(20), 0.0, tf.default_probe_x_m())


def run(trial, min_history_s, gaps_every_s=100.0, sensor_age_s=None):
    """Feed the trial with a 2 s hole every ``gaps_every_s`` (each restarts the stream); the
    probe record is settled (no heave-filter cold start: ``sensor_age_s`` None)."""
    tr, kernel = trial
    eng = StreamingPredictor(kernel, StreamingConfig(method="hybrid", min_history_s=min_history_s,
                                                     sensor_age_s=sensor_age_s))
    out = []
    for t, eta, pitch in zip(tr.t_s, tr.data["eta_probe"], tr.data["pitch"]):
        if t % gaps_every_s >= gaps_every_s - 2.0:
            continue
        out += eng.push(t, eta)
        eng.push_pitch(t, pitch)
    return eng, out


def test_predictions_start_after_min_history_and_full_numbers_are_unchanged(trial):
    eng_full, full = run(trial, None)
    eng_warm, warm = run(trial, 24.0)
    assert eng_full.counters["warm_predictions"] == 0
    assert eng_warm.counters["warm_predictions"] == 10 * 120  # 12 s per stream start
    first = [p.stamp_s for p in warm if p.valid][0]
    assert first == pytest.approx(23.9, abs=0.05)
    # once tau_e is buffered the predictions are the same bits as without the warm start
    by_t = {p.stamp_s: p for p in full if p.valid}
    late = [p for p in warm if p.valid and p.stamp_s in by_t and p.stamp_s % 100.0 > 60.0]
    assert len(late) > 3000
    for p in late[::50]:
        np.testing.assert_array_equal(p.trajectory_rad, by_t[p.stamp_s].trajectory_rad)
        np.testing.assert_array_equal(p.trajectory_std_rad, by_t[p.stamp_s].trajectory_std_rad)


def test_warm_predictions_are_honest(trial):
    tr, _ = trial
    _, warm = run(trial, 24.0)
    pitch = dict(zip(np.round(tr.t_s, 1), tr.data["pitch"]))
    errs, stds = [], []
    for p in warm:
        if p.valid and 22.0 < p.stamp_s % 100.0 < 34.0:  # the warm-start predictions
            for h in (0, 30, 60, 90):
                y = pitch.get(round(p.stamp_s + h * 0.1, 1))
                if y is not None:
                    errs.append(p.trajectory_rad[h] - y)
                    stds.append(p.trajectory_std_rad[h])
    errs, stds = np.abs(errs), np.array(stds)
    assert len(errs) > 2000
    assert 0.58 < np.mean(errs <= stds) < 0.80  # measured 0.69 (0.93 inside 2 sigma)
    assert 0.88 < np.mean(errs <= 2 * stds) < 0.99


def test_warm_plan_moves_the_oldest_taps_into_the_tail(trial):
    _, kernel = trial
    from ship_motion_predictor.engine.plan import build_plan

    plan = build_plan(kernel, StreamingConfig(method="kernel"), 0)
    wp = warm_plan(plan, 240)
    assert wp.w_rev.shape[1] == 240 and wp.w_tail.shape[1] == plan.w_tail.shape[1] + 120
    np.testing.assert_array_equal(wp.w_rev, plan.w_rev[:, -240:])
    np.testing.assert_array_equal(wp.w_tail[:, 0], plan.w_rev[:, -241])  # lag 240


def test_min_history_is_checked():
    with pytest.raises(ValueError, match="min_history_s"):
        StreamingConfig(min_history_s=-1.0)
    assert StreamingConfig(min_history_s=100.0).min_history_s == 100.0  # >= tau_e: off
    assert StreamingConfig().min_history_s is None  # the core's default (evaluate): off


def test_warm_levels_are_background_jobs(trial):
    """Each level's statistics and variances come from a job submitted D samples before the
    level starts (never derived in the data path), whichever runner."""
    from ship_motion_predictor.engine.background import ThreadedRunner
    from ship_motion_predictor.engine.warm_start import WarmLevel

    tr, kernel = trial
    cfg = StreamingConfig(method="hybrid", min_history_s=18.0)
    runner = ThreadedRunner(hold=False)
    eng = StreamingPredictor(kernel, cfg, runner=runner)
    ref = StreamingPredictor(kernel, cfg)
    applied = []
    orig = eng.warm.install
    eng.warm.install = lambda lv: (applied.append((lv.m, eng.buffer.filled)), orig(lv))
    out, out_ref = [], []
    for t, eta in zip(tr.t_s[:400], tr.data["eta_probe"][:400]):
        out += eng.push(t, eta)
        out_ref += ref.push(t, eta)
    runner.shutdown()
    assert eng.warm.levels == [180, 300]
    assert applied == [(180, 180), (300, 300)]  # installed as each level starts
    assert isinstance(eng.warm.installed[180], WarmLevel)
    # the warm start derived nothing inline: the one inline derivation is the full path's first
    assert eng.counters["inline_derivations"] == ref.counters["inline_derivations"] == 1
    first = [p.stamp_s for p in out if p.valid][0]
    assert first == pytest.approx(17.9, abs=0.05)
    for p, q in zip(out, out_ref):  # the numbers do not depend on the runner
        np.testing.assert_array_equal(p.trajectory_std_rad, q.trajectory_std_rad)


def test_settling_weights_are_the_sum_of_hat_rows():
    from ship_motion_predictor.engine.warm_start import settling_weights

    rng = np.random.default_rng(1)
    w = rng.normal(size=(3, 7))
    age0, first, scale = 20, 5, 10.0
    u = settling_weights(w, age0, first, scale)
    ref = np.zeros((3, age0 + first + 7))
    for i in range(7):
        a = age0 + first + i
        s = np.arange(a + 1) / scale
        P = np.stack([np.ones_like(s), s, s * s], axis=1)
        hat = P @ np.linalg.solve(P.T @ P, P[-1])  # the fit's value at tau = a, per sample
        ref[:, :a + 1] += w[:, i:i + 1] * hat[None, :]
    np.testing.assert_allclose(u, ref, rtol=1e-9, atol=1e-12)


def test_settling_error_is_the_quadratic_fits_share_of_the_heave():
    """The sensor's cold-start error of eta at sensor age tau (before its blend) is the part
    of the CG heave that the quadratic fit since the start absorbs: sqrt(h' R_z h), the
    model of the warm-start std, against the compensator itself (SS6, 20 kn, 8 seeds)."""
    from scipy.linalg import toeplitz

    from ship_motion_predictor.engine.warm_start import SENSOR_BLEND_S, settling_weights
    from ship_motion_predictor.engine.wave_forecast import autocovariance
    from ship_motion_predictor.sensor.cold_start import ColdStart
    from ship_motion_predictor.sensor.heave_compensation import HeaveCompensator
    from ship_motion_predictor.sim.simulator import SeaTrial

    assert ColdStart(0.01).blend_s[0] == SENSOR_BLEND_S  # the model's quadratic stage
    assert StreamingConfig().sensor_age_s == COLD_START_S  # a stream starts at its warm-up
    windows = [(120, 200), (200, 300), (300, 440)]  # grid steps (0.1 s) since the filter start
    ages = np.arange(120, 440, 5)
    errs, acov = [], []
    for seed in range(1, 9):
        sea = SeaTrial(TrialConfig(hs_m=5.0, tp_s=12.4, speed_m_s=knots_to_m_s(20),
                                   duration_s=600.0, noise_m=0.0, seed=seed))
        t = np.arange(6000) / 10.0
        d = sea.sample(t)
        comp = HeaveCompensator(sea.mount_height_m, mount_x_m=sea.mount_x_m, warmup_s=0.0)
        e = {}
        for i in range(ages[-1] + 1):
            for el in (comp.add_imu(t[i], d["orientation"][i], d["mount_specific_force"][i],
                                    now=t[i]) + comp.add_range(t[i], d["range"][i], now=t[i])):
                k = int(round(el.t * 10))
                e[k] = el.eta - d["eta_probe_true"][k]
        errs.append([e[a] for a in ages])
        acov.append(autocovariance(d["heave"], 600))
    sq = np.array(errs) ** 2
    r = np.mean(acov, axis=0)
    var = []
    for a in ages:
        u = settling_weights(np.ones((1, 1)), 0, int(a), 1000.0)[0]
        R = toeplitz(r[:u.size])
        var.append(u @ R @ u)
    var = np.array(var)
    measured = np.array([np.sqrt(sq[:, (ages >= a) & (ages < b)].mean()) for a, b in windows])
    model = np.array([np.sqrt(var[(ages >= a) & (ages < b)].mean()) for a, b in windows])
    print("measured", measured.round(3), "model", model.round(3))
    np.testing.assert_allclose(model, measured, rtol=0.3)
    assert measured[0] > 2 * measured[-1]  # it does settle


def _cold_start_benchmark():
    import importlib.util

    from conftest import REPO

    spec = importlib.util.spec_from_file_location("cold_start_benchmark",
                                                  REPO / "benchmarks" / "cold_start.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.mark.parametrize("sea_state", ["SS5", "SS6"])
def test_warm_start_std_is_calibrated_after_a_cold_start(sea_state):
    """The whole chain from a cold start (benchmarks/cold_start.py: sensor simulation ->
    heave compensation with its cold start -> engine with the node's min_history_s and K_z):
    the warm-start predictions' errors against the true pitch, 10 seeds (deterministic).
    Without the settling term (``sensor_age_s=None``) T = 0 has 57 % inside 1 sigma and
    84-86 % inside 2 sigma (SS5, SS6), and fails here; with it 66-75 % and 93-97 %."""
    from ship_motion_predictor.nodes.predictor_params import DEFAULT_MIN_HISTORY_S

    bench = _cold_start_benchmark()
    full_from = COLD_START_S + 36.0 - 0.15  # sensor warm-up + tau_e: the full path's first stamp
    rows = []
    for seed in range(1, 11):
        r = bench.run(sea_state, seed, 62.0, DEFAULT_MIN_HISTORY_S)["rows"]
        rows.append(r[r[:, 0] - r[:, 1] < full_from])  # the warm-start predictions
    rows = np.vstack(rows)
    inside = np.abs(rows[:, 2]) <= rows[:, 3]
    inside2 = np.abs(rows[:, 2]) <= 2 * rows[:, 3]
    at0 = rows[:, 1] == 0.0
    ratio = np.sqrt(np.mean(rows[:, 2] ** 2) / np.mean(rows[:, 3] ** 2))
    print(f"{sea_state}: {len(rows)} scores, inside 1 sigma {inside.mean():.2f} (T = 0: "
          f"{inside[at0].mean():.2f}), 2 sigma {inside2.mean():.2f} (T = 0: "
          f"{inside2[at0].mean():.2f}), rms error / rms std "
          f"{ratio:.2f}")
    assert len(rows) >= 4 * 10 * 170  # 18 s of warm start per seed, 4 horizons
    assert 0.58 < inside.mean() < 0.80
    assert 0.88 < inside2.mean() < 0.99
    assert 0.6 < inside[at0].mean() < 0.85 and inside2[at0].mean() > 0.9
    assert 0.7 < ratio < 1.25
