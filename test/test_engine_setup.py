"""make_engine (transfer function -> kernel -> engine) and replay (the interleaving rule)."""

import math
import os

import numpy as np
import pytest
from engine_fixtures import _sea, forrestal_kernel

from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.engine import StreamingPredictor
from ship_motion_predictor.engine.replay import RawHistory, replay
from ship_motion_predictor.engine.setup import EngineSetup, TransferFunctionCache, make_engine
from ship_motion_predictor.physics import transfer_function as tfm
from ship_motion_predictor.physics.units import knots_to_m_s


def _trajectories(engine, t, eta):
    return np.array([p.trajectory_rad for ti, ei in zip(t, eta) for p in engine.push(ti, ei)])


def test_default_setup_is_the_carrier_at_20_kn_head_seas():
    t, eta, _ = _sea(60.0, seed=30)
    built = make_engine(EngineSetup(config=StreamingConfig(method="kernel")))
    ref = StreamingPredictor(forrestal_kernel(), StreamingConfig(method="kernel"))
    np.testing.assert_array_equal(_trajectories(built, t, eta), _trajectories(ref, t, eta))
    s = EngineSetup().resolved()
    assert s.transfer_function.name == tfm.forrestal().name
    assert s.probe_x_m == pytest.approx(0.5 * 301.8 + 15.24, abs=0.5)
    assert s.speed_m_s == knots_to_m_s(20.0) and s.heading_rad == 0.0
    assert make_engine(s).kernel.probe_x_m == s.probe_x_m


def test_setup_from_an_rao_table_and_explicit_probe(tmp_path):
    tf = tfm.forrestal()
    table = tfm.tabulate(tf, np.linspace(0.2, 2.0, 40), [0.0, 10.0, 15.0], [0.0, 45.0, 90.0])
    path = tmp_path / "rao.csv"
    tfm.write_rao_csv(table, path)
    s = EngineSetup(rao_csv=str(path), speed_m_s=10.0, heading_rad=math.radians(30.0),
                    probe_x_m=120.0).resolved()
    assert isinstance(s.transfer_function, tfm.RaoTable) and s.probe_x_m == 120.0
    k = s.kernel()
    assert (k.speed_m_s, k.heading_rad, k.probe_x_m) == (10.0, math.radians(30.0), 120.0)
    with pytest.raises(ValueError, match="unknown ship"):
        EngineSetup(ship="nimitz").resolved()


def test_transfer_function_cache_reads_a_changed_file_again(tmp_path):
    tf = tfm.forrestal()
    path = tmp_path / "rao.csv"
    tfm.write_rao_csv(tfm.tabulate(tf, np.linspace(0.2, 2.0, 20), [0.0, 10.0], [0.0, 90.0]),
                      path)
    cache = TransferFunctionCache()
    a = cache(None, str(path))
    assert cache(None, str(path)) is a
    os.utime(path, (1.0, 1.0))  # a new mtime: the file may have changed
    b = cache(None, str(path))
    assert b is not a and cache(None, str(path)) is b
    assert cache("forrestal", None) is not b


def test_replay_interleaves_pitch_by_stamp():
    """After each wave sample, every pitch sample stamped at or before it; the rest at the end
    only with trailing_pitch."""
    t, eta, pitch = _sea(200.0, seed=31)
    tp = t + 0.05  # pitch stamped between the wave samples
    cfg = StreamingConfig(method="kernel", residual_min_samples=50)
    ref = StreamingPredictor(forrestal_kernel(), cfg)
    ref_preds, j = [], 0
    for ti, ei in zip(t, eta):
        ref_preds.extend(ref.push(ti, ei))
        while j < tp.size and tp[j] <= ti:
            ref.push_pitch(tp[j], pitch[j])
            j += 1
    assert j == tp.size - 1  # the last pitch sample is after the last wave sample
    for trailing in (False, True):
        eng = StreamingPredictor(forrestal_kernel(), cfg)
        preds = []
        replay(eng, RawHistory(t, eta, tp, pitch), preds.append, trailing_pitch=trailing)
        assert len(preds) == len(ref_preds) == t.size
        np.testing.assert_array_equal([p.trajectory_std_rad for p in preds],
                                      [p.trajectory_std_rad for p in ref_preds])
        assert eng.counters["pitch_received"] == tp.size - (0 if trailing else 1)
    assert eng.residuals.model_err_on
    # pairs in, the same
    pairs = StreamingPredictor(forrestal_kernel(), cfg)
    replay(pairs, RawHistory.from_pairs(list(zip(t, eta)), list(zip(tp, pitch))),
           trailing_pitch=False)
    assert pairs.online_skill() == ref.online_skill()


def test_snapping_config_equals_snapped_stamps():
    """stamp_snap_steps puts near-grid epoch stamps on the grid, as snapping them first does."""
    from ship_motion_predictor.engine.input_gate import snap_to_grid

    t, eta, _ = _sea(60.0, seed=32)
    t = 1_767_225_600.0 + t
    snapped = StreamingPredictor(forrestal_kernel(), StreamingConfig(method="kernel",
                                                                     stamp_snap_steps=1e-4))
    plain = StreamingPredictor(forrestal_kernel(), StreamingConfig(method="kernel"))
    a = [(p.stamp_s, p.trajectory_rad) for ti, ei in zip(t, eta) for p in snapped.push(ti, ei)]
    b = [(p.stamp_s, p.trajectory_rad) for ti, ei in zip(t, eta)
         for p in plain.push(snap_to_grid(ti, 0.1), ei)]
    assert len(a) == len(b) == t.size  # every sample gives its own grid instant at once
    assert [s for s, _ in a] == [s for s, _ in b]
    np.testing.assert_array_equal(np.array([x for _, x in a]), np.array([x for _, x in b]))
    with pytest.raises(ValueError):
        StreamingConfig(stamp_snap_steps=0.5)
