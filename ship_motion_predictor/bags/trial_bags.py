"""Trial MCAP files (ROS 2 profile): write a simulated trial, read topics back as arrays.

Layout (the project's topic contract; the live nodes use the same names, types and frames):

=========================  ==============================  =====================================
topic                      type                            content
=========================  ==============================  =====================================
/wave_height               geometry_msgs/msg/PointStamped  point.z = heave-compensated wave
                                                           elevation at the probe (m, z up),
                                                           frame 'wave_probe'
/ship/imu                  sensor_msgs/msg/Imu             at the CG, frame 'base_link': attitude
                                                           quaternion (REP-103: pitch bow-down
                                                           +, yaw CCW from east, ENU),
                                                           angular_velocity = body rates (y =
                                                           pitch rate; x, z from the yaw rate),
                                                           linear_acceleration = specific force
/wave_sensor/range         sensor_msgs/msg/Range           raw downward range (m), 'wave_sensor'
/wave_sensor/imu           sensor_msgs/msg/Imu             at the sensor mount, 'wave_sensor':
                                                           orientation, specific force (body)
/ship/velocity             geometry_msgs/msg/TwistStamped  linear.x = speed now (m/s), 1 Hz
/sim/wave_height_true      geometry_msgs/msg/PointStamped  truth: noise-free probe elevation
/sim/heave                 geometry_msgs/msg/PointStamped  truth: CG heave in point.z
/sim/wave_cg               geometry_msgs/msg/PointStamped  truth: wave elevation at the CG
/sim/imu                   sensor_msgs/msg/Imu             truth: /ship/imu without the IMU's
                                                           errors (true attitude)
=========================  ==============================  =====================================

With ``simulate --radar`` also /wave_radar/elevation (sensor_msgs/msg/PointCloud2, the wave
radar: :mod:`.radar_scans`), an extra topic (:mod:`.extra_topics`) beside these.

Schemas are ``ros2msg`` text from :mod:`.messages`, messages CDR, chunks zstd, log_time =
publish_time = header stamp.  Each channel carries rosbag2 Jazzy's ``offered_qos_profiles``
YAML (version 9: string enums; best effort for the raw sensor topics, reliable for the rest)
and its ``topic_type_hash`` (RIHS01, from the installed type description).
The trial description is an MCAP metadata record named ``ship_motion_predictor.trial``.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np

from ..files import replacing
from ..physics.rotations import pitch_from_quaternion as quaternion_pitch
from ..physics.rotations import yaw_from_quaternion as quaternion_yaw
from . import messages as rm
from .bag_topics import BagTopics
from .cdr_layout import fixed_layout, float64_fields, header_stamps_s
from .errors import BagError
from .extra_topics import ExtraTopic, PendingTopic
from .qos import qos_profile
from .reader import BagReader, TopicData
from .writer import Rosbag2McapWriter

TRIAL_METADATA_NAME = "ship_motion_predictor.trial"
#: trial time per block of one-topic chunks in a written trial (s)
BLOCK_S = 60.0
WAVE_RECORD_METADATA_NAME = "ship_motion_predictor.wave_record"

WAVE_HEIGHT = "/wave_height"
SHIP_IMU = "/ship/imu"
SENSOR_RANGE = "/wave_sensor/range"
SENSOR_IMU = "/wave_sensor/imu"
SHIP_VELOCITY = "/ship/velocity"
TRUE_WAVE_HEIGHT = "/sim/wave_height_true"
TRUE_HEAVE = "/sim/heave"
TRUE_WAVE_CG = "/sim/wave_cg"
TRUE_IMU = "/sim/imu"

PROBE_FRAME = "wave_probe"
BASE_FRAME = "base_link"
SENSOR_FRAME = "wave_sensor"

POINT_STAMPED = "geometry_msgs/msg/PointStamped"
IMU = "sensor_msgs/msg/Imu"
RANGE = "sensor_msgs/msg/Range"
TWIST_STAMPED = "geometry_msgs/msg/TwistStamped"

#: topic -> ROS type (the contract)
TOPIC_TYPES = {
    WAVE_HEIGHT: POINT_STAMPED,
    SHIP_IMU: IMU,
    SENSOR_RANGE: RANGE,
    SENSOR_IMU: IMU,
    SHIP_VELOCITY: TWIST_STAMPED,
    TRUE_WAVE_HEIGHT: POINT_STAMPED,
    TRUE_HEAVE: POINT_STAMPED,
    TRUE_WAVE_CG: POINT_STAMPED,
    TRUE_IMU: IMU,
}

#: sensor_msgs/Range constants and the simulated sensor's nominal characteristics
RANGE_ULTRASOUND, RANGE_INFRARED = 0, 1
RANGE_RADIATION_TYPE = RANGE_INFRARED  # laser range finder
RANGE_FIELD_OF_VIEW_RAD = math.radians(3.0)
RANGE_MIN_M = 0.5
RANGE_MAX_M = 80.0
#: nominal (1-sigma^2) covariances written on the simulated IMUs
IMU_ORIENTATION_VAR_RAD2 = math.radians(0.01) ** 2
IMU_ANGULAR_VELOCITY_VAR = math.radians(0.01) ** 2  # (rad/s)^2
IMU_LINEAR_ACCELERATION_VAR = 0.005**2  # (m/s^2)^2

#: offered QoS of the trial topics, as rosbag2 records them (history keep_last)
SENSOR_DATA_QOS = [qos_profile("keep_last", 5, "best_effort")]  # rclcpp::SensorDataQoS
RELIABLE_QOS = [qos_profile("keep_last", 10, "reliable")]  # rclcpp default
#: topic -> offered QoS (raw sensor streams best effort, derived and truth topics reliable)
TOPIC_QOS = {
    topic: SENSOR_DATA_QOS if topic in (SHIP_IMU, SENSOR_RANGE, SENSOR_IMU) else RELIABLE_QOS
    for topic in TOPIC_TYPES
}


# -- messages (shared with the live sea_simulator node) -------------------------------------

def header(t_ns: int, frame: str) -> dict:
    return {"stamp": rm.stamp(t_ns), "frame_id": frame}


def _diag(var: float) -> list:
    return [var, 0.0, 0.0, 0.0, var, 0.0, 0.0, 0.0, var]


def imu_message(t_ns, frame, q, omega_y, f, omega_x=0.0, omega_z=0.0) -> dict:
    """sensor_msgs/Imu: orientation (x, y, z, w), body rates (pitch rate on y), specific
    force (body)."""
    return {
        "header": header(t_ns, frame),
        "orientation": {"x": float(q[0]), "y": float(q[1]), "z": float(q[2]), "w": float(q[3])},
        "orientation_covariance": _diag(IMU_ORIENTATION_VAR_RAD2),
        "angular_velocity": {"x": float(omega_x), "y": float(omega_y), "z": float(omega_z)},
        "angular_velocity_covariance": _diag(IMU_ANGULAR_VELOCITY_VAR),
        "linear_acceleration": {"x": float(f[0]), "y": float(f[1]), "z": float(f[2])},
        "linear_acceleration_covariance": _diag(IMU_LINEAR_ACCELERATION_VAR),
    }


def point_message(t_ns, frame, z) -> dict:
    """geometry_msgs/PointStamped with the value in point.z."""
    return {"header": header(t_ns, frame), "point": {"x": 0.0, "y": 0.0, "z": float(z)}}


def velocity_message(t_ns: int, speed_m_s: float) -> dict:
    """geometry_msgs/TwistStamped: speed through water in twist.linear.x (m/s)."""
    return {"header": header(t_ns, BASE_FRAME),
            "twist": {"linear": {"x": float(speed_m_s), "y": 0.0, "z": 0.0},
                      "angular": {"x": 0.0, "y": 0.0, "z": 0.0}}}


def body_rates(data: dict, i: int) -> tuple[float, float, float]:
    """(x, y, z) body angular velocity of sample ``i`` (rad/s): R = R_z(psi) R_y(theta) turns
    at (-psi' sin theta, theta', psi' cos theta); exactly (0, theta', 0) without a yaw rate."""
    rate = float(data["yaw_rate"][i]) if "yaw_rate" in data else 0.0
    pitch_rate = float(data["pitch_rate"][i])
    if rate == 0.0:
        return 0.0, pitch_rate, 0.0
    th = float(data["pitch"][i])
    return -rate * math.sin(th), pitch_rate, rate * math.cos(th)


def sample_messages(data: dict, i: int, t_ns: int, noise_m: float) -> dict:
    """topic -> message dict for sample ``i`` of :meth:`simulator.SeaTrial.sample` output
    (every topic of the contract but /ship/velocity, which is 1 Hz: :func:`sample_velocity`)."""
    q = data["orientation"][i]
    q_ship = data["imu_orientation"][i] if "imu_orientation" in data else q  # its measurement
    wx, wy, wz = body_rates(data, i)
    return {
        WAVE_HEIGHT: point_message(t_ns, PROBE_FRAME, data["eta_probe"][i]),
        SHIP_IMU: imu_message(t_ns, BASE_FRAME, q_ship, wy,
                              data.get("imu_specific_force", data["cg_specific_force"])[i],
                              wx, wz),
        SENSOR_RANGE: {
            "header": header(t_ns, SENSOR_FRAME), "radiation_type": RANGE_RADIATION_TYPE,
            "field_of_view": RANGE_FIELD_OF_VIEW_RAD, "min_range": RANGE_MIN_M,
            "max_range": RANGE_MAX_M, "range": float(data["range"][i]),
            "variance": float(noise_m) ** 2},
        SENSOR_IMU: imu_message(t_ns, SENSOR_FRAME, q, wy, data["mount_specific_force"][i],
                                wx, wz),
        TRUE_WAVE_HEIGHT: point_message(t_ns, PROBE_FRAME, data["eta_probe_true"][i]),
        TRUE_HEAVE: point_message(t_ns, BASE_FRAME, data["heave"][i]),
        TRUE_WAVE_CG: point_message(t_ns, BASE_FRAME, data["eta_cg"][i]),
        TRUE_IMU: imu_message(t_ns, BASE_FRAME, q, wy, data["cg_specific_force"][i], wx, wz),
    }


def sample_velocity(data: dict, i: int, t_ns: int, speed_m_s: float) -> dict:
    """/ship/velocity of sample ``i``: the ship's speed then (``speed_m_s`` where the data
    carry no ``speed`` record)."""
    return velocity_message(t_ns, data["speed"][i] if "speed" in data else speed_m_s)


# -- writing --------------------------------------------------------------------------------

def _open_writer(path: Path, topics) -> Rosbag2McapWriter:
    """A rosbag2-compatible writer for an offline file (chunks by size, not by time)."""
    w = Rosbag2McapWriter(path, chunk_duration_s=1e9, fsync=False)
    for topic in topics:
        w.add_topic(topic, TOPIC_TYPES[topic], TOPIC_QOS[topic])
    return w


def write_trial(path, trial, extra: list[ExtraTopic] = ()) -> Path:
    """Write ``trial`` (:class:`simulator.Trial`) and the ``extra`` topics to the MCAP file
    ``path``; returns the path.

    Written to a temporary file and renamed (:func:`files.replacing`), so a failed write
    leaves no half bag behind and a symlink, FIFO or device at ``path`` is refused.
    log_time = publish_time = the header stamp.  Each chunk holds one topic (written in
    blocks of ``BLOCK_S`` trial seconds), so a reader of one topic decompresses only that
    topic's chunks (mcap's chunk indexes list the channels of each chunk).
    """
    with replacing(path) as tmp:
        _write_trial_file(tmp, trial, list(extra))
    return Path(path)


def _write_trial_file(tmp: Path, trial, extra: list[ExtraTopic]) -> None:
    d = trial.data
    sec = np.floor(trial.t_s + 1e-9)
    velocity_at = np.concatenate(([True], sec[1:] > sec[:-1]))
    enc = {t: rm.encoder(t) for t in set(TOPIC_TYPES.values())}
    stamps = [int(s) for s in trial.stamps_ns]
    per_block = max(1, int(round(BLOCK_S * trial.config.rate_hz)))
    w = _open_writer(tmp, TOPIC_TYPES)
    for x in extra:
        w.add_topic(x.topic, x.type, x.qos)
    pending = [PendingTopic(x) for x in extra]
    for first in range(0, len(stamps), per_block):
        block = {topic: [] for topic in TOPIC_TYPES}
        for i in range(first, min(first + per_block, len(stamps))):
            msgs = sample_messages(d, i, stamps[i], trial.config.noise_m)
            if velocity_at[i]:
                msgs[SHIP_VELOCITY] = sample_velocity(d, i, stamps[i], trial.config.speed_m_s)
            for topic, msg in msgs.items():
                block[topic].append((stamps[i], enc[TOPIC_TYPES[topic]](msg)))
        for topic, items in block.items():
            for t_ns, data in items:
                w.write(topic, data, t_ns, t_ns)
            w.flush()
        last = first + per_block >= len(stamps)
        for p in pending:  # the extra topics' messages of this block (all of them after it)
            p.write_until(w, math.inf if last else stamps[first + per_block - 1])
    w.add_metadata(TRIAL_METADATA_NAME, {k: str(v) for k, v in trial.metadata().items()})
    for x in extra:
        if x.metadata is not None:
            w.add_metadata(x.metadata[0], {k: str(v) for k, v in x.metadata[1].items()})
    w.close()


def write_wave_record(path, record) -> Path:
    """Write a measured wave record (``wave_record.WaveRecord``: t_s epoch s, eta_m m) as
    /wave_height PointStamped messages (frame 'wave_probe', stamp = sample time), plus a
    ``ship_motion_predictor.bags.wave_records`` metadata record (source and row counts)."""
    t = np.asarray(record.t_s, float)
    eta = np.asarray(record.eta_m, float)
    if t.shape != eta.shape or t.ndim != 1:
        raise ValueError("wave record needs 1-D t_s and eta_m of equal length")
    stamps = np.rint(t * 1e9).astype(np.int64)
    if np.any(np.diff(stamps) <= 0):
        raise ValueError("wave record stamps must be strictly increasing")
    enc = rm.encoder(POINT_STAMPED)
    with replacing(path) as tmp:
        w = _open_writer(tmp, [WAVE_HEIGHT])
        for t_ns, z in zip(stamps.tolist(), eta.tolist()):
            w.write(WAVE_HEIGHT, enc(point_message(t_ns, PROBE_FRAME, z)), t_ns, t_ns)
        meta = {"source": str(getattr(record, "source", ""))}
        meta.update({f"count_{k}": str(v) for k, v in getattr(record, "counts", {}).items()})
        w.add_metadata(WAVE_RECORD_METADATA_NAME, meta)
        w.close()
    return Path(path)


# -- reading --------------------------------------------------------------------------------

# The readers take a bag's path, or a BagTopics (topics read in one pass) in its place.

def list_topics(path) -> dict:
    """topic -> (ROS type, message count) of a bag."""
    if isinstance(path, BagTopics):
        return dict(path.topics)
    with BagReader(path) as bag:
        return {t.name: (t.type, t.message_count) for t in bag.topics.values()}


def read_metadata(path, name: str = TRIAL_METADATA_NAME) -> dict:
    """The metadata record ``name`` (default: the trial's) as a dict of strings ({} if none)."""
    if isinstance(path, BagTopics):
        return path.metadata(name)
    with BagReader(path) as bag:
        return bag.metadata().get(name, {})


def _read(path, topic: str, wanted: str | None = None) -> TopicData:
    """One topic of a bag, checked to have type ``wanted``."""
    if isinstance(path, BagTopics):
        data = path.topic(topic)
    else:
        with BagReader(path) as bag:
            data = bag.raw_topics([topic])[topic]
    if wanted is not None and rm.normalize_type(data.type) != wanted:
        raise BagError(f"{path}: topic {topic} has type {data.type}, expected {wanted}")
    return data


def _decode(path, topic: str, data: TopicData) -> list:
    from rosbags.serde import SerdeError

    try:
        dec = data.decoder()
        return [dec(p) for p in data.payloads]
    except (rm.MessageDefinitionError, SerdeError) as exc:
        raise BagError(f"{path}: cannot decode {topic} ({exc})") from None


def read_topic(path, topic: str) -> list:
    """All messages of ``topic`` as (log_time_ns, decoded message) in log-time order."""
    data = _read(path, topic)
    return list(zip(data.log_times, _decode(path, topic, data)))


def _stamped_floats(path, topic: str, wanted: str, count: int, values):
    """(header stamps s, (n, count) float64) of the first ``count`` float64 fields after the
    header: straight from the CDR bytes when all messages share one layout (the usual case),
    else from the decoded messages through ``values(msg)``."""
    data = _read(path, topic, wanted)
    fixed = fixed_layout(data.payloads)
    if fixed is not None:
        arr, off = fixed
        return header_stamps_s(arr), float64_fields(arr, off, count).copy()
    msgs = _decode(path, topic, data)
    t = np.array([rm.stamp_to_ns(m.header.stamp) * 1e-9 for m in msgs])
    return t, np.array([values(m) for m in msgs], float).reshape(-1, count)


def read_point_z(path, topic: str) -> tuple[np.ndarray, np.ndarray]:
    """(header stamps in s since the epoch, point.z) of a PointStamped topic."""
    t, xyz = _stamped_floats(path, topic, POINT_STAMPED, 3,
                             lambda m: (m.point.x, m.point.y, m.point.z))
    return t, xyz[:, 2].copy()


def read_wave_height(path) -> tuple[np.ndarray, np.ndarray]:
    """(stamps s since the epoch, heave-compensated probe elevation m) from /wave_height."""
    return read_point_z(path, WAVE_HEIGHT)


def read_imu_orientation(path, topic: str = SHIP_IMU) -> tuple[np.ndarray, np.ndarray]:
    """(stamps s since the epoch, (n, 4) quaternions x y z w) of an Imu topic."""
    return _stamped_floats(path, topic, IMU, 4, lambda m: (
        m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w))


def read_ship_speed(path, topic: str = SHIP_VELOCITY) -> tuple[np.ndarray, np.ndarray]:
    """(stamps s since the epoch, twist.linear.x m/s) of a TwistStamped topic."""
    t, v = _stamped_floats(path, topic, TWIST_STAMPED, 1, lambda m: (m.twist.linear.x,))
    return t, v[:, 0].copy()


def read_ship_yaw(path, topic: str = SHIP_IMU) -> tuple[np.ndarray, np.ndarray]:
    """(stamps s since the epoch, yaw rad ENU) from an Imu topic's orientation (the samples
    whose orientation is no unit quaternion left out)."""
    t, q = read_imu_orientation(path, topic)
    yaw = quaternion_yaw(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    ok = np.isfinite(yaw)
    return t[ok], yaw[ok]


def read_attitude(path, topic: str = SHIP_IMU) -> tuple[np.ndarray, np.ndarray,
                                                         np.ndarray | None]:
    """(stamps s since the epoch, pitch rad bow-down +, pitch rate rad/s) of an Imu topic in
    one pass: the rate from angular_velocity.y (the gyro; small roll), None where the IMU
    gives none (covariance[0] = -1, REP-145, or all zero).  Samples whose orientation is no
    unit quaternion are left out."""
    t, v = _stamped_floats(path, topic, IMU, 17, lambda m: (
        m.orientation.x, m.orientation.y, m.orientation.z, m.orientation.w,
        *m.orientation_covariance, m.angular_velocity.x, m.angular_velocity.y,
        m.angular_velocity.z, m.angular_velocity_covariance[0]))
    pitch = quaternion_pitch(v[:, 0], v[:, 1], v[:, 2], v[:, 3])
    rate = v[:, 14].copy()
    if t.size == 0 or np.all(v[:, 16] == -1.0) or not np.any(rate):
        rate = None
    ok = np.isfinite(pitch)  # orientations that are no attitude: no measurement (as the node)
    return t[ok], pitch[ok], (rate[ok] if rate is not None else None)


def read_pitch(path, topic: str = SHIP_IMU) -> tuple[np.ndarray, np.ndarray]:
    """(stamps s since the epoch, pitch rad bow-down +) from the ship IMU's orientation (the
    samples whose orientation is no unit quaternion left out)."""
    t, q = read_imu_orientation(path, topic)
    pitch = quaternion_pitch(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    ok = np.isfinite(pitch)  # orientations that are no attitude: no measurement (as the node)
    return t[ok], pitch[ok]
