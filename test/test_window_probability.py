"""Window probabilities from sample paths of the trajectory's errors: never above the worst
pointwise probability, the limits of fully correlated and independent errors, longer windows
less likely, the probability rule's green/amber/red, the node and CLI settings."""

import math

import numpy as np
import pytest
from scipy.special import ndtr

from ship_motion_predictor.deck.deck_points import JOINT_NAMES, RAMP, DeckTrajectory
from ship_motion_predictor.deck.landing_window import (
    AMBER,
    GREEN,
    RED,
    WindowSettings,
    assess,
    symmetric,
)
from ship_motion_predictor.deck.window_probability import OddsSource, UnitPaths, window_odds
from ship_motion_predictor.engine.horizon_correlation import SAMPLES, psd_factor

DT = 0.1
H = np.arange(0, 201) * DT  # 0 .. 20 s
PITCH = (symmetric("pitch", 1.0),)


class Correlation:
    """A stand-in for the engine's HorizonCorrelation: four channels, one correlation
    ``rho(|h_i - h_j|)`` within each, independent channels, unit variance."""

    def __init__(self, rho, step=2, seed=1):
        self.index = np.arange(0, H.size, step)
        self.dt = DT
        m = self.index.size
        lag = np.abs(self.index[:, None] - self.index[None, :]) * DT
        block = rho(lag)
        self.covariance = np.kron(np.eye(4), block)
        f = psd_factor(self.covariance)
        z = np.random.default_rng(seed).standard_normal((SAMPLES, f.shape[1]))
        self.paths = (z @ f.T).reshape(SAMPLES, 4, m)


def pitch_traj(values, std) -> DeckTrajectory:
    pos = np.zeros((H.size, len(JOINT_NAMES)))
    sd = np.zeros_like(pos)
    pos[:, 0] = values
    sd[:, 0] = std
    return DeckTrajectory(H, JOINT_NAMES, pos, sd)


def test_never_above_the_worst_pointwise_probability():
    rng = np.random.default_rng(3)
    corr = Correlation(lambda lag: np.exp(-lag / 3.0))
    for _ in range(30):
        v = rng.uniform(-0.8, 0.8) + 0.3 * np.sin(H * rng.uniform(0.2, 1.0))
        std = rng.uniform(0.05, 0.6) * np.ones(H.size)
        odds = window_odds(pitch_traj(v, std), corr, PITCH)
        a = rng.uniform(0, 15)
        b = a + rng.uniform(1, 20 - a)
        p = odds.probability(a, b)
        sel = (H >= a - 1e-9) & (H <= b + 1e-9) & np.isin(np.arange(H.size), corr.index)
        worst = np.min(ndtr((1 - v[sel]) / std[sel]) - ndtr((-1 - v[sel]) / std[sel]))
        assert p <= worst + 1e-12
        assert odds.probability(a, min(b + 5.0, 20.0)) <= p + 1e-12  # longer: less likely


def test_fully_correlated_errors_give_the_pointwise_probability():
    corr = Correlation(lambda lag: np.ones_like(lag))  # one error for every horizon
    std = np.full(H.size, 0.5)
    odds = window_odds(pitch_traj(np.zeros(H.size), std), corr, PITCH)
    expect = ndtr(2.0) - ndtr(-2.0)  # 0.954
    assert odds.probability(0.0, 15.0) == pytest.approx(expect, abs=0.02)


def test_independent_errors_multiply():
    corr = Correlation(lambda lag: (lag < 1e-9).astype(float), step=20)  # 11 points
    std = np.full(H.size, 0.5)
    odds = window_odds(pitch_traj(np.zeros(H.size), std), corr, PITCH)
    p1 = ndtr(2.0) - ndtr(-2.0)
    # 0..10 s holds 6 sub-grid points, each inside with p1, independently
    assert odds.probability(0.0, 10.0) == pytest.approx(p1 ** 6, abs=0.03)


def test_ends_are_the_longest_windows_above_the_required_probability():
    corr = Correlation(lambda lag: np.exp(-lag / 3.0))
    std = 0.2 + 0.03 * H  # the error grows with the horizon
    odds = window_odds(pitch_traj(np.zeros(H.size), std), corr, PITCH)
    ends = odds.ends(0.9)
    assert np.isfinite(ends[0]) and ends[0] < 20.0
    assert odds.probability(0.0, ends[0]) >= 0.9
    later = odds.horizons_s[odds.horizons_s > ends[0] + 1e-9]
    assert odds.probability(0.0, later[0]) < 0.9  # one sub-grid step further is below


def test_probability_rule_green_amber_red():
    corr = Correlation(lambda lag: np.exp(-lag / 3.0))
    rule = WindowSettings(limits=PITCH, min_window_s=5.0, probability_required=0.9)
    calm = pitch_traj(np.zeros(H.size), np.full(H.size, 0.2))
    lw = assess(calm, rule, 20.0, odds=OddsSource(calm, corr, PITCH, UnitPaths()))
    assert lw.state == GREEN and lw.probability >= 0.9 and lw.window_length_s >= 5.0
    assert lw.values()["probability_required"] == "0.9"
    # inside now but too uncertain: amber, the window announced once the std drops
    std = np.where(H < 8.0 - 1e-9, 0.8, 0.2)
    unsure = pitch_traj(np.zeros(H.size), std)
    lw = assess(unsure, rule, 20.0, odds=OddsSource(unsure, corr, PITCH, UnitPaths()))
    assert lw.state == AMBER and lw.time_to_window_s == pytest.approx(8.0, abs=0.2)
    assert lw.probability >= 0.9
    out = pitch_traj(np.full(H.size, 1.5), np.full(H.size, 0.2))
    lw = assess(out, rule, 20.0, odds=OddsSource(out, corr, PITCH, UnitPaths()))
    assert lw.state == RED and math.isnan(lw.probability)
    # without the error correlation the rule fails closed
    assert assess(calm, rule, 20.0).state == RED
    no_corr = OddsSource(calm, None, PITCH, UnitPaths())
    assert assess(calm, rule, 20.0, odds=no_corr).state == RED


def test_the_k_sigma_rule_states_the_probability_of_its_window():
    corr = Correlation(lambda lag: np.exp(-lag / 3.0))
    calm = pitch_traj(np.zeros(H.size), np.full(H.size, 0.2))
    lw = assess(calm, WindowSettings(limits=PITCH), 20.0,
                odds=OddsSource(calm, corr, PITCH, UnitPaths()))
    assert lw.state == GREEN and 0.9 < lw.probability <= 1.0
    assert math.isnan(lw.probability_required)


def test_deck_point_limits_mix_the_channels():
    corr = Correlation(lambda lag: np.exp(-lag / 3.0))
    pos = np.zeros((H.size, len(JOINT_NAMES)))
    sd = np.full_like(pos, 0.3)
    traj = DeckTrajectory(H, JOINT_NAMES, pos, sd)
    lim = (symmetric("ramp_z", 1.0),)
    odds = window_odds(traj, corr, lim)
    assert odds.probability(0.0, 0.0) == pytest.approx(ndtr(1 / 0.3) - ndtr(-1 / 0.3),
                                                       abs=0.01)
    with pytest.raises(ValueError, match="no window probability"):
        window_odds(traj, corr, (symmetric("bow_z", 1.0),), UnitPaths((RAMP,)))


def test_settings_refuse_a_probability_outside_0_1():
    for bad in (-0.1, 1.0, math.nan):
        with pytest.raises(ValueError, match="probability_required"):
            WindowSettings(probability_required=bad)
