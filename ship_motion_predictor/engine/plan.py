"""The weight matrices of Eqs. (35)-(39) on the grid, and the analytic error covariance.

A :class:`Plan` depends on the kernels (K_theta, optionally K_z), grid, horizon and method
only; :func:`derive` combines it with a wave model and the record's :class:`RecordStatistics`
into the matrices the data path applies (:class:`Derived`).  All functions here are pure.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import numpy as np

from .config import FORECAST_METHODS, MotionCovariance, StreamingConfig
from .horizon_correlation import CHANNELS, HorizonCorrelation
from .wave_forecast import autocovariance, noise_floor_variance


@dataclass
class Plan:
    """Everything that depends on the kernel, grid, horizon and method (swapped atomically)."""

    method: str
    horizon_index: int
    horizons_s: np.ndarray
    w_rev: np.ndarray  #: (n_h, N) past weights K(h dt + j dt) dt, Eq. (39); column N-1 = lag 0
    w_fore: np.ndarray  #: (n_h, n_w) forecast weights on leads 1..n_w (masked s >= 0, m <= T_w)
    w_future: np.ndarray  #: (n_h, L) all kernel weights on future leads 1..L (s = T - m dt)
    w_tail: np.ndarray  #: (n_h, n_tail) weights beyond tau_e (Eq. 37)
    kernel: object
    serial: int = field(default_factory=itertools.count().__next__)
    heave: Plan | None = None  #: the same matrices of K_z (None: pitch only)


def build_plan(kernel: Callable, config: StreamingConfig, n_fine: int,
               heave_kernel: Callable | None = None) -> Plan:
    """Sample K(t) once on the grid and cut the weight matrices (Hankel in h + j); with
    ``heave_kernel`` the heave matrices too (``Plan.heave``)."""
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
    if config.method in FORECAST_METHODS and n_fine > 0:
        reach = h + (n_nc if config.forecast_noncausal else 0)
        w_fore = np.where(mf <= reach, kat(np.maximum(h - mf, lo + 1)), 0.0)
    else:
        w_fore = np.zeros((n_h, max(n_fine, 0)))
    plan = Plan(config.method, int(round(config.horizon_s / dt)), np.arange(n_h) * dt,
                np.ascontiguousarray(w_past[:, ::-1]), w_fore, w_future, w_tail, kernel)
    if heave_kernel is not None:
        nc = config.forecast_noncausal or config.heave_forecast_noncausal
        plan.heave = build_plan(heave_kernel, replace(config, forecast_noncausal=nc), n_fine)
    return plan


@dataclass
class RecordStatistics:
    """What the analytic variance is computed from, taken on the recent grid record."""

    autocovariance: np.ndarray  #: r[0..max_lag], m^2
    noise_variance: float  #: probe noise variance (spectrum floor), m^2


def record_statistics(data: np.ndarray, max_lag: int, dt: float,
                      band_hz: float) -> RecordStatistics:
    """Autocovariance and probe noise variance of a grid record (pure)."""
    return RecordStatistics(autocovariance(data, max_lag), noise_floor_variance(data, dt, band_hz))


@dataclass
class ErrorWeights:
    """The weight rows (per horizon) the prediction error is linear in: on the future true
    elevation (``future``; ``beyond`` the part the wave forecast does not cover, hybrid),
    beyond tau_e (``tail``), on the probe noise (``rev``), and the full causal kernel
    (``full``, for the model-variance floor)."""

    future: np.ndarray
    beyond: np.ndarray | None
    tail: np.ndarray
    rev: np.ndarray
    full: np.ndarray

    def rate(self, dt: float) -> ErrorWeights:
        """The weights of the error's rate d/dh (the deck velocities' finite differences:
        np.gradient along the horizons, second order at the ends)."""
        def d(w):
            if w is None or w.shape[0] < 2:
                return None if w is None else np.zeros_like(w)
            return np.gradient(w, dt, axis=0, edge_order=2 if w.shape[0] >= 3 else 1)
        return ErrorWeights(d(self.future), d(self.beyond), d(self.tail), d(self.rev),
                            d(self.full))


@dataclass
class ErrorMatrices:
    """Second moments the error covariance is a form of (m^2): R of the true elevation on
    the future leads, S of the wave forecast's error (None: no forecast), R on the tail."""

    R: np.ndarray
    S: np.ndarray | None
    R_tail: np.ndarray
    noise_var: float


def error_weights(plan: Plan, error_cov: np.ndarray | None) -> ErrorWeights:
    """:class:`ErrorWeights` of a plan (``beyond`` only for the hybrid with a wave model)."""
    L = plan.w_future.shape[1]
    wf = plan.w_future
    wb = None
    if plan.method in FORECAST_METHODS and error_cov is not None and plan.w_fore.shape[1] > 0:
        n_w = plan.w_fore.shape[1]
        covered = np.zeros_like(wf, dtype=bool)
        covered[:, :n_w] = plan.w_fore[:, :n_w] != 0.0
        wb = np.where(covered, 0.0, wf)
    w_all = np.concatenate([wf[:, ::-1], plan.w_rev[:, ::-1]], axis=1)[:, :L]
    return ErrorWeights(wf, wb, plan.w_tail, plan.w_rev, w_all)


def error_matrices(plan: Plan, acov: np.ndarray, noise_var: float,
                   error_cov: np.ndarray | None) -> ErrorMatrices:
    """The Toeplitz autocovariance of the true elevation (lag 0 less the noise) and the
    forecast-error covariance, on the plan's future leads and tail."""
    L = plan.w_future.shape[1]
    n_tail = plan.w_tail.shape[1]
    n_lag = max(L, n_tail)
    r = np.zeros(n_lag)
    r[:min(n_lag, acov.size)] = acov[:n_lag]
    r_sig = r.copy()
    r_sig[0] = max(r[0] - noise_var, 0.0)  # autocovariance of the true elevation
    idx = np.abs(np.arange(L)[:, None] - np.arange(L)[None, :])
    S = None
    if plan.method in FORECAST_METHODS and error_cov is not None and plan.w_fore.shape[1] > 0:
        n_s = min(error_cov.shape[0], L)
        S = np.zeros((L, L))
        S[:n_s, :n_s] = error_cov[:n_s, :n_s]
    idx_t = np.abs(np.arange(n_tail)[:, None] - np.arange(n_tail)[None, :])
    return ErrorMatrices(r_sig[idx], S, r_sig[idx_t], noise_var)


def _form(a: np.ndarray, M: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise bilinear forms a[h] M b[h]'."""
    return np.sum((a @ M) * b, axis=1)


def error_covariance(a: ErrorWeights, b: ErrorWeights, m: ErrorMatrices,
                     config: StreamingConfig) -> np.ndarray:
    """Per-horizon error covariance of two weight sets (a is b: the variance;
    docs/how_it_works.md, "The standard deviation"):
    a_f' S b_f + a_b' (R - S) b_b + a_tail' R b_tail + r_noise a.b + floor.

    The variance clamps the beyond-forecast term at 0 and adds the floor (fraction x model
    std)^2 + std_floor^2; a cross covariance has neither (the two transfer functions' errors
    are taken as independent).
    """
    same = a is b
    if m.S is not None:
        v_fore = _form(a.future, m.S, b.future)
        v_beyond = _form(a.beyond, m.R - m.S, b.beyond)
        var = v_fore + (np.maximum(v_beyond, 0.0) if same else v_beyond)
    else:
        var = _form(a.future, m.R, b.future)
    var = var + _form(a.tail, m.R_tail, b.tail)
    var = var + m.noise_var * np.sum(a.rev * b.rev, axis=1)
    if same:
        model, floor = floor_terms(a, m, config)
        var = var + model + floor
    return var


def floor_terms(a: ErrorWeights, m: ErrorMatrices, config: StreamingConfig) -> tuple:
    """The variance floor's two terms: (fraction x model std)^2 (the model variance that of
    the full causal kernel on the true elevation) and std_floor^2."""
    model_var = float(a.full[0] @ m.R @ a.full[0])
    return (config.model_error_fraction ** 2) * model_var, config.std_floor_rad ** 2


def prediction_variance(plan: Plan, acov: np.ndarray, noise_var: float,
                        error_cov: np.ndarray | None, config: StreamingConfig) -> np.ndarray:
    """Per-horizon error variance (rad^2 for pitch, m^2 for heave):
    w_f' S w_f + w_b' (R - S) w_b + w_tail' R w_tail + r_noise |W|^2 + floor."""
    w = error_weights(plan, error_cov)
    return error_covariance(w, w, error_matrices(plan, acov, noise_var, error_cov), config)


def motion_covariance(pitch: ErrorWeights, heave: ErrorWeights, m: ErrorMatrices,
                      config: StreamingConfig,
                      pitch_var: np.ndarray | None = None) -> MotionCovariance:
    """The joint (heave, pitch) error covariance per horizon; the cross term a' M b within
    the Cauchy-Schwarz bound (so each 2 x 2 matrix is one)."""
    vp = error_covariance(pitch, pitch, m, config) if pitch_var is None else pitch_var
    vz = error_covariance(heave, heave, m, config)
    bound = np.sqrt(vp * vz)
    cov = np.clip(error_covariance(heave, pitch, m, config), -bound, bound)
    return MotionCovariance(vz, vp, cov)


@dataclass
class Derived:
    """The matrices the data path applies: one plan x one wave model x one set of statistics."""

    plan: Plan
    model: object  #: wave model the forecast term uses (None: ``kernel`` or none yet)
    stats: RecordStatistics  #: the statistics the variance was computed from
    C: np.ndarray | None  #: (n_h, p) = w_fore @ model.gain
    std: np.ndarray  #: (n_h,) analytic std, rad
    var: np.ndarray  #: (n_h,) analytic variance, rad^2
    heave_C: np.ndarray | None = None  #: as C for K_z (hybrid with heave)
    heave_std: np.ndarray | None = None  #: (n_h,) analytic heave std, m
    error: MotionCovariance | None = None  #: analytic joint error covariance (with heave)
    rate_error: MotionCovariance | None = None  #: the same of the rates d/dh
    correlation: HorizonCorrelation | None = None  #: the errors across horizons (lazy)

    def apply(self, window: np.ndarray, state: np.ndarray | None):
        """The data path's mat-vecs: theta = W window (+ C x, the hybrid's forecast state) and
        z alike with K_z's matrices (None without heave); (n_h,) each."""
        traj = self.plan.w_rev @ window
        if self.C is not None:
            traj += self.C @ state
        hp = self.plan.heave
        if hp is None:
            return traj, None
        z = hp.w_rev @ window
        if self.heave_C is not None:
            z += self.heave_C @ state
        return traj, z


def derive(plan: Plan, model, stats: RecordStatistics, config: StreamingConfig) -> Derived:
    """Combine a plan with a wave model and statistics (pure)."""
    C = plan.w_fore @ model.gain if model is not None else None
    error_cov = model.error_cov if model is not None else None
    m = error_matrices(plan, stats.autocovariance, stats.noise_variance, error_cov)
    wp = error_weights(plan, error_cov)
    var = error_covariance(wp, wp, m, config)
    d = Derived(plan, model, stats, C, np.sqrt(var), var)
    hp = plan.heave
    if hp is not None:
        wz = error_weights(hp, error_cov)
        d.heave_C = hp.w_fore @ model.gain if model is not None else None
        d.error = motion_covariance(wp, wz, m, config, pitch_var=var)
        d.heave_std = np.sqrt(d.error.heave_var)
        dt = config.grid_dt_s
        rp, rz = wp.rate(dt), wz.rate(dt)
        d.rate_error = motion_covariance(rp, rz, m, config)
        weights = dict(zip(CHANNELS, (wz, wp, rz, rp)))
        d.correlation = HorizonCorrelation(
            weights, m, {c: sum(floor_terms(w, m, config)) for c, w in weights.items()},
            plan.horizons_s.size, dt)
        if config.window_correlation:
            d.correlation.build()
    return d
