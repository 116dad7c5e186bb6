#!/usr/bin/env python3
"""Cold start: time to the first output after a cold start, and the error by minute.

The whole chain offline, as the nodes run it: the simulated bow sensors (range + mount IMU at
10 Hz, 5 cm range noise) -> heave compensation with the lever arm and cold start
(``sensor/cold_start.py``) -> the engine with ``min_history_s`` (``engine/warm_start.py``;
default the node's 18 s; method adaptive, the default) and K_z as the node has it (the warm
start's std uses it), fed the
measured pitch -> predictions scored against the true pitch, per minute since the
start: relative rms error at 0/3/6/9 s and the share of errors inside 1 and 2 sigma.

    python benchmarks/cold_start.py [--quick | --seeds N] [--min-history-s S] [--docs] [--json]
"""

from __future__ import annotations

import json
import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.engine import StreamingPredictor  # noqa: E402
from ship_motion_predictor.physics.kernel import heave_kernel, pitch_kernel  # noqa: E402
from ship_motion_predictor.physics.transfer_function import forrestal  # noqa: E402
from ship_motion_predictor.physics.units import knots_to_m_s  # noqa: E402
from ship_motion_predictor.sensor.heave_compensation import HeaveCompensator  # noqa: E402
from ship_motion_predictor.sim.simulator import SeaTrial, TrialConfig  # noqa: E402

HORIZONS = (0.0, 3.0, 6.0, 9.0)
SEA_STATES = {"SS5": (3.25, 9.7), "SS6": (5.0, 12.4)}


def run(sea_state: str, seed: int, duration_s: float, min_history_s: float) -> dict:
    hs, tp = SEA_STATES[sea_state]
    cfg = TrialConfig(hs_m=hs, tp_s=tp, speed_m_s=knots_to_m_s(20), duration_s=duration_s,
                      noise_m=0.05, seed=seed)
    sea = SeaTrial(cfg)
    t = np.arange(int(duration_s * cfg.rate_hz)) / cfg.rate_hz
    d = sea.sample(t)
    comp = HeaveCompensator(sea.mount_height_m, mount_x_m=sea.mount_x_m)
    tf = forrestal()
    engine = StreamingPredictor(pitch_kernel(tf, cfg.speed_m_s, 0.0, sea.probe_x_m),
                                StreamingConfig(method="adaptive", min_history_s=min_history_s),
                                heave_kernel=heave_kernel(tf, cfg.speed_m_s, 0.0,
                                                          sea.probe_x_m))  # as the node
    first_wave = None
    preds = []
    for i in range(t.size):
        els = comp.add_imu(t[i], d["orientation"][i], d["mount_specific_force"][i], now=t[i])
        els += comp.add_range(t[i], d["range"][i], now=t[i])
        for e in els:
            if e.settled:
                first_wave = e.t if first_wave is None else first_wave
                preds += [p for p in engine.push(e.t, e.eta) if p.valid]
        engine.push_pitch(t[i], d["pitch"][i])
    idx = [int(round(h / 0.1)) for h in HORIZONS]
    rows = []
    for p in preds:
        for j, h in zip(idx, HORIZONS):
            k = int(round((p.stamp_s + h) * cfg.rate_hz))
            if k < t.size:
                rows.append((p.stamp_s + h, h, p.trajectory_rad[j] - d["pitch"][k],
                             p.trajectory_std_rad[j], d["pitch"][k]))
    return {"first_wave_s": first_wave, "first_prediction_s": preds[0].stamp_s if preds else None,
            "rows": np.array(rows)}


def by_minute(rows: np.ndarray, minutes: int) -> list[dict]:
    out = []
    for m in range(minutes):
        sel = (rows[:, 0] >= 60 * m) & (rows[:, 0] < 60 * (m + 1))
        entry = {"minute": m}
        for h in HORIZONS:
            r = rows[sel & (rows[:, 1] == h)]
            if len(r):
                entry[f"{h:g}"] = {"rel": float(np.sqrt(np.mean(r[:, 2] ** 2) /
                                                         np.mean(r[:, 4] ** 2))),
                                   "in1": float(np.mean(np.abs(r[:, 2]) <= r[:, 3])),
                                   "in2": float(np.mean(np.abs(r[:, 2]) <= 2 * r[:, 3]))}
        out.append(entry)
    return out


ABOUT = """The time from a cold start to the first prediction, and the error minute by minute after
it: the whole chain offline, as the nodes run it, on linear-simulation trials of the carrier
(SS5 and SS6, 20 kn head seas): the simulated bow sensors (range + mount IMU at 10 Hz, 5 cm
range noise), heave compensation with its cold start, the engine (method adaptive, the
node's ``min_history_s``) fed the measured pitch; its predictions scored against the true
pitch per minute since the start (relative rms error and the share of errors inside 1 and 2
sigma)."""


def main(argv=None) -> int:
    import argparse

    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    common.add_flags(ap, "2 seeds instead of 6")
    ap.add_argument("--seeds", type=int, default=None, help="seeds 1..N per sea state")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--min-history-s", type=float, default=18.0, help="the node's default")
    a = ap.parse_args(argv)
    page = common.Report(a, __file__, "Cold start", ABOUT, argv)
    seeds = range(1, 1 + (a.seeds or (2 if a.quick else 6)))
    report = {}
    for ss in SEA_STATES:
        runs = [run(ss, s, 300.0, a.min_history_s) for s in seeds]
        rows = np.vstack([r["rows"] for r in runs])
        report[ss] = {"first_wave_s": [r["first_wave_s"] for r in runs],
                      "first_prediction_s": [r["first_prediction_s"] for r in runs],
                      "by_minute": by_minute(rows, 5)}
    if a.json:
        print(json.dumps(report))
    for ss, r in report.items():
        page.heading(f"{ss}, 20 kn head seas, {len(seeds)} seeds")
        page.text(f"First /wave_height at {max(r['first_wave_s']):.1f} s, first prediction at "
                  f"{max(r['first_prediction_s']):.1f} s after the start (latest seed); "
                  f"min_history_s {a.min_history_s:g}.  Each cell: relative rms error / share "
                  f"inside 1 sigma / inside 2 sigma.")
        cells = [[f"{e['minute']}-{e['minute'] + 1}"]
                 + [f"{e[f'{h:g}']['rel']:.3f} / {e[f'{h:g}']['in1']:.2f} / "
                    f"{e[f'{h:g}']['in2']:.2f}" if f"{h:g}" in e else "-" for h in HORIZONS]
                 for e in r["by_minute"]]
        page.table(["minute"] + [f"T = {h:g} s" for h in HORIZONS], cells)
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
