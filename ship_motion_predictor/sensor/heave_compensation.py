"""Heave compensation of the bow-mounted, downward-looking range sensor (pure core, no rclpy).

eta = mount_height + z_mount - range * cos(tilt), m, z up: ``z_mount`` from the mount's IMU
(gravity removed with its orientation, then the drift-free filter
H(s) = s^3 (s^2 + 5 w_c s + 10 w_c^2) / (s + w_c)^5 from displacement to estimate, corner
0.01 Hz, exact first-order-hold discretisation for irregular samples), ``tilt`` the beam's
angle from the vertical.  Derivation and settling time: docs/how_it_works.md, "Heave
compensation".
"""

from __future__ import annotations

import bisect
import dataclasses
import math
from collections import deque

import numpy as np
from scipy import linalg, signal

from ..physics.rotations import quaternion_rotation
from ..physics.units import G
from ..stamps import StampGuard
from .cold_start import ColdStart

COLD_START_S = 12.0  #: output settled this long after a (re)start when the lever arm is known

# Normalised design (time in units of 1/w_c): numerator/denominator of z_hat / a * w_c^2.
_DEN = np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])  # (s + 1)^5
_NUM = np.array([1.0, 5.0, 10.0, 0.0])  # s (s^2 + 5 s + 10)
_NUM_LOW = np.array([10.0, 5.0, 1.0])  # 1 - H = (10 s^2 + 5 s + 1) / (s + 1)^5, on displacement


def vertical_acceleration(q, specific_force, g: float = G) -> tuple[float, float]:
    """(a_z, cos_tilt): world vertical acceleration (m/s^2, z up) and the beam's cos(tilt).

    ``specific_force`` is in the body frame and includes gravity (level and resting: (0, 0, g)).
    cos(tilt) is the world z component of the body z axis = the cosine of the angle between the
    downward beam (body -z) and the downward vertical.
    """
    a_z, cos_tilt, _ = mount_kinematics(q, specific_force, 0.0, g)
    return a_z, cos_tilt


def mount_kinematics(q, specific_force, mount_x_m: float, g: float = G):
    """(a_z, cos_tilt, k): as :func:`vertical_acceleration`, plus k = x_m R(q)[2, 0] (m), the
    vertical displacement of a mount x_m ahead of the CG due to the attitude alone (rigid body:
    -x_m sin(pitch) in pure pitch)."""
    r = quaternion_rotation(q)
    f = np.asarray(specific_force, dtype=float)
    return float(r[2] @ f) - g, float(r[2, 2]), mount_x_m * float(r[2, 0])


class HeaveFilter:
    """Streaming acceleration -> displacement filter z_hat / a = s (s^2+5w s+10w^2) / (s+w)^5.

    ``complementary``: instead, the low-pass 1 - H = (10 w^3 s^2 + 5 w^4 s + w^5) / (s+w)^5 of
    a displacement input (what H leaves out of the rigid-body part the attitude gives).
    """

    ORDER = 5

    def __init__(self, corner_hz: float = 0.01, complementary: bool = False):
        if not (math.isfinite(corner_hz) and corner_hz > 0):
            raise ValueError(f"corner_hz must be > 0, got {corner_hz}")
        self.corner_hz = float(corner_hz)
        self.wc = 2.0 * math.pi * self.corner_hz
        a, b, c, d = signal.tf2ss(_NUM_LOW if complementary else _NUM, _DEN)
        self._a = a * self.wc  # d/dt = w_c d/dtau
        self._b = b[:, 0] * self.wc
        self._c = c[0] / (1.0 if complementary else self.wc**2)
        assert abs(float(d[0, 0])) == 0.0
        self._cache: dict[int, tuple[np.ndarray, np.ndarray, np.ndarray]] = {}
        self.reset()

    def reset(self) -> None:
        self._x = np.zeros(self.ORDER)
        self._t: float | None = None
        self._a_last = 0.0
        self.t_start: float | None = None

    @property
    def started(self) -> bool:
        return self._t is not None

    @property
    def displacement(self) -> float:
        return float(self._c @ self._x)

    def _discrete(self, dt: float):
        key = int(round(dt * 1e7))  # 0.1 us buckets
        hit = self._cache.get(key)
        if hit is None:
            dt = key * 1e-7
            n = self.ORDER
            m = np.zeros((n + 2, n + 2))
            m[:n, :n] = self._a * dt
            m[:n, n] = self._b * dt
            m[n, n + 1] = 1.0
            e = linalg.expm(m)
            phi, g1, g2 = e[:n, :n], e[:n, n], e[:n, n + 1]
            hit = (phi, g1 - g2, g2)  # x+ = phi x + (g1 - g2) a0 + g2 a1  (first-order hold)
            if len(self._cache) > 256:
                self._cache.clear()
            self._cache[key] = hit
        return hit

    def step(self, t: float, a: float) -> float:
        """Advance to time t (s) with the vertical acceleration a (m/s^2) sampled at t."""
        if self._t is None:
            self._t, self._a_last, self.t_start = t, a, t
            return self.displacement
        dt = t - self._t
        if not dt > 0:
            raise ValueError(f"sample time {t} is not after {self._t}")
        phi, g0, g1 = self._discrete(dt)
        self._x = phi @ self._x + g0 * self._a_last + g1 * a
        self._t, self._a_last = t, a
        return self.displacement

    def response(self, freq_hz) -> np.ndarray:
        """H(i w): complex ratio of the displacement estimate to the true displacement."""
        s = 2j * np.pi * np.asarray(freq_hz, dtype=float) / self.wc
        return s**2 * np.polyval(_NUM, s) / np.polyval(_DEN, s)

    def settling_time(self, fraction: float = 0.01) -> float:
        """Warm-up time (s): when the free response of the filter has decayed to ``fraction``.

        After a (re)start the filter state is zero while the mount is already moving; the error
        this leaves is a free response of the filter, whose slowest mode is the five-fold pole
        at -w_c (envelope ~ (w_c t)^4 exp(-w_c t)).  Measured as the time after which the
        impulse response of z_hat / a (an initial velocity error) stays below ``fraction`` of
        its peak; it scales as 1 / w_c (13.5 / w_c, 215 s at 0.01 Hz for 1 %).
        """
        a, b, c, _ = signal.tf2ss(_NUM, _DEN)
        tau = np.linspace(0.0, 80.0, 8001)
        step = linalg.expm(a * (tau[1] - tau[0]))
        x, y = b[:, 0].copy(), np.empty(tau.size)
        for i in range(tau.size):
            y[i] = c[0] @ x
            x = step @ x
        big = np.nonzero(np.abs(y) > fraction * np.abs(y).max())[0]
        return float(tau[big[-1]] / self.wc)


@dataclasses.dataclass(frozen=True)
class Elevation:
    """A compensated reading at the instant ``t`` (s) of its range sample."""

    t: float
    eta: float  # wave elevation at the probe, m, z up, relative to the calm waterline
    range: float  # as measured, m
    mount_z: float  # estimated mount displacement, m
    cos_tilt: float
    settled: bool  # False during the filter's warm-up after a (re)start


class HeaveCompensator:
    """Streaming heave compensation: IMU samples + range samples -> ``Elevation`` values.

    ``add_imu`` and ``add_range`` both return the list of ``Elevation`` that became computable
    (a range waits until an IMU sample at or after its instant has arrived).  ``counts`` holds
    counters by reason; ``state`` is one of 'no_imu', 'warming_up', 'ok', 'reset';
    ``last_error`` the latest reason text.
    """

    def __init__(self, mount_height_m: float, corner_hz: float = 0.01,
                 warmup_s: float | None = None, max_imu_gap_s: float = 1.0,
                 max_range_wait_s: float = 0.5, history_s: float = 5.0, g: float = G,
                 mount_x_m: float = 0.0, cold_start_s: float = COLD_START_S):
        if not (math.isfinite(mount_height_m) and mount_height_m >= 0):
            raise ValueError(f"mount_height_m must be >= 0, got {mount_height_m}")
        if not math.isfinite(mount_x_m):
            raise ValueError(f"mount_x_m must be finite, got {mount_x_m}")
        self.mount_height_m = float(mount_height_m)
        self.mount_x_m = float(mount_x_m)
        self.filter = HeaveFilter(corner_hz)
        # mount_x_m != 0: rigid-body part from the attitude (z = filter(a_z) + (1 - H) k) and
        # the cold start (docs/how_it_works.md, "Cold start"); 0: the filter alone, settled
        # after its warm-up
        self.lever = HeaveFilter(corner_hz, complementary=True) if self.mount_x_m else None
        self.cold_start = ColdStart(corner_hz) if self.mount_x_m else None
        auto = cold_start_s if self.mount_x_m else self.filter.settling_time()
        self.warmup_s = auto if warmup_s is None or warmup_s < 0 else float(warmup_s)
        self.max_imu_gap_s = float(max_imu_gap_s)
        self.max_range_wait_s = float(max_range_wait_s)
        self.history_s = float(history_s)
        self.g = float(g)
        self.counts: dict[str, int] = {}
        self.last_error = ""
        self.resets = 0
        self._state = "no_imu"
        self._ht: list[float] = []  # IMU history: stamps, displacement, cos(tilt)
        self._hz: list[float] = []
        self._hc: list[float] = []
        self._pending: deque = deque()  # (t, range) waiting for the IMU to cover t
        self.imu_stamps = StampGuard()  # one stamp far off never becomes the reference
        self.range_stamps = StampGuard()

    # -- bookkeeping -------------------------------------------------------------------------
    def _count(self, reason: str, detail: str = "") -> None:
        self.counts[reason] = self.counts.get(reason, 0) + 1
        if detail:
            self.last_error = f"{reason}: {detail}"

    @property
    def state(self) -> str:
        if self._state == "reset" or not self.filter.started:
            return self._state
        return "ok" if self._ht and self._ht[-1] - self.filter.t_start >= self.warmup_s \
            else "warming_up"

    def reset(self, reason: str, detail: str = "") -> None:
        """Clear the filter and the IMU history; pending ranges are dropped with ``reason``."""
        if self.filter.started:
            self.resets += 1
        self._count(f"reset_{reason}", detail or reason)
        for _ in self._pending:
            self._count("range_dropped_reset")
        self._pending.clear()
        self.filter.reset()
        if self.lever is not None:
            self.lever.reset()
            self.cold_start.reset()
        self._ht.clear()
        self._hz.clear()
        self._hc.clear()
        self._state = "reset"

    # -- inputs ------------------------------------------------------------------------------
    def add_imu(self, t: float, orientation, specific_force,
                now: float | None = None) -> list[Elevation]:
        """One IMU sample: stamp (s), quaternion (x, y, z, w), body specific force (m/s^2);
        ``now`` = the receiver's clock (s), if any, for the stamp-outlier test."""
        held = self.imu_stamps.admit(t, now, (t, orientation, specific_force))
        if not held:
            self._count("imu_stamp_outlier", f"IMU stamp {t:.3f} is far from the stream's "
                        f"{self.imu_stamps.expected(now):.3f}")
        out: list[Elevation] = []
        for sample in held:
            out += self._add_imu(*sample)
        return out

    def _add_imu(self, t: float, orientation, specific_force) -> list[Elevation]:
        try:
            if not math.isfinite(t):
                raise ValueError("stamp is not finite")
            a, c, k = mount_kinematics(orientation, specific_force, self.mount_x_m, self.g)
            if not (math.isfinite(a) and math.isfinite(c)):
                raise ValueError("specific force is not finite")
        except ValueError as exc:
            self.reset("imu_invalid", f"IMU sample at t={t}: {exc}")
            return []
        if self._ht:
            last = self._ht[-1]
            if t <= last:
                self._count("imu_stamp_not_increasing", f"IMU stamp {t:.6f} <= {last:.6f}")
                return []
            gap = t - last
            if gap > self.max_imu_gap_s:
                self.reset("imu_gap", f"IMU gap of {gap:.3f} s > {self.max_imu_gap_s} s")
            elif len(self._ht) > 1 and gap > 2.5 * (last - self._ht[-2]):
                # lost IMU samples (best-effort transport): the filter integrates across the
                # gap with the acceleration linear in between; counted, no reset
                self._count("imu_gap_bridged", f"IMU gap of {gap:.3f} s bridged")
        z = self.filter.step(t, a)
        if self.lever is not None:
            z = self.cold_start.step(t, a, k, z + self.lever.step(t, k))
        if self._state in ("reset", "no_imu"):
            self._state = "running"
        self._ht.append(t)
        self._hz.append(z)
        self._hc.append(c)
        self._count("imu_samples")
        if len(self._ht) > 64 and self._ht[-1] - self._ht[0] > 2 * self.history_s:
            cut = bisect.bisect_left(self._ht, self._ht[-1] - self.history_s)
            del self._ht[:cut], self._hz[:cut], self._hc[:cut]
        return self._resolve()

    def add_range(self, t: float, range_m: float, now: float | None = None) -> list[Elevation]:
        """One range sample (m along the beam) at stamp t (s); ``now`` as for ``add_imu``."""
        if not (math.isfinite(t) and math.isfinite(range_m)):
            self._count("range_not_finite", f"range {range_m} at t={t}")
            return []
        held = self.range_stamps.admit(float(t), now, (float(t), float(range_m)))
        if not held:
            self._count("range_stamp_outlier", f"range stamp {t:.3f} is far from the stream's "
                        f"{self.range_stamps.expected(now):.3f}")
            return []
        self._pending.extend(held)
        self.counts["range_samples"] = self.counts.get("range_samples", 0) + len(held)
        # ranges the IMU has not covered within max_range_wait_s of range time are dropped
        while self._pending and self._pending[0][0] < t - self.max_range_wait_s \
                and not (self._ht and self._ht[-1] >= self._pending[0][0]):
            old = self._pending.popleft()
            self._count("range_no_imu", f"no IMU sample after range at t={old[0]:.3f}")
        return self._resolve()

    def _resolve(self) -> list[Elevation]:
        out: list[Elevation] = []
        if not self._ht:
            return out
        t_last = self._ht[-1]
        keep = deque()
        t_start = self.filter.t_start
        while self._pending:
            t, r = self._pending.popleft()
            if t > t_last:
                keep.append((t, r))
                continue
            if t < self._ht[0]:
                self._count("range_before_imu",
                            f"range at t={t:.3f} precedes the IMU history ({self._ht[0]:.3f})")
                continue
            i = bisect.bisect_left(self._ht, t)
            if self._ht[i] == t:
                z, c = self._hz[i], self._hc[i]
            else:
                t0, t1 = self._ht[i - 1], self._ht[i]
                w = (t - t0) / (t1 - t0)
                z = self._hz[i - 1] + w * (self._hz[i] - self._hz[i - 1])
                c = self._hc[i - 1] + w * (self._hc[i] - self._hc[i - 1])
            eta = self.mount_height_m + z - r * c
            out.append(Elevation(t, eta, r, z, c, t - t_start >= self.warmup_s))
            self._count("elevations")
        self._pending = keep
        return out
