"""recorder and player nodes as processes (ros2 run executables) on a private ROS domain."""

import os
import resource
import signal
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from ship_motion_predictor.bags import messages as rm
from ship_motion_predictor.bags import rosbag2 as rb

T0 = 1_750_000_000_000_000_000
TOPICS = ["/wave_height", "/imu", "/trial_info"]


@pytest.fixture(scope="module")
def ros_node(ros_env):
    """An rclpy node in the test process (same private domain as the node processes)."""
    import rclpy
    from rclpy.context import Context
    from rclpy.executors import SingleThreadedExecutor

    ctx = Context()
    rclpy.init(context=ctx)
    node = rclpy.create_node("test_recorder_player", context=ctx)
    executor = SingleThreadedExecutor(context=ctx)
    executor.add_node(node)
    thread = threading.Thread(target=executor.spin, daemon=True)
    thread.start()
    yield node
    executor.shutdown()
    node.destroy_node()
    rclpy.shutdown(context=ctx)


def wait_until(pred, timeout, step=0.02):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if pred():
            return True
        time.sleep(step)
    return pred()


def synthetic_bag(path: Path) -> list:
    """1.2 s, a message every 10 ms: /wave_height (reliable) every 20 ms, alternating with
    /imu (best effort) and /trial_info (reliable, transient local)."""
    f64 = rm.encoder("std_msgs/msg/Float64")
    imu = rm.encoder("sensor_msgs/msg/Imu")
    text = rm.encoder("std_msgs/msg/String")
    w = rb.Rosbag2McapWriter(path, chunk_duration_s=0.5)
    w.add_topic("/wave_height", "std_msgs/msg/Float64", [rb.qos_profile(reliability="reliable")])
    w.add_topic("/imu", "sensor_msgs/msg/Imu", [rb.qos_profile(reliability="best_effort")])
    w.add_topic("/trial_info", "std_msgs/msg/String",
                [rb.qos_profile(reliability="reliable", durability="transient_local")])
    out = []
    for i in range(60):
        t = T0 + i * 20_000_000
        items = [("/wave_height", f64({"data": 0.01 * i}))]
        if i % 2:
            items.append(("/imu", imu({"header": {"stamp": rm.stamp(t), "frame_id": f"b{i}"},
                                       "angular_velocity": {"y": 0.001 * i}})))
        else:
            items.append(("/trial_info", text({"data": f"step {i}"})))
        for k, (topic, data) in enumerate(items):
            w.write(topic, data, t + k * 10_000_000)
            out.append((topic, t + k * 10_000_000, data))
    w.close()
    return out


def log(node) -> str:
    """The node's output so far (NodeProcess.output() cannot be used after stop())."""
    return node.log_path.read_text()


def read(path):
    with rb.open_bag(path) as bag:
        msgs = [(t, lt, d) for t, lt, _pt, d in bag.messages()]
        return msgs, bag.topics


def assert_same_messages_in_order(path, expected, tie_ns=2_000_000):
    """Same messages byte for byte, per topic in the same order; across topics in the same
    order too, except that two messages the player published (source timestamps) within
    ``tie_ns`` of each other may arrive either way round (DDS does not order across topics:
    happens when the player catches up after the OS delayed it)."""
    with rb.open_bag(path) as bag:
        rec = [(t, d, pt) for t, _lt, pt, d in bag.messages()]
    for topic in TOPICS:
        assert [d for t, d, _ in rec if t == topic] == [d for t, d in expected if t == topic], \
            (path, topic)
    assert len(rec) == len(expected)
    pos = {m: i for i, m in enumerate(expected)}
    idx = [pos[(t, d)] for t, d, _ in rec]
    for a in range(len(rec)):
        for b in range(a + 1, len(rec)):
            if idx[a] > idx[b]:
                gap = abs(rec[a][2] - rec[b][2])
                assert gap <= tie_ns, (f"{path.name}: message {idx[b]} ({rec[b][0]}) recorded "
                                       f"after {idx[a]} ({rec[a][0]}), published {gap / 1e6} ms "
                                       f"apart")
    return [(t, d) for t, d, _ in rec]


def recorder_args(out, *extra, topics=TOPICS):
    return ["--ros-args", "-p", f"output_file:={out}", "-p", f"topics:=[{','.join(topics)}]",
            "-p", "discovery_period_s:=0.1", "-p", "chunk_duration_s:=0.25", *extra]


def play_and_record(start_node, bag, out, stop_sig, clock_values=None):
    rec = start_node("recorder", *recorder_args(out))
    player = start_node("player", "--ros-args", "-p", f"bag_file:={bag}",
                        "-p", "wait_for_subscribers:=1", "-p", "wait_timeout_s:=20.0")
    assert player.proc.wait(40) == 0, log(player)
    time.sleep(0.5)
    assert rec.stop(stop_sig) == 0, log(rec)
    assert "finished" in log(rec)
    return rec, player


def test_record_play_record_is_byte_identical(start_node, ros_node, tmp_path):
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    source = tmp_path / "synthetic.mcap"
    sent = synthetic_bag(source)
    clocks = []
    ros_node.create_subscription(
        Clock, "/clock", lambda m: clocks.append(m.clock.sec * 10**9 + m.clock.nanosec),
        QoSProfile(depth=100, reliability=ReliabilityPolicy.BEST_EFFORT))

    first = tmp_path / "first.mcap"
    play_and_record(start_node, source, first, signal.SIGINT)       # exit 0 on SIGINT
    second = tmp_path / "second.mcap"
    play_and_record(start_node, first, second, signal.SIGTERM)      # exit 0 on SIGTERM

    # The DDS layer pads serialized payloads to 4 bytes (as in bags rosbag2 records with
    # Fast DDS); our encoder's synthetic messages are unpadded.  After the first recording the
    # bytes must survive play -> record exactly.
    original = [(t, d + b"\0" * (-len(d) % 4)) for t, _lt, d in sent]
    for path in (first, second):
        assert_same_messages_in_order(path, original)
        msgs, topics = read(path)
        assert topics["/imu"].offered_qos_profiles[0]["reliability"] == "best_effort"
        assert topics["/wave_height"].offered_qos_profiles[0]["reliability"] == "reliable"
        assert topics["/trial_info"].offered_qos_profiles[0]["durability"] == "transient_local"
        assert topics["/imu"].type == "sensor_msgs/msg/Imu"
        assert topics["/imu"].type_hash == rb.type_hash("sensor_msgs/msg/Imu")
        # recorded timing: the player paces by the bag's 10 ms spacing.  A player that bursts
        # records a span near 0 and gaps near 0; a loaded 2-core machine delays single
        # messages and the next come close behind (per-gap bounds failed there; once in CI the
        # first ~30 came 340 ms late, a span of 0.71 x), so the span is checked loosely (a
        # player at 2x fails) and the median gap tightly
        gaps = np.diff([m[1] for m in msgs]) / 1e6
        span, bag_span = (msgs[-1][1] - msgs[0][1]) / 1e6, (sent[-1][1] - sent[0][1]) / 1e6
        assert 0.55 * bag_span <= span <= 1.5 * bag_span + 200.0, (span, bag_span)
        assert abs(np.median(gaps) - 10.0) < 2.0, np.median(gaps)

    # record -> play -> record: the second recording has the first one's bytes, in its order
    assert_same_messages_in_order(second, [(t, d) for t, _lt, d in read(first)[0]])

    # /clock carried bag time while the first player ran
    bag_clock = [c for c in clocks if T0 <= c <= sent[-1][1]]
    assert len(bag_clock) > 50
    assert bag_clock == sorted(bag_clock)
    assert max(bag_clock) == sent[-1][1]


def test_sigkill_then_recover_loses_at_most_the_last_chunk(start_node, ros_node, tmp_path):
    from rclpy.qos import QoSProfile
    from std_msgs.msg import UInt64

    out = tmp_path / "killed.mcap"
    chunk_s, rate = 0.5, 200.0
    rec = start_node("recorder", *recorder_args(out, "-p", f"chunk_duration_s:={chunk_s}",
                                                topics=["/seq"]))
    pub = ros_node.create_publisher(UInt64, "/seq", QoSProfile(depth=1000))
    assert wait_until(lambda: pub.get_subscription_count() >= 1, 20), log(rec)
    n = 0
    start = time.monotonic()
    while time.monotonic() - start < 2.6:
        pub.publish(UInt64(data=n))
        n += 1
        time.sleep(max(0.0, start + n / rate - time.monotonic()))
    os.killpg(rec.proc.pid, signal.SIGKILL)
    rec.proc.wait(5)
    with pytest.raises(rb.TruncatedBagError, match="recover"):
        rb.open_bag(out)
    fixed = tmp_path / "fixed.mcap"
    stats = rb.recover(out, fixed)
    msgs, _ = read(fixed)
    decode = rm.decoder("std_msgs/msg/UInt64")
    seqs = [decode(d).data for _t, _lt, d in msgs]
    assert seqs == list(range(len(seqs)))            # a gap-free prefix, in order
    assert stats["messages"] == len(seqs) == stats["topics"]["/seq"]
    assert stats["chunks"] >= 3
    lost = n - len(seqs)
    # at most the chunk in memory: chunk_duration + flush timer period + delivery slack
    assert 0 <= lost <= rate * (chunk_s + 0.125 + 0.1), (n, len(seqs), stats)
    ros_node.destroy_publisher(pub)


def test_file_size_limit_gives_clear_error_and_readable_file(start_node, ros_node, tmp_path):
    from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
    from rclpy.qos import QoSProfile
    from rosbags.highlevel import AnyReader
    from std_msgs.msg import UInt8MultiArray

    limit = 150_000
    out = tmp_path / "limited.mcap"
    rec = start_node("recorder", *recorder_args(out, "-p", "chunk_duration_s:=0.2",
                                                "-p", "fsync:=false", topics=["/blob"]))
    resource.prlimit(rec.proc.pid, resource.RLIMIT_FSIZE, (limit, limit))
    errors = []
    ros_node.create_subscription(
        DiagnosticArray, "/diagnostics",
        lambda m: errors.extend(s for s in m.status if s.level == DiagnosticStatus.ERROR), 10)
    pub = ros_node.create_publisher(UInt8MultiArray, "/blob", QoSProfile(depth=100))
    assert wait_until(lambda: pub.get_subscription_count() >= 1, 20), log(rec)
    n = 0
    start = time.monotonic()
    while not errors and time.monotonic() - start < 15:
        pub.publish(UInt8MultiArray(data=n.to_bytes(4, "little") + os.urandom(4000)))
        n += 1
        time.sleep(0.01)
    assert errors, log(rec)
    assert "File too large" in errors[0].message
    assert rec.stop(signal.SIGINT) == 1          # recording had failed
    text = log(rec)
    assert "RECORDING STOPPED" in text and "File too large" in text and "RLIMIT_FSIZE" in text
    assert out.stat().st_size <= limit
    msgs, _ = read(out)
    seqs = [int.from_bytes(rm.decoder("std_msgs/msg/UInt8MultiArray")(d).data[:4], "little")
            for _t, _lt, d in msgs]
    assert len(seqs) > 10 and seqs == list(range(len(seqs)))
    with AnyReader([out]) as reader:
        assert sum(1 for _ in reader.messages()) == len(seqs)
    ros_node.destroy_publisher(pub)


def test_player_options_remap_rate_loop_and_signal(start_node, ros_node, tmp_path):
    from sensor_msgs.msg import Imu
    from std_msgs.msg import Float64

    source = tmp_path / "synthetic.mcap"
    sent = synthetic_bag(source)
    wave = [d for t, _lt, d in sent if t == "/wave_height"]
    got, imu = [], []
    # DDS reception time (not the callback time: the test executor may batch callbacks)
    ros_node.create_subscription(
        Float64, "/eta", lambda m, info: got.append((info["received_timestamp"] / 1e9, m.data)),
        100)
    ros_node.create_subscription(Imu, "/imu", imu.append, 10)
    # a recorder on sim time follows the player's /clock: log times are bag times
    sim_out = tmp_path / "sim_time.mcap"
    rec = start_node("recorder", *recorder_args(sim_out, "-p", "use_sim_time:=true",
                                                topics=["/eta"]))
    player = start_node("player", "--ros-args", "-p", f"bag_file:={source}",
                        "-p", "topics:=[/wave_height]", "-p", "remap:=['/wave_height:=/eta']",
                        "-p", "rate:=2.0", "-p", "loop:=true", "-p", "wait_for_subscribers:=2",
                        "-p", "wait_timeout_s:=20.0")
    assert wait_until(lambda: len(got) > len(wave) + 5, 30), log(player)
    assert player.stop(signal.SIGTERM) == 0, log(player)
    assert rec.stop(signal.SIGINT) == 0, log(rec)
    first = got[:len(wave)]
    f64 = rm.decoder("std_msgs/msg/Float64")
    assert [v for _t, v in first] == [f64(d).data for d in wave]
    span = first[-1][0] - first[0][0]
    assert span == pytest.approx((59 * 0.020) / 2.0, abs=0.12)
    assert not imu                                   # not selected
    assert "loop 1 done" in log(player)
    sim_msgs, _ = read(sim_out)
    bag_time = {d + b"\0" * (-len(d) % 4): lt for t, lt, d in sent if t == "/wave_height"}
    assert len(sim_msgs) >= len(wave)
    last = max(bag_time.values())
    # sim time = the last /clock seen when the callback runs (as in rosbag2): within a /clock
    # period (100 Hz at rate 2 = 20 ms of bag time) plus the callback latency, which grows
    # when the machine is loaded; the last message of a pass may already see the next pass.
    errors = sorted(abs(lt - bag_time[d]) / 1e6 for _t, lt, d in sim_msgs
                    if bag_time[d] != last)
    assert errors[int(0.9 * len(errors))] <= 30.0 and errors[-1] <= 250.0, errors


def test_unreadable_bags_and_bad_parameters_fail_clearly(start_node, tmp_path):
    from mcap.writer import Writer

    with open(tmp_path / "json.mcap", "wb") as f:
        w = Writer(f)
        w.start(profile="", library="test")
        cid = w.register_channel("/j", "json", w.register_schema("x", "jsonschema", b"{}"))
        w.add_message(cid, 1, b"{}", 1)
        w.finish()
    full = tmp_path / "ok.mcap"
    synthetic_bag(full)
    (tmp_path / "cut.mcap").write_bytes(full.read_bytes()[:3000])
    cases = {
        "missing": (["player", "--ros-args", "-p", f"bag_file:={tmp_path / 'nope.mcap'}"],
                    3, "no such file"),
        "json": (["player", "--ros-args", "-p", f"bag_file:={tmp_path / 'json.mcap'}"],
                 3, "not a ROS 2 bag"),
        "cut": (["player", "--ros-args", "-p", f"bag_file:={tmp_path / 'cut.mcap'}"],
                3, "bag recover"),
        "rate": (["player", "--ros-args", "-p", f"bag_file:={full}", "-p", "rate:=0.0"],
                 2, "rate out of range"),
        "chunk": (["recorder", "--ros-args", "-p", f"output_dir:={tmp_path}",
                   "-p", "chunk_duration_s:=-1.0"], 2, "chunk_duration_s out of range"),
        "topics": (["recorder", "--ros-args", "-p", f"output_dir:={tmp_path}",
                    "-p", "topics:=[wave]"], 2, "absolute"),
    }
    procs = {k: start_node(args[0], *args[1:]) for k, (args, _c, _m) in cases.items()}
    for key, (_args, code, text) in cases.items():
        assert procs[key].proc.wait(30) == code, (key, log(procs[key]))
        assert text in log(procs[key]), (key, log(procs[key]))


def _cpu_s(pid) -> float:
    """User + system CPU seconds of process ``pid`` so far."""
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def test_loop_of_a_one_message_bag_is_paced(start_node, ros_node, tmp_path):
    """A bag spanning no time looped: one pass a second (not as fast as the CPU allows) and
    one log line, not one a pass."""
    from std_msgs.msg import Float64

    bag = tmp_path / "one.mcap"
    w = rb.Rosbag2McapWriter(bag)
    w.add_topic("/one", "std_msgs/msg/Float64", [rb.qos_profile(reliability="reliable")])
    w.write("/one", rm.encoder("std_msgs/msg/Float64")({"data": 1.5}), T0)
    w.close()
    got = []
    ros_node.create_subscription(Float64, "/one", got.append, 100)
    player = start_node("player", "--ros-args", "-p", f"bag_file:={bag}", "-p", "loop:=true",
                        "-p", "wait_for_subscribers:=1", "-p", "wait_timeout_s:=20.0")
    assert wait_until(lambda: len(got) >= 1, 30), log(player)
    cpu0, t0, n0 = _cpu_s(player.proc.pid), time.monotonic(), len(got)
    time.sleep(3.0)
    cpu = (_cpu_s(player.proc.pid) - cpu0) / (time.monotonic() - t0)
    passes = len(got) - n0
    assert player.stop(signal.SIGTERM) == 0, log(player)
    assert cpu < 0.25, f"{cpu:.0%} of a core"
    assert 1 <= passes <= 6, passes                    # about one a second
    assert log(player).count("loop") <= 1, log(player)


def test_type_naming_no_message_class_is_a_clear_error(start_node, tmp_path):
    bag = tmp_path / "odd_type.mcap"
    w = rb.Rosbag2McapWriter(bag)
    w.add_topic("/odd", "os/path/join", definition="", type_description_hash="")
    w.write("/odd", b"\0\1\0\0", T0)
    w.close()
    player = start_node("player", "--ros-args", "-p", f"bag_file:={bag}")
    assert player.proc.wait(30) == 2, log(player)
    out = log(player)
    assert "names no ROS 2 message class" in out and "Traceback" not in out, out


def test_clock_never_steps_back_at_rate_50(start_node, ros_node):
    """A shipped bag (it holds the recording's own /clock) played at rate 50: the /clock
    seen is monotonic (the recorded one is not replayed over the bag time)."""
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from rosgraph_msgs.msg import Clock

    seen = []
    ros_node.create_subscription(
        Clock, "/clock", lambda m: seen.append(m.clock.sec * 10**9 + m.clock.nanosec),
        QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE))
    bag = Path(__file__).resolve().parents[1] / "bags" / "carrier_ss5_20kn_head.mcap"
    player = start_node("player", "--ros-args", "-p", f"bag_file:={bag}", "-p", "rate:=50.0",
                        "-p", "start_offset_s:=600.0", "-p", "wait_for_subscribers:=1",
                        "-p", "topics:=[/clock,/wave_height,/ship/imu]",
                        "-p", "wait_timeout_s:=20.0")
    assert player.proc.wait(60) == 0, log(player)
    time.sleep(0.5)
    steps = np.diff(np.array(seen, dtype=np.int64))
    assert len(seen) > 100, len(seen)
    assert steps.min() >= 0, f"/clock stepped back {-steps.min() / 1e6:.1f} ms"
