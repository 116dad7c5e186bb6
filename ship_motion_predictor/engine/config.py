"""Engine settings, the prediction it emits, its validity states and counter names."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..physics.kernel import DEFAULT_EFFECTIVE_LENGTH_S
from .adaptive import AdaptiveConfig
from .radar_lookahead import RadarSettings
from .ship_conditions import FollowConfig
from .wave_forecast import WaveForecastConfig

#: ``radar``: ``adaptive`` on the probe path, blended with the wave-radar look-ahead
#: (radar_method.py) where a fresh reconstructed field exists
METHODS = ("kernel", "hybrid", "adaptive", "radar")


def methods_for(has_radar: bool) -> tuple[str, ...]:
    """The methods a record can feed: ``radar`` needs the wave radar's scans."""
    return METHODS if has_radar else tuple(m for m in METHODS if m != "radar")
#: the method of every command and node unless told otherwise (``evaluate``, the predictor
#: node, the demos): the hybrid corrected online from the measured pitch, which is the hybrid
#: itself until a horizon's correction beats it and with no measured pitch at all
DEFAULT_METHOD = "adaptive"
FORECAST_METHODS = ("hybrid", "adaptive")  #: the methods that apply the Kalman wave forecast
VALID = "valid"
REFILLING = "refilling"

COUNTER_NAMES = (
    "received", "accepted", "nan", "inf", "bad_stamp", "out_of_range", "spike_rate",
    "backwards", "repeated", "gaps_bridged", "samples_bridged", "long_gaps", "rate_changes",
    "grid_samples", "predictions", "invalid_predictions", "reconfigurations",
    "spike", "spike_resets", "pitch_received", "pitch_rejected", "pitch_scored", "pitch_late",
    "background_jobs", "background_waits", "inline_derivations",
    "stamp_outliers", "stamp_jumps", "pitch_stamp_outliers", "warm_predictions",
    "stamp_restarts", "pitch_nan", "pitch_out_of_range", "pitch_rate",
    "stamps_repaired", "pitch_stamps_repaired",
    "heave_received", "heave_rejected", "heave_scored", "heave_late",
)


@dataclass
class StreamingConfig:
    """Engine settings (SI: s, m, m/s, rad)."""

    grid_dt_s: float = 0.1  #: uniform grid step (10 Hz)
    effective_length_s: float = DEFAULT_EFFECTIVE_LENGTH_S  #: tau_e, taps over past data
    horizon_s: float = 6.0  #: T of ``Prediction.pitch_rad`` (rounded to the grid)
    max_horizon_s: float = 12.0  #: T_max of the trajectory
    #: the engine's own default (library use: a bare kernel callable, no measured pitch);
    #: adaptive needs a kernel from a transfer function, so the commands pass DEFAULT_METHOD
    method: str = "hybrid"
    eta_limit_m: float = 15.0  #: |eta| above this is rejected
    rate_limit_m_s: float = 10.0  #: |d eta/dt| above this (against the last good sample)
    max_gap_s: float = 1.0  #: longer gaps reset the buffer (state ``refilling``)
    gap_factor: float = 2.5  #: an interval > gap_factor x the usual input interval is a gap
    noncausal_span_s: float = 5.0  #: K(s < 0) counted in the error variance
    tail_span_s: float = 20.0  #: K beyond tau_e counted in the error variance
    model_error_fraction: float = 0.05  #: relative transfer-function error (std floor)
    std_floor_rad: float = 1e-5
    stats_interval_s: float = 20.0  #: refresh of the autocovariance used by the std
    wave: WaveForecastConfig = field(default_factory=WaveForecastConfig)
    spike_mad_factor: float = 8.0  #: robust spike test threshold (0 disables), robust stds
    spike_window_s: float = 240.0  #: clean history the median/MAD reference is taken over
    spike_min_s: float = 30.0  #: history needed before the robust test applies
    spike_refresh_s: float = 5.0  #: refresh interval of the median/MAD reference
    spike_reset_s: float = 10.0  #: a longer run of robust rejections drops the reference
    spike_min_scale_m: float = 0.01  #: floor on the robust std (flat records)
    residual_time_constant_s: float = 600.0  #: EW memory of the online residual statistics
    residual_min_samples: int = 300  #: scores per horizon before the model-error term is used
    pitch_max_lag_s: float = 5.0  #: how far pitch may lag the wave input and still score all T
    #: the measured heave may shrink the analytic heave variance to this share of it at most
    #: (its model-error term is signed, motion_residuals.py)
    heave_shrink_floor: float = 0.5
    #: hybrid: also apply the non-causal part K(-noncausal_span_s < s < 0) (dropped by Eq. 35)
    #: to the wave forecast, i.e. the sum over all s < T; off = the causal kernel
    forecast_noncausal: bool = False
    #: hybrid: the same for heave (K_z's non-causal part holds ~20 % of its area: long waves
    #: reach the CG from the probe almost at once); on by default, pitch follows the above
    heave_forecast_noncausal: bool = True
    #: D: periodic heavy work (AR refit, statistics, spike reference, derived matrices) started
    #: at grid sample k is applied at grid sample k + D (>= 1 grid step), whichever runner
    background_delay_s: float = 1.0
    #: predictions start with this much probe history, before tau_e is buffered (the rest of
    #: the kernel counts in the std, warm_start.py); None = only with tau_e buffered.  These
    #: predictions are not scored online, so every number after tau_e is as without them.
    min_history_s: float | None = None
    #: warm start: the wave sensor's heave-filter age at a stream's first sample, taken as a
    #: cold start (the wave_sensor's automatic warm-up with the lever arm); its settling error
    #: joins the warm-start std (warm_start.py).  None: the input is taken as settled
    sensor_age_s: float | None = 12.0
    #: a stamp farther than this behind the stream's expected one (or ``max_gap_s`` ahead) is
    #: an outlier: held, counted, never the reference (stamps.py)
    stamp_outlier_s: float = 10.0
    #: held stamps more than ``stamp_outlier_s`` off re-base the stream only once a consistent
    #: run of them has spanned this long (longer than a glitch, short next to a source that
    #: really jumped; the held samples are then released; nearer ahead: 5 stamps); after a
    #: forward jump the old time line is kept this long, a stamp back on it resuming the
    #: stream.  A good stamp before that repairs a held run that fills its gap
    #: (``stamps_repaired``, ``pitch_stamps_repaired``), else the run is dropped (stamps.py)
    stamp_confirm_s: float = 20.0
    #: measured pitch beyond this is no ship's attitude (rejected, ``pitch_out_of_range``)
    pitch_limit_rad: float = math.radians(30.0)
    #: measured pitch changing faster than this against the last accepted sample (within
    #: ``max_gap_s``) is rejected (``pitch_rate``); ship pitch rates are a few deg/s
    pitch_rate_limit_rad_s: float = math.radians(30.0)
    #: input stamps within this many grid steps of a grid instant are put on it (0 = off; the
    #: node uses 1e-4: epoch stamps carry ~2.4e-7 s of rounding), see ``snap_to_grid``
    stamp_snap_steps: float = 0.0
    #: build the errors' covariance across horizons (window probabilities) in the background
    #: job that derives the matrices, not on first use on the data path (the node, and
    #: ``evaluate --windows``); the numbers are the same either way
    window_correlation: bool = False
    #: ``adaptive``: the online correction of the hybrid from the measured pitch (adaptive.py)
    adaptive: AdaptiveConfig = field(default_factory=AdaptiveConfig)
    #: what the kernel follows (measured speed and heading) and the rules (ship_conditions.py)
    follow: FollowConfig = field(default_factory=FollowConfig)
    #: ``radar``: the reconstruction, its schedule and the blend (radar_lookahead.py)
    radar: RadarSettings = field(default_factory=RadarSettings)

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.grid_dt_s <= 0 or self.effective_length_s <= 0 or self.max_horizon_s < 0:
            raise ValueError("grid step and tau_e must be > 0 s, T_max >= 0 s")
        if not 0 <= self.horizon_s <= self.max_horizon_s + 1e-9:
            raise ValueError(f"horizon {self.horizon_s} s outside [0, {self.max_horizon_s}] s")
        if self.spike_mad_factor < 0 or self.residual_time_constant_s <= 0:
            raise ValueError("spike_mad_factor must be >= 0, residual_time_constant_s > 0")
        if not 0 < self.heave_shrink_floor <= 1:
            raise ValueError(f"heave_shrink_floor must lie in (0, 1], got "
                             f"{self.heave_shrink_floor}")
        if not self.background_delay_s >= 0:
            raise ValueError("background_delay_s must be >= 0 s")
        if self.min_history_s is not None and not self.min_history_s > 0:
            raise ValueError(f"min_history_s must be > 0 s (or None), got {self.min_history_s}")
        if self.sensor_age_s is not None and not self.sensor_age_s >= 0:
            raise ValueError(f"sensor_age_s must be >= 0 s (or None), got {self.sensor_age_s}")
        if not 0 <= self.stamp_snap_steps < 0.5:
            raise ValueError("stamp_snap_steps must lie in [0, 0.5) grid steps")
        self.follow.validate()


@dataclass(frozen=True)
class MotionCovariance:
    """Per-horizon (n_h,) analytic error covariance of the heave and pitch predictions
    (m^2, rad^2, m rad), or of their rates d/dh (per s^2)."""

    heave_var: np.ndarray
    pitch_var: np.ndarray
    heave_pitch_cov: np.ndarray


@dataclass
class Prediction:
    """One grid step's output.  ``stamp_s`` is the data instant t; values refer to t + h.

    The heave fields (K_z, m, z up) are None when the engine has no heave kernel; their
    arrays, like ``horizons_s``, may be shared between predictions (do not modify).  The
    pitch std includes the model-error term learnt online from the measured pitch, the heave
    std that from the measured heave (when the IMU gives its specific force, else it is the
    analytic one); the heave-pitch covariance is the analytic one.
    """

    stamp_s: float
    horizon_s: float
    pitch_rad: float
    pitch_std_rad: float
    horizons_s: np.ndarray  #: (n_h,) 0..T_max, shared between predictions (do not modify)
    trajectory_rad: np.ndarray  #: (n_h,)
    trajectory_std_rad: np.ndarray  #: (n_h,)
    validity: str
    method: str
    heave_m: float | None = None
    heave_std_m: float | None = None
    heave_trajectory_m: np.ndarray | None = None  #: (n_h,)
    heave_trajectory_std_m: np.ndarray | None = None  #: (n_h,)
    pitch_heave_cov: np.ndarray | None = None  #: (n_h,) m rad, analytic
    #: (n_h,) m rad: the published one where measured (method ``radar``); None: the analytic
    #: one scaled to the published stds (:func:`.predictions.published_heave_pitch_cov`)
    measured_pitch_heave_cov: np.ndarray | None = None
    #: method ``radar``: how far ahead the radar part is trusted (s; 0: probe path only)
    trust_horizon_s: float | None = None
    analytic_error: MotionCovariance | None = None  #: of the values (pitch without the term)
    rate_error: MotionCovariance | None = None  #: of the rates d/dh (deck velocities)
    #: the analytic errors across horizons (:class:`.horizon_correlation.HorizonCorrelation`)
    error_correlation: object | None = None

    @property
    def valid(self) -> bool:
        return self.validity == VALID
