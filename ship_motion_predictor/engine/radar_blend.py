"""Method ``radar``'s blend of its field forecast with the probe path's prediction, per
coarse horizon, from their errors measured against the measured motion (pitch, heave).

Per motion, :class:`Blend` keeps EW sums of the probe path's error a, the radar's r and
a r: the minimum-variance weight w = (s_aa - s_ar) / (s_aa + s_rr - 2 s_ar) in [0, 1], and
the blended error's std about its mean (the measured motion's slow bias is in every error).
:class:`CrossBlend` keeps the four cross products of pitch's and heave's errors at the same
instants, so the deck's heave-pitch error covariance is measured too (the ramp's z - x theta
needs it: docs/how_it_works.md).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class BlendWeights:
    """Per coarse horizon: the weight of the radar, the blended error's std and mean (NaN
    where not yet measured), where it is measured, and the blended error's variance less the
    measurement's (may be negative where the measurement's error dominates)."""

    w: np.ndarray
    std: np.ndarray
    mean: np.ndarray
    measured: np.ndarray
    excess_var: np.ndarray


@dataclass
class Blend:
    """The EW error sums of one motion: a slow memory (``memory_steps``) for the weight, a
    fast one (``fast_steps``) for the std (as ``adaptive``'s std, it follows the error as the
    field improves)."""

    n_c: int
    memory_steps: float
    min_samples: int
    fast_steps: float = 600.0
    min_gain: float = 0.1  #: least share of the probe path's error variance the blend cuts
    sums: np.ndarray = field(init=False)  #: (2 memories, 6: aa, rr, ar, weight, a, r; n_c)
    count: np.ndarray = field(init=False)

    def __post_init__(self):
        self.sums = np.zeros((2, 6, self.n_c))
        self.count = np.zeros(self.n_c, np.int64)
        self._lam = np.array([math.exp(-1.0 / self.memory_steps),
                              math.exp(-1.0 / self.fast_steps)])

    def add(self, c, ea, er) -> None:
        """Errors ``ea`` (probe path) and ``er`` (radar) at coarse horizons ``c`` (an index
        or an array of distinct ones)."""
        c, ea, er = np.atleast_1d(c), np.atleast_1d(ea), np.atleast_1d(er)
        v = np.array([ea * ea, er * er, ea * er, np.ones_like(ea), ea, er])
        self.sums[:, :, c] = self.sums[:, :, c] * self._lam[:, None, None] + v[None]
        self.count[c] += 1

    def weights(self, prior_w: np.ndarray, noise_var: float = 0.0) -> BlendWeights:
        """The weights (``prior_w`` where not yet measured); ``noise_var``: the measured
        motion's own error variance, in every measured squared error and taken out of the
        std (at least half the measured error's std; the weights do not depend on it)."""
        ok = self.count >= self.min_samples
        w = prior_w.copy()
        std = np.full(self.n_c, np.nan)
        mean = np.full(self.n_c, np.nan)
        excess = np.full(self.n_c, np.nan)
        if ok.any():
            slow, fast = self.sums[0][:, ok], self.sums[1][:, ok]
            aa, rr, ar = slow[:3] / np.maximum(slow[3], 1e-12)
            den = aa + rr - 2 * ar
            wo = np.clip(np.where(den > 0, (aa - ar) / np.where(den > 0, den, 1), 0.0), 0, 1)
            # a blend that does not cut the probe path's measured error variance by
            # ``min_gain`` is noise in the weight (the measured motion's own error is in
            # every squared error): the probe path alone
            e2 = (1 - wo)**2 * aa + wo**2 * rr + 2 * wo * (1 - wo) * ar
            wo = np.where(e2 <= (1.0 - self.min_gain) * aa, wo, 0.0)
            w[ok] = wo
            aa, rr, ar, _, ma, mr = fast / np.maximum(fast[3], 1e-12)
            e2 = (1 - wo)**2 * aa + wo**2 * rr + 2 * wo * (1 - wo) * ar
            mean[ok] = (1 - wo) * ma + wo * mr
            e2 = np.maximum(e2 - mean[ok]**2, 0.0)
            excess[ok] = e2 - noise_var
            std[ok] = np.sqrt(np.maximum(excess[ok], 0.25 * e2))
        return BlendWeights(w, std, mean, ok, excess)


@dataclass
class CrossBlend:
    """EW sums (memory ``fast_steps``) of the products of pitch's errors (a, r: probe path,
    radar) with heave's (b, q) at the same instants: ab, aq, rb, rq, weight."""

    n_c: int
    fast_steps: float
    min_samples: int
    sums: np.ndarray = field(init=False)  #: (5, n_c)
    count: np.ndarray = field(init=False)

    def __post_init__(self):
        self.sums = np.zeros((5, self.n_c))
        self.count = np.zeros(self.n_c, np.int64)
        self._lam = math.exp(-1.0 / self.fast_steps)

    def add(self, c, pitch: np.ndarray, heave: np.ndarray) -> None:
        """(2, len(c)) errors (probe path, radar) of pitch and of heave at coarse ``c``."""
        (a, r), (b, q) = pitch, heave
        v = np.array([a * b, a * q, r * b, r * q, np.ones_like(a)])
        self.sums[:, c] = self.sums[:, c] * self._lam + v
        self.count[c] += 1

    def covariance(self, pitch: BlendWeights, heave: BlendWeights) -> np.ndarray:
        """The blended errors' covariance per coarse horizon (m rad; NaN where either motion
        or the pairs are not yet measured), about their means."""
        ok = pitch.measured & heave.measured & (self.count >= self.min_samples)
        cov = np.full(self.n_c, np.nan)
        if ok.any():
            ab, aq, rb, rq = self.sums[:4, ok] / np.maximum(self.sums[4, ok], 1e-12)
            wp, wz = pitch.w[ok], heave.w[ok]
            e = (1 - wp) * (1 - wz) * ab + (1 - wp) * wz * aq + wp * (1 - wz) * rb + wp * wz * rq
            cov[ok] = e - pitch.mean[ok] * heave.mean[ok]
        return cov
