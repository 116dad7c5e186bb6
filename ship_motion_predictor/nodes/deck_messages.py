"""Messages of the deck topic contract, built and read (ROS message types; no node here).

``/deck_motion_trajectory`` trajectory_msgs/msg/JointTrajectory and ``/landing_window``
diagnostic_msgs/msg/DiagnosticArray, as described in docs/interfaces.md.
"""

from __future__ import annotations

import math

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from trajectory_msgs.msg import JointTrajectory, JointTrajectoryPoint

from ..deck.deck_points import DeckTrajectory
from ..deck.landing_window import LandingWindow

TRAJECTORY_TOPIC = "/deck_motion_trajectory"
WINDOW_TOPIC = "/landing_window"
WINDOW_STATUS = "landing_window"


def set_time(stamp, t_s: float) -> None:
    """Float seconds (rounded to the microsecond) -> builtin_interfaces Time/Duration, in place."""
    us = int(round(t_s * 1e6))
    stamp.sec, rest = divmod(us, 1_000_000)
    stamp.nanosec = rest * 1000


def seconds(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def trajectory_message(traj: DeckTrajectory, stamp_s: float,
                       frame_id: str = "base_link") -> JointTrajectory:
    """header.stamp = data instant; points[h]: time_from_start, positions = values,
    effort = 1-sigma std."""
    msg = JointTrajectory()
    set_time(msg.header.stamp, stamp_s)
    msg.header.frame_id = frame_id
    msg.joint_names = list(traj.names)
    for h, pos, std in zip(traj.horizons_s.tolist(), traj.positions.tolist(), traj.std.tolist()):
        pt = JointTrajectoryPoint(positions=pos, effort=std)
        set_time(pt.time_from_start, h)
        msg.points.append(pt)
    return msg


def trajectory_arrays(msg: JointTrajectory):
    """(stamp_s, horizons_s, names, positions rows, std rows) of a deck trajectory message;
    std NaN where a point has no effort per joint.  ValueError if a point is malformed."""
    names = list(msg.joint_names)
    h = [seconds(p.time_from_start) for p in msg.points]
    pos = [list(p.positions) for p in msg.points]
    eff = [list(p.effort) if len(p.effort) == len(names) else [math.nan] * len(names)
           for p in msg.points]
    if any(len(r) != len(names) for r in pos):
        raise ValueError("a trajectory point has not one position per joint")
    return seconds(msg.header.stamp), h, names, pos, eff


def window_message(call: LandingWindow, header_stamp_s: float) -> DiagnosticArray:
    """One DiagnosticStatus ``landing_window``: level OK/WARN/ERROR, message = reason;
    header.stamp = ``header_stamp_s`` (the node clock, as on /diagnostics)."""
    msg = DiagnosticArray()
    set_time(msg.header.stamp, header_stamp_s)
    msg.status = [DiagnosticStatus(
        level=bytes([call.level]), name=WINDOW_STATUS, message=call.reason,
        values=[KeyValue(key=k, value=v) for k, v in call.values().items()])]
    return msg


def window_status(msg: DiagnosticArray):
    """(values dict, level, message) of the ``landing_window`` status, or None."""
    for st in msg.status:
        if st.name == WINDOW_STATUS:
            level = st.level[0] if isinstance(st.level, (bytes, bytearray)) else int(st.level)
            return {kv.key: kv.value for kv in st.values}, level, st.message
    return None
