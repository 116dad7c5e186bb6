"""The predictor's deck outputs: ``/deck_motion_trajectory`` and ``/landing_window``
(docs/interfaces.md; messages as :mod:`.deck_messages` builds them).

Each prediction: its deck forecast (:class:`~ship_motion_predictor.deck.forecast.
WindowCaller`, the code ``evaluate --windows`` runs offline) is published as a JointTrajectory
(valid predictions with heave only) and its landing-window call as a DiagnosticArray (every
grid step: red while refilling).  With no accepted ``/wave_height`` for ``stale_after_s`` (wall
clock; rejected samples do not count) the diagnostics timer publishes a red ``stale input``
call.
"""

from __future__ import annotations

import math
from array import array

import numpy as np
from diagnostic_msgs.msg import DiagnosticArray
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from trajectory_msgs.msg import JointTrajectory

from ..deck.deck_points import DeckTrajectory
from ..deck.forecast import WindowCaller
from ..deck.landing_window import LandingWindow, assess
from . import predictor_params as pp
from .deck_messages import (
    TRAJECTORY_TOPIC,
    WINDOW_TOPIC,
    set_time,
    trajectory_message,
    window_message,
)


class DeckTrajectoryFill:
    """``/deck_motion_trajectory`` of a deck trajectory: one message, its points rebuilt for a
    new horizon grid only, refilled in place (as :func:`.deck_messages.trajectory_message`)."""

    def __init__(self, frame_id: str):
        self.frame_id = frame_id
        self.msg: JointTrajectory | None = None
        self._key = None

    def fill(self, traj: DeckTrajectory, stamp_s: float) -> JointTrajectory:
        key = (traj.names, traj.horizons_s.tobytes())
        if key != self._key:
            self.msg = trajectory_message(traj, stamp_s, self.frame_id)
            self._key = key
            return self.msg
        set_time(self.msg.header.stamp, stamp_s)
        n = len(traj.names)
        pos, std = array("d"), array("d")
        pos.frombytes(np.ascontiguousarray(traj.positions, dtype=float).tobytes())
        std.frombytes(np.ascontiguousarray(traj.std, dtype=float).tobytes())
        for i, pt in enumerate(self.msg.points):
            pt.positions[:] = pos[i * n:(i + 1) * n]
            pt.effort[:] = std[i * n:(i + 1) * n]
        return self.msg


class DeckOutputs:
    """The two deck topics of a predictor node (settings from its parameters, live)."""

    def __init__(self, node, params: dict, frame_id: str):
        qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=params["output_queue_depth"],
                         reliability=ReliabilityPolicy.RELIABLE)
        self.pub_traj = node.create_publisher(JointTrajectory, TRAJECTORY_TOPIC, qos)
        self.pub_window = node.create_publisher(DiagnosticArray, WINDOW_TOPIC, qos)
        self.clock = node.get_clock()
        self.traj_msg = DeckTrajectoryFill(frame_id)
        self.last: LandingWindow | None = None  #: the last call published
        self.published = 0
        self.configure(params)

    def configure(self, p: dict) -> None:
        """New parameter values (any thread: the objects are swapped whole)."""
        self.enabled = p["publish_deck"]
        self.settings = pp.window_settings(p)
        self.caller = WindowCaller(pp.deck_points(p), p["trust_threshold"])

    def _now_s(self) -> float:
        return self.clock.now().nanoseconds * 1e-9

    def publish(self, engine, pred) -> None:
        """The deck trajectory and landing-window call of one prediction of ``engine``."""
        if not self.enabled:
            return
        traj, call = self.caller.call(engine, pred, self.settings)
        if traj is not None:
            self.pub_traj.publish(self.traj_msg.fill(traj, pred.stamp_s))
        self._send(call)

    def stale(self, input_age_s: float, stamp_s: float) -> None:
        """No input for ``input_age_s`` (wall clock): a red call if that is stale."""
        if self.enabled and not input_age_s <= self.settings.stale_after_s:
            self._send(assess(None, self.settings, self.caller.trust_s, stamp_s=stamp_s,
                              input_age_s=input_age_s))

    def _send(self, call: LandingWindow) -> None:
        self.pub_window.publish(window_message(call, self._now_s()))
        self.last = call
        self.published += 1

    def diagnostics(self) -> dict:
        """Values for the predictor's /diagnostics."""
        c = self.last
        return {"deck_published": self.enabled, "landing_window": c.state if c else "none",
                "trust_horizon_s": self.caller.trust_s,
                "time_to_window_s": c.time_to_window_s if c else math.nan,
                "landing_window_calls": self.published}
