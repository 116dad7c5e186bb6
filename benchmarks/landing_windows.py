#!/usr/bin/env python3
"""Landing windows: go calls scored against the actual deck motion (the calls of
``evaluate --windows``), the predictor beside the baseline (go when the motion now is within
limits), with the trade-off curve over the margin k and the bound of a perfect forecast.

On the carrier bags in bags/ and on simulated trials (SS5 and SS6, 20 kn, head seas,
long-crested, 5 cm probe noise, 20 min each, seeds 1..3 by default), method adaptive, minimum
window 5 s, the default limits, window rule ``trusted`` (``--rules`` adds ``trusted_start``).
Printed:

1. per trial at k = 2: trust horizon (median), go calls, false-go rate (the safety figure),
   quiet periods, the share announced >= 5 s ahead and the median lead, the false
   announcements (announced windows ahead in which the actual motion left the limits);
   the baseline; and ``perfect`` = the same calls with the predicted values replaced by the
   actual motion, the stds and trust horizon kept: the availability no forecast can beat
   with the engine's own std as the margin (the bound the k-sigma margin sets);
2. pooled per group: the trade-off curve (k = 1, 1.5, 2, 2.5 by default, ``--k``), the
   baseline and the perfect-forecast bound at k = 2 and with no margin (k = 0: the bound the
   trust horizon and T_max set);
3. the calibration of the deck trajectory's std per joint (pooled per group): rms error /
   rms std and the share of errors inside 2 std at 5 s .. T_max.

``notice %`` (a secondary figure, not the goal's): the share of quiet periods holding a
window announced >= 5 s before the window's own start (the period may have begun earlier).

Goal: false go < 1 % while announcing >= 70 % of the quiet periods >= 5 s ahead
at k = 2.  ``--max-horizon`` (the predictor's ``max_horizon_s``, default 12 s) and
``--trust-threshold`` (its ``trust_threshold``, default 0.5) show what a longer forecast and
a trust horizon limited by the std's calibration instead of a skill threshold give.

    python benchmarks/landing_windows.py [--quick] [--docs] [--json] [--seed N] [--method M]
        [--k LIST] [--rules trusted,trusted_start] [--max-horizon S] [--trust-threshold X]
"""

from __future__ import annotations

import glob
import math
import os
import sys
import tempfile

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import run_stream  # noqa: E402
from ship_motion_predictor.app.window_evaluation import (  # noqa: E402
    WindowCalls,
    bag_actual_motion,
    score_calls,
    window_result,
)
from ship_motion_predictor.bags import trial_bags as bag_io  # noqa: E402
from ship_motion_predictor.deck.deck_points import DeckTrajectory  # noqa: E402
from ship_motion_predictor.deck.landing_window import (  # noqa: E402
    DEFAULT_TRUST_THRESHOLD,
    TRUSTED,
    WindowSettings,
    assess,
)
from ship_motion_predictor.deck.scoring import Calls  # noqa: E402
from ship_motion_predictor.engine.config import METHODS, StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.setup import EngineSetup, make_engine  # noqa: E402
from ship_motion_predictor.sim.simulator import simulate  # noqa: E402

BAGS = os.path.join(os.path.dirname(os.path.dirname(os.path.abspath(__file__))), "bags")
PERFECT_K = (2.0, 0.0)  #: margins of the perfect-forecast bound


def settings_name(rule: str, k: float) -> str:
    return rule if k == 2.0 else f"{rule} k={k:g}"


def rules(ks, names=(TRUSTED,)) -> dict:
    """Settings per name: each window rule at each margin k (``rule`` alone for k = 2)."""
    return {settings_name(rule, k): WindowSettings(k_sigma=k, window_rule=rule)
            for k in ks for rule in names}


def bag_setup(path: str, config: StreamingConfig) -> EngineSetup:
    """The trial's conditions from the bag's metadata (as ``evaluate`` takes them)."""
    meta = bag_io.read_metadata(path)
    return EngineSetup(ship=meta.get("ship") or "forrestal", speed_m_s=float(meta["speed_m_s"]),
                       heading_rad=float(meta["heading_rad"]),
                       probe_x_m=float(meta["probe_x_m"]), config=config).resolved()


def perfect_calls(forecasts, rec: WindowCalls, actual, k: float) -> Calls:
    """The calls of ``rec`` (trust horizon, stamps) with each forecast's values replaced by
    the actual motion (NaN beyond the record: outside), its stds kept."""
    s = WindowSettings(k_sigma=k)
    by_stamp = {st: (pos_std, names, h) for st, names, h, *pos_std in forecasts}
    out = []
    for w, trust in zip(rec.calls[next(iter(rec.calls))], rec.trust_s):
        f = by_stamp.get(w.stamp_s)
        if f is None:  # refilling: red as the engine's call
            out.append(w)
            continue
        (_, std), names, h = f
        pos = np.stack([np.interp(w.stamp_s + h, actual.t_s, actual.values[n],
                                  right=np.nan) for n in names], axis=1)
        out.append(assess(DeckTrajectory(h, names, pos, std.astype(float)), s, trust,
                          stamp_s=w.stamp_s))
    return Calls.from_windows(out)


def calibration(forecasts, actual, horizons_s) -> dict:
    """Per joint and horizon: n, sum e^2, sum std^2, count |e| <= 2 std (pooled later)."""
    out = {}
    if not forecasts:
        return out
    _, names, h, _, _ = forecasts[0]
    st = np.array([f[0] for f in forecasts])
    pos = np.stack([f[3] for f in forecasts])
    std = np.stack([f[4] for f in forecasts]).astype(float)
    for j, n in enumerate(names):
        for hz in horizons_s:
            i = int(round(hz / (h[1] - h[0])))
            if i >= h.size:
                continue
            t = st + h[i]
            ok = (t <= actual.t_s[-1]) & np.isfinite(pos[:, i, j])
            e = np.interp(t[ok], actual.t_s, actual.values[n]) - pos[ok, i, j]
            s = std[ok, i, j]
            out[f"{n} {hz:g}"] = [int(ok.sum()), float(np.sum(e**2)), float(np.sum(s**2)),
                                  int(np.sum(np.abs(e) <= 2 * s))]
    return out


def run_trial(path: str, setup: EngineSetup, settings: dict, trust_threshold: float,
              cal_horizons) -> dict:
    """``evaluate --windows`` on one bag (as :func:`..app.evaluation.evaluate_bag` runs it),
    plus the perfect-forecast bound and the std's calibration."""
    t_wave, eta = bag_io.read_point_z(path, "/wave_height")
    t_pitch, pitch, rate = bag_io.read_attitude(path, topic="/ship/imu")
    t_heave = heave = None
    if "/sim/heave" in bag_io.list_topics(path):
        t_heave, heave = bag_io.read_point_z(path, "/sim/heave")
    engine = make_engine(setup)
    rec = WindowCalls(engine, settings, trust_threshold=trust_threshold)
    forecasts = []

    def keep(p):
        rec(p)
        traj = rec.caller.forecast(p)
        if traj is not None:
            forecasts.append((p.stamp_s, traj.names, traj.horizons_s,
                              traj.positions.astype(np.float32), traj.std.astype(np.float32)))

    stamps, _, _, valid = run_stream(engine, t_wave, eta, t_pitch, pitch, on_prediction=keep)
    actual, pitch_source = bag_actual_motion(
        path, ("/ship/imu", t_pitch, pitch, rate), t_heave, heave, setup.config.grid_dt_s,
        float(stamps[valid][0]) if valid.any() else float(stamps[-1]))
    res = window_result(rec, actual, "/sim/heave" if t_heave is not None else "none",
                        pitch_source)
    first = next(iter(settings.values()))
    res["perfect"] = {f"k={k:g}": score_calls(actual, perfect_calls(forecasts, rec, actual, k),
                                              first) for k in PERFECT_K}
    res["calibration"] = calibration(forecasts, actual, cal_horizons)
    return res


def pick(w: dict, who: str) -> dict:
    if who == "baseline":
        return w["baseline"]
    if who.startswith("perfect"):
        return w["perfect"][who.split()[1]]
    return w["predicted"][who]


def row(name: str, w: dict, who: str) -> list:
    r = pick(w, who)
    return [name, who, common.fmt(w["trust_horizon_s"]["median"], ".1f"), r["go_calls"],
            r["false_gos"], common.fmt(100 * r["false_go_rate"], ".2f"), r["quiet_periods"],
            r["announced"], common.fmt(100 * r["availability"], ".0f"),
            common.fmt(r["median_lead_s"], ".1f"),
            common.fmt(100 * r["false_announcement_rate"], ".1f"),
            common.fmt(100 * r["notice_share"], ".0f")]


def pooled(results: list[dict], who: str) -> dict:
    rs = [pick(w, who) for w in results]
    go = sum(r["go_calls"] for r in rs)
    quiet = sum(r["quiet_periods"] for r in rs)
    ann = sum(r["announcements"] for r in rs)
    nan = float("nan")
    return {"go_calls": go, "false_gos": sum(r["false_gos"] for r in rs),
            "false_go_rate": sum(r["false_gos"] for r in rs) / go if go else nan,
            "quiet_periods": quiet, "announced": sum(r["announced"] for r in rs),
            "availability": sum(r["announced"] for r in rs) / quiet if quiet else nan,
            "noticed": sum(r["noticed"] for r in rs),
            "notice_share": sum(r["noticed"] for r in rs) / quiet if quiet else nan,
            "announcements": ann, "false_announcement_rate": (
                sum(r["false_announcements"] for r in rs) / ann if ann else nan)}


def pooled_calibration(results: list[dict]) -> dict:
    sums: dict = {}
    for w in results:
        for key, v in w["calibration"].items():
            acc = sums.setdefault(key, [0, 0.0, 0.0, 0])
            for i, x in enumerate(v):
                acc[i] += x
    return {key: (math.sqrt(e2 / s2) if s2 > 0 else math.nan, inside / n if n else math.nan)
            for key, (n, e2, s2, inside) in sums.items()}


ABOUT = """Landing-window go calls (``evaluate --windows``) scored against the actual deck motion:
the predictor's calls beside a baseline (go when the motion now is within the limits) and the
bound of a perfect forecast, with the trade-off over the margin k and the calibration of the
deck trajectory's std.  On the carrier bags in bags/ and on linear-simulation trials of the
carrier (SS5 and SS6, 20 kn head seas, long-crested, 5 cm probe noise); minimum window 5 s,
the default limits."""


def main(argv=None) -> int:
    ap = common.parser(__doc__.split("\n")[1], "10-min simulated trials, one seed")
    ap.add_argument("--method", default="adaptive", choices=METHODS)
    ap.add_argument("--k", default="1,1.5,2,2.5", help="margins k of the trade-off curve, "
                    "comma-separated (k = 2 always; the per-trial table shows k = 2)")
    ap.add_argument("--rules", default=TRUSTED, help="window rules, comma-separated "
                    "(trusted, trusted_start)")
    ap.add_argument("--max-horizon", type=float, default=StreamingConfig().max_horizon_s,
                    help="T_max of the forecast, s (the predictor's max_horizon_s)")
    ap.add_argument("--trust-threshold", type=float, default=DEFAULT_TRUST_THRESHOLD,
                    help="online relative rms error up to which a horizon is trusted")
    args = ap.parse_args(argv)
    out_page = common.Report(args, __file__, "Landing windows", ABOUT, argv)
    ks = sorted({2.0} | {float(x) for x in args.k.split(",")})
    names = tuple(args.rules.split(","))
    settings = rules(ks, names)
    config = StreamingConfig(method=args.method, max_horizon_s=args.max_horizon)
    cal_h = [h for h in (5.0, 8.0, 10.0, 12.0, 15.0, 20.0) if h <= args.max_horizon + 1e-9]
    duration = 600.0 if args.quick else 1200.0
    seeds = [args.seed] if args.quick else [args.seed + i for i in range(3)]
    trials = []
    for path in sorted(glob.glob(os.path.join(BAGS, "carrier_*.mcap"))):
        trials.append(("bags", os.path.basename(path),
                       run_trial(path, bag_setup(path, config), settings,
                                 args.trust_threshold, cal_h)))
    with tempfile.TemporaryDirectory() as tmp:
        for ss in (5, 6):
            for seed in seeds:
                c = common.condition(f"SS{ss}", sea_state=ss)
                trial = simulate(common.trial_config(c, duration, seed))
                bag = os.path.join(tmp, f"ss{ss}_{seed}.mcap")
                bag_io.write_trial(bag, trial)
                setup = common.trial_setup(trial, config).resolved()
                trials.append((f"SS{ss}", f"sim SS{ss} seed {seed}",
                               run_trial(bag, setup, settings, args.trust_threshold, cal_h)))
    out_page.text(f"Method {args.method}, minimum 5 s, default limits, T_max "
                  f"{args.max_horizon:g} s, trust threshold {args.trust_threshold:g}; bags/ and "
                  f"simulated trials ({duration / 60:g} min, 20 kn head seas, long-crested, "
                  f"5 cm noise).")
    out_page.heading("Per trial, k = 2")
    head = ["trial", "calls", "trust (s)", "go calls", "false gos", "false go %", "quiet",
            ">= 5 s ahead", "avail. %", "median lead (s)", "false ann. %", "notice %"]
    who_trial = names + ("baseline", "perfect k=2")
    out_page.table(head, [row(n, w, who) for _, n, w in trials for who in who_trial])
    out = {"benchmark": "landing_windows", "method": args.method, "duration_s": duration,
           "max_horizon_s": args.max_horizon, "trust_threshold": args.trust_threshold,
           "trials": [{"group": g, "name": n, "windows": w} for g, n, w in trials],
           "pooled": {}, "calibration": {}}
    prow, crow = [], []
    whos = ([settings_name(r, k) for r in names for k in ks] + ["baseline"]
            + [f"perfect k={k:g}" for k in PERFECT_K])
    for group in ("bags", "SS5", "SS6"):
        sel = [w for g, _, w in trials if g == group]
        for who in whos:
            p = pooled(sel, who)
            out["pooled"][f"{group} {who}"] = p
            prow.append([group, who, p["go_calls"], p["false_gos"],
                         common.fmt(100 * p["false_go_rate"], ".2f"), p["quiet_periods"],
                         p["announced"], common.fmt(100 * p["availability"], ".0f"),
                         p["announcements"], common.fmt(100 * p["false_announcement_rate"], ".1f"),
                         common.fmt(100 * p["notice_share"], ".0f")])
        cal = pooled_calibration(sel)
        out["calibration"][group] = cal
        joints = dict.fromkeys(k.rsplit(" ", 1)[0] for w in sel for k in w["calibration"])
        for joint in joints:
            crow.append([group, joint] + [
                "{} / {}".format(common.fmt(cal[f"{joint} {h:g}"][0], ".2f"),
                                 common.fmt(100 * cal[f"{joint} {h:g}"][1], ".0f"))
                for h in cal_h])
    out_page.heading("Pooled")
    out_page.text("The trade-off curve over k, the baseline and the perfect-forecast bound "
                  "(goal at k = 2: false go < 1 %, >= 70 % of the quiet periods announced "
                  ">= 5 s ahead).")
    out_page.table(["trials", "calls", "go calls", "false gos", "false go %", "quiet",
                    ">= 5 s ahead", "avail. %", "announcements", "false ann. %",
                    "notice %"], prow)
    out_page.heading("Calibration of the deck trajectory's std")
    out_page.text("Pooled: rms error / rms std, % of errors inside 2 std (a calibrated "
                  "Gaussian std: 1.00 / 95).")
    out_page.table(["trials", "joint"] + [f"{h:g} s" for h in cal_h], crow)
    common.emit_json(args, out)
    out_page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
