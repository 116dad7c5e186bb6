"""rosbag2-compatible MCAP writer/reader/recovery (no rclpy): read back by rosbags and mcap."""

import errno
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import pytest
import yaml

from ship_motion_predictor.bags import messages as rm
from ship_motion_predictor.bags import rosbag2 as rb

REPO = Path(__file__).resolve().parents[1]
T0 = 1_700_000_000_000_000_000


class FakeClock:
    def __init__(self):
        self.t = 0.0

    def __call__(self):
        return self.t


def write_sample(path, n=300, chunk_duration_s=0.5, dt_s=0.01, clock=None, **kw):
    """/wave_height (Float64, reliable) every step, /imu (Imu, best effort) every other step;
    the fake wall clock advances with log time so chunks hold chunk_duration_s each."""
    clock = clock or FakeClock()
    w = rb.Rosbag2McapWriter(path, chunk_duration_s=chunk_duration_s, clock=clock, **kw)
    w.add_topic("/wave_height", "std_msgs/msg/Float64", [rb.qos_profile()])
    w.add_topic("/imu", "sensor_msgs/msg/Imu",
                [rb.qos_profile(reliability="best_effort", history="keep_last", depth=5)])
    f64, imu = rm.encoder("std_msgs/msg/Float64"), rm.encoder("sensor_msgs/msg/Imu")
    sent = []
    for i in range(n):
        t = T0 + int(i * dt_s * 1e9)
        clock.t = i * dt_s
        data = f64({"data": 0.5 * i})
        w.write("/wave_height", data, t, t - 1000)
        sent.append(("/wave_height", t, data))
        if i % 2 == 0:
            data = imu({"header": {"stamp": rm.stamp(t), "frame_id": "bow"},
                        "linear_acceleration": {"x": 0.0, "y": 0.0, "z": 9.81 + i}})
            w.write("/imu", data, t + 1, t)
            sent.append(("/imu", t + 1, data))
    return w, sent


def test_rosbags_reads_our_bag(tmp_path):
    from rosbags.highlevel import AnyReader
    from rosbags.interfaces import QosReliability

    path = tmp_path / "sample.mcap"
    w, sent = write_sample(path)
    w.close()
    with AnyReader([path]) as reader:
        conns = {c.topic: c for c in reader.connections}
        assert conns["/wave_height"].msgtype == "std_msgs/msg/Float64"
        assert conns["/imu"].msgtype == "sensor_msgs/msg/Imu"
        assert conns["/wave_height"].msgcount == 300 and conns["/imu"].msgcount == 150
        assert conns["/imu"].ext.offered_qos_profiles[0].reliability == QosReliability.BEST_EFFORT
        assert conns["/wave_height"].ext.offered_qos_profiles[0].reliability == \
            QosReliability.RELIABLE
        got = []
        for conn, t, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            got.append((conn.topic, t, bytes(raw)))
            if conn.topic == "/imu":
                assert msg.header.frame_id == "bow"
                last_imu = msg
        assert got == sent
        assert last_imu.linear_acceleration.z == pytest.approx(9.81 + 298)


def test_mcap_reads_our_bag_with_rosbag2_layout(tmp_path):
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    path = tmp_path / "sample.mcap"
    w, sent = write_sample(path)
    w.close()
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        assert reader.get_header().profile == "ros2"
        summary = reader.get_summary()
        assert summary.statistics.message_count == len(sent)
        assert len(summary.chunk_indexes) == 6          # 3 s of data in 0.5 s chunks
        assert {ci.compression for ci in summary.chunk_indexes} == {"zstd"}
        schemas = {s.name: s for s in summary.schemas.values()}
        assert schemas["sensor_msgs/msg/Imu"].encoding == "ros2msg"
        assert schemas["sensor_msgs/msg/Imu"].data.decode() == \
            rm.message_definition("sensor_msgs/msg/Imu")
        for ch in summary.channels.values():
            assert ch.message_encoding == "cdr"
            assert set(ch.metadata) == {"offered_qos_profiles", "topic_type_hash"}
            assert ch.metadata["topic_type_hash"].startswith("RIHS01_")
            profiles = yaml.safe_load(ch.metadata["offered_qos_profiles"])
            assert list(profiles[0]) == list(rb.QOS_KEYS)
        decoded = [(c.topic, m.log_time, m.data, d)
                   for _s, c, m, d in reader.iter_decoded_messages(log_time_order=True)]
        assert [(t, lt, data) for t, lt, data, _ in decoded] == sent
        assert decoded[-1][3].data == pytest.approx(0.5 * 299)
        md = [m for m in reader.iter_metadata() if m.name == "rosbag2"]
    assert len(md) == 2  # at open and at close, as rosbag2 writes it
    final = yaml.safe_load(md[-1].metadata["serialized_metadata"])
    assert final["version"] == 9 and final["ros_distro"] == "jazzy"
    assert final["storage_identifier"] == "mcap" and final["message_count"] == len(sent)
    counts = {t["topic_metadata"]["name"]: t["message_count"]
              for t in final["topics_with_message_count"]}
    assert counts == {"/wave_height": 300, "/imu": 150}
    imu_meta = [t["topic_metadata"] for t in final["topics_with_message_count"]
                if t["topic_metadata"]["name"] == "/imu"][0]
    assert imu_meta["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert imu_meta["type_description_hash"] == rb.type_hash("sensor_msgs/msg/Imu")


def test_qos_yaml_is_rosbag2_jazzy_layout():
    text = rb.qos_yaml([rb.qos_profile(reliability="best_effort", durability="transient_local",
                                       deadline_ns=1_500_000_000)])
    assert text == textwrap.dedent("""\
        - history: unknown
          depth: 0
          reliability: best_effort
          durability: transient_local
          deadline:
            sec: 1
            nsec: 500000000
          lifespan:
            sec: 9223372036
            nsec: 854775807
          liveliness: automatic
          liveliness_lease_duration:
            sec: 9223372036
            nsec: 854775807
          avoid_ros_namespace_conventions: false""")
    # version <= 8 files (integer policies, Foxy-era infinities) parse to the same names
    old = ("- history: 1\n  depth: 10\n  reliability: 2\n  durability: 1\n"
           "  deadline:\n    sec: 2147483647\n    nsec: 4294967295\n"
           "  lifespan:\n    sec: 0\n    nsec: 0\n  liveliness: 1\n"
           "  liveliness_lease_duration:\n    sec: 0\n    nsec: 0\n"
           "  avoid_ros_namespace_conventions: false\n")
    p = rb.parse_qos_yaml(old)[0]
    assert (p["history"], p["reliability"], p["durability"]) == \
        ("keep_last", "best_effort", "transient_local")
    assert rb.duration_ns(p["deadline"]) == rb.INFINITE_NS
    with pytest.raises(ValueError, match="lacks"):
        rb.parse_qos_yaml("- history: keep_last\n  depth: 1\n")


def test_liveliness_takes_only_what_jazzy_rmw_knows():
    """rmw (Jazzy): SYSTEM_DEFAULT 0, AUTOMATIC 1, MANUAL_BY_TOPIC 3, UNKNOWN 4, BEST_AVAILABLE
    5; MANUAL_BY_NODE (2) is deprecated and has no name in rmw_qos_liveliness_policy_to_str."""
    for value, name in ((0, "system_default"), (1, "automatic"), (3, "manual_by_topic"),
                        (4, "unknown"), (5, "best_available"),
                        ("manual_by_topic", "manual_by_topic")):
        assert rb.qos_profile(liveliness=value)["liveliness"] == name
    for bad in (2, "manual_by_node", 6):
        with pytest.raises(ValueError, match="liveliness"):
            rb.qos_profile(liveliness=bad)
    old = "- history: 1\n  depth: 1\n  reliability: 1\n  durability: 2\n" + "".join(
        f"  {k}:\n    sec: 0\n    nsec: 0\n" for k in ("deadline", "lifespan",
                                                     "liveliness_lease_duration")) + \
        "  avoid_ros_namespace_conventions: false\n"
    assert rb.parse_qos_yaml(old + "  liveliness: 3\n")[0]["liveliness"] == "manual_by_topic"
    with pytest.raises(ValueError, match="liveliness"):
        rb.parse_qos_yaml(old + "  liveliness: 2\n")


def test_type_hash_from_installed_description():
    h = rb.type_hash("std_msgs/msg/Float64")
    assert h == "RIHS01_705ba9c3d1a09df43737eb67095534de36fd426c0587779bda2bc51fe790182a"
    assert rb.type_hash("no_such_pkg/msg/Nope") == ""


def _messages_in_complete_chunks(path, cut):
    """Messages of the chunks that end (with their message indexes) before byte ``cut``."""
    import io

    from mcap.data_stream import ReadDataStream
    from mcap.reader import make_reader
    from mcap.records import Chunk, Message
    from mcap.stream_reader import breakup_chunk

    with open(path, "rb") as f:
        summary = make_reader(f).get_summary()
        n = 0
        for ci in summary.chunk_indexes:
            if ci.chunk_start_offset + ci.chunk_length <= cut:
                f.seek(ci.chunk_start_offset + 9)
                chunk = Chunk.read(ReadDataStream(io.BytesIO(f.read(ci.chunk_length - 9))))
                n += sum(isinstance(r, Message) for r in breakup_chunk(chunk))
    return n


def test_recover_keeps_every_complete_chunk(tmp_path):
    from rosbags.highlevel import AnyReader

    path = tmp_path / "full.mcap"
    w, sent = write_sample(path, n=400, chunk_duration_s=0.3)
    w.close()
    data = path.read_bytes()
    with open(path, "rb") as f:
        from mcap.reader import make_reader
        chunk_ends = [ci.chunk_start_offset + ci.chunk_length
                      for ci in make_reader(f).get_summary().chunk_indexes]
    assert len(chunk_ends) == 13  # 31 steps of 10 ms per 0.3 s chunk
    cuts = sorted({chunk_ends[3], chunk_ends[3] - 1, chunk_ends[7] + 5, len(data) // 2,
                   len(data) - 10, 200})
    for cut in cuts:
        broken = tmp_path / f"cut{cut}.mcap"
        broken.write_bytes(data[:cut])
        with pytest.raises(rb.TruncatedBagError, match="recover"):
            rb.open_bag(broken)
        fixed = tmp_path / f"fixed{cut}.mcap"
        stats = rb.recover(broken, fixed)
        expected = _messages_in_complete_chunks(path, cut) if cut < chunk_ends[-1] else len(sent)
        assert stats["messages"] == expected, (cut, stats)
        with rb.open_bag(fixed) as bag:  # a valid, finished file
            got = [(t, lt, d) for t, lt, _pt, d in bag.messages()]
        assert got == sent[:expected]
        with AnyReader([fixed]) as reader:
            assert sum(1 for _ in reader.messages()) == expected
            if expected:
                assert {c.topic for c in reader.connections} == {"/wave_height", "/imu"}
    # the first cut inside chunk 4: all but that chunk are back
    assert _messages_in_complete_chunks(path, chunk_ends[3] - 1) < \
        _messages_in_complete_chunks(path, chunk_ends[3])


def test_recover_replaces_metadata_records(tmp_path):
    """A finished file copied through recover: same messages, chunks byte for byte, metadata
    records replaced or added (what scripts/make_bags.py does to add the trial record)."""
    path = tmp_path / "full.mcap"
    w, sent = write_sample(path, n=100)
    w.add_metadata("trial", {"seed": "1"})
    w.close()
    out = tmp_path / "copy.mcap"
    stats = rb.recover(path, out, metadata={"trial": {"seed": "2"}, "more": {"a": 1}})
    assert stats["stopped_at"].startswith("end of data section") and stats["messages"] == 150
    with rb.open_bag(out) as bag:
        assert [(t, lt, d) for t, lt, _pt, d in bag.messages()] == sent
        md = bag.metadata()
    assert md["trial"] == {"seed": "2"} and md["more"] == {"a": "1"}
    assert yaml.safe_load(md["rosbag2"]["serialized_metadata"])["message_count"] == 150
    assert rb.info(out)["metadata_records"] == ["more", "rosbag2", "trial"]
    assert _chunk_records(out) == _chunk_records(path) and len(_chunk_records(out)) == 2


def _chunk_records(path):
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        indexes = make_reader(f).get_summary().chunk_indexes
        data = f.seek(0) or f.read()
    return [data[ci.chunk_start_offset:ci.chunk_start_offset + ci.chunk_length] for ci in indexes]


def test_chunks_reach_the_disk_while_recording(tmp_path):
    """Each closed chunk is written at once: a copy of a file still being written recovers."""
    clock = FakeClock()
    path = tmp_path / "live.mcap"
    w = rb.Rosbag2McapWriter(path, chunk_duration_s=1.0, clock=clock, fsync=False)
    w.add_topic("/x", "std_msgs/msg/Float64")
    enc = rm.encoder("std_msgs/msg/Float64")
    for i in range(25):
        clock.t = i * 0.1
        w.write("/x", enc({"data": float(i)}), T0 + i * 100_000_000)
    # 0.0..2.0 s closed two chunks (20 messages); 21..24 wait in memory
    assert w.chunk_count == 2
    clock.t = 3.5
    assert w.flush_if_due() and w.chunk_count == 3
    assert not w.flush_if_due()
    snapshot = tmp_path / "snapshot.mcap"
    snapshot.write_bytes(path.read_bytes())
    stats = rb.recover(snapshot, tmp_path / "fixed.mcap")
    assert stats["messages"] == 25 and stats["chunks"] == 3
    w.close()


def test_every_chunk_is_fsynced_when_written(tmp_path, monkeypatch):
    """fsync=True: the file is fsync'ed right after each chunk and its message indexes."""
    synced, real_fsync = [], os.fsync
    monkeypatch.setattr(os, "fsync", lambda fd: synced.append(os.lseek(fd, 0, os.SEEK_CUR))
                        or real_fsync(fd))
    path = tmp_path / "synced.mcap"
    w, _sent = write_sample(path, n=200, chunk_duration_s=0.5)
    w.close()
    monkeypatch.undo()
    from mcap.reader import make_reader

    with open(path, "rb") as f:
        ends = [ci.chunk_start_offset + ci.chunk_length + ci.message_index_length
                for ci in make_reader(f).get_summary().chunk_indexes]
    assert len(ends) == 4 and set(ends) <= set(synced)


def test_file_size_limit_keeps_a_valid_file(tmp_path):
    """RLIMIT_FSIZE in a child process: EFBIG, a clear error, a valid file under the limit."""
    limit = 60_000
    path = tmp_path / "limited.mcap"
    script = textwrap.dedent(f"""
        import os, resource, signal, sys
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)
        resource.setrlimit(resource.RLIMIT_FSIZE, ({limit}, {limit}))
        from ship_motion_predictor.bags import rosbag2 as rb
        w = rb.Rosbag2McapWriter({str(path)!r}, chunk_size=8000, compression="")
        w.add_topic("/blob", "std_msgs/msg/UInt8MultiArray")
        n = 0
        try:
            for i in range(10000):
                w.write("/blob", os.urandom(1000), {T0} + i)
                n += 1
        except rb.BagWriteError as exc:
            print("ERROR", exc)
            print("KEPT", exc.stats["messages_kept"], "SENT", n)
            sys.exit(0)
        sys.exit("no error")
    """)
    out = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True,
                         env=dict(os.environ, PYTHONPATH=str(REPO)), timeout=60)
    assert out.returncode == 0, out.stderr
    assert "File too large" in out.stdout and "RLIMIT_FSIZE" in out.stdout
    kept = int(out.stdout.split("KEPT")[1].split()[0])
    assert path.stat().st_size <= limit
    with rb.open_bag(path) as bag:
        assert bag.message_count == kept > 30
        assert sum(1 for _ in bag.messages()) == kept


def test_disk_full_mid_chunk(tmp_path, monkeypatch):
    path = tmp_path / "full.mcap"
    w = rb.Rosbag2McapWriter(path, chunk_size=4000, compression="", fsync=False)
    w.add_topic("/blob", "std_msgs/msg/UInt8MultiArray")
    real_write = os.write
    capacity = 30_000  # the disk holds this much of the file; truncation frees space

    def write(fd, data):
        if fd == w.fileno():
            left = capacity - os.lseek(fd, 0, os.SEEK_CUR)
            if left <= 0:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            data = bytes(data[:left])
        return real_write(fd, data)

    monkeypatch.setattr(os, "write", write)
    with pytest.raises(rb.BagWriteError, match="disk full") as err:
        for i in range(1000):
            w.write("/blob", b"\x01" * 500, T0 + i)
    monkeypatch.undo()
    assert err.value.errno == errno.ENOSPC and err.value.stats["file_valid"]
    with pytest.raises(rb.BagWriteError):
        w.write("/blob", b"x", T0)
    with rb.open_bag(path) as bag:
        assert bag.message_count == err.value.stats["messages_kept"] > 0
    assert path.stat().st_size <= capacity


def test_recorder_file_must_be_a_regular_file(tmp_path):
    """The recorder writes its bag in place (a crash leaves a recoverable file), so it cannot
    go through a temporary file: a symlink, FIFO or device there is refused instead."""
    victim = tmp_path / "victim.txt"
    victim.write_text("keep me")
    (tmp_path / "link.mcap").symlink_to(victim)
    os.mkfifo(tmp_path / "fifo.mcap")
    reader = os.open(tmp_path / "fifo.mcap", os.O_RDONLY | os.O_NONBLOCK)  # else open blocks
    try:
        for name, kind in (("link.mcap", "symbolic link"), ("fifo.mcap", "FIFO")):
            with pytest.raises(rb.BagError, match=f"refusing to write .*{kind}"):
                rb.Rosbag2McapWriter(tmp_path / name)
        assert os.read(reader, 100) == b""
    finally:
        os.close(reader)
    assert victim.read_text() == "keep me"
    assert (tmp_path / "link.mcap").is_symlink()


def test_close_error_is_reported(tmp_path, monkeypatch):
    """A write error reported only at close (EIO, NFS) is not taken for success."""
    w = rb.Rosbag2McapWriter(tmp_path / "eio.mcap", compression="", fsync=False)
    w.add_topic("/blob", "std_msgs/msg/UInt8MultiArray")
    w.write("/blob", b"x" * 10, T0)
    real_close, fd = os.close, w.fileno()

    def close(n):
        real_close(n)
        if n == fd:
            raise OSError(errno.EIO, os.strerror(errno.EIO))

    monkeypatch.setattr(os, "close", close)
    with pytest.raises(rb.BagWriteError, match="closing failed: Input/output error"):
        w.close()


def test_rotation_by_size_and_duration(tmp_path):
    clock = FakeClock()
    walls = iter(range(1_700_000_000, 1_700_001_000))
    rot = rb.RotatingBagWriter(tmp_path / "bags", prefix="trial", max_file_size=20_000,
                               wall_clock=lambda: next(walls), clock=clock, compression="",
                               chunk_duration_s=0.2)
    rot.add_topic("/blob", "std_msgs/msg/UInt8MultiArray")
    for i in range(200):
        clock.t = i * 0.01
        rot.write("/blob", i.to_bytes(4, "little") * 50, T0 + i * 10_000_000)
    rot.close()
    assert len(rot.files) == 4   # 200 x 231-byte records + 2 schema copies, <= 20 kB a file
    seq = []
    for f in rot.files:
        assert f.parent == tmp_path / "bags"
        assert f.name.startswith("trial_") and f.suffix == ".mcap"
        assert 15_000 < f.stat().st_size <= 20_000 or f == rot.files[-1]
        with rb.open_bag(f) as bag:
            assert list(bag.topics) == ["/blob"]
            seq += [int.from_bytes(d[:4], "little") for _t, _lt, _pt, d in bag.messages()]
    assert seq == list(range(200))
    assert len({f.name for f in rot.files}) == len(rot.files)
    # the split folder is one rosbag2 bag: metadata.yaml (version 9) lists the files
    meta = yaml.safe_load((tmp_path / "bags" / "metadata.yaml").read_text())
    meta = meta["rosbag2_bagfile_information"]
    assert meta["version"] == 9 and meta["storage_identifier"] == "mcap"
    assert meta["relative_file_paths"] == [f.name for f in rot.files]
    assert [f["message_count"] for f in meta["files"]] == \
        [rb.info(f)["message_count"] for f in rot.files]
    assert meta["message_count"] == 200 and meta["starting_time"] == {
        "nanoseconds_since_epoch": T0} and meta["duration"] == {"nanoseconds": 199 * 10_000_000}
    (topic,) = meta["topics_with_message_count"]
    assert topic["message_count"] == 200 and topic["topic_metadata"]["type_description_hash"] \
        == rb.type_hash("std_msgs/msg/UInt8MultiArray")
    from rosbags.rosbag2 import Reader  # reads a bag folder through its metadata.yaml
    with Reader(tmp_path / "bags") as bag:
        assert bag.message_count == 200
        assert [int.from_bytes(raw[4:8], "little") for _c, _t, raw in bag.messages()] == seq
    rot = rb.RotatingBagWriter(output_file=tmp_path / "one.mcap", max_file_duration_s=1.0)
    rot.add_topic("/x", "std_msgs/msg/Float64")
    for i in range(35):
        rot.write("/x", b"\x00" * 12, T0 + i * 100_000_000)
    rot.close()
    assert [f.name for f in rot.files] == ["one.mcap", "one_1.mcap", "one_2.mcap", "one_3.mcap"]
    assert [rb.info(f)["message_count"] for f in rot.files] == [10, 10, 10, 5]
    meta = yaml.safe_load((tmp_path / "metadata.yaml").read_text())
    assert meta["rosbag2_bagfile_information"]["relative_file_paths"] == \
        [f.name for f in rot.files]
    one = rb.RotatingBagWriter(output_file=tmp_path / "single" / "one.mcap")
    one.add_topic("/x", "std_msgs/msg/Float64")
    one.write("/x", b"\x00" * 12, T0)
    one.close()
    assert not (tmp_path / "single" / "metadata.yaml").exists()  # not split: the file alone


def test_info_and_clear_errors(tmp_path):
    path = tmp_path / "sample.mcap"
    write_sample(path, n=20)[0].close()
    d = rb.info(path)
    assert d["profile"] == "ros2" and d["is_ros2"] and d["message_count"] == 30
    assert d["ros_distro"] == "jazzy"
    assert {t["name"]: t["type"] for t in d["topics"]} == {
        "/imu": "sensor_msgs/msg/Imu", "/wave_height": "std_msgs/msg/Float64"}
    assert d["topics"][0]["offered_qos_profiles"][0]["reliability"] == "best_effort"
    assert d["duration_s"] == pytest.approx(0.19, abs=1e-6)

    with pytest.raises(rb.BagError, match="no such file"):
        rb.open_bag(tmp_path / "missing.mcap")
    (tmp_path / "text.mcap").write_text("hello, not a bag at all")
    with pytest.raises(rb.BagError, match="not an MCAP file"):
        rb.open_bag(tmp_path / "text.mcap")
    from mcap.writer import Writer
    with open(tmp_path / "json.mcap", "wb") as f:
        jw = Writer(f)
        jw.start(profile="", library="test")
        sid = jw.register_schema("x", "jsonschema", b"{}")
        cid = jw.register_channel("/j", "json", sid)
        jw.add_message(cid, 1, b"{}", 1)
        jw.finish()
    with pytest.raises(rb.NotRos2BagError, match="not a ROS 2 bag.*profile ''.*'json'"):
        rb.open_bag(tmp_path / "json.mcap")
    assert rb.info(tmp_path / "json.mcap")["is_ros2"] is False
    with pytest.raises(rb.BagError, match="is a directory"):
        rb.open_bag(tmp_path)
    # a damaged chunk in a finished file: one line naming the damage and the remedy
    data = bytearray(path.read_bytes())
    with rb.open_bag(path) as bag:
        first = bag.summary.chunk_indexes[0]
    at = first.chunk_start_offset + first.chunk_length // 2
    data[at:at + 40] = b"\xff" * 40
    (tmp_path / "damaged.mcap").write_bytes(bytes(data))
    with pytest.raises(rb.BagError, match="damaged.*bag recover") as err, \
            rb.open_bag(tmp_path / "damaged.mcap") as bag:
        list(bag.messages())
    assert "\n" not in str(err.value)
    stats = rb.recover(tmp_path / "damaged.mcap", tmp_path / "undamaged.mcap")
    assert stats["stopped_at"].startswith("corrupt CHUNK") and stats["messages"] == 0


def test_topic_selection_rules():
    assert rb.topic_selected("/a")
    assert rb.topic_selected("/a", ["/a"]) and not rb.topic_selected("/b", ["/a"])
    assert rb.topic_selected("/wave/x", regex="^/wave")
    assert rb.topic_selected("/b", ["/a"], regex="b$")
    assert not rb.topic_selected("/rosout", exclude_regex="^/rosout$")
    assert not rb.topic_selected("/a", ["/a"], exclude_regex="a")
