"""Cold start of the heave filter: the mount displacement within seconds of a (re)start.

The drift-free filter needs ~13.5 / w_c (215 s at 0.01 Hz) to forget its zero initial state.
Two estimates remove that transient, both helped by the rigid-body part of the mount's motion
that the attitude gives without integration, k = x_m R(q)[2, 0] (m; x_m = mount x from the CG):

* early: zi, the double integral of a_z since the start, minus the least-squares quadratic
  c0 + c1 tau + c2 tau^2 (initial displacement, velocity, accelerometer bias) fitted to zi - k;
* later: the filter output z_f (zero state at the start) minus its free response
  sum_j c_j (w_c tau)^j exp(-w_c tau), j = 0..4 (the five-fold pole), fitted to z_f - k.

Both fits run over everything since the start (growing normal equations; the 3x3 and 5x5
solves at most every ``solve_interval_s``, the coefficients held in between); the output moves
linearly from the first to the second over ``blend_s`` = (start, end) s, and the correction
fades with its own modes.  Figures: docs/validation/cold_start.md.
"""

from __future__ import annotations

import math

import numpy as np

_TAU_SCALE_S = 100.0  #: tau / 100 s in the quadratic: keeps its normal equations well scaled
_MODES_NEGLIGIBLE = 40.0  #: w_c tau beyond which (w_c tau)^4 exp(-w_c tau) < 1e-10


def _solve(m: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Least-squares coefficients from normal equations, a tiny ridge for the first samples."""
    ridge = 1e-12 * max(float(np.trace(m)), 1e-300)
    return np.linalg.solve(m + ridge * np.eye(m.shape[0]), b)


class ColdStart:
    """Transient removal after a filter (re)start at ``t0``; ``step`` once per IMU sample."""

    def __init__(self, corner_hz: float, blend_s: tuple[float, float] = (45.0, 75.0),
                 solve_interval_s: float = 0.05):
        if not 0.0 <= blend_s[0] < blend_s[1]:
            raise ValueError(f"blend_s must be 0 <= start < end, got {blend_s}")
        self.wc = 2.0 * math.pi * float(corner_hz)
        self.blend_s = (float(blend_s[0]), float(blend_s[1]))
        self.solve_interval_s = float(solve_interval_s)
        self.reset()

    def reset(self) -> None:
        self._t0: float | None = None
        self._t = 0.0
        self._a = 0.0
        self._v = 0.0  # single and double integrals of a_z since t0
        self._zi = 0.0
        self._mq = np.zeros((3, 3))  # normal equations of the quadratic fit
        self._bq = np.zeros(3)
        self._mf = np.zeros((5, 5))  # ... and of the free-response fit
        self._bf = np.zeros(5)
        self._cq = np.zeros(3)  # their coefficients, solved at self._t_solve
        self._cf = np.zeros(5)
        self._t_solve = -math.inf

    @property
    def active(self) -> bool:
        """False once the transient is negligible (the filter output is then used as is)."""
        return self._t0 is None or self.wc * (self._t - self._t0) < _MODES_NEGLIGIBLE

    def step(self, t: float, a_z: float, k: float, z_f: float) -> float:
        """The displacement estimate at t (s) from a_z (m/s^2), k and the filter output z_f (m)."""
        if self._t0 is None:
            self._t0, self._t, self._a = t, t, a_z
        else:
            dt = t - self._t
            v = self._v + 0.5 * (self._a + a_z) * dt
            self._zi += 0.5 * (self._v + v) * dt
            self._v, self._t, self._a = v, t, a_z
        tau = t - self._t0
        if not self.active:
            return z_f
        s = self.wc * tau
        phi = s ** np.arange(5) * math.exp(-s)
        self._mf += np.outer(phi, phi)
        self._bf += phi * (z_f - k)
        lo, hi = self.blend_s
        early = tau < hi
        if early:
            u = tau / _TAU_SCALE_S
            p = np.array([1.0, u, u * u])
            self._mq += np.outer(p, p)
            self._bq += p * (self._zi - k)
        if t - self._t_solve >= self.solve_interval_s:
            self._t_solve = t
            self._cf = _solve(self._mf, self._bf)
            if early:
                self._cq = _solve(self._mq, self._bq)
        z_fit = z_f - float(phi @ self._cf)
        if not early:
            return z_fit
        z_quad = self._zi - float(p @ self._cq)
        w = min(max((tau - lo) / (hi - lo), 0.0), 1.0)
        return z_quad + w * (z_fit - z_quad)
