"""Window scoring on a sine deck motion with known quiet periods: a perfect predictor, one with a
short trust horizon, a late one, the baseline without prediction, and brute-force checks."""

import math

import numpy as np
import pytest

from ship_motion_predictor.deck.deck_points import JOINT_NAMES, DeckTrajectory
from ship_motion_predictor.deck.landing_window import GREEN, RED, WindowSettings, assess, symmetric
from ship_motion_predictor.deck.scoring import (
    Calls,
    MotionSeries,
    baseline_calls,
    quiet_periods,
    safe_instants,
    score,
)

DT = 0.1
PERIOD = 36.0
W = 2 * math.pi / PERIOD
T = np.round(np.arange(0, 3600) * DT, 10)  # 360 s = 10 periods
LIMITS = (symmetric("ramp_z", 1.0),)
SETTINGS = WindowSettings(limits=LIMITS, k_sigma=2.0, min_window_s=5.0)
HORIZONS = np.arange(0, 121) * DT


def z_true(t):
    """|2 sin(w t)| <= 1 on [18 k - 3, 18 k + 3]: quiet periods of 6 s every 18 s."""
    return 2.0 * np.sin(W * np.asarray(t))


ACTUAL = MotionSeries(T, {"ramp_z": z_true(T)})


def predictor_calls(trust_s, shift_s=0.0, every=5):
    """Calls from the true future (std 0) seen ``shift_s`` late, every ``every`` samples."""
    out = []
    for t0 in T[::every]:
        pos = np.zeros((HORIZONS.size, len(JOINT_NAMES)))
        pos[:, JOINT_NAMES.index("ramp_z")] = z_true(t0 + HORIZONS - shift_s)
        traj = DeckTrajectory(HORIZONS, JOINT_NAMES, pos, np.zeros_like(pos))
        out.append(assess(traj, SETTINGS, trust_s, stamp_s=float(t0)))
    return Calls.from_windows(out)


def brute_force_false_gos(calls, min_window_s):
    within = ACTUAL.within(LIMITS)
    gos = false = 0
    for t_c, state in zip(calls.t_s, calls.state):
        if state != GREEN or t_c + min_window_s > T[-1] + 1e-9:
            continue
        span = (T >= t_c - 1e-9) & (T <= t_c + min_window_s + 1e-9)
        gos += 1
        false += not within[span].all()
    return gos, false


def test_quiet_periods_of_the_sine():
    periods = quiet_periods(T, ACTUAL.within(LIMITS), 5.0)
    # [0, 3] and the truncated one at the end are shorter than 5 s
    assert len(periods) == 19
    for k, (a, b) in enumerate(periods, start=1):
        assert a == pytest.approx(18 * k - 3, abs=DT + 1e-9)
        assert b - a == pytest.approx(6.0, abs=2 * DT + 1e-9)


def test_safe_instants_match_brute_force():
    rng = np.random.default_rng(0)
    t = np.arange(200) * DT
    within = rng.random(200) > 0.1
    safe, covered = safe_instants(t, within, 1.0)
    for i in range(200):
        span = (t >= t[i] - 1e-9) & (t <= t[i] + 1.0 + 1e-9)
        assert safe[i] == within[span].all()
        assert covered[i] == (t[i] + 1.0 <= t[-1] + 1e-9)


def test_perfect_predictor_never_false_goes_and_announces_7_s_ahead():
    """Trust 12 s, min window 5 s: a window is announced once it fits in the trusted 12 s,
    i.e. 7 s before it starts."""
    calls = predictor_calls(trust_s=12.0)
    s = score(ACTUAL, calls, LIMITS, SETTINGS.min_window_s, lead_s=5.0)
    assert s.go_calls > 0 and s.false_gos == 0 and s.false_go_rate == 0.0
    assert s.quiet_periods == 19 and s.announced == 19 and s.availability == 1.0
    assert s.median_lead_s == pytest.approx(7.0, abs=0.5 + 1e-9)  # calls every 0.5 s
    # each 6 s period has 1 s of safe starts: go on all of them (calls on every 5th sample)
    assert s.utilisation == pytest.approx(0.2, abs=0.05)
    assert (s.go_calls, s.false_gos) == brute_force_false_gos(calls, 5.0)


def test_short_trust_horizon_announces_too_late():
    s = score(ACTUAL, predictor_calls(trust_s=8.0), LIMITS, 5.0, lead_s=5.0)
    assert s.false_gos == 0
    assert s.announced == 0 and s.availability == 0.0
    assert s.median_lead_s == pytest.approx(3.0, abs=0.5 + 1e-9)


def test_late_predictor_false_goes_and_the_rate_is_exact():
    calls = predictor_calls(trust_s=12.0, shift_s=1.0, every=1)
    s = score(ACTUAL, calls, LIMITS, 5.0)
    gos, false = brute_force_false_gos(calls, 5.0)
    assert s.go_calls == gos and s.false_gos == false and false > 0
    assert s.false_go_rate == pytest.approx(false / gos)
    # its green calls come 1 s late: [a + 1, a + 2], of which only the start is still safe
    assert s.false_go_rate > 0.8


def test_baseline_goes_whenever_within_now():
    calls = baseline_calls(ACTUAL, LIMITS, 5.0)
    s = score(ACTUAL, calls, LIMITS, 5.0)
    gos, false = brute_force_false_gos(calls, 5.0)
    assert (s.go_calls, s.false_gos) == (gos, false)
    # in continuous time: per 6 s period 1 s of safe go time, [0, 3] unsafe throughout; the
    # last period is too near the end to score
    assert s.false_go_rate == pytest.approx((19 * 5 + 3) / (19 * 6 + 3), abs=0.01)
    assert s.utilisation == 1.0
    assert s.availability == 0.0 and s.median_lead_s == pytest.approx(0.0, abs=1e-9)
    assert s.unscored_calls > 0
    assert set(calls.state) == {GREEN, RED}


def test_always_green_is_scored_against_the_unsafe_share():
    n = T.size
    calls = Calls(T, np.array([GREEN] * n, dtype=object), np.zeros(n), np.full(n, 5.0))
    s = score(ACTUAL, calls, LIMITS, 5.0)
    safe, covered = safe_instants(T, ACTUAL.within(LIMITS), 5.0)
    assert s.go_calls == covered.sum()
    assert s.false_go_rate == pytest.approx(1 - (safe & covered).sum() / covered.sum())


def test_nan_in_the_actual_motion_is_not_within():
    z = z_true(T)
    z[200] = math.nan  # inside the first full quiet period [15, 21]
    m = MotionSeries(T, {"ramp_z": z}).within(LIMITS)
    assert not m[200] and m[199] and m[201]
    assert len(quiet_periods(T, m, 5.0)) == 18


def test_no_calls_and_no_periods():
    empty = Calls(np.zeros(0), np.zeros(0, dtype=object), np.zeros(0), np.zeros(0))
    s = score(ACTUAL, empty, LIMITS, 5.0)
    assert s.go_calls == 0 and math.isnan(s.false_go_rate) and s.availability == 0.0
    loud = MotionSeries(T, {"ramp_z": np.full(T.size, 3.0)})
    s2 = score(loud, baseline_calls(loud, LIMITS, 5.0), LIMITS, 5.0)
    assert s2.quiet_periods == 0 and math.isnan(s2.availability) and s2.go_calls == 0
    assert RED in baseline_calls(loud, LIMITS, 5.0).state


def test_lead_is_counted_from_the_quiet_period_start():
    """One call at 8 s announcing [16, 21] inside the quiet period [15, 21]: lead 15 - 8 = 7 s
    (not 16 - 8); a window reaching past the period's end is no announcement."""
    def one(ttw):
        return Calls(np.array([8.0]), np.array([RED], dtype=object), np.array([ttw]),
                     np.array([5.0]))
    s = score(ACTUAL, one(8.0), LIMITS, 5.0)
    assert s.median_lead_s == pytest.approx(7.0, abs=DT + 1e-9) and s.announced == 1
    assert s.availability == pytest.approx(1 / 19)
    assert math.isnan(score(ACTUAL, one(9.5), LIMITS, 5.0).median_lead_s)  # [17.5, 22.5]
    short = Calls(np.array([8.0]), np.array([RED], dtype=object), np.array([8.0]),
                  np.array([4.0]))
    assert score(ACTUAL, short, LIMITS, 5.0).announced == 0  # shorter than the minimum


def test_notice_counts_a_window_known_lead_s_before_it_starts():
    """The secondary figure: a call at 10.5 s announcing [15.5, 20.5] inside [15, 21] gave
    5 s of notice of the window used, but its lead to the period's start is 4.5 s: noticed,
    not announced >= 5 s ahead; 4.9 s of notice is not enough; the perfect predictor
    notices every period it announces; with a trust horizon of 8 s none is noticed.  (A red
    call at 0 s with no window first, so that the period is not censored.)"""
    def one(t_c, ttw):
        return Calls(np.array([0.0, t_c]), np.array([RED, RED], dtype=object),
                     np.array([math.inf, ttw]), np.array([math.nan, 5.0]))
    s = score(ACTUAL, one(10.5, 5.0), LIMITS, 5.0, lead_s=5.0)
    assert (s.announced, s.noticed) == (0, 1)
    assert s.median_lead_s == pytest.approx(4.5, abs=DT + 1e-9)
    assert s.notice_share == pytest.approx(1 / 19)
    assert score(ACTUAL, one(10.6, 4.9), LIMITS, 5.0).noticed == 0
    assert score(ACTUAL, one(10.5, 6.0), LIMITS, 5.0).noticed == 0  # [16.5, 21.5]: past 21
    perfect = score(ACTUAL, predictor_calls(trust_s=12.0), LIMITS, 5.0)
    assert perfect.noticed == perfect.announced == 19 and perfect.notice_share == 1.0
    short = score(ACTUAL, predictor_calls(trust_s=8.0), LIMITS, 5.0)
    assert short.noticed == 0 and short.notice_share == 0.0


def test_epoch_stamps_score_as_zero_based_ones():
    """Trial stamps are epoch seconds (~1.8e9 s, ~2e-7 s of rounding): tolerances must scale
    with the grid step, not the stamp (1e-9 x 1.8e9 s = 1.8 s used to lengthen each window)."""
    t0 = 1_767_225_600.0  # 2026-01-01T00:00:00Z, the trials' time 0
    moved = MotionSeries(T + t0, ACTUAL.values)
    for shift, expect in ((0.0, "announced"), (0.6, "false_gos")):
        calls = predictor_calls(trust_s=12.0, shift_s=shift)
        ref = score(ACTUAL, calls, LIMITS, 5.0)
        shifted = score(moved, Calls(calls.t_s + t0, calls.state, calls.time_to_window_s,
                                     calls.window_length_s), LIMITS, 5.0)
        assert getattr(ref, expect) > 0 and 0 < ref.go_calls
        for name in ("go_calls", "false_gos", "quiet_periods", "announced",
                     "censored_periods"):
            assert getattr(shifted, name) == getattr(ref, name), (shift, name)


def test_periods_starting_before_the_calls_can_announce_them_are_censored():
    calls = predictor_calls(trust_s=12.0)
    late = Calls(calls.t_s[calls.t_s >= 20.0], calls.state[calls.t_s >= 20.0],
                 calls.time_to_window_s[calls.t_s >= 20.0],
                 calls.window_length_s[calls.t_s >= 20.0])
    full, part = score(ACTUAL, calls, LIMITS, 5.0), score(ACTUAL, late, LIMITS, 5.0)
    # periods start at 15, 33, 51, ... s; with calls from t = 20 s the first starts before
    # 20 + 5 s: nobody could announce it 5 s ahead
    assert full.censored_periods == 0 and part.censored_periods == 1
    assert part.quiet_periods == full.quiet_periods - 1
