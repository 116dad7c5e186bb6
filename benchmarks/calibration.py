#!/usr/bin/env python3
"""Uncertainty calibration of the streaming engine's standard deviation.

Per condition and method, the share of prediction errors inside +-1 sigma and +-2 sigma at
T = 1, 3, 6, 9, 12 s (target 68 % and 95 %, within +-10 points), over a 20-minute trial scored
by ``evaluation.score`` as ``evaluate`` scores (the first tau_e + T seconds skipped).  Two
columns of std:

* ``analytic`` -- the engine's variance model alone (no pitch given to the engine);
* ``online``   -- the engine also fed the measured pitch in time order (``push_pitch``, as the
  predictor node gets /ship/imu): its residual variance per horizon adds the model-error term.

Methods: ``adaptive`` (the default), ``kernel`` and ``hybrid``.

    python benchmarks/calibration.py [--quick] [--docs] [--json] [--seed N]
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import score  # noqa: E402

HORIZONS = [1.0, 3.0, 6.0, 9.0, 12.0]


def pct(x):
    return f"{100 * x:.0f}"


ABOUT = """Whether the streaming engine's standard deviation is calibrated: the share of prediction
errors inside +-1 and +-2 sigma (a calibrated Gaussian std: 68 % and 95 %) at T = 1..12 s, on
linear-simulation trials of the carrier (S175/carrier transfer functions) around the default
trial, one factor at a time, scored by ``evaluation.score``.  The ``analytic`` std is the
engine's variance model alone; the ``online`` std is the engine also fed the measured pitch in
time order, as the predictor node is, which adds the measured model-error term."""


def main(argv=None) -> int:
    args = common.parser(__doc__.split("\n")[1],
                         "10-min trials, 2 conditions").parse_args(argv)
    page = common.Report(args, __file__, "Calibration of the standard deviation", ABOUT, argv)
    duration = 600.0 if args.quick else 1200.0
    conditions = ([common.CONDITIONS[0], common.CONDITIONS[4]] if args.quick
                  else common.CONDITIONS)
    out = {"benchmark": "calibration", "duration_s": duration, "seed": args.seed,
           "horizons_s": HORIZONS, "results": []}
    rows = []
    worst = {"analytic": 0.0, "online": 0.0}
    for c in conditions:
        trial, setup = common.simulate_condition(c, duration, args.seed)
        t, pitch = trial.t_s, trial["pitch"]
        for method in ("adaptive", "kernel", "hybrid"):
            cover = {}
            for mode in ("analytic", "online"):
                stamps, traj, stds, valid, _ = common.run_engine(
                    trial, setup, method, online_pitch=(mode == "online"))
                r = score(stamps, traj, valid, HORIZONS, t, pitch, setup.config, float(t[0]),
                          stds)
                c1, c2 = r["coverage_1sigma"], r["coverage_2sigma"]
                cover[mode] = (c1, c2)
                dev = max(np.max(np.abs(np.array(c1) - 0.68)),
                          np.max(np.abs(np.array(c2) - 0.95)))
                worst[mode] = max(worst[mode], float(dev))
            for mode in ("analytic", "online"):
                c1, c2 = cover[mode]
                rows.append([c["name"], method, mode,
                             " / ".join(pct(x) for x in c1), " / ".join(pct(x) for x in c2)])
            out["results"].append({"condition": c, "method": method,
                                   "coverage_1sigma": {m: cover[m][0] for m in cover},
                                   "coverage_2sigma": {m: cover[m][1] for m in cover}})
    hs = "/".join(f"{h:g}" for h in HORIZONS)
    page.text(f"Share (%) of errors inside +-1 sigma and +-2 sigma at T = {hs} s "
              f"(target 68 / 95, +-10 points); {duration / 60:g}-min trials, seed {args.seed}.")
    page.table(["condition", "method", "std", f"in 1 sigma (T={hs} s)",
                f"in 2 sigma (T={hs} s)"], rows)
    page.text(f"Worst deviation from 68/95 over all conditions, methods and T: analytic "
              f"{100 * worst['analytic']:.0f} points, online {100 * worst['online']:.0f} points.")
    out["worst_deviation"] = worst
    common.emit_json(args, out)
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
