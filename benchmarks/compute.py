#!/usr/bin/env python3
"""Issue 3 section 3.4: compute cost of the streaming engine and of the offline evaluation.

* Streaming step: wall time of one ``StreamingPredictor.push`` per 10 Hz sample (one grid step:
  ring buffer, hygiene, 121 x 360 mat-vec for the 36 s kernel over T = 0..12 s, and for
  ``hybrid`` the Kalman update of the AR(32) wave model, its forecast term and the periodic
  refits), after a warm-up; median and p99 (us) and the share of steps above 200 us.  Also
  with the measured pitch fed (``push_pitch`` per sample, online residuals), as in the node.
* Offline evaluation: ``evaluation.evaluate`` of a 20-minute trial (streaming path, online
  pitch on, 13 horizons), as a multiple of real time.

Targets: < 200 us median per step; >= 200x real time.  The machine is shared (2 cores), so
figures vary from run to run by tens of per cent.

    python benchmarks/compute.py [--quick] [--json]
"""

from __future__ import annotations

import os
import sys
import time

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.evaluation import evaluate  # noqa: E402
from ship_motion_predictor.streaming import StreamingConfig, StreamingPredictor  # noqa: E402


def step_times(kernel, t, eta, pitch, method, with_pitch, warm=600):
    eng = StreamingPredictor(kernel, StreamingConfig(method=method))
    for i in range(warm):
        eng.push(t[i], eta[i])
        if with_pitch:
            eng.push_pitch(t[i], pitch[i])
    dts = np.empty(t.size - warm)
    clock = time.perf_counter
    for j, i in enumerate(range(warm, t.size)):
        t0 = clock()
        eng.push(t[i], eta[i])
        if with_pitch:
            eng.push_pitch(t[i], pitch[i])
        dts[j] = clock() - t0
    return dts * 1e6, eng


def main(argv=None):
    args = common.parser(__doc__.split("\n")[1]).parse_args(argv)
    dur = 300.0 if args.quick else 1200.0
    trial, kernel = common.simulate_condition(common.CONDITIONS[0], dur, args.seed)
    t, eta, pitch = trial.t_s, trial["eta_probe"], trial["pitch"]
    rows, res = [], {"benchmark": "compute", "steps": {}}
    for method in ("kernel", "hybrid"):
        for with_pitch in (False, True):
            us, eng = step_times(kernel, t, eta, pitch, method, with_pitch)
            key = f"{method}{' + pitch' if with_pitch else ''}"
            med, p99 = float(np.median(us)), float(np.percentile(us, 99))
            over = float(np.mean(us > 200.0))
            res["steps"][key] = {"median_us": med, "p99_us": p99, "max_us": float(us.max()),
                                 "share_over_200us": over, "steps": int(us.size),
                                 "wave_model_refits": eng.forecaster.refits}
            rows.append([key, f"{med:.0f}", f"{p99:.0f}", f"{us.max():.0f}",
                         f"{100 * over:.1f}", us.size])
    print(f"Streaming step per 10 Hz sample (36 s kernel, T = 0..12 s, {dur / 60:g}-min "
          f"default trial after a 60 s warm-up)\n")
    print(common.md_table(["method", "median (us)", "p99 (us)", "max (us)", "> 200 us (%)",
                           "steps"], rows))
    rows = []
    res["offline"] = {}
    for method in ("kernel", "hybrid"):
        with common.Timer() as tm:
            evaluate(t, eta, t, pitch, kernel, StreamingConfig(method=method))
        res["offline"][method] = {"seconds": tm.s, "realtime_factor": dur / tm.s}
        rows.append([method, f"{tm.s:.2f}", f"{dur / tm.s:.0f}x"])
    print(f"\nOffline evaluation of a {dur / 60:g}-min trial (evaluation.evaluate, streaming "
          f"engine, online pitch, 13 horizons)\n")
    print(common.md_table(["method", "seconds", "real-time factor"], rows))
    common.emit_json(args, res)


if __name__ == "__main__":
    main()
