"""Feeding a recorded raw history into an engine, in the order the live engine would see it."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from dataclasses import dataclass

from .config import Prediction
from .engine import StreamingPredictor


@dataclass
class RawHistory:
    """Raw samples as received: wave (stamp s, eta m) and measured pitch (stamp s, rad).

    Pitch stamps increase (a sample at or before its predecessor is rejected by the engine).
    """

    wave_t: Sequence[float]
    wave_m: Sequence[float]
    pitch_t: Sequence[float] = ()
    pitch_rad: Sequence[float] = ()

    @classmethod
    def from_pairs(cls, waves, pitch=()) -> RawHistory:
        """From [(stamp, eta), ...] and [(stamp, pitch), ...]."""
        return cls([t for t, _ in waves], [v for _, v in waves],
                   [t for t, _ in pitch], [y for _, y in pitch])


def replay(engine: StreamingPredictor, history: RawHistory,
           on_prediction: Callable[[Prediction], None] | None = None,
           trailing_pitch: bool = True) -> None:
    """Push ``history`` into ``engine``: each wave sample, then every pitch sample stamped at
    or before it not yet fed (no pitch from after the current wave stamp).

    ``on_prediction`` gets every prediction made; ``trailing_pitch``: also feed the pitch
    stamped after the last wave sample (a record that ends with its waves: False).
    """
    tp, yp = history.pitch_t, history.pitch_rad
    j, n_p = 0, len(tp)
    for t, v in zip(history.wave_t, history.wave_m):
        preds = engine.push(t, v)
        if on_prediction is not None:
            for p in preds:
                on_prediction(p)
        while j < n_p and tp[j] <= t:
            engine.push_pitch(tp[j], yp[j])
            j += 1
    if trailing_pitch:
        for i in range(j, n_p):
            engine.push_pitch(tp[i], yp[i])
