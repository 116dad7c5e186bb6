"""Replay of a 10-minute trial through the predictor at the highest rate that loses nothing.

    python benchmarks/replay.py [--quick] [--docs] [--bag bags/carrier_ss6_20kn_head.mcap] \\
        [--rates 200,100,70,50,20,10,5,2,1] [--repeat 2] [--input-queue-depth 50] [--json]

(from the repository root, with the package installed in the interpreter's environment).

The installed ``player`` plays the bag's /wave_height and /ship/imu from its first
/wave_height sample to the end (~625 s of bag time, the trial's valid part) with /clock, at a
rate factor R; the installed ``predictor`` (use_sim_time, the bag's trial conditions, hybrid,
6 s, ``--input-queue-depth`` = its /wave_height history depth, default the shipped 50) turns
it into /predicted_pitch (method hybrid, whose predictions do not depend on when the pitch
arrives, so that each can be compared exactly with the offline engine's), which this process
subscribes (reliable, depth 10000).

A run *loses nothing* when the predictor received every /wave_height message the player sent
(its diagnostics ``received`` counter) and this process received one prediction per valid grid
instant of the offline streaming engine on the same samples, each equal to it (1e-9 rad).
Rates are tried from the highest down (``--rates``); the first rate at which ``--repeat``
consecutive runs all lose nothing is the answer.  Reported per run: the nominal rate, the
achieved speed-up (bag time covered by the predictions / wall time between the first and the
last prediction received, i.e. the replay as a multiple of real time), messages lost.
Every name the run uses (/wave_height, /ship/imu, /clock, /predicted_pitch, /diagnostics) is
remapped (``-r``) under a namespace of its own, so other nodes on the domain cannot interfere.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(REPO))
sys.path.insert(0, str(REPO / "benchmarks"))

import common  # noqa: E402

H = 6.0
DT = 0.1


def _exe(name: str) -> str:
    from ament_index_python.packages import get_package_prefix

    return str(Path(get_package_prefix("ship_motion_predictor")) / "lib"
               / "ship_motion_predictor" / name)


NAMES = ("/wave_height", "/ship/imu", "/clock", "/predicted_pitch", "/diagnostics")


class Probe:
    def __init__(self, ns: str):
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from geometry_msgs.msg import PoseWithCovarianceStamped
        from rclpy.executors import SingleThreadedExecutor
        from rclpy.qos import QoSProfile, ReliabilityPolicy

        self.ctx = rclpy.context.Context()
        rclpy.init(context=self.ctx)
        self.node = rclpy.create_node("replay_bench_probe", context=self.ctx)
        self.ex = SingleThreadedExecutor(context=self.ctx)
        self.ex.add_node(self.node)
        self.poses: list = []
        self.received = -1
        rel = QoSProfile(depth=10000, reliability=ReliabilityPolicy.RELIABLE)

        def on_pose(m):
            q = m.pose.pose.orientation
            stamp = m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
            self.poses.append((time.monotonic(), stamp,
                               math.asin(max(-1.0, min(1.0, 2 * (q.w * q.y - q.z * q.x))))))

        def on_diag(m):
            for st in m.status:
                if st.name.startswith("predictor"):
                    for kv in st.values:
                        if kv.key == "received":
                            self.received = int(kv.value)

        self.node.create_subscription(PoseWithCovarianceStamped, f"{ns}/predicted_pitch",
                                      on_pose, rel)
        self.node.create_subscription(DiagnosticArray, f"{ns}/diagnostics", on_diag, rel)
        self.thread = threading.Thread(target=self._spin, daemon=True)
        self.thread.start()

    def _spin(self):
        while self.ctx.ok():
            try:
                self.ex.spin_once(timeout_sec=0.05)
            except Exception:  # noqa: BLE001 -- shutting down
                return

    def reset(self):
        self.poses = []
        self.received = -1

    def close(self):
        self.ctx.shutdown()
        self.thread.join(2)


def _stop(proc):
    if proc.poll() is None:
        proc.send_signal(signal.SIGINT)
        try:
            proc.wait(15)
        except subprocess.TimeoutExpired:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()


def prepare(bag: Path) -> dict:
    """Samples the player will send and the offline engine's predictions on them."""
    from ship_motion_predictor.app.evaluation import run_stream
    from ship_motion_predictor.bags import rosbag2 as rb
    from ship_motion_predictor.bags import trial_bags as bag_io
    from ship_motion_predictor.engine.config import StreamingConfig
    from ship_motion_predictor.engine.input_gate import snap_to_grid
    from ship_motion_predictor.engine.setup import EngineSetup, make_engine

    meta = bag_io.read_metadata(bag)
    cond = dict(speed=float(meta["speed_m_s"]), heading=float(meta["heading_rad"]),
                probe_x=float(meta["probe_x_m"]))
    waves = bag_io.read_topic(bag, "/wave_height")
    with rb.open_bag(bag) as b:
        start = b.start_time
    offset = max(0.0, (waves[0][0] - start) / 1e9 - 0.5)
    t0 = start + int(offset * 1e9)
    sent = [(m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec, m.point.z)
            for lt, m in waves if lt >= t0]
    t, eta = np.array(sent).T
    engine = make_engine(EngineSetup(
        ship=meta.get("ship") or "forrestal", rao_csv=meta.get("rao_path") or None,
        speed_m_s=cond["speed"], heading_rad=cond["heading"], probe_x_m=cond["probe_x"],
        config=StreamingConfig(method="hybrid", horizon_s=H)))
    stamps, traj, _stds, valid = run_stream(
        engine, np.array([snap_to_grid(x, DT) for x in t]), eta)
    h = int(round(H / DT))
    expected = {round(s + H, 4): traj[i, h] for i, s in enumerate(stamps) if valid[i]}
    return dict(cond, offset=offset, n_sent=len(sent), expected=expected,
                span_s=(waves[-1][0] - t0) / 1e9)


def run_once(bag: Path, prep: dict, rate: float, probe: Probe, env: dict, logs: Path,
             queue_depth: int, ns: str) -> dict:
    probe.reset()
    remap = [a for n in NAMES for a in ("-r", f"{n}:={ns}{n}")]
    f_pred = open(logs / f"predictor_{rate:g}.log", "w")
    pred = subprocess.Popen([
        _exe("predictor"), "--ros-args", *remap, "-p", "use_sim_time:=true",
        "-p", f"speed_m_s:={prep['speed']!r}",
        "-p", f"heading_deg:={math.degrees(prep['heading'])!r}",
        "-p", f"probe_x_m:={prep['probe_x']!r}", "-p", "method:=hybrid", "-p", f"horizon_s:={H}",
        "-p", "publish_trajectory:=false", "-p", f"input_queue_depth:={queue_depth}",
        "-p", "diagnostics_period_s:=0.5"],
        env=env, stdout=f_pred, stderr=subprocess.STDOUT, start_new_session=True)
    player = None
    try:
        t_end = time.monotonic() + 30
        while probe.received < 0 and time.monotonic() < t_end:
            time.sleep(0.05)
        if probe.received < 0:
            raise RuntimeError(f"predictor not up: see {logs}")
        with open(logs / f"player_{rate:g}.log", "w") as f_play:
            player = subprocess.Popen([
                _exe("player"), "--ros-args", *remap, "-p", f"bag_file:={bag}",
                "-p", "topics:=[/wave_height,/ship/imu]", "-p", f"rate:={rate}",
                "-p", f"start_offset_s:={prep['offset']!r}", "-p", "publish_clock:=true",
                "-p", "wait_for_subscribers:=1", "-p", "wait_timeout_s:=20.0"],
                env=env, stdout=f_play, stderr=subprocess.STDOUT, start_new_session=True)
            rc = player.wait(prep["span_s"] / rate + 120)
        if rc != 0:
            raise RuntimeError(f"player exited with {rc}: see {logs}")
        # settle: the last predictions and a diagnostics period after the last input
        expected = prep["expected"]
        t_end = time.monotonic() + 5
        while time.monotonic() < t_end and (probe.received < prep["n_sent"]
                                            or len(probe.poses) < len(expected)):
            time.sleep(0.1)
        time.sleep(1.0)
    finally:
        _stop(pred)
        if player is not None:
            _stop(player)
        f_pred.close()
    poses = list(probe.poses)
    got = {round(s, 4): v for _w, s, v in poses}
    matched = [k for k in got if k in expected]
    bad = sum(1 for k in matched if abs(got[k] - expected[k]) > 1e-9)
    lost_out = len(set(expected) - set(got))
    lost_in = prep["n_sent"] - probe.received
    wall = np.array([p[0] for p in poses])
    bag_s = np.array([p[1] for p in poses])
    speedup = float((bag_s.max() - bag_s.min()) / (wall[-1] - wall[0])) if len(poses) > 1 \
        else math.nan
    return {"rate": rate, "speedup": speedup, "wave_sent": prep["n_sent"],
            "wave_received": probe.received, "wave_lost": lost_in,
            "predictions_expected": len(expected), "predictions_received": len(got),
            "predictions_lost": lost_out, "predictions_differing": bad,
            "extra_predictions": len(set(got) - set(expected)),
            "lossless": lost_in == 0 and lost_out == 0 and bad == 0
            and len(got) == len(expected),
            "wall_s": float(wall[-1] - wall[0]) if len(poses) > 1 else math.nan}


ABOUT = """How fast a recorded trial can be replayed through the predictor node without losing
anything: the ``player`` plays a 10-minute carrier bag (linear simulation) at a rate factor R
into the ``predictor``; a run loses nothing when the predictor received every /wave_height
message and this process received one prediction per valid grid instant, each equal to the
offline streaming engine's on the same samples.  Rates are tried from the highest down.
Wall-clock figures on a shared machine, under the load shown above."""


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    common.add_flags(ap, "rates 20, 10 and 5, one run each")
    ap.add_argument("--bag", type=Path, default=Path("bags") / "carrier_ss6_20kn_head.mcap",
                    help="the trial bag (default bags/carrier_ss6_20kn_head.mcap)")
    ap.add_argument("--rates", default="200,100,70,50,20,10,5,2,1")
    ap.add_argument("--repeat", type=int, default=2)
    ap.add_argument("--input-queue-depth", type=int, default=50)
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    if args.quick:
        args.rates, args.repeat = "20,10,5", 1
    if not args.bag.is_absolute() and not args.bag.exists():
        args.bag = REPO / args.bag
    page = common.Report(args, __file__, "Replay", ABOUT, argv)
    rates = sorted({float(r) for r in args.rates.split(",")}, reverse=True)
    env = dict(os.environ)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    os.environ.update({k: env[k] for k in ("AMENT_PREFIX_PATH", "ROS_DOMAIN_ID",
                                           "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    prep = prepare(args.bag)
    page.text(f"Bag {args.bag.name}: {prep['span_s']:.0f} s of bag time from its first "
              f"/wave_height ({prep['n_sent']} samples, {len(prep['expected'])} valid "
              f"predictions offline); predictor input_queue_depth {args.input_queue_depth}.")
    ns = f"/replay_bench_{os.getpid()}"  # names of our own, whoever else is on the domain
    probe = Probe(ns)
    runs, best = [], None
    try:
        with tempfile.TemporaryDirectory(prefix="replay_bench_") as logs:
            for rate in rates:
                ok = True
                for _ in range(args.repeat):
                    r = run_once(args.bag, prep, rate, probe, env, Path(logs),
                                 args.input_queue_depth, ns)
                    runs.append(r)
                    print(f"  rate {rate:>6g}x: achieved {r['speedup']:6.1f}x real time in "
                          f"{r['wall_s']:.1f} s; /wave_height lost {r['wave_lost']}, "
                          f"predictions lost {r['predictions_lost']}, differing "
                          f"{r['predictions_differing']} -> "
                          f"{'lossless' if r['lossless'] else 'LOSS'}", flush=True)
                    if not r["lossless"]:
                        ok = False
                        break
                if ok:
                    best = (rate, float(np.min([x["speedup"] for x in runs[-args.repeat:]])))
                    break
    finally:
        probe.close()
    page.table(["rate", "achieved (x real time)", "wall (s)", "/wave_height lost",
                "predictions lost", "differing", "result"],
               [[f"{r['rate']:g}x", f"{r['speedup']:.1f}", f"{r['wall_s']:.1f}",
                 r["wave_lost"], r["predictions_lost"], r["predictions_differing"],
                 "lossless" if r["lossless"] else "LOSS"] for r in runs])
    if best:
        page.text(f"Highest lossless rate: {best[0]:g}x (achieved >= {best[1]:.1f}x real "
                  f"time, {prep['span_s'] / best[1] / 60:.2f} min wall for the "
                  f"{prep['span_s'] / 60:.1f}-min trial, {args.repeat} runs).")
    else:
        page.text("No rate lost nothing.")
    if args.json:
        print(json.dumps({"bag": str(args.bag), "span_s": prep["span_s"],
                          "input_queue_depth": args.input_queue_depth, "runs": runs,
                          "highest_lossless_rate": best[0] if best else None,
                          "speedup": best[1] if best else None}))
    page.finish()
    return 0 if best else 1


if __name__ == "__main__":
    sys.exit(main())
