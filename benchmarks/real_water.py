#!/usr/bin/env python3
"""Wave-forecast skill 1-5 s ahead on the real Spotter record.

Record: ``data/spotter1945_clallam_bay_2021_FLT.csv.xz`` (Sofar Spotter, 2.5 Hz,
~26 h), read with ``wave_record.read_spotter_csv`` (drift high-passed at 1/30 Hz, gaps kept,
spikes kept).  It is pushed sample by sample through the streaming engine (its input hygiene
and the Kalman/AR forecaster of the hybrid) on a 0.2 s grid (the 2.5 Hz record linearly
interpolated x2, so that 1..5 s are whole grid steps) with AR decimation 2, i.e. the AR step
is the record's own 0.4 s; AR(32) spans 12.8 s (about three periods of these ~4 s waves).

At every engine instant where the forecaster is valid (one per record sample), three
forecasts of eta(t + L), L = 1..5 s, are scored against the clean record at t + L (only where
an accepted sample lies within max_gap_s):

* ``kalman``      -- the engine's online AR/Kalman forecaster (refitted every 20 s);
* ``plain AR``    -- the same AR(32) at 0.4 s fitted ONCE by least squares on the first 2 h of
  the gridded record, iterated forward from the last samples (no Kalman, no refit);
* ``persistence`` -- eta_hat(t + L) = eta(t).

Scores are over instants after those first 2 h (the plain AR's fit period).  Also printed:
the engine's input-hygiene counters on the whole record, with and without the robust
(median/MAD) spike test.

    python benchmarks/real_water.py [--quick] [--docs] [--json] [--csv PATH]
"""

from __future__ import annotations

import os
import sys
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.bags.wave_records import read_spotter_csv  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.engine import StreamingPredictor  # noqa: E402
from ship_motion_predictor.engine.wave_forecast import WaveForecastConfig, build_state_space  # noqa

DEFAULT_CSV = os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "data",
                           "spotter1945_clallam_bay_2021_FLT.csv.xz")
LEADS_S = [1.0, 2.0, 3.0, 4.0, 5.0]
GRID_DT = 0.2
DECIMATION = 2
ORDER = 32
FIT_S = 7200.0
HYGIENE = ("received", "accepted", "nan", "inf", "out_of_range", "spike_rate", "spike",
           "spike_resets", "backwards", "repeated", "gaps_bridged", "samples_bridged",
           "long_gaps", "rate_changes")


def engine_config(spike_test: bool = True) -> StreamingConfig:
    return StreamingConfig(grid_dt_s=GRID_DT, method="hybrid", horizon_s=0.0,
                           max_horizon_s=max(LEADS_S),
                           spike_mad_factor=StreamingConfig.spike_mad_factor if spike_test
                           else 0.0,
                           wave=WaveForecastConfig(order=ORDER, decimation=DECIMATION,
                                                   horizon_s=max(LEADS_S)))


def zero_kernel(s):
    return np.zeros_like(np.asarray(s, float))


def run(t, eta):
    """Engine over the record; grid samples, forecast origins, Kalman forecasts, accepted."""
    cfg = engine_config()
    eng = StreamingPredictor(zero_kernel, cfg)
    lead = np.rint(np.array(LEADS_S) / GRID_DT).astype(int)
    gt, gv, origin, fcs = [], [], [], []
    accepted = np.zeros(t.size, bool)
    cnt = eng.counters
    for i in range(t.size):
        before = cnt["accepted"]
        preds = eng.push(t[i], eta[i])
        accepted[i] = cnt["accepted"] > before
        if not preds:
            continue
        vals = eng.history(len(preds))
        if vals.size < len(preds):  # just restarted: only the newest is in the buffer
            vals = np.concatenate([np.full(len(preds) - vals.size, np.nan), vals])
        for p, v in zip(preds, vals):
            gt.append(p.stamp_s)
            gv.append(v)
        if preds[-1].valid:
            mean, _ = eng.forecaster.forecast()
            origin.append(len(gt) - 1)
            fcs.append(mean[lead - 1])
    return (np.array(gt), np.array(gv), np.array(origin, int), np.array(fcs), accepted,
            dict(cnt))


def contiguous(gt, j, span):
    """Grid index j has an unbroken history of ``span`` steps (no restart in between)."""
    lo = j - span
    ok = lo >= 0
    out = np.zeros(j.size, bool)
    out[ok] = np.abs(gt[j[ok]] - gt[lo[ok]] - span * GRID_DT) < 1e-6 * GRID_DT + 1e-6
    return out


def fit_plain_ar(gt, gv, t_end):
    """Least-squares AR(ORDER) on the 0.4 s step, rows from unbroken grid history < t_end."""
    d, p = DECIMATION, ORDER
    j = np.nonzero(gt < t_end)[0]
    j = j[contiguous(gt, j, d * p)]
    X = gv[j[:, None] - d * np.arange(1, p + 1)[None, :]]
    y = gv[j]
    a, *_ = np.linalg.lstsq(X, y, rcond=None)
    q = float(np.mean((y - X @ a) ** 2))
    return a, q, int(j.size)


ABOUT = """The wave forecast 1-5 s ahead on one real wave record: a Sofar Spotter buoy off Clallam
Bay (2.5 Hz, about 26 h, ``data/spotter1945_clallam_bay_2021_FLT.csv.xz``), pushed sample by
sample through the streaming engine (its input hygiene and the Kalman/AR forecaster of the
hybrid), scored as relative rms error against the record itself beside an AR fitted once and
persistence; and the engine's input-hygiene counters on the whole record."""


def main(argv=None) -> int:
    ap = common.parser(__doc__.split("\n")[1], "the first 4 h of the record")
    ap.add_argument("--csv", default=DEFAULT_CSV, help="Spotter *_FLT.csv")
    args = ap.parse_args(argv)
    page = common.Report(args, __file__, "Wave forecast on a real record", ABOUT, argv)
    rec = read_spotter_csv(args.csv)
    t, eta = rec.t_s, rec.eta_m
    if args.quick:
        sel = t < t[0] + 4 * 3600.0
        t, eta = t[sel], eta[sel]
    with common.Timer() as tm:
        gt, gv, origin, kal, accepted, counters = run(t, eta)
    # hygiene without the robust test (the absolute limits only)
    eng0 = StreamingPredictor(zero_kernel, replace(engine_config(False), method="kernel"))
    for ti, ei in zip(t, eta):
        eng0.push(ti, ei)
    counters0 = dict(eng0.counters)

    t_fit_end = t[0] + FIT_S
    a, q, n_fit = fit_plain_ar(gt, gv, t_fit_end)
    lead = np.rint(np.array(LEADS_S) / GRID_DT).astype(int)
    ss = build_state_space(a, max(q, 1e-12), 0.0, DECIMATION, int(lead.max()), int(lead.max()))
    have_state = contiguous(gt, origin, DECIMATION * (ORDER - 1))
    use = (gt[origin] >= t_fit_end) & have_state
    o = origin[use]
    X = gv[o[:, None] - DECIMATION * np.arange(ORDER)[None, :]]
    ar = X @ ss.gain[lead - 1].T
    kal = kal[use]
    now = gv[o]
    tc, ec = t[accepted], eta[accepted]
    rows, res = [], {"leads_s": LEADS_S, "kalman": [], "plain_ar": [], "persistence": [],
                     "samples": []}
    for i, L in enumerate(lead * GRID_DT):
        target = gt[o] + L
        pos = np.clip(np.searchsorted(tc, target), 1, tc.size - 1)
        near = np.minimum(np.abs(tc[pos] - target), np.abs(tc[pos - 1] - target))
        ok = (target <= tc[-1]) & (near <= StreamingConfig.max_gap_s)
        truth = np.interp(target[ok], tc, ec)
        rms = np.sqrt(np.mean(truth ** 2))
        sc = [float(np.sqrt(np.mean((f[ok] - truth) ** 2)) / rms)
              for f in (kal[:, i], ar[:, i], now)]
        # robustness: the same score per 1-hour block, median over the blocks
        block = np.floor((gt[o][ok] - t_fit_end) / 3600.0).astype(int)
        med = []
        for f in (kal[:, i], ar[:, i], now):
            e2 = (f[ok] - truth) ** 2
            per = [np.sqrt(e2[block == b].mean() / np.mean(truth[block == b] ** 2))
                   for b in np.unique(block) if np.sum(block == b) > 1000]
            med.append(float(np.median(per)))
        res.setdefault("hourly_median", []).append(med)
        res["kalman"].append(sc[0])
        res["plain_ar"].append(sc[1])
        res["persistence"].append(sc[2])
        res["samples"].append(int(ok.sum()))
        rows.append([f"{L:g}"] + [f"{common.fmt(x)} ({common.fmt(m)})" for x, m in zip(sc, med)]
                    + [int(ok.sum())])
    hours = (t[-1] - t[0]) / 3600.0
    page.text(f"Relative rms error of the wave forecast ({hours:.1f} h, {t.size} samples at "
              f"2.5 Hz, Hs ~ {4 * np.std(ec):.2f} m from the accepted samples); engine grid "
              f"{GRID_DT} s, AR({ORDER}) on {GRID_DT * DECIMATION:g} s; scored after the first "
              f"{FIT_S / 3600:g} h (plain AR fitted there on {n_fit} rows); engine run "
              f"{tm.s:.1f} s.  Each cell: whole-record score (median of the hourly scores).")
    page.table(["lead (s)", "Kalman AR (engine)", "plain AR (fit once)", "persistence",
                "samples"], rows)
    page.heading("Input hygiene")
    page.text("Engine counters on the record; reader: "
              + ", ".join(f"{k} {v}" for k, v in rec.counts.items()) + ".")
    hy = [[k, counters0.get(k, 0), counters.get(k, 0)] for k in HYGIENE]
    page.table(["counter", "absolute limits only", "with robust spike test"], hy)
    res.update({"benchmark": "real_water", "hours": hours, "grid_dt_s": GRID_DT,
                "order": ORDER, "decimation": DECIMATION, "counters": counters,
                "counters_absolute_limits_only": counters0, "reader_counts": rec.counts,
                "engine_seconds": tm.s})
    common.emit_json(args, res)
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
