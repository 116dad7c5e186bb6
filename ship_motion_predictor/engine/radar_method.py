"""The engine's side of method ``radar`` (:mod:`.radar_lookahead` has the parts): the pose,
the scan queue, the job taken at grid sample k and applied at k + D, the blend with the
probe path's prediction, and the radar's status for /diagnostics.

Times inside the field are trial seconds from ``t0`` (the first grid instant this method
saw), so the phases stay small; stamps in and out are the engine's (s since the epoch).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, replace

import numpy as np

from ..radar_cloud import RadarScan
from .config import Prediction
from .predictions import published_heave_pitch_cov
from .radar_blend import Blend, BlendWeights, CrossBlend
from .radar_forecast import RadarTrajectory, Track
from .radar_lookahead import (
    RADAR_COUNTERS,
    PoseRing,
    RadarJob,
    RadarResult,
    RadarSettings,
    ScanClock,
    ScanQueue,
    run_radar_job,
    scan_end_s,
    usable_cells,
)


@dataclass(frozen=True)
class RadarStatus:
    """The radar line of the display and /diagnostics."""

    age_s: float  #: since the newest scan used (NaN: none yet)
    scans_used: int
    coverage: float  #: share of the last scan's cells used (finite, in the corridor)
    gain: float | None  #: estimated radar gain (None: not yet)
    trust_horizon_s: float  #: how far the radar part is trusted now (0: probe path only)
    active: bool  #: a fresh field is blended in


class RadarMethod:
    """Method ``radar`` of one engine: ``step`` after each valid probe-path prediction."""

    def __init__(self, settings: RadarSettings, tf, probe_x_m: float, dt: float, n_h: int,
                 counters: dict, schedule, heading_rad: float):
        self.settings = s = settings
        self.tf, self.probe_x_m, self.dt, self.n_h = tf, float(probe_x_m), dt, n_h
        self.counters = counters
        for name in RADAR_COUNTERS:
            counters.setdefault(name, 0)
        self.schedule = schedule
        self.heading_rad = heading_rad
        self.queue = ScanQueue(s.max_queue, counters)
        self.clock = ScanClock(s, counters)
        self._waiting: list = []  #: scans due while a job is in flight
        span = s.reconstruction.memory_s * 4 + 60.0
        self.poses = PoseRing(int(round(span / dt)))
        self.t0: float | None = None
        self.state = None
        self.trajectory: RadarTrajectory | None = None
        self.pending = False
        self.last_probe_k: int | None = None
        self.step_c = max(1, int(round(s.horizon_step_s / dt)))
        self.coarse = np.arange(0, n_h, self.step_c)
        self._c_index = np.arange(self.coarse.size)
        n_c, fast = self.coarse.size, s.blend_std_memory_s / dt
        self.blend = Blend(n_c, s.blend_memory_s / dt, s.blend_min_samples, fast)
        self.heave_blend = Blend(n_c, s.blend_memory_s / dt, s.blend_min_samples, fast)
        self.cross = CrossBlend(n_c, fast, s.blend_min_samples)
        n_keep = n_h + int(round(s.pitch_lag_s / dt)) + 2
        self._kept_k = np.full(n_keep, -1, np.int64)
        #: (probe, radar) x (pitch, heave) per coarse horizon of each grid instant kept
        self._kept = np.full((n_keep, 2, 2, n_c), np.nan)
        #: the scored errors of each instant, for the pitch-heave pairs (motion, probe/radar)
        self._err_k = np.full((n_keep, 2), -1, np.int64)
        self._err = np.full((n_keep, 2, 2, n_c), np.nan)
        self._pitch: list = []
        self._heave: list = []
        self._last_pitch: list = []
        self._noise_sums = (0.0, 0.0)
        self._heave_noise = (0.0, 0.0)
        self._noise_lam = math.exp(-dt / s.blend_memory_s)
        self.last_scan_s = math.nan
        self.last_coverage = 0.0
        self.trust_s = 0.0
        self.active = False

    @classmethod
    def of(cls, settings: RadarSettings, kernel, tf, dt: float, n_h: int, counters: dict,
           schedule) -> RadarMethod:
        """For an engine with the pitch ``kernel`` built from the transfer function ``tf``."""
        if tf is None or not hasattr(kernel, "probe_x_m"):
            raise ValueError("method 'radar' needs the transfer function and a kernel from it")
        return cls(settings, tf, kernel.probe_x_m, dt, n_h, counters, schedule,
                   float(kernel.heading_rad))

    # ------------------------------------------------------------------ inputs
    def push_scan(self, scan: RadarScan) -> None:
        self.queue.push(scan, int(scan.stamp_ns) * 1e-9)

    def grid_pitch(self, k: int, pitch_rad: float) -> None:
        self._pitch.append((k, pitch_rad))

    def grid_heave(self, k: int, heave_m: float, error_var_m2: float) -> None:
        """The measured CG heave of grid instant k (m up) and its stated error variance."""
        self._heave.append((k, heave_m, error_var_m2))

    def _noise(self, k: int, pitch_rad: float) -> None:
        """The IMU's white noise: E[(second difference)^2] = 6 sigma^2 (the ship's pitch is
        smooth on the grid: its second differences are ~1e-2 of its rms); taken with the
        scores (at k + lag), so it does not depend on when the pitch arrived."""
        last = self._last_pitch
        if len(last) == 2 and last[0][0] == k - 2 and last[1][0] == k - 1:
            d2 = pitch_rad - 2 * last[1][1] + last[0][1]
            lam = self._noise_lam
            self._noise_sums = (lam * self._noise_sums[0] + d2 * d2 / 6.0,
                                lam * self._noise_sums[1] + 1.0)
        self._last_pitch = (last + [(k, pitch_rad)])[-2:]

    @property
    def pitch_noise_var(self) -> float:
        """The measured pitch's white-noise variance (rad^2), EW over the blend's memory."""
        s, w = self._noise_sums
        return s / w if w > 0 else 0.0

    @property
    def heave_noise_var(self) -> float:
        """The measured heave's stated error variance (m^2), EW over the blend's memory."""
        s, w = self._heave_noise
        return s / w if w > 0 else 0.0

    # ----------------------------------------------------------------- per step
    def engine_step(self, tk: float, pred: Prediction, follower, kernel, history) -> Prediction:
        """The engine's grid instant tk: speed and yaw measured (the follower's, else the
        kernel's speed and yaw 0), the waves' direction (the follower's estimate, else the
        kernel's heading + yaw); a valid ``pred`` blended, a refilling one renamed."""
        kc = follower.kernel if follower is not None else None
        speed = follower.speed.value if follower is not None and \
            follower.speed.value is not None else (
                kc.speed_m_s if kc is not None else float(kernel.speed_m_s))
        yaw = follower.yaw.value if follower is not None and \
            follower.yaw.value is not None else 0.0
        heading = kc.heading_rad if kc is not None else self.heading_rad
        waves_from = follower.waves_from if follower is not None and \
            follower.waves_from is not None else heading + yaw
        k = int(round(tk / self.dt))
        if not pred.valid:
            self.step(k, tk, None, speed, yaw, waves_from, history)
            return replace(pred, method="radar")
        return self.step(k, tk, pred, speed, yaw, waves_from, history)

    def step(self, k: int, tk: float, pred: Prediction | None, speed: float, yaw: float,
             waves_from: float, history) -> Prediction | None:
        """Grid instant k (tk s): pose, score, submit a job, blend ``pred`` (None: no valid
        probe-path prediction, nothing to blend)."""
        if self.t0 is None:
            self.t0 = tk
        dt = self.dt
        e, n = self.poses.step(k, dt, speed, yaw)
        self._score(k)
        self._take(tk)
        if self._waiting and not self.pending:  # else a job in flight: they wait for the next
            self._submit(k, tk, self._waiting, speed, yaw, e, n, waves_from, history)
            self._waiting = []
        return self._blend(k, tk, pred) if pred is not None else None

    def _take(self, tk: float) -> None:
        """The scans due at tk (far-stamped ones dropped, those before the pose history
        too): the clock told, the shadowed ones (no usable cell) counted and left out."""
        s = self.settings
        self.clock.tick(tk)
        for scan, stamp in self.queue.ready(tk, s.scan_lag_s, s.max_scan_offset_s):
            if self.poses.at([int(round(stamp / self.dt))]) is None:
                self.counters["radar_scans_late"] += 1
                continue
            usable = bool(np.any(usable_cells(scan)))
            self.clock.took(scan, stamp, usable)
            if usable:
                self._waiting.append((scan, stamp))
            else:
                self.counters["radar_scans_shadowed"] += 1
                self.last_coverage = 0.0
        while len(self._waiting) > s.max_queue:
            self._waiting.pop(0)
            self.counters["radar_scans_late"] += 1

    def install(self, res: RadarResult) -> None:
        """A job's result, due at this grid step (from the schedule)."""
        self.pending = False
        self.state = res.state
        self.counters["radar_scans_used"] += res.used
        self.counters["radar_scans_empty"] += res.empty
        if res.trajectory is not None:
            self.trajectory = res.trajectory

    def _submit(self, k, tk, ready, speed, yaw, e, n, waves_from, history) -> None:
        t0, dt = self.t0, self.dt
        scans = []
        for scan, stamp in ready:
            ks = int(round(stamp / dt))
            pose = self.poses.at([ks])
            if pose is None:  # stamped before this method started or far off: dropped
                self.counters["radar_scans_late"] += 1
                continue
            # the pose at the stamp (grid-rounded; the ship moves V dt / 2 at most between)
            p = pose[0].copy()
            off = stamp - ks * dt
            p[0] += speed * off * math.cos(p[2])
            p[1] += speed * off * math.sin(p[2])
            scans.append((scan, stamp - t0, tuple(p)))
            self.last_scan_s = scan_end_s(scan, stamp)
            self.last_coverage = float(np.mean(usable_cells(scan)))
        stride = self.settings.reconstruction.probe_stride
        back = int(round(self.settings.probe_backfill_s / dt))
        first = self.last_probe_k + stride if self.last_probe_k is not None else k - back
        ks = np.arange(max(first, k - back), k + 1, stride)
        poses = self.poses.at(ks)
        vals = history(int(k - ks[0] + 1)) if ks.size else np.zeros(0)
        if poses is None or ks.size == 0 or vals.size < k - ks[0] + 1:
            probe = (np.zeros(0),) * 4
        else:
            eta = vals[ks - ks[0]]
            c, s_ = np.cos(poses[:, 2]), np.sin(poses[:, 2])
            probe = (ks * dt - t0, poses[:, 0] + self.probe_x_m * c,
                     poses[:, 1] + self.probe_x_m * s_, eta)
            self.last_probe_k = int(ks[-1])
        rec = history(int(round(120.0 / dt)))
        rms = float(np.sqrt(np.mean((rec - rec.mean()) ** 2))) if rec.size > 10 else 1.0
        s = self.settings
        n_leads = self.n_h + int(round(s.max_age_s / dt)) + 2
        job = RadarJob(self.state, s, waves_from, scans, probe,
                       Track(tk - t0, e, n, yaw, speed), self.tf, dt, n_leads, rms,
                       calibrate=not tk < self.clock.resume_s)
        self.schedule.submit(job, None, run_radar_job)
        self.pending = True
        self.counters["radar_jobs"] += 1

    # ----------------------------------------------------------------- blending
    def _radar_window(self, tk: float):
        tr = self.trajectory
        if tr is None or (tk - self.t0) - tr.t_s > self.settings.max_age_s + 1e-9:
            return None
        return tr.window(tk - self.t0, self.n_h)

    def _keep(self, k: int, pred: Prediction, rp=None, rz=None) -> None:
        """The coarse pitch and heave of the probe path ``pred`` and of the radar (``rp``,
        ``rz``; None: no field); NaN without heave."""
        i, c = k % self._kept_k.size, self.coarse
        self._kept_k[i] = k
        self._kept[i] = np.nan
        self._kept[i, 0, 0] = pred.trajectory_rad[c]
        if rp is not None:
            self._kept[i, 1, 0] = rp[c]
        if pred.heave_trajectory_m is not None:
            self._kept[i, 0, 1] = pred.heave_trajectory_m[c]
            if rz is not None:
                self._kept[i, 1, 1] = rz[c]

    def _score(self, k: int) -> None:
        """Fold the measured pitch and heave of instants <= k - lag into the blends."""
        lag = int(round(self.settings.pitch_lag_s / self.dt))
        due = [(0, g, y, 0.0) for g, y in self._pitch if g <= k - lag] + \
            [(1, g, z, r) for g, z, r in self._heave if g <= k - lag]
        self._pitch = [x for x in self._pitch if x[0] > k - lag]
        self._heave = [x for x in self._heave if x[0] > k - lag]
        n = self._kept_k.size
        for m, g, y, r in due:
            if m == 0:
                self._noise(g, y)
            else:
                lam = self._noise_lam
                self._heave_noise = (lam * self._heave_noise[0] + r,
                                     lam * self._heave_noise[1] + 1.0)
            kk = g - self.coarse
            i = kk % n
            e = self._kept[i, :, m, self._c_index].T - y  # (probe/radar, n_c)
            c = np.flatnonzero((self._kept_k[i] == kk) & np.isfinite(e).all(axis=0))
            (self.blend if m == 0 else self.heave_blend).add(c, e[0, c], e[1, c])
            j = g % n  # the pair: the other motion's errors of the same instant, if scored
            self._err_k[j, m], self._err[j, m] = g, np.nan
            self._err[j, m][:, c] = e[:, c]
            if self._err_k[j, 1 - m] == g:
                pe, he = self._err[j]
                both = np.flatnonzero(np.isfinite(pe).all(axis=0) & np.isfinite(he).all(axis=0))
                self.cross.add(both, pe[:, both], he[:, both])

    def _blend(self, k: int, tk: float, pred: Prediction) -> Prediction:
        win = None if self.clock.down(tk) else self._radar_window(tk)
        if win is None or not np.isfinite(win[0][0]):
            self._keep(k, pred)
            if self.trajectory is not None:
                self.counters["radar_stale"] += 1
            self.active, self.trust_s = False, 0.0
            return replace(pred, method="radar", trust_horizon_s=0.0)
        rp, rp_std, rz, rz_std, rcov = win
        self._keep(k, pred, rp, rz)
        # prior weight (before the errors are measured): inverse variances of the stated stds
        sa = np.maximum(pred.trajectory_std_rad[self.coarse], 1e-9)
        sr = np.maximum(rp_std[self.coarse], 1e-9)
        prior_w = sa**2 / (sa**2 + sr**2)
        bw = self.blend.weights(prior_w, self.pitch_noise_var)
        w_c, std_c = bw.w, bw.std
        near = self.coarse * self.dt <= self.settings.probe_only_s + 1e-9
        w_c[near] = 0.0  # the probe path as it is: the radar adds nothing there
        h = np.arange(self.n_h)
        w = np.interp(h, self.coarse, w_c)
        std_blend = np.where(np.isfinite(std_c), std_c,
                             np.sqrt((1 - w_c)**2 * sa**2 + w_c**2 * sr**2))
        std_blend[near] = sa[near]
        std = np.interp(h, self.coarse, std_blend)
        fine_near = h * self.dt <= self.settings.probe_only_s + 1e-9
        std[fine_near] = pred.trajectory_std_rad[fine_near]
        traj = (1 - w) * pred.trajectory_rad + w * rp
        out = replace(pred, method="radar", trajectory_rad=traj, trajectory_std_rad=std)
        hi = int(round(pred.horizon_s / self.dt))
        out.pitch_rad, out.pitch_std_rad = float(traj[hi]), float(std[hi])
        if pred.heave_trajectory_m is not None:
            self._blend_heave(out, pred, bw, w_c, sa, sr, rz, rz_std, near)
        tr = self.trajectory
        self.trust_s = max(0.0, tr.trust_lead_s - ((tk - self.t0) - tr.t_s))
        out.trust_horizon_s = self.trust_s
        self.active = True
        self.counters["radar_predictions"] += 1
        return out

    def _blend_heave(self, out: Prediction, pred: Prediction, bw: BlendWeights, w_c, sa, sr,
                     rz, rz_std, near) -> None:
        """Heave blended with its own measured weight and std where the heave is measured;
        elsewhere with pitch's weight and the radar std scaled as pitch's.  The heave-pitch
        error covariance: the measured one where both are, else the probe path's rule."""
        za, za_std = pred.heave_trajectory_m, pred.heave_trajectory_std_m
        c, h = self.coarse, np.arange(self.n_h)
        sza, szr = np.maximum(za_std[c], 1e-9), np.maximum(rz_std[c], 1e-9)
        zw = self.heave_blend.weights(sza**2 / (sza**2 + szr**2), self.heave_noise_var)
        zw.w[~zw.measured] = w_c[~zw.measured]
        zw.w[near] = 0.0
        scale = np.where(np.isfinite(bw.std), bw.std, sr) / \
            np.maximum(np.sqrt((1 - w_c)**2 * sa**2 + w_c**2 * sr**2), 1e-12)
        stated = (1 - zw.w)**2 * sza**2 + zw.w**2 * szr**2
        # the measured heave's own error is of the order of the radar's: what it cannot
        # resolve (the excess below the stated) keeps the stated std
        zs_c = np.where(zw.measured, np.sqrt(np.maximum(np.nan_to_num(zw.excess_var), stated)),
                        np.sqrt(stated) * np.maximum(scale, 1.0))
        wz = np.interp(h, c, zw.w)
        z = (1 - wz) * za + wz * rz
        zs = np.interp(h, c, zs_c)
        fine_near = h * self.dt <= self.settings.probe_only_s + 1e-9
        zs[fine_near] = za_std[fine_near]
        out.heave_trajectory_m, out.heave_trajectory_std_m = z, zs
        hi = int(round(pred.horizon_s / self.dt))
        out.heave_m, out.heave_std_m = float(z[hi]), float(zs[hi])
        cov_c = self.cross.covariance(bw, zw)  # (bw.w is 0 near, as published)
        cov_c[near] = np.nan
        if np.isfinite(cov_c).any():
            # as a correlation of the published stds, |rho| <= 0.99 (means and noises out)
            sd = out.trajectory_std_rad * zs
            rho = np.clip(np.nan_to_num(cov_c) / np.maximum(sd[c], 1e-300), -0.99, 0.99)
            known = np.interp(h, c, np.isfinite(cov_c).astype(float)) > 1.0 - 1e-9
            out.measured_pitch_heave_cov = np.where(known, np.interp(h, c, rho) * sd,
                                                    published_heave_pitch_cov(out))

    def status(self, tk: float) -> RadarStatus:
        g = self.state.gain.value if self.state is not None else None
        return RadarStatus(tk - self.last_scan_s if math.isfinite(self.last_scan_s)
                           else math.nan, self.counters["radar_scans_used"],
                           self.last_coverage, g, self.trust_s, self.active)
