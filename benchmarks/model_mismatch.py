#!/usr/bin/env python3
"""Model mismatch: the ``adaptive`` prediction when the ship is not the predictor's model.

Truth against model, each at SS5 and SS6, 20 kn, head seas, 5 cm probe noise, the realistic IMU
(0.02 deg rms noise + 0.02 deg slow bias, the simulator's defaults), 40-min trials (``--quick``:
SS6, cases a, b, e, 16 min); learn on the first half, score on the second against the TRUE
pitch (relative rms error sigma_eps / sigma_theta):

  (a) matched; (b) pitch RAO amplitude x 0.85, phase + 0.25 rad; (c) natural frequency 8 % off
  (truth H(w / 1.08): the frequency axis stretched); (d) truth the S175 ShipX RAOs
  (data/s175_shipx.mat), model the closed form from the S175 particulars (``--ship box``);
  (e) short-crested s = 2 (matched RAO).

Columns: ``kernel``, ``hybrid``, ``adaptive`` (the streaming engine with that method, model
RAO, fed as in replay: the probe record and the measured pitch in stamp order),
``hybrid true`` (the engine with the truth's RAO), ``AR pitch`` (Burg AR on the
measured pitch alone, fitted on the first half), ``FIR limit`` (least squares, 36 s of probe,
fitted on the scored half: a limit) and ``FIR+pitch limit`` (also 12 s of measured pitch up to
k - 1: the limit of a fused predictor).  Then the error against minutes since the start, the
coverage of the adaptive std (against the measured and the true pitch), the engine's CPU per
grid step, and the goals.  Every figure is scored with ``evaluation.score``.

    python benchmarks/model_mismatch.py [--quick] [--docs] [--json] [--seed N] [--plot FILE.png]
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import asdict

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import score  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.engine import StreamingPredictor  # noqa: E402
from ship_motion_predictor.engine.wave_forecast import build_state_space, burg  # noqa: E402
from ship_motion_predictor.physics.kernel import pitch_kernel  # noqa: E402
from ship_motion_predictor.physics.mss_rao import convert_mss  # noqa: E402
from ship_motion_predictor.physics.transfer_function import (  # noqa: E402
    TransferFunction,
    closed_form_ship,
    forrestal,
)
from ship_motion_predictor.physics.wave_spectrum import SEA_STATES  # noqa: E402
from ship_motion_predictor.sim.simulator import TrialConfig, simulate  # noqa: E402

HORIZONS = [0.0, 1.0, 3.0, 6.0, 9.0, 12.0]
DATA = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "data")
COLUMNS = ("kernel", "hybrid", "adaptive", "hybrid true", "AR pitch", "FIR limit",
           "FIR+pitch limit")


class ModifiedPitch(TransferFunction):
    """A transfer function with its pitch x ``gain`` and its frequency axis stretched:
    H_theta(w) = gain H_base(w / stretch) (heave unchanged)."""

    def __init__(self, base: TransferFunction, gain: complex = 1.0, stretch: float = 1.0):
        self.base, self.gain, self.stretch = base, complex(gain), float(stretch)
        self.name, self.length_m = f"{base.name} modified", base.length_m
        self.omega_range = base.omega_range

    def response(self, omega, speed_m_s, heading_rad):
        heave = self.base.response(omega, speed_m_s, heading_rad)[0]
        pitch = self.base.response(np.asarray(omega, float) / self.stretch, speed_m_s,
                                   heading_rad)[1]
        return heave, self.gain * pitch


def s175_shipx():
    return convert_mss(os.path.join(DATA, "s175_shipx.mat"))


CASES = {
    "a": ("matched", lambda: (forrestal(), forrestal()), 0.0),
    "b": ("RAO x0.85, +0.25 rad", lambda: (ModifiedPitch(forrestal(), 0.85 * np.exp(0.25j)),
                                            forrestal()), 0.0),
    "c": ("natural freq. +8 %", lambda: (ModifiedPitch(forrestal(), stretch=1.08),
                                         forrestal()), 0.0),
    "d": ("S175 ShipX vs box", lambda: (s175_shipx(), closed_form_ship(175.0, 25.4, 9.5,
                                                                       0.569)), 0.0),
    "e": ("short-crested s=2", lambda: (forrestal(), forrestal()), 2.0),
}


class TimedRunner:
    """Runs the engine's background jobs at once, timing them (thread CPU time) apart from
    the data path."""

    def __init__(self):
        self.seconds = []

    def submit(self, fn, *args):
        t0 = time.thread_time()
        out = _Result(fn(*args))
        self.seconds.append(time.thread_time() - t0)
        return out

    def release(self):
        pass


class _Result:
    def __init__(self, value):
        self.value = value

    def done(self):
        return True

    def result(self):
        return self.value


def run_engines(trial, model_kernel, true_kernel):
    """kernel, hybrid, adaptive (model RAO) and hybrid-with-the-true-RAO over the trial, each
    the streaming engine fed as in replay (wave sample k, then the measured pitch up to k)."""
    eta, imu, t = trial["eta_probe"], trial["imu_pitch"], trial.t_s
    n = eta.size
    out = {}
    for name, kern, method in (("kernel", model_kernel, "kernel"),
                               ("hybrid", model_kernel, "hybrid"),
                               ("adaptive", model_kernel, "adaptive"),
                               ("hybrid true", true_kernel, "hybrid")):
        runner = TimedRunner()
        eng = StreamingPredictor(kern, StreamingConfig(method=method), runner)
        traj = np.full((n, eng.n_h), np.nan)
        std = np.full((n, eng.n_h), np.nan)
        cpu = np.full(n, np.nan)
        for k in range(n):
            jobs = len(runner.seconds)
            c0 = time.thread_time()
            preds = eng.push(t[k], eta[k])
            if len(runner.seconds) == jobs:  # a step that ran a background job inline: not
                cpu[k] = time.thread_time() - c0  # the data path (the node runs them apart)
            for p in preds:
                if p.valid:
                    traj[k], std[k] = p.trajectory_rad, p.trajectory_std_rad
            eng.push_pitch(t[k], imu[k])
        out[name] = (traj, std)
        valid = np.isfinite(traj[:, 0])
        out[f"{name} cpu_us"] = cpu[valid & np.isfinite(cpu)] * 1e6
        if method == "adaptive":
            out["adaptive_status"] = asdict(eng.status().adaptive)
            out["job_us"] = np.array(runner.seconds) * 1e6
    return out


def scored(run, target, t, rows, horizons=HORIZONS) -> dict:
    """``evaluation.score`` of one engine's (trajectories, stds) against ``target`` over the
    prediction instants t[rows] (whatever their distance from the start)."""
    traj, std = run
    valid = np.zeros(t.size, bool)
    valid[rows] = True
    return score(t, traj, valid, horizons, t, target, StreamingConfig(), -math.inf, std)


def coverage(r: dict) -> list[tuple[float, float]]:
    return list(zip(r["coverage_1sigma"], r["coverage_2sigma"]))


def ar_pitch(measured, truth, split: int, hs, order: int = 32, d: int = 5):
    """Burg AR(order) on the measured pitch decimated by d (fitted on the first half)."""
    a, q = burg(measured[:split][::-1][::d][::-1], order)
    ss = build_state_space(a, q, 0.0, d, max(hs) + 1, max(hs) + 1)
    k = np.arange(split, truth.size)
    X = measured[k[:, None] - 1 - d * np.arange(order)[None, :]]  # pitch up to k - 1
    gains = {h: ss.gain[h] for h in hs}  # lead h + 1 from instant k - 1
    out = []
    for h in hs:
        sel = k + h < truth.size
        e = X[sel] @ gains[h] - truth[k[sel] + h]
        out.append(float(np.sqrt(np.mean(e**2) / np.mean(truth[k[sel] + h] ** 2))))
    return out


def fir_limit(eta, measured, truth, split: int, hs, n_taps: int, n_pitch: int = 0):
    """LS FIR from n_taps of probe (+ n_pitch of measured pitch up to k - 1) to theta(k + h),
    fitted on the scored rows themselves (a limit)."""
    out = []
    for h in hs:
        k = np.arange(max(split, n_taps, n_pitch + 1), truth.size - h)
        X = sliding_window_view(eta, n_taps)[k - n_taps + 1]
        if n_pitch:
            X = np.concatenate([X, sliding_window_view(measured, n_pitch)[k - n_pitch]], 1)
        y = truth[k + h]
        coef = np.linalg.lstsq(X, y, rcond=None)[0]
        out.append(float(np.sqrt(np.mean((X @ coef - y) ** 2) / np.mean(y**2))))
    return out


def run_case(key: str, sea_state: int, duration: float, seed: int) -> dict:
    label, make, spreading = CASES[key]
    truth_tf, model_tf = make()
    hs, tp = SEA_STATES[sea_state]
    cfg = TrialConfig(hs_m=hs, tp_s=tp, spreading_s=spreading, noise_m=0.05,
                      duration_s=duration, seed=seed)
    trial = simulate(cfg, tf=truth_tf)
    x1 = model_tf.default_probe_x_m()
    K = pitch_kernel(model_tf, cfg.speed_m_s, cfg.heading_rad, x1)
    Kt = pitch_kernel(truth_tf, cfg.speed_m_s, cfg.heading_rad, x1)
    runs = run_engines(trial, K, Kt)
    truth, imu, eta = trial["pitch"], trial["imu_pitch"], trial["eta_probe"]
    n = truth.size
    split = n // 2
    rows = np.arange(split, n)
    idx = [int(round(h * cfg.rate_hz)) for h in HORIZONS]
    n_taps = int(round(36.0 * cfg.rate_hz))
    t = trial.t_s
    res = {m: scored(runs[m], truth, t, rows)["relative_rms_error"]
           for m in ("kernel", "hybrid", "adaptive", "hybrid true")}
    res["AR pitch"] = ar_pitch(imu, truth, split, idx)
    res["FIR limit"] = fir_limit(eta, imu, truth, split, idx, n_taps)
    res["FIR+pitch limit"] = fir_limit(eta, imu, truth, split, idx, n_taps,
                                       int(round(12.0 * cfg.rate_hz)))
    cov = {m: {"measured": coverage(scored(runs[m], imu, t, rows)),
               "true": coverage(scored(runs[m], truth, t, rows))}
           for m in ("hybrid", "adaptive")}
    block = int(round(120.0 * cfg.rate_hz))  # error against minutes since the start, 2-min
    starts = range(0, n - block + 1, block)
    per_block = {m: [scored(runs[m], truth, t, np.arange(b, min(b + block, n)), [3.0, 6.0])
                     for b in starts] for m in ("hybrid", "adaptive", "hybrid true")}
    minutes = {m: {f"{h:g}": [r["relative_rms_error"][j] for r in per_block[m]]
                   for j, h in enumerate((3.0, 6.0))} for m in per_block}
    w5 = np.arange(int(300 * cfg.rate_hz), int(600 * cfg.rate_hz))  # minutes 5-10
    cold = {m: scored(runs[m], truth, t, w5, [6.0])["relative_rms_error"][0]
            for m in ("adaptive", "hybrid true")}
    ad_cpu, hy_cpu = runs["adaptive cpu_us"], runs["hybrid cpu_us"]
    return {"case": key, "label": label, "sea_state": sea_state, "errors": res,
            "coverage": cov, "minutes": minutes, "cold_start_6s": cold,
            "status": runs["adaptive_status"],
            "cost_us": {"adaptive_median": float(np.median(ad_cpu)),
                        "adaptive_p99": float(np.percentile(ad_cpu, 99)),
                        "hybrid_median": float(np.median(hy_cpu)),
                        "hybrid_p99": float(np.percentile(hy_cpu, 99)),
                        "job_median": float(np.median(runs["job_us"]))}}


def goals(r: dict) -> list[tuple[str, bool]]:
    """The issue's goals that apply to one case."""
    e, i = r["errors"], HORIZONS.index
    out = []
    if r["case"] in "bcd":
        for T in (3.0, 6.0, 9.0):
            out.append((f"adaptive <= 1.25 x FIR limit at {T:g} s",
                        e["adaptive"][i(T)] <= 1.25 * e["FIR limit"][i(T)]))
    if r["case"] == "a":
        worst = max(a - h for a, h in zip(e["adaptive"], e["hybrid"]))
        out.append((f"never worse than hybrid by > 0.005 (worst {worst:+.3f})", worst <= 0.005))
        for T in (0.0, 1.0, 3.0):
            out.append((f"adaptive <= 1.1 x FIR+pitch limit at {T:g} s",
                        e["adaptive"][i(T)] <= 1.1 * e["FIR+pitch limit"][i(T)]))
    if r["case"] == "e":
        ok = all(a <= min(h, p) for a, h, p in zip(e["adaptive"], e["hybrid"], e["AR pitch"]))
        out.append(("adaptive <= min(hybrid, AR pitch) at every horizon", ok))
    c = r["cold_start_6s"]
    out.append((f"minutes 5-10: adaptive {c['adaptive']:.3f} <= 1.5 x hybrid true "
                f"{c['hybrid true']:.3f} at 6 s", c["adaptive"] <= 1.5 * c["hybrid true"]))
    cov = r["coverage"]["adaptive"]["measured"]
    ok = all(abs(c1 - 0.683) <= 0.10 and abs(c2 - 0.954) <= 0.10 for c1, c2 in cov)
    out.append(("std calibrated against the measured pitch (68/95 % +- 10 points)", ok))
    return out


def plot(results, path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, axes = plt.subplots(len(results), 1, figsize=(8, 2.2 * len(results)), sharex=True,
                             squeeze=False)
    for ax, r in zip(axes[:, 0], results):
        for m, style in (("hybrid", "-"), ("adaptive", "-"), ("hybrid true", ":")):
            y = r["minutes"][m]["6"]
            ax.plot(2.0 * np.arange(len(y)) + 1.0, y, style, label=m)
        ax.set_title(f"({r['case']}) {r['label']}, SS{r['sea_state']}: error at T = 6 s",
                     fontsize=9)
        ax.set_ylabel("sigma_eps/sigma_theta")
    axes[0, 0].legend(fontsize=8)
    axes[-1, 0].set_xlabel("minutes since the start (2-min blocks)")
    fig.tight_layout()
    fig.savefig(path, dpi=100)


ABOUT = """The streaming engine (kernel, hybrid, adaptive) when the simulated ship is not the
predictor's model: a pitch RAO off in gain and phase, a natural frequency 8 % off, the S175
ShipX RAOs against a closed-form model, short-crested seas; 20 kn head seas, 5 cm probe noise,
a realistic IMU.  Each engine learns on the first half of a linear-simulation trial and is
scored (relative rms error sigma_eps / sigma_theta, ``evaluation.score``) on the second half
against the true pitch, beside a motion-only AR predictor and least-squares FIR limits fitted
on the scored half itself."""


def main(argv=None) -> int:
    ap = common.parser(__doc__.split("\n")[0], "SS6 only, cases a, b, e, 16-min trials")
    ap.add_argument("--plot", metavar="FILE.png", help="error against minutes, T = 6 s")
    ap.add_argument("--cases", default=None, help="subset of abcde")
    args = ap.parse_args(argv)
    out = common.Report(args, __file__, "Model mismatch", ABOUT, argv)
    duration = 960.0 if args.quick else 2400.0
    cases = args.cases or ("abe" if args.quick else "abcde")
    seas = (6,) if args.quick else (5, 6)
    out.note(f"Cases {', '.join(cases)}; SS{' and SS'.join(str(s) for s in seas)}.")
    out.text(f"{duration / 60:g}-min trials, seed {args.seed}, learn on the first half, "
             f"relative rms error against the true pitch on the second half.  The CPU figures "
             f"per grid step are thread CPU time on a shared machine (see the load above).")
    results, all_goals = [], []
    for key in cases:
        for ss in seas:
            r = run_case(key, ss, duration, args.seed)
            results.append(r)
            e = r["errors"]
            out.heading(f"({key}) {r['label']}, SS{ss}")
            out.table(["method"] + [f"{h:g} s" for h in HORIZONS],
                      [[m] + [common.fmt(x) for x in e[m]] for m in COLUMNS])
            cov = r["coverage"]["adaptive"]
            out.table(["adaptive std coverage 1/2 sigma"] + [f"{h:g} s" for h in HORIZONS],
                      [[who] + [f"{a:.2f}/{b:.2f}" for a, b in cov[who]]
                       for who in ("measured", "true")])
            m6 = r["minutes"]
            out.table(["error at 6 s by 2-min block"] + [f"{2 * j}-{2 * j + 2} min" for j in
                                                         range(len(m6["hybrid"]["6"]))],
                      [[m] + [common.fmt(x, ".2f") for x in m6[m]["6"]]
                       for m in ("hybrid", "adaptive", "hybrid true")])
            c = r["cost_us"]
            st = r["status"]
            out.text(f"Engine push per grid step (CPU, background jobs apart): adaptive median "
                     f"{c['adaptive_median']:.0f} us, p99 {c['adaptive_p99']:.0f} us; hybrid "
                     f"{c['hybrid_median']:.0f} / {c['hybrid_p99']:.0f} us; background job "
                     f"(adaptive engine) CPU median {c['job_median']:.0f} us; "
                     f"state {st['state']}, skill vs prior at "
                     f"6 s {st['skill_vs_prior']:.2f}, effective samples "
                     f"{st['effective_samples']:.0f}.")
            lines = []
            for text, ok in goals(r):
                all_goals.append((f"({key}) SS{ss}: {text}", ok))
                lines.append(f"- {text}: {'met' if ok else 'NOT met'}")
            out.text("\n".join(lines))
    met = sum(ok for _, ok in all_goals)
    out.text(f"Goals met: {met} of {len(all_goals)}.")
    if args.plot:
        plot(results, args.plot)
        print(f"plot: {args.plot}")
    common.emit_json(args, {"benchmark": "model_mismatch", "duration_s": duration,
                            "seed": args.seed, "horizons_s": HORIZONS, "results": results,
                            "goals": [{"goal": g, "met": ok} for g, ok in all_goals]})
    out.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
