"""The Kaplan kernels K_theta (pitch) and K_z (heave): Eqs. (27)-(39).

K(t) = (1/pi) Int_0^inf |theta/a| cos(w_e t + phi_theta - F(w_e) x1) dw_e        (Eq. 34)

is the inverse Fourier transform (Eq. 32) of the pitch transfer function referred to the
probe point x1 (Eq. 28), T(w_e; x1) = T(w_e) e^{-i F(w_e) x1}.  Pitch is then the convolution
theta(t) = Int K(t - tau) eta_m(tau) dtau (Eq. 30); heave alike with |z/a|, phi_z (Eqs.
29-31: K_z).  Kaplan makes it causal by dropping
t < 0 (Eq. 35), truncates it to an effective length tau_e (Eq. 37), and predicts T seconds
ahead by also dropping [0, T) (Eqs. 38-39):

theta(t + T) = Int_{t - tau_e}^{t} K(t + T - tau) eta_m(tau) dtau.

Units: K_theta in rad, K_z in m, per metre of wave elevation per second; t in s; x1 in m
(probe relative to CG).
"""

from __future__ import annotations

import threading
from contextlib import contextmanager
from dataclasses import dataclass

import numpy as np

from .encounter_frequency import (
    check_heading,
    encounter_frequency,
    transport_wavenumber,
    wave_frequency,
)
from .transfer_function import TransferFunction

#: Kaplan's effective kernel length for a Forrestal-class carrier (s).
DEFAULT_EFFECTIVE_LENGTH_S = 36.0

_shared = threading.local()


@contextmanager
def shared_phasors():
    """Within it (per thread), the rows e^{i w_e t} of :func:`phasors` are computed once per
    time t for kernels on one w_e grid (pitch and heave of one condition: the shorter grid
    is a prefix of the longer), and reused."""
    prev = getattr(_shared, "table", None)
    _shared.table = {"omega": np.zeros(0), "rows": {}}
    try:
        yield
    finally:
        _shared.table = prev


def phasors(omega_e: np.ndarray, t: np.ndarray) -> np.ndarray:
    """(t.size, omega_e.size) e^{i w_e t}: ``np.exp(1j * omega_e[None, :] * t[:, None])``,
    element by element the same numbers, its rows kept within :func:`shared_phasors`."""
    table = getattr(_shared, "table", None)
    t = np.asarray(t, float).reshape(-1)
    if table is None:
        return np.exp(1j * omega_e[None, :] * t[:, None])
    base, rows = table["omega"], table["rows"]
    n = omega_e.size
    if n > base.size or not np.array_equal(base[:n], omega_e):
        table["omega"], table["rows"] = base, rows = omega_e.copy(), {}
    missing = [v for v in dict.fromkeys(t.tolist()) if v not in rows]
    for start in range(0, len(missing), 128):  # bound the temporaries
        tm = missing[start:start + 128]
        rows.update(zip(tm, np.exp(1j * base[None, :] * np.array(tm)[:, None])))
    out = np.empty((t.size, n), complex)
    for i, v in enumerate(t.tolist()):
        out[i] = rows[v][:n]
    return out


#: the motions a kernel can be built for (the transfer function's responses)
MOTIONS = ("pitch", "heave")


@dataclass(frozen=True)
class EnergyFractions:
    """Shares of the kernel energy Int K^2 dt for a horizon T."""

    noncausal: float  #: at t < 0 (lost by Eq. 35)
    within_horizon: float  #: in [0, T) (dropped by Eq. 38)
    beyond_effective_length: float  #: at t >= T + tau_e (cut by the truncation, Eq. 37)


@dataclass
class MotionKernel:
    """K(t) held as its spectrum on a fine encounter-frequency grid, evaluable at any t."""

    omega_e: np.ndarray  # rad/s, ascending from 0
    transfer: np.ndarray  # complex T(w_e; x1) of the motion, Eq. (28)
    weights: np.ndarray  # trapezoid weights of the w_e grid (rad/s)
    speed_m_s: float
    heading_rad: float
    probe_x_m: float
    motion: str = "pitch"  #: one of MOTIONS

    def __call__(self, t) -> np.ndarray:
        """K(t), Eq. (34), at times ``t`` (s); any shape."""
        t = np.asarray(t, dtype=float)
        flat = t.reshape(-1)
        out = np.empty(flat.size)
        coef = self.weights * self.transfer / np.pi
        for start in range(0, flat.size, 512):  # bound the (times x frequencies) work array
            e = phasors(self.omega_e, flat[start:start + 512])
            out[start:start + 512] = np.real(e @ coef)
        return out.reshape(t.shape)

    def energy_fractions(self, horizon_s: float, t_min: float = -60.0, t_max: float = 120.0,
                         dt: float = 0.05) -> EnergyFractions:
        """Shares of the kernel energy Int K^2 (for horizon T = ``horizon_s``)."""
        t = np.arange(t_min, t_max + dt / 2, dt)
        e = self(t) ** 2
        total = e.sum()
        return EnergyFractions(
            noncausal=float(e[t < 0].sum() / total),
            within_horizon=float(e[(t >= 0) & (t < horizon_s)].sum() / total),
            beyond_effective_length=float(
                e[t >= horizon_s + DEFAULT_EFFECTIVE_LENGTH_S].sum() / total))

    def predictor_weights(self, horizon_s: float, dt: float,
                          effective_length_s: float = DEFAULT_EFFECTIVE_LENGTH_S) -> np.ndarray:
        """FIR weights of Eq. (39) on a uniform record of step ``dt``.

        ``w[j] = K(T + j dt) dt`` for j = 0..N-1, N = round(tau_e / dt), so that
        theta(t + T) ~= sum_j w[j] eta(t - j dt) (z(t + T) alike for heave).
        """
        n = int(round(effective_length_s / dt))
        if n < 1:
            raise ValueError("effective kernel length must cover at least one sample")
        if horizon_s < 0:
            raise ValueError(f"horizon must be >= 0 s, got {horizon_s}")
        return self(horizon_s + dt * np.arange(n)) * dt


#: the name before the heave kernel came (a pitch :class:`MotionKernel`)
PitchKernel = MotionKernel


def motion_kernel(tf: TransferFunction, motion: str, speed_m_s: float, heading_rad: float,
                  probe_x_m: float, d_omega_e: float = 0.002, relative_floor: float = 1e-7,
                  omega_max: float = 6.0) -> MotionKernel:
    """Build K(t) of ``motion`` (MOTIONS) for ``tf`` at speed V (m/s), heading beta (rad) and
    probe position x1 (m).

    The encounter-frequency integral runs from 0 up to where |T| falls below
    ``relative_floor`` of its peak, the top of the transfer function's table, or the wave
    frequency ``omega_max`` (rad/s; ships do not respond above a few rad/s).  Below the
    lowest tabulated frequency pitch is interpolated linearly to 0 at w_e = 0 (long waves
    have no slope) and heave keeps the lowest tabulated value (it follows long waves), as the
    simulator does.  Head to beam seas only (Eq. 1 is one-to-one).
    """
    if motion not in MOTIONS:
        raise ValueError(f"motion must be one of {MOTIONS}, got {motion!r}")
    check_heading(heading_rad, speed_m_s)
    w_lo, w_hi = tf.omega_range
    w_hi = min(w_hi, omega_max)
    we_hi = float(encounter_frequency(w_hi, speed_m_s, heading_rad))
    we_lo = float(encounter_frequency(w_lo, speed_m_s, heading_rad))
    omega_e = np.arange(0.0, we_hi + d_omega_e / 2, d_omega_e)
    omega_e[-1] = min(omega_e[-1], we_hi)
    omega = wave_frequency(omega_e, speed_m_s, heading_rad)
    inside = omega_e >= we_lo
    h = np.zeros(omega_e.size, complex)
    omega_in = np.clip(omega[inside], w_lo, w_hi)
    heave, pitch = tf.response(omega_in, speed_m_s, heading_rad)
    h[inside] = pitch if motion == "pitch" else heave
    if we_lo > 0 and inside.any():  # below the table: pitch ramps to zero, heave holds
        first = h[inside][0]
        below = ~inside
        h[below] = first * omega_e[below] / we_lo if motion == "pitch" else first
    f = transport_wavenumber(omega_e, speed_m_s, heading_rad)
    transfer = h * np.exp(-1j * f * probe_x_m)  # Eq. (28)
    amp = np.abs(transfer)
    keep = np.nonzero(amp >= relative_floor * amp.max())[0]
    last = min(keep[-1] + 2, omega_e.size) if keep.size else omega_e.size
    omega_e, transfer = omega_e[:last], transfer[:last]
    weights = np.full(omega_e.size, d_omega_e)
    weights[0] *= 0.5
    weights[-1] = 0.5 * (omega_e[-1] - omega_e[-2])
    if omega_e.size > 2:
        weights[-2] = 0.5 * d_omega_e + 0.5 * (omega_e[-1] - omega_e[-2])
    return MotionKernel(omega_e, transfer, weights, float(speed_m_s), float(heading_rad),
                        float(probe_x_m), motion)


def pitch_kernel(tf: TransferFunction, speed_m_s: float, heading_rad: float, probe_x_m: float,
                 **options) -> MotionKernel:
    """K_theta(t), rad/m/s (:func:`motion_kernel`)."""
    return motion_kernel(tf, "pitch", speed_m_s, heading_rad, probe_x_m, **options)


def heave_kernel(tf: TransferFunction, speed_m_s: float, heading_rad: float, probe_x_m: float,
                 **options) -> MotionKernel:
    """K_z(t), m/m/s (:func:`motion_kernel`)."""
    return motion_kernel(tf, "heave", speed_m_s, heading_rad, probe_x_m, **options)
