"""Reliability of window probabilities: which windows held, the Brier score and its skill,
the deciles; calls beyond the record are not scored."""

import math

import numpy as np
import pytest

from ship_motion_predictor.deck.landing_window import symmetric
from ship_motion_predictor.deck.reliability import reliability, window_held
from ship_motion_predictor.deck.scoring import MotionSeries

LIM = (symmetric("pitch", 1.0),)
T = np.arange(0, 1001) * 0.1  # 0 .. 100 s
PITCH = np.where((T > 40) & (T < 41), 2.0, 0.0)  # one excursion at 40-41 s
ACTUAL = MotionSeries(T, {"pitch": PITCH})


def test_window_held_and_covered():
    start = np.array([0.0, 35.0, 41.0, 95.0])
    end = start + np.array([10.0, 10.0, 10.0, 10.0])
    held, covered = window_held(ACTUAL, LIM, start, end)
    assert list(held[:3]) == [True, False, True] and list(covered) == [True, True, True, False]


def test_brier_skill_and_deciles():
    t = np.array([0.0, 10.0, 20.0, 35.0, 36.0, 50.0])
    p = np.array([0.95, 0.95, 0.95, 0.55, 0.55, math.nan])  # the last states none
    rel = reliability(ACTUAL, t, p, np.zeros(6), np.full(6, 6.0), LIM)
    y = np.array([1, 1, 1, 0, 0])  # 35 + 6 and 36 + 6 cross the excursion
    assert rel.calls == 5 and rel.held == 3
    assert rel.brier == pytest.approx(np.mean((p[:5] - y) ** 2))
    f = 0.6
    assert rel.skill == pytest.approx(1 - rel.brier / (f * (1 - f)))
    assert [(b[2], b[4]) for b in rel.bins] == [(2, 0.0), (3, 1.0)]
    assert rel.bins[0][:2] == (0.5, 0.6) and rel.bins[1][:2] == (0.9, 1.0)
    d = rel.as_dict()
    assert d["deciles"][1]["stated"] == pytest.approx(0.95) and d["calls"] == 5


def test_no_scored_call():
    rel = reliability(ACTUAL, [99.0], [0.9], [0.0], [5.0], LIM)
    assert rel.calls == 0 and math.isnan(rel.brier)
