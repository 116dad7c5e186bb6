#!/usr/bin/env python3
"""Radar outage: method ``radar`` through a 2-min loss of the wave radar.

    python benchmarks/radar_dropout.py [--quick] [--docs] [--json] [--seeds 1,2,3]

Long-crested trials of the built-in carrier, SS6, 20 kn, head seas, 5 cm probe noise, the
radar at its defaults, 20 min per seed (14 with ``--quick``); the radar off from 10 to 12 min
(no scan stamped in between). Per span of prediction instants: the error of method ``radar``
and of the probe path alone (``adaptive``, the same trial) at 12, 20 and 30 s against the
true pitch, radar's share inside 1 stated sigma, its mean trust horizon and its share of
instants active (trust > 0); the time from the first missing scan's stamp to trust 0, and
from the first scan back to trust > 0.
"""

from __future__ import annotations

import math
import os
import sys

# One BLAS thread, as the node and the CLI run the engine (before numpy is imported).
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np  # noqa: E402

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import score  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.replay import RawHistory, replay  # noqa: E402
from ship_motion_predictor.engine.setup import make_engine  # noqa: E402
from ship_motion_predictor.sim.simulator import TrialConfig, simulate  # noqa: E402
from ship_motion_predictor.sim.wave_radar import WaveRadar  # noqa: E402

ABOUT = "\n\n".join(__doc__.split("\n\n")[2:]).strip()
#: ``--dropout``: the radar off (no scan stamped in between, trial s), and the scored spans
DROPOUT_S = (600.0, 720.0)
DROPOUT_SPANS = {"before": (300.0, 600.0), "radar off": DROPOUT_S,
                 "first minute back": (720.0, 780.0), "after": (780.0, math.inf)}
DROPOUT_HORIZONS_S = (12, 20, 30)
BACK_SPAN = "first 30 s of the look-ahead back"

def dropout_run(method: str, seed: int, duration_s: float, resume_s: float = 0.0) -> dict:
    """A long-crested trial, the radar off over ``DROPOUT_S``: scores and trust per span, the
    fall-back and resumption delays (s); ``BACK_SPAN`` from ``resume_s`` (radar: its own)."""
    cfg = TrialConfig(duration_s=duration_s, seed=seed, noise_m=0.05)
    trial = simulate(cfg)
    t = cfg.start_stamp_ns * 1e-9 + trial.t_s
    scans, arrival = [], []
    if method == "radar":
        radar = WaveRadar(trial.sea)
        scans = [s.scan for s in radar.scans(duration_s)
                 if not DROPOUT_S[0] <= s.stamp_s < DROPOUT_S[1]]
        arrival = [s.stamp_ns * 1e-9 + radar.sweep_s for s in scans]
    engine = make_engine(common.trial_setup(trial, StreamingConfig(method=method,
                                                                   max_horizon_s=60.0)))
    rows = []
    replay(engine, RawHistory(t, trial["eta_probe"], t, trial["imu_pitch"], radar_scans=scans,
                              radar_arrival_s=arrival),
           lambda p: rows.append((p.stamp_s, p.trajectory_rad, p.trajectory_std_rad, p.valid,
                                  p.trust_horizon_s or 0.0)))
    stamps, traj, stds, valid, trust = (np.array([r[i] for r in rows]) for i in range(5))
    ts, out = stamps - t[0], {"spans": {}}
    if method == "radar":
        off = ts[(ts >= DROPOUT_S[0]) & (trust == 0)]
        back = ts[(ts >= DROPOUT_S[1]) & (trust > 0)]
        out["fallback_s"] = float(off[0] - DROPOUT_S[0]) if off.size else math.nan
        out["resume_s"] = resume_s = float(back[0] - DROPOUT_S[1]) if back.size else math.nan
        out["gap_free"] = bool(valid[np.argmax(valid):].all())
    r0 = DROPOUT_S[1] + resume_s
    for name, (a, b) in {**DROPOUT_SPANS, BACK_SPAN: (r0, r0 + 30.0)}.items():
        sel = (ts >= a) & (ts < b)
        res = score(stamps[sel], traj[sel], valid[sel], DROPOUT_HORIZONS_S, t, trial["pitch"],
                    engine.config, t[0], stds[sel])
        out["spans"][name] = {"rel": res["relative_rms_error"], "c1": res["coverage_1sigma"],
                              "trust": float(np.mean(trust[sel & valid])),
                              "active": float(np.mean(trust[sel & valid] > 0))}
    return out


def dropout(page, seeds: list, duration_s: float) -> dict:
    """The page: method radar through a 2-min radar outage (the runs' figures returned)."""
    radar = [dropout_run("radar", s, duration_s) for s in seeds]
    res = {"radar": radar, "adaptive": [dropout_run("adaptive", s, duration_s, r["resume_s"])
                                        for s, r in zip(seeds, radar)]}
    page.text(f"Trials {duration_s / 60:g} min, seeds {seeds}, the radar off "
              f"{DROPOUT_S[0] / 60:g}-{DROPOUT_S[1] / 60:g} min; means over the seeds.")
    page.heading("Through the outage")
    rows = []
    for name in (*DROPOUT_SPANS, BACK_SPAN):
        r, p = ([x["spans"][name] for x in res[m]] for m in ("radar", "adaptive"))
        rel, rel_p, c1 = (np.mean([x[k] for x in v], 0) for v, k in ((r, "rel"), (p, "rel"),
                                                                      (r, "c1")))
        rows.append([name] + [f"{x:.3f} / {y:.3f}" for x, y in zip(rel, rel_p)]
                    + ["/".join(f"{x:.2f}" for x in c1),
                       f"{np.mean([x['trust'] for x in r]):.1f}",
                       common.percent(float(np.mean([x["active"] for x in r])))])
    page.table(["span"] + [f"{h} s radar / probe" for h in DROPOUT_HORIZONS_S]
               + ["radar 1-sigma share " + "/".join(f"{h}" for h in DROPOUT_HORIZONS_S) + " s",
                  "mean trust s", "active %"], rows)
    d = {k: ", ".join(f"{x[k]:.1f}" for x in res["radar"]) for k in ("fallback_s", "resume_s")}
    page.text(f"Trust horizon 0 after the first missing scan's stamp: {d['fallback_s']} s; "
              f"the look-ahead active after the first scan back: {d['resume_s']} s; a valid "
              "prediction at every grid instant: "
              + ("yes" if all(x["gap_free"] for x in res["radar"]) else "NO") + ".")
    return res




def main(argv=None) -> int:
    ap = common.parser(__doc__.split("\n\n")[0], "14-min trials, one seed")
    ap.add_argument("--seeds", default=None, help="comma-separated seeds (default: --seed and "
                    "the next two; --quick: --seed)")
    a = ap.parse_args(argv)
    page = common.Report(a, __file__, "Radar outage", ABOUT, argv)
    seeds = ([int(s) for s in a.seeds.split(",")] if a.seeds
             else [a.seed] if a.quick else [a.seed + i for i in range(3)])
    res = dropout(page, seeds, 840.0 if a.quick else 1200.0)
    common.emit_json(a, res)
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
