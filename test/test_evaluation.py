"""Offline evaluation: streaming == batch, scoring rules, the SS6 benchmark, wave-forecast skill."""

import numpy as np
import pytest

from ship_motion_predictor.app.evaluation import (
    batch_predictions,
    evaluate,
    evaluate_wave_forecast,
    stream_predictions,
)
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.physics import transfer_function as tfm
from ship_motion_predictor.physics.encounter_frequency import (
    encounter_frequency,
    transport_wavenumber,
)
from ship_motion_predictor.physics.kernel import pitch_kernel
from ship_motion_predictor.physics.units import knots_to_m_s

DT = 0.1


@pytest.fixture(scope="module")
def kernel():
    tf = tfm.forrestal()
    return pitch_kernel(tf, knots_to_m_s(20.0), 0.0, tf.default_probe_x_m())


def _sea(duration, seed=0, hs=5.0, tp=12.0, noise_m=0.0, n=400):
    """SS6-like long-crested head sea, 20 kn: probe elevation (+ noise) and exact pitch."""
    rng = np.random.default_rng(seed)
    tf = tfm.forrestal()
    v = knots_to_m_s(20.0)
    w = np.sort(rng.uniform(0.2, 2.5, n))
    wp = 2 * np.pi / tp
    s = 5 / 16 * hs ** 2 * wp ** 4 / w ** 5 * np.exp(-1.25 * (wp / w) ** 4)
    a = np.sqrt(2 * s * 2.3 / n)
    we = encounter_frequency(w, v, 0.0)
    ph = rng.uniform(0, 2 * np.pi, n)
    t = np.arange(int(round(duration / DT))) * DT
    arg = np.outer(t, we) + ph
    eta = np.cos(arg) @ a
    trans = tf.pitch(w, v, 0.0) * np.exp(-1j * transport_wavenumber(we, v, 0.0)
                                         * tf.default_probe_x_m())
    pitch = np.real(np.exp(1j * arg) @ (a * trans))
    return t, eta + noise_m * rng.standard_normal(t.size), pitch


@pytest.mark.parametrize("method", ["kernel", "hybrid"])
def test_streaming_equals_batch(kernel, method):
    t, eta, pitch = _sea(300.0, seed=1, noise_m=0.05)
    t = t + 1.7e4  # absolute stamps, grid not starting at 0
    cfg = StreamingConfig(method=method)
    s1, tr1, sd1, v1, _ = stream_predictions(t, eta, kernel, cfg)
    s2, tr2, v2 = batch_predictions(t, eta, kernel, cfg)
    np.testing.assert_array_equal(s1, s2)
    np.testing.assert_array_equal(v1, v2)
    assert v1.sum() > 2000
    assert np.max(np.abs(tr1[v1] - tr2[v2])) < 1e-9
    r1 = evaluate(t, eta, t, pitch, kernel, cfg, path="streaming")
    r2 = evaluate(t, eta, t, pitch, kernel, cfg, path="batch")
    np.testing.assert_allclose(r1["relative_rms_error"], r2["relative_rms_error"], atol=1e-9)
    assert r1["samples"] == r2["samples"]


def test_evaluate_result_and_skipping(kernel):
    t, eta, pitch = _sea(120.0, seed=2)
    bad = np.arange(600, 625)  # 2.5 s of NaN: a long gap, predictions invalid while refilling
    eta = eta.copy()
    eta[bad] = np.nan
    cfg = StreamingConfig(method="kernel")
    r = evaluate(t, eta, t, pitch, kernel, cfg, horizons_s=[0.0, 6.0])
    assert {"method", "horizons_s", "relative_rms_error", "correlation", "samples"} <= set(r)
    assert r["method"] == "kernel" and r["horizons_s"] == [0.0, 6.0]
    assert r["counters"]["nan"] == 25 and r["counters"]["long_gaps"] == 1
    # valid from 35.9 s to the gap and from 62.5 + 35.9 s on; skip the first tau_e + T;
    # t + T must stay inside the record
    valid = ((t >= 35.9 - 1e-9) & (t <= 59.9 + 1e-9)) | (t >= 62.5 + 35.9 - 1e-9)
    for T, n in zip((0.0, 6.0), r["samples"]):
        expect = np.sum(valid & (t >= 36.0 + T - 1e-9) & (t + T <= t[-1] + 1e-9))
        assert n == expect
    assert r["relative_rms_error"][0] < 0.15 and r["correlation"][0] > 0.98


def test_ss6_head_sea_benchmark(kernel, capsys):
    """The hybrid's targets on a synthetic SS6 20 kn head sea with 5 cm probe noise."""
    t, eta, pitch = _sea(900.0, seed=3, noise_m=0.05)
    hs = [float(h) for h in range(13)]
    rk = evaluate(t, eta, t, pitch, kernel, StreamingConfig(method="kernel"), horizons_s=hs)
    rh = evaluate(t, eta, t, pitch, kernel, StreamingConfig(method="hybrid"), horizons_s=hs)
    ek, eh = np.array(rk["relative_rms_error"]), np.array(rh["relative_rms_error"])
    with capsys.disabled():
        print("\nT s     ", hs)
        print("kernel  ", np.round(ek, 3).tolist())
        print("hybrid  ", np.round(eh, 3).tolist())
        print("hyb 1sig", np.round(rh["coverage_1sigma"], 2).tolist())
        print("hyb 2sig", np.round(rh["coverage_2sigma"], 2).tolist())
        print("ker 1sig", np.round(rk["coverage_1sigma"], 2).tolist())
        print("ker 2sig", np.round(rk["coverage_2sigma"], 2).tolist())
    assert eh[9] <= ek[6]
    assert np.all(eh <= ek + 0.02)
    for r in (rk, rh):
        c1, c2 = np.array(r["coverage_1sigma"][1:]), np.array(r["coverage_2sigma"][1:])
        assert np.all(np.abs(c1 - 0.68) <= 0.10) and np.all(np.abs(c2 - 0.95) <= 0.10)


def test_wave_forecast_skill_beats_persistence():
    t, eta, _ = _sea(400.0, seed=4, noise_m=0.05)
    r = evaluate_wave_forecast(t, eta, [1.0, 2.0, 3.0])
    assert r["horizons_s"] == [1.0, 2.0, 3.0] and len(r["samples"]) == 3
    e, p = np.array(r["relative_rms_error"]), np.array(r["persistence_relative_rms_error"])
    assert np.all(e < p) and e[0] < 0.7
    assert min(r["samples"]) > 3000


def test_online_pitch_never_uses_future_pitch(kernel):
    """Pitch is fed interleaved by stamp, only samples stamped <= the current wave stamp:
    replacing the pitch after t0 by garbage changes nothing emitted up to t0."""
    t, eta, pitch = _sea(200.0, seed=5, noise_m=0.05)
    cfg = StreamingConfig(method="kernel", residual_min_samples=10)
    t0 = 120.0
    bad = pitch.copy()
    bad[t > t0 + 1e-9] = 1.0  # absurd pitch after t0
    s1, tr1, sd1, v1, e1 = stream_predictions(t, eta, kernel, cfg, t, pitch)
    s2, tr2, sd2, v2, e2 = stream_predictions(t, eta, kernel, cfg, t, bad)
    upto = s1 <= t0 + 1e-9
    np.testing.assert_array_equal(sd1[upto & v1], sd2[upto & v2])
    assert not np.allclose(sd1[~upto & v1], sd2[~upto & v2])  # later ones did see it
    np.testing.assert_array_equal(tr1[v1], tr2[v2])  # predictions never depend on pitch
    assert e1.counters["pitch_received"] == t.size


def test_streaming_with_pitch_equals_batch(kernel):
    t, eta, pitch = _sea(300.0, seed=6, noise_m=0.05)
    for method in ("kernel", "hybrid"):
        cfg = StreamingConfig(method=method)
        s1, tr1, sd1, v1, eng = stream_predictions(t, eta, kernel, cfg, t, pitch)
        s2, tr2, v2 = batch_predictions(t, eta, kernel, cfg)
        np.testing.assert_array_equal(v1, v2)
        assert np.max(np.abs(tr1[v1] - tr2[v2])) < 1e-9
        assert eng.counters["pitch_scored"] > 2000
        r1 = evaluate(t, eta, t, pitch, kernel, cfg, horizons_s=[0.0, 6.0])
        r0 = evaluate(t, eta, t, pitch, kernel, cfg, horizons_s=[0.0, 6.0], online_pitch=False)
        assert r1["relative_rms_error"] == r0["relative_rms_error"]
        assert r1["counters"]["pitch_scored"] > 0 and r0["counters"]["pitch_scored"] == 0


def test_short_crested_calibration_with_online_pitch():
    """The analytic std assumes long-crested seas; on s = 2 its coverage is far too low.  Fed
    the measured pitch, both methods come within 10 points of 68 % / 95 % at every T > 0."""
    from ship_motion_predictor.sim.simulator import TrialConfig, simulate
    tr = simulate(TrialConfig(spreading_s=2.0, noise_m=0.05, duration_s=1200.0, seed=7))
    k = pitch_kernel(tr.sea.tf, tr.config.speed_m_s, 0.0, tr.sea.probe_x_m)
    hs = [1.0, 3.0, 6.0, 9.0, 12.0]
    for method in ("kernel", "hybrid"):
        cfg = StreamingConfig(method=method)
        args = (tr.t_s, tr["eta_probe"], tr.t_s, tr["pitch"], k, cfg)
        off = evaluate(*args, horizons_s=hs, online_pitch=False)
        on = evaluate(*args, horizons_s=hs)
        c1, c2 = np.array(on["coverage_1sigma"]), np.array(on["coverage_2sigma"])
        assert np.all(np.abs(c1 - 0.68) <= 0.10) and np.all(np.abs(c2 - 0.95) <= 0.10), (c1, c2)
        assert np.all(np.array(off["coverage_1sigma"]) < 0.58)  # the problem being fixed


def test_evaluate_bag_measured_heave_and_without_imu_accel_the_old_heave_std(tmp_path):
    """``evaluate`` on a bag whose /ship/imu gives its specific force scores the heave with the
    measured heave (std calibrated at s = 2); the same bag without it gives the analytic heave
    std exactly, as before; the pitch results are bit-identical either way."""
    from dataclasses import replace

    from ship_motion_predictor.app.evaluation import evaluate_bag, heave_score, run_stream
    from ship_motion_predictor.app.ship_record import ShipRecord
    from ship_motion_predictor.bags import trial_bags as bag_io
    from ship_motion_predictor.engine.setup import EngineSetup, make_engine
    from ship_motion_predictor.sim.mru import MRU5_BIAS_M_S2, MRU5_NOISE_DENSITY
    from ship_motion_predictor.sim.simulator import TrialConfig, simulate

    tr = simulate(TrialConfig(spreading_s=2.0, noise_m=0.05, duration_s=720.0, seed=12,
                              imu_accel_noise_density=MRU5_NOISE_DENSITY,
                              imu_accel_bias_m_s2=MRU5_BIAS_M_S2))
    with_f = bag_io.write_trial(tmp_path / "with.mcap", tr)
    tr.data["imu_specific_force"] = np.zeros_like(tr.data["imu_specific_force"])
    no_f = bag_io.write_trial(tmp_path / "without.mcap", tr)
    setup = EngineSetup(transfer_function=tr.sea.tf, speed_m_s=tr.config.speed_m_s,
                        heading_rad=0.0, probe_x_m=tr.sea.probe_x_m)
    hs = [0.0, 3.0, 6.0]
    r1, r0 = (evaluate_bag(b, setup, hs, score_from_s=450.0) for b in (with_f, no_f))
    for key in ("relative_rms_error", "coverage_1sigma", "coverage_2sigma", "series",
                "online_skill", "heave_relative_rms_error"):
        assert r0[key] == r1[key], key
    assert r0["counters"]["heave_received"] == 0 and r1["counters"]["heave_scored"] > 2000
    assert r1["heave_online_skill"]["samples"][0] > 2000
    # the old heave std: the analytic one, as the engine published it without measured heave
    engine = make_engine(setup.resolved())
    rows = []
    t_w, eta = bag_io.read_wave_height(no_f)
    t_p, pitch = bag_io.read_pitch(no_f)
    ship = ShipRecord.from_bag(no_f, setup.config.follow, "/ship/velocity", "/ship/imu")
    stamps, _, _, valid = run_stream(engine, t_w, eta, t_p, pitch, ship=ship, on_prediction=(
        lambda p: rows.append((p.heave_trajectory_m, np.sqrt(p.analytic_error.heave_var)
                               if p.valid else p.heave_trajectory_std_m))))
    z, z_std = (np.array(a) for a in zip(*rows))
    t_h, heave = bag_io.read_point_z(no_f, "/sim/heave")
    old = heave_score(stamps, z, valid, hs, t_h, heave, replace(setup.config),
                      float(t_w[0]), z_std, 450.0)
    assert {k: r0[k] for k in old} == old
    c1, c2 = np.array(r1["heave_coverage_1sigma"]), np.array(r1["heave_coverage_2sigma"])
    assert np.all(np.abs(c1 - 0.68) <= 0.1) and np.all(c2 >= 0.88), (c1, c2)
    assert np.all(np.array(r0["heave_coverage_1sigma"]) < 0.5)  # the analytic: far too narrow
