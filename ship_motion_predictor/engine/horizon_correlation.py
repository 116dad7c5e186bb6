"""The analytic error covariance *across* horizons (pure): what a landing window's probability
needs beyond the per-horizon std.

The prediction errors of heave, pitch and their rates at horizons h_i, h_j are the same
linear forms of the future elevation, the forecast error, the tail and the probe noise as
the per-horizon variance (:func:`.plan.error_covariance`), taken between rows i and j:
C_ab[i, j] = a_f,i S b_f,j' + a_b,i (R - S) b_b,j' + a_t,i R_t b_t,j' + r_noise a_i . b_j,
the floor added on each value's diagonal.  It is evaluated lazily (once per
:class:`.plan.Derived`, on the first request) on a sub-grid of horizons every
``step_s``, projected onto the positive semi-definite matrices and factored into a fixed bank
of Gaussian sample paths (seeded, so live = replay = offline).
"""

from __future__ import annotations

import math
import threading

import numpy as np

#: channels of the bank, in order: heave (m), pitch (rad), their rates d/dh (per s)
CHANNELS = ("heave", "pitch", "heave_rate", "pitch_rate")
SAMPLES = 800  #: sample paths in the bank
MAX_POINTS = 121  #: sub-grid points at most (the step grows for long trajectories)
_SEED = 20261225


class HorizonCorrelation:
    """Lazy analytic error covariance of the four :data:`CHANNELS` across a sub-grid of
    horizons, and a bank of sample paths of it (``paths``: (SAMPLES, 4, m))."""

    def __init__(self, weights: dict, matrices, floor_var: dict, n_h: int, dt: float,
                 step_s: float = 0.25):
        every = max(int(round(step_s / dt)), 1, math.ceil((n_h - 1) / (MAX_POINTS - 1)))
        idx = np.arange(0, n_h, every)
        if idx[-1] != n_h - 1:
            idx = np.append(idx, n_h - 1)
        self.index = idx  #: grid indices of the sub-grid (horizon = index x dt)
        self.dt = dt
        self._weights, self._matrices, self._floor = weights, matrices, floor_var
        self._lock = threading.Lock()
        self._cov = self._paths = None

    @property
    def covariance(self) -> np.ndarray:
        """(4m, 4m) joint covariance, channel-major (heave rows first)."""
        self.build()
        return self._cov

    @property
    def paths(self) -> np.ndarray:
        """(SAMPLES, 4, m) zero-mean Gaussian sample paths of that covariance."""
        self.build()
        return self._paths

    def build(self) -> None:
        """Compute the covariance and the bank (once; thread-safe)."""
        with self._lock:
            if self._cov is not None:
                return
            cov = joint_covariance([self._weights[c] for c in CHANNELS], self.index,
                                   self._matrices)
            m = self.index.size
            for i, c in enumerate(CHANNELS):
                d = np.arange(i * m, (i + 1) * m)
                cov[d, d] += self._floor.get(c, 0.0)
            factor = psd_factor(0.5 * (cov + cov.T))
            self._cov = factor @ factor.T
            z = np.random.default_rng(_SEED).standard_normal((SAMPLES, factor.shape[1]))
            self._paths = (z @ factor.T).reshape(SAMPLES, len(CHANNELS), m)
            self._weights = self._matrices = None


def psd_factor(cov: np.ndarray) -> np.ndarray:
    """F with F F' a covariance of the same diagonal as ``cov``: its correlation matrix with
    the negative modes dropped and the unit diagonal restored (the forms across horizons of
    R - S need not be positive semi-definite, though each horizon's variance is)."""
    std = np.sqrt(np.clip(np.diag(cov), 0.0, None))
    inv = np.where(std > 0, 1.0 / np.where(std > 0, std, 1.0), 0.0)
    vals, vecs = np.linalg.eigh(cov * np.outer(inv, inv))
    f = vecs * np.sqrt(np.clip(vals, 0.0, None))
    norm = np.sqrt(np.sum(f * f, axis=1))
    f = f / np.where(norm > 0, norm, 1.0)[:, None]
    return std[:, None] * f


def joint_covariance(weights: list, index: np.ndarray, m) -> np.ndarray:
    """The covariance of the errors of several :class:`.plan.ErrorWeights` at the horizons
    ``index`` (rows stacked in the order given)."""
    def rows(part):
        got = [getattr(w, part) for w in weights]
        return None if any(g is None for g in got) else np.concatenate([g[index] for g in got])

    fut, tail, rev = rows("future"), rows("tail"), rows("rev")
    if m.S is not None:
        beyond = rows("beyond")
        cov = fut @ m.S @ fut.T
        if beyond is not None:
            cov += beyond @ (m.R - m.S) @ beyond.T
    else:
        cov = fut @ m.R @ fut.T
    cov += tail @ m.R_tail @ tail.T
    cov += m.noise_var * (rev @ rev.T)
    return cov
