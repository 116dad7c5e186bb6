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
REFILLING = "refilling"

COUNTER_NAMES = (
    "received", "accepted", "nan", "inf", "bad_stamp", "out_of_range", "spike_rate",
    "backwards", "repeated", "gaps_bridged", "samples_bridged", "long_gaps", "rate_changes",
    "grid_samples", "predictions", "invalid_predictions", "reconfigurations",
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

    def __post_init__(self):
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {METHODS}, got {self.method!r}")
        if self.grid_dt_s <= 0 or self.effective_length_s <= 0 or self.max_horizon_s < 0:
            raise ValueError("grid step and tau_e must be > 0 s, T_max >= 0 s")
        if not 0 <= self.horizon_s <= self.max_horizon_s + 1e-9:
            raise ValueError(f"horizon {self.horizon_s} s outside [0, {self.max_horizon_s}] s")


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
        w_fore = np.where(mf <= h, kat(np.maximum(h - mf, lo + 1)), 0.0)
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
        return {"validity": self.validity, "method": self.method,
                "horizon_s": float(self._plan.horizons_s[self._plan.horizon_index]),
                "input_interval_s": self._interval, "buffered_s": self._filled * self.dt,
                "wave_model_refits": self.forecaster.refits, "counters": dict(self.counters)}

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

    def _derived_version(self):
        return (self.forecaster.version, self._stats_version)

    def _derive(self, plan: Plan):
        """Matrices that combine the plan with the current wave model and statistics."""
        fc = self.forecaster
        model = fc.model if plan.method == "hybrid" else None
        C = plan.w_fore @ model.gain if model is not None else None
        var = prediction_variance(plan, self._acov, self._noise_var,
                                  model.error_cov if model is not None else None, self.config)
        return C, np.sqrt(var)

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
        if not self._ready():
            cnt["invalid_predictions"] += 1
            nan = np.full(self.n_h, np.nan)
            return Prediction(tk, float(plan.horizons_s[plan.horizon_index]), math.nan,
                              math.nan, plan.horizons_s, nan, nan.copy(), REFILLING, plan.method)
        key = (plan.serial, self._derived_version())
        if key != self._derived_key:
            self._derived = self._derive(plan)
            self._derived_key = key
        C, std = self._derived
        window = self._ring[self._pos + self.capacity + 1 - self.n_taps:
                            self._pos + self.capacity + 1]
        traj = plan.w_rev @ window
        if C is not None:
            traj += C @ self.forecaster.x
        hi = plan.horizon_index
        return Prediction(tk, float(plan.horizons_s[hi]), float(traj[hi]), float(std[hi]),
                          plan.horizons_s, traj, std, VALID, plan.method)
