"""Input hygiene and resampling: raw probe samples (s, m) in, uniform grid samples out.

Rejected: non-finite stamps or values, backwards or repeated stamps, |eta| or |d eta/dt|
beyond the limits, and samples the robust test (:class:`RobustSpikeTest`, median/MAD) calls
spikes.  Short gaps are bridged by linear interpolation, long ones restart the stream.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..stamps import StampGuard
from .config import StreamingConfig

_NOTHING: list = []  # returned for a rejected sample (never modified)


def snap_to_grid(t_s: float, dt: float, tolerance_steps: float = 1e-4) -> float:
    """A stamp within ``tolerance_steps`` grid steps of the grid instant k dt becomes k dt.

    Epoch stamps (~1.8e9 s) carry ~2.4e-7 s of float rounding, more than the grid tolerance
    (1e-6 dt), so an on-grid sample could look a hair early and its prediction would wait for
    the next sample.
    """
    k = round(t_s / dt)
    grid = k * dt
    return grid if abs(t_s - grid) <= tolerance_steps * dt else t_s


@dataclass
class SpikeReference:
    """Robust level and scale of the recent clean grid record."""

    median_m: float
    scale_m: float  #: robust std = 1.4826 MAD (floored), m


def spike_reference(data: np.ndarray, min_scale_m: float) -> SpikeReference:
    """Median and robust std (1.4826 MAD) of clean grid data, m (pure)."""
    data = data[::max(1, data.size // 600)]  # <= ~1200 values: the median/MAD stay robust
    med = float(np.median(data))
    mad = float(np.median(np.abs(data - med)))
    return SpikeReference(med, max(1.4826 * mad, min_scale_m))


class RobustSpikeTest:
    """Rejects a sample farther than ``spike_mad_factor`` robust stds from the reference.

    The reference is refreshed in the background (:meth:`next_grid_sample`,
    :meth:`refresh_started`, :meth:`refresh_done`); a run of rejections longer than
    ``spike_reset_s`` drops it (a lasting change of level is then accepted) and makes
    refreshes in flight obsolete (``epoch``).  It is kept across long gaps: the sea does not
    change in a gap.
    """

    def __init__(self, config: StreamingConfig, capacity: int, counters: dict):
        c = config
        dt = c.grid_dt_s
        self.factor = c.spike_mad_factor
        self.reset_s = c.spike_reset_s
        self.every = max(1, int(round(c.spike_refresh_s / dt)))
        self.window = min(capacity, max(1, int(round(c.spike_window_s / dt))))
        self.min_samples = min(self.window, max(1, int(round(c.spike_min_s / dt))))
        self.counters = counters
        self.reference: SpikeReference | None = None
        self.epoch = 0  #: +1 when the reference is dropped
        self.pending = False  #: a refresh is in flight
        self.since = 0  #: grid samples since the last refresh started
        self.clean = 0  #: grid samples since the reference was last dropped
        self._run_t0: float | None = None

    def rejects(self, t: float, v: float) -> bool:
        """Test one sample against the reference (counts ``spike`` / ``spike_resets``)."""
        ref = self.reference
        if ref is None:
            return False
        if abs(v - ref.median_m) > self.factor * ref.scale_m:
            if self._run_t0 is None:
                self._run_t0 = t
            if t - self._run_t0 <= self.reset_s:
                self.counters["spike"] += 1
                return True
            self.counters["spike_resets"] += 1  # a lasting change, not a spike: rebuild
            self.reference = None
            self.clean = 0
            self.epoch += 1  # a reference being computed is obsolete too
        self._run_t0 = None
        return False

    def next_grid_sample(self, filled: int) -> int:
        """One more clean grid sample (``filled`` buffered); returns the samples a refresh
        due now takes (0: none due)."""
        self.clean += 1
        self.since += 1
        if not (self.factor > 0 and not self.pending
                and min(filled, self.clean) >= self.min_samples
                and (self.since >= self.every or self.reference is None)):
            return 0
        return min(self.window, self.clean, filled)

    def refresh_started(self) -> None:
        self.since = 0
        self.pending = True

    def refresh_done(self, reference: SpikeReference, epoch: int) -> None:
        self.pending = False
        if epoch == self.epoch:
            self.reference = reference


class InputGate:
    """Raw samples -> grid samples (tk, eta), with the hygiene counters.

    ``on_restart`` is called when a gap longer than ``max_gap_s`` restarts the stream (before
    the first grid sample of the new stream is returned).
    """

    def __init__(self, config: StreamingConfig, capacity: int, counters: dict,
                 on_restart: Callable[[], None]):
        self.config = config
        self.dt = config.grid_dt_s
        self.snap_steps = config.stamp_snap_steps
        self.counters = counters
        self.spike = RobustSpikeTest(config, capacity, counters)
        self._on_restart = on_restart
        self.reset()

    def reset(self) -> None:
        self.last_t: float | None = None
        self.last_v = 0.0
        self.next_k: int | None = None
        self.interval: float | None = None  #: usual input interval (median of last 5), s
        self._recent = deque(maxlen=5)
        self._rate_ref: float | None = None

    def accept(self, stamp_s: float, eta_m: float) -> list[tuple[float, float]]:
        """One stamped probe sample (s, m) -> the grid samples (tk, eta) it completes."""
        cnt = self.counters
        cnt["received"] += 1
        t = float(stamp_s)
        v = float(eta_m)
        if not math.isfinite(t):
            cnt["bad_stamp"] += 1
            return _NOTHING
        if self.snap_steps:
            t = snap_to_grid(t, self.dt, self.snap_steps)
        if math.isnan(v):
            cnt["nan"] += 1
            return _NOTHING
        if math.isinf(v):
            cnt["inf"] += 1
            return _NOTHING
        if self.last_t is not None:
            if t < self.last_t:
                cnt["backwards"] += 1
                return _NOTHING
            if t == self.last_t:
                cnt["repeated"] += 1
                return _NOTHING
        c = self.config
        if abs(v) > c.eta_limit_m:
            cnt["out_of_range"] += 1
            return _NOTHING
        if self.spike.rejects(t, v):
            return _NOTHING
        if self.last_t is None:
            return self._start(t, v)
        gap = t - self.last_t
        if gap > c.max_gap_s:
            cnt["long_gaps"] += 1
            self.reset()
            self._on_restart()
            return self._start(t, v)
        if abs(v - self.last_v) > c.rate_limit_m_s * gap:
            cnt["spike_rate"] += 1
            return _NOTHING
        cnt["accepted"] += 1
        bridged = self.interval is not None and gap > c.gap_factor * max(self.interval,
                                                                         0.5 * self.dt)
        if bridged:
            cnt["gaps_bridged"] += 1
        self._track_rate(gap)
        out = []
        t0, v0 = self.last_t, self.last_v
        dt = self.dt
        tol = 1e-6 * dt
        while self.next_k * dt <= t + tol:
            tk = self.next_k * dt
            if bridged and tk < t - tol:
                cnt["samples_bridged"] += 1
            out.append((tk, v0 + (v - v0) * ((tk - t0) / gap)))
            self.next_k += 1
        self.last_t, self.last_v = t, v
        return out

    def _start(self, t: float, v: float) -> list[tuple[float, float]]:
        self.counters["accepted"] += 1
        self.last_t, self.last_v = t, v
        self.next_k = int(math.ceil(t / self.dt - 1e-6))
        if abs(self.next_k * self.dt - t) <= 1e-6 * self.dt:
            out = [(self.next_k * self.dt, v)]
            self.next_k += 1
            return out
        return _NOTHING

    def _track_rate(self, interval: float) -> None:
        """Usual input interval = median of the last 5; a >20 % move is a rate change."""
        self._recent.append(interval)
        s = sorted(self._recent)  # the median as np.median gives it, without its ~15 us
        m = len(s) // 2
        self.interval = s[m] if len(s) % 2 else (s[m - 1] + s[m]) / 2
        if self._rate_ref is None:
            self._rate_ref = self.interval
        elif abs(self.interval - self._rate_ref) > 0.2 * self._rate_ref:
            self.counters["rate_changes"] += 1
            self._rate_ref = self.interval


def stream_stamp_guard(c: StreamingConfig, restamp=None) -> StampGuard:
    """The engine's guard of one input stream's stamps: ahead by more than ``max_gap_s`` (it
    would restart the stream) or behind by more than ``stamp_outlier_s`` is held; a held run
    re-bases the stream once it spans ``stamp_confirm_s``.  ``restamp``: see
    :class:`~..stamps.StampGuard` (held samples that fill their gap are repaired)."""
    return StampGuard(c.stamp_outlier_s, near_s=min(c.max_gap_s, c.stamp_outlier_s),
                      confirm_s=c.stamp_confirm_s, restamp=restamp, held_max=STAMP_HELD_MAX)


STAMP_HELD_MAX = 600  #: held samples kept per stream for a repair or a release (60 s at 10 Hz)


def _restamped(item: tuple, stamp_s: float) -> tuple:
    return (stamp_s, item[1])


class CountedStamps:
    """A :class:`~..stamps.StampGuard` of one stream (the engine's thresholds: ahead by more
    than ``max_gap_s`` or behind by more than ``stamp_outlier_s`` is held; a run re-bases the
    stream after ``stamp_confirm_s``) whose held outliers (``outlier_name``), held samples
    repaired into the gap they left (``repaired_name``), confirmed jumps (``stamp_jumps``) and
    re-basings (``stamp_restarts``) are counted."""

    def __init__(self, config: StreamingConfig, counters: dict, outlier_name: str,
                 repaired_name: str):
        self.guard = stream_stamp_guard(config, _restamped)
        self.counters = counters
        self.outlier_name = outlier_name
        self.repaired_name = repaired_name

    @property
    def restarted(self) -> bool:
        """The last :meth:`admit` re-based the stream (its old time line is void)."""
        return self.guard.restarted

    def admit(self, stamp_s: float, value: float, now_s: float | None = None) -> list:
        """The (stamp, value) samples released, in stamp order: none (an outlier held), this
        one, the held ones re-stamped into their gap and this one (a repair), or the held
        ones at a confirmed jump.  ``now_s``: the receiver's clock (None offline)."""
        guard = self.guard
        repaired = guard.repaired
        held = guard.admit(float(stamp_s), now_s, item=(stamp_s, value))
        if guard.repaired != repaired:
            self.counters[self.repaired_name] += guard.repaired - repaired
        elif len(held) != 1:
            self.counters["stamp_jumps" if held else self.outlier_name] += 1
        if guard.restarted:
            self.counters["stamp_restarts"] += 1
        return held


class PitchGate:
    """Measured pitch plausibility (rad): finite (a NaN also marks an orientation that is no
    unit quaternion, :func:`~..physics.rotations.pitch_from_quaternion`), within
    ``pitch_limit_rad``, and changing at most ``pitch_rate_limit_rad_s`` against the last
    accepted sample of the last ``max_gap_s``.  Rejections are counted by reason
    (``pitch_nan``, ``pitch_out_of_range``, ``pitch_rate``) and in ``pitch_rejected``."""

    def __init__(self, config: StreamingConfig, counters: dict):
        self.limit = config.pitch_limit_rad
        self.rate_limit = config.pitch_rate_limit_rad_s
        self.max_gap_s = config.max_gap_s
        self.counters = counters
        self.last: tuple[float, float] | None = None  #: (stamp, pitch) last accepted

    def reason(self, stamp_s: float, pitch_rad: float) -> str | None:
        """None if the sample is plausible, else the counter it was counted in."""
        y = float(pitch_rad)
        why = None
        if not math.isfinite(y):
            why = "pitch_nan"
        elif abs(y) > self.limit:
            why = "pitch_out_of_range"
        elif self.last is not None and 0.0 < stamp_s - self.last[0] <= self.max_gap_s and \
                abs(y - self.last[1]) > self.rate_limit * (stamp_s - self.last[0]):
            why = "pitch_rate"
        if why is None:
            if math.isfinite(stamp_s) and (self.last is None or stamp_s > self.last[0]):
                self.last = (float(stamp_s), y)
            return None
        self.counters["pitch_received"] += 1
        self.counters["pitch_rejected"] += 1
        self.counters[why] += 1
        return why
