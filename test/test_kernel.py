"""Kernel (Eqs. 27-39): tests that catch a wrong sign, a wrong delay or a factor of 2 pi."""

import math

import numpy as np
import pytest

from ship_motion_predictor.physics.encounter_frequency import FollowingSeasError
from ship_motion_predictor.physics.kernel import pitch_kernel
from ship_motion_predictor.physics.transfer_function import TransferFunction, forrestal


class SyntheticTF(TransferFunction):
    """Pitch transfer function given as a function of omega (heave unused)."""

    def __init__(self, pitch_fn, omega_max=6.0):
        self._fn = pitch_fn
        self.omega_range = (0.0, omega_max)
        self.name = "synthetic"

    def response(self, omega, speed_m_s, heading_rad):
        omega = np.asarray(omega, float)
        return np.ones_like(omega, complex), self._fn(omega)


BEAM = math.pi / 2  # F = 0 and omega_e = omega: no transport lag, so K is T's own transform


def test_pure_delay_is_an_impulse_at_the_delay():
    # T = exp(-w^2 / 2 s^2) e^{-i w tau}  <->  K(t) = (s / sqrt(2 pi)) exp(-s^2 (t - tau)^2 / 2)
    sigma, tau = 1.0, 4.0
    tf = SyntheticTF(lambda w: np.exp(-0.5 * (w / sigma) ** 2) * np.exp(-1j * w * tau))
    k = pitch_kernel(tf, 0.0, BEAM, probe_x_m=100.0)
    t = np.linspace(-5, 15, 401)
    exact = sigma / math.sqrt(2 * math.pi) * np.exp(-0.5 * sigma**2 * (t - tau) ** 2)
    np.testing.assert_allclose(k(t), exact, atol=1e-6 * exact.max())
    assert t[np.argmax(k(t))] == pytest.approx(tau, abs=0.05)
    # Its area is T(0) = 1: the kernel is per second, the convolution multiplies by dt.
    assert k.predictor_weights(0.0, 0.01, 20.0).sum() + k(-np.arange(1, 500) * 0.01).sum() * 0.01 \
        == pytest.approx(1.0, rel=1e-4)


def test_second_order_system_inverts_to_its_impulse_response():
    wn, zeta = 0.6, 0.1
    tf = SyntheticTF(lambda w: wn**2 / (wn**2 - w**2 + 2j * zeta * wn * w), 40.0)
    k = pitch_kernel(tf, 0.0, BEAM, probe_x_m=0.0, d_omega_e=0.001, omega_max=40.0)
    t = np.linspace(0.5, 40.0, 200)
    wd = wn * math.sqrt(1 - zeta**2)
    exact = wn**2 / wd * np.exp(-zeta * wn * t) * np.sin(wd * t)
    np.testing.assert_allclose(k(t), exact, atol=5e-3 * np.abs(exact).max())
    assert np.abs(k(np.linspace(-30, -2, 50))).max() < 0.01 * np.abs(exact).max()  # causal


def test_probe_ahead_moves_the_kernel_later_by_the_transport_delay():
    # At V = 0 in head seas the wave at the CG lags the probe wave: the kernel shifts right
    # as the probe moves ahead, by about the group delay x1 / c_g at the peak frequency.
    tf = forrestal()
    t = np.arange(-30, 60, 0.05)
    k0 = pitch_kernel(tf, 0.0, 0.0, probe_x_m=0.0)
    k1 = pitch_kernel(tf, 0.0, 0.0, probe_x_m=166.0)
    env0 = np.abs(k0(t))
    env1 = np.abs(k1(t))
    centre0 = (t * env0**2).sum() / (env0**2).sum()
    centre1 = (t * env1**2).sum() / (env1**2).sum()
    cg = 9.80665 / (2 * 0.42)  # deep-water group velocity near the pitch peak (m/s)
    assert centre1 - centre0 == pytest.approx(166.0 / cg, rel=0.35)


def test_kaplan_kernel_is_nearly_causal_and_reports_energy():
    tf = forrestal()
    k = pitch_kernel(tf, 10.29, 0.0, tf.default_probe_x_m())
    frac = k.energy_fractions(6.0)
    assert frac.noncausal < 0.05  # Kaplan: "the magnitudes for negative time are small"
    assert 0.0 < frac.within_horizon < 0.6
    assert frac.beyond_effective_length < 0.02  # tau_e = 36 s holds
    w = k.predictor_weights(6.0, 0.1)
    assert w.shape == (360,)
    np.testing.assert_allclose(w[:5], k(6.0 + 0.1 * np.arange(5)) * 0.1)


def test_speed_zero_and_beam_seas_work_and_following_seas_are_refused():
    tf = forrestal()
    pitch_kernel(tf, 0.0, 0.0, 166.0)
    pitch_kernel(tf, 10.0, math.radians(90), 166.0)
    with pytest.raises(FollowingSeasError, match="following sea"):
        pitch_kernel(tf, 10.0, math.radians(120), 166.0)
    with pytest.raises(ValueError, match="horizon"):
        pitch_kernel(tf, 10.0, 0.0, 166.0).predictor_weights(-1.0, 0.1)


def test_convolution_of_one_wave_reproduces_the_transfer_function():
    # theta = Re{T(w_e) e^{-i F x1} a e^{i w_e t}} for eta_probe = a cos(w_e t): Eqs. (28)-(30)
    tf = forrestal()
    v, x1, dt = 10.29, 166.0, 0.1
    k = pitch_kernel(tf, v, 0.0, x1)
    w = 0.45
    we = w + w**2 / 9.80665 * v
    f = w**2 / 9.80665
    t = np.arange(0, 200, dt)
    eta = np.cos(we * t)
    weights = k.predictor_weights(0.0, dt, 60.0)
    theta = np.convolve(eta, weights)[: t.size]
    expected = np.real(tf.pitch(w, v, 0.0) * np.exp(-1j * f * x1) * np.exp(1j * we * t))
    sl = slice(700, None)
    err = np.sqrt(np.mean((theta[sl] - expected[sl]) ** 2)) / np.std(expected[sl])
    assert err < 0.05
