"""The deck forecast of one engine prediction (pure): heave and pitch with their joint error
covariance -> the deck trajectory of /deck_motion_trajectory (:func:`.deck_points.
deck_trajectory`).

Value errors: var_theta is the published pitch variance (the analytic one plus the model-error
term learnt from the measured pitch; for ``adaptive`` the rms of its own errors, which can be
smaller than the analytic), var_z the published heave variance (the analytic one plus the
term learnt from the measured heave, which can also shrink it: engine/motion_residuals.py;
the analytic one without an IMU specific force; method ``radar``: the blend's), and
cov_z,theta :func:`~..engine.predictions.published_heave_pitch_cov` (the analytic one scaled
to the published stds; method ``radar``: its blend's measured one).  Rate errors: the
engine's analytic covariance of the rates d/dh, each rate variance scaled by the factor the
model-error term gives that motion's variance at that horizon (published / analytic; the
pitch's >= 1), i.e. the excess error taken to have the analytic error's spectral shape.
Both 2 x 2 matrices stay covariance matrices.
"""

from __future__ import annotations

import math

import numpy as np

from ..engine.config import Prediction
from ..engine.predictions import published_heave_pitch_cov
from .deck_points import (
    DEFAULT_POINTS,
    DeckTrajectory,
    JointCovariance,
    MotionForecast,
    deck_trajectory,
)
from .landing_window import (
    DEFAULT_MAX_STD_RATIO,
    DEFAULT_TRUST_THRESHOLD,
    LandingWindow,
    WindowSettings,
    assess,
    trust_horizon,
)
from .window_probability import OddsSource, UnitPaths


def motion_forecast(pred: Prediction) -> MotionForecast | None:
    """Heave, pitch and their error covariances of ``pred``; None without heave (an engine
    without K_z).  A refilling prediction gives NaN values and stds (no go)."""
    if pred.heave_trajectory_m is None:
        return None
    pitch_var = pred.trajectory_std_rad ** 2
    heave_var = pred.heave_trajectory_std_m ** 2
    cov = published_heave_pitch_cov(pred)
    rate = None
    r, a = pred.rate_error, pred.analytic_error
    if a is not None and r is not None:
        with np.errstate(invalid="ignore", divide="ignore"):
            ratio = pitch_var / a.pitch_var  # published / analytic pitch variance
            z_ratio = heave_var / a.heave_var  # the same of heave
        z_rate = np.where(np.abs(z_ratio - 1.0) > 1e-9, z_ratio, 1.0)
        rate = JointCovariance(r.heave_var * z_rate, r.pitch_var * np.maximum(ratio, 1.0),
                               r.heave_pitch_cov * np.sqrt(np.minimum(z_rate, 1.0)))
    return MotionForecast(pred.horizons_s, pred.heave_trajectory_m, pred.trajectory_rad,
                          JointCovariance(heave_var, pitch_var, cov), rate)


def deck_forecast(pred: Prediction, points=DEFAULT_POINTS) -> DeckTrajectory | None:
    """The deck trajectory (pitch, heave, z and vz of each point, with stds) of ``pred``;
    None without heave."""
    forecast = motion_forecast(pred)
    return None if forecast is None else deck_trajectory(forecast, points)


class WindowCaller:
    """The landing-window call of each prediction of an engine (the predictor node and
    ``evaluate --windows``): deck forecast -> :func:`.landing_window.assess`, with the trust
    horizon from the engine's online skill (:func:`.landing_window.trust_horizon`; the scores
    folded so far, which do not depend on how the pitch and wave streams interleave) refreshed
    once per ``trust_every_s`` of data (the skill moves on the scale of its 600 s memory)."""

    def __init__(self, points=DEFAULT_POINTS, trust_threshold: float = DEFAULT_TRUST_THRESHOLD,
                 trust_every_s: float = 1.0, max_std_ratio: float | None = DEFAULT_MAX_STD_RATIO):
        self.points = tuple(points)
        self.trust_threshold = trust_threshold
        self.max_std_ratio = max_std_ratio
        self.trust_every_s = trust_every_s
        self.trust_s = 0.0  #: the trust horizon in use (s)
        self._units = UnitPaths(self.points)
        self._next = -math.inf

    def trust(self, engine, stamp_s: float, radar_s: float | None = None) -> float:
        """The trust horizon at data instant ``stamp_s`` (``engine.online_skill``), or the
        radar part's (``Prediction.trust_horizon_s``, measured errors of the blend) where
        that is longer."""
        if not stamp_s < self._next:
            self.trust_s = trust_horizon(engine.online_skill(pending=False),
                                         self.trust_threshold, max_std_ratio=self.max_std_ratio)
            self._next = stamp_s + self.trust_every_s
        return self.trust_s if radar_s is None else max(self.trust_s, float(radar_s))

    def forecast(self, pred: Prediction) -> DeckTrajectory | None:
        """The deck trajectory of a valid prediction with heave, else None."""
        return deck_forecast(pred, self.points) if pred.valid else None

    def odds(self, pred: Prediction, traj: DeckTrajectory | None,
             settings: WindowSettings) -> OddsSource | None:
        """The window probabilities of ``traj`` (:mod:`.window_probability`), None without
        a trajectory."""
        if traj is None:
            return None
        return OddsSource(traj, pred.error_correlation, settings.limits, self._units)

    def call(self, engine, pred: Prediction, settings: WindowSettings,
             input_age_s: float = 0.0) -> tuple[DeckTrajectory | None, LandingWindow]:
        """(deck trajectory, call) of ``pred``; red while the engine refills."""
        traj = self.forecast(pred)
        return traj, assess(traj, settings, self.trust(engine, pred.stamp_s,
                                                       pred.trust_horizon_s),
                            stamp_s=pred.stamp_s, input_age_s=input_age_s,
                            refilling=not pred.valid, odds=self.odds(pred, traj, settings))
