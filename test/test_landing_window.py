"""Landing-window logic on analytic deck motion: states, countdowns, margin, trust horizon,
fail-closed cases, the contract's key values and the trust horizon from online skill."""

import math
from dataclasses import replace

import numpy as np
import pytest

from ship_motion_predictor.deck.deck_points import (
    JOINT_NAMES,
    DeckTrajectory,
    JointCovariance,
    MotionForecast,
    deck_trajectory,
)
from ship_motion_predictor.deck.landing_window import (
    AMBER,
    DEFAULT_LIMITS,
    GREEN,
    LEVELS,
    RED,
    VALUE_KEYS,
    Limit,
    WindowSettings,
    assess,
    inside_intervals,
    symmetric,
    trust_horizon,
)
from ship_motion_predictor.engine.status import OnlineSkill

DT = 0.1
H = np.arange(0, 301) * DT  # 0 .. 30 s
PERIOD = 36.0
W = 2 * math.pi / PERIOD
TOL = 0.01  # s: crossings are interpolated; the nearest grid point would be off by <= 0.05 s


def ramp_only(z, std=0.0, h=H) -> DeckTrajectory:
    """A trajectory whose only non-zero joint is ramp_z (m)."""
    pos = np.zeros((h.size, len(JOINT_NAMES)))
    sd = np.zeros_like(pos)
    pos[:, JOINT_NAMES.index("ramp_z")] = z
    sd[:, JOINT_NAMES.index("ramp_z")] = std
    return DeckTrajectory(h, JOINT_NAMES, pos, sd)


RAMP_1M = WindowSettings(limits=(symmetric("ramp_z", 1.0),), k_sigma=2.0, min_window_s=5.0)


def sine(phase):
    """2 sin(w h + phase): |z| <= 1 where |sin| <= 1/2, windows of T/6 = 6 s every T/2."""
    return 2.0 * np.sin(W * H + phase)


def test_amber_inside_now_but_too_short_then_next_window():
    lw = assess(ramp_only(sine(0.0)), RAMP_1M, trust_horizon_s=30.0, stamp_s=100.0)
    assert lw.state == AMBER and lw.level == 1
    assert lw.time_to_exceedance_s == pytest.approx(PERIOD / 12, abs=TOL)  # 3 s
    assert lw.time_to_window_s == pytest.approx(5 * PERIOD / 12, abs=TOL)  # 15 s
    assert lw.window_length_s == pytest.approx(PERIOD / 6, abs=TOL)  # 6 s
    assert "only" in lw.reason and "ramp_z" in lw.reason and "next window in 15.0 s" in lw.reason
    assert lw.stamp_s == 100.0


def test_green_for_the_rest_of_the_window():
    phase = -math.pi / 6 + 0.01
    lw = assess(ramp_only(sine(phase)), RAMP_1M, trust_horizon_s=30.0)
    assert lw.state == GREEN and lw.level == 0
    expect = (math.pi / 6 - phase) / W  # 5.943 s until 2 sin = +1
    assert lw.time_to_exceedance_s == pytest.approx(expect, abs=TOL)
    assert lw.window_length_s == pytest.approx(expect, abs=TOL)
    assert lw.time_to_window_s == 0.0
    assert "within limits for 5.9 s" in lw.reason


def test_red_now_with_the_seconds_until_it_clears():
    lw = assess(ramp_only(sine(math.pi / 2)), RAMP_1M, trust_horizon_s=30.0)
    assert lw.state == RED and lw.level == 2
    assert lw.time_to_window_s == pytest.approx(PERIOD / 6, abs=TOL)  # clears at 6 s
    assert lw.window_length_s == pytest.approx(PERIOD / 6, abs=TOL)
    assert lw.time_to_exceedance_s == 0.0
    assert "ramp_z +2.00 m beyond limit +1.00 m" in lw.reason


def test_k_sigma_margin_shrinks_the_window():
    """std 0.25 m, k = 2: the band is |z| <= 0.5, |sin| <= 1/4: windows of 2 asin(1/4) / w."""
    traj = ramp_only(sine(math.pi / 2), std=0.25)
    lw = assess(traj, RAMP_1M, trust_horizon_s=30.0)
    half = math.asin(0.25) / W
    assert lw.state == RED  # 2 asin(1/4) / w = 2.89 s < 5 s: no usable window
    assert math.isinf(lw.time_to_window_s) and math.isnan(lw.window_length_s)
    shorter = WindowSettings(limits=RAMP_1M.limits, k_sigma=2.0, min_window_s=2.5)
    lw2 = assess(traj, shorter, trust_horizon_s=30.0)
    assert lw2.time_to_window_s == pytest.approx(PERIOD / 4 - half, abs=TOL)
    assert lw2.window_length_s == pytest.approx(2 * half, abs=TOL)
    k0 = WindowSettings(limits=RAMP_1M.limits, k_sigma=0.0, min_window_s=5.0)
    assert assess(traj, k0, 30.0).window_length_s == pytest.approx(PERIOD / 6, abs=TOL)
    # a near-limit value inside the band but within the margin is red, and says so
    near = assess(ramp_only(np.full(H.size, 0.8), std=0.2), RAMP_1M, 30.0)
    assert near.state == RED and "within 2 sigma (0.40 m) of limit +1.00 m" in near.reason


def test_windows_are_clipped_to_the_trust_horizon():
    traj = ramp_only(sine(math.pi / 2))  # window from 6 s to 12 s
    short = assess(traj, RAMP_1M, trust_horizon_s=10.0)
    assert short.state == RED and math.isinf(short.time_to_window_s)
    assert math.isnan(short.window_length_s)
    assert "no 5 s window within 10.0 s" in short.reason
    mid = assess(traj, RAMP_1M, trust_horizon_s=11.5)
    assert mid.time_to_window_s == pytest.approx(6.0, abs=TOL)
    assert mid.window_length_s == pytest.approx(5.5, abs=TOL)
    quiet = assess(ramp_only(np.full(H.size, 0.1)), RAMP_1M, trust_horizon_s=8.0)
    assert quiet.state == GREEN and math.isinf(quiet.time_to_exceedance_s)
    assert quiet.window_length_s == pytest.approx(8.0)
    assert "(trusted)" in quiet.reason


@pytest.mark.parametrize("kwargs, words", [
    (dict(input_age_s=1.5), "stale input"),
    (dict(input_age_s=math.nan), "stale input"),
    (dict(refilling=True), "refilling"),
    (dict(trust_horizon_s=3.0), "trust horizon 3.0 s < minimum window 5 s"),
    (dict(trust_horizon_s=math.nan), "trust horizon"),
])
def test_fail_closed(kwargs, words):
    args = dict(trust_horizon_s=30.0)
    args.update(kwargs)
    quiet = ramp_only(np.zeros(H.size))  # would be green
    lw = assess(quiet, RAMP_1M, **args)
    assert lw.state == RED and words in lw.reason
    assert assess(None, RAMP_1M, 30.0).reason == "no deck trajectory"
    short = ramp_only(np.zeros(41), h=H[:41])  # a 4 s forecast cannot show a 5 s window
    assert assess(short, RAMP_1M, 30.0).reason == "forecast 4.0 s < minimum window 5 s"
    assert assess(quiet, RAMP_1M, 30.0, input_age_s=0.9).state == GREEN


def test_nan_counts_as_outside():
    z = np.zeros(H.size)
    z[40] = math.nan  # 4 s ahead
    lw = assess(ramp_only(z), RAMP_1M, 30.0)
    assert lw.state == AMBER and lw.time_to_exceedance_s == pytest.approx(3.9, abs=1e-9)
    sd = np.zeros(H.size)
    sd[0] = math.nan
    assert "unknown" in assess(ramp_only(np.zeros(H.size), std=sd), RAMP_1M, 30.0).reason


def test_inside_intervals_interpolates_crossings():
    h = np.array([0.0, 1.0, 2.0, 3.0, 4.0])
    s = np.array([-1.0, 1.0, 3.0, -1.0, 1.0])
    w = inside_intervals(h, s, 4.0)
    assert [(x.start_s, x.end_s) for x in w] == [(0.5, 2.75), (3.5, 4.0)]
    assert [(x.start_s, x.end_s) for x in inside_intervals(h, s, 2.0)] == [(0.5, 2.0)]


def test_binding_limit_named_with_several_limits():
    """Pitch and ramp both limited; the pitch one is exceeded now (degrees in the reason)."""
    n = H.size
    pitch = np.full(n, math.radians(3.5))
    f = MotionForecast(H, np.zeros(n), pitch, JointCovariance(np.zeros(n), np.zeros(n),
                                                              np.zeros(n)))
    traj = deck_trajectory(f, error_mean_frequency_rad_s=0.7)
    both = WindowSettings(limits=(symmetric("pitch", math.radians(3)), symmetric("ramp_z", 20)))
    lw = assess(traj, both, trust_horizon_s=12.0)
    assert lw.state == RED and lw.reason.startswith("pitch +3.50 deg beyond limit +3.00 deg")
    ramp = assess(traj, WindowSettings(), trust_horizon_s=12.0)  # 150.9 m x 3.5 deg = 9.2 m
    assert ramp.reason.startswith("ramp_z +9.22 m beyond limit +1.25 m")


def test_defaults_from_the_cited_limits():
    d = {lim.name: lim for lim in DEFAULT_LIMITS}
    assert d["pitch"].upper == pytest.approx(math.radians(3.0))  # 2 x 1.5 deg rms
    assert d["ramp_vz"].upper == d["touchdown_vz"].upper == 2.0  # 2 x 1.0 m/s rms
    assert d["ramp_z"].upper == 1.25  # (14.1 - 10) ft
    assert d["touchdown_z"].upper == 0.75  # 40 ft x tan 3.5 deg
    assert all(lim.lower == -lim.upper for lim in DEFAULT_LIMITS)
    s = WindowSettings()
    assert (s.k_sigma, s.min_window_s) == (2.0, 5.0)
    with pytest.raises(ValueError):
        Limit("x", 1.0, 1.0)


def test_values_follow_the_contract():
    lw = assess(ramp_only(sine(0.0)), RAMP_1M, trust_horizon_s=30.0, stamp_s=1767225600.5)
    v = lw.values()
    assert tuple(v) == VALUE_KEYS == (
        "state", "reason", "time_to_window_s", "window_length_s", "time_to_exceedance_s",
        "trust_horizon_s", "k_sigma", "stamp_s", "probability", "probability_required")
    assert v["probability"] == v["probability_required"] == "nan"  # no odds, k-sigma rule
    assert v["state"] == "amber" and all(isinstance(x, str) for x in v.values())
    assert float(v["time_to_window_s"]) == pytest.approx(15.0, abs=TOL)
    assert float(v["stamp_s"]) == 1767225600.5 and float(v["k_sigma"]) == 2.0
    red = assess(ramp_only(np.full(H.size, 5.0)), RAMP_1M, 30.0).values()
    assert red["window_length_s"] == "nan" and red["time_to_window_s"] == "inf"
    assert LEVELS == {"green": 0, "amber": 1, "red": 2}


def test_trust_horizon_from_online_skill():
    hs = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    rel = [0.05, 0.1, 0.2, 0.3, 0.45, 0.55, 0.4]  # dips again at 6 s: not trusted
    assert trust_horizon(OnlineSkill(hs, rel)) == 4.0
    assert trust_horizon(OnlineSkill(hs, rel), threshold=0.6) == 6.0
    rel_nan = [0.05, 0.1, math.nan, 0.1, 0.1, 0.1, 0.1]
    assert trust_horizon(OnlineSkill(hs, rel_nan)) == 1.0
    few = OnlineSkill(hs, rel, samples=[500] * 3 + [20] * 4)
    assert trust_horizon(few) == 2.0
    assert trust_horizon(OnlineSkill(hs, [None] * 7)) == 0.0
    shuffled = OnlineSkill(hs[::-1], rel[::-1])
    assert trust_horizon(shuffled) == 4.0
    with pytest.raises(ValueError):
        trust_horizon(OnlineSkill(hs, rel[:3]))


def test_trust_horizon_stops_where_the_error_outgrows_the_published_std():
    """The k-sigma margin is only as good as the std: a horizon whose measured rms error is
    more than 1.2 x the published std (analytic plus model-error term) is not trusted, even
    with skill; the model-error term counts; no std in the skill: the skill test alone."""
    hs = [0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0]
    rel = [0.05, 0.1, 0.2, 0.3, 0.35, 0.4, 0.45]
    err = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
    std = [1.0, 1.0, 0.9, 0.85, 0.8, 1.0, 1.0]  # 1 / 0.8 = 1.25 > 1.2 at 4 s
    skill = OnlineSkill(hs, rel, rms_error_rad=err, stated_std_rad=std)
    assert trust_horizon(OnlineSkill(hs, rel)) == 6.0
    assert trust_horizon(skill) == 3.0  # 1 / 0.85 = 1.18 passes, 1.25 does not
    assert trust_horizon(skill, max_std_ratio=1.3) == 6.0
    assert trust_horizon(skill, max_std_ratio=None) == 6.0
    assert trust_horizon(skill, max_std_ratio=1.1) == 1.0  # 1 / 0.9 = 1.11
    # the model-error term published with the std: sqrt(0.8^2 + 0.6^2) = 1.0
    extra = replace(skill, model_error_std_rad=[0.0, 0.0, 0.6, 0.6, 0.6, 0.0, 0.0])
    assert trust_horizon(extra) == 6.0
    nan_std = replace(skill, stated_std_rad=[1.0, math.nan] + std[2:])
    assert trust_horizon(nan_std) == 0.0
    with pytest.raises(ValueError):
        trust_horizon(replace(skill, stated_std_rad=std[:3]))


def test_window_rules_trusted_and_trusted_start():
    """Red now, clear from 6 s to 12 s; trust horizon 10 s.  ``trusted``: the window does not
    fit its 5 s inside the trust horizon, so none is announced; ``trusted_start``: it starts
    inside the trust horizon, so it is (its length from the forecast).  The current call
    (red, green, amber) is the same under both rules."""
    traj = ramp_only(sine(math.pi / 2))
    strict = assess(traj, RAMP_1M, trust_horizon_s=10.0)
    loose = assess(traj, WindowSettings(limits=RAMP_1M.limits, window_rule="trusted_start"),
                   trust_horizon_s=10.0)
    assert strict.state == loose.state == RED
    assert math.isinf(strict.time_to_window_s) and math.isnan(strict.window_length_s)
    assert loose.time_to_window_s == pytest.approx(PERIOD / 6, abs=TOL)
    assert loose.window_length_s == pytest.approx(PERIOD / 6, abs=TOL)
    # a window starting beyond the trust horizon is announced by neither
    late = assess(traj, WindowSettings(limits=RAMP_1M.limits, window_rule="trusted_start"),
                  trust_horizon_s=5.5)
    assert math.isinf(late.time_to_window_s)
    for phase, trust in ((-math.pi / 6 + 0.01, 30.0), (0.0, 30.0), (0.0, 8.0)):
        a = assess(ramp_only(sine(phase)), RAMP_1M, trust_horizon_s=trust)
        b = assess(ramp_only(sine(phase)), WindowSettings(limits=RAMP_1M.limits,
                                                          window_rule="trusted_start"),
                   trust_horizon_s=trust)
        assert (a.state, a.time_to_exceedance_s) == (b.state, b.time_to_exceedance_s)
    with pytest.raises(ValueError, match="window_rule"):
        WindowSettings(window_rule="hopeful")
