"""Feeding a recorded raw history into an engine, in the order the live engine would see it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .config import Prediction
from .engine import StreamingPredictor


@dataclass
class RawHistory:
    """Raw samples as received: wave (stamp s, eta m), measured pitch (stamp s, rad), the
    ship's speed (stamp s, m/s, /ship/velocity) and yaw (stamp s, rad ENU, /ship/imu), and
    the measured CG heave (stamp s, m, its error variance m^2: the settled output of
    :class:`~..sensor.ship_heave.ShipHeave` on /ship/imu).

    Pitch, speed, yaw and heave stamps increase (a sample at or before its predecessor is
    rejected by the engine).
    """

    wave_t: Sequence[float]
    wave_m: Sequence[float]
    pitch_t: Sequence[float] = ()
    pitch_rad: Sequence[float] = ()
    speed_t: Sequence[float] = ()
    speed_m_s: Sequence[float] = ()
    yaw_t: Sequence[float] = ()
    yaw_rad: Sequence[float] = ()
    #: wave-radar scans (:class:`~..radar_cloud.RadarScan`) and their arrival times (s: a
    #: bag's log times, the end of the sweep), in arrival order
    radar_scans: Sequence = ()
    radar_arrival_s: Sequence[float] = ()
    heave_t: Sequence[float] = ()
    heave_m: Sequence[float] = ()
    heave_var_m2: Sequence[float] = ()

    @classmethod
    def from_pairs(cls, waves, pitch=(), speed=(), yaw=(), heave=(), scans=()) -> RawHistory:
        """From [(stamp, eta), ...], [(stamp, pitch), ...], [(stamp, V), ...],
        [(stamp, yaw), ...], [(stamp, (z, error variance)), ...] and [(arrival, scan)]."""
        def split(pairs):
            return [t for t, _ in pairs], [v for _, v in pairs]
        return cls(*split(waves), *split(pitch), *split(speed), *split(yaw),
                   radar_scans=[v for _, v in scans], radar_arrival_s=[t for t, _ in scans],
                   heave_t=[t for t, _ in heave], heave_m=[v[0] for _, v in heave],
                   heave_var_m2=[v[1] for _, v in heave])


class _Feed:
    """One ship stream fed by stamp: every sample stamped at or before a wave stamp."""

    def __init__(self, stamps, values, push):
        self.t, self.v, self.push, self.j = stamps, values, push, 0

    def upto(self, t: float) -> None:
        tt, vv, j, n = self.t, self.v, self.j, len(self.t)
        while j < n and tt[j] <= t:
            self.push(tt[j], vv[j])
            j += 1
        self.j = j

    def rest(self) -> None:
        self.upto(float("inf"))


def replay(engine: StreamingPredictor, history: RawHistory,
           on_prediction: Callable[[Prediction], None] | None = None,
           trailing_pitch: bool = True) -> None:
    """Push ``history`` into ``engine``: for each wave sample, first the speed and yaw
    samples stamped at or before it (and the radar scans arrived by then), then the wave
    sample, then every pitch (and then heave) sample stamped at or before it not yet fed
    (nothing from after the current wave stamp).

    ``on_prediction`` gets every prediction made; ``trailing_pitch``: also feed the pitch
    (and heave, speed, yaw) stamped after the last wave sample (a record that ends with its
    waves: False).
    """
    pitch = _Feed(history.pitch_t, history.pitch_rad, engine.push_pitch)
    heave = _Feed(history.heave_t, list(zip(history.heave_m, history.heave_var_m2)),
                  lambda t, zr: engine.push_heave(t, *zr))
    ship = [_Feed(history.speed_t, history.speed_m_s, engine.push_speed),
            _Feed(history.yaw_t, history.yaw_rad, engine.push_yaw),
            _Feed(history.radar_arrival_s, history.radar_scans,
                  lambda _t, scan: engine.push_radar(scan))]
    for t, v in zip(history.wave_t, history.wave_m):
        for feed in ship:
            feed.upto(t)
        preds = engine.push(t, v)
        if on_prediction is not None:
            for p in preds:
                on_prediction(p)
        pitch.upto(t)
        heave.upto(t)
    if trailing_pitch:
        for feed in (pitch, heave, *ship):
            feed.rest()
