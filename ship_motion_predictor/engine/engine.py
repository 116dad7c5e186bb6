"""The streaming pitch (and heave) predictor: the parts composed, one grid step at a time.

Per grid instant t the engine emits theta(t + h dt), h = 0..n_h-1 (rad, bow-down +), and with
a heave kernel K_z the heave z(t + h dt) (m, up) from the same probe window and forecast:
``kernel`` applies Kaplan's truncated kernel, Eq. (39); ``hybrid`` adds the kernel part
[0, T) applied to the Kalman wave forecast (Kaplan's last section); ``adaptive`` corrects the
hybrid's pitch online from the measured pitch, and its heave from the measured heave
(:mod:`.adaptive_motions`, each std from its own errors).  Otherwise each std is the analytic
one (:func:`.plan.prediction_variance`) plus the model-error term learnt from the measured
pitch, or heave (:mod:`.motion_residuals`); docs/how_it_works.md.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import replace

import numpy as np

from ..physics.kernel import shared_phasors
from . import kernel_swap as ks
from .adaptive import AdaptiveCorrection
from .adaptive_motions import AdaptiveMotions
from .background import BackgroundSchedule
from .background_work import BackgroundWork, stats_lag
from .config import COUNTER_NAMES, FORECAST_METHODS, REFILLING, VALID, Prediction, StreamingConfig
from .grid_buffer import GridBuffer
from .input_gate import CountedStamps, InputGate, PitchGate
from .motion_residuals import MotionResiduals
from .plan import RecordStatistics, build_plan, derive
from .predictions import refilling_prediction, valid_prediction, warm_prediction
from .radar_method import RadarMethod
from .ship_conditions import COUNTERS as FOLLOW_COUNTERS
from .ship_conditions import Conditions, ConditionsFollower
from .status import EngineStatus, OnlineSkill, engine_status
from .warm_start import WarmStart, run_warm_job
from .wave_forecast import KalmanWaveForecaster


class StreamingPredictor:
    """Sample-by-sample predictor; ``push(stamp_s, eta_m)`` -> list of :class:`Prediction`.

    ``kernel``: K_theta (a :class:`~..physics.kernel.MotionKernel` or any callable, rad/m/s);
    ``heave_kernel``: K_z (m/m/s; None: pitch only).  Memory is fixed at construction.
    ``runner`` executes the background jobs (:class:`~.background.SynchronousRunner` by
    default, :class:`~.background.ThreadedRunner` in the node); the numbers do not depend on it.
    ``follower`` with ``kernels_for`` (Conditions -> (K_theta, K_z)): the kernel follows the
    measured speed and heading (:meth:`push_speed`, :meth:`push_yaw`), rebuilt by jobs on
    ``kernel_runner`` (default: ``runner``) swapped in on the schedule (:mod:`.kernel_swap`).
    """

    def __init__(self, kernel: Callable, config: StreamingConfig | None = None, runner=None,
                 heave_kernel: Callable | None = None, follower: ConditionsFollower | None = None,
                 kernels_for: Callable[[Conditions], tuple] | None = None, kernel_runner=None,
                 transfer_function=None):
        c = config or StreamingConfig()
        radar_on = c.method == "radar"  # its probe path is ``adaptive`` (radar_method.py)
        self.config = c = replace(c, method="adaptive") if radar_on else c
        self.dt = c.grid_dt_s
        self.n_taps = int(round(c.effective_length_s / self.dt))
        self.n_h = int(round(c.max_horizon_s / self.dt)) + 1
        n_cov = self.n_h - 1 + int(round(c.noncausal_span_s / self.dt))
        self.forecaster = KalmanWaveForecaster(self.dt, c.wave, n_cov=n_cov, defer_refits=True)
        stats_samples = max(int(round(c.wave.fit_window_s / self.dt)), self.n_taps)
        self.capacity = max(self.n_taps, self.forecaster.history_needed, stats_samples)
        self.counters = {name: 0 for name in COUNTER_NAMES + FOLLOW_COUNTERS}
        self.follower, self.kernels_for, self.kernel_runner = follower, kernels_for, kernel_runner
        if follower is not None:
            follower.use_counters(self.counters)
        self.buffer = GridBuffer(self.capacity)
        self.gate = InputGate(c, self.capacity, self.counters, self._restart)
        self.wave_stamps = CountedStamps(c, self.counters, "stamp_outliers", "stamps_repaired")
        self.pitch_stamps = CountedStamps(c, self.counters, "pitch_stamp_outliers",
                                          "pitch_stamps_repaired")
        self.pitch_gate = PitchGate(c, self.counters)
        self.schedule = BackgroundSchedule(
            runner, max(1, int(round(c.background_delay_s / self.dt))), self.counters)
        self.residuals = MotionResiduals(c, self.n_h, self.counters, self._grid_pitch)
        self.corrections = AdaptiveMotions(self.dt, self.n_taps, self.n_h,
                                           self.forecaster.n_fine, c.adaptive, self.schedule.runner)
        with shared_phasors():  # K_theta, K_z and the adaptive kernels on one grid
            self._plan = build_plan(kernel, c, self.forecaster.n_fine, heave_kernel)
            self.corrections.set(self._plan)
        self.warm = WarmStart(c, self.n_taps, self.schedule.delay)
        self.work = BackgroundWork(self.schedule, self.forecaster, self.buffer, self.gate.spike,
                                   self.warm, stats_samples,
                                   max(1, int(round(c.stats_interval_s / self.dt))),
                                   self._swap_kernels, lambda res: self.radar.install(res))
        self.radar = RadarMethod.of(c.radar, kernel, transfer_function, self.dt, self.n_h,
                                    self.counters, self.schedule) if radar_on else None
        self.residuals.heave.on_grid_pitch = self._grid_heave
        self._grid_t = float("nan")
        self._restart()

    def _restart(self) -> None:
        """A new stream (start, long gap): empty buffer, no statistics, a fresh forecaster."""
        self.buffer.clear()
        self.work.new_stream()
        self.warm.reset()  # the warm start keeps its own statistics (background jobs)
        self._reset_forecaster()
        self.corrections.reset_stream()  # what they learnt stays

    @property
    def adaptive(self) -> AdaptiveCorrection | None:
        """The pitch correction of method ``adaptive`` (None for the others)."""
        return self.corrections.pitch

    def _grid_pitch(self, k: int, pitch_rad: float, _error_var: float) -> None:
        if self.adaptive is not None:
            self.adaptive.push_pitch(k, pitch_rad)
        if self.radar is not None:
            self.radar.grid_pitch(k, pitch_rad)

    def _grid_heave(self, k: int, heave_m: float, error_var_m2: float) -> None:
        self.corrections.push_heave(k, heave_m, error_var_m2)
        if self.radar is not None:  # for the radar's blend
            self.radar.grid_heave(k, heave_m, error_var_m2)

    def _reset_forecaster(self) -> None:
        self.forecaster.reset()
        self.work.new_forecaster()

    def push_radar(self, scan) -> None:
        """A validated wave-radar scan (RadarScan; method ``radar`` only, radar_method.py)."""
        if self.radar is not None:
            self.radar.push_scan(scan)

    # ------------------------------------------------------------- state
    @property
    def validity(self) -> str:
        return VALID if self._ready() or self._warm_level() else REFILLING

    @property
    def method(self) -> str:
        return "radar" if self.radar is not None else self._plan.method

    @property
    def horizons_s(self) -> np.ndarray:
        return self._plan.horizons_s

    @property
    def kernel(self) -> Callable:
        return self._plan.kernel

    @property
    def heave_kernel(self) -> Callable | None:
        return self._plan.heave.kernel if self._plan.heave is not None else None

    @property
    def input_interval_s(self) -> float | None:
        return self.gate.interval

    @property
    def runner(self):
        return self.schedule.runner

    @property
    def stats(self) -> RecordStatistics | None:
        """The record statistics in use (None until tau_e is buffered)."""
        return self.work.stats

    @property
    def stats_version(self) -> int:
        """+1 whenever new record statistics are installed."""
        return self.work.stats_version

    def history(self, n: int) -> np.ndarray:
        """The newest min(n, buffered) grid samples (m), oldest first (a view: do not modify)."""
        return self.buffer.newest(n)

    def memory_elements(self) -> int:
        """Floats held by the ring buffer and forecaster filters (constant over time)."""
        return self.buffer.ring.size + sum(kf.x.size + kf.P.size
                                           for kf in self.forecaster._filters)

    def status(self) -> EngineStatus:
        """State, counters and the online skill at the configured horizon (cheap)."""
        return engine_status(self)

    def online_skill(self, pending: bool = True) -> OnlineSkill:
        """Running (EW) scores per horizon from :meth:`push_pitch`, NaN where none yet;
        ``pending=False``: only the scores folded so far (independent of how pitch and waves
        interleave, like the std; cheap)."""
        return self.residuals.online_skill(self._plan.horizons_s, pending)

    # ------------------------------------------------- replacing an engine
    def use_runner(self, runner, kernel_runner=None) -> None:
        """Run the background jobs submitted from now on with ``runner`` (kernel builds with
        ``kernel_runner``, default ``runner``)."""
        self.schedule.runner = runner
        self.kernel_runner = kernel_runner
        self.corrections.use_runner(runner)

    def continue_from(self, previous: StreamingPredictor) -> None:
        """Take over the counters of the engine this one replaces (one set over a node's
        life; the swap counts as a reconfiguration) and what its adaptive correction learnt
        (all of it for the same sampled kernel, else ``ks.ADAPTIVE_CARRY`` of the evidence)."""
        self.counters.clear()
        self.counters.update(previous.counters)
        self.counters["reconfigurations"] += 1
        same = np.array_equal(self._plan.w_rev, previous._plan.w_rev)
        self.corrections.adopt(previous.corrections, 1.0 if same else ks.ADAPTIVE_CARRY)

    def reconfigure(self, kernel: Callable | None = None, horizon_s: float | None = None,
                    method: str | None = None, heave_kernel: Callable | None = None) -> None:
        """Change the kernel (e.g. new speed), horizon or method; precomputed, then swapped.
        ``heave_kernel`` (K_z) is kept unless ``kernel`` alone is given (it was for other
        conditions).  Jobs in flight computed their derived matrices for the old plan; the
        data path recomputes them when such a job is applied (``inline_derivations``).
        """
        c = self.config
        new_cfg = replace(c, horizon_s=c.horizon_s if horizon_s is None else float(horizon_s),
                          method=c.method if method is None else method)
        if heave_kernel is None and kernel is None:
            heave_kernel = self.heave_kernel
        plan = build_plan(kernel if kernel is not None else self._plan.kernel, new_cfg,
                          self.forecaster.n_fine, heave_kernel)
        switching_on = (plan.method in FORECAST_METHODS
                        and self._plan.method not in FORECAST_METHODS)
        derived = None
        if self.stats is not None and not switching_on:
            derived = derive(plan, self.work.model_for(plan), self.stats, new_cfg)
        if kernel is not None or plan.method != self._plan.method:
            self.residuals.reset()  # earlier predictions no longer describe this predictor
        self.config = new_cfg
        self._plan, self.work.derived = plan, derived
        self.corrections.set(plan, kernel_changed=kernel is not None)
        if switching_on:
            self._reset_forecaster()
        self.counters["reconfigurations"] += 1

    # ----------------------------------------------------------- data path
    def push(self, stamp_s: float, eta_m: float, now_s: float | None = None) -> list[Prediction]:
        """Take one stamped probe sample (s, m); return the predictions of the grid steps it
        completed.

        ``now_s``: the receiver's clock at arrival, optional evidence for the stamps' time
        line (:class:`~..stamps.StampGuard`); the node and the offline paths pass none (a sim
        /clock at 20x runs seconds ahead of queued samples), so both decide alike.  Held
        samples released with this one (repaired into the gap they left, or at a confirmed
        jump) enter the record as ordinary samples, before it; the predictions of the grid
        steps they complete are made (and scored later) but not returned: they are for
        instants already past, and what is returned is published."""
        held = self.wave_stamps.admit(stamp_s, eta_m, now_s)
        if self.wave_stamps.restarted:  # the stream was re-based: a new stream
            self.gate.reset()
            self._restart()
        for s in held[:-1]:
            for tk, v in self.gate.accept(*s):
                self._grid_sample(tk, v)
        return [self._grid_sample(tk, v) for s in held[-1:] for tk, v in self.gate.accept(*s)]

    def restart_streams(self) -> None:
        """The receiver's clock was reset (e.g. /clock jumped back under sim time): the wave
        and pitch streams start afresh, their next stamps the new reference."""
        for guard in (self.wave_stamps, self.pitch_stamps):
            guard.guard.reset()
        self.counters["stamp_restarts"] += 1
        self.gate.reset()
        self._restart()
        self.pitch_gate.last = None
        self.residuals.new_pitch_stream()
        if self.follower is not None:
            self.follower.new_streams()

    # ------------------------------------------------- followed conditions
    @property
    def last_grid_s(self) -> float:
        """The newest grid instant processed (s; NaN before the first)."""
        return self._grid_t

    def push_speed(self, stamp_s: float, speed_m_s: float) -> str | None:
        """Take a measured ship speed (s, m/s); None if taken, else why not (one line)."""
        f = self.follower
        return f.push_speed(stamp_s, speed_m_s, self._grid_t, self.config.stamp_outlier_s) \
            if f is not None else None

    def push_yaw(self, stamp_s: float, yaw_rad: float) -> str | None:
        """Take a measured ship yaw (s, rad ENU); None if taken, else why not (one line)."""
        f = self.follower
        return f.push_yaw(stamp_s, yaw_rad, self._grid_t, self.config.stamp_outlier_s) \
            if f is not None else None

    def _submit_kernels(self, cond, delay_s: float, built: ks.KernelSwap | None = None):
        """A kernel job for ``cond`` (or deriving ``built`` again), swapped ``delay_s`` on."""
        work, corr = self.work, self.corrections
        job = ks.KernelJob(cond, self.kernels_for, self.config, self.forecaster.n_fine,
                           work.model_for(self._plan), work.stats,
                           corr.matrices if corr.pitch is not None else None, built)
        self.schedule.submit(job, work.epochs(), ks.run_kernel_job,
                             max(1, int(round(delay_s / self.dt))), self.kernel_runner)

    def _swap_kernels(self, res: ks.KernelSwap) -> None:
        """Swap in a built kernel (data path: references only, see :mod:`.kernel_swap`)."""
        if res.error is not None:
            return self.follower.failed(res.error)
        if self.work.stats is not None and not self.work.matches(res.derived, res.plan):
            self.counters["kernel_rederived"] += 1  # a refit came in between: derive again
            return self._submit_kernels(res.conditions, self.config.background_delay_s, res)
        self._plan = plan = res.plan
        self.work.derived = res.derived
        self.corrections.swap(plan, ks.SWAP_CARRY, res.adaptive)
        self.residuals.discount(ks.RESIDUAL_CARRY)
        self.work.conditions_changed(int(round(ks.RECORD_AFTER_SWAP_S / self.dt)))
        self.follower.installed(res.conditions, self._grid_t)
        self.counters["reconfigurations"] += 1

    def push_pitch(self, stamp_s: float, pitch_rad: float, now_s: float | None = None) -> int:
        """Take one measured pitch sample (s, rad, bow-down +); returns the scores it made.

        It affects later stds (the model-error term), :meth:`online_skill` and, for
        ``adaptive``, the later predictions (never one made before the pitch's instant).
        Implausible pitch (:class:`~.input_gate.PitchGate`) is counted, never scored or learnt.
        """
        held = self.pitch_stamps.admit(stamp_s, pitch_rad, now_s)
        if self.pitch_stamps.restarted:
            self.pitch_gate.last = None
            self.residuals.new_pitch_stream()
        return sum(self.residuals.push_pitch(t, y) for t, y in held
                   if self.pitch_gate.reason(t, y) is None)

    def push_heave(self, stamp_s: float, heave_m: float, error_var_m2: float = 0.0) -> int:
        """Take a settled measured CG heave sample (s, m up; error variance m^2): scored."""
        return self.residuals.heave.push_pitch(stamp_s, heave_m, error_var_m2)

    def _ready(self) -> bool:
        if self.buffer.filled < self.n_taps or self.stats is None:
            return False
        return self._plan.method not in FORECAST_METHODS or self.forecaster.ready

    def _warm_level(self) -> int | None:
        """History of a warm-start prediction now (None: full, or not enough yet)."""
        if self.buffer.filled >= self.n_taps:
            return None
        return self.warm.level(self.buffer.filled)

    def _grid_sample(self, tk: float, value: float) -> Prediction:
        """Store one grid sample, advance the forecaster, emit the prediction for t = tk."""
        p = self._probe_sample(tk, value)
        return p if self.radar is None else self.radar.engine_step(
            tk, p, self.follower, self._plan.kernel, self.buffer.newest)

    def _probe_sample(self, tk: float, value: float) -> Prediction:
        """The probe path of :meth:`_grid_sample`."""
        cnt = self.counters
        cnt["grid_samples"] += 1
        buf = self.buffer
        buf.append(value)
        work = self.work
        self._grid_t = tk
        if self.schedule.tick():
            work.apply(self._plan)
        if self.follower is not None and self.kernels_for is not None:
            cond = self.follower.due(tk)  # a kernel for the measured conditions, if due
            if cond is not None:
                self._submit_kernels(cond, ks.KERNEL_DELAY_S)
        plan = self._plan
        if plan.method in FORECAST_METHODS:
            self.forecaster.step(value, buf.newest)  # the first fit is done here, inline
        work.since_stats += 1
        if work.since_swap is not None:
            work.since_swap += 1
        if work.stats is None and buf.filled >= self.n_taps:  # first statistics, inline
            work.first_statistics(plan, self.config)
        elif buf.filled < self.n_taps:  # apart: the full path as without
            job = self.warm.job_due(plan, buf.filled, buf.newest, stats_lag(plan))
            if job is not None:
                self.schedule.submit(job, work.epochs(), run_warm_job, self.warm.lead)
        work.start(plan, self.config)
        cnt["predictions"] += 1
        k = int(round(tk / self.dt))
        res = self.residuals
        res.fold(k)
        if not self._ready():
            m = self._warm_level()
            if m is not None:
                return warm_prediction(plan, self.warm, buf, res, cnt, tk, k, m)
            cnt["invalid_predictions"] += 1
            res.forget(k)
            return refilling_prediction(tk, plan)
        d, inline = work.current(plan, self.config)
        cnt["inline_derivations"] += inline
        x = self.forecaster.x if d.C is not None else None
        window = buf.newest(self.n_taps)
        traj, z = d.apply(window, x)
        if self.adaptive is None:
            return valid_prediction(tk, d, traj, res.keep(k, traj, d.var, d.std), z,
                                    res.keep_heave(k, z, d))
        traj, std, z, z_std = self.corrections.step(k, window, self.forecaster, traj, z, d, res)
        return valid_prediction(tk, d, traj, std, z, z_std)
