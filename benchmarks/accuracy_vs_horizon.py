#!/usr/bin/env python3
"""Pitch (and heave) prediction accuracy against horizon: the engine's methods and references.

Per condition, one long trial (2 x 20 min by default) is simulated; every predictor is scored
on the same prediction instants, those in the second half (sigma_eps / sigma_theta, T = 0..12 s):

* ``kernel``  -- the streaming engine, Kaplan's truncated kernel (Eq. 39);
* ``hybrid``  -- the streaming engine, kernel + Kalman/AR wave forecast (online, adaptive);
* ``hybrid+nc`` -- the same with ``forecast_noncausal=True``: the non-causal part K(s < 0)
  that Eq. (35) drops is applied to the forecast too (an option, off by default);
* ``adaptive`` -- the streaming engine's default: the hybrid that also learns from the
  measured pitch, fed to it in stamp order;
* ``AR pitch`` -- motion only: Burg AR(32) on the pitch decimated to 2 Hz (16 s span), fitted
  once on the first half and iterated forward (what a user without a wave probe would pick);
* ``bound``   -- the linear-optimal bound: least-squares FIR from the past tau_e = 36 s of
  probe samples to theta(t + T), fitted per horizon on the first half, scored on the second.

Heave beside pitch: the same engines' K_z predictions (same window and forecast
state) against the simulated CG heave, with the heave bound and AR heave alike.

Scores: ``evaluation.score`` on the instants of the second half. Then each method's ratio to the
bound at T = 3, 6, 9 s in every condition, and the targets on the default 20-minute trial
(``evaluation.evaluate``, as ``ship-motion-predictor evaluate`` scores it): hybrid at 9 s <= kernel
at 6 s; hybrid <= kernel + 0.02 at every T.

    python benchmarks/accuracy_vs_horizon.py [--quick] [--docs] [--json] [--seed N]
"""

from __future__ import annotations

import os
import sys

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import evaluate, score  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402

HORIZONS = [float(h) for h in range(13)]
RATIO_AT = [3.0, 6.0, 9.0]
ENGINES = ("adaptive", "kernel", "hybrid", "hybrid+nc")
METHODS = ENGINES + ("AR pitch", "bound")
HEAVE_METHODS = ENGINES + ("AR heave", "bound")


def run_condition(c, duration, seed):
    """Relative rms errors per method: pitch, and heave (same keys, ``heave`` dict)."""
    trial, setup = common.simulate_condition(c, duration, seed)
    dt = 1.0 / trial.config.rate_hz
    t, pitch, heave = trial.t_s, trial["pitch"], trial["heave"]
    split = t.size // 2
    res, res_z = {}, {}
    for method in ENGINES:
        cfg = StreamingConfig(forecast_noncausal=method.endswith("+nc"))
        z = []
        stamps, traj, _, valid, _ = common.run_engine(
            trial, setup, method.split("+")[0], online_pitch=method == "adaptive", config=cfg,
            on_prediction=lambda p, z=z: z.append(p.heave_trajectory_m))
        for out, target, pred in ((res, pitch, traj), (res_z, heave, np.array(z))):
            out[method] = score(stamps, pred, valid, HORIZONS, t, target, cfg, float(t[0]),
                                instants_from_s=float(t[split]))["relative_rms_error"]
    res["AR pitch"] = common.ar_pitch_forecast(pitch, dt, HORIZONS, split=split)
    res["bound"] = common.fir_bound(trial["eta_probe"], pitch, dt, HORIZONS, split=split)
    res_z["AR heave"] = common.ar_pitch_forecast(heave, dt, HORIZONS, split=split)
    res_z["bound"] = common.fir_bound(trial["eta_probe"], heave, dt, HORIZONS, split=split)
    res["heave"] = res_z
    return res


ABOUT = """Relative rms error sigma_eps / sigma_theta of the pitch (and heave) prediction against
the horizon T = 0..12 s, on linear-simulation trials of the carrier (S175/carrier transfer
functions) around the default trial (SS6, 20 kn, head seas, long-crested, 5 cm probe noise),
one factor at a time.  Every predictor is scored (``evaluation.score``) on the same prediction
instants, those in the second half of each trial: the streaming engine's methods, a
motion-only AR predictor and the linear-optimal bound (least-squares FIR from 36 s of probe
samples), both fitted on the first half."""

RATIO_METHODS = ENGINES + ("AR pitch",)


def main(argv=None) -> int:
    args = common.parser(__doc__.split("\n")[1],
                         "10-min trials, the first 3 conditions").parse_args(argv)
    page = common.Report(args, __file__, "Accuracy against horizon", ABOUT, argv)
    duration = 600.0 if args.quick else 2400.0
    conditions = common.CONDITIONS[:3] if args.quick else common.CONDITIONS
    out = {"benchmark": "accuracy_vs_horizon", "duration_s": duration, "seed": args.seed,
           "horizons_s": HORIZONS, "conditions": []}
    page.text(f"{duration / 60:g}-min trials, seed {args.seed}, scored on the second half "
              f"(bound and AR fitted on the first half); columns: horizon T in s.")
    ratio_rows = []
    for c in conditions:
        res = run_condition(c, duration, args.seed)
        out["conditions"].append({"name": c["name"], "condition": c, "relative_rms_error": res})
        page.heading(f"{c['name']} ({common.describe(c)})")
        head = ["method"] + [f"{h:g}" for h in HORIZONS]
        page.table(head, [[m] + [common.fmt(x) for x in res[m]] for m in METHODS]
                   + [[f"heave: {m}"] + [common.fmt(x) for x in res["heave"][m]]
                      for m in HEAVE_METHODS])
        row = [c["name"]]
        for m in RATIO_METHODS:
            for T in RATIO_AT:
                i = HORIZONS.index(T)
                row.append(common.fmt(res[m][i] / res["bound"][i], ".2f"))
        row += [common.fmt(res["bound"][HORIZONS.index(T)]) for T in RATIO_AT]
        ratio_rows.append(row)
    page.heading("Ratio to the linear-optimal bound")
    page.text("1.00 = optimal; the goal for the hybrid is <= 1.25.")
    head = (["condition"] + [f"{m} {T:g} s" for m in RATIO_METHODS for T in RATIO_AT]
            + [f"bound {T:g} s" for T in RATIO_AT])
    page.table(head, ratio_rows)

    # the targets on the default trial, as `ship-motion-predictor evaluate` scores it
    d = common.CONDITIONS[0]
    dur = 600.0 if args.quick else 1200.0
    trial, setup = common.simulate_condition(d, dur, args.seed)
    kernel = setup.kernel()
    r = {m: evaluate(trial.t_s, trial["eta_probe"], trial.t_s, trial["pitch"], kernel,
                     StreamingConfig(method=m), horizons_s=HORIZONS,
                     online_pitch=False)["relative_rms_error"] for m in ("kernel", "hybrid")}
    ek, eh = np.array(r["kernel"]), np.array(r["hybrid"])
    t1 = bool(eh[9] <= ek[6])
    worst = float(np.max(eh - ek))
    t2 = bool(worst <= 0.02)
    page.heading("Targets on the default trial")
    page.text(f"{common.describe(d)}, {dur / 60:g} min, seed {args.seed}, scored by "
              f"``evaluation.evaluate`` (as ``ship-motion-predictor evaluate``).")
    page.table(["T (s)"] + [f"{h:g}" for h in HORIZONS],
               [["kernel"] + [common.fmt(x) for x in ek],
                ["hybrid"] + [common.fmt(x) for x in eh]])
    page.text(f"- hybrid at 9 s = {eh[9]:.3f} vs kernel at 6 s = {ek[6]:.3f}: "
              f"{'met' if t1 else 'NOT met'}\n"
              f"- max over T of (hybrid - kernel) = {worst:+.3f} (limit +0.02): "
              f"{'met' if t2 else 'NOT met'}")
    out["targets"] = {"kernel": r["kernel"], "hybrid": r["hybrid"],
                      "hybrid_9s_le_kernel_6s": t1, "max_hybrid_minus_kernel": worst,
                      "hybrid_within_0.02": t2}
    common.emit_json(args, out)
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
