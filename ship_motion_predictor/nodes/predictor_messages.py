"""Messages of the predictor's topic contract, built and read (docs/interfaces.md).

``predicted_pitch`` (PoseWithCovarianceStamped): stamp = t + T, orientation = pitch theta as
(0, sin(theta/2), 0, cos(theta/2)), covariance[28] = pitch variance (rad^2), the other
diagonal entries 1e9.  ``predicted_pitch_trajectory`` (JointTrajectory ``['pitch']``): stamp =
t, points[h] = (h / rate_hz, theta, 1-sigma std as effort).  Both preallocated and refilled.
"""

from __future__ import annotations

import math

from geometry_msgs.msg import PoseWithCovarianceStamped
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..engine.status import AdaptiveStatus, HorizonSkill
from ..physics.rotations import pitch_from_quaternion, yaw_from_quaternion
from .deck_messages import seconds as stamp_s  # noqa: F401 (this module's API)
from .deck_messages import set_time as set_stamp

UNKNOWN_VARIANCE = 1e9  #: covariance diagonal of everything but pitch
PITCH_COV_INDEX = 28  #: row 4 (pitch), col 4 of the 6x6 pose covariance


def imu_pitch(q) -> float:
    """REP-103 pitch (rad, bow-down +) of a geometry_msgs Quaternion."""
    return pitch_from_quaternion(q.x, q.y, q.z, q.w)


def imu_yaw(q) -> float:
    """REP-103 yaw (rad, ENU, counter-clockwise from east) of a geometry_msgs Quaternion."""
    return yaw_from_quaternion(q.x, q.y, q.z, q.w)


def imu_force(msg) -> tuple[tuple, tuple, bool]:
    """(orientation (x, y, z, w), specific force (x, y, z) m/s^2, whether the IMU gives it:
    covariance[0] != -1, REP-145) of a sensor_msgs Imu."""
    q, f = msg.orientation, msg.linear_acceleration
    return ((q.x, q.y, q.z, q.w), (f.x, f.y, f.z),
            msg.linear_acceleration_covariance[0] != -1.0)


class PitchPose:
    """``predicted_pitch`` of a prediction (one message, refilled)."""

    def __init__(self, frame_id: str):
        self.msg = PoseWithCovarianceStamped()
        self.msg.header.frame_id = frame_id
        cov = [0.0] * 36
        for i in (0, 7, 14, 21, 35):
            cov[i] = UNKNOWN_VARIANCE
        self.msg.pose.covariance = cov

    def fill(self, pred) -> PoseWithCovarianceStamped:
        msg = self.msg
        set_stamp(msg.header.stamp, pred.stamp_s + pred.horizon_s)
        q = msg.pose.pose.orientation
        q.y = math.sin(0.5 * pred.pitch_rad)
        q.w = math.cos(0.5 * pred.pitch_rad)
        msg.pose.covariance[PITCH_COV_INDEX] = pred.pitch_std_rad ** 2
        return msg


class PitchTrajectory:
    """``predicted_pitch_trajectory`` of a prediction (points rebuilt for a new plan only)."""

    def __init__(self, frame_id: str):
        self.msg = JointTrajectory()
        self.msg.header.frame_id = frame_id
        self.msg.joint_names = ["pitch"]
        self._horizons = None

    def fill(self, pred) -> JointTrajectory:
        horizons = pred.horizons_s
        if self._horizons is not horizons:  # new plan: new points
            pts = []
            for h in horizons:
                pt = JointTrajectoryPoint(positions=[0.0], effort=[0.0])
                ns = int(round(float(h) * 1e9))
                pt.time_from_start.sec, pt.time_from_start.nanosec = divmod(ns, 1_000_000_000)
                pts.append(pt)
            self.msg.points = pts
            self._horizons = horizons
        set_stamp(self.msg.header.stamp, pred.stamp_s)
        for pt, value, std in zip(self.msg.points, pred.trajectory_rad.tolist(),
                                  pred.trajectory_std_rad.tolist()):
            pt.positions[0] = value
            pt.effort[0] = std
        return self.msg


def adaptive_values(status: AdaptiveStatus | None, heave: AdaptiveStatus | None = None) -> dict:
    """/diagnostics values of the adaptive corrections (``StreamingPredictor.status()``'s
    ``adaptive`` and ``adaptive_heave``, at the node's horizon); none for the other methods."""
    if status is None:
        return {}
    out = {f"adaptive_{k}": getattr(status, k) for k in (
        "state", "effective_samples", "skill_vs_prior", "correction_size", "rms_error_rad",
        "active", "active_horizons")}
    out.update({f"adaptive_{k}": v for k, v in status.counters.items()})
    if heave is not None:  # rms_error_rad: in m for heave
        out.update({"adaptive_heave_state": heave.state,
                    "adaptive_heave_skill_vs_prior": heave.skill_vs_prior,
                    "adaptive_heave_rms_error_m": heave.rms_error_rad,
                    "adaptive_heave_active_horizons": heave.active_horizons})
    return out


def radar_values(status, checks) -> dict:
    """/diagnostics values of method ``radar`` (the engine's RadarStatus and the scan
    checks' counts); none for the other methods."""
    if status is None:
        return {}
    out = {f"radar_{k}": getattr(status, k) for k in (
        "age_s", "scans_used", "coverage", "trust_horizon_s", "active")}
    out["radar_gain"] = status.gain if status.gain is not None else math.nan
    out["radar_scans_accepted"] = checks.accepted
    out.update({f"radar_dropped_{k}": n for k, n in checks.dropped.items()})
    return out


def skill_values(skill: HorizonSkill, window_s: float) -> dict:
    """/diagnostics values of the online skill at the published horizon (NaN for n/a)."""

    def num(x):
        return math.nan if x is None else x

    return {"skill_window_s": window_s,
            "skill_relative_rms_error": num(skill.relative_rms_error),
            "skill_samples": skill.samples, "skill_rms_error_rad": num(skill.rms_error_rad),
            "skill_coverage_1sigma": num(skill.coverage_1sigma),
            "skill_model_error_std_rad": skill.model_error_std_rad}


def heave_values(skill: HorizonSkill | None, imu_heave) -> dict:
    """/diagnostics values of the heave skill at the published horizon, against the heave
    measured from /ship/imu (scored once settled: ``heave_settled``); none without K_z."""
    if skill is None:
        return {}

    def num(x):
        return math.nan if x is None else x

    est = imu_heave.estimate
    sensor_var = est.error_variance
    return {"heave_settled": est.settled, "heave_samples": skill.samples,
            "heave_relative_rms_error": num(skill.relative_rms_error),
            "heave_rms_error_m": num(skill.rms_error_rad),
            "heave_coverage_1sigma": num(skill.coverage_1sigma),
            "heave_model_error_std_m": skill.model_error_std_rad,
            "heave_sensor_std_m": math.sqrt(sensor_var) if sensor_var >= 0 else math.nan,
            "heave_imu_refused": imu_heave.refused}


def follow_values(follower, settings, grid_s: float) -> dict:
    """/diagnostics values of what the kernel follows (SI; degrees named so)."""
    k = follower.kernel if follower is not None else None
    m = follower.measured() if follower is not None else None
    wf = follower.waves_from if follower is not None else None
    return {
        "follow_ship_velocity": settings.follow_ship_velocity,
        "follow_ship_heading": settings.follow_ship_heading,
        "kernel_speed_m_s": k.speed_m_s if k else settings.speed_in_use_m_s,
        "kernel_heading_deg": math.degrees(k.heading_rad) if k else settings.heading_in_use_deg,
        "measured_speed_m_s": follower.speed.value if m and follower.speed.value is not None
        else math.nan,
        "measured_heading_deg": math.degrees(m.heading_rad) if m else math.nan,
        "waves_from_deg": math.degrees(wf) if wf is not None else math.nan,
        "kernel_pending": follower is not None and follower.pending is not None,
        "last_kernel_swap_age_s": (grid_s - follower.last_swap_s) if follower is not None
        else math.nan,
    }


def follow_problem(follower, grid_s: float) -> str | None:
    """One line when the followed conditions cannot be used (None: all well)."""
    if follower is None:
        return None
    if follower.refused:
        return f"kernel kept: {follower.refused}"
    stale = follower.stale(grid_s)
    if stale:
        k = follower.kernel
        return (f"{' and '.join(stale)} stale: kernel held at V {k.speed_m_s:.2f} m/s, "
                f"beta {math.degrees(k.heading_rad):.1f} deg")
    return None
