"""Streaming pitch predictor: resampling, input hygiene, ring buffer, kernel/hybrid predictions.

Per uniform grid instant t (step dt, default 0.1 s) the engine emits the pitch trajectory
theta(t + h dt), h = 0..n_h-1 (T_max = 12 s by default), rad, positive bow-down:

* ``kernel`` -- Kaplan's truncated kernel, Eq. (39):
  theta(t+T) = sum_{j=0}^{N-1} K(T + j dt) dt eta(t - j dt),  N dt = tau_e (36 s);
* ``hybrid`` -- Kaplan's proposal (last section): the kernel part [0, T) is applied to the
  Kalman forecast eta_hat of :mod:`.wave_forecast` for s > T - T_w:
  theta(t+T) = sum_{s>=T} K(s) eta(t+T-s) + sum_{T-T_w < s < T} K(s) eta_hat(t+T-s).
  T_w = 0 is ``kernel``; T_w >= T with a perfect forecast is the full causal kernel (Eq. 36-37).

Both are one mat-vec per grid step: W (n_h x N) on the newest N samples, plus, for the
hybrid, C = W_f @ G (n_h x p) on the Kalman state (G the forecaster's gain).

Standard deviation (per horizon, precomputed at each refit, not per sample): with w_f the
kernel weights on future leads m = 1..L (including the non-causal part K(s < 0), Eq. 35),
Sigma the model's forecast-error covariance and R the sample autocovariance of the recent record,
var = w_f' Sigma w_f + w_b' (R - Sigma) w_b + w_tail' R w_tail + r_noise |W|^2 + floor,
w_b the part of w_f not covered by the forecast (all of it for ``kernel``, so that reduces to
w_f' R w_f), w_tail the kernel beyond tau_e; floor = (fraction x model pitch std)^2 + std_floor^2.

That analytic variance assumes a long-crested sea (the probe sees the wave that reaches the CG).
When the ship's measured pitch is available (``push_pitch``: /ship/imu in the node, the bag's
pitch in evaluation) the engine scores its own earlier predictions as their target instants
pass and keeps, per horizon, exponentially weighted means (time constant
``residual_time_constant_s``) of the squared error e^2, of the analytic variance v it had
stated for those predictions, and of theta^2.  The std then is

  std^2 = v_now + max(E_w[e^2] - E_w[v], 0)      (after ``residual_min_samples`` scores),

i.e. the excess of the observed error over the analytic one is the model-error term; with no
pitch the analytic part is used alone.  ``online_skill()`` gives sqrt(E_w[e^2] / E_w[theta^2])
per horizon.  Predictions themselves never depend on the pitch.

Input hygiene: besides the absolute limits (|eta|, |d eta/dt|) a robust, scale-adaptive test
rejects a sample farther than ``spike_mad_factor`` robust standard deviations (1.4826 MAD of the
last ``spike_window_s`` of clean grid data) from that window's median (counter ``spike``); a run
of such rejections longer than ``spike_reset_s`` drops the reference (a genuine change of level
or sea is then accepted and the reference rebuilt).
"""

from __future__ import annotations

import itertools
import math
from collections import deque
from dataclasses import dataclass, field, replace
from typing import Callable

import numpy as np

from .kernel import DEFAULT_EFFECTIVE_LENGTH_S
from .wave_forecast import (KalmanWaveForecaster, WaveForecastConfig, autocovariance,
                            noise_floor_variance)

METHODS = ("kernel", "hybrid")
VALID = "valid"
_NO_SLOT = np.iinfo(np.int64).min  # empty prediction slot (no grid index is ever this)
REFILLING = "refilling"

COUNTER_NAMES = (
    "received", "accepted", "nan", "inf", "bad_stamp", "out_of_range", "spike_rate",
    "backwards", "repeated", "gaps_bridged", "samples_bridged", "long_gaps", "rate_changes",
    "grid_samples", "predictions", "invalid_predictions", "reconfigurations",
    "spike", "spike_resets", "pitch_received", "pitch_rejected", "pitch_scored",
)


@dataclass
class StreamingConfig:
    """Engine settings (SI: s, m, m/s, rad)."""

    grid_dt_s: float = 0.1  #: uniform grid step (10 Hz)
    effective_length_s: float = DEFAULT_EFFECTIVE_LENGTH_S  #: tau_e, taps over past data
    horizon_s: float = 6.0  #: T of ``Prediction.pitch_rad`` (rounded to the grid)
    max_horizon_s: float = 12.0  #: T_max of the trajectory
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
    #: hybrid: also apply the non-causal part K(-noncausal_span_s < s < 0) (dropped by Eq. 35)
    #: to the wave forecast, i.e. the issue's sum over all s < T; off = the causal kernel
    forecast_noncausal: bool = False

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.grid_dt_s <= 0 or self.effective_length_s <= 0 or self.max_horizon_s < 0:
            raise ValueError("grid step and tau_e must be > 0 s, T_max >= 0 s")
        if not 0 <= self.horizon_s <= self.max_horizon_s + 1e-9:
            raise ValueError(f"horizon {self.horizon_s} s outside [0, {self.max_horizon_s}] s")
        if self.spike_mad_factor < 0 or self.residual_time_constant_s <= 0:
            raise ValueError("spike_mad_factor must be >= 0, residual_time_constant_s > 0")


@dataclass
class Prediction:
    """One grid step's output.  ``stamp_s`` is the data instant t; values refer to t + h."""

    stamp_s: float
    horizon_s: float
    pitch_rad: float
    pitch_std_rad: float
    horizons_s: np.ndarray  #: (n_h,) 0..T_max, shared between predictions (do not modify)
    trajectory_rad: np.ndarray  #: (n_h,)
    trajectory_std_rad: np.ndarray  #: (n_h,)
    validity: str
    method: str

    @property
    def valid(self) -> bool:
        return self.validity == VALID


@dataclass
class Plan:
    """Everything that depends on the kernel, grid, horizon and method (swapped atomically)."""

    method: str
    horizon_index: int
    horizons_s: np.ndarray
    w_rev: np.ndarray  #: (n_h, N) past weights, column N-1 = lag 0
    w_fore: np.ndarray  #: (n_h, n_w) forecast weights on leads 1..n_w (masked s >= 0, m <= T_w)
    w_future: np.ndarray  #: (n_h, L) all kernel weights on future leads 1..L (s = T - m dt)
    w_tail: np.ndarray  #: (n_h, n_tail) weights beyond tau_e
    kernel: object
    serial: int = field(default_factory=itertools.count().__next__)


def build_plan(kernel: Callable, config: StreamingConfig, n_fine: int) -> Plan:
    """Sample K(t) once on the grid and cut the weight matrices (Hankel in h + j)."""
    dt = config.grid_dt_s
    n_taps = int(round(config.effective_length_s / dt))
    n_h = int(round(config.max_horizon_s / dt)) + 1
    n_nc = int(round(config.noncausal_span_s / dt))
    n_tail = int(round(config.tail_span_s / dt))
    lo = -(n_nc + 1)
    hi = n_h + n_taps + n_tail
    s_idx = np.arange(lo, hi)
    kd = np.asarray(kernel(s_idx * dt), dtype=float) * dt  # K(s) dt at s = i dt

    def kat(i):
        return kd[np.asarray(i) - lo]

    h = np.arange(n_h)[:, None]
    w_past = kat(h + np.arange(n_taps)[None, :])
    w_tail = kat(h + n_taps + np.arange(n_tail)[None, :])
    n_future = n_h - 1 + n_nc
    m = np.arange(1, n_future + 1)[None, :]
    w_future = kat(h - m)  # s = (h - m) dt, down to -n_nc dt
    mf = np.arange(1, n_fine + 1)[None, :]
    if config.method == "hybrid" and n_fine > 0:
        reach = h + (n_nc if config.forecast_noncausal else 0)
        w_fore = np.where(mf <= reach, kat(np.maximum(h - mf, lo + 1)), 0.0)
    else:
        w_fore = np.zeros((n_h, max(n_fine, 0)))
    return Plan(config.method, int(round(config.horizon_s / dt)), np.arange(n_h) * dt,
                np.ascontiguousarray(w_past[:, ::-1]), w_fore, w_future, w_tail, kernel)


def _quad(w: np.ndarray, M: np.ndarray) -> np.ndarray:
    """Row-wise quadratic forms w[h] M w[h]'."""
    return np.sum((w @ M) * w, axis=1)


def prediction_variance(plan: Plan, acov: np.ndarray, noise_var: float,
                        error_cov: np.ndarray | None, config: StreamingConfig) -> np.ndarray:
    """Per-horizon error variance (rad^2): see the module docstring."""
    L = plan.w_future.shape[1]
    n_tail = plan.w_tail.shape[1]
    n_lag = max(L, n_tail)
    r = np.zeros(n_lag)
    r[:min(n_lag, acov.size)] = acov[:n_lag]
    r_sig = r.copy()
    r_sig[0] = max(r[0] - noise_var, 0.0)  # autocovariance of the true elevation
    idx = np.abs(np.arange(L)[:, None] - np.arange(L)[None, :])
    R = r_sig[idx]
    wf = plan.w_future
    if plan.method == "hybrid" and error_cov is not None and plan.w_fore.shape[1] > 0:
        n_w = plan.w_fore.shape[1]
        n_s = min(error_cov.shape[0], L)
        S = np.zeros((L, L))
        S[:n_s, :n_s] = error_cov[:n_s, :n_s]
        covered = np.zeros_like(wf, dtype=bool)
        covered[:, :n_w] = plan.w_fore[:, :n_w] != 0.0
        wb = np.where(covered, 0.0, wf)
        v_fore = _quad(wf, S)
        v_beyond = _quad(wb, R - S)
        var = v_fore + np.maximum(v_beyond, 0.0)
    else:
        var = _quad(wf, R)
    idx_t = np.abs(np.arange(n_tail)[:, None] - np.arange(n_tail)[None, :])
    var = var + _quad(plan.w_tail, r_sig[idx_t])
    var = var + noise_var * np.sum(plan.w_rev ** 2, axis=1)
    # model pitch variance (full causal kernel on the true elevation) for the relative floor
    w_all = np.concatenate([wf[:, ::-1], plan.w_rev[:, ::-1]], axis=1)[:, :L]
    model_var = float(w_all[0] @ R @ w_all[0])
    var = var + (config.model_error_fraction ** 2) * model_var + config.std_floor_rad ** 2
    return var


class StreamingPredictor:
    """Sample-by-sample pitch predictor; ``push(stamp_s, eta_m)`` -> list of :class:`Prediction`.

    ``kernel`` is a :class:`~.kernel.PitchKernel` (or any callable K(t), rad/m/s).  Memory is
    fixed at construction (a ring buffer of max(tau_e, fit window, statistics window) samples).
    """

    def __init__(self, kernel: Callable, config: StreamingConfig | None = None):
        self.config = config or StreamingConfig()
        c = self.config
        self.dt = c.grid_dt_s
        self.n_taps = int(round(c.effective_length_s / self.dt))
        self.n_h = int(round(c.max_horizon_s / self.dt)) + 1
        n_cov = self.n_h - 1 + int(round(c.noncausal_span_s / self.dt))
        self.forecaster = KalmanWaveForecaster(self.dt, c.wave, n_cov=n_cov)
        self.stats_samples = max(int(round(c.wave.fit_window_s / self.dt)), self.n_taps)
        self.capacity = max(self.n_taps, self.forecaster.history_needed, self.stats_samples)
        self._ring = np.zeros(2 * self.capacity)
        self._stats_every = max(1, int(round(c.stats_interval_s / self.dt)))
        self.counters = {name: 0 for name in COUNTER_NAMES}
        self._plan = build_plan(kernel, c, self.forecaster.n_fine)
        self._derived_key = None
        self._stats_version = 0
        # robust spike reference (kept across long gaps: the sea does not change in a gap)
        self._spike_every = max(1, int(round(c.spike_refresh_s / self.dt)))
        self._spike_n = min(self.capacity, max(1, int(round(c.spike_window_s / self.dt))))
        self._spike_min = min(self._spike_n, max(1, int(round(c.spike_min_s / self.dt))))
        self._spike_ref: tuple[float, float] | None = None  # (median, robust std), m
        self._spike_since = 0
        self._spike_clean = 0  # grid samples since the reference was last dropped
        self._spike_run_t0: float | None = None
        # online residuals against the measured pitch (push_pitch)
        self._h_idx = np.arange(self.n_h)
        self._n_slots = self.n_h + max(0, int(round(c.pitch_max_lag_s / self.dt)))
        self._res_decay = math.exp(-self.dt / c.residual_time_constant_s)
        self._p_last: tuple[float, float] | None = None
        self._p_next_k: int | None = None
        self._reset_residuals()
        self._reset_stream()

    # ----------------------------------------------------------------- state
    def _reset_stream(self) -> None:
        self._last_t: float | None = None
        self._last_v = 0.0
        self._next_k: int | None = None
        self._interval: float | None = None  # usual input interval (median of last 5), s
        self._recent = deque(maxlen=5)
        self._rate_ref: float | None = None
        self._pos = -1
        self._filled = 0
        self._since_stats = 0
        self._acov: np.ndarray | None = None
        self._noise_var = 0.0
        self.forecaster.reset()

    @property
    def validity(self) -> str:
        return VALID if self._ready() else REFILLING

    @property
    def method(self) -> str:
        return self._plan.method

    @property
    def horizons_s(self) -> np.ndarray:
        return self._plan.horizons_s

    @property
    def input_interval_s(self) -> float | None:
        return self._interval

    def memory_elements(self) -> int:
        """Floats held by the ring buffer and forecaster filters (constant over time)."""
        n = self._ring.size
        for kf in self.forecaster._filters:
            n += kf.x.size + kf.P.size
        return n

    def status(self) -> dict:
        hi = self._plan.horizon_index
        n = int(self._res_n[hi])
        skill = {"horizon_s": float(self._plan.horizons_s[hi]), "samples": n,
                 "relative_rms_error": (math.sqrt(self._res_e2[hi] / self._res_y2[hi])
                                        if n and self._res_y2[hi] > 0 else None)}
        return {"validity": self.validity, "method": self.method,
                "horizon_s": float(self._plan.horizons_s[hi]),
                "input_interval_s": self._interval, "buffered_s": self._filled * self.dt,
                "wave_model_refits": self.forecaster.refits, "counters": dict(self.counters),
                "online_skill": skill}

    # ------------------------------------------------ online residuals (pitch)
    def _reset_residuals(self) -> None:
        n_h = self.n_h
        n_s = self._n_slots
        self._slot_k = np.full(n_s, _NO_SLOT, dtype=np.int64)  # grid index held by each slot
        self._slot_traj = np.zeros((n_s, n_h))  # trajectories of the last n_s predictions
        self._slot_var = np.zeros((n_s, n_h))  # their analytic variances
        self._res_w = np.zeros(n_h)  # EW sums per horizon: weight, e^2, stated var, theta^2
        self._res_e2 = np.zeros(n_h)
        self._res_v = np.zeros(n_h)
        self._res_y2 = np.zeros(n_h)
        self._res_n = np.zeros(n_h, dtype=np.int64)
        self._model_err = np.zeros(n_h)  # model-error variance term, rad^2
        self._model_err_on = False

    def push_pitch(self, stamp_s: float, pitch_rad: float) -> int:
        """Take one measured pitch sample (s, rad, bow-down +); returns the scores it made.

        The pitch is interpolated linearly onto the grid (not across gaps > ``max_gap_s``);
        each grid instant g it reaches scores the earlier valid predictions made at
        g - h dt for every horizon h still in memory.  It only affects later stds (the
        model-error term) and :meth:`online_skill`; predictions never use the pitch.
        """
        cnt = self.counters
        cnt["pitch_received"] += 1
        t, v = float(stamp_s), float(pitch_rad)
        prev = self._p_last
        if not (math.isfinite(t) and math.isfinite(v)) or (prev is not None and t <= prev[0]):
            cnt["pitch_rejected"] += 1
            return 0
        self._p_last = (t, v)
        dt = self.dt
        tol = 1e-6 * dt
        scored = 0
        if prev is None or t - prev[0] > self.config.max_gap_s:
            k = int(math.ceil(t / dt - 1e-6))
            if abs(k * dt - t) <= tol:
                scored += self._score(k, v)
                k += 1
            self._p_next_k = k
            return scored
        t0, v0 = prev
        gap = t - t0
        while self._p_next_k * dt <= t + tol:
            tk = self._p_next_k * dt
            scored += self._score(self._p_next_k, v0 + (v - v0) * ((tk - t0) / gap))
            self._p_next_k += 1
        return scored

    def _score(self, k: int, y: float) -> int:
        """Score the stored predictions whose target is grid instant k against pitch y."""
        src = k - self._h_idx
        slots = src % self._n_slots
        ok = self._slot_k[slots] == src
        if not ok.any():
            return 0
        hh = self._h_idx[ok]
        ss = slots[ok]
        e = self._slot_traj[ss, hh] - y
        d = self._res_decay
        self._res_w[hh] = self._res_w[hh] * d + 1.0
        self._res_e2[hh] = self._res_e2[hh] * d + e * e
        self._res_v[hh] = self._res_v[hh] * d + self._slot_var[ss, hh]
        self._res_y2[hh] = self._res_y2[hh] * d + y * y
        self._res_n[hh] += 1
        ready = self._res_n >= self.config.residual_min_samples
        if ready.any():
            w = np.where(ready, self._res_w, 1.0)
            self._model_err = np.where(ready, np.maximum((self._res_e2 - self._res_v) / w,
                                                         0.0), 0.0)
            self._model_err_on = True
        self.counters["pitch_scored"] += 1
        return int(hh.size)

    def online_skill(self) -> dict:
        """Running (EW) scores per horizon from :meth:`push_pitch`; NaN where none yet.

        ``relative_rms_error`` = sqrt(E_w[e^2] / E_w[theta^2]) (Kaplan's measure, online),
        ``rms_error_rad``, ``stated_std_rad`` (rms of the analytic std of those predictions),
        ``model_error_std_rad`` (the term added to the std) and ``samples`` (scores made).
        """
        n = self._res_n
        with np.errstate(invalid="ignore", divide="ignore"):
            w = np.where(n > 0, self._res_w, np.nan)
            rel = np.sqrt(self._res_e2 / np.where(self._res_y2 > 0, self._res_y2, np.nan))
            out = {"horizons_s": self._plan.horizons_s.tolist(),
                   "relative_rms_error": np.where(n > 0, rel, np.nan).tolist(),
                   "rms_error_rad": np.sqrt(self._res_e2 / w).tolist(),
                   "stated_std_rad": np.sqrt(self._res_v / w).tolist(),
                   "model_error_std_rad": np.sqrt(self._model_err).tolist(),
                   "samples": n.tolist()}
        return out

    # ------------------------------------------------------- reconfiguration
    def reconfigure(self, kernel: Callable | None = None, horizon_s: float | None = None,
                    method: str | None = None) -> None:
        """Change the kernel (e.g. new speed), horizon or method; precomputed, then swapped."""
        c = self.config
        new_cfg = replace(c, horizon_s=c.horizon_s if horizon_s is None else float(horizon_s),
                          method=c.method if method is None else method)
        plan = build_plan(kernel if kernel is not None else self._plan.kernel, new_cfg,
                          self.forecaster.n_fine)
        derived = self._derive(plan) if self._acov is not None else None
        switching_on = plan.method == "hybrid" and self._plan.method != "hybrid"
        # swap: one assignment each, the data path reads self._plan / self._derived together
        if kernel is not None or plan.method != self._plan.method:
            self._reset_residuals()  # earlier predictions no longer describe this predictor
        self.config = new_cfg
        self._plan, self._derived = plan, derived
        self._derived_key = None if derived is None else (plan.serial, self._derived_version())
        if switching_on:
            self.forecaster.reset()
        self.counters["reconfigurations"] += 1

    # ------------------------------------------------------------ data path
    def push(self, stamp_s: float, eta_m: float) -> list[Prediction]:
        """Take one stamped probe sample (s, m); return the predictions of completed grid steps."""
        cnt = self.counters
        cnt["received"] += 1
        t = float(stamp_s)
        v = float(eta_m)
        if not math.isfinite(t):
            cnt["bad_stamp"] += 1
            return []
        if math.isnan(v):
            cnt["nan"] += 1
            return []
        if math.isinf(v):
            cnt["inf"] += 1
            return []
        if self._last_t is not None:
            if t < self._last_t:
                cnt["backwards"] += 1
                return []
            if t == self._last_t:
                cnt["repeated"] += 1
                return []
        if abs(v) > self.config.eta_limit_m:
            cnt["out_of_range"] += 1
            return []
        c = self.config
        ref = self._spike_ref
        if ref is not None:
            if abs(v - ref[0]) > c.spike_mad_factor * ref[1]:
                if self._spike_run_t0 is None:
                    self._spike_run_t0 = t
                if t - self._spike_run_t0 <= c.spike_reset_s:
                    cnt["spike"] += 1
                    return []
                cnt["spike_resets"] += 1  # a lasting change, not a spike: rebuild reference
                self._spike_ref = None
                self._spike_clean = 0
            self._spike_run_t0 = None
        if self._last_t is None:
            return self._start(t, v)
        gap = t - self._last_t
        if gap > c.max_gap_s:
            cnt["long_gaps"] += 1
            self._reset_stream()
            return self._start(t, v)
        if abs(v - self._last_v) > c.rate_limit_m_s * gap:
            cnt["spike_rate"] += 1
            return []
        cnt["accepted"] += 1
        bridged = self._interval is not None and gap > c.gap_factor * max(self._interval,
                                                                          0.5 * self.dt)
        if bridged:
            cnt["gaps_bridged"] += 1
        self._track_rate(gap)
        out = []
        t0, v0 = self._last_t, self._last_v
        tol = 1e-6 * self.dt
        while self._next_k * self.dt <= t + tol:
            tk = self._next_k * self.dt
            value = v0 + (v - v0) * ((tk - t0) / gap)
            if bridged and tk < t - tol:
                cnt["samples_bridged"] += 1
            out.append(self._grid_sample(tk, value))
            self._next_k += 1
        self._last_t, self._last_v = t, v
        return out

    def _start(self, t: float, v: float) -> list[Prediction]:
        self.counters["accepted"] += 1
        self._last_t, self._last_v = t, v
        self._next_k = int(math.ceil(t / self.dt - 1e-6))
        if abs(self._next_k * self.dt - t) <= 1e-6 * self.dt:
            out = [self._grid_sample(self._next_k * self.dt, v)]
            self._next_k += 1
            return out
        return []

    def _track_rate(self, interval: float) -> None:
        """Usual input interval = median of the last 5; a >20 % move is a rate change."""
        self._recent.append(interval)
        self._interval = float(np.median(self._recent))
        if self._rate_ref is None:
            self._rate_ref = self._interval
        elif abs(self._interval - self._rate_ref) > 0.2 * self._rate_ref:
            self.counters["rate_changes"] += 1
            self._rate_ref = self._interval

    def _history(self, n: int) -> np.ndarray:
        n = min(n, self._filled)
        end = self._pos + self.capacity + 1
        return self._ring[end - n:end]

    def _refresh_spike_reference(self) -> None:
        c = self.config
        if c.spike_mad_factor <= 0:
            return
        data = self._history(min(self._spike_n, self._spike_clean))
        data = data[::max(1, data.size // 600)]  # <= ~1200 values: the median/MAD stay robust
        med = float(np.median(data))
        mad = float(np.median(np.abs(data - med)))
        self._spike_ref = (med, max(1.4826 * mad, c.spike_min_scale_m))
        self._spike_since = 0

    def _derived_version(self):
        return (self.forecaster.version, self._stats_version)

    def _derive(self, plan: Plan):
        """Matrices that combine the plan with the current wave model and statistics."""
        fc = self.forecaster
        model = fc.model if plan.method == "hybrid" else None
        C = plan.w_fore @ model.gain if model is not None else None
        var = prediction_variance(plan, self._acov, self._noise_var,
                                  model.error_cov if model is not None else None, self.config)
        return C, np.sqrt(var), var

    def _ready(self) -> bool:
        if self._filled < self.n_taps or self._acov is None:
            return False
        return self._plan.method != "hybrid" or self.forecaster.ready

    def _grid_sample(self, tk: float, value: float) -> Prediction:
        """Store one grid sample, advance the forecaster, emit the prediction for t = tk."""
        cnt = self.counters
        cnt["grid_samples"] += 1
        self._pos = (self._pos + 1) % self.capacity
        self._ring[self._pos] = value
        self._ring[self._pos + self.capacity] = value
        self._filled = min(self._filled + 1, self.capacity)
        plan = self._plan
        self._spike_clean += 1
        self._spike_since += 1
        if (min(self._filled, self._spike_clean) >= self._spike_min
                and (self._spike_since >= self._spike_every or self._spike_ref is None)):
            self._refresh_spike_reference()
        if plan.method == "hybrid":
            self.forecaster.step(value, self._history)
        self._since_stats += 1
        if self._filled >= self.n_taps and (self._acov is None
                                            or self._since_stats >= self._stats_every):
            data = self._history(self.stats_samples)
            self._acov = autocovariance(data, max(plan.w_future.shape[1],
                                                  plan.w_tail.shape[1]))
            self._noise_var = noise_floor_variance(data, self.dt, self.config.wave.noise_band_hz)
            self._stats_version += 1
            self._since_stats = 0
        cnt["predictions"] += 1
        k = int(round(tk / self.dt))
        if not self._ready():
            cnt["invalid_predictions"] += 1
            self._slot_k[k % self._n_slots] = _NO_SLOT
            nan = np.full(self.n_h, np.nan)
            return Prediction(tk, float(plan.horizons_s[plan.horizon_index]), math.nan,
                              math.nan, plan.horizons_s, nan, nan.copy(), REFILLING, plan.method)
        key = (plan.serial, self._derived_version())
        if key != self._derived_key:
            self._derived = self._derive(plan)
            self._derived_key = key
        C, std, var = self._derived
        window = self._ring[self._pos + self.capacity + 1 - self.n_taps:
                            self._pos + self.capacity + 1]
        traj = plan.w_rev @ window
        if C is not None:
            traj += C @ self.forecaster.x
        slot = k % self._n_slots  # kept for push_pitch (the last n_slots predictions)
        self._slot_k[slot] = k
        self._slot_traj[slot] = traj
        self._slot_var[slot] = var
        if self._model_err_on:
            std = np.sqrt(var + self._model_err)
        hi = plan.horizon_index
        return Prediction(tk, float(plan.horizons_s[hi]), float(traj[hi]), float(std[hi]),
                          plan.horizons_s, traj, std, VALID, plan.method)
