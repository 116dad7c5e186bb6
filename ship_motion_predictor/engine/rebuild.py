"""Replacing a running engine without losing a sample (pure Python threads, no rclpy).

:class:`RawInputLog` keeps the recent raw input; :class:`EngineRebuilder` builds the new
engine in a worker thread and warms it by :func:`~.replay.replay` of that log; the data
path then calls :meth:`EngineRebuilder.install`, which feeds the samples that came since
and hands the new engine over.
"""

from __future__ import annotations

import math
import threading
import time
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

from .engine import StreamingPredictor
from .replay import RawHistory, replay
from .setup import EngineSetup, TransferFunctionCache, make_engine

MAX_LOGGED = 200_000  #: samples per stream the log holds at most
WARM_MARGIN_S = 2.0  #: replayed beyond the new engine's memory
KEEP_MARGIN_S = 5.0  #: logged beyond the running engine's memory


@dataclass(frozen=True)
class LogMark:
    """The newest samples a snapshot holds (arrival indices)."""

    wave: int
    pitch: int | None  #: None: the pitch was not taken
    speed: int = -1
    yaw: int = -1
    heave: int | None = -1  #: None: the heave was not taken (it goes with the pitch)
    scan: int = -1


class _Stream:
    """One logged input: (arrival index, stamp, value), the last ``keep_s`` of stamps."""

    def __init__(self):
        self.log: deque = deque()
        self.n = 0

    def add(self, t: float, value: float, keep_s: float) -> None:
        log = self.log
        log.append((self.n, t, value))
        self.n += 1
        while len(log) > MAX_LOGGED or (math.isfinite(t) and log[0][1] < t - keep_s):
            log.popleft()

    def after(self, stamp_s: float) -> list:
        return [(t, v) for _, t, v in self.log if t >= stamp_s]

    def since(self, index: int | None) -> list:
        return [] if index is None else [(t, v) for i, t, v in self.log if i > index]


class RawInputLog:
    """Thread-safe log of the raw input of the last ``keep_s`` (arrival order): wave, pitch,
    the ship's speed and yaw, the measured heave ((z, error variance) values), and the radar
    scans of the last ``scan_keep_s`` (by the newest wave stamp at their arrival)."""

    def __init__(self, keep_s: float = 300.0):
        self.keep_s = keep_s
        self.scan_keep_s = 0.0
        self._lock = threading.Lock()
        self._waves, self._pitch = _Stream(), _Stream()
        self._speed, self._yaw = _Stream(), _Stream()
        self._heave, self._scans = _Stream(), _Stream()

    def keep_for(self, engine: StreamingPredictor) -> None:
        """Keep what an engine replacing ``engine`` would be warmed with (the scans its
        radar field can still use: its pose history)."""
        self.keep_s = engine.capacity * engine.dt + KEEP_MARGIN_S
        radar = engine.radar
        self.scan_keep_s = 0.0 if radar is None else min(radar.poses.n * engine.dt,
                                                         self.keep_s)

    def _add(self, stream: _Stream, t: float, value: float) -> None:
        with self._lock:
            stream.add(t, value, self.keep_s)

    def add_wave(self, t: float, eta: float) -> None:
        self._add(self._waves, t, eta)

    def add_pitch(self, t: float, pitch: float) -> None:
        self._add(self._pitch, t, pitch)

    def add_speed(self, t: float, speed_m_s: float) -> None:
        self._add(self._speed, t, speed_m_s)

    def add_yaw(self, t: float, yaw_rad: float) -> None:
        self._add(self._yaw, t, yaw_rad)

    def add_heave(self, t: float, heave_m: float, error_var_m2: float) -> None:
        self._add(self._heave, t, (heave_m, error_var_m2))

    def add_scan(self, scan) -> None:
        """A radar scan given to the engine, after the newest wave sample."""
        with self._lock:
            t = self._waves.log[-1][1] if self._waves.log else -math.inf
            self._scans.add(t, scan, self.scan_keep_s)

    def snapshot(self, seconds: float, with_pitch: bool) -> tuple[LogMark, RawHistory]:
        """The samples of the last ``seconds`` before the newest wave sample."""
        with self._lock:
            mark = LogMark(self._waves.n - 1, (self._pitch.n - 1) if with_pitch else None,
                           self._speed.n - 1, self._yaw.n - 1,
                           (self._heave.n - 1) if with_pitch else None, self._scans.n - 1)
            if not self._waves.log:
                return mark, RawHistory([], [])
            since = self._waves.log[-1][1] - seconds
            pitch = self._pitch.after(since) if with_pitch else []
            heave = self._heave.after(since) if with_pitch else []
            return mark, RawHistory.from_pairs(self._waves.after(since), pitch,
                                               self._speed.after(since),
                                               self._yaw.after(since), heave,
                                               self._scans.after(since))

    def since(self, mark: LogMark) -> RawHistory:
        """The samples that came after ``mark`` (pitch only if the mark took it)."""
        with self._lock:
            return RawHistory.from_pairs(self._waves.since(mark.wave),
                                         self._pitch.since(mark.pitch),
                                         self._speed.since(mark.speed),
                                         self._yaw.since(mark.yaw),
                                         self._heave.since(mark.heave),
                                         self._scans.since(mark.scan))


@dataclass
class RebuiltEngine:
    """A warmed engine, ready to be installed."""

    engine: StreamingPredictor
    setup: EngineSetup  #: resolved (transfer function loaded, probe position filled)
    tag: object  #: the caller's label of the request
    mark: LogMark  #: the newest input the warm-up replayed
    seconds: float  #: wall time of build + warm-up


class EngineRebuilder:
    """Builds engines off the data path: one worker thread, the newest request wins.

    The new engine replays the last ``capacity`` of raw input from ``log`` (the pitch too if
    asked); failures are reported to ``on_failed(tag, reason)`` and the old engine stays.
    """

    def __init__(self, log: RawInputLog, on_failed: Callable[[object, str], None]):
        self.log = log
        self._on_failed = on_failed
        self._tf_cache = TransferFunctionCache()
        self._cond = threading.Condition()
        self._request: tuple | None = None  # (setup, with_pitch, tag), newest only
        self._stop = False
        self._ready_lock = threading.Lock()
        self.ready: RebuiltEngine | None = None  #: built, not installed yet
        self.busy = False
        self._thread = threading.Thread(target=self._run, name="engine-builder", daemon=True)
        self._thread.start()

    @property
    def in_progress(self) -> bool:
        return self.busy or self.ready is not None

    def resolve(self, setup: EngineSetup) -> EngineSetup:
        """``setup.resolved()`` with the transfer function cache."""
        return setup.resolved(self._tf_cache)

    def request(self, setup: EngineSetup, with_pitch: bool, tag=None) -> None:
        with self._cond:
            self._request = (setup, with_pitch, tag)
            self._cond.notify()

    def stop(self) -> None:
        with self._cond:
            self._stop = True
            self._cond.notify()
        self._thread.join(timeout=5.0)

    def _run(self) -> None:
        while True:
            with self._cond:
                while self._request is None and not self._stop:
                    self._cond.wait()
                if self._stop:
                    return
                setup, with_pitch, tag = self._request
                self._request = None
                self.busy = True
            t0 = time.perf_counter()
            try:
                setup = self.resolve(setup)
                engine = make_engine(setup)  # synchronous runner while warming
                mark, history = self.log.snapshot(engine.capacity * engine.dt + WARM_MARGIN_S,
                                                  with_pitch)
                replay(engine, history)
                built = RebuiltEngine(engine, setup, tag, mark, time.perf_counter() - t0)
                with self._ready_lock:
                    self.ready = built
            except Exception as exc:  # noqa: BLE001 -- reported, the old engine stays
                self._on_failed(tag, f"{type(exc).__name__}: {exc}")
            finally:
                self.busy = False

    def install(self, current: StreamingPredictor, runner,
                kernel_runner=None) -> RebuiltEngine | None:
        """Data path: catch the rebuilt engine up with the input since its warm-up, give it
        ``runner`` (and ``kernel_runner``) and ``current``'s counters; None if none is
        ready."""
        with self._ready_lock:
            built, self.ready = self.ready, None
        if built is None:
            return None
        engine = built.engine
        engine.use_runner(runner, kernel_runner)
        replay(engine, self.log.since(built.mark))
        engine.continue_from(current)
        self.log.keep_for(engine)
        return built
