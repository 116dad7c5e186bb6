"""Recorder throughput and player timing.

    python benchmarks/recorder_throughput.py [--quick] [--docs] [--seconds 2] [--json out.json]

(from the repository root, with the package installed in the interpreter's environment).

1. raw ``mcap`` writer alone (zstd chunks) and our ``Rosbag2McapWriter`` alone (that same
   ``mcap.writer.Writer`` plus the rosbag2 bookkeeping: counts, chunk timing, fsync hook): small
   messages (std_msgs/Float64, 12 bytes of CDR) per second, in this process;
2. the ``recorder`` node (its own process, raw subscription, reliable QoS) fed by a publisher
   in this process at increasing rates: the highest rate at which every message is in the file
   ("without loss"), and its ratio to the raw mcap writer rate of step 1;
3. the ``player`` node at 1x on a 100 Hz bag: p99 of |received interval - recorded interval|
   (DDS reception timestamps) and p99 of the drift from the recorded schedule.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import common  # noqa: E402

from ship_motion_predictor.bags import messages as rm  # noqa: E402
from ship_motion_predictor.bags import rosbag2 as rb  # noqa: E402

EXE = Path(sys.prefix) / "lib" / "ship_motion_predictor"


def writer_rates(n=200_000):
    from mcap.writer import CompressionType, Writer

    enc = rm.encoder("std_msgs/msg/Float64")
    payloads = [enc({"data": float(i)}) for i in range(1000)]
    with tempfile.TemporaryDirectory() as d:
        t = time.perf_counter()
        with open(Path(d) / "raw.mcap", "wb") as f:
            w = Writer(f, compression=CompressionType.ZSTD)
            w.start(profile="ros2", library="bench")
            sid = w.register_schema("std_msgs/msg/Float64", "ros2msg",
                                    rm.message_definition("std_msgs/msg/Float64").encode())
            cid = w.register_channel("/bench", "cdr", sid)
            for i in range(n):
                now = time.time_ns()
                w.add_message(cid, now, payloads[i % 1000], now)
            w.finish()
        raw = n / (time.perf_counter() - t)
        t = time.perf_counter()
        w = rb.Rosbag2McapWriter(Path(d) / "ours.mcap", fsync=False)
        w.add_topic("/bench", "std_msgs/msg/Float64")
        for i in range(n):
            now = time.time_ns()
            w.write("/bench", payloads[i % 1000], now, now)
        w.close()
        ours = n / (time.perf_counter() - t)
    return raw, ours


class Ros:
    def __init__(self):
        import rclpy
        from rclpy.executors import SingleThreadedExecutor

        rclpy.init()
        self.rclpy = rclpy
        self.node = rclpy.create_node("bench")
        self.executor = SingleThreadedExecutor()
        self.executor.add_node(self.node)
        self.thread = threading.Thread(target=self.executor.spin, daemon=True)
        self.thread.start()

    def close(self):
        self.executor.shutdown()
        self.thread.join(5)
        self.node.destroy_node()
        self.rclpy.shutdown()


def wait_until(pred, timeout):
    end = time.monotonic() + timeout
    while time.monotonic() < end and not pred():
        time.sleep(0.02)
    return pred()


def recorder_run(ros, rate, seconds, workdir):
    from rclpy.qos import QoSProfile
    from std_msgs.msg import Float64

    out = Path(workdir) / f"rec_{rate}.mcap"
    log = open(Path(workdir) / f"rec_{rate}.log", "w")
    proc = subprocess.Popen([str(EXE / "recorder"), "--ros-args", "-p", f"output_file:={out}",
                             "-p", "topics:=[/bench]", "-p", "discovery_period_s:=0.1",
                             "-p", "fsync:=false", "-p", "qos_depth:=10000"],
                            stdout=log, stderr=subprocess.STDOUT, start_new_session=True)
    pub = ros.node.create_publisher(Float64, "/bench", QoSProfile(depth=10000))
    try:
        if not wait_until(lambda: pub.get_subscription_count() >= 1, 30):
            raise RuntimeError("recorder did not subscribe")
        n_total = int(rate * seconds)
        msg = Float64()
        start = time.perf_counter()
        for i in range(n_total):
            msg.data = float(i)
            pub.publish(msg)
            ahead = start + (i + 1) / rate - time.perf_counter()
            if ahead > 0.0005:
                time.sleep(ahead)
        achieved = n_total / (time.perf_counter() - start)
        try:
            pub.wait_for_all_acked(ros.rclpy.duration.Duration(seconds=10))
        except Exception:  # noqa: BLE001
            pass
        time.sleep(1.0)
    finally:
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
        ros.node.destroy_publisher(pub)
        log.close()
    with rb.open_bag(out) as bag:
        got = bag.message_count
    return n_total, got, achieved


def player_timing(ros, workdir, seconds=5.0, hz=100.0):
    from std_msgs.msg import Float64

    bag = Path(workdir) / "timing.mcap"
    enc = rm.encoder("std_msgs/msg/Float64")
    w = rb.Rosbag2McapWriter(bag, fsync=False)
    w.add_topic("/timing", "std_msgs/msg/Float64")
    t0 = 1_750_000_000_000_000_000
    n = int(seconds * hz)
    times = [t0 + int(i * 1e9 / hz) for i in range(n)]
    for i, t in enumerate(times):
        w.write("/timing", enc({"data": float(i)}), t)
    w.close()
    got = {}
    sub = ros.node.create_subscription(
        Float64, "/timing", lambda m, info: got.__setitem__(int(m.data),
                                                            info["received_timestamp"]), 1000)
    log = open(Path(workdir) / "player.log", "w")
    proc = subprocess.Popen([str(EXE / "player"), "--ros-args", "-p", f"bag_file:={bag}",
                             "-p", "wait_for_subscribers:=1"], stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)
    rc = proc.wait(seconds + 60)
    log.close()
    ros.node.destroy_subscription(sub)
    idx = sorted(got)
    recv = [got[i] for i in idx]
    rec = [times[i] for i in idx]
    interval_err = sorted(abs((recv[k + 1] - recv[k]) - (rec[k + 1] - rec[k])) / 1e6
                          for k in range(len(idx) - 1))
    drift = sorted(abs((recv[k] - recv[0]) - (rec[k] - rec[0])) / 1e6 for k in range(len(idx)))

    def p(v, q):
        return v[min(len(v) - 1, int(q * len(v)))]

    return {"player_rc": rc, "messages": n, "received": len(idx),
            "interval_error_p50_ms": p(interval_err, 0.5),
            "interval_error_p99_ms": p(interval_err, 0.99),
            "interval_error_max_ms": interval_err[-1],
            "schedule_drift_p99_ms": p(drift, 0.99)}


ABOUT = """How fast the recorder keeps every message, and how closely the player keeps the recorded
schedule: the raw ``mcap`` writer and the project's rosbag2 writer alone (small messages per
second in one process), the ``recorder`` node fed at increasing rates until it loses a
message, and the ``player`` node at 1x on a 100 Hz bag.  Wall-clock figures on a shared
machine, under the load shown above."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    common.add_flags(ap, "0.5 s per rate step, rates up to 4000 msg/s")
    ap.add_argument("--seconds", type=float, default=2.0, help="duration of each rate step")
    ap.add_argument("--rates", default="1000,2000,4000,8000,16000",
                    help="publish rates to try (messages/s), ascending")
    ap.add_argument("--json", help="also write the results here")
    args = ap.parse_args(argv)
    if args.quick:
        args.seconds, args.rates = 0.5, "1000,2000,4000"
    page = common.Report(args, __file__, "Recorder throughput and player timing", ABOUT, argv)
    os.environ.setdefault("ROS_DOMAIN_ID", str(150 + os.getpid() % 50))
    os.environ.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    os.environ.setdefault("AMENT_PREFIX_PATH", sys.prefix)

    raw, ours = writer_rates()
    page.heading("Writers alone")
    page.table(["writer", "msg/s"], [["raw mcap writer", f"{raw:.0f}"],
                                      ["Rosbag2McapWriter", f"{ours:.0f}"]])
    steps = []
    results = {"raw_mcap_writer_msg_s": raw, "rosbag2_mcap_writer_msg_s": ours, "steps": []}
    ros = Ros()
    try:
        with tempfile.TemporaryDirectory() as workdir:
            best = 0.0
            for rate in [float(r) for r in args.rates.split(",")]:
                sent, got, achieved = recorder_run(ros, rate, args.seconds, workdir)
                lossless = got == sent
                results["steps"].append({"rate": rate, "achieved_publish_rate": achieved,
                                         "sent": sent, "recorded": got})
                steps.append([f"{rate:.0f}", f"{achieved:.0f}", f"{got}/{sent}",
                              "yes" if lossless else "LOSS"])
                print(f"recorder at {rate:7.0f} msg/s (published {achieved:7.0f}/s): "
                      f"{got}/{sent} recorded{'' if lossless else '  <- loss'}", flush=True)
                if not lossless:
                    break
                best = achieved
            results["recorder_lossless_msg_s"] = best
            results["recorder_to_raw_writer_ratio"] = best / raw
            page.heading("Recorder node")
            page.text(f"{args.seconds:g} s per rate step.")
            page.table(["rate (msg/s)", "published (msg/s)", "recorded", "lossless"], steps)
            page.text(f"Recorder without loss: {best:.0f} msg/s (ratio to the raw mcap writer "
                      f"{best / raw:.3f}).")
            timing = player_timing(ros, workdir)
            results["player"] = timing
            page.heading("Player at 1x, 100 Hz")
            page.text(f"Interval error p50 {timing['interval_error_p50_ms']:.3f} ms, p99 "
                      f"{timing['interval_error_p99_ms']:.3f} ms, max "
                      f"{timing['interval_error_max_ms']:.3f} ms; schedule drift p99 "
                      f"{timing['schedule_drift_p99_ms']:.3f} ms; {timing['received']}/"
                      f"{timing['messages']} received.")
    finally:
        ros.close()
    if args.json:
        Path(args.json).write_text(json.dumps(results, indent=2))
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
