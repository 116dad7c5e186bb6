"""Method ``radar``: the wave-radar look-ahead on top of the probe path (``adaptive``).

Per grid instant t (s) the engine hands this module its pose (dead-reckoned from the
measured speed and yaw, :class:`PoseRing`) and its probe-path prediction.  Radar scans wait
in a queue until t >= stamp + their last cell's offset + ``scan_lag_s``; then one background
job (:func:`run_radar_job`, a pure function) takes the queued scans, the probe samples since
the last job and the previous :class:`~.radar_field.FieldState`: it adds their rows to the
forgotten normal equations, calibrates the radar gain against the probe, solves the field and
propagates it (:mod:`.radar_forecast`) to t + T_max + ``max_age_s``.  Its result is applied
on the engine's schedule (D grid steps later), so the node, replay and offline runs agree.

The published trajectory per coarse horizon h (every 1 s, linear in between) is the
minimum-variance blend  w_h radar + (1 - w_h) probe,  w_h from the EW error (co)variances of
both against the measured pitch, and heave (:mod:`.radar_blend`), so it is never much worse
than the probe path; its std is the blend's measured error std.  Without a fresh field
(radar stopped, all shadowed, stale: :class:`ScanClock`) the probe path alone is published:
no gap.
"""

from __future__ import annotations

import math
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..radar_cloud import RadarScan
from .radar_field import (
    FieldGrid,
    FieldState,
    GainEstimate,
    Normals,
    RadarFieldConfig,
    flat_prior,
    solve,
    updated_prior,
)
from .radar_forecast import RadarTrajectory, Track, forecast

RADAR_COUNTERS = ("radar_scans", "radar_scans_used", "radar_scans_late", "radar_scans_empty",
                  "radar_scans_shadowed", "radar_scans_far", "radar_scans_missing",
                  "radar_jobs", "radar_predictions", "radar_stale")


@dataclass(frozen=True)
class RadarSettings:
    """What method ``radar`` adds to the engine (SI)."""

    reconstruction: RadarFieldConfig = RadarFieldConfig()
    scan_lag_s: float = 1.0  #: a scan is taken this long after its last cell's instant
    max_age_s: float = 8.0  #: a field older than this (s since its solve) is not used
    max_queue: int = 8  #: scans waiting at most (older dropped, counted late)
    blend_memory_s: float = 300.0  #: EW memory of the blend's weights
    blend_std_memory_s: float = 60.0  #: EW memory of the blend's error std
    blend_min_samples: int = 300  #: scores per horizon before the blend is measured
    pitch_lag_s: float = 1.0  #: pitch of instant g is scored at grid instant g + this
    horizon_step_s: float = 1.0  #: coarse horizons of the blend
    #: up to this horizon the probe path is published as it is (measured: the blend's weight
    #: is noise there, in short-crested seas it cost 0.01-0.03 at 0-3 s)
    probe_only_s: float = 3.0
    #: a scan stamped more than this ahead of the grid instant, or taken more than this after
    #: its due instant (stamp + last cell + ``scan_lag_s``), is dropped (``radar_scans_far``)
    max_scan_offset_s: float = 10.0
    #: the radar is down (the probe path alone) when no usable scan is due for this many
    #: scan periods (the median spacing of the stamps) after the newest usable one's due
    #: instant: a scan late by up to half a period is waited for
    missing_after_periods: float = 1.5
    #: after an outage the look-ahead resumes once the radar's forgotten normal equations
    #: hold this share of their steady weight again (:meth:`ScanClock.warmup_s`)
    resume_share: float = 0.6
    #: probe samples a job takes at most this far back (they enter unforgotten)
    probe_backfill_s: float = 20.0


class PoseRing:
    """CG pose (E, N, m; yaw rad ENU) per grid index, dead-reckoned, the last ``n`` kept."""

    def __init__(self, n: int):
        self.n = n
        self.k = np.full(n, -1, np.int64)
        self.pose = np.zeros((n, 3))
        self.last: tuple[int, float, float] | None = None  #: (k, E, N)

    def step(self, k: int, dt: float, speed: float, yaw: float) -> tuple[float, float]:
        if self.last is None or k != self.last[0] + 1:
            e, n = (0.0, 0.0) if self.last is None else self.last[1:]
        else:
            e = self.last[1] + speed * dt * math.cos(yaw)
            n = self.last[2] + speed * dt * math.sin(yaw)
        i = k % self.n
        self.k[i], self.pose[i] = k, (e, n, yaw)
        self.last = (k, e, n)
        return e, n

    def at(self, k) -> np.ndarray | None:
        """(len(k), 3) poses of grid indices k (None if any is not held)."""
        k = np.asarray(k, np.int64)
        i = k % self.n
        if np.any(self.k[i] != k):
            return None
        return self.pose[i]


@dataclass
class ScanRows:
    """One scan's usable cells in the earth frame: trial times (s), E, N (m), z (radar m)."""

    t: np.ndarray
    e: np.ndarray
    n: np.ndarray
    z: np.ndarray


@dataclass
class RadarJob:
    state: FieldState | None
    settings: RadarSettings
    mean_from_rad: float
    scans: list  #: [(RadarScan, stamp s, pose (E, N, yaw) at the stamp)]
    probe: tuple  #: (t, E, N, eta) of the probe samples since the last job
    track: Track
    tf: object
    dt_s: float
    n_leads: int
    rms_m: float  #: rms of the probe record (prior scale, noise weights), m
    #: update the gain estimate (not while the field rebuilds after an outage: the radar
    #: alone does not yet reach the probe, its nowcast there is not the sea's)
    calibrate: bool = True


@dataclass
class RadarResult:
    state: FieldState
    trajectory: RadarTrajectory | None
    used: int
    empty: int


def usable_cells(scan: RadarScan) -> np.ndarray:
    """The cells with finite x, y, t and elevation and a quality > 0 (0: shadowed)."""
    q = np.asarray(scan.quality, float)
    return np.isfinite(np.asarray(scan.z, float)) & (q > 0) & np.isfinite(
        np.asarray(scan.x, float)) & np.isfinite(np.asarray(scan.y, float)) & np.isfinite(
        np.asarray(scan.t, float))


def scan_end_s(scan: RadarScan, stamp_s: float) -> float:
    """The instant of the scan's last cell (s)."""
    return stamp_s + float(np.nanmax(scan.t)) if len(scan) else stamp_s


def scan_rows(scan: RadarScan, stamp_s: float, pose, mean_from_rad: float,
              corridor_m: float, max_range_m: float = math.inf) -> ScanRows:
    """The finite cells of ``scan`` within the corridor upwave of the ship and within
    ``max_range_m``, in earth coordinates (the ship frame at the stamp, pose (E, N, yaw) of
    the CG then)."""
    x, y, z, t = (np.asarray(a, float) for a in (scan.x, scan.y, scan.z, scan.t))
    e0, n0, yaw = pose
    br = mean_from_rad - yaw
    cross = np.abs(x * math.sin(br) - y * math.cos(br))
    ok = usable_cells(scan) & (cross <= corridor_m) & (np.hypot(x, y) <= max_range_m)
    x, y, z, t = x[ok], y[ok], z[ok], t[ok]
    c, s = math.cos(yaw), math.sin(yaw)
    return ScanRows(stamp_s + t, e0 + x * c - y * s, n0 + x * s + y * c, z)


def run_radar_job(job: RadarJob) -> RadarResult:
    """Add the job's scans and probe samples to the normal equations, calibrate the gain,
    solve, forecast (pure: a function of the job alone)."""
    cfg = job.settings.reconstruction
    st = job.state
    t_now = job.track.t_s
    rms = max(job.rms_m, 1e-3)
    if st is None:
        grid = FieldGrid.about(cfg, job.mean_from_rad)
        nx = 2 * grid.size
        st = FieldState(grid, Normals.empty(nx), Normals.empty(nx), flat_prior(grid, rms**2),
                        GainEstimate(cfg.gain_memory_s, cfg.gain_bounds))
    grid = st.grid
    used = empty = 0
    radar = st.radar
    for scan, stamp_s, pose in job.scans:
        r = scan_rows(scan, stamp_s, pose, job.mean_from_rad, cfg.corridor_m, cfg.max_range_m)
        if r.z.size == 0:
            empty += 1
            continue
        used += 1
        radar = radar.add(t_now, grid.rows(r.t, r.e, r.n), r.z, 1.0, cfg.memory_s)
    radar = radar.decayed(t_now, cfg.memory_s) if radar.t_s != t_now else radar
    pt, pe, pn, pz = job.probe
    rows_p = grid.rows(pt, pe, pn) if len(pt) else np.zeros((0, 2 * grid.size))
    probe = st.probe.add(t_now, rows_p, np.asarray(pz, float), 1.0, cfg.memory_s)
    var_r = (cfg.radar_noise_factor * rms) ** 2
    var_p = cfg.probe_noise_m ** 2
    gain = st.gain
    radar_only = None
    if radar.weight > 0:
        # radar alone, in the radar's units (prior scaled by the gain estimate's square)
        g0 = gain.value or 1.0
        radar_only = solve(radar.ata / (var_r * g0**2), radar.atz / (var_r * g0**2),
                           st.prior * g0**2, t_now)  # noise var_r g0^2 in radar units
        if rows_p.shape[0] and job.calibrate:
            gain = gain.update(t_now, rows_p @ radar_only.x, np.asarray(pz, float))
    g = gain.value or 1.0
    ata = radar.ata / var_r + probe.ata / var_p  # the radar in metres: z / g, noise var_r
    atz = radar.atz / (var_r * g) + probe.atz / var_p
    sol = solve(ata, atz, st.prior, t_now)
    dt_prior = 0.0 if not math.isfinite(st.probe.t_s) else t_now - st.probe.t_s
    prior = updated_prior(st.prior, sol, max(dt_prior, 0.0), cfg.prior_memory_s, rms**2) \
        if radar.weight > 0 else st.prior
    state = FieldState(grid, radar, probe, prior, gain, sol, radar_only, rms,
                       st.scans + used, {"gain": g})
    traj = None
    if radar.weight > 0:
        traj = forecast(grid, sol, job.track, job.tf, job.dt_s, job.n_leads, prior)
    return RadarResult(state, traj, used, empty)


class ScanQueue:
    """Scans waiting for their grid instant, in arrival order (stamps in s)."""

    def __init__(self, max_len: int, counters: dict):
        self.q: deque = deque()
        self.max_len, self.counters = max_len, counters

    def push(self, scan: RadarScan, stamp_s: float) -> None:
        self.q.append((scan, stamp_s))
        self.counters["radar_scans"] += 1
        while len(self.q) > self.max_len:
            self.q.popleft()
            self.counters["radar_scans_late"] += 1

    def ready(self, t_s: float, lag_s: float, max_offset_s: float = math.inf) -> list:
        """The scans due at ``t_s`` (their last cell + ``lag_s`` before it); one stamped
        more than ``max_offset_s`` ahead of ``t_s`` or due that long before it is dropped
        (counted ``radar_scans_far``)."""
        out = []
        while self.q:
            scan, stamp = self.q[0]
            due = scan_end_s(scan, stamp) + lag_s
            if stamp > t_s + max_offset_s or due < t_s - max_offset_s:
                self.q.popleft()
                self.counters["radar_scans_far"] += 1
                continue
            if due > t_s + 1e-9:
                break
            out.append(self.q.popleft())
        return out


class ScanClock:
    """When scans came and when the next is due, from their stamps alone (s): the period is
    the median spacing of the last ``n`` stamps taken; the radar is down when no usable scan
    has been due for ``periods`` periods, or while the field rebuilds after an outage; every
    scan not due by then is counted (``radar_scans_missing``)."""

    def __init__(self, settings: RadarSettings, counters: dict, n: int = 9):
        self.periods, self.lag_s = settings.missing_after_periods, settings.scan_lag_s
        self.memory_s, self.share = settings.reconstruction.memory_s, settings.resume_share
        self.counters = counters
        self.stamps: deque = deque(maxlen=n)
        self.last_due = math.nan  #: the newest scan's due instant (any scan)
        self.usable_due = math.nan  #: the newest scan's with usable cells
        self.resume_s = -math.inf  #: down before this instant (the field rebuilding)
        self.missed = 0  #: scans counted missing since the newest

    def warmup_s(self, gap_s: float) -> float:
        """Scans needed after ``gap_s`` without any until the normal equations (memory tau)
        hold ``share`` of their steady weight: tau ln((1 - e^{-gap/tau}) / (1 - share)),
        0 for a short gap."""
        lost = 1.0 - math.exp(-max(gap_s, 0.0) / self.memory_s)
        return max(0.0, self.memory_s * math.log(lost / (1.0 - self.share))) if lost > 0 \
            else 0.0

    @property
    def period_s(self) -> float | None:
        d = np.diff(np.asarray(self.stamps, float))
        d = d[d > 0]
        return float(np.median(d)) if d.size else None

    def took(self, scan: RadarScan, stamp_s: float, usable: bool) -> None:
        due = scan_end_s(scan, stamp_s) + self.lag_s
        self.stamps.append(stamp_s)
        self.last_due = due if not due < self.last_due else self.last_due
        if usable and not due < self.usable_due:
            p = self.period_s
            if math.isfinite(self.usable_due) and p is not None:  # the gap beyond a period
                self.resume_s = max(self.resume_s,
                                    due + self.warmup_s(due - self.usable_due - p))
            self.usable_due = due
        self.missed = 0

    def tick(self, t_s: float) -> None:
        """Count the scans overdue at ``t_s``: the j-th after the newest once it is late by
        ``periods`` - 1 periods."""
        p = self.period_s
        if p is None or not math.isfinite(self.last_due):
            return
        n = math.floor((t_s - self.last_due) / p - (self.periods - 1.0) + 1e-9)
        if n > self.missed:
            self.counters["radar_scans_missing"] += n - self.missed
            self.missed = n

    def down(self, t_s: float) -> bool:
        """No usable scan due for ``periods`` periods (False until the period is known), or
        the field still rebuilding after an outage."""
        p = self.period_s
        return t_s < self.resume_s - 1e-9 or (
            p is not None and math.isfinite(self.usable_due) and
            t_s - self.usable_due > self.periods * p + 1e-9)
