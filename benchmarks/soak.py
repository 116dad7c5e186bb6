#!/usr/bin/env python3
"""A day at sea.  Memory, counters and lost predictions over time.

* engine: ``--engine-hours`` (default 24) of trial time through the streaming engine (adaptive,
  measured pitch fed), simulated hour by hour with fresh seeds (the sea changes every hour);
  per hour: resident memory of this process, the engine's fixed buffers, valid predictions
  against grid steps, the hygiene counters.
* live: ``--live-hours`` (default 1) through the live graph (sea_simulator -> wave_sensor ->
  predictor, recorded) at ``--time-scale`` (default 10); the nodes' resident memory and CPU
  (share of one core since the last sample) every 30 s of wall time, the /predicted_pitch
  messages recorded against the grid steps after the warm-up (lost = missing), and their
  latency: the recorder's receive time (sim clock) minus the data instant t = stamp - T
  (late = more than ``LATE_S`` of trial time).  ``--live-hours 0`` skips it.

    python benchmarks/soak.py [--quick] [--docs] [--engine-hours H] [--live-hours H] [--json]
    python benchmarks/soak.py --engine-hours 0 --live-hours 1   # the 1 h live run at 10x
"""

from __future__ import annotations

import json
import os
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.engine import StreamingPredictor  # noqa: E402
from ship_motion_predictor.physics.kernel import pitch_kernel  # noqa: E402
from ship_motion_predictor.physics.transfer_function import forrestal  # noqa: E402
from ship_motion_predictor.physics.units import knots_to_m_s  # noqa: E402
from ship_motion_predictor.sim.simulator import TrialConfig, simulate  # noqa: E402


def rss_mb(pid: int | str = "self") -> float:
    with open(f"/proc/{pid}/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) / 1024.0
    return float("nan")


def cpu_s(pid: int) -> float:
    """User + system CPU time of a process so far (s)."""
    with open(f"/proc/{pid}/stat") as fh:
        fields = fh.read().rsplit(")", 1)[1].split()
    return (int(fields[11]) + int(fields[12])) / os.sysconf("SC_CLK_TCK")


LATE_S = 1.0  #: a prediction received more than this (trial time) after its data is late


def engine_soak(hours: float) -> list[dict]:
    tf = forrestal()
    speed = knots_to_m_s(20)
    engine = StreamingPredictor(pitch_kernel(tf, speed, 0.0, tf.default_probe_x_m()),
                                StreamingConfig(method="adaptive"))
    rows = []
    t0 = time.perf_counter()
    for hour in range(int(np.ceil(hours))):
        dur = min(3600.0, (hours - hour) * 3600.0)
        trial = simulate(TrialConfig(hs_m=5.0, tp_s=12.4, speed_m_s=speed, duration_s=dur,
                                     noise_m=0.05, seed=100 + hour))
        offset = hour * 3600.0  # one continuous record: each hour follows the last
        valid = 0
        before = dict(engine.counters)
        for t, eta, pitch in zip(trial.t_s + offset, trial.data["eta_probe"],
                                 trial.data["pitch"]):
            valid += sum(p.valid for p in engine.push(t, eta))
            engine.push_pitch(t, pitch)
        c = engine.counters
        rows.append({"hour": hour + 1, "rss_mb": round(rss_mb(), 1),
                     "engine_floats": engine.memory_elements(),
                     "grid_steps": c["grid_samples"] - before["grid_samples"],
                     "valid_predictions": valid,
                     "long_gaps": c["long_gaps"] - before["long_gaps"],
                     "background_waits": c["background_waits"],
                     "skill_6s": engine.status().online_skill.relative_rms_error,
                     "wall_s": round(time.perf_counter() - t0, 1)})
        print(json.dumps(rows[-1]), file=sys.stderr)
    return rows


#: the counters of the nodes' last /diagnostics that say where a prediction went missing
DIAG_KEYS = {"predictor": ("received", "accepted", "gaps_bridged", "samples_bridged",
                           "long_gaps", "invalid_predictions", "warm_predictions",
                           "background_waits", "inline_derivations"),
             "wave_sensor": ()}


def last_diagnostics(msgs) -> dict:
    """The last /diagnostics key values of each node (predictor: the DIAG_KEYS; wave_sensor:
    the counters, i.e. the integer values)."""
    out: dict = {}
    for _, msg in msgs:
        for st in msg.status:
            node = next((n for n in DIAG_KEYS if st.name.startswith(n)), None)
            if node is None:
                continue
            kv = {x.key: x.value for x in st.values}
            keys = DIAG_KEYS[node] or [k for k, v in kv.items() if v.lstrip("-").isdigit()]
            out[node] = {k: kv[k] for k in keys if k in kv}
    return out


def live_soak(hours: float, time_scale: float, monitor_s: float = 30.0) -> dict:
    from ship_motion_predictor.app.graph_demo import run_graph
    from ship_motion_predictor.bags import trial_bags

    samples: list[dict] = []
    cpu: list[dict] = []
    last: dict = {}

    def monitor(pids: dict) -> None:
        now = time.monotonic()
        alive = {n: p for n, p in pids.items() if os.path.exists(f"/proc/{p}")}
        samples.append({"wall_s": round(now - start, 1),
                        **{n: round(rss_mb(p), 1) for n, p in alive.items()},
                        "loadavg_1min": round(os.getloadavg()[0], 2)})
        used = {n: cpu_s(p) for n, p in alive.items()}
        if last:
            span = now - last["t"]
            cpu.append({"wall_s": round(now - start, 1),
                        **{n: round(100.0 * (used[n] - last[n]) / span, 1)
                           for n in used if n in last}})
        last.clear()
        last.update(used, t=now)

    trial = {"speed_m_s": knots_to_m_s(20), "heading_rad": 0.0, "hs_m": 5.0, "tp_s": 12.4,
             "spreading_s": 0.0, "noise_m": 0.05, "duration_s": hours * 3600.0,
             "rate_hz": 10.0, "seed": 7}
    start = time.monotonic()
    with tempfile.TemporaryDirectory() as work:
        bag = run_graph(Path(work), trial, time_scale=time_scale, log=lambda *a: None,
                        exclude_regex="/predicted_pitch_trajectory", monitor=monitor,
                        monitor_every_s=monitor_s)
        msgs = trial_bags.read_topic(bag, "/predicted_pitch")
        t_pred = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec
                           for _, m in msgs])
        t_recv = np.array([log_ns * 1e-9 for log_ns, _ in msgs])
        counters = last_diagnostics(trial_bags.read_topic(bag, "/diagnostics"))
    horizon_s = 6.0  # config/predictor.yaml
    latency = t_recv - (t_pred - horizon_s)  # trial seconds from the data instant to the record
    data_t = np.round((t_pred - t_pred[0]) * 10).astype(np.int64)  # grid steps since the first
    expected = int(data_t[-1] - data_t[0]) + 1
    q = np.percentile(latency, [50, 99, 100]) if latency.size else [np.nan] * 3
    return {"hours": hours, "time_scale": time_scale, "predictions": int(t_pred.size),
            "expected_after_first": expected, "lost": expected - int(np.unique(data_t).size),
            "late": int(np.sum(latency > LATE_S)), "late_after_s": LATE_S,
            "latency_trial_s": {"p50": round(float(q[0]), 3), "p99": round(float(q[1]), 3),
                                "max": round(float(q[2]), 3)},
            "rss_mb": samples, "cpu_percent": cpu, "diagnostics": counters}


ABOUT = """Long runs: resident memory, the engine's buffers, counters and lost predictions over
time.  The engine part streams hours of linear-simulation trials of the carrier (SS6, 20 kn
head seas, a new sea every hour, method adaptive, measured pitch fed) through one streaming
engine; the live part runs the ROS graph (sea_simulator -> wave_sensor -> predictor,
recorded) faster than real time and counts the recorded predictions against the grid steps,
their latency in trial time, and the nodes' memory and CPU."""


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    common.add_flags(ap, "2 h engine, 0.1 h live")
    ap.add_argument("--engine-hours", type=float, default=24.0)
    ap.add_argument("--live-hours", type=float, default=1.0)
    ap.add_argument("--time-scale", type=float, default=10.0)
    ap.add_argument("--json", action="store_true")
    a = ap.parse_args(argv)
    if a.quick:
        a.engine_hours, a.live_hours = 2.0, 0.1
    page = common.Report(a, __file__, "Soak", ABOUT, argv)
    page.note(f"Length: {a.engine_hours:g} h of trial time through the engine, "
              f"{a.live_hours:g} h through the live graph at {a.time_scale:g}x real time "
              f"(the defaults are 24 h and 1 h).")
    report = {"engine": engine_soak(a.engine_hours) if a.engine_hours > 0 else []}
    if a.live_hours > 0:
        report["live"] = live_soak(a.live_hours, a.time_scale)
    if a.json:
        print(json.dumps(report))
    if report["engine"]:
        page.heading("Engine")
        page.text("Adaptive, SS6 20 kn, a new sea every hour.")
        page.table(["hour", "RSS (MB)", "engine floats", "grid steps", "valid preds",
                    "long gaps", "skill (6 s)"],
                   [[r["hour"], f"{r['rss_mb']:.1f}", r["engine_floats"], r["grid_steps"],
                     r["valid_predictions"], r["long_gaps"],
                     "n/a" if r["skill_6s"] is None else f"{r['skill_6s']:.3f}"]
                    for r in report["engine"]])
    if "live" in report:
        lv = report["live"]
        lat = lv["latency_trial_s"]
        page.heading("Live graph")
        page.text(f"{lv['hours']:g} h at {lv['time_scale']:g}x: {lv['predictions']} "
                  f"predictions, {lv['lost']} lost of {lv['expected_after_first']} grid steps "
                  f"after the first; {lv['late']} late (> {lv['late_after_s']:g} s of trial "
                  f"time); latency data -> record p50/p99/max {lat['p50']}/{lat['p99']}/"
                  f"{lat['max']} s of trial time.")
        page.table(["node", "last /diagnostics"],
                   [[node, ", ".join(f"{k} {v}" for k, v in kv.items())]
                    for node, kv in lv["diagnostics"].items()])
        for title, series in (("Resident memory (MB)", lv["rss_mb"]),
                              ("CPU (% of one core over the last 30 s)", lv["cpu_percent"])):
            if not series:
                continue
            page.text(title + ":")
            keys = list(dict.fromkeys(k for smp in series for k in smp))
            page.table(keys, [[smp.get(k, "") for k in keys]
                              for smp in series[:: max(1, len(series) // 12)]])
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
