"""``predictor``: live deck-pitch prediction from the bow wave probe (Kaplan 1969).

``ros2 run ship_motion_predictor predictor --ros-args --params-file config/predictor.yaml``

Each ``/wave_height`` sample goes into the engine (:func:`~ship_motion_predictor.engine.setup.
make_engine`, the one ``evaluate`` runs offline); each completed grid step gives one prediction,
published at once on ``predicted_pitch`` and ``predicted_pitch_trajectory``
(:mod:`.predictor_messages`) while it is valid, then its deck trajectory and landing-window
call on ``/deck_motion_trajectory`` and ``/landing_window`` (:mod:`.predictor_deck`).
``/ship/imu`` pitch and heave (its specific force, :class:`~ship_motion_predictor.sensor.
ship_heave.ImuHeave`) score the predictions online; parameter changes rebuild the engine off
the data path (:mod:`.predictor_params`,
:class:`~ship_motion_predictor.engine.rebuild.EngineRebuilder`).  Topics, parameters and
diagnostics: docs/nodes/predictor.md.
"""

from __future__ import annotations

import os

# One BLAS thread: the per-sample mat-vecs are tiny, and OpenBLAS worker threads waking up on
# a busy machine cost milliseconds of latency and several % of a core.  Must precede numpy
# (imported by the message packages too).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import math
import sys
import time

from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped, TwistStamped
from rclpy.clock import Clock, ClockType
from rclpy.qos import HistoryPolicy, QoSProfile, ReliabilityPolicy
from sensor_msgs.msg import Imu, PointCloud2
from trajectory_msgs.msg import JointTrajectory

from ..bags.radar_scans import RADAR_ELEVATION
from ..engine.background import ThreadedRunner
from ..engine.rebuild import EngineRebuilder, RawInputLog
from ..engine.setup import make_engine
from ..radar_checks import ScanValidator
from ..sensor.ship_heave import ImuHeave
from . import predictor_inputs as inputs
from . import predictor_messages as pm
from . import predictor_params as pp
from .common import ConfigError, Diagnostics, NodeBase, declare, run_node
from .predictor_deck import DeckOutputs
from .predictor_messages import PitchPose, PitchTrajectory, imu_pitch, imu_yaw, stamp_s

NODE_NAME = "predictor"
NO_INPUT_S = 2.0  #: no accepted /wave_height this long (or stale_after_s if shorter): WARN


class PredictorNode(NodeBase):
    def __init__(self):
        super().__init__(NODE_NAME)
        self.p = declare(self, pp.PARAMS, pp.check, self._on_parameters)
        self.frame_id = self.p["frame_id"]
        self.errors = inputs.SourceErrors()  # velocity, follow, rebuild, imu, wave
        # engine; its periodic heavy work runs in a worker thread, its kernel builds (new
        # speed or heading) in another, both started after publishing; rebuilt engines are
        # warmed with the raw input logged here
        settings = pp.settings(self.p)
        self.input_log = RawInputLog()
        self.rebuilder = EngineRebuilder(self.input_log, self._engine_failed)
        self.runner = ThreadedRunner(hold=True)
        self.kernel_runner = ThreadedRunner(hold=True)
        try:
            self.setup = self.rebuilder.resolve(pp.engine_setup(settings))
            self.engine = make_engine(self.setup, self.runner, self.kernel_runner)
        except (ValueError, OSError) as exc:
            self.close()
            raise ConfigError(f"cannot build the kernel: {exc}") from None
        self.active_settings = settings
        self.wave_health = inputs.StreamHealth("/wave_height", inputs.WAVE_REJECTIONS, "accepted")
        self.imu_health = inputs.StreamHealth("/ship/imu", inputs.PITCH_REJECTIONS)
        self.imu_heave = ImuHeave()  # the measured heave (scored once settled)
        self.input_log.keep_for(self.engine)
        self.rebuilds = 0
        self.rebuild_s = math.nan
        self.pose = PitchPose(self.frame_id)  # messages, preallocated
        self.traj = PitchTrajectory(self.frame_id)
        self.deck = DeckOutputs(self, self.p, self.frame_id)
        self._last_stamp = math.nan
        self.clock_watch = inputs.ClockWatch()
        # ROS interfaces
        out_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST,
                             depth=self.p["output_queue_depth"],
                             reliability=ReliabilityPolicy.RELIABLE)
        in_qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=self.p["input_queue_depth"],
                            reliability=ReliabilityPolicy.BEST_EFFORT)
        self.pub_pitch = self.create_publisher(PoseWithCovarianceStamped, "predicted_pitch",
                                               out_qos)
        self.pub_traj = self.create_publisher(JointTrajectory, "predicted_pitch_trajectory",
                                              out_qos)
        self.create_subscription(PointStamped, "/wave_height", self._on_wave, in_qos)
        self.create_subscription(Imu, "/ship/imu", self._on_imu, in_qos)
        self.create_subscription(TwistStamped, "/ship/velocity", self._on_velocity, out_qos)
        self.radar_checks = ScanValidator()  # method radar: the scans, checked, to the engine
        if settings.method == "radar":
            self.create_subscription(PointCloud2, RADAR_ELEVATION, self._on_radar, in_qos)
        self.diag = Diagnostics(self, hardware_id="ship_motion_predictor")
        self.steady = Clock(clock_type=ClockType.STEADY_TIME)
        self.create_timer(self.p["diagnostics_period_s"], self._diagnostics, clock=self.steady)
        # per-period statistics
        self.published = 0
        self.withheld = 0
        self._period_msgs = 0
        self._period_compute = 0.0
        self._period_compute_max = 0.0
        self._period_t0 = time.monotonic()
        # GIL: a thread that wants the GIL gets it after at most the switch interval (5 ms by
        # default).  The background jobs start only after a sample's predictions are
        # published and end long before the next sample (10-40 ms of the 100 ms at 10 Hz),
        # but the rebuild thread (warming a new engine for ~1 s) and a job that overruns
        # compete with the data path; 0.5 ms bounds what that costs a sample.
        sys.setswitchinterval(0.0005)
        self.get_logger().info(
            f"{self.setup.transfer_function.name}: V {settings.speed_in_use_m_s:.3f} m/s, beta "
            f"{settings.heading_deg:g} deg, probe x {self.setup.probe_x_m:.2f} m, "
            f"{self.engine.method}, T {settings.horizon_s:g} s, "
            f"T_max {settings.max_horizon_s:g} s, tau_e {settings.kernel_length_s:g} s, "
            f"{settings.rate_hz:g} Hz")

    # ------------------------------------------------------------ settings
    def _on_parameters(self, changed: dict) -> None:
        """After an accepted change (parameter-service thread): schedule a rebuild."""
        self.p.update(changed)
        if pp.DECK_PARAMS & set(changed):
            self.deck.configure(self.p)
        if pp.ENGINE_PARAMS & set(changed):
            self._rebuild()

    def _rebuild(self) -> None:
        settings = pp.settings(self.p, self.engine.follower)
        # the residuals survive a rebuild unless the predictor itself changes (a new kernel,
        # method or grid): then they start afresh, as StreamingPredictor.reconfigure does
        with_pitch = pp.same_predictor(settings, self.active_settings)
        self.rebuilder.request(pp.engine_setup(settings), with_pitch, tag=settings)

    def _engine_failed(self, settings, reason) -> None:
        self.errors.set("rebuild", f"rebuild failed, keeping the previous settings: {reason}")
        self.get_logger().error(self.errors["rebuild"])

    def _install_pending(self) -> None:
        """Data path: swap in the rebuilt engine (caught up with the newest samples)."""
        built = self.rebuilder.install(self.engine, self.runner, self.kernel_runner)
        if built is None:
            return
        settings = built.tag
        self.engine, self.setup, self.active_settings = built.engine, built.setup, settings
        self.rebuilds += 1
        self.rebuild_s = built.seconds
        self.errors.set("rebuild", None)
        self.get_logger().info(
            f"now {built.engine.method}, T {settings.horizon_s:g} s, "
            f"V {settings.speed_in_use_m_s:.3f} m/s, beta {settings.heading_deg:g} deg "
            f"(rebuilt in {built.seconds:.2f} s)")

    # ----------------------------------------------------------- data path
    def _on_wave(self, msg: PointStamped) -> None:
        t0 = time.perf_counter()
        t, v = stamp_s(msg.header.stamp), msg.point.z
        self._before_input()
        self.wave_health.before(self.engine.counters)
        preds = self.engine.push(t, v)
        if self.wave_health.after(self.engine.counters, time.monotonic()):  # warms a rebuild
            self.input_log.add_wave(t, v)
        for pred in preds:
            self._publish(pred)
        for pred in preds:  # the deck after the pitch: it takes ~1 ms
            self.deck.publish(self.engine, pred)
            self._last_stamp = pred.stamp_s
        self.runner.release()  # background work due at this sample: now, after publishing
        self.kernel_runner.release()
        dt = time.perf_counter() - t0
        self._period_msgs += 1
        self._period_compute += dt
        self._period_compute_max = max(self._period_compute_max, dt)

    def _before_input(self) -> None:
        """Install a rebuilt engine; the node's clock going back (a /clock reset under
        use_sim_time, a documented reset) restarts the input streams."""
        if self.rebuilder.ready is not None:
            self._install_pending()
        if self.clock_watch.went_back(self.get_clock().now().nanoseconds * 1e-9):
            self.engine.restart_streams()

    def _publish(self, pred) -> None:
        if not pred.valid:
            self.withheld += 1
            return
        self.pub_pitch.publish(self.pose.fill(pred))
        self.published += 1
        if self.p["publish_trajectory"]:
            self.pub_traj.publish(self.traj.fill(pred))

    # ------------------------------------------------------ other inputs
    def _on_imu(self, msg: Imu) -> None:
        """Measured pitch and heave: the engine scores its own earlier predictions (online
        skill) and learns the model-error terms of its stds; kept for rebuilt engines."""
        t = stamp_s(msg.header.stamp)
        y = imu_pitch(msg.orientation)
        self._before_input()
        self.imu_health.before(self.engine.counters)
        self.engine.push_pitch(t, y)
        if self.imu_health.after(self.engine.counters, time.monotonic()):
            self.input_log.add_pitch(t, y)
        z = self.imu_heave.sample(t, *pm.imu_force(msg))  # None while settling
        if z is not None:
            self.engine.push_heave(t, *z)
            self.input_log.add_heave(t, *z)
        yaw = imu_yaw(msg.orientation)  # the ship's heading: the kernel follows beta
        if self.engine.push_yaw(t, yaw) is None:
            self.input_log.add_yaw(t, yaw)

    def _on_velocity(self, msg: TwistStamped) -> None:
        """Measured speed: the kernel follows it (engine, on the wave grid)."""
        t, v = stamp_s(msg.header.stamp), msg.twist.linear.x
        self._before_input()
        why = self.engine.push_speed(t, v)
        self.errors.set("velocity", why and f"/ship/velocity: {why}")
        if why is None:
            self.input_log.add_speed(t, v)

    def _on_radar(self, msg: PointCloud2) -> None:
        """A wave-radar scan: checked (counted and dropped if bad), queued in the engine."""
        scan = self.radar_checks.check(msg, self.get_clock().now().nanoseconds)
        self.errors.set("radar", None if scan is not None else self.radar_checks.last_reason)
        if scan is not None:
            self.engine.push_radar(scan)
            self.input_log.add_scan(scan)  # a rebuilt engine's field starts from them

    # ---------------------------------------------------------- diagnostics
    def _diagnostics(self) -> None:
        if self.rebuilder.ready is not None:  # no input flowing: install a rebuilt engine here
            self._install_pending()
        now = time.monotonic()
        period = max(now - self._period_t0, 1e-9)
        e = self.engine
        st = e.status()
        s = self.active_settings
        fill = min(1.0, st.buffered_s / max(e.n_taps * e.dt, 1e-9))
        n = self._period_msgs
        values = {
            "validity": st.validity, "method": st.method, "horizon_s": st.horizon_s,
            "max_horizon_s": s.max_horizon_s, "kernel_length_s": s.kernel_length_s,
            "rate_hz": s.rate_hz, "input_rate_hz": n / period,
            "input_interval_s": (st.input_interval_s if st.input_interval_s is not None
                                 else math.nan),
            "buffer_fill": fill, "buffered_s": st.buffered_s,
            "published": self.published, "withheld": self.withheld,
            "compute_ms_mean": 1e3 * self._period_compute / n if n else math.nan,
            "compute_ms_max": 1e3 * self._period_compute_max if n else math.nan,
            "probe_x_m": self.setup.probe_x_m,
            "transfer_function": self.setup.transfer_function.name,
            "rebuilds": self.rebuilds, "rebuild_s": self.rebuild_s,
            "rebuild_in_progress": self.rebuilder.in_progress,
            "wave_model_refits": st.wave_model_refits,
        }
        values.update(pm.follow_values(e.follower, s, e.last_grid_s))
        values.update(st.counters)
        values.update(pm.skill_values(st.online_skill, s.skill_window_s))
        values.update(pm.heave_values(st.heave_skill, self.imu_heave))
        values["background_jobs_pending"] = st.background_jobs_pending
        values.update(pm.adaptive_values(st.adaptive, st.adaptive_heave))
        values.update(pm.radar_values(st.radar, self.radar_checks))
        values.update(self.deck.diagnostics())
        self.deck.stale(self.wave_health.age(now), self._last_stamp)  # accepted input only
        outage = self.wave_health.outage(now, min(NO_INPUT_S, self.deck.settings.stale_after_s))
        self.errors.set("wave", outage)
        self.errors.set("imu", self.imu_health.outage(now, NO_INPUT_S, optional=True))
        self.errors.set("follow", pm.follow_problem(e.follower, e.last_grid_s))
        values["last_error"] = self.errors.text()
        if st.validity == "valid" and not self.errors:
            level, text = Diagnostics.OK, f"valid, T {st.horizon_s:g} s"
        elif outage:
            level, text = Diagnostics.WARN, outage
        elif st.validity != "valid":
            level, text = Diagnostics.WARN, "refilling: predictions withheld"
        else:
            level, text = Diagnostics.WARN, self.errors.text()
        self.diag.report(f"{self.get_name()}: prediction", level, text, values)
        self._period_msgs = 0
        self._period_compute = 0.0
        self._period_compute_max = 0.0
        self._period_t0 = now

    def close(self) -> None:
        self.rebuilder.stop()
        self.runner.shutdown(wait=False)
        self.kernel_runner.shutdown(wait=False)


def main(args=None) -> int:
    return run_node(PredictorNode, args)


if __name__ == "__main__":
    raise SystemExit(main())
