#!/usr/bin/env python3
"""Kaplan's truncated kernel against the paper, and the simulate/evaluate time.

For the carrier at 20 and 30 kn in SS5 and SS6 (head seas, long-crested, 20-minute trials,
no probe noise -- the paper's model tests), each trial is simulated and written as a bag
(``ship-motion-predictor simulate``'s code path), then evaluated with
``evaluation.evaluate_bag`` (``ship-motion-predictor evaluate``'s code path, method kernel).
Printed: sigma_eps/sigma_theta at T = 0, 2, 4, 6, 8 s (and 5.5 s, "just under 6 s"), beside
Kaplan's 0.36-0.49 just under 6 s; then heave alike (K_z, Eqs. 29-32, the same truncation,
scored against the bag's /sim/heave; Kaplan gives no heave figures); then the seconds each
step of one 20-minute trial takes.

    python benchmarks/paper_table.py [--quick] [--docs] [--json]
"""

from __future__ import annotations

import os
import sys
import tempfile

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import evaluate_bag  # noqa: E402
from ship_motion_predictor.bags import trial_bags as bag_io  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.sim.simulator import simulate  # noqa: E402

HORIZONS = [0.0, 2.0, 4.0, 5.5, 6.0, 8.0]


ABOUT = """The truncated kernel of Kaplan (1969), Eq. 39 (tau_e = 36 s, 10 Hz), against the paper's
figures: the carrier at 20 and 30 kn in SS5 and SS6, head seas, long-crested, no probe noise
(the paper's model tests), each a linear-simulation trial written as a bag and evaluated with
``evaluation.evaluate_bag`` (the code path of ``ship-motion-predictor simulate`` and
``evaluate``, method kernel): the relative rms error sigma_eps / sigma_theta per horizon
beside Kaplan's 0.36-0.49 just under 6 s, heave alike (K_z, Eqs. 29-32; the paper gives no
heave figures), and the time each step of one trial takes."""


def main(argv=None) -> int:
    args = common.parser(__doc__.split("\n")[1],
                         "5-min trials instead of 20").parse_args(argv)
    page = common.Report(args, __file__, "Kaplan's kernel against the paper", ABOUT, argv)
    duration = 300.0 if args.quick else 1200.0
    rows, heave_rows, results, timing = [], [], [], None
    with tempfile.TemporaryDirectory() as tmp:
        for ss in (5, 6):
            for kn in (20.0, 30.0):
                c = common.condition(f"SS{ss} {kn:g} kn", sea_state=ss, speed_kn=kn,
                                     noise_m=0.0)
                cfg = common.trial_config(c, duration, args.seed)
                bag = os.path.join(tmp, f"ss{ss}_{int(kn)}.mcap")
                with common.Timer() as t_sim:
                    trial = simulate(cfg)
                with common.Timer() as t_write:
                    bag_io.write_trial(bag, trial)
                setup = common.trial_setup(trial, StreamingConfig(method="kernel"))
                with common.Timer() as t_eval:
                    r = evaluate_bag(bag, setup, horizons_s=HORIZONS)
                if timing is None:
                    timing = {"trial": c["name"], "duration_s": duration,
                              "simulate_s": t_sim.s, "write_bag_s": t_write.s,
                              "evaluate_s": t_eval.s,
                              "realtime_factor": duration / t_eval.s}
                e = r["relative_rms_error"]
                rows.append([f"SS{ss}", f"{kn:g}"] + [common.fmt(x) for x in e]
                            + ["0.36-0.49"])
                ez = r["heave_relative_rms_error"]
                heave_rows.append([f"SS{ss}", f"{kn:g}"] + [common.fmt(x) for x in ez]
                                  + [common.fmt(r["heave_rms_m"][0], ".2f")])
                results.append({"sea_state": ss, "speed_kn": kn, "horizons_s": HORIZONS,
                                "relative_rms_error": e, "correlation": r["correlation"],
                                "samples": r["samples"], "heave_relative_rms_error": ez,
                                "heave_correlation": r["heave_correlation"],
                                "heave_rms_m": r["heave_rms_m"][0]})
    page.text(f"Kernel relative rms error sigma_eps/sigma_theta (truncated kernel, Eq. 39, "
              f"tau_e 36 s, 10 Hz), head seas, long-crested, {duration / 60:g}-min trials, "
              f"seed {args.seed}.")
    head = ["sea", "V (kn)"] + [f"T={h:g} s" for h in HORIZONS] + ["Kaplan, just under 6 s"]
    page.table(head, rows)
    page.heading("Heave")
    page.text("sigma_eps/sigma_z on the same trials (K_z truncated alike).")
    page.table(["sea", "V (kn)"] + [f"T={h:g} s" for h in HORIZONS] + ["heave rms (m)"],
               heave_rows)
    page.heading("Time")
    page.text(f"One {duration / 60:g}-min trial ({timing['trial']}): simulate "
              f"{timing['simulate_s']:.2f} s, write bag {timing['write_bag_s']:.2f} s, evaluate "
              f"(read bag + streaming engine + score) {timing['evaluate_s']:.2f} s "
              f"= {timing['realtime_factor']:.0f}x real time (target: evaluate < 5 s).  "
              f"Wall time on the machine above, under the load shown.")
    common.emit_json(args, {"benchmark": "paper_table", "results": results, "timing": timing})
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
