"""Measured heave at the CG from the ship IMU (/ship/imu: orientation and specific force).

The same drift-free double integration as the wave sensor (:class:`HeaveFilter`): the world
vertical acceleration a_z = (R(q) f)_z - g (m/s^2, z up) through
z_hat / a = s (s^2 + 5 w_c s + 10 w_c^2) / (s + w_c)^5, i.e. the true heave seen through
H(s) = s^3 (s^2 + 5 w_c s + 10 w_c^2) / (s + w_c)^5 (corner 0.01 Hz: H = 1 within 0.3 deg in
the wave band).  A constant accelerometer bias gives no drift.  The IMU is at the CG, so
there is no lever arm and no attitude part to start from: after a (re)start the filter
state is zero while the ship moves, and the error is the filter's free response, of peak
about 15 s x the heave velocity then (6 m for 0.4 m/s) plus b / w_c^2 for a bias b (2.5 m for
0.01 m/s^2).  The output counts as settled once that response has decayed to
``settle_fraction`` (0.1 %) of its peak (:meth:`HeaveFilter.settling_time`: 266 s = 17 / w_c
at 0.01 Hz), leaving millimetres.  An IMU gap longer than ``max_gap_s`` restarts the filter.

The estimate states its own error variance (:attr:`ShipHeave.error_variance`, m^2): the
accelerometer's white noise through the filter, sigma^2 sum_k h_k^2 (h: the filter's impulse
response at the sample interval), with the per-sample noise variance sigma^2 taken from the
data as E_w[(third difference of a_z)^2] / 20 (white noise: 20 sigma^2; the ship's motion adds
~(w dt)^6 of its acceleration variance, nothing at 10 Hz).  An output low-passed by the unit
reads less noise (a wider stated error, never a narrower one).
"""

from __future__ import annotations

import math

import numpy as np

from ..physics.rotations import quaternion_rotations
from ..physics.units import G
from .heave_compensation import HeaveFilter, vertical_acceleration

DEFAULT_CORNER_HZ = 0.01
DEFAULT_MAX_GAP_S = 1.0
DEFAULT_SETTLE_FRACTION = 1e-3  #: settled when the start-up response is below this of its peak
NOISE_TIME_CONSTANT_S = 300.0  #: EW memory of the accelerometer-noise estimate
_GAIN_SPAN = 30.0  #: the impulse response is summed over this many filter time constants 1 / w_c


class ShipHeave:
    """Streaming CG heave: ``add(t, q, f)`` per IMU sample returns the heave estimate (m)."""

    def __init__(self, corner_hz: float = DEFAULT_CORNER_HZ,
                 max_gap_s: float = DEFAULT_MAX_GAP_S, g: float = G,
                 settle_fraction: float = DEFAULT_SETTLE_FRACTION):
        self.filter = HeaveFilter(corner_hz)
        self.settling_s = self.filter.settling_time(settle_fraction)
        self.max_gap_s = float(max_gap_s)
        self.g = float(g)
        self.restarts = 0
        self._t: float | None = None
        self._gains: dict[int, float] = {}
        self._new_noise()

    def _new_noise(self) -> None:
        self._a3 = [0.0, 0.0, 0.0]  # the last three a_z
        self._n_a = 0
        self._d3_w = self._d3_sum = 0.0
        self._dt = 0.0

    @property
    def last_stamp_s(self) -> float | None:
        """The stamp of the last sample taken (s; None before any)."""
        return self._t

    @property
    def noise_variance(self) -> float:
        """Per-sample accelerometer white-noise variance sigma^2 (m^2/s^4; NaN: too few)."""
        return self._d3_sum / (20.0 * self._d3_w) if self._d3_w > 0 else math.nan

    @property
    def error_variance(self) -> float:
        """The heave estimate's stated error variance sigma^2 sum h_k^2 (m^2; NaN: too few)."""
        return self.noise_variance * self.noise_gain(self._dt) if self._dt > 0 else math.nan

    def noise_gain(self, dt: float) -> float:
        """sum_k h_k^2 (s^4) of the filter's response to one sample of a_z at interval dt."""
        key = int(round(dt * 1e4))
        gain = self._gains.get(key)
        if gain is None:
            f = HeaveFilter(self.filter.corner_hz)
            n = int(_GAIN_SPAN / (f.wc * key * 1e-4)) + 2
            h = np.array([f.step(i * key * 1e-4, 1.0 if i == 1 else 0.0) for i in range(n)])
            gain = self._gains[key] = float(h @ h)
        return gain

    def measure(self, t: float, orientation, specific_force) -> tuple[float, float] | None:
        """:meth:`add`, then (heave m, error variance m^2) once settled, else None."""
        z = self.add(t, orientation, specific_force)
        return (z, self.error_variance) if self.settled else None

    @property
    def settled(self) -> bool:
        """True once the filter has run ``settling_s`` since its last (re)start."""
        return (self._t is not None and self.filter.t_start is not None
                and self._t - self.filter.t_start >= self.settling_s)

    def add(self, t: float, orientation, specific_force) -> float:
        """One IMU sample: stamp (s), quaternion (x, y, z, w), body specific force (m/s^2).

        Raises ``ValueError`` for a stamp not after the last, or a non-finite sample."""
        a_z, _ = vertical_acceleration(orientation, specific_force, self.g)
        return self.add_vertical(t, a_z)

    def add_vertical(self, t: float, a_z: float) -> float:
        """As :meth:`add`, from the world vertical acceleration a_z (m/s^2) at stamp t."""
        if not (math.isfinite(t) and math.isfinite(a_z)):
            raise ValueError(f"IMU sample at t={t} is not finite")
        if self._t is not None and t - self._t > self.max_gap_s:
            self.filter.reset()
            self._new_noise()
            self.restarts += 1
        z = self.filter.step(float(t), float(a_z))  # raises for a stamp not after the last
        if self._t is not None:
            self._noise(float(t) - self._t, float(a_z))
        else:
            self._a3[2] = float(a_z)
            self._n_a = 1
        self._t = float(t)
        return z

    def _noise(self, dt: float, a_z: float) -> None:
        """Fold the third difference of a_z ending at this sample into the noise estimate."""
        a0, a1, a2 = self._a3
        self._a3 = [a1, a2, a_z]
        self._n_a += 1
        self._dt = dt
        if self._n_a >= 4:
            d3 = a_z - 3.0 * a2 + 3.0 * a1 - a0
            decay = math.exp(-dt / NOISE_TIME_CONSTANT_S)
            self._d3_w = self._d3_w * decay + 1.0
            self._d3_sum = self._d3_sum * decay + d3 * d3


def vertical_accelerations(orientation, specific_force, g: float = G) -> np.ndarray:
    """a_z = (R(q) f)_z - g of (n, 4) quaternions and (n, 3) body specific forces (m/s^2)."""
    r = quaternion_rotations(orientation)
    return np.einsum("ij,ij->i", r[:, 2, :], np.asarray(specific_force, float)) - g


def measured_heave(t, orientation, specific_force, corner_hz: float = DEFAULT_CORNER_HZ,
                   max_gap_s: float = DEFAULT_MAX_GAP_S) -> tuple[np.ndarray, np.ndarray]:
    """(heave m, settled bool) of a whole IMU record (stamps s increasing), as
    :class:`ShipHeave` gives it sample by sample."""
    t = np.asarray(t, float)
    a_z = vertical_accelerations(orientation, specific_force)
    est = ShipHeave(corner_hz, max_gap_s)
    z = np.empty(t.size)
    settled = np.zeros(t.size, bool)
    for i in range(t.size):
        z[i] = est.add_vertical(float(t[i]), float(a_z[i]))
        settled[i] = est.settled
    return z, settled


class ImuHeave:
    """The measured heave the predictor scores its heave with, from /ship/imu samples (the
    node and ``evaluate`` alike): :meth:`ShipHeave.measure` of each sample with a specific
    force, (heave m, error variance m^2) once settled, else None.

    A sample without one (zero vector, or ``available`` False: covariance[0] = -1, REP-145)
    is skipped; a sample ShipHeave refuses is counted (``refused``, ``last_error``) and a stamp
    more than ``max_gap_s`` behind the last starts a new estimate (a source restarted)."""

    def __init__(self, corner_hz: float = DEFAULT_CORNER_HZ,
                 max_gap_s: float = DEFAULT_MAX_GAP_S):
        self.corner_hz, self.max_gap_s = corner_hz, max_gap_s
        self.estimate = ShipHeave(corner_hz, max_gap_s)
        self.refused = 0
        self.last_error: str | None = None

    def sample(self, t: float, orientation, specific_force,
               available: bool = True) -> tuple[float, float] | None:
        if not available or not any(specific_force):
            return None
        last = self.estimate.last_stamp_s
        if last is not None and t < last - self.max_gap_s:
            self.estimate = ShipHeave(self.corner_hz, self.max_gap_s)
        try:
            return self.estimate.measure(t, orientation, specific_force)
        except ValueError as exc:
            self.refused += 1
            self.last_error = str(exc)
            return None


def settled_heave(t, orientation, specific_force) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(stamps s, heave m, error variance m^2) of the settled samples of an IMU record, as
    :class:`ImuHeave` gives them to the node's engine sample by sample."""
    feed = ImuHeave()
    rows = [(float(ti), *out) for ti, q, f in zip(t, orientation, specific_force)
            if (out := feed.sample(float(ti), q, f)) is not None]
    a = np.array(rows, float).reshape(-1, 3)
    return a[:, 0].copy(), a[:, 1].copy(), a[:, 2].copy()
