"""End-to-end latency and CPU of the predictor node against a trivial relay, in one run.

    python benchmarks/latency.py [--quick] [--docs] [--duration-s 60] [--method adaptive]
                                 [--no-imu] [--no-deck] [--json]
    python benchmarks/latency.py --method radar --duration-s 120

(from the repository root, with the package installed in the interpreter's environment).

Processes: the installed ``predictor`` executable, a relay (this file with ``--relay``: an
rclpy node that turns each /wave_height PointStamped into a PoseWithCovarianceStamped on
/relay/predicted_pitch with stamp + horizon, nothing else) and this process, which publishes
/wave_height (reliable, grid-aligned stamps, a simulated SS6 record) and, just before each
sample, the ship IMU's measured pitch of the same instant on /ship/imu (what ``adaptive`` learns
from; ``--no-imu``: none), with ``--method radar`` the simulated wave radar's scans of the same
sea on /wave_radar/elevation (each at the end of its sweep, as the simulator publishes them),
and subscribes both outputs.  The predictor publishes its deck
outputs (/deck_motion_trajectory, /landing_window) unless ``--no-deck``.  Both nodes receive
the same /wave_height publications.  Latency = receipt of the output whose stamp is (input
stamp + horizon) minus the publish instant of that input, both on this process's monotonic
clock.  The stamps are the wall clock's (the radar's scans are checked against it).  The
predictor's first ``tau_e`` + 10 s of data are sent fast
(it needs them before its predictions are valid), then ``--duration-s`` at ``--rate-hz``
real time, over which latency and CPU (utime + stime from /proc/<pid>/stat) are measured.

Also from the predictor's /diagnostics over the measured period: its own data-path time per
input message (``compute_ms_max``: engine step + publishing, the maximum of each 1 s period),
and its background jobs (periodic heavy work in a worker thread) and the waits for them.  The
99th percentile of those per-second maxima bounds the data path's p99 per message from above
(each message of a second takes at most that second's maximum).

Goal: predictor p99 - relay p99 < 1 ms; predictor CPU < 5 % of a core; data path p99 <= 1 ms.
The machine is shared: the relay's own p99 shows how much scheduling noise a run had.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import subprocess
import sys
import threading
import time
from dataclasses import replace
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

HORIZON_S = 6.0


def _stamp(msg_stamp, t_s: float) -> None:
    us = int(round(t_s * 1e6))
    msg_stamp.sec, rest = divmod(us, 1_000_000)
    msg_stamp.nanosec = rest * 1000


def _key(stamp) -> int:
    return int(round((stamp.sec + stamp.nanosec * 1e-9) * 1e4))


def relay_main() -> int:
    """The trivial relay node (runs in its own process)."""
    import rclpy
    from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped
    from rclpy.executors import ExternalShutdownException
    from rclpy.qos import QoSProfile, ReliabilityPolicy

    rclpy.init()
    node = rclpy.create_node("relay")
    pub = node.create_publisher(PoseWithCovarianceStamped, "/relay/predicted_pitch",
                                QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE))
    out = PoseWithCovarianceStamped()
    out.header.frame_id = "base_link"

    def cb(msg):
        t = msg.header.stamp.sec + msg.header.stamp.nanosec * 1e-9
        _stamp(out.header.stamp, t + HORIZON_S)
        out.pose.pose.orientation.y = msg.point.z * 1e-3
        out.pose.pose.orientation.w = 1.0
        pub.publish(out)

    node.create_subscription(PointStamped, "/wave_height", cb,
                             QoSProfile(depth=50, reliability=ReliabilityPolicy.BEST_EFFORT))
    try:
        rclpy.spin(node)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    finally:
        node.destroy_node()
        if rclpy.ok():
            rclpy.shutdown()
    return 0


def cpu_seconds(pid: int) -> float:
    fields = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


def percentiles(lat_s) -> dict:
    a = np.asarray(lat_s) * 1e3
    return {"n": int(a.size), "median_ms": float(np.median(a)),
            "p99_ms": float(np.percentile(a, 99)), "max_ms": float(a.max())}


def bench(args) -> dict:
    env = dict(os.environ)
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    os.environ.update({k: env[k] for k in ("ROS_DOMAIN_ID", "ROS_AUTOMATIC_DISCOVERY_RANGE",
                                           "AMENT_PREFIX_PATH")})
    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from geometry_msgs.msg import PointStamped, PoseWithCovarianceStamped
    from rclpy.executors import SingleThreadedExecutor
    from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
    from sensor_msgs.msg import Imu, PointCloud2

    from ship_motion_predictor.bags.radar_scans import RADAR_ELEVATION, encode_scan
    from ship_motion_predictor.sim.simulator import SeaTrial, TrialConfig
    from ship_motion_predictor.sim.wave_radar import WaveRadar

    exe = Path(sys.prefix) / "lib" / "ship_motion_predictor" / "predictor"
    logs = open(os.devnull, "w") if not args.verbose else None
    pred = subprocess.Popen([str(exe), "--ros-args", "-p", f"method:={args.method}",
                             "-p", f"horizon_s:={HORIZON_S}",
                             "-p", f"publish_trajectory:={str(args.trajectory).lower()}",
                             "-p", f"publish_deck:={str(args.deck).lower()}"],
                            env=env, stdout=logs, stderr=logs, start_new_session=True)
    relay = subprocess.Popen([sys.executable, __file__, "--relay"], env=env, stdout=logs,
                             stderr=logs, start_new_session=True)
    rclpy.init()
    node = rclpy.create_node("latency_bench")
    qos = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    pub = node.create_publisher(PointStamped, "/wave_height", qos)
    pub_imu = node.create_publisher(Imu, "/ship/imu", qos)
    pub_radar = node.create_publisher(PointCloud2, RADAR_ELEVATION, qos_profile_sensor_data)
    sent: dict[int, int] = {}
    got = {"pred": {}, "relay": {}}

    def receiver(name):
        def cb(msg):
            got[name][_key(msg.header.stamp)] = time.monotonic_ns()
        return cb

    node.create_subscription(PoseWithCovarianceStamped, "/predicted_pitch", receiver("pred"),
                             qos)
    node.create_subscription(PoseWithCovarianceStamped, "/relay/predicted_pitch",
                             receiver("relay"), qos)
    diag = {"measuring": False, "periods": []}

    def on_diag(msg):
        for st in msg.status:
            if st.name.startswith("predictor") and diag["measuring"]:
                diag["periods"].append({kv.key: kv.value for kv in st.values})

    node.create_subscription(DiagnosticArray, "/diagnostics", on_diag, qos)
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    stop = threading.Event()

    def spin():
        while not stop.is_set():
            ex.spin_once(timeout_sec=0.05)

    th = threading.Thread(target=spin, daemon=True)
    th.start()
    try:
        t_end = time.monotonic() + 30
        while pub.get_subscription_count() < 2 or (
                node.count_publishers("/predicted_pitch") < 1
                or node.count_publishers("/relay/predicted_pitch") < 1):
            if time.monotonic() > t_end:
                raise RuntimeError("predictor/relay did not come up")
            time.sleep(0.1)
        time.sleep(1.0)
        dt = 1.0 / args.rate_hz
        n_warm = int(46.0 / dt)
        n_meas = int(args.duration_s / dt)
        sea = SeaTrial(TrialConfig(seed=11))
        rec = sea.sample(np.arange(n_warm + n_meas) * dt)
        scans = []  # (trial time of the sweep's end, CDR bytes)
        radar = WaveRadar(sea) if args.method == "radar" else None
        raw = [radar.scan(n).scan for n in range(radar.scan_count((n_warm + n_meas) * dt))] \
            if radar is not None else []
        t0 = round(time.time() + 1.5 - n_warm * dt, 1)  # the measured part on the wall clock
        for n, scan in enumerate(raw):  # stamped on the same time line as the samples
            stamp_ns = int(round((t0 + radar.stamp_s(n)) * 1e9))
            scans.append((radar.stamp_s(n) + radar.sweep_s,
                          encode_scan(replace(scan, stamp_ns=stamp_ns))))
        eta, quat = rec["eta_probe"], rec["imu_orientation"]
        msg = PointStamped()
        msg.header.frame_id = "wave_probe"
        imu = Imu()
        imu.header.frame_id = "base_link"

        def send_imu(k, t):
            if args.imu:
                _stamp(imu.header.stamp, t)
                o = imu.orientation
                o.x, o.y, o.z, o.w = (float(v) for v in quat[k])
                pub_imu.publish(imu)

        def send_scans(k):
            while scans and scans[0][0] <= k * dt + 1e-9:
                pub_radar.publish(scans.pop(0)[1])

        for k in range(n_warm):  # fill the predictor's buffer fast (these scans are stale)
            _stamp(msg.header.stamp, t0 + k * dt)
            send_imu(k, t0 + k * dt)
            send_scans(k)
            msg.point.z = float(eta[k])
            pub.publish(msg)
            time.sleep(0.005)
        time.sleep(1.0)
        cpu0 = {n: cpu_seconds(p.pid) for n, p in (("pred", pred), ("relay", relay))}
        diag["measuring"] = True
        w0 = time.monotonic()
        next_t = w0
        for k in range(n_warm, n_warm + n_meas):
            next_t += dt
            while True:
                rest = next_t - time.monotonic()
                if rest <= 0:
                    break
                time.sleep(min(rest, 0.01))
            t = t0 + k * dt
            send_imu(k, t)
            send_scans(k)
            _stamp(msg.header.stamp, t)
            msg.point.z = float(eta[k])
            key = int(round((t + HORIZON_S) * 1e4))
            sent[key] = time.monotonic_ns()
            pub.publish(msg)
        wall = time.monotonic() - w0
        cpu1 = {n: cpu_seconds(p.pid) for n, p in (("pred", pred), ("relay", relay))}
        time.sleep(1.0)
        diag["measuring"] = False
    finally:
        stop.set()
        th.join(2.0)
        for p in (pred, relay):
            p.send_signal(signal.SIGINT)
        codes = [p.wait(15) for p in (pred, relay)]
        node.destroy_node()
        rclpy.shutdown()
    lat = {}
    for name in ("pred", "relay"):
        lat[name] = [(got[name][k] - sent[k]) * 1e-9 for k in sent if k in got[name]]
    res = {"method": args.method, "rate_hz": args.rate_hz, "duration_s": wall,
           "trajectory": args.trajectory, "imu": args.imu, "deck": args.deck,
           "sent": len(sent),
           "predictor": percentiles(lat["pred"]), "relay": percentiles(lat["relay"]),
           "predictor_cpu_percent": 100.0 * (cpu1["pred"] - cpu0["pred"]) / wall,
           "relay_cpu_percent": 100.0 * (cpu1["relay"] - cpu0["relay"]) / wall,
           "exit_codes": codes}
    if args.dump:
        res["latency_ms"] = {n: [(got[n][k] - sent[k]) * 1e-6 if k in got[n] else None
                                 for k in sorted(sent)] for n in ("pred", "relay")}
    both = [k for k in sent if k in got["pred"] and k in got["relay"]]
    paired = np.array([(got["pred"][k] - got["relay"][k]) * 1e-6 for k in both])
    res["paired_added_ms"] = {"median": float(np.median(paired)),
                              "p99": float(np.percentile(paired, 99))}
    res["added_p99_ms"] = res["predictor"]["p99_ms"] - res["relay"]["p99_ms"]
    res["added_median_ms"] = res["predictor"]["median_ms"] - res["relay"]["median_ms"]
    res["median_ratio"] = res["predictor"]["median_ms"] / res["relay"]["median_ms"]
    res["p99_ratio"] = res["predictor"]["p99_ms"] / res["relay"]["p99_ms"]
    periods = [d for d in diag["periods"] if d.get("compute_ms_max", "nan") != "nan"]
    if periods:
        cmax = np.array([float(d["compute_ms_max"]) for d in periods])
        cmean = np.array([float(d["compute_ms_mean"]) for d in periods])
        res["predictor_compute_ms"] = {"periods": int(cmax.size),
                                       "mean": float(np.mean(cmean)),
                                       "max_median": float(np.median(cmax)),
                                       "p99_bound": float(np.percentile(cmax, 99)),
                                       "max": float(cmax.max())}
        last = diag["periods"][-1]
        res["background"] = {k: int(last.get(k, -1)) for k in
                             ("background_jobs", "background_waits", "wave_model_refits")}
        if args.method == "radar":
            res["radar"] = {"active_share": float(np.mean([d.get("radar_active") == "True"
                                                           for d in periods])),
                            "scans_used": int(last.get("radar_scans_used", -1)),
                            "scans_accepted": int(last.get("radar_scans_accepted", -1)),
                            "trust_horizon_s": float(last.get("radar_trust_horizon_s", "nan"))}
    res["goal_met"] = bool(res["added_p99_ms"] < 1.0 and res["predictor_cpu_percent"] < 5.0)
    return res


ABOUT = """End-to-end latency and CPU of the predictor node against a trivial relay node, in one
run: this process publishes /wave_height (a linear-simulation record of the carrier, SS6) to
both at 10 Hz real time and takes the receipt of each output minus the publish instant of its
input; CPU from /proc.  The relay's own figures show the scheduling noise of the run: these
are wall-clock figures on a shared machine, under the load shown above."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    common.add_flags(ap, "10 s measured instead of --duration-s")
    ap.add_argument("--relay", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--duration-s", type=float, default=60.0)
    ap.add_argument("--rate-hz", type=float, default=10.0)
    ap.add_argument("--method", choices=["adaptive", "kernel", "hybrid", "radar"],
                    default="adaptive")
    ap.add_argument("--no-trajectory", dest="trajectory", action="store_false",
                    help="predictor without predicted_pitch_trajectory")
    ap.add_argument("--no-imu", dest="imu", action="store_false",
                    help="publish no /ship/imu (adaptive then stays the hybrid)")
    ap.add_argument("--no-deck", dest="deck", action="store_false",
                    help="predictor without the deck outputs (publish_deck false)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="show the nodes' output")
    ap.add_argument("--dump", action="store_true", help="with --json: every latency, ms")
    args = ap.parse_args(argv)
    if args.relay:
        return relay_main()
    if args.quick:
        args.duration_s = 10.0
    page = common.Report(args, __file__, "Latency", ABOUT, argv)
    res = bench(args)
    if args.json:
        print(json.dumps(res, indent=1))
    p, r = res["predictor"], res["relay"]
    page.text(f"{res['sent']} samples at {res['rate_hz']:g} Hz over {res['duration_s']:.1f} s, "
              f"method {res['method']}, trajectory {'on' if res['trajectory'] else 'off'}, "
              f"/ship/imu {'on' if res['imu'] else 'off'}, deck outputs "
              f"{'on' if res['deck'] else 'off'}.")
    page.table(["node", "median (ms)", "p99 (ms)", "max (ms)", "matched", "CPU (%)"],
               [["relay", f"{r['median_ms']:.3f}", f"{r['p99_ms']:.3f}", f"{r['max_ms']:.3f}",
                 r["n"], f"{res['relay_cpu_percent']:.2f}"],
                ["predictor", f"{p['median_ms']:.3f}", f"{p['p99_ms']:.3f}",
                 f"{p['max_ms']:.3f}", p["n"], f"{res['predictor_cpu_percent']:.2f}"]])
    pa = res["paired_added_ms"]
    lines = [f"- added: median {res['added_median_ms']:.3f} ms, p99 {res['added_p99_ms']:.3f} "
             f"ms; ratio median {res['median_ratio']:.2f}, p99 {res['p99_ratio']:.2f}; goal "
             f"(< 1 ms added at p99, < 5 % CPU) {'met' if res['goal_met'] else 'NOT met'}",
             f"- paired (same input, predictor receipt - relay receipt): median "
             f"{pa['median']:.3f} ms, p99 {pa['p99']:.3f} ms"]
    if "predictor_compute_ms" in res:
        c, b = res["predictor_compute_ms"], res["background"]
        lines.append(f"- predictor data path per message (its diagnostics): mean "
                     f"{c['mean']:.3f} ms, per-second max: median {c['max_median']:.3f} ms, "
                     f"p99 {c['p99_bound']:.3f} ms (bounds the p99 per message), largest "
                     f"{c['max']:.3f} ms over {c['periods']} s; background jobs "
                     f"{b['background_jobs']} (waits {b['background_waits']}), refits "
                     f"{b['wave_model_refits']}")
    if "radar" in res:
        rd = res["radar"]
        lines.append(f"- radar: {rd['scans_accepted']} scans accepted, {rd['scans_used']} "
                     f"used, blended in {100 * rd['active_share']:.0f} % of the measured "
                     f"seconds, trust horizon at the end {rd['trust_horizon_s']:.1f} s")
    page.text("\n".join(lines))
    page.finish()
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
