"""Shared helpers of the benchmark scripts: trial conditions, engine runs, reference predictors.

Everything here goes through the pure core (simulator, kernel, streaming engine); nothing is
hard-coded.  Conditions are named dicts around the default trial (carrier, SS6, 20 kn, head
seas, long-crested, 5 cm probe noise).  The figures are scored with the app's
``evaluation.score``; :class:`Report` prints them and, with ``--docs``, writes them as a page
of docs/validation (:mod:`docs_page`).

Reference predictors (scored on the same prediction instants as the engine):

* ``fir_bound`` -- the linear-optimal bound: least-squares FIR from the past tau_e of probe
  samples to theta(t + T), one fit per horizon, fitted on the first half of a trial (targets
  inside the first half) and scored on prediction instants in the second half;
* ``ar_pitch_forecast`` -- a motion-only statistical predictor: Burg AR(p) on the pitch
  history alone (decimated like the wave model), fitted once on the first half and iterated
  forward over the second half (no wave input).
"""

from __future__ import annotations

import argparse
import json
import math
import os
import sys
import time
from dataclasses import replace

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

sys.path.insert(0, os.path.dirname(os.path.dirname(os.path.abspath(__file__))))
sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

from docs_page import DOCS_DIR, Report, md_table  # noqa: E402,F401

from ship_motion_predictor.app.evaluation import run_stream  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.setup import EngineSetup, make_engine  # noqa: E402
from ship_motion_predictor.engine.wave_forecast import build_state_space, burg  # noqa: E402
from ship_motion_predictor.physics.units import knots_to_m_s  # noqa: E402
from ship_motion_predictor.physics.wave_spectrum import SEA_STATES  # noqa: E402
from ship_motion_predictor.sim.simulator import TrialConfig, simulate  # noqa: E402

DEFAULT_CONDITION = {"sea_state": 6, "speed_kn": 20.0, "heading_deg": 0.0, "spreading": 0.0,
                     "noise_m": 0.05}


def condition(name: str, **changes) -> dict:
    c = dict(DEFAULT_CONDITION)
    c.update(changes)
    c["name"] = name
    return c


#: one factor at a time around the default trial, plus a few combinations
CONDITIONS = [
    condition("default"),
    condition("SS5", sea_state=5),
    condition("30 kn", speed_kn=30.0),
    condition("bow 45 deg", heading_deg=45.0),
    condition("short-crested s=2", spreading=2.0),
    condition("noise 0", noise_m=0.0),
    condition("SS5, 30 kn", sea_state=5, speed_kn=30.0),
    condition("SS5, 30 kn, noise 0", sea_state=5, speed_kn=30.0, noise_m=0.0),
    condition("bow 45 deg, s=2", heading_deg=45.0, spreading=2.0),
    condition("SS5, 30 kn, bow 45, s=2", sea_state=5, speed_kn=30.0, heading_deg=45.0,
              spreading=2.0),
]


def describe(c: dict) -> str:
    crest = "long" if c["spreading"] == 0 else f"s={c['spreading']:g}"
    return (f"SS{c['sea_state']}, {c['speed_kn']:g} kn, beta {c['heading_deg']:g} deg, "
            f"{crest}, noise {100 * c['noise_m']:g} cm")


def trial_config(c: dict, duration_s: float, seed: int) -> TrialConfig:
    hs, tp = SEA_STATES[int(c["sea_state"])]
    return TrialConfig(speed_m_s=knots_to_m_s(c["speed_kn"]),
                       heading_rad=math.radians(c["heading_deg"]), hs_m=hs, tp_s=tp,
                       spreading_s=float(c["spreading"]), noise_m=float(c["noise_m"]),
                       duration_s=float(duration_s), seed=int(seed))


def trial_setup(trial, config: StreamingConfig | None = None) -> EngineSetup:
    """The engine setup of a simulated trial (its ship, speed, mean heading and probe)."""
    cfg = trial.config
    return EngineSetup(transfer_function=trial.sea.tf, speed_m_s=cfg.speed_m_s,
                       heading_rad=cfg.heading_rad, probe_x_m=trial.sea.probe_x_m,
                       config=config or StreamingConfig())


def simulate_condition(c: dict, duration_s: float, seed: int):
    """(trial, engine setup) for a condition: the kernel is that of the trial's mean heading."""
    trial = simulate(trial_config(c, duration_s, seed))
    return trial, trial_setup(trial)


def run_engine(trial, setup: EngineSetup, method: str, online_pitch: bool = True,
               config: StreamingConfig | None = None, on_prediction=None):
    """The streaming engine over a trial's probe record; (stamps, traj, stds, valid, engine).
    ``on_prediction`` also gets each Prediction (heave, covariances)."""
    cfg = replace(config or setup.config, method=method)
    engine = make_engine(replace(setup, config=cfg))
    extra = (trial.t_s, trial["pitch"]) if online_pitch else (None, None)
    return run_stream(engine, trial.t_s, trial["eta_probe"], *extra,
                      on_prediction=on_prediction) + (engine,)


def horizon_index(horizons_s, dt: float) -> np.ndarray:
    return np.rint(np.asarray(horizons_s, float) / dt).astype(int)


def fir_bound(eta, pitch, dt: float, horizons_s, effective_length_s: float = 36.0,
              split: int | None = None) -> list[float]:
    """Linear-optimal bound: LS FIR (tau_e of past probe samples -> theta(t+T)) per horizon.

    Rows are prediction instants k (window eta[k-N+1..k]); fitted on rows whose target
    k + h lies before ``split`` (default: half the record), scored on rows k >= split.
    """
    eta = np.asarray(eta, float)
    pitch = np.asarray(pitch, float)
    n = eta.size
    split = n // 2 if split is None else int(split)
    N = int(round(effective_length_s / dt))
    X = sliding_window_view(eta, N)  # row r = eta[r .. r+N-1], prediction instant k = r+N-1
    k = np.arange(N - 1, n)
    out = []
    for i in horizon_index(horizons_s, dt):
        train = k + i < split
        test = (k >= split) & (k + i < n)
        coef, *_ = np.linalg.lstsq(X[train], pitch[k[train] + i], rcond=1e-10)
        truth = pitch[k[test] + i]
        err = X[test] @ coef - truth
        out.append(float(np.sqrt(np.mean(err ** 2) / np.mean(truth ** 2))))
    return out


def ar_pitch_forecast(pitch, dt: float, horizons_s, order: int = 32, decimation: int = 5,
                      split: int | None = None) -> list[float]:
    """Motion-only AR predictor: Burg AR(order) on the pitch decimated by ``decimation``,
    fitted on pitch[:split], forecasts theta(t + T) from the pitch history up to t, scored
    on t >= split (the same forecast matrices as the wave model, no wave input)."""
    pitch = np.asarray(pitch, float)
    n = pitch.size
    split = n // 2 if split is None else int(split)
    idx = horizon_index(horizons_s, dt)
    d, p = decimation, order
    a, q = burg(pitch[:split][::-1][::d][::-1], p)
    n_fine = max(int(idx.max()), 1)
    ss = build_state_space(a, q, 0.0, d, n_fine, n_fine)
    k = np.arange(max(split, d * (p - 1)), n)
    lags = d * np.arange(p)
    X = pitch[k[:, None] - lags[None, :]]  # state [theta_k, theta_{k-d}, ...]
    out = []
    for i in idx:
        sel = k + i < n
        pred = X[sel, 0] if i == 0 else X[sel] @ ss.gain[i - 1]
        truth = pitch[k[sel] + i]
        out.append(float(np.sqrt(np.mean((pred - truth) ** 2) / np.mean(truth ** 2))))
    return out


# ------------------------------------------------------------------------ output helpers

def add_flags(ap: argparse.ArgumentParser, quick_help: str) -> argparse.ArgumentParser:
    """The flags every benchmark has: ``--quick``, ``--docs`` and ``--docs-dir``."""
    ap.add_argument("--quick", action="store_true", help=quick_help)
    ap.set_defaults(quick_help=quick_help)
    ap.add_argument("--docs", action="store_true",
                    help=f"also write the figures as {DOCS_DIR}/<script>.md (MyST)")
    ap.add_argument("--docs-dir", default=None, metavar="DIR",
                    help=f"folder of the --docs page (default {DOCS_DIR})")
    return ap


def parser(description: str, quick_help: str) -> argparse.ArgumentParser:
    """The flags of :func:`add_flags` (``quick_help``: what ``--quick`` shortens), ``--json``
    and ``--seed``."""
    ap = argparse.ArgumentParser(description=description)
    add_flags(ap, quick_help)
    ap.add_argument("--json", action="store_true", help="also print one JSON object at the end")
    ap.add_argument("--seed", type=int, default=1, help="trial seed (default 1)")
    return ap


def fmt(x, spec: str = ".3f") -> str:
    if x is None or (isinstance(x, float) and not math.isfinite(x)):
        return "n/a"
    return format(x, spec)


def pooled_windows(figures: list) -> dict:
    """Landing-window figures of several runs (``window_result``'s per rule) pooled: counts
    summed, rates recomputed."""
    go, fg = sum(r["go_calls"] for r in figures), sum(r["false_gos"] for r in figures)
    ann = sum(r["announcements"] for r in figures)
    fa = sum(r["false_announcements"] for r in figures)
    q, got = sum(r["quiet_periods"] for r in figures), sum(r["announced"] for r in figures)
    return {"go": go, "false_go": fg / go if go else math.nan, "ann": ann,
            "false_ann": fa / ann if ann else math.nan, "quiet": q,
            "avail": got / q if q else math.nan}


def percent(x: float) -> str:
    """A share as a percentage with one decimal, "n/a" when undefined."""
    return "n/a" if not math.isfinite(x) else f"{100 * x:.1f}"


def emit_json(args, obj) -> None:
    if args.json:
        print(json.dumps(obj, default=float))


class Timer:
    def __enter__(self):
        self.t0 = time.perf_counter()
        return self

    def __exit__(self, *exc):
        self.s = time.perf_counter() - self.t0
