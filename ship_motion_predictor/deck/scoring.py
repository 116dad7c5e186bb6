"""Offline scoring of landing-window calls against the actual deck motion (``evaluate --windows``).

* A **go call** is a call in state green at instant t; it is a **false go** when the actual
  motion leaves the limits (no margin) anywhere in [t, t + min_window_s].  False-go rate =
  false gos / scored go calls (calls whose [t, t + min_window_s] the record covers).
* A **quiet period** is a maximal interval [a, b] of actual motion within the limits with
  b - a >= min_window_s.  It is **announced** by a call at t_c <= b when the call's window
  [s, s + min_window_s] (s = t_c + time_to_window_s) lies inside [a, b] (to one grid step:
  the period's ends are samples, the call's are interpolated): acting on it would have been
  safe.  Its lead = a - t_c for the earliest such call; availability = share of
  quiet periods with lead >= ``lead_s`` (Kaplan: 5 s for the aircraft to act).  A period
  starting less than ``lead_s`` after the first call (or the record's start) could not be
  announced that early by anyone: it is left out (``censored_periods``).
* **Notice** (a secondary figure, not the goal's availability): a quiet period is
  **noticed** >= ``lead_s`` ahead when some call announced a window [s, s + min_window_s]
  inside it with s - t_c >= ``lead_s``: the window used was known that long before it
  began, though the period may have begun earlier (a long quiet period entered unannounced
  and a window in it announced later).  Notice share = noticed / quiet periods (the same,
  uncensored periods as the availability); it is >= the availability.
* **Baseline** (no prediction): go whenever the actual motion now is within the limits; it
  never announces ahead (lead 0 at best).
* Utilisation = share of the safe instants (actual motion within the limits for the next
  min_window_s) that got a go call.
* An **announcement** is a call of a window ahead (time_to_window_s > 0, length >=
  min_window_s); it is **false** when the actual motion is not within the limits over
  [s, s + min_window_s] (to one grid step).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from .landing_window import GREEN, RED, LandingWindow, Limit


@dataclass(frozen=True)
class MotionSeries:
    """Actual deck motion on a uniform time grid: joint name -> values (SI)."""

    t_s: np.ndarray
    values: dict

    def within(self, limits) -> np.ndarray:
        """True where every limited joint is within its limit (NaN = not within)."""
        ok = np.ones(np.shape(self.t_s), dtype=bool)
        for lim in limits:
            v = np.asarray(self.values[lim.name], dtype=float)
            with np.errstate(invalid="ignore"):
                ok &= (v >= lim.lower) & (v <= lim.upper)
        return ok


@dataclass(frozen=True)
class Calls:
    """A sequence of landing-window calls: data instant, state, time to window, its length."""

    t_s: np.ndarray
    state: np.ndarray  #: of str
    time_to_window_s: np.ndarray
    window_length_s: np.ndarray

    @classmethod
    def from_windows(cls, windows: list[LandingWindow]) -> Calls:
        return cls(np.array([w.stamp_s for w in windows], float),
                   np.array([w.state for w in windows], dtype=object),
                   np.array([w.time_to_window_s for w in windows], float),
                   np.array([w.window_length_s for w in windows], float))


@dataclass(frozen=True)
class WindowScore:
    go_calls: int  #: scored go calls
    false_gos: int
    false_go_rate: float
    utilisation: float  #: go calls among safe instants / safe instants
    quiet_periods: int
    announced: int  #: quiet periods announced >= lead_s ahead
    availability: float  #: announced / quiet_periods
    median_lead_s: float  #: over the quiet periods announced at all
    unscored_calls: int  #: go calls too near the end of the record
    censored_periods: int = 0  #: quiet periods starting < lead_s after the first call
    noticed: int = 0  #: quiet periods holding a window announced >= lead_s before it starts
    notice_share: float = math.nan  #: noticed / quiet_periods


def _tolerance(t: np.ndarray) -> float:
    """Time rounding allowance: 1e-3 grid step (epoch stamps carry ~2e-7 s of rounding)."""
    return 1e-3 * float(np.median(np.diff(t))) if t.size > 1 else 1e-9


def quiet_periods(t, within, min_window_s: float) -> list[tuple[float, float]]:
    """Maximal runs of ``within`` samples spanning >= min_window_s (first to last sample)."""
    t = np.asarray(t, dtype=float)
    w = np.asarray(within, dtype=bool)
    edges = np.flatnonzero(np.diff(np.concatenate(([0], w.astype(int), [0]))))
    tol = _tolerance(t)
    out = []
    for i, j in zip(edges[0::2], edges[1::2] - 1):
        if t[j] - t[i] >= min_window_s - tol:
            out.append((float(t[i]), float(t[j])))
    return out


def safe_instants(t, within, min_window_s: float) -> tuple[np.ndarray, np.ndarray]:
    """(safe, covered) per sample: within the limits over [t_i, t_i + min_window_s], and
    whether the record reaches t_i + min_window_s."""
    t = np.asarray(t, dtype=float)
    bad = np.concatenate(([0], np.cumsum(~np.asarray(within, dtype=bool))))
    tol = _tolerance(t)
    end = np.searchsorted(t, t + min_window_s + tol, side="right")
    covered = t + min_window_s <= t[-1] + tol if t.size else np.zeros(0, bool)
    return (bad[end] - bad[np.arange(t.size)]) == 0, covered


def score(actual: MotionSeries, calls: Calls, limits: tuple[Limit, ...],
          min_window_s: float, lead_s: float = 5.0) -> WindowScore:
    """Score ``calls`` (at instants on or between the grid of ``actual``) as described above."""
    t = np.asarray(actual.t_s, dtype=float)
    within = actual.within(limits)
    safe, covered = safe_instants(t, within, min_window_s)
    step = float(np.median(np.diff(t))) if t.size > 1 else 1.0
    idx = np.clip(np.searchsorted(t, calls.t_s - 0.5 * step), 0, max(t.size - 1, 0))
    on_grid = np.abs(t[idx] - calls.t_s) <= 0.5 * step if t.size else np.zeros(0, bool)
    go = np.asarray(calls.state == GREEN, dtype=bool) & on_grid
    scored = go & covered[idx]
    n_go = int(scored.sum())
    false = int((scored & ~safe[idx]).sum())
    n_safe = int((safe & covered).sum())
    used = np.zeros(t.size, dtype=bool)
    used[idx[scored]] = True
    periods = quiet_periods(t, within, min_window_s)
    first = max(float(t[0]) if t.size else -math.inf,
                float(calls.t_s.min()) if calls.t_s.size else -math.inf)
    n_all = len(periods)
    periods = [p for p in periods if p[0] >= first + lead_s - 0.5 * step]
    leads = _leads(periods, calls, min_window_s, step * (1 + 1e-6))
    announced = [x for x in leads if x is not None]
    early = int(sum(x >= lead_s - 1e-9 for x in announced))
    noticed = _noticed(periods, calls, min_window_s, lead_s, step * (1 + 1e-6))
    return WindowScore(
        go_calls=n_go, false_gos=false, false_go_rate=false / n_go if n_go else math.nan,
        utilisation=float((used & safe & covered).sum()) / n_safe if n_safe else math.nan,
        quiet_periods=len(periods), announced=early,
        availability=early / len(periods) if periods else math.nan,
        median_lead_s=float(np.median(announced)) if announced else math.nan,
        unscored_calls=int((go & ~covered[idx]).sum()), censored_periods=n_all - len(periods),
        noticed=noticed, notice_share=noticed / len(periods) if periods else math.nan)


def _noticed(periods, calls: Calls, min_window_s: float, lead_s: float, tol: float) -> int:
    """Quiet periods holding a window [s, s + min_window_s] some call announced with
    s - t_c >= lead_s."""
    s = calls.t_s + calls.time_to_window_s
    ok = (np.isfinite(s) & (calls.window_length_s >= min_window_s - 1e-9)
          & (calls.time_to_window_s >= lead_s - 1e-9))
    s = s[ok]
    return int(sum(bool(np.any((s >= a - tol) & (s + min_window_s <= b + tol)))
                   for a, b in periods))


def _leads(periods, calls: Calls, min_window_s: float, tol: float) -> list:
    """Per quiet period, a - t_c of the earliest call announcing a window inside it, or None."""
    lead: list = [None] * len(periods)
    if not periods:
        return lead
    starts = np.array([a for a, _ in periods])
    s = calls.t_s + calls.time_to_window_s
    ok = np.isfinite(s) & (calls.window_length_s >= min_window_s - 1e-9)
    for t_c, s_c in zip(calls.t_s[ok], s[ok]):
        k = int(np.searchsorted(starts, s_c + tol, side="right")) - 1
        if k < 0:
            continue
        a, b = periods[k]
        if s_c >= a - tol and s_c + min_window_s <= b + tol and t_c <= b:
            x = a - t_c
            lead[k] = x if lead[k] is None else max(lead[k], x)
    return lead


def baseline_calls(actual: MotionSeries, limits: tuple[Limit, ...],
                   min_window_s: float) -> Calls:
    """The LSO without prediction: green (a window of min_window_s from now, assumed) when the
    actual motion now is within the limits, red otherwise."""
    w = actual.within(limits)
    return Calls(np.asarray(actual.t_s, float), np.where(w, GREEN, RED).astype(object),
                 np.where(w, 0.0, math.nan), np.where(w, float(min_window_s), math.nan))


def announcements(actual: MotionSeries, calls: Calls, limits: tuple[Limit, ...],
                  min_window_s: float) -> tuple[int, int]:
    """(scored announcements, false ones) of ``calls`` (see the module docstring)."""
    t = np.asarray(actual.t_s, dtype=float)
    if t.size < 2:
        return 0, 0
    safe, covered = safe_instants(t, actual.within(limits), min_window_s)
    step = float(np.median(np.diff(t)))
    s = calls.t_s + calls.time_to_window_s
    ahead = (np.isfinite(s) & (calls.time_to_window_s > 0)
             & (calls.window_length_s >= min_window_s - 1e-9))
    i = np.clip(np.searchsorted(t, s[ahead] - 0.5 * step), 0, t.size - 2)
    ok = covered[i + 1] & (s[ahead] >= t[0] - 0.5 * step)
    good = safe[i] | safe[i + 1]
    return int(ok.sum()), int((ok & ~good).sum())
