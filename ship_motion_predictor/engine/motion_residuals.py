"""The online residuals of the engine's predictions: pitch against the measured pitch, heave
against the measured CG heave (:meth:`~.engine.StreamingPredictor.push_heave`), in step.

Both are :class:`~.residuals.OnlineResiduals` of the same predictions (same grid instants,
memory and schedule); a reset, discount, fold or forget applies to both.  Heave's
model-error term is signed: the measured heave scores e^2 - r (r: the sensor's stated error
variance, :class:`~..sensor.ship_heave.ShipHeave`) and the published heave variance is
max(v + E_w[e^2 - r] - E_w[v], ``heave_shrink_floor`` v), so measured errors can also
shrink an analytic std that is too wide (long-crested seas), never below the floor.
"""

from __future__ import annotations

import numpy as np

from .config import StreamingConfig
from .residuals import OnlineResiduals

HEAVE_COUNTERS = ("heave_received", "heave_rejected", "heave_scored", "heave_late")


class MotionResiduals(OnlineResiduals):
    """The pitch residuals (this object) and the heave ones (:attr:`heave`)."""

    def __init__(self, config: StreamingConfig, n_h: int, counters: dict, on_grid_pitch=None):
        self.heave = OnlineResiduals(config, n_h, counters, names=HEAVE_COUNTERS,
                                     shrink_floor=config.heave_shrink_floor)
        super().__init__(config, n_h, counters, on_grid_pitch)

    def reset(self) -> None:
        super().reset()
        self.heave.reset()

    def discount(self, carry: float) -> None:
        super().discount(carry)
        self.heave.discount(carry)

    def forget(self, k: int) -> None:
        super().forget(k)
        self.heave.forget(k)

    def fold(self, k: int) -> None:
        super().fold(k)
        self.heave.fold(k)

    def new_pitch_stream(self) -> None:
        """The IMU's stamps were re-based: the pitch and heave streams start afresh."""
        super().new_pitch_stream()
        self.heave.new_pitch_stream()

    def keep_heave(self, k: int, z: np.ndarray | None, d) -> np.ndarray | None:
        """Score the heave prediction ``z`` of grid instant k (:class:`~.plan.Derived` ``d``:
        its analytic variance and std); returns the heave std to publish (None: no heave)."""
        if z is None:
            return None
        return self.heave.keep(k, z, d.error.heave_var, d.heave_std)
