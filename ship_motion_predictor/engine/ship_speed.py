"""The ship's measured speed (/ship/velocity) -> when and to what speed the kernel is rebuilt.

Each sample (stamp s, forward speed m/s, the receiver's clock s) is held to the predictor's
speed range (a finite V in [low, high]) and its stamp to the stream's
(:class:`~..stamps.StampGuard` with the engine's thresholds, strictly increasing).  A rebuild
is due when every accepted speed for ``settle_s`` (receiver clock) lay more than ``threshold``
from the kernel's speed on the same side - a hysteresis: a flapping speed never rebuilds - and
at most once per ``min_interval_s``; it is for the mean speed of that run.  A carrier changes
speed over minutes (~0.1 m/s^2), so 2 s of settling and one rebuild per 10 s cost nothing,
while each rebuild costs ~1 s of a core and its kernel's memory.
"""

from __future__ import annotations

import math

from .config import StreamingConfig
from .input_gate import stream_stamp_guard

SETTLE_S = 2.0  #: a speed change must hold this long (every sample) before it rebuilds, s
MIN_INTERVAL_S = 10.0  #: at most one rebuild per this, s


class ShipSpeedInput:
    """Measured ship speed for the kernel: :meth:`accept` each sample, :meth:`due` after."""

    def __init__(self, low_m_s: float, high_m_s: float, threshold_m_s: float,
                 config: StreamingConfig | None = None, settle_s: float = SETTLE_S,
                 min_interval_s: float = MIN_INTERVAL_S):
        c = config or StreamingConfig()
        self.low, self.high = float(low_m_s), float(high_m_s)
        self.threshold = float(threshold_m_s)
        self.settle_s, self.min_interval_s = settle_s, min_interval_s
        self.stamps = stream_stamp_guard(c)
        self.speed: float | None = None  #: the last accepted speed, m/s
        self.rejected = 0
        self._last_stamp = -math.inf
        self._last_request = -math.inf
        self._run: tuple[int, float, float, int, float] | None = None  # side, t0, sum, n, ref

    def accept(self, stamp_s: float, speed_m_s: float, now_s: float) -> str | None:
        """Take one sample; None if accepted, else why not (one line)."""
        v, t = float(speed_m_s), float(stamp_s)
        if not (math.isfinite(v) and self.low <= v <= self.high):
            why = (f"/ship/velocity linear.x = {v:g} m/s ignored (need a finite speed in "
                   f"[{self.low:g}, {self.high:g}] m/s)")
        elif not math.isfinite(t) or not self.stamps.admit(t, now_s) or t <= self._last_stamp:
            why = f"/ship/velocity stamp {t:.3f} s ignored (far from or behind the stream's)"
        else:
            self._last_stamp = t
            self.speed = v
            self._extend(v, now_s)
            return None
        self.rejected += 1
        return why

    def _extend(self, v: float, now_s: float) -> None:
        ref = self._run[4] if self._run is not None else None
        if ref is None:
            return
        d = v - ref
        side = (d > self.threshold) - (d < -self.threshold)
        run = self._run
        if side == 0:
            self._run = (0, now_s, 0.0, 0, ref)
        elif run[0] != side:
            self._run = (side, now_s, v, 1, ref)
        else:
            self._run = (side, run[1], run[2] + v, run[3] + 1, ref)

    def due(self, kernel_speed_m_s: float, now_s: float) -> float | None:
        """The speed to rebuild the kernel for now (None: no rebuild)."""
        if self._run is None or self._run[4] != kernel_speed_m_s:
            self._run = (0, now_s, 0.0, 0, kernel_speed_m_s)  # a new kernel speed: start over
            if self.speed is not None:
                self._extend(self.speed, now_s)
            return None
        side, t0, total, n, _ = self._run
        if side == 0 or now_s - t0 < self.settle_s or \
                now_s - self._last_request < self.min_interval_s:
            return None
        self._last_request = now_s
        return total / n
