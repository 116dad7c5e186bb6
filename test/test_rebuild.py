"""Engine rebuilds off the data path: the raw-input log, the builder thread, the install."""

import time
from dataclasses import replace

import numpy as np
import pytest
from engine_fixtures import _sea

from ship_motion_predictor.engine.background import SynchronousRunner
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.rebuild import EngineRebuilder, LogMark, RawInputLog
from ship_motion_predictor.engine.replay import RawHistory, replay
from ship_motion_predictor.engine.setup import EngineSetup, make_engine
from ship_motion_predictor.sim.simulator import TrialConfig, simulate
from ship_motion_predictor.sim.wave_radar import WaveRadar

T0 = 1_767_225_600.0


def _wait(pred, timeout=60.0):
    t_end = time.monotonic() + timeout
    while not pred():
        assert time.monotonic() < t_end, "timed out"
        time.sleep(0.01)


def test_log_snapshot_and_since_take_every_sample_once():
    log = RawInputLog(keep_s=10.0)
    for i in range(200):  # 20 s of waves, pitch 0.05 s later
        log.add_wave(i * 0.1, float(i))
        log.add_pitch(i * 0.1 + 0.05, -float(i))
    mark, hist = log.snapshot(4.0, with_pitch=True)
    assert mark == LogMark(199, 199)
    assert hist.wave_m == [float(i) for i in range(160, 200)]  # kept 10 s, took the last 4 s
    assert hist.pitch_rad == [-float(i) for i in range(159, 200)]  # stamped >= 15.9 s
    for i in range(200, 205):
        log.add_wave(i * 0.1, float(i))
    log.add_pitch(20.05, -200.0)
    rest = log.since(mark)
    assert rest.wave_m == [float(i) for i in range(200, 205)] and rest.pitch_rad == [-200.0]
    mark2, hist2 = log.snapshot(4.0, with_pitch=False)
    assert mark2.pitch is None and list(hist2.pitch_t) == []
    assert list(log.since(mark2).pitch_t) == []
    empty = RawInputLog()
    assert empty.snapshot(10.0, True) == (LogMark(-1, -1), RawHistory([], []))


def test_rebuilt_engine_continues_exactly_and_counts_once():
    """A rebuild (new horizon, pitch and measured heave replayed) warmed from the log and
    caught up at install gives the numbers of an engine with the new settings fed all the
    input in stamp order (the heave stds too); the counters continue the old engine's."""
    t, eta, pitch = _sea(300.0, seed=40)
    t = T0 + t
    heave = 0.4 * np.roll(eta, 30)  # any measured heave: the scores must be the same
    old_cfg = StreamingConfig(method="hybrid", stamp_snap_steps=1e-4, residual_min_samples=50)
    setup = EngineSetup(config=old_cfg)
    runner = SynchronousRunner()
    log = RawInputLog()
    failures = []
    rebuilder = EngineRebuilder(log, lambda tag, reason: failures.append((tag, reason)))
    current = make_engine(rebuilder.resolve(setup), runner)
    log.keep_for(current)
    n1, n2 = 2000, 2300

    def data_path(i):  # wave i and pitch i, as the node handles them
        log.add_wave(t[i], eta[i])
        current.push(t[i], eta[i])
        log.add_pitch(t[i], pitch[i])
        current.push_pitch(t[i], pitch[i])
        log.add_heave(t[i], heave[i], 1e-4)
        current.push_heave(t[i], heave[i], 1e-4)

    for i in range(n1):
        data_path(i)
    new_setup = replace(setup, config=replace(old_cfg, horizon_s=3.0))
    rebuilder.request(new_setup, with_pitch=True, tag="horizon 3 s")
    _wait(lambda: rebuilder.ready is not None or failures)
    for i in range(n1, n2):  # input goes on while the new engine waits to be installed
        data_path(i)
    old_counters = dict(current.counters)
    built = rebuilder.install(current, runner)
    rebuilder.stop()
    assert failures == [] and built is not None and built.tag == "horizon 3 s"
    assert rebuilder.install(current, runner) is None  # installed once
    new = built.engine
    assert new.runner is runner and new.config.horizon_s == 3.0
    assert new.counters == old_counters | {"reconfigurations": 1}
    assert log.keep_s == pytest.approx(new.capacity * new.dt + 5.0)
    ref = make_engine(new_setup)
    replay(ref, RawHistory(t[:n2], eta[:n2], t[:n2], pitch[:n2], heave_t=t[:n2],
                           heave_m=heave[:n2], heave_var_m2=[1e-4] * n2))
    for i in range(n2, t.size):
        a, b = new.push(t[i], eta[i]), ref.push(t[i], eta[i])
        for e in (new, ref):
            e.push_pitch(t[i], pitch[i])
            e.push_heave(t[i], heave[i], 1e-4)
        assert len(a) == len(b) == 1 and a[0].valid and a[0].horizon_s == pytest.approx(3.0)
        np.testing.assert_array_equal(a[0].trajectory_rad, b[0].trajectory_rad)
        np.testing.assert_array_equal(a[0].trajectory_std_rad, b[0].trajectory_std_rad)
        np.testing.assert_array_equal(a[0].heave_trajectory_std_m, b[0].heave_trajectory_std_m)
    assert new.online_skill() == ref.online_skill()
    assert new.residuals.model_err_on and new.residuals.heave.model_err_on
    skill = new.residuals.heave.online_skill(new.horizons_s)
    assert skill == ref.residuals.heave.online_skill(ref.horizons_s) and skill.samples[0] > 2000


def test_failed_rebuild_is_reported_and_nothing_installed():
    failures = []
    rebuilder = EngineRebuilder(RawInputLog(), lambda tag, reason: failures.append((tag, reason)))
    rebuilder.request(EngineSetup(rao_csv="/nonexistent/rao.csv"), with_pitch=False, tag=7)
    _wait(lambda: failures)
    _wait(lambda: not rebuilder.in_progress)
    rebuilder.stop()
    [(tag, reason)] = failures
    assert tag == 7 and "rao.csv" in reason
    assert rebuilder.ready is None


def test_log_keeps_the_measured_heave_with_the_pitch():
    """The measured heave ((z, error variance) per stamp) is replayed with the pitch: in a
    snapshot that takes the pitch, in what came since, never without the pitch."""
    log = RawInputLog(keep_s=10.0)
    for i in range(100):
        log.add_wave(i * 0.1, float(i))
        log.add_heave(i * 0.1 + 0.05, 0.01 * i, 1e-3)
    mark, hist = log.snapshot(2.0, with_pitch=True)
    assert mark.heave == 99 and list(hist.heave_t) == pytest.approx(
        [i * 0.1 + 0.05 for i in range(79, 100)])
    assert hist.heave_m == pytest.approx([0.01 * i for i in range(79, 100)])
    assert list(hist.heave_var_m2) == [1e-3] * 21
    log.add_heave(10.05, 1.0, 2e-3)
    rest = log.since(mark)
    assert list(rest.heave_t) == [10.05] and rest.heave_m == [1.0] and rest.heave_var_m2 == [2e-3]
    mark2, hist2 = log.snapshot(2.0, with_pitch=False)
    assert mark2.heave is None and list(hist2.heave_t) == []
    assert list(log.since(mark2).heave_t) == []


def test_rebuilt_radar_engine_starts_from_the_logged_scans():
    """Method radar: the log keeps the scans its field can use, so an engine rebuilt for a
    new horizon blends the radar in from its install, not a field rebuilt from scratch."""
    cfg = TrialConfig(duration_s=260.0, seed=3, noise_m=0.05)
    tr = simulate(cfg)
    radar = WaveRadar(tr.sea)
    scans = [s.scan for s in radar.scans(cfg.duration_s)]
    arrival = [s.stamp_ns * 1e-9 + radar.sweep_s for s in scans]
    t = cfg.start_stamp_ns * 1e-9 + tr.t_s
    setup = EngineSetup(transfer_function=tr.sea.tf, speed_m_s=cfg.speed_m_s,
                        probe_x_m=tr.sea.probe_x_m,
                        config=StreamingConfig(method="radar", max_horizon_s=20.0))
    runner = SynchronousRunner()
    failures = []

    current = make_engine(setup, runner)
    logs = (RawInputLog(), RawInputLog())  # with the scans, without
    for log in logs:
        log.keep_for(current)
    j = 0
    for i in range(2200):
        current.push(t[i], tr["eta_probe"][i])
        current.push_pitch(t[i], tr["imu_pitch"][i])
        for log in logs:
            log.add_wave(t[i], tr["eta_probe"][i])
            log.add_pitch(t[i], tr["imu_pitch"][i])
        while j < len(scans) and arrival[j] <= t[i]:
            current.push_radar(scans[j])
            logs[0].add_scan(scans[j])
            j += 1
    assert logs[0].scan_keep_s == pytest.approx(current.radar.poses.n * current.dt)

    def rebuilt(log):
        rebuilder = EngineRebuilder(log, lambda tag, reason: failures.append(reason))
        rebuilder.request(replace(setup, config=replace(setup.config, horizon_s=9.0)),
                          with_pitch=True, tag="horizon 9 s")
        _wait(lambda: rebuilder.ready is not None or failures)
        built = rebuilder.install(current, runner)
        rebuilder.stop()
        eng, k, trust = built.engine, j, []
        for i in range(2200, 2300):
            for p in eng.push(t[i], tr["eta_probe"][i]):
                trust.append(p.trust_horizon_s)
            eng.push_pitch(t[i], tr["imu_pitch"][i])
            while k < len(scans) and arrival[k] <= t[i]:
                eng.push_radar(scans[k])
                k += 1
        return eng, np.array(trust)

    eng, trust = rebuilt(logs[0])
    assert not failures and eng.config.horizon_s == 9.0
    assert eng.radar.state.scans > 40 and np.all(trust > 10.0)  # (scans in its field)
    eng0, trust0 = rebuilt(logs[1])  # without the scans: the field starts afresh
    assert np.all(trust0[:10] == 0.0) and eng0.radar.state.scans < 10
