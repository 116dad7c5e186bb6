"""Predictions from less than tau_e of probe history (cold start, and after a long gap).

With m < N = tau_e / dt grid samples buffered, the truncated kernel of Eq. (39) runs on the
newest m taps and the rest of K (lags m dt .. tau_e and beyond) counts as tail in the error
variance, the same model as for the full kernel (plan.prediction_variance); there is no wave
forecast yet (the AR model needs ``min_fit_s``).  m moves in levels of ``WARM_STEP_S`` from
``min_history_s``, each level's plan cut from the full plan (no new kernel evaluation).

Each level's statistics and variances are a background job (:func:`run_warm_job`) on the
history buffered ``WARM_LEAD_S`` (at least D) before the level starts, applied when it starts,
so the data path never derives inline (docs/how_it_works.md, "Cold start").

The std adds the heave compensator's settling error while the stream is young.  A stream is
taken to start with a cold start of the wave sensor (``sensor_age_s`` = its warm-up, 12 s:
the first settled /wave_height).  Until its blend (45 s), the sensor's displacement is the
double integral of a_z minus the least-squares quadratic fitted since the filter start
(sensor/cold_start.py); the quadratic also absorbs the part of the CG heave that projects on
it, so the error of a sample at sensor age tau is e(tau) = -h(tau)' z over [0, tau], h the hat
row of the fit.  The CG heave's autocovariance is the wave's through the heave kernel K_z
(S_z = |H_z|^2 S_eta; without K_z the wave's own, an upper bound: a heave RAO <= 1).  A
prediction's extra error is sum_i w_i e_i = u' z with u = sum_i w_i h_i, variance u' R u (all
samples share one heave record, so their errors are correlated, all of it counted).
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .config import StreamingConfig
from .plan import Derived, Plan, RecordStatistics, derive, record_statistics
from .wave_forecast import autocovariance

WARM_STEP_S = 12.0  #: history levels of the warm start, s (each one background job)
SENSOR_BLEND_S = 45.0  #: sensor/cold_start.py ColdStart blend_s[0]: the quadratic stage ends
SETTLING_TABLE_S = 1.0  #: the settling variance is tabulated per level every this many s
WARM_LEAD_S = 3.0  #: a level's job is submitted this long before the level starts (>= D)


def warm_plan(plan: Plan, m: int) -> Plan:
    """The kernel-only plan on the newest m of the plan's N taps (the others join the tail)."""
    n = plan.w_rev.shape[1]
    return replace(plan, method="kernel", heave=None, w_rev=plan.w_rev[:, n - m:],
                   w_fore=np.zeros((plan.w_rev.shape[0], 0)),
                   w_tail=np.hstack([plan.w_rev[:, :n - m][:, ::-1], plan.w_tail]))


def settling_weights(w_rev: np.ndarray, age0: int, first: int, scale: float) -> np.ndarray:
    """u = sum_i w_i h_i on the sensor samples 0..n_s-1 since the filter start (n_h, n_s).

    ``w_rev`` (n_h, m): the weights on the window, oldest first; the window's oldest sample
    has sensor age ``age0 + first`` grid steps.  h_i = P_i (P_i' P_i)^-1 p(tau_i), the hat row
    of the quadratic c0 + c1 tau + c2 tau^2 fitted on samples 0..a_i (a_i = the age of sample
    i, in steps; ``scale`` = steps per unit of the scaled tau).  With G_i = (P_i'P_i)^-1 and
    c(s) = sum_{i: a_i >= s} w_i G_i p(a_i), u[s] = p(s)' c(s): one reverse cumulative sum.
    """
    n_h, m = w_rev.shape
    ages = age0 + first + np.arange(m)
    n_s = int(ages[-1]) + 1
    s = np.arange(n_s) / scale
    p_all = np.stack([np.ones(n_s), s, s * s], axis=1)  # (n_s, 3)
    # P_i'P_i = sum_{s <= a_i} p(s) p(s)': prefix sums of the outer products
    outer = np.cumsum(p_all[:, :, None] * p_all[:, None, :], axis=0)
    g = np.linalg.inv(outer[ages])  # (m, 3, 3)
    gp = np.einsum("ijk,ik->ij", g, p_all[ages])  # (m, 3): G_i p(a_i)
    contrib = w_rev[:, :, None] * gp[None, :, :]  # (n_h, m, 3)
    c_at = np.cumsum(contrib[:, ::-1], axis=1)[:, ::-1]  # sum over i' >= i
    # c(s) for s in (a_{i-1}, a_i] is c_at[:, i]; s <= a_0 takes c_at[:, 0]
    idx = np.clip(np.searchsorted(ages, np.arange(n_s)), 0, m - 1)
    return np.einsum("hsk,sk->hs", c_at[:, idx], p_all)


def settling_variance(w_rev: np.ndarray, age0: int, first: int, R: np.ndarray,
                      scale: float) -> np.ndarray:
    """Per-horizon variance u' R u of the sensor's settling error (module docstring); ``R``
    the Toeplitz autocovariance of the CG heave on at least the sensor samples u covers."""
    u = settling_weights(w_rev, age0, first, scale)
    n_s = u.shape[1]
    return np.maximum(np.sum((u @ R[:n_s, :n_s]) * u, axis=1), 0.0)


def heave_autocovariance(acov: np.ndarray, heave: Plan | None, n: int) -> np.ndarray:
    """r_z[0..n-1] of z = K_z * eta from the wave's r (zero beyond its length); without K_z
    the wave's own."""
    r = np.zeros(n)
    if heave is None:
        r[:min(n, acov.size)] = acov[:n]
        return r
    k = np.concatenate([heave.w_future[0][::-1], heave.w_rev[0][::-1], heave.w_tail[0]])
    c = np.correlate(k, k, "full")  # c[d + K - 1] = sum_a k_a k_{a+d}, d = -(K-1)..K-1
    lk = k.size - 1
    n_r = min(acov.size, n + lk)
    r_sym = np.concatenate([acov[1:n_r][::-1], acov[:n_r]])  # lags -(n_r-1)..n_r-1
    full = np.convolve(r_sym, c)  # lag l at index l + (n_r - 1) + lk
    out = full[n_r - 1 + lk:n_r - 1 + lk + n]
    r[:out.size] = out
    return r


@dataclass
class WarmJob:
    """Snapshot for one level: the buffered history (oldest first) at submission."""

    data: np.ndarray
    plan: Plan  #: the full plan (the level's plan is cut from it)
    m: int  #: the level (taps)
    start: int  #: grid samples buffered when the level starts (= m)
    end: int  #: ... and when the next level (or tau_e) takes over
    config: StreamingConfig
    stats_lag: int


@dataclass
class WarmLevel:
    """A level's derived matrices and its settling variance by fill (the job's result)."""

    m: int
    plan_serial: int
    stats: RecordStatistics
    derived: Derived
    fills: np.ndarray  #: table fills (grid samples buffered), ascending
    settling_var: np.ndarray  #: (len(fills), n_h) extra variance from each fill on


def run_warm_job(job: WarmJob) -> WarmLevel:
    """The level's statistics (on the history so far), derived matrices and settling table."""
    c = job.config
    dt = c.grid_dt_s
    wp = warm_plan(job.plan, job.m)
    lag = max(job.stats_lag, wp.w_tail.shape[1])  # the level's longer tail
    stats = record_statistics(job.data, lag, dt, c.wave.noise_band_hz)
    derived = derive(wp, None, stats, c)
    step = max(1, int(round(SETTLING_TABLE_S / dt)))
    fills = np.arange(job.start, job.end, step)
    n_h = wp.w_rev.shape[0]
    table = np.zeros((fills.size, n_h))
    if c.sensor_age_s is not None:
        age0 = int(round(c.sensor_age_s / dt))
        blend = int(round(SENSOR_BLEND_S / dt))
        acov = autocovariance(job.data, job.data.size)
        acov[0] = max(acov[0] - stats.noise_variance, 0.0)  # of the elevation, not the noise
        from scipy.linalg import toeplitz  # here: the engine imports without scipy

        R = toeplitz(heave_autocovariance(acov, job.plan.heave, age0 + job.end))
        for row, fill in enumerate(fills):
            if age0 + fill - job.m > blend:
                break  # the whole window is past the quadratic stage
            table[row] = settling_variance(wp.w_rev, age0, fill - job.m, R, 100.0 / dt)
    return WarmLevel(job.m, job.plan.serial, stats, derived, fills, table)


class WarmStart:
    """The warm-start levels of the current stream: which job is due when, and the installed
    results (a level predicts once its job is applied)."""

    def __init__(self, config: StreamingConfig, n_taps: int, delay: int):
        """``delay``: the schedule's D (grid steps); a level's job leads it by ``lead``."""
        dt = config.grid_dt_s
        lo = n_taps if config.min_history_s is None else int(round(config.min_history_s / dt))
        step = max(1, int(round(WARM_STEP_S / dt)))
        self.levels = list(range(max(1, lo), n_taps, step))
        self.n_min = self.levels[0] if self.levels else n_taps
        self.n_taps = n_taps
        self.lead = max(delay, int(round(WARM_LEAD_S / dt)))
        self.config = config
        self.reset()

    def reset(self) -> None:
        """A new stream: no level installed."""
        self.installed: dict[int, WarmLevel] = {}

    def job_due(self, plan: Plan, filled: int, history, stats_lag: int) -> WarmJob | None:
        """The job to submit with ``filled`` grid samples buffered (its level starts
        ``lead`` samples later: submit it with that delay), if any; ``history(n)`` gives the
        newest n samples."""
        for i, m in enumerate(self.levels):
            if filled == max(1, m - self.lead):
                end = self.levels[i + 1] if i + 1 < len(self.levels) else self.n_taps
                return WarmJob(history(filled).copy(), plan, m, m, end, self.config,
                               stats_lag)
        return None

    def install(self, level: WarmLevel) -> None:
        self.installed[level.m] = level

    def level(self, filled: int) -> int | None:
        """The history (samples) a warm prediction uses with ``filled`` buffered, if any."""
        usable = [m for m in self.levels if m <= filled and m in self.installed]
        return usable[-1] if usable else None

    def derived(self, plan: Plan, m: int, filled: int) -> tuple[Derived, np.ndarray, bool]:
        """The level's derived matrices, its variance with the settling term at ``filled``,
        and whether they had to be derived inline (the plan changed since the job)."""
        lv = self.installed[m]
        inline = lv.plan_serial != plan.serial
        if inline:  # reconfigured since the job: derive the level for the new plan now (the
            # settling table stays the old plan's: a horizon change moves it little)
            lv = self.installed[m] = replace(
                lv, plan_serial=plan.serial,
                derived=derive(warm_plan(plan, m), None, lv.stats, self.config))
        row = max(0, int(np.searchsorted(lv.fills, filled, side="right")) - 1)
        return lv.derived, lv.derived.var + lv.settling_var[row], inline
