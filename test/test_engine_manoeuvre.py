"""The engine's kernel following the measured speed and heading: built by background jobs,
swapped on the schedule (the same sample whatever the runner), no gap, bad input held."""

import math
from dataclasses import replace

import numpy as np
import pytest
from engine_fixtures import _sea

from ship_motion_predictor.engine.background import ThreadedRunner
from ship_motion_predictor.engine.config import StreamingConfig
from ship_motion_predictor.engine.kernel_swap import KERNEL_DELAY_S
from ship_motion_predictor.engine.replay import RawHistory, replay
from ship_motion_predictor.engine.setup import EngineSetup, make_engine
from ship_motion_predictor.physics.units import knots_to_m_s

V = knots_to_m_s(20.0)
DURATION_S = 240.0


@pytest.fixture(scope="module")
def sea():
    return _sea(DURATION_S, seed=3)


def history(sea, speed, yaw):
    t, eta, pitch = sea
    ts = np.arange(0.0, DURATION_S, 1.0)  # /ship/velocity at 1 Hz, yaw with the IMU
    return RawHistory(t, eta, t, pitch, ts, speed(ts), t, yaw(t))


def run(h, method="hybrid", follow=True, runner=None, kernel_runner=None):
    cfg = StreamingConfig(method=method)
    if not follow:
        cfg = replace(cfg, follow=replace(cfg.follow, speed=False, heading=False))
    engine = make_engine(EngineSetup(speed_m_s=V, config=cfg), runner, kernel_runner)
    out = []
    replay(engine, h, out.append, trailing_pitch=False)
    traj = np.array([p.trajectory_rad for p in out])
    return engine, out, traj


def steady(ts):
    return np.full(np.size(ts), V)


def manoeuvre_speed(ts):
    return np.where(ts < 100.0, V, V + 2.0)


def manoeuvre_yaw(ts):
    return -math.radians(1.0) * np.clip(ts - 120.0, 0.0, 30.0)  # 30 deg to starboard


def test_steady_measured_conditions_change_no_number(sea):
    h = history(sea, steady, lambda t: np.zeros(np.size(t)))
    e_off, _, a = run(h, follow=False)
    e_on, _, b = run(h)
    assert np.array_equal(a, b, equal_nan=True)
    assert e_on.counters["kernel_requests"] == 0
    assert e_on.counters["speed_received"] == 240 and e_on.counters["yaw_received"] == 2400


def test_a_manoeuvre_swaps_kernels_on_the_schedule_with_no_gap(sea):
    engine, out, traj = run(history(sea, manoeuvre_speed, manoeuvre_yaw))
    c = engine.counters
    assert c["kernel_swaps"] == c["kernel_requests"] >= 3 and c["kernel_failures"] == 0
    k = engine.follower.kernel
    assert k.speed_m_s == pytest.approx(V + 2.0)
    assert k.heading_rad == pytest.approx(math.radians(30.0), abs=math.radians(5.0))
    valid = np.array([p.valid for p in out])
    first = int(np.argmax(valid))
    assert valid[first:].all()  # no prediction withheld through the swaps
    assert np.isfinite(traj[first:]).all()
    swap_t = engine.follower.last_swap_s
    assert 120.0 < swap_t < DURATION_S


def test_a_swap_derives_on_the_data_path_at_most_once(sea):
    """A refit or new statistics between the request and the swap: the built plan is derived
    again by a second job before it is swapped in; only a refit taken before the swap and
    applied after it is derived on the data path (at most once a swap)."""
    base = StreamingConfig(method="hybrid")
    cfg = replace(base, wave=replace(base.wave, refit_interval_s=2.0))  # within every build
    counts = {}
    for name, speed, yaw in (("steady", steady, lambda t: np.zeros(np.size(t))),
                             ("turn", manoeuvre_speed, manoeuvre_yaw)):
        engine = make_engine(EngineSetup(speed_m_s=V, config=cfg))
        replay(engine, history(sea, speed, yaw), trailing_pitch=False)
        counts[name] = engine.counters
    c = counts["turn"]
    assert c["kernel_swaps"] >= 3
    assert c["kernel_rederived"] >= 1  # the case happened
    extra = c["inline_derivations"] - counts["steady"]["inline_derivations"]
    assert 0 <= extra <= c["kernel_swaps"]


def test_threaded_kernel_builds_give_the_same_numbers_as_synchronous(sea):
    h = history(sea, manoeuvre_speed, manoeuvre_yaw)
    e1, _, a = run(h, method="adaptive")
    runner, kernels = ThreadedRunner(hold=False), ThreadedRunner(hold=False)
    try:
        e2, _, b = run(h, method="adaptive", runner=runner, kernel_runner=kernels)
    finally:
        runner.shutdown()
        kernels.shutdown()
    assert np.array_equal(a, b, equal_nan=True)
    assert e1.follower.last_swap_s == e2.follower.last_swap_s
    assert e1.counters["kernel_swaps"] == e2.counters["kernel_swaps"] >= 3


def test_the_swap_comes_kernel_delay_after_the_request(sea):
    engine, _, _ = run(history(sea, lambda ts: np.where(ts < 100.0, V, V + 5.0),
                               lambda t: np.zeros(np.size(t))))
    c = engine.follower.config
    # a step at 100 s (1 Hz) too fast for the ship: held for confirm_samples, decided lag_s
    # late, settle_s, built
    assert engine.counters["speed_rebased"] == 1
    expected = 100.0 + (c.confirm_samples - 1) + c.lag_s + c.settle_s + KERNEL_DELAY_S
    assert engine.follower.last_swap_s == pytest.approx(expected, abs=0.15)
    assert engine.counters["kernel_swaps"] == 1


def test_far_stamps_are_refused_and_a_clock_reset_starts_the_ship_streams_afresh(sea):
    t, eta, _ = sea
    engine = make_engine(EngineSetup(speed_m_s=V))
    for ti, ei in zip(t[:100], eta[:100]):
        engine.push(ti, ei)
    why = engine.push_speed(t[99] + 1e4, V)
    assert why and "wave stream" in why
    assert engine.push_speed(t[99], V) is None  # a good one after it is taken
    assert engine.counters["speed_rejected"] == 1
    engine.restart_streams()
    assert engine.push_speed(t[99] - 5.0, V) is None  # the same stamps again: afresh


def test_a_swap_gives_both_adaptive_corrections_the_new_kernels(sea):
    """Method adaptive: after the swaps the pitch and heave corrections' regressors are those
    of the kernels in use (computed by the kernel jobs, the heave one for K_z)."""
    engine, _, _ = run(history(sea, manoeuvre_speed, manoeuvre_yaw), method="adaptive")
    assert engine.counters["kernel_swaps"] >= 3
    corr = engine.corrections
    for a, kernel in ((corr.pitch, engine.kernel), (corr.heave, engine.heave_kernel)):
        W, G, _ = a.kernel_matrices(kernel)
        np.testing.assert_array_equal(a.W, W)
        np.testing.assert_array_equal(a.G, G)
    assert not np.array_equal(corr.pitch.G, corr.heave.G)  # heave's own filters
