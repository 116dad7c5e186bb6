"""The engine's output of one grid instant: a valid :class:`~.config.Prediction`, or a
refilling one (NaN values)."""

from __future__ import annotations

import math

import numpy as np

from .config import REFILLING, VALID, Prediction
from .plan import Derived, Plan


def refilling_prediction(tk: float, plan: Plan) -> Prediction:
    """The prediction of a grid instant without a valid one: NaN values (heave too)."""
    nan = np.full(plan.horizons_s.size, np.nan)
    heave = (math.nan, math.nan, nan.copy(), nan.copy(), nan.copy()) if plan.heave else ()
    return Prediction(tk, float(plan.horizons_s[plan.horizon_index]), math.nan, math.nan,
                      plan.horizons_s, nan, nan.copy(), REFILLING, plan.method, *heave)


def valid_prediction(tk: float, d: Derived, traj: np.ndarray, std: np.ndarray,
                     z: np.ndarray | None, z_std: np.ndarray | None = None) -> Prediction:
    """The prediction of grid instant tk: pitch ``traj`` with ``std``, heave ``z`` (or None)
    with ``z_std`` (default the analytic ``d.heave_std``)."""
    plan = d.plan
    hi = plan.horizon_index
    pred = Prediction(tk, float(plan.horizons_s[hi]), float(traj[hi]), float(std[hi]),
                      plan.horizons_s, traj, std, VALID, plan.method)
    if z is not None:
        z_std = d.heave_std if z_std is None else z_std
        pred.heave_m, pred.heave_std_m = float(z[hi]), float(z_std[hi])
        pred.heave_trajectory_m, pred.heave_trajectory_std_m = z, z_std
        pred.pitch_heave_cov = d.error.heave_pitch_cov
        pred.analytic_error, pred.rate_error = d.error, d.rate_error
        pred.error_correlation = d.correlation
    return pred


def published_heave_pitch_cov(pred: Prediction) -> np.ndarray:
    """The heave-pitch error covariance of ``pred``'s published stds (m rad): the measured
    one if the method has it, else the analytic one scaled by sqrt(published / analytic) of
    each motion whose published variance is the smaller (the correlation coefficient kept;
    a larger one is excess error taken as independent of the other motion's)."""
    if pred.measured_pitch_heave_cov is not None:
        return pred.measured_pitch_heave_cov
    n = pred.horizons_s.size
    cov = pred.pitch_heave_cov if pred.pitch_heave_cov is not None else np.full(n, np.nan)
    a = pred.analytic_error
    if a is not None:
        with np.errstate(invalid="ignore", divide="ignore"):
            ratios = (pred.trajectory_std_rad**2 / a.pitch_var,
                      pred.heave_trajectory_std_m**2 / a.heave_var)
        for rt in ratios:
            shrunk = rt < 1.0 - 1e-9  # (the published std of an analytic one rounds to it)
            cov = np.where(shrunk, cov * np.sqrt(np.clip(rt, 0.0, 1.0)), cov)
    return cov


def warm_prediction(plan: Plan, warm, buffer, residuals, counters: dict, tk: float, k: int,
                    m: int) -> Prediction:
    """Kernel on the newest m samples, the rest of K in the std (warm_start.py); pitch
    only (no heave, so no deck forecast, until tau_e is buffered)."""
    d, var, inline = warm.derived(plan, m, buffer.filled)
    counters["inline_derivations"] += inline
    traj = d.plan.w_rev @ buffer.newest(m)
    residuals.forget(k)  # not scored: the online skill describes the full predictor
    std = residuals.published_std(var, np.sqrt(var))
    counters["warm_predictions"] += 1
    hi = plan.horizon_index
    return Prediction(tk, float(plan.horizons_s[hi]), float(traj[hi]), float(std[hi]),
                      plan.horizons_s, traj, std, VALID, plan.method)
