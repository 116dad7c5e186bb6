#!/usr/bin/env python3
"""Look-ahead: method ``radar`` (wave radar + probe) beside the probe-only ``adaptive``.

    python benchmarks/lookahead.py [--quick] [--docs] [--json] [--cases a,b] [--seeds 1,2,3]

Seeded simulated trials: the built-in carrier, SS6, 20 kn, head seas unless stated, 5 cm probe
noise, the radar at its defaults (``sim.wave_radar.RadarConfig``), 20 min (8 with
``--quick``), scored after the first 5 min against the true motion; the engine gets the ship
IMU's pitch online (noise and bias), the heave it measures (an MRU 5 accelerometer's
specific force, double-integrated, once settled) and the scans as a bag would deliver them
(at the end of each sweep).  Per case and method: the relative rms pitch error at 0-60 s
(mean over the seeds), the share inside 1 and 2 stated sigma, the estimated radar gain, and
the wall time of the whole run (the engine in this process, synchronous background jobs).
The case "s=10 true heave" (radar only) measures the heave as it is (a perfect motion
reference unit): the reference that shows what the MRU 5's own error costs the heave std.

Landing windows (``--windows``; long-crested and s = 10): the calls of ``evaluate --windows``
at k = 2 and by the probability rule, scored against the true deck motion (pitch, heave, ramp
and touchdown z and vz): false go, false announcements, the share of quiet periods announced
>= 5 s ahead, the perfect-forecast reference (the same calls with the true motion as the
forecast, k = 2), and the reliability of the stated window probabilities (deciles: stated
-> observed, Brier skill score against the observed frequency).
"""

from __future__ import annotations

import math
import multiprocessing
import os
import sys
import time

# One BLAS thread, as the node and the CLI run the engine (before numpy is imported).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402
from landing_windows import perfect_calls  # noqa: E402

from ship_motion_predictor.app.evaluation import score  # noqa: E402
from ship_motion_predictor.app.window_evaluation import (  # noqa: E402
    WindowCalls,
    actual_motion,
    score_calls,
    window_result,
)
from ship_motion_predictor.deck.deck_points import RAMP  # noqa: E402
from ship_motion_predictor.deck.forecast import deck_forecast  # noqa: E402
from ship_motion_predictor.deck.landing_window import WindowSettings  # noqa: E402
from ship_motion_predictor.engine import radar_method  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.replay import RawHistory, replay  # noqa: E402
from ship_motion_predictor.engine.setup import make_engine  # noqa: E402
from ship_motion_predictor.sensor.ship_heave import settled_heave  # noqa: E402
from ship_motion_predictor.sim.mru import MRU5_BIAS_M_S2, MRU5_NOISE_DENSITY  # noqa: E402
from ship_motion_predictor.sim.simulator import TrialConfig, simulate  # noqa: E402
from ship_motion_predictor.sim.wave_radar import RadarConfig, WaveRadar  # noqa: E402

HORIZONS_S = (0, 3, 6, 9, 12, 20, 30, 45, 60)
ABOUT = "\n\n".join(__doc__.split("\n\n")[2:]).strip()
#: name -> (trial changes, radar changes, goals at 9 / 12 / 20 / 30 s or None)
CASES = {
    "long-crested": ({}, {}, (0.10, 0.12, 0.18, 0.22)),
    "s=10": ({"spreading_s": 10.0}, {}, (0.11, 0.13, 0.20, 0.26)),
    "s=2": ({"spreading_s": 2.0}, {}, (0.19, 0.23, 0.34, 0.49)),
    "bow 45": ({"heading_rad": math.radians(45.0)}, {}, None),
    "gain 0.8": ({}, {"gain": 0.8}, None),
    "gain 1.2": ({}, {"gain": 1.2}, None),
    "s=10 true heave": ({"spreading_s": 10.0}, {}, None),
}
TRUE_HEAVE_CASES = ("s=10 true heave",)  #: the measured heave is the true heave (radar only)
WINDOW_CASES = ("long-crested", "s=10")
#: name -> the window settings compared (k = 2 is today's rule)
RULES = {"k=2": WindowSettings(), "P>=0.9": WindowSettings(probability_required=0.9),
         "P>=0.7": WindowSettings(probability_required=0.7)}


def run(case: str, method: str, seed: int, duration_s: float, score_from_s: float,
        windows: bool = False) -> dict:
    trial_changes, radar_changes, _ = CASES[case]
    cfg = TrialConfig(duration_s=duration_s, seed=seed, noise_m=0.05,
                      imu_accel_noise_density=MRU5_NOISE_DENSITY,
                      imu_accel_bias_m_s2=MRU5_BIAS_M_S2, **trial_changes)
    trial = simulate(cfg)
    t = cfg.start_stamp_ns * 1e-9 + trial.t_s
    heave_t, heave_m, heave_var = settled_heave(t, trial["imu_orientation"],
                                                trial["imu_specific_force"])
    if case in TRUE_HEAVE_CASES:
        heave_m, heave_var = np.interp(heave_t, t, trial["heave"]), np.zeros(len(heave_t))
    scans, arrival = [], []
    if method == "radar":
        radar = WaveRadar(trial.sea, RadarConfig(**radar_changes))
        scans = [s.scan for s in radar.scans(duration_s)]
        arrival = [s.stamp_ns * 1e-9 + radar.sweep_s for s in scans]
    engine = make_engine(common.trial_setup(trial, StreamingConfig(method=method,
                                                                   max_horizon_s=60.0)))
    history = RawHistory(t, trial["eta_probe"], t, trial["imu_pitch"], radar_scans=scans,
                         radar_arrival_s=arrival, heave_t=heave_t, heave_m=heave_m,
                         heave_var_m2=heave_var)
    rows, forecasts, motion = [], [], []
    rec = WindowCalls(engine, RULES) if windows else None

    def keep(p):
        rows.append((p.stamp_s, p.trajectory_rad, p.trajectory_std_rad, p.valid))
        deck = deck_forecast(p) if p.valid else None
        if deck is None:
            nan = np.full(p.horizons_s.size, np.nan)
            motion.append((nan, nan, nan, nan))
        else:
            motion.append((deck.value("heave"), deck.std_of("heave"), deck.value("ramp_z"),
                           deck.std_of("ramp_z")))
        if rec is not None and p.stamp_s - t[0] >= score_from_s:
            rec(p)
            traj = rec.caller.forecast(p)
            if traj is not None:
                forecasts.append((p.stamp_s, traj.names, traj.horizons_s,
                                  traj.positions.astype(np.float32),
                                  traj.std.astype(np.float32)))

    jobs = []

    def timed_job(job, run_job=radar_method.run_radar_job):
        t1 = time.perf_counter()
        out = run_job(job)
        jobs.append(time.perf_counter() - t1)
        return out

    radar_method.run_radar_job = timed_job
    t0 = time.perf_counter()
    try:
        replay(engine, history, keep)
    finally:
        radar_method.run_radar_job = timed_job.__defaults__[0]
    wall = time.perf_counter() - t0
    stamps = np.array([r[0] for r in rows])
    traj = np.array([r[1] for r in rows])
    stds = np.array([r[2] for r in rows])
    valid = np.array([r[3] for r in rows])
    res = score(stamps, traj, valid, HORIZONS_S, t, trial["pitch"], engine.config, t[0],
                stds, score_from_s=score_from_s)
    deck = {}
    ramp_x = RAMP.x_m
    truth = {"heave": trial["heave"], "ramp": trial["heave"] - ramp_x * trial["pitch"]}
    for j, name in ((0, "heave"), (2, "ramp")):
        m = np.array([r[j] for r in motion])
        sd = np.array([r[j + 1] for r in motion])
        ok = valid & np.all(np.isfinite(m), axis=1)
        d = score(stamps, m, ok, HORIZONS_S, t, truth[name], engine.config, t[0], sd,
                  score_from_s=score_from_s)
        deck[name] = {"c1": d["coverage_1sigma"], "c2": d["coverage_2sigma"]}
    gain = None
    if engine.radar is not None:
        gain = engine.radar.status(stamps[-1]).gain
    out = {"rel": res["relative_rms_error"], "c1": res["coverage_1sigma"],
           "c2": res["coverage_2sigma"], "wall_s": wall, "gain": gain,
           "job_ms": [1e3 * float(np.median(jobs)), 1e3 * float(np.percentile(jobs, 99))]
           if jobs else None, "job_share": float(np.sum(jobs)) / duration_s, "deck": deck}
    if rec is not None:
        actual = actual_motion(t, trial["pitch"], t, trial["heave"], engine.config.grid_dt_s,
                               t[0] + score_from_s, pitch_rate=trial["pitch_rate"])
        w = window_result(rec, actual, "truth", "truth")
        w["perfect"] = score_calls(actual, perfect_calls(forecasts, rec, actual, 2.0),
                                   RULES["k=2"])
        out["windows"] = w
    return out


def window_tables(page, wins: dict) -> None:
    """The windows' scores and the reliability of their probabilities."""
    page.heading("Landing windows")
    page.text("Pooled over the seeds, scored after 5 min against the true deck motion. Goals "
              "(long-crested and s = 10): false go < 1 %, false announcements < 2 %, >= 70 % "
              "of the quiet periods announced >= 5 s ahead; perfect = the same calls with the "
              "true motion as the forecast (k = 2).")
    rows = []
    for (case, method), results in wins.items():
        perfect = common.pooled_windows([r["perfect"] for r in results])
        for rule in RULES:
            f = common.pooled_windows([r["predicted"][rule] for r in results])
            rows.append([case, method, rule, f["go"], common.percent(f["false_go"]), f["ann"],
                         common.percent(f["false_ann"]), f["quiet"], common.percent(f["avail"]),
                         common.percent(perfect["avail"])])
    page.table(["case", "method", "rule", "go calls", "false go %", "announced",
                "false ann. %", "quiet periods", ">= 5 s ahead %", "perfect %"], rows)
    page.heading("Window probabilities")
    page.text("Every call with a window states the probability that the motion stays within "
              "the limits over the whole window; per decile of the stated probability: mean "
              "stated -> observed frequency (calls). Goal: observed within +-7 points of "
              "stated; the Brier skill score is against the observed frequency of all calls.")
    rows = []
    for (case, method), results in wins.items():
        for rule in RULES:
            rel = [r["predicted"][rule]["reliability"] for r in results]
            n = sum(x["calls"] for x in rel)
            deciles = {}
            for x in rel:
                for b in x["deciles"]:
                    d = deciles.setdefault(b["lower"], [0, 0.0, 0.0])
                    d[0] += b["calls"]
                    d[1] += b["stated"] * b["calls"]
                    d[2] += b["observed"] * b["calls"]
            text = ", ".join(f"{d[1] / d[0]:.2f}->{d[2] / d[0]:.2f} ({d[0]})"
                             for _, d in sorted(deciles.items()))
            brier = (sum(x["brier"] * x["calls"] for x in rel if x["calls"]) / n
                     if n else math.nan)
            held = sum(x["held"] for x in rel) / n if n else math.nan
            clim = held * (1 - held)
            bss = 1 - brier / clim if n and clim > 0 else math.nan
            rows.append([case, method, rule, n, common.percent(held), f"{brier:.3f}",
                         "n/a" if not math.isfinite(bss) else f"{bss:.2f}", text])
    page.table(["case", "method", "rule", "calls", "held %", "Brier", "skill",
                "stated -> observed (calls)"], rows)


def main(argv=None) -> int:
    ap = common.parser(__doc__.split("\n\n")[0], "8-min trials, one seed")
    ap.add_argument("--cases", default=",".join(CASES))
    ap.add_argument("--seeds", default=None, help="comma-separated seeds (default: --seed and "
                    "the next two; --quick: --seed)")
    ap.add_argument("--methods", default="radar,adaptive")
    ap.add_argument("--no-windows", action="store_true", help="skip the landing windows")
    ap.add_argument("--jobs", type=int, default=1, help="runs in parallel processes "
                    "(each run is one engine on one core; the wall times then share the "
                    "machine)")
    a = ap.parse_args(argv)
    page = common.Report(a, __file__, "Look-ahead from the wave radar", ABOUT, argv)
    duration = 480.0 if a.quick else 1200.0
    seeds = ([int(s) for s in a.seeds.split(",")] if a.seeds
             else [a.seed] if a.quick else [a.seed + i for i in range(3)])
    out, wins = {}, {}
    todo = [(case, method, s, duration, 300.0, case in WINDOW_CASES and not a.no_windows)
            for case in a.cases.split(",") if case for method in a.methods.split(",")
            for s in seeds if method == "radar" or case not in TRUE_HEAVE_CASES]
    if a.jobs > 1:
        with multiprocessing.get_context("spawn").Pool(a.jobs) as pool:
            done = pool.starmap(run, todo)
    else:
        done = [run(*t) for t in todo]
    results = {}
    for t, r in zip(todo, done):
        results.setdefault(t[:2], []).append(r)
    for (case, method), runs in results.items():
        windows = case in WINDOW_CASES and not a.no_windows
        if windows:
            wins[(case, method)] = [r.pop("windows") for r in runs]
        out[(case, method)] = {
            "rel": np.mean([r["rel"] for r in runs], axis=0).tolist(),
            "c1": np.mean([r["c1"] for r in runs], axis=0).tolist(),
            "c2": np.mean([r["c2"] for r in runs], axis=0).tolist(),
            "wall_s": float(np.mean([r["wall_s"] for r in runs])),
            "gain": [r["gain"] for r in runs],
            "job_ms": [r["job_ms"] for r in runs if r["job_ms"]],
            "job_share": float(np.mean([r["job_share"] for r in runs])),
            "deck": {n: {c: np.mean([r["deck"][n][c] for r in runs], axis=0).tolist()
                         for c in ("c1", "c2")} for n in ("heave", "ramp")}}
    if out:
        page.text(f"Trials {duration / 60:g} min, seeds {seeds}, scored after 5 min; relative rms "
                  "pitch error (mean over the seeds), the goal at 9 / 12 / 20 / 30 s, the "
                  "estimated radar gain per seed and the wall time of one run.")
        page.heading("Accuracy")
        page.table(["case", "method"] + [f"{h} s" for h in HORIZONS_S]
                   + ["goal 9/12/20/30 s", "gain", "wall s"],
                   [[case, method] + [f"{x:.3f}" for x in v["rel"]]
                    + ["/".join(f"{x:.2f}" for x in CASES[case][2])
                       if CASES[case][2] and method == "radar" else "",
                       ", ".join(f"{x:.2f}" for x in v["gain"] if x is not None),
                       f"{v['wall_s']:.0f}"] for (case, method), v in out.items()])
        page.heading("Calibration")
        page.text("Share of errors inside 1 sigma / 2 sigma of the published std "
                  "(goal 62-74 % / 92-97 %): pitch, heave and the ramp's vertical displacement "
                  "(the deck forecast's), against the true motion.")
        page.table(["case", "method", "motion"] + [f"{h} s" for h in HORIZONS_S],
                   [[case, method, name] + [f"{x:.2f}/{y:.2f}" for x, y in zip(c["c1"], c["c2"])]
                    for (case, method), v in out.items()
                    for name, c in (("pitch", v), ("heave", v["deck"]["heave"]),
                                    ("ramp z", v["deck"]["ramp"]))])
        page.heading("Compute")
        page.text("One BLAS thread, as the node and the CLI run; the reconstruction is one "
                  "background job per radar rotation (2.5 s): its wall time (median and p99 over "
                  "the runs' jobs) and its share of one core over the trial; the whole engine's "
                  "speed over real time (goal: the reconstruction under 60 % of one core).")
        page.table(["case", "method", "job median ms", "job p99 ms", "share of a core %",
                    "engine x real time"],
                   [[case, method,
                     f"{np.mean([j[0] for j in v['job_ms']]):.0f}" if v["job_ms"] else "",
                     f"{np.max([j[1] for j in v['job_ms']]):.0f}" if v["job_ms"] else "",
                     f"{100 * v['job_share']:.1f}" if v["job_ms"] else "",
                     f"{duration / v['wall_s']:.0f}"] for (case, method), v in out.items()])
    if wins:
        window_tables(page, wins)
    common.emit_json(a, {"accuracy": {f"{c}|{m}": v for (c, m), v in out.items()},
                         "windows": {f"{c}|{m}": v for (c, m), v in wins.items()}})
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
