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
from ..physics.rotations import pitch_from_quaternion
from .deck_messages import seconds as stamp_s  # noqa: F401 (this module's API)
from .deck_messages import set_time as set_stamp

UNKNOWN_VARIANCE = 1e9  #: covariance diagonal of everything but pitch
PITCH_COV_INDEX = 28  #: row 4 (pitch), col 4 of the 6x6 pose covariance


def imu_pitch(q) -> float:
    """REP-103 pitch (rad, bow-down +) of a geometry_msgs Quaternion."""
    return pitch_from_quaternion(q.x, q.y, q.z, q.w)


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


def adaptive_values(status: AdaptiveStatus | None) -> dict:
    """/diagnostics values of the adaptive correction (``StreamingPredictor.status()``'s
    ``adaptive``, at the node's horizon); none for the other methods."""
    if status is None:
        return {}
    out = {f"adaptive_{k}": getattr(status, k) for k in (
        "state", "effective_samples", "skill_vs_prior", "correction_size", "rms_error_rad",
        "active", "active_horizons")}
    out.update({f"adaptive_{k}": v for k, v in status.counters.items()})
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
