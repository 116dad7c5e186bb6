"""The ship's measured speed, yaw and heave of a record: what the engine's kernel follows and
its heave predictions are scored against offline."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np


def _empty():
    return np.zeros(0)


@dataclass(frozen=True)
class ShipRecord:
    """The ship's measured speed (stamps s, m/s), yaw (stamps s, rad ENU) and CG heave (stamps
    s, m, the sensor's error variance m^2: the settled samples
    :func:`~..sensor.ship_heave.settled_heave` gives) of a record."""

    speed_t: np.ndarray = field(default_factory=_empty)
    speed_m_s: np.ndarray = field(default_factory=_empty)
    yaw_t: np.ndarray = field(default_factory=_empty)
    yaw_rad: np.ndarray = field(default_factory=_empty)
    heave_t: np.ndarray = field(default_factory=_empty)
    heave_m: np.ndarray = field(default_factory=_empty)
    heave_var_m2: np.ndarray = field(default_factory=_empty)

    @classmethod
    def from_bag(cls, path, follow, velocity_topic: str, imu_topic: str,
                 measured_heave: bool = True) -> ShipRecord:
        """What the engine follows (``follow``: a FollowConfig) from a bag's topics, and the
        heave measured from the IMU's specific force (none without one, or if not
        ``measured_heave``)."""
        from ..bags import trial_bags as bag_io

        topics = bag_io.list_topics(path)
        empty = np.zeros(0)
        vt, v = (bag_io.read_ship_speed(path, velocity_topic)
                 if follow.speed and velocity_topic in topics else (empty, empty))
        yt, y = (bag_io.read_ship_yaw(path, imu_topic)
                 if follow.heading and imu_topic in topics else (empty, empty))
        heave = (empty, empty, empty)
        if measured_heave and imu_topic in topics:
            from ..bags.motion_records import read_imu
            from ..sensor.ship_heave import settled_heave

            t_i, q, f = read_imu(path, imu_topic)
            if f is not None:
                heave = settled_heave(t_i, q, f)
        return cls(vt, v, yt, y, *heave)
