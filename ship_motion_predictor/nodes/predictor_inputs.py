"""What the predictor node knows of its inputs' health: per stream the arrival and the last
ACCEPTED sample (monotonic wall clock), and the current error of each source.

Freshness is judged by accepted input only: a stream of rejected samples (NaN, out of range,
frozen or far stamps) is an outage like silence, reported as such with the rejection counts.
"""

from __future__ import annotations

import math

#: engine counters that reject a /wave_height sample (or hold it: far stamps)
WAVE_REJECTIONS = ("nan", "inf", "bad_stamp", "out_of_range", "spike_rate", "spike",
                   "backwards", "repeated", "stamp_outliers")
#: the same for /ship/imu pitch
PITCH_REJECTIONS = ("pitch_nan", "pitch_out_of_range", "pitch_rate", "pitch_stamp_outliers",
                    "pitch_rejected")


class StreamHealth:
    """Arrivals and acceptances of one input topic."""

    def __init__(self, topic: str, rejections: tuple[str, ...], accepted_key: str | None = None):
        self.topic = topic
        self.rejections = rejections
        self.accepted_key = accepted_key  #: the counter of accepted samples (None: no rejection)
        self.last_received: float | None = None
        self.last_accepted: float | None = None
        self._since: dict[str, int] = {}  #: rejection counts since the last accepted sample
        self._mark: dict[str, int] = {}

    def before(self, counters: dict) -> None:
        """Called before the engine takes a sample."""
        self._mark = {k: counters[k] for k in self.rejections}
        if self.accepted_key is not None:
            self._mark[self.accepted_key] = counters[self.accepted_key]

    def after(self, counters: dict, now: float) -> bool:
        """Called after; True if the engine took the sample."""
        self.last_received = now
        new = {k: counters[k] - self._mark[k] for k in self.rejections}
        key = self.accepted_key
        accepted = counters[key] > self._mark[key] if key is not None else not any(new.values())
        if accepted:
            self.last_accepted = now
            self._since.clear()
            return True
        for k, d in new.items():
            if d:
                self._since[k] = self._since.get(k, 0) + d
        return False

    def age(self, now: float) -> float:
        """Seconds since the last accepted sample (inf: none yet)."""
        return math.inf if self.last_accepted is None else now - self.last_accepted

    def outage(self, now: float, after_s: float, optional: bool = False) -> str | None:
        """One line if no sample was accepted for ``after_s`` (None: fresh); ``optional``: an
        input whose silence is no fault (only rejected samples are)."""
        age = self.age(now)
        if age <= after_s:
            return None
        if self.last_received is None or now - self.last_received > after_s:
            return None if optional else f"no {self.topic} input"
        why = ", ".join(f"{k} {n}" for k, n in sorted(self._since.items())) or "held"
        since = "ever" if math.isinf(age) else f"{age:.1f} s"
        return f"{self.topic} arriving but none accepted for {since} ({why})"


class SourceErrors(dict):
    """The current error (one line) of each source (velocity, rebuild, imu, wave); a source's
    error is cleared when that source is good again."""

    def set(self, source: str, text: str | None) -> None:
        if text:
            self[source] = text
        else:
            self.pop(source, None)

    def text(self) -> str:
        return "; ".join(f"{k}: {v}" for k, v in sorted(self.items()))


class ClockWatch:
    """Tells when the node's clock went back by more than ``tolerance_s`` (a /clock reset under
    use_sim_time: a documented reset of the input streams)."""

    def __init__(self, tolerance_s: float = 1.0):
        self.tolerance_s = tolerance_s
        self.last = -math.inf

    def went_back(self, now_s: float) -> bool:
        back = now_s < self.last - self.tolerance_s
        self.last = now_s
        return back
