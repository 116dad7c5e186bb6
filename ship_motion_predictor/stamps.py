"""Stamp outliers: samples stamped far from the stream must not become its time reference.

A stream's stamps are expected to follow the previous accepted stamp by the time that passed
on the receiver's clock (``now``, wall or sim time, when the caller has one), or, without a
clock, by the usual stamp step per sample received (held ones included).  A stamp more than
``near_s`` ahead of that or ``max_jump_s`` behind is held as an outlier and counted; it never
replaces the reference, so good stamps after a glitch pass at once.

The reference moves only on evidence that the stream's time itself moved:

* ``confirm`` held stamps in a row consistent with each other (increasing, spaced at most
  ``near_s``): forward by at most ``max_jump_s`` (a stream that resumes after an outage
  looks so) at once; farther forward or behind by more than ``max_jump_s`` once the run
  spans ``confirm_s`` of stamp time, or agrees with the receiver's clock (within ``near_s``
  of ``now``).  The held samples (at most ``held_max``, the newest) are released then.
  After a forward jump the old time line is kept for ``confirm_s`` of stamp time, and a
  stamp back on it returns the stream there at once (it was a glitch);
* the receiver's clock going back (``now`` earlier than at the reference, e.g. /clock reset
  under sim time) carries the expected stamp back with it: the stamps that follow it are the
  new reference.

A clock glitch of the sensor leaves the values right and only their stamps wrong: when a
stamp back on the time line (before any jump was accepted) follows a held run of n samples,
and its gap to the last accepted stamp holds exactly those n samples at the usual step
(``round(gap / step) == n + 1``, the step the mean over the last <= 50 accepted in a row,
else the median of the last 5 intervals), the held
items are *repaired*: re-stamped by ``restamp(item, stamp)`` at the last accepted stamp +
k gap / (n + 1), k = 1..n, in arrival order, and released before the good one (counted in
``repaired``).  A held run that does not fill its gap (samples lost, an inconsistent
outlier among them, more than ``held_max``) is dropped.  Without ``restamp`` nothing is
repaired.

``restarted`` tells the consumer after :meth:`admit` that the stream went back in time (a
backward jump, a clock reset, a return to the old line): what it keeps of the later time line
is void.  Pure and deterministic: the same sequence of (stamp, now) gives the same decisions.
"""

from __future__ import annotations

import math
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any


@dataclass
class StampGuard:
    max_jump_s: float = 10.0  #: farthest a stamp may be behind its expected value, s
    confirm: int = 5  #: consistent held stamps that make a jump real
    near_s: float | None = None  #: farthest a stamp may be ahead, s (None: ``max_jump_s``)
    confirm_s: float = 0.0  #: stamp time a held run must span to re-base the stream, s
    restamp: Callable[[Any, float], Any] | None = None  #: (item, stamp) -> re-stamped item
    held_max: int = 600  #: held samples kept for a release or a repair (the newest)
    outliers: int = 0  #: stamps held as outliers (released ones included)
    jumps: int = 0  #: accepted jumps of the stream's time
    resets: int = 0  #: receiver clock resets followed
    returns: int = 0  #: returns to the old time line after a jump (glitches ended)
    repaired: int = 0  #: held samples re-stamped into the gap they left
    restarted: bool = False  #: the last :meth:`admit` re-based the stream
    _ref: tuple[float, float | None] | None = None  #: (last accepted stamp, its clock time)
    _step: float = 0.0  #: usual stamp step (median of the last 5 accepted), s
    _steps: deque = field(default_factory=lambda: deque(maxlen=5))  #: last accepted steps
    _line: deque = field(default_factory=lambda: deque(maxlen=50))  #: accepted stamps in a row
    _since: int = 0  #: samples held since the last accepted one
    _run_t0: float = math.nan  #: first stamp of the held run
    _held: deque = field(default_factory=deque)  #: [(stamp, now, item)], the newest held_max
    _prev: list | None = None  #: the line before a forward jump: [stamp, now, since, jump at]

    def __post_init__(self):
        if self.near_s is None:
            self.near_s = self.max_jump_s
        if not (self.max_jump_s > 0 and self.confirm >= 1 and 0 < self.near_s
                and self.confirm_s >= 0 and self.held_max >= self.confirm):
            raise ValueError("max_jump_s, near_s must be > 0, confirm >= 1, confirm_s >= 0, "
                             "held_max >= confirm")
        self._held = deque(maxlen=self.held_max)

    def reset(self) -> None:
        self._ref = None
        self._prev = None
        self._since = 0
        self._held.clear()
        self._line.clear()

    def expected(self, now: float | None) -> float | None:
        """The stamp expected at clock time ``now`` (None before the first sample)."""
        if self._ref is None:
            return None
        t, t_now = self._ref
        if now is not None and t_now is not None:
            return t + (now - t_now)
        return t + self._since * self._step

    def admit(self, stamp: float, now: float | None = None, item: Any = None) -> list:
        """The items (``item``, default the stamp) to process now, in order: [item] when the
        stamp is plausible, [] while it is held as an outlier, the held items at a jump."""
        item = stamp if item is None else item
        self.restarted = False
        if not math.isfinite(stamp):
            return [item]  # the consumer counts it
        exp = self.expected(now)
        if exp is None:
            self._accept(stamp, now)
            return [item]
        prev = self._prev
        if prev is not None:
            prev[2] += 1
            if stamp - prev[3] > self.confirm_s:
                self._prev = prev = None  # the jump stood: the old line is gone
        if self._plausible(stamp - exp):
            t_ref, t_now = self._ref
            clock_back = now is not None and t_now is not None and now < t_now - self.near_s
            if stamp < t_ref and clock_back:
                self.resets += 1
                self.restarted = True
            out = self._repair(stamp) if stamp > t_ref else []
            if stamp >= t_ref or clock_back:  # a small step back is the consumer's business
                self._accept(stamp, now)
            self._since = 0
            self._held.clear()
            out.append(item)
            return out
        if prev is not None:
            t, t_now, since, _ = prev
            p_exp = t + (now - t_now if now is not None and t_now is not None
                         else since * self._step)
            if self._plausible(stamp - p_exp):  # back on the old line: the jump was a glitch
                self._prev = None
                self._ref = (stamp, now)
                self._line.clear()
                self._since = 0
                self._held.clear()
                self.returns += 1
                self.restarted = True
                return [item]
        return self._hold(stamp, now, item, stamp - exp)

    def _plausible(self, dev: float) -> bool:
        return -self.max_jump_s <= dev <= self.near_s

    def _accept(self, stamp: float, now: float | None) -> None:
        line = self._line
        if self._ref is not None and 0.0 < stamp - self._ref[0] <= self.near_s:
            interval = stamp - self._ref[0]
            if self._since or (self._step > 0.0 and interval > 1.5 * self._step):
                line.clear()  # samples held or lost between: not in a row
            self._steps.append(interval)
            steps = sorted(self._steps)
            m = len(steps) // 2
            self._step = steps[m] if len(steps) % 2 else (steps[m - 1] + steps[m]) / 2
        else:
            line.clear()
        line.append(stamp)
        self._ref = (stamp, now)

    def _mean_step(self) -> float:
        """The stream's step for a repair: the mean over the last accepted stamps in a row
        (up to 50: jitter of single stamps averages out), else the usual one."""
        line = self._line
        return (line[-1] - line[0]) / (len(line) - 1) if len(line) > 5 else self._step

    def _repair(self, stamp: float) -> list:
        """The held items re-stamped into the gap up to ``stamp`` if they fill it exactly
        (one consistent run, every sample since the last accepted one), else none."""
        held, n = self._held, len(self._held)
        step = self._mean_step()
        if self.restamp is None or n == 0 or n != self._since or step <= 0.0:
            return []
        gap = stamp - self._ref[0]
        if round(gap / step) != n + 1:
            return []  # samples lost, or more held than the gap holds
        self.repaired += n
        t0, step = self._ref[0], gap / (n + 1)
        return [self.restamp(h[2], t0 + k * step) for k, h in enumerate(held, 1)]

    def _hold(self, stamp: float, now: float | None, item: Any, dev: float) -> list:
        self.outliers += 1
        self._since += 1
        held = self._held
        if held and not 0.0 < stamp - held[-1][0] <= self.near_s:
            held.clear()  # not consistent with the previous outliers: start over
        if not held:
            self._run_t0 = stamp
        held.append((stamp, now, item))
        back = dev < 0
        on_clock = now is not None and abs(stamp - now) <= self.near_s
        far = back or dev > self.max_jump_s  # no outage resuming: a glitch it may be
        span = self.confirm_s if far and not on_clock else 0.0
        if len(held) < self.confirm or stamp - self._run_t0 < span:
            return []
        self.jumps += 1
        self.restarted = back
        if not back:  # keep the old line a while: a stamp back on it ends a glitch
            t, t_now = self._ref
            self._prev = [t, t_now, self._since, stamp]
        self._ref = (held[-1][0], held[-1][1])
        self._line.clear()
        self._since = 0
        out = [h[2] for h in held]
        held.clear()
        return out
