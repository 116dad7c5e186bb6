"""Input hygiene and resampling: counters, gaps, rate changes, the robust spike test."""

import numpy as np
import pytest
from engine_fixtures import DT, _push_all, _sea, forrestal_kernel

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor


@pytest.fixture(scope="module")
def kernel():
    return forrestal_kernel()


def test_hygiene_cases_counted(kernel):
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel"))
    t, eta, _ = _sea(20.0, seed=5)
    c = eng.counters
    for i in range(50):
        eng.push(t[i], eta[i])
    assert c["accepted"] == 50 and c["grid_samples"] == 50
    eng.push(t[50], float("nan"))
    eng.push(t[50], float("inf"))
    eng.push(t[50], -float("inf"))
    eng.push(t[50], 20.0)  # |eta| > 15 m
    eng.push(t[50], eta[49] + 3.0)  # 3 m in 0.1 s = 30 m/s > 10 m/s
    eng.push(t[49], eta[49])  # repeated stamp
    eng.push(t[30], eta[30])  # backwards
    eng.push(float("nan"), 0.0)
    assert (c["nan"], c["inf"], c["out_of_range"], c["spike_rate"], c["repeated"],
            c["backwards"], c["bad_stamp"]) == (1, 2, 1, 1, 1, 1, 1)
    assert c["grid_samples"] == 50  # nothing rejected reached the grid
    out = eng.push(t[50], eta[50])  # a good sample after the spike is accepted
    assert len(out) == 1 and c["accepted"] == 51
    # short gap (0.7 s, samples 51..57 missing): bridged by interpolation
    out = eng.push(t[58], eta[58])
    assert [p.stamp_s for p in out] == pytest.approx(list(t[51:59]))
    assert (c["gaps_bridged"], c["samples_bridged"], c["long_gaps"]) == (1, 7, 0)
    v = eng.history(9)
    np.testing.assert_allclose(v[1:8], np.interp(t[51:58], [t[50], t[58]], [eta[50], eta[58]]))
    assert c["received"] == 60


def test_long_gap_refills_and_recovers_after_tau_e(kernel):
    t, eta, _ = _sea(200.0, seed=6)
    eng = StreamingPredictor(kernel, StreamingConfig(method="hybrid"))
    keep = (t < 60.0) | (t >= 62.0)  # 2 s gap > max_gap 1 s
    preds = _push_all(eng, t[keep], eta[keep])
    assert eng.counters["long_gaps"] == 1 and eng.counters["gaps_bridged"] == 0
    stamps = np.array([p.stamp_s for p in preds])
    valid = np.array([p.valid for p in preds])
    assert valid[(stamps > 37.0) & (stamps < 60.0)].all()
    after = stamps >= 62.0 - 1e-9
    first_valid = stamps[after & valid][0]
    assert first_valid == pytest.approx(62.0 + 35.9)  # tau_e of clean history again
    bad = [p for p in preds if 62.0 <= p.stamp_s < 97.85]
    assert all(p.validity == "refilling" and np.isnan(p.pitch_rad) for p in bad)
    assert valid[stamps >= first_valid].all()
    assert eng.validity == "valid"


def test_change_of_input_rate(kernel):
    t, eta, _ = _sea(120.0, seed=7)
    fast = t < 50.0
    sel = np.concatenate([np.nonzero(fast)[0], np.nonzero(~fast)[0][::4]])  # 10 Hz -> 2.5 Hz
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel"))
    preds = _push_all(eng, t[sel], eta[sel])
    c = eng.counters
    assert c["rate_changes"] == 1 and c["long_gaps"] == 0
    assert c["gaps_bridged"] == 3  # until 3 of the last 5 intervals are the new rate
    assert eng.input_interval_s == pytest.approx(0.4, rel=1e-6)
    stamps = np.array([p.stamp_s for p in preds])
    np.testing.assert_allclose(np.diff(stamps), DT, atol=1e-9)  # grid stays uniform
    assert stamps[-1] == pytest.approx(t[sel][-1])


def test_robust_spike_test_rejects_slow_excursions(kernel):
    """A multi-second excursion of ~20 robust stds, within the absolute and rate limits, is
    rejected as 'spike' (the Spotter record has such); clean data never triggers it."""
    t, eta, _ = _sea(200.0, seed=12, hs=0.6, tp=5.0)
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel"))
    c = eng.counters
    _push_all(eng, t[:1000], eta[:1000])
    assert c["spike"] == 0 and eng.gate.spike.reference is not None
    ref = eng.gate.spike.reference
    med, scale = ref.median_m, ref.scale_m
    assert scale == pytest.approx(np.std(eta[:1000]), rel=0.2)
    bump = eta.copy()
    ex = slice(1000, 1008)  # 0.8 s excursion to -3 m: 4 m/s < 10 m/s, |eta| < 15 m
    bump[ex] = eta[ex] - np.array([0.5, 1.5, 2.5, 3.0, 3.0, 2.5, 1.5, 0.5])
    z = np.abs(bump[ex] - med) / scale
    for ti, ei in zip(t[1000:1010], bump[1000:1010]):
        eng.push(ti, ei)
    assert c["spike"] == int(np.sum(z > 8.0)) >= 5
    assert c["spike_rate"] == 0 and c["out_of_range"] == 0
    assert np.all(np.abs(eng.history(30)) < 1.5)  # nothing of the excursion reached the grid
    _push_all(eng, t[1010:], bump[1010:])
    assert c["spike"] == int(np.sum(z > 8.0)) and c["spike_resets"] == 0


def test_robust_spike_reference_rebuilt_after_lasting_change(kernel):
    """A genuine lasting jump (not a spike) is accepted after spike_reset_s."""
    t, eta, _ = _sea(300.0, seed=13, hs=0.6, tp=5.0)
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel"))
    _push_all(eng, t[:1000], eta[:1000])
    step = eta.copy()
    step[1000:] += 5.0  # lasting offset of > 30 robust stds
    preds = _push_all(eng, t[1000:], step[1000:])
    c = eng.counters
    assert c["spike_resets"] == 1 and 95 <= c["spike"] <= 101  # ~10 s rejected, then accepted
    assert c["long_gaps"] == 1 and preds[-1].valid
    assert eng.gate.spike.reference.median_m == pytest.approx(5.0, abs=0.3)


def test_robust_spike_test_can_be_disabled(kernel):
    t, eta, _ = _sea(150.0, seed=14, hs=0.6, tp=5.0)
    bump = eta.copy()
    bump[1000:1004] -= 2.0
    eng = StreamingPredictor(kernel, StreamingConfig(method="kernel", spike_mad_factor=0.0))
    _push_all(eng, t, bump)
    assert eng.counters["spike"] == 0
