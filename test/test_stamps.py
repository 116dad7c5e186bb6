"""StampGuard: a stamp far off is held and counted, never the reference; real jumps pass."""

import math

import numpy as np
import pytest

from ship_motion_predictor.stamps import StampGuard


def feed(guard, stamps, clock=None):
    out = []
    for i, s in enumerate(stamps):
        out += guard.admit(s, None if clock is None else clock[i])
    return out


def test_one_stamp_a_day_ahead_is_dropped_and_the_stream_goes_on():
    g = StampGuard()
    stamps = [i * 0.1 for i in range(50)]
    stamps[20] += 86400.0
    out = feed(g, stamps)
    assert out == [s for i, s in enumerate(stamps) if i != 20]
    assert g.outliers == 1 and g.jumps == 0


def test_one_stamp_far_in_the_past_is_dropped():
    g = StampGuard()
    stamps = [1000.0 + i * 0.1 for i in range(30)]
    stamps[10] = 5.0
    assert feed(g, stamps) == [s for i, s in enumerate(stamps) if i != 10]
    assert g.outliers == 1


def test_a_real_jump_is_accepted_after_confirm_samples_and_nothing_is_lost():
    g = StampGuard(confirm=5)
    stamps = [i * 0.1 for i in range(10)] + [500.0 + i * 0.1 for i in range(10)]
    assert feed(g, stamps) == stamps
    assert g.jumps == 1 and g.outliers == 5


def test_with_a_clock_a_long_outage_is_plausible_and_a_frozen_clock_is_not():
    g = StampGuard(max_jump_s=5.0)
    clock = [0.0, 0.1, 0.2, 60.2, 60.3]
    stamps = [0.0, 0.1, 0.2, 60.2, 60.3]  # 60 s without data, stamps follow the clock
    assert feed(g, stamps, clock) == stamps and g.outliers == 0
    g = StampGuard(max_jump_s=5.0)
    assert feed(g, [0.0, 0.1, 30.0, 0.3], [0.0, 0.1, 0.2, 0.3]) == [0.0, 0.1, 0.3]


def test_inconsistent_outliers_never_confirm_a_jump():
    g = StampGuard(confirm=3)
    out = feed(g, [0.0, 0.1, 1e6, 0.2, 2e6, 0.3, 1e30, 0.4])
    assert out == [0.0, 0.1, 0.2, 0.3, 0.4] and g.jumps == 0 and g.outliers == 3


def test_non_finite_stamps_pass_to_the_consumer_which_counts_them():
    g = StampGuard()
    assert feed(g, [0.0, math.nan, 0.1]) [:1] == [0.0]
    assert len(feed(StampGuard(), [0.0, math.inf, 0.1])) == 3


def test_bad_settings_are_refused():
    with pytest.raises(ValueError):
        StampGuard(max_jump_s=0.0)


def engine_guard():
    """The engine's thresholds (CountedStamps): ahead 1 s, behind 10 s, re-base after 20 s."""
    return StampGuard(10.0, near_s=1.0, confirm_s=20.0)


@pytest.mark.parametrize("clocked", [False, True])
@pytest.mark.parametrize("offset", [1e6, 60.0, 9.0, -60.0, -1e6])
@pytest.mark.parametrize("n", [1, 10, 100])
def test_good_stamps_after_a_glitch_pass_at_once(n, offset, clocked):
    """A run of far stamps never stalls the stream: the first good stamp after it passes."""
    g = engine_guard()
    true = [1000.0 + i * 0.1 for i in range(300)]
    stamps = list(true)
    for i in range(100, 100 + n):
        stamps[i] += offset
    out = []
    for i, s in enumerate(stamps):
        got = g.admit(s, true[i] if clocked else None)
        out += got
        if i == 100 + n:
            assert got == [true[i]], (n, offset)  # at once
            after = len(out)
    assert out[after - 1:] == true[100 + n:]


def test_a_backward_step_of_the_source_is_followed_only_after_confirm_s():
    g = engine_guard()
    stamps = [1000.0 + i * 0.1 for i in range(100)] + [940.0 + i * 0.1 for i in range(400)]
    out = [(i, g.admit(s)) for i, s in enumerate(stamps)]
    first = next(i for i, o in out if i >= 100 and o)
    assert 100 + 199 <= first <= 100 + 202  # 20 s of consistent stamps
    assert g.restarted is False and g.jumps == 1
    assert all(o == [stamps[i]] for i, o in out[first + 1:])


def test_a_clock_reset_carries_the_stamps_back_and_restarts():
    g = engine_guard()
    for i in range(100):
        assert g.admit(500.0 + i * 0.1, 500.0 + i * 0.1) == [500.0 + i * 0.1]
    assert g.admit(3.0, 3.0) == [3.0] and g.restarted and g.resets == 1
    assert g.admit(3.1, 3.1) == [3.1] and not g.restarted


def test_a_return_to_the_old_line_after_a_forward_jump_restarts():
    """25 s ahead: a jump after 20 s; a stamp back on the old line (30 s) ends it."""
    g = engine_guard()
    stamps = [i * 0.1 for i in range(50)] + [1e6 + i * 0.1 for i in range(250)] + [30.0, 30.1]
    flags = []
    for s in stamps:
        g.admit(s)
        flags.append(g.restarted)
    assert g.jumps == 1 and g.returns == 1 and flags[-2] and not flags[-1]


def test_a_forward_jump_is_confirmed_after_confirm_s_and_releases_what_it_held():
    g = engine_guard()
    stamps = [i * 0.1 for i in range(50)] + [1e6 + i * 0.1 for i in range(300)]
    out = [(i, g.admit(s)) for i, s in enumerate(stamps)]
    first = next(i for i, o in out if i >= 50 and o)
    assert first == 50 + 200 and out[first][1] == stamps[50:first + 1]  # 20 s, nothing lost
    assert g.jumps == 1 and not g.restarted
    assert all(o == [stamps[i]] for i, o in out[first + 1:])


def repairing_guard():
    return StampGuard(10.0, near_s=1.0, confirm_s=20.0, restamp=lambda item, s: (s, item[1]))


def feed_items(guard, stamps):
    out = []
    for i, s in enumerate(stamps):
        out += guard.admit(s, item=(s, i))
    return out


@pytest.mark.parametrize("n, offset", [(n, offset) for n in (1, 10, 100)
                                       for offset in (1e6, 60.0, -60.0, -1e6)]
                         + [(1, 9.0), (4, 9.0)])
def test_a_held_run_that_fills_its_gap_is_re_stamped_into_it(n, offset):
    """The values of a glitch come back in order, stamped where they belong (to 1e-9 s)."""
    true = [1000.0 + i * 0.1 for i in range(300)]
    stamps = list(true)
    for i in range(100, 100 + n):
        stamps[i] += offset
    g = repairing_guard()
    out = feed_items(g, stamps)
    assert [v for _, v in out] == list(range(300))
    assert [s for s, _ in out] == pytest.approx(true, abs=1e-9)
    assert g.repaired == n and g.outliers == n and g.jumps == 0


@pytest.mark.parametrize("lost", [1, 15])
def test_a_held_run_that_does_not_fill_its_gap_is_dropped(lost):
    """10 held, then ``lost`` samples never arrive: an outage, not a glitch."""
    true = [1000.0 + i * 0.1 for i in range(300)]
    stamps = list(true)
    for i in range(100, 110):
        stamps[i] += 60.0
    keep = [i for i in range(300) if not 110 <= i < 110 + lost]
    g = repairing_guard()
    out = []
    for i in keep:
        out += g.admit(stamps[i], item=(stamps[i], i))
    assert [v for _, v in out] == [i for i in keep if not 100 <= i < 110]
    assert g.repaired == 0


def test_a_held_run_with_an_inconsistent_outlier_is_dropped():
    stamps = [1000.0 + i * 0.1 for i in range(60)]
    for i in range(20, 25):
        stamps[i] += 60.0
    stamps[22] = 5e6  # not of the run: it is not known which sample went where
    g = repairing_guard()
    out = feed_items(g, stamps)
    assert [v for _, v in out] == [i for i in range(60) if not 20 <= i < 25]
    assert g.repaired == 0


def test_a_near_forward_run_is_a_jump_after_confirm_stamps_and_never_repaired():
    """9 s ahead (an outage resuming looks so): re-based after 5 stamps, as before."""
    stamps = [1000.0 + i * 0.1 for i in range(60)]
    for i in range(20, 30):
        stamps[i] += 9.0
    g = repairing_guard()
    out = [g.admit(s, item=(s, i)) for i, s in enumerate(stamps)]
    assert [v for _, v in out[24]] == [20, 21, 22, 23, 24] and g.jumps == 1
    assert g.repaired == 0


@pytest.mark.parametrize("n", [10, 100])
def test_a_glitch_of_jittered_stamps_is_repaired_and_a_lost_sample_still_is_seen(n):
    """Stamps jittered by 5 ms (5 % of the step): the gap is measured against the mean step
    of the stream, not one interval; one sample lost as well makes it a drop."""
    rng = np.random.default_rng(3)
    true = [1000.0 + i * 0.1 + rng.normal(0.0, 0.005) for i in range(400)]
    stamps = list(true)
    for i in range(200, 200 + n):
        stamps[i] += 60.0
    g = repairing_guard()
    out = feed_items(g, stamps)
    assert g.repaired == n and [v for _, v in out] == list(range(400))
    g = repairing_guard()
    out = feed_items(g, stamps[:200 + n] + stamps[201 + n:])
    assert g.repaired == 0 and len(out) == 400 - n - 1
