"""pitch_from_quaternion: the one conversion of measured pitch (node, bags, display)."""

import math

import numpy as np
import pytest

from ship_motion_predictor.physics.rotations import UNIT_TOLERANCE, pitch_from_quaternion


def q_of(theta):
    return (0.0, math.sin(theta / 2), 0.0, math.cos(theta / 2))


@pytest.mark.parametrize("q", [
    (math.nan, 0.0, 0.0, 1.0), (0.0, math.nan, 0.0, math.nan), (0.0, 0.0, 0.0, math.inf),
    (0.0, 1e200, 0.0, 1e200), tuple(3.0 * c for c in q_of(0.05)), (0.0, 0.0, 0.0, 0.0),
    tuple((1.0 + 2 * UNIT_TOLERANCE) * c for c in q_of(0.05))])
def test_an_orientation_that_is_no_attitude_gives_nan_as_float_and_as_array(q):
    assert math.isnan(pitch_from_quaternion(*q))
    assert np.isnan(pitch_from_quaternion(*(np.array([c]) for c in q)))[0]


def test_a_unit_quaternion_gives_its_pitch_the_same_as_float_and_as_array():
    th = np.linspace(-0.5, 0.5, 11)
    q = np.array([q_of(x) for x in th]) * (1.0 + 0.5 * UNIT_TOLERANCE)
    arr = pitch_from_quaternion(*q.T)
    np.testing.assert_allclose(arr, th, atol=1e-12)
    assert [pitch_from_quaternion(*map(float, row)) for row in q] == pytest.approx(arr, abs=0)
