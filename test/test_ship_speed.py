"""ShipSpeedInput: /ship/velocity held to the speed range, rebuilds with a hysteresis."""

import math

import pytest

from ship_motion_predictor.engine.ship_speed import MIN_INTERVAL_S, SETTLE_S, ShipSpeedInput


def speed_input():
    return ShipSpeedInput(0.0, 30.0, 0.5)


@pytest.mark.parametrize("v", [1e300, -1.0, math.nan, math.inf, 30.5])
def test_a_speed_outside_the_range_is_refused_with_a_reason_and_never_rebuilds(v):
    s = speed_input()
    for i in range(500):
        why = s.accept(100.0 + 0.01 * i, v, 0.01 * i)
        assert why is not None and "ignored" in why and "[0, 30] m/s" in why
        assert s.due(10.0, 0.01 * i) is None
    assert s.speed is None and s.rejected == 500
    assert s.accept(105.0, 10.2, 5.0) is None and s.speed == 10.2  # good again: no error


def test_a_speed_flapping_at_100_hz_never_rebuilds():
    s = speed_input()
    rebuilds = 0
    for i in range(9000):  # 90 s
        now = 0.01 * i
        assert s.accept(100.0 + now, 5.0 if i % 2 else 15.0, now) is None
        rebuilds += s.due(10.0, now) is not None
    assert rebuilds == 0


def test_a_lasting_change_rebuilds_once_after_settling_at_its_mean_speed():
    s = speed_input()
    due = []
    kernel = 10.0
    for i in range(3000):  # 10 m/s for 5 s, then 12 m/s (with 0.1 m/s of noise) for 25 s
        now = 0.01 * i
        v = 10.0 if now < 5.0 else 12.0 + (0.1 if i % 2 else -0.1)
        s.accept(now, v, now)
        got = s.due(kernel, now)
        if got is not None:
            due.append((now, got))
            kernel = got
    assert len(due) == 1
    assert due[0][0] == pytest.approx(5.0 + SETTLE_S, abs=0.02)
    assert due[0][1] == pytest.approx(12.0, abs=0.01)


def test_rebuilds_at_most_once_per_min_interval():
    s = speed_input()
    kernel, times = 10.0, []
    for i in range(6000):  # the speed steps by 1 m/s every 3 s
        now = 0.01 * i
        s.accept(now, 10.0 + (i // 300), now)
        got = s.due(kernel, now)
        if got is not None:
            kernel = got
            times.append(now)
    assert len(times) >= 3
    assert min(b - a for a, b in zip(times, times[1:])) >= MIN_INTERVAL_S - 1e-9


def test_far_or_backward_velocity_stamps_are_refused_then_good_ones_pass():
    s = speed_input()
    assert s.accept(100.0, 10.0, 0.0) is None
    assert s.accept(100.0 + 1e6, 10.0, 0.1) is not None
    assert s.accept(99.0, 10.0, 0.2) is not None  # behind the last accepted
    assert s.accept(100.3, 10.0, 0.3) is None
