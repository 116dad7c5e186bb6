"""Online residuals against the measured pitch: exact scores, hygiene, std coverage,
interleaving."""

import numpy as np
import pytest
from engine_fixtures import _push_all, _run_with_pitch, _sea, forrestal_kernel

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.physics.kernel import pitch_kernel


@pytest.fixture(scope="module")
def kernel():
    return forrestal_kernel()


def test_push_pitch_scores_earlier_predictions_exactly(kernel):
    """With an (effectively) infinite time constant the online scores are plain means of the
    errors of the predictions made h steps before each pitch sample."""
    t, eta, pitch = _sea(150.0, seed=15)
    cfg = StreamingConfig(method="kernel", residual_time_constant_s=1e12)
    eng = StreamingPredictor(kernel, cfg)
    preds = []
    for ti, ei, pi in zip(t, eta, pitch):
        preds.extend(eng.push(ti, ei))
        eng.push_pitch(ti, pi)
    traj = np.array([p.trajectory_rad for p in preds])
    valid = np.array([p.valid for p in preds])
    sk = eng.online_skill()
    for h in (0, 30, 60, 120):
        made = np.nonzero(valid)[0]
        made = made[made + h < t.size]
        e = traj[made, h] - pitch[made + h]
        assert sk.samples[h] == made.size
        assert sk.rms_error_rad[h] == pytest.approx(np.sqrt(np.mean(e ** 2)), rel=1e-9)
        assert sk.relative_rms_error[h] == pytest.approx(
            np.sqrt(np.mean(e ** 2) / np.mean(pitch[made + h] ** 2)), rel=1e-9)
    st = eng.status().online_skill
    assert st.horizon_s == pytest.approx(6.0) and st.samples == sk.samples[60]
    assert eng.counters["pitch_received"] == t.size and eng.counters["pitch_rejected"] == 0


def test_push_pitch_hygiene_and_interpolation(kernel):
    t, eta, pitch = _sea(80.0, seed=16)
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel",
                                                     residual_time_constant_s=1e12))
    _push_all(eng, t[:700], eta[:700])
    # pitch lagging the waves by ~3 s (< pitch_max_lag_s): all horizons still scored
    assert eng.push_pitch(t[670] + 0.05, pitch[670]) == 0  # first sample: between grid points
    eng.push_pitch(float("nan"), 0.0)
    eng.push_pitch(t[670], 0.0)  # backwards
    eng.push_pitch(t[672] + 0.05, float("inf"))
    assert eng.counters["pitch_rejected"] == 3
    n = eng.push_pitch(t[672] + 0.05, pitch[672])  # interpolated to grid 671 and 672
    assert n == 2 * eng.n_h  # every horizon of both grid instants had a valid prediction
    assert eng.online_skill().samples[0] == 2
    # a pitch sample after a gap > max_gap_s starts afresh (no interpolation across it), once
    # 5 consistent stamps show the gap is real (one stamp 1.8 s ahead could be a glitch)
    scores = [eng.push_pitch(t[690 + j], pitch[690 + j]) for j in range(5)]
    assert scores == [0] * 4 + [5 * eng.n_h]
    assert eng.online_skill().samples[0] == 7


def test_push_pitch_does_not_change_predictions_and_fixes_short_crested_std(kernel):
    """On a short-crested sea the analytic std (long-crested assumption) is far too small;
    the measured model-error term brings 1/2-sigma coverage within 10 points of 68/95 %."""
    from ship_motion_predictor.sim.simulator import TrialConfig, simulate
    tr = simulate(TrialConfig(spreading_s=2.0, noise_m=0.05, duration_s=900.0, seed=21))
    k = pitch_kernel(tr.sea.tf, tr.config.speed_m_s, 0.0, tr.sea.probe_x_m)
    t, eta, pitch = tr.t_s, tr["eta_probe"], tr["pitch"]
    for method in ("kernel", "hybrid"):
        a = StreamingPredictor(k, StreamingConfig(method=method))
        b = StreamingPredictor(k, StreamingConfig(method=method))
        pa, pb = [], []
        for ti, ei, pi in zip(t, eta, pitch):
            pa.extend(a.push(ti, ei))
            pb.extend(b.push(ti, ei))
            b.push_pitch(ti, pi)
        ta = np.array([p.trajectory_rad for p in pa])
        tb = np.array([p.trajectory_rad for p in pb])
        ok = np.array([p.valid for p in pa])
        np.testing.assert_array_equal(ta[ok], tb[ok])  # predictions are untouched
        for preds, want in ((pa, False), (pb, True)):
            sd = np.array([p.trajectory_std_rad for p in preds])
            cov1, cov2 = [], []
            for h in (10, 30, 60, 90, 120):
                idx = np.nonzero(ok)[0]
                idx = idx[(idx >= 600) & (idx + h < t.size)]  # after 60 s of scores
                z = np.abs(ta[idx, h] - pitch[idx + h]) / sd[idx, h]
                cov1.append(np.mean(z <= 1))
                cov2.append(np.mean(z <= 2))
            good = np.all(np.abs(np.array(cov1) - 0.68) <= 0.10) and np.all(
                np.abs(np.array(cov2) - 0.95) <= 0.10)
            assert good == want, (method, want, cov1, cov2)


def test_reconfigure_resets_online_residuals(kernel):
    t, eta, pitch = _sea(80.0, seed=17)
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel"))
    for ti, ei, pi in zip(t[:600], eta[:600], pitch[:600]):
        eng.push(ti, ei)
        eng.push_pitch(ti, pi)
    assert eng.online_skill().samples[0] > 0
    eng.reconfigure(horizon_s=3.0)  # same predictor: scores kept
    assert eng.online_skill().samples[0] > 0
    eng.reconfigure(method="hybrid")
    assert eng.online_skill().samples[0] == 0


def test_online_std_does_not_depend_on_pitch_and_wave_interleaving(kernel):
    """Pitch ahead of the waves, in step, or lagging (< pitch_max_lag_s): same stds, same
    online skill, because scores enter the model-error term at a fixed grid lag."""
    t, eta, pitch = _sea(240.0, seed=20)
    cfg = StreamingConfig(method="kernel", residual_min_samples=50)
    runs = []
    for lead in (0, 30, -20, -45):
        eng = StreamingPredictor(kernel, cfg)
        runs.append((_run_with_pitch(eng, t, eta, pitch, lead), eng))
    (tr0, sd0), e0 = runs[0]
    assert e0.residuals.model_err_on and e0.counters["pitch_late"] == 0
    for (tr, sd), eng in runs[1:]:
        np.testing.assert_array_equal(tr, tr0)
        np.testing.assert_array_equal(sd, sd0)
        assert eng.online_skill() == e0.online_skill()
        assert eng.counters["pitch_late"] == 0
    sk = e0.online_skill()
    assert all(0.0 <= c <= 1.0 for c in sk.coverage_1sigma)
    assert e0.status().online_skill.coverage_1sigma == sk.coverage_1sigma[60]
