"""The probability that the deck motion stays within the limits over a whole window (pure).

The errors of the deck trajectory are Gaussian with the published std per horizon and the
analytic correlation across horizons and quantities
(:class:`..engine.horizon_correlation.HorizonCorrelation`): each limited quantity q (pitch,
heave, z = heave - x pitch, vz = heave rate - x pitch rate) is the same combination of the
bank's sample paths, divided by its analytic std and multiplied by the published one.  The
probability of a window [a, b] is the share of sample paths inside every limit at every
sub-grid horizon in it, never more than the smallest pointwise probability there (the joint
event is contained in each pointwise one).  Details: docs/how_it_works.md (window
probability).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from ..engine.horizon_correlation import CHANNELS
from .deck_points import DEFAULT_POINTS, DeckTrajectory

_CHANNEL = {c: i for i, c in enumerate(CHANNELS)}


@dataclass(frozen=True)
class WindowOdds:
    """Sample paths of the trajectory's limited quantities on the correlation's sub-grid:
    where each leaves the limits first from each sub-grid horizon on, and the pointwise
    probabilities there."""

    horizons_s: np.ndarray  #: (m,) the sub-grid, s from the data instant
    pointwise: np.ndarray  #: (m,) smallest pointwise probability over the limits
    next_out: np.ndarray  #: (n, m) first sub-grid index >= i where the sample is outside

    def probability(self, start_s: float, end_s: float) -> float:
        """P(inside every limit at every sub-grid horizon in [start_s, end_s])."""
        i, j = self._span(start_s, end_s)
        if j < i:
            return math.nan
        joint = float(np.mean(self.next_out[:, i] > j))
        return min(joint, float(np.min(self.pointwise[i:j + 1])))

    def ends(self, required: float) -> np.ndarray:
        """Per sub-grid start: the end (s) of the longest window from it whose probability
        is >= ``required`` (NaN where even the start is below it)."""
        n, m = self.next_out.shape
        need = max(math.ceil(required * n - 1e-9), 1)
        joint = np.sort(self.next_out, axis=0)[n - need]  # largest j: count(> j) >= need
        low = np.where(self.pointwise < required, np.arange(m), m)
        low = np.minimum.accumulate(low[::-1])[::-1]
        j = np.minimum(joint, low) - 1
        ok = j >= np.arange(m)
        return np.where(ok, self.horizons_s[np.clip(j, 0, m - 1)], np.nan)

    def _index(self, t_s: float) -> int:
        return int(np.clip(np.searchsorted(self.horizons_s, t_s - 1e-9), 0,
                           self.horizons_s.size - 1))

    def _span(self, start_s: float, end_s: float) -> tuple[int, int]:
        h = self.horizons_s
        i = self._index(start_s)
        j = int(np.searchsorted(h, end_s + 1e-9)) - 1
        if j < i and start_s <= end_s:  # a window between two sub-grid points: the nearer
            j = i = int(np.argmin(np.abs(h - 0.5 * (start_s + end_s))))
        return i, j


class UnitPaths:
    """The bank's sample paths of each limited quantity divided by its analytic std
    ((n, m) per limit name), kept for the newest correlation (one per engine derivation)."""

    def __init__(self, points=DEFAULT_POINTS):
        self.points = tuple(points)
        self._corr = None
        self._paths: dict[str, np.ndarray] = {}

    def of(self, correlation, name: str) -> np.ndarray:
        if correlation is not self._corr:
            self._corr, self._paths = correlation, {}
        got = self._paths.get(name)
        if got is None:
            paths, cov = correlation.paths, correlation.covariance
            m = paths.shape[2]
            mix = _mix(name, self.points)
            u = sum(c * paths[:, ch] for ch, c in mix.items())
            var = sum(a * b * np.diag(cov[ca * m:(ca + 1) * m, cb * m:(cb + 1) * m])
                      for ca, a in mix.items() for cb, b in mix.items())
            sd = np.sqrt(np.clip(var, 0.0, None))
            got = u * np.where(sd > 0, 1.0 / np.where(sd > 0, sd, 1.0), 0.0)
            self._paths[name] = got
        return got


class OddsSource:
    """The window probabilities of one trajectory, computed when asked for and only up to
    the horizon asked for (:meth:`over`)."""

    def __init__(self, traj: DeckTrajectory, correlation, limits, units: UnitPaths):
        self.traj, self.correlation, self.limits, self.units = traj, correlation, limits, units

    def over(self, until_s: float) -> WindowOdds | None:
        """:class:`WindowOdds` on the sub-grid horizons <= ``until_s``."""
        return window_odds(self.traj, self.correlation, self.limits, self.units, until_s)


def window_odds(traj: DeckTrajectory, correlation, limits, units: UnitPaths | None = None,
                until_s: float = math.inf) -> WindowOdds | None:
    """:class:`WindowOdds` of ``traj`` under ``limits`` on the correlation's sub-grid up to
    ``until_s``; None without a correlation (``units``: the deck points' unit paths)."""
    if correlation is None:
        return None
    idx = correlation.index
    if idx[-1] >= traj.horizons_s.size:
        return None
    units = units or UnitPaths()
    m = max(int(np.searchsorted(idx * correlation.dt, until_s + 1e-9)), 1)
    idx = idx[:m]
    n = correlation.paths.shape[0]
    inside = np.ones((n, m), dtype=bool)
    pointwise = np.ones(m)
    for lim in limits:
        unit = units.of(correlation, lim.name)[:, :m]
        std = traj.std_of(lim.name)[idx]
        v = traj.value(lim.name)[idx]
        with np.errstate(invalid="ignore"):
            x = unit * std
            x += v
            inside &= (x >= lim.lower) & (x <= lim.upper)
        pointwise = np.minimum(pointwise, _pointwise(v, std, lim))
    out = np.where(inside, m, np.arange(m)[None, :])
    next_out = np.minimum.accumulate(out[:, ::-1], axis=1)[:, ::-1]
    return WindowOdds(idx * correlation.dt, pointwise, next_out)


def _mix(name: str, points) -> dict[int, float]:
    """Channel -> coefficient of the limited quantity ``name`` (``<point>_z``: heave - x
    pitch; ``<point>_vz``: the same of the rates)."""
    if name in ("pitch", "heave"):
        return {_CHANNEL[name]: 1.0}
    point, _, kind = name.rpartition("_")
    x = next((p.x_m for p in points if p.name == point), None)
    if x is None or kind not in ("z", "vz"):
        raise ValueError(f"no window probability for the limit {name!r}")
    if kind == "z":
        return {_CHANNEL["heave"]: 1.0, _CHANNEL["pitch"]: -x}
    return {_CHANNEL["heave_rate"]: 1.0, _CHANNEL["pitch_rate"]: -x}


def _pointwise(v: np.ndarray, std: np.ndarray, lim) -> np.ndarray:
    """P(lower <= v + N(0, std^2) <= upper) per horizon (0 for a NaN value or std)."""
    from scipy.special import ndtr

    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(std > 0, std, np.nan)
        p = ndtr((lim.upper - v) / s) - ndtr((lim.lower - v) / s)
        exact = ((v >= lim.lower) & (v <= lim.upper)).astype(float)
    p = np.where(std == 0, exact, p)
    return np.where(np.isfinite(p), p, 0.0)
