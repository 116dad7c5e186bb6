#!/usr/bin/env python3
"""Measured heave in the predictor: the heave prediction corrected (method adaptive) and its
std learnt from the heave measured by the ship IMU, against the uncorrected, analytic one.

Trials (linear simulation of the built-in carrier, SS6, 20 kn, head seas, 5 cm probe noise,
an MRU 5 accelerometer on /ship/imu: white noise 6e-4 m/s^2/sqrt(Hz) and 0.01 m/s^2 bias per
axis, sim/mru.py): long-crested, cos^2s spreading s = 10 and s = 2; 30 min, seeds N and N+1
(--quick: 20 min, seed N).  Each runs through the engine as ``evaluate`` runs it (method
adaptive, the IMU's pitch fed online) twice: with the heave measured from the IMU's specific
force and orientation (sensor/ship_heave.py ImuHeave, the node's code: fed once settled,
266 s; adaptive corrects the heave from it) and without it (the uncorrected heave and its
analytic std).  Scored against the true CG heave
for prediction instants t + T >= 600 s, pooled over the seeds.  Printed per sea and horizon
(0, 3, 6, 9, 12 s):

1. heave relative rms error (rms(predicted - true) / rms(true)) without and with (goal with:
   at most half of without at 0-6 s at s = 2, never above without long-crested);
2. % of heave errors inside 1 and 2 sigma of the published std, without and with (goal with:
   62-74 % and 92-97 % at every horizon and sea);
3. the pitch results with and without measured heave: bit-identical (goal);
4. the sensor's stated error std against its actual error;
5. a wrong heave RAO (the ship's x 0.85 e^{0.2 i}, the model the built-in one), long-crested,
   60 min (--quick: 30 min), scored from 20 min (--quick: 15 min) at 3, 6, 9 s: adaptive with
   the measured heave, without it, and two least-squares limits fitted on the scored rows
   themselves: the FIR from 36 s of probe to the true heave, and that FIR with 12 s of the
   measured heave up to t - 0.1 s (goal: adaptive within 1.25 x the probe FIR limit);
6. the landing windows of the s = 2 trials at k = 2 (the calls of ``evaluate --windows``
   from 600 s on, against the true deck motion), with and without the measured heave: false
   go (goal with: < 1 %), false announcements and the share of quiet periods announced
   >= 5 s ahead.

    python benchmarks/heave.py [--quick] [--docs] [--json] [--seed N]
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import replace

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import run_stream  # noqa: E402
from ship_motion_predictor.app.ship_record import ShipRecord  # noqa: E402
from ship_motion_predictor.app.window_evaluation import (  # noqa: E402
    WindowCalls,
    actual_motion,
    window_result,
)
from ship_motion_predictor.deck.landing_window import WindowSettings  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.setup import make_engine  # noqa: E402
from ship_motion_predictor.physics.transfer_function import (  # noqa: E402
    TransferFunction,
    forrestal,
)
from ship_motion_predictor.sensor.ship_heave import settled_heave  # noqa: E402
from ship_motion_predictor.sim.mru import MRU5_BIAS_M_S2, MRU5_NOISE_DENSITY  # noqa: E402
from ship_motion_predictor.sim.simulator import simulate  # noqa: E402

HORIZONS_S = (0.0, 3.0, 6.0, 9.0, 12.0)
SCORE_FROM_S = 600.0
SEAS = (("long-crested", 0.0), ("s=10", 10.0), ("s=2", 2.0))
WINDOW_SEA = "s=2"  #: the landing windows are scored in this sea
GOAL_1SIGMA = (0.62, 0.74)
GOAL_2SIGMA = (0.92, 0.97)
GOAL_HALVED_S = (0.0, 3.0, 6.0)  #: at s = 2: error with <= half of without here
WRONG_GAIN = 0.85 * np.exp(0.2j)  #: the ship's heave RAO / the model's
WRONG_HORIZONS_S = (3.0, 6.0, 9.0)
GOAL_LIMIT_RATIO = 1.25


class ScaledHeave(TransferFunction):
    """A ship whose heave RAO is ``base``'s x ``gain`` (complex), pitch unchanged."""

    def __init__(self, base: TransferFunction, gain: complex):
        self.base, self.gain = base, complex(gain)
        self.name, self.length_m = f"{base.name} heave x gain", base.length_m
        self.omega_range = base.omega_range

    def response(self, omega, speed_m_s, heading_rad):
        heave, pitch = self.base.response(omega, speed_m_s, heading_rad)
        return self.gain * heave, pitch


def mru_trial(name: str, spreading: float, duration: float, seed: int, tf=None):
    """(trial, measured heave record) of a condition with an MRU 5 accelerometer."""
    c = common.condition(name, spreading=spreading)
    trial = simulate(replace(common.trial_config(c, duration, seed),
                             imu_accel_noise_density=MRU5_NOISE_DENSITY,
                             imu_accel_bias_m_s2=MRU5_BIAS_M_S2), tf=tf)
    heave = settled_heave(trial.t_s, trial["imu_orientation"], trial["imu_specific_force"])
    return trial, heave


def run(trial, ship: ShipRecord, horizons=HORIZONS_S, score_from_s=SCORE_FROM_S,
        tf=None, windows: bool = False) -> dict:
    """The engine over ``trial`` as ``evaluate`` runs it (``tf``: the model, default the
    trial's ship); per horizon the sums of the heave errors (e^2, truth^2, n, inside 1 and 2
    sigma) and the pitch trajectories and stds; ``windows``: also the k = 2 window calls
    from ``score_from_s`` on, scored against the true deck motion."""
    setup = common.trial_setup(trial, StreamingConfig(method="adaptive"))
    if tf is not None:
        setup = replace(setup, transfer_function=tf)
    engine = make_engine(setup.resolved())
    rows = []
    rec = WindowCalls(engine, {"k=2": WindowSettings()}) if windows else None
    t_start = float(trial.t_s[0])

    def keep(p):
        rows.append((p.heave_trajectory_m, p.heave_trajectory_std_m))
        if rec is not None and p.stamp_s - t_start >= score_from_s:
            rec(p)

    t0 = time.perf_counter()
    stamps, traj, stds, valid = run_stream(
        engine, trial.t_s, trial["eta_probe"], trial.t_s, trial["imu_pitch"],
        on_prediction=keep, ship=ship)
    wall = time.perf_counter() - t0
    z, z_std = (np.array(a) for a in zip(*rows))
    dt = setup.config.grid_dt_s
    sums = {}
    for h in horizons:
        j = int(round(h / dt))
        ok = (valid & np.isfinite(z[:, j]) & (stamps + h >= t_start + score_from_s)
              & (stamps + h <= trial.t_s[-1]))
        truth = np.interp(stamps[ok] + h, trial.t_s, trial["heave"])
        e = z[ok, j] - truth
        r = np.abs(e) / z_std[ok, j]
        sums[h] = [float(np.sum(e ** 2)), float(np.sum(truth ** 2)), int(ok.sum()),
                   int(np.sum(r <= 1.0)), int(np.sum(r <= 2.0))]
    out = {"sums": sums, "pitch": (traj, stds, valid), "wall_s": wall,
           "heave_scored": engine.counters["heave_scored"]}
    if rec is not None:
        actual = actual_motion(trial.t_s, trial["pitch"], trial.t_s, trial["heave"], dt,
                               t_start + score_from_s, pitch_rate=trial["pitch_rate"])
        out["windows"] = window_result(rec, actual, "truth", "truth")["predicted"]["k=2"]
    return out


def pooled(results, horizons=HORIZONS_S) -> dict:
    """Per horizon: (relative rms error, share inside 1 sigma, inside 2 sigma)."""
    out = {}
    for h in horizons:
        e2, y2, n, in1, in2 = (sum(r["sums"][h][i] for r in results) for i in range(5))
        out[h] = (math.sqrt(e2 / y2) if y2 > 0 else math.nan, in1 / n if n else math.nan,
                  in2 / n if n else math.nan)
    return out


def sensor_error(trial, heave) -> tuple[float, float]:
    """(stated, actual) rms error of the measured heave (m) over its settled samples."""
    t, z, var = heave
    actual = z - np.interp(t, trial.t_s, trial["heave"])
    return math.sqrt(float(np.mean(var))), math.sqrt(float(np.mean(actual ** 2)))


ABOUT = """The heave prediction corrected by method adaptive and its std, learnt online from
the heave the ship IMU measures (its specific force double-integrated, drift-free, once
settled), against the uncorrected heave and its analytic std (which assumes long-crested
seas).  Linear-simulation trials of the
built-in carrier, SS6, 20 kn, head seas, 5 cm probe noise, an MRU 5 accelerometer, method
adaptive; heave scored against the true CG heave from 600 s on."""


def in_goal(x: float, goal) -> bool:
    return goal[0] <= x <= goal[1]


def fir_limits(trial, heave, horizons, score_from_s: float, n_taps: int = 360,
               n_heave: int = 120) -> dict:
    """Relative rms error per horizon of the least-squares FIR from ``n_taps`` probe samples
    (and with ``n_heave`` measured heave samples up to k - 1) to the true heave z(k + h),
    fitted on the scored rows (targets from ``score_from_s`` on) themselves: limits."""
    t, eta, truth = trial.t_s, trial["eta_probe"], trial["heave"]
    measured = np.interp(t, heave[0], heave[1])  # settled long before the scored rows
    out = {"probe": [], "probe+heave": []}
    for h in horizons:
        i = int(round(h / (t[1] - t[0])))
        k = np.arange(max(n_taps, n_heave + 1), t.size - i)
        k = k[t[k + i] >= t[0] + score_from_s]
        X = sliding_window_view(eta, n_taps)[k - n_taps + 1]
        y = truth[k + i]
        for name, A in (("probe", X), ("probe+heave", np.concatenate(
                [X, sliding_window_view(measured, n_heave)[k - n_heave]], axis=1))):
            coef = np.linalg.lstsq(A, y, rcond=None)[0]
            out[name].append(math.sqrt(float(np.mean((A @ coef - y) ** 2) / np.mean(y ** 2))))
    return out


def wrong_rao(duration: float, score_from_s: float, seed: int) -> dict:
    """Item 5: adaptive without and with the measured heave, and the limits."""
    model = forrestal()
    trial, heave = mru_trial("wrong heave RAO", 0.0, duration, seed, ScaledHeave(model,
                                                                                  WRONG_GAIN))
    ship = ShipRecord(*(np.zeros(0),) * 4, *heave)
    runs = {name: pooled([run(trial, s, WRONG_HORIZONS_S, score_from_s, model)],
                         WRONG_HORIZONS_S)
            for name, s in (("without", ShipRecord()), ("with", ship))}
    return {"runs": runs, "limits": fir_limits(trial, heave, WRONG_HORIZONS_S, score_from_s)}


def main(argv=None) -> int:
    ap = common.parser(__doc__.split("\n")[1], "20-min trials, one seed")
    args = ap.parse_args(argv)
    page = common.Report(args, __file__, "Measured heave", ABOUT, argv)
    duration = 1200.0 if args.quick else 1800.0
    seeds = [args.seed] if args.quick else [args.seed, args.seed + 1]
    results, sensors, identical, wall = {}, {}, {}, []
    for name, spreading in SEAS:
        results[name] = {"without": [], "with": []}
        sensors[name], identical[name] = [], True
        for seed in seeds:
            trial, heave = mru_trial(name, spreading, duration, seed)
            sensors[name].append(sensor_error(trial, heave))
            ship = ShipRecord(*(np.zeros(0),) * 4, *heave)
            windows = name == WINDOW_SEA
            off, on = run(trial, ShipRecord(), windows=windows), run(trial, ship, windows=windows)
            identical[name] &= all(np.array_equal(a, b, equal_nan=a.dtype.kind == "f")
                                   for a, b in zip(off["pitch"], on["pitch"]))
            results[name]["without"].append(off)
            results[name]["with"].append(on)
            wall += [off["wall_s"], on["wall_s"]]
    page.text(f"{len(seeds)} seed(s) ({', '.join(map(str, seeds))}), {duration / 60:g}-min "
              f"trials, scored from {SCORE_FROM_S:g} s; engine wall time per trial "
              f"{np.mean(wall):.0f} s (mean).  The measured heave enters once the sensor has "
              f"settled (266 s after its start); its model-error term is used from "
              f"300 scores per horizon on.")
    page.heading("Heave error and calibration")
    page.text("Relative rms error of the heave predictions and % inside 1 and 2 sigma of the "
              "published heave std without the measured heave (uncorrected, analytic std) and "
              "with it (adaptive's heave correction and its std, the uncorrected prediction "
              "with the learnt model-error term where the correction falls back), pooled over "
              f"the seeds.  Goals with: error at most half of without at "
              f"{', '.join(f'{h:g}' for h in GOAL_HALVED_S)} s at s = 2 and never above "
              f"without long-crested; {100 * GOAL_1SIGMA[0]:.0f}-"
              f"{100 * GOAL_1SIGMA[1]:.0f} % inside 1 sigma, {100 * GOAL_2SIGMA[0]:.0f}-"
              f"{100 * GOAL_2SIGMA[1]:.0f} % inside 2 sigma.")
    rows, figures, met, better = [], {}, True, True
    for name, _ in SEAS:
        off, on = pooled(results[name]["without"]), pooled(results[name]["with"])
        figures[name] = {"without": off, "with": on}
        for h in HORIZONS_S:
            ok = in_goal(on[h][1], GOAL_1SIGMA) and in_goal(on[h][2], GOAL_2SIGMA)
            met &= ok
            if name == "s=2" and h in GOAL_HALVED_S:
                better &= on[h][0] <= 0.5 * off[h][0]
            if name == "long-crested":
                better &= on[h][0] <= off[h][0]
            rows.append([name, f"{h:g}", common.fmt(off[h][0]), common.fmt(on[h][0]),
                         common.fmt(100 * off[h][1], ".0f"), common.fmt(100 * off[h][2], ".0f"),
                         common.fmt(100 * on[h][1], ".0f"), common.fmt(100 * on[h][2], ".0f"),
                         "yes" if ok else "no"])
    page.table(["sea", "horizon (s)", "error without", "error with", "1 sigma % without",
                "2 sigma % without", "1 sigma % with", "2 sigma % with",
                "calibration goal met"], rows)
    page.text(f"Error goals met: {'yes' if better else 'no'}.  Calibration goal met at every "
              f"sea and horizon: {'yes' if met else 'no'}.  The correction's heave std is its "
              "rms error against the measured heave (60 s) less the sensor's stated error "
              "variance, at least half that rms.  Where the corrected heave error is below "
              "the sensor's own error (3.8 cm rms; 1-3 cm at 0-3 s, 3 cm at 6 s long-crested "
              "and s = 10) that difference is mostly the sensor's error: the floor makes the "
              "std wide at 0 s, and at 3-6 s the realised sensor error of a 30-min record, "
              "~15 % off the stated one, moves the std by as much as the prediction's own "
              "error.  Where the error is larger than the sensor's (s = 2, and from 9 s on) the "
              "std is calibrated.")
    page.heading("Pitch and the heave sensor")
    page.table(["sea", "pitch bit-identical with and without", "heave scores (with)",
                "sensor stated error (cm)", "sensor actual error (cm)"],
               [[name, "yes" if identical[name] else "no",
                 sum(r["heave_scored"] for r in results[name]["with"]),
                 common.fmt(100 * float(np.mean([s[0] for s in sensors[name]])), ".1f"),
                 common.fmt(100 * float(np.mean([s[1] for s in sensors[name]])), ".1f")]
                for name, _ in SEAS])
    page.text("The sensor's stated error is the accelerometer noise it measures (third "
              "differences of the vertical acceleration) through its filter; the actual "
              "error of a 20-30 min record, nearly all below 0.05 Hz, scatters about it by "
              "~15 %.  It is taken out of the squared errors the heave std learns from.")
    page.heading("Landing windows at s = 2")
    page.text(f"The k = 2 calls of ``evaluate --windows`` from {SCORE_FROM_S:g} s on, against "
              "the true deck motion (pitch, heave, ramp and touchdown z and vz), pooled over "
              "the seeds: without the measured heave (the uncorrected heave, its analytic std) "
              "and with it.  Goal with: false go < 1 %.")
    wins = {k: common.pooled_windows([r["windows"] for r in results[WINDOW_SEA][k]])
            for k in ("without", "with")}
    page.table(["heave", "go calls", "false go %", "announced", "false ann. %",
                "quiet periods", ">= 5 s ahead %"],
               [[k, w["go"], common.percent(w["false_go"]), w["ann"],
                 common.percent(w["false_ann"]), w["quiet"], common.percent(w["avail"])]
                for k, w in wins.items()])
    windows_met = wins["with"]["false_go"] < 0.01
    page.text(f"Goal met: {'yes' if windows_met else 'no'}.")
    wrong_s, wrong_from = (1800.0, 900.0) if args.quick else (3600.0, 1200.0)
    wrong = wrong_rao(wrong_s, wrong_from, args.seed)
    page.heading("A wrong heave RAO")
    page.text(f"The ship's heave RAO is the model's x {abs(WRONG_GAIN):.2f} at "
              f"{np.angle(WRONG_GAIN):+.2f} rad (pitch the same), long-crested, "
              f"{wrong_s / 60:g} min, seed {args.seed}, scored from {wrong_from / 60:g} min "
              "against the true heave.  Limits: least-squares FIR from 36 s of probe to the "
              "true heave, and with 12 s of the measured heave (up to t - 0.1 s) beside, "
              "fitted on the scored rows themselves.  Goal: adaptive with the measured heave "
              f"within {GOAL_LIMIT_RATIO:g} x the probe limit.")
    lim, wr = wrong["limits"], wrong["runs"]
    wrong_met = all(wr["with"][h][0] <= GOAL_LIMIT_RATIO * lim["probe"][i]
                    for i, h in enumerate(WRONG_HORIZONS_S))
    page.table(["horizon (s)", "without (uncorrected)", "adaptive with measured heave",
                "probe FIR limit", "ratio to it", "probe + heave FIR limit",
                "1 sigma % with", "2 sigma % with"],
               [[f"{h:g}", common.fmt(wr["without"][h][0]), common.fmt(wr["with"][h][0]),
                 common.fmt(lim["probe"][i]), common.fmt(wr["with"][h][0] / lim["probe"][i],
                                                         ".2f"),
                 common.fmt(lim["probe+heave"][i]), common.fmt(100 * wr["with"][h][1], ".0f"),
                 common.fmt(100 * wr["with"][h][2], ".0f")]
                for i, h in enumerate(WRONG_HORIZONS_S)])
    page.text(f"Goal met: {'yes' if wrong_met else 'no'}.")
    common.emit_json(args, {"benchmark": "heave", "seeds": seeds, "duration_s": duration,
                            "score_from_s": SCORE_FROM_S, "figures": figures,
                            "goal_met": met, "error_goal_met": better,
                            "pitch_identical": identical, "sensor_error_m": sensors,
                            "windows_s2": wins, "windows_goal_met": windows_met,
                            "wrong_rao": {"duration_s": wrong_s, "score_from_s": wrong_from,
                                          "limits": lim, "runs": wr, "goal_met": wrong_met}})
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
