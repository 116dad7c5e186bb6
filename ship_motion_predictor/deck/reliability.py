"""How reliable the stated window probabilities are (pure; ``evaluate --windows``).

Every call that announces a window (green from now, or ahead) with a probability p states
that the actual motion stays within the limits over the whole window [s, s + L]; the window
**held** when every actual sample in it is within the limits.  Over a record: the calls
grouped by stated probability (deciles), each group's mean p beside its observed frequency;
the Brier score (mean (p - held)^2) and its skill against the climatological forecast (the
observed frequency of all scored calls): BSS = 1 - BS / (f (1 - f)).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .scoring import MotionSeries, _tolerance

BINS = np.round(np.linspace(0.0, 1.0, 11), 12)  #: the deciles of stated probability


@dataclass(frozen=True)
class Reliability:
    calls: int  #: scored calls with a stated probability
    held: int  #: of which the window held
    brier: float
    climatology: float  #: observed frequency of held windows
    skill: float  #: Brier skill score against the climatology
    bins: tuple  #: (lower, upper, calls, mean stated p, observed frequency) per decile

    def as_dict(self) -> dict:
        return {"calls": self.calls, "held": self.held, "brier": self.brier,
                "climatology": self.climatology, "brier_skill": self.skill,
                "deciles": [dict(zip(("lower", "upper", "calls", "stated", "observed"), b))
                            for b in self.bins]}


def window_held(actual: MotionSeries, limits, start_s: np.ndarray,
                end_s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(held, covered) per window: every actual sample in [start, end] within ``limits``;
    covered where the record spans the window."""
    t = np.asarray(actual.t_s, float)
    bad = np.concatenate(([0], np.cumsum(~actual.within(limits))))
    tol = _tolerance(t)
    i = np.searchsorted(t, start_s - tol, side="left")
    j = np.searchsorted(t, end_s + tol, side="right")
    covered = (start_s >= t[0] - tol) & (end_s <= t[-1] + tol) if t.size else start_s < 0
    return (bad[j] - bad[i]) == 0, covered


def reliability(actual: MotionSeries, t_s, probability, time_to_window_s, window_length_s,
                limits) -> Reliability:
    """:class:`Reliability` of the calls at data instants ``t_s`` (arrays, one per call)."""
    p = np.asarray(probability, float)
    start = np.asarray(t_s, float) + np.asarray(time_to_window_s, float)
    end = start + np.asarray(window_length_s, float)
    use = np.isfinite(p) & np.isfinite(start) & np.isfinite(end)
    held, covered = window_held(actual, limits, start[use], end[use])
    p, y = p[use][covered], held[covered].astype(float)
    if p.size == 0:
        return Reliability(0, 0, math.nan, math.nan, math.nan, ())
    brier = float(np.mean((p - y) ** 2))
    f = float(np.mean(y))
    clim = f * (1.0 - f)
    skill = 1.0 - brier / clim if clim > 0 else math.nan
    which = np.clip(np.digitize(p, BINS[1:-1]), 0, BINS.size - 2)
    bins = []
    for b in range(BINS.size - 1):
        sel = which == b
        if sel.any():
            bins.append((float(BINS[b]), float(BINS[b + 1]), int(sel.sum()),
                         float(np.mean(p[sel])), float(np.mean(y[sel]))))
    return Reliability(int(p.size), int(y.sum()), brier, f, skill, tuple(bins))
