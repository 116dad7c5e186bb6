"""Offline evaluation: run the streaming engine over a wave record and score it against pitch
(and heave, where a simulated bag has the true heave; landing windows: :mod:`.window_evaluation`).

The streaming path replays the record into the engine sample by sample (the exact code the
node runs, :func:`~..engine.replay.replay`); with the measured pitch (``online_pitch``, the
default) the pitch is interleaved by stamp as the node gets it from /ship/imu, which sets only
the std's model-error term and the online skill.  The batch path resamples the whole record
with ``np.interp`` and applies the same weight matrices as one FIR; on a clean record both
agree to rounding.  Scores per horizon T: Kaplan's relative error sigma_eps / sigma_theta,
skipping the first tau_e + T seconds and every invalid prediction.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from dataclasses import asdict, replace

import numpy as np
from numpy.lib.stride_tricks import sliding_window_view

from ..engine.config import StreamingConfig
from ..engine.engine import StreamingPredictor
from ..engine.plan import build_plan
from ..engine.replay import RawHistory, replay
from ..engine.setup import EngineSetup, make_engine
from ..engine.wave_forecast import KalmanWaveForecaster
from .ship_record import ShipRecord
from .wave_evaluation import (
    evaluate_wave_forecast,  # noqa: F401 -- its home before
    scored_window,
)

DEFAULT_HORIZONS_S = tuple(float(h) for h in range(13))


def _horizon_index(config: StreamingConfig, horizons_s) -> np.ndarray:
    dt = config.grid_dt_s
    idx = np.rint(np.asarray(horizons_s, dtype=float) / dt).astype(int)
    n_h = int(round(config.max_horizon_s / dt)) + 1
    if np.any(idx < 0) or np.any(idx >= n_h):
        raise ValueError(f"horizons must lie in [0, {config.max_horizon_s}] s")
    return idx


def run_stream(engine: StreamingPredictor, t_wave, eta, t_pitch=None, pitch=None,
               on_prediction: Callable | None = None, ship: ShipRecord | None = None,
               radar=None):
    """Replay a record into ``engine``; returns (stamps, trajectories, stds, valid).

    With ``t_pitch``/``pitch`` (the measured pitch record, stamps increasing) the pitch is
    interleaved by stamp (:func:`~..engine.replay.replay`), none after the last wave sample;
    so are the ship's measured speed, yaw (the kernel follows them) and heave (it scores the
    heave predictions, their std) of ``ship``, and the
    wave-radar scans of ``radar`` (a :class:`~..bags.radar_scans.RadarScans`, by log time).
    ``on_prediction`` also gets each :class:`~..engine.config.Prediction`.
    """
    if (t_pitch is None) != (pitch is None):
        raise ValueError("give both t_pitch and pitch, or neither")
    stamps, trajs, stds, valid = [], [], [], []

    def keep(p):
        stamps.append(p.stamp_s)
        trajs.append(p.trajectory_rad)
        stds.append(p.trajectory_std_rad)
        valid.append(p.valid)
        if on_prediction is not None:
            on_prediction(p)

    ship = ship or ShipRecord()
    history = RawHistory(np.asarray(t_wave, float), np.asarray(eta, float),
                         np.asarray(t_pitch, float) if t_pitch is not None else np.zeros(0),
                         np.asarray(pitch, float) if pitch is not None else np.zeros(0),
                         ship.speed_t, ship.speed_m_s, ship.yaw_t, ship.yaw_rad,
                         radar.scans if radar is not None else (),
                         radar.log_times_ns * 1e-9 if radar is not None else (),
                         ship.heave_t, ship.heave_m, ship.heave_var_m2)
    replay(engine, history, keep, trailing_pitch=False)
    n_h = engine.n_h
    return (np.asarray(stamps), np.asarray(trajs).reshape(-1, n_h),
            np.asarray(stds).reshape(-1, n_h), np.asarray(valid, bool))


def stream_predictions(t_wave, eta, kernel: Callable, config: StreamingConfig | None = None,
                       t_pitch=None, pitch=None, heave_kernel: Callable | None = None):
    """The engine for ``kernel`` (and ``heave_kernel``, K_z, as the node has: the warm
    start's std models the sensor's settling error with it) over a record
    (:func:`run_stream`); returns (stamps, trajectories, stds, valid, engine)."""
    engine = StreamingPredictor(kernel, config, heave_kernel=heave_kernel)
    return run_stream(engine, t_wave, eta, t_pitch, pitch) + (engine,)


def batch_predictions(t_wave, eta, kernel: Callable, config: StreamingConfig | None = None):
    """Vectorised path (no input hygiene: the record must be clean and increasing).

    Returns (stamps, trajectories, valid) on the same grid as :func:`stream_predictions`.
    The wave model follows the engine's schedule: each periodic refit is fitted on the
    record up to the grid sample it falls due at (k) and used from grid sample
    k + ``background_delay_s`` / dt on, as the engine applies its background jobs.
    """
    config = config or StreamingConfig()
    if config.method == "adaptive":
        raise ValueError("the batch path has no 'adaptive' (it learns from the measured pitch "
                         "online): use the streaming path")
    t_wave = np.asarray(t_wave, float)
    eta = np.asarray(eta, float)
    dt = config.grid_dt_s
    k0 = int(math.ceil(t_wave[0] / dt - 1e-6))
    k1 = int(math.floor(t_wave[-1] / dt + 1e-6))
    stamps = np.arange(k0, k1 + 1) * dt
    g = np.interp(stamps, t_wave, eta)
    fc = KalmanWaveForecaster(dt, config.wave,
                              n_cov=int(round(config.max_horizon_s / dt))
                              + int(round(config.noncausal_span_s / dt)), defer_refits=True)
    plan = build_plan(kernel, config, fc.n_fine)
    n_taps = plan.w_rev.shape[1]
    n = g.size
    traj = np.full((n, plan.w_rev.shape[0]), np.nan)
    valid = np.zeros(n, bool)
    if n >= n_taps:
        traj[n_taps - 1:] = sliding_window_view(g, n_taps) @ plan.w_rev.T
        valid[n_taps - 1:] = True
    if plan.method == "hybrid":
        # the engine's schedule: a refit due after the step at grid sample k is fitted on the
        # samples up to k and installed before the step at k + D (the first fit inline)
        delay = max(1, int(round(config.background_delay_s / dt)))
        pending = []  # (install at k, model)
        gains = {}
        for k in range(n):
            while pending and pending[0][0] <= k:
                fc.install(pending.pop(0)[1])
            fc.step(g[k], lambda m, k=k: g[max(0, k - m + 1):k + 1])
            if fc.refit_due:
                pending.append((k + delay, fc.fit(g[max(0, k - fc.fit_samples + 1):k + 1])))
                fc.refit_started()
            if not fc.ready:
                valid[k] = False
                continue
            if fc.version not in gains:
                gains = {fc.version: plan.w_fore @ fc.model.gain}
            if valid[k]:
                traj[k] += gains[fc.version] @ fc.x
    return stamps, traj, valid


def score(stamps, traj, valid, horizons_s, t_pitch, pitch, config: StreamingConfig,
          t_start: float, stds=None, score_from_s: float = 0.0,
          instants_from_s: float = -math.inf) -> dict:
    """Per-horizon relative rms error, correlation, samples (and 1/2-sigma coverage); only
    predictions for instants t + T >= ``t_start`` + ``score_from_s`` are scored, and only
    those made at t >= ``instants_from_s`` (every horizon on the same prediction instants)."""
    idx = _horizon_index(config, horizons_s)
    t_pitch = np.asarray(t_pitch, float)
    pitch = np.asarray(pitch, float)
    out = {"horizons_s": [float(i * config.grid_dt_s) for i in idx], "relative_rms_error": [],
           "correlation": [], "samples": [], "rms_error_rad": [], "pitch_rms_rad": [],
           "coverage_1sigma": [], "coverage_2sigma": []}
    for i in idx:
        T = i * config.grid_dt_s
        ok = (valid & (stamps >= t_start + config.effective_length_s + T - 1e-9)
              & (stamps >= instants_from_s - 1e-9)
              & (stamps + T >= max(t_pitch[0], t_start + score_from_s - 1e-9))
              & (stamps + T <= t_pitch[-1]))
        ok &= np.isfinite(traj[:, i])
        n = int(ok.sum())
        out["samples"].append(n)
        if n < 2:
            for key in ("relative_rms_error", "correlation", "rms_error_rad", "pitch_rms_rad",
                        "coverage_1sigma", "coverage_2sigma"):
                out[key].append(math.nan)
            continue
        truth = np.interp(stamps[ok] + T, t_pitch, pitch)
        pred = traj[ok, i]
        err = pred - truth
        rms_e = float(np.sqrt(np.mean(err ** 2)))
        rms_t = float(np.sqrt(np.mean(truth ** 2)))
        out["rms_error_rad"].append(rms_e)
        out["pitch_rms_rad"].append(rms_t)
        out["relative_rms_error"].append(rms_e / rms_t if rms_t > 0 else math.nan)
        out["correlation"].append(float(np.corrcoef(pred, truth)[0, 1]))
        if stds is not None:
            z = np.abs(err) / stds[ok, i]
            out["coverage_1sigma"].append(float(np.mean(z <= 1.0)))
            out["coverage_2sigma"].append(float(np.mean(z <= 2.0)))
        else:
            out["coverage_1sigma"].append(math.nan)
            out["coverage_2sigma"].append(math.nan)
    return out


def evaluate(t_wave, eta, t_pitch, pitch, kernel: Callable,
             config: StreamingConfig | None = None, horizons_s=DEFAULT_HORIZONS_S,
             path: str = "streaming", online_pitch: bool = True) -> dict:
    """Score the predictor on a record.  ``path`` = 'streaming' (the engine) or 'batch'.

    ``online_pitch``: feed the pitch record to the streaming engine as it would arrive (see
    :func:`stream_predictions`), so its std includes the measured model-error term.

    Returns {"method", "path", "horizons_s", "relative_rms_error", "correlation", "samples",
    "rms_error_rad", "pitch_rms_rad", "coverage_1sigma", "coverage_2sigma", "counters"}.
    """
    config = config or StreamingConfig()
    t_wave = np.asarray(t_wave, float)
    if path == "streaming":
        extra = (t_pitch, pitch) if online_pitch else (None, None)
        stamps, traj, stds, valid, engine = stream_predictions(t_wave, eta, kernel, config,
                                                               *extra)
        counters = dict(engine.counters)
    elif path == "batch":
        stamps, traj, valid = batch_predictions(t_wave, eta, kernel, config)
        stds, counters = None, {}
    else:
        raise ValueError("path must be 'streaming' or 'batch'")
    res = {"method": config.method, "path": path}
    res.update(score(stamps, traj, valid, horizons_s, t_pitch, pitch, config,
                     float(t_wave[0]), stds))
    res["counters"] = counters
    return res


def heave_score(stamps, traj, valid, horizons_s, t_heave, heave, config: StreamingConfig,
                t_start: float, stds=None, score_from_s: float = 0.0) -> dict:
    """:func:`score` of heave predictions against the true heave: its keys with ``heave_`` in
    front (``heave_rms_error_m``, ``heave_rms_m`` for the rms ones)."""
    r = score(stamps, traj, valid, horizons_s, t_heave, heave, config, t_start, stds,
              score_from_s)
    del r["horizons_s"]
    names = {"rms_error_rad": "heave_rms_error_m", "pitch_rms_rad": "heave_rms_m"}
    return {names.get(k, "heave_" + k): v for k, v in r.items()}


def evaluate_bag(path, setup: EngineSetup, horizons_s=(0.0, 2.0, 4.0, 6.0, 8.0),
                 series_horizon_s: float | None = None, wave_topic: str = "/wave_height",
                 pitch_topic: str = "/ship/imu", online_pitch: bool = True,
                 heave_topic: str = "/sim/heave", windows: dict | None = None,
                 score_from_s: float = 0.0, velocity_topic: str = "/ship/velocity") -> dict:
    """``ship-motion-predictor evaluate``: the engine of ``setup`` over a bag's wave record.

    Predictions are scored against the pitch of ``pitch_topic``, and the heave ones
    (:func:`heave_score`) against ``heave_topic`` if the bag has it.  The result is
    :func:`evaluate`'s dict plus the trial conditions and a ``series`` (stamps t + T,
    predicted, std and measured pitch at ``series_horizon_s``, default the largest horizon
    <= 6 s) for plotting.  ``online_pitch``: feed the measured pitch (and the heave measured
    from the IMU's specific force) in time order (the stds' model-error terms, online
    skill).  ``windows`` (name -> :class:`~..deck.landing_window.WindowSettings`): also
    score the landing-window calls (``result["windows"]``, :mod:`.window_evaluation`; needs
    ``online_pitch``).
    ``score_from_s``: score only the instants at least this long after the first wave sample
    (``result["scored_window"]`` says which); the engine still runs over the whole record.
    The kernel follows the speed of ``velocity_topic`` and the yaw of ``pitch_topic`` as
    ``setup.config.follow`` says, as the node does (``result["kernel_swaps"]``).
    """
    from ..bags import trial_bags as bag_io
    from .window_evaluation import WindowCalls, bag_actual_motion, window_result

    horizons = [float(h) for h in horizons_s]
    base = setup.config
    cfg = replace(base, max_horizon_s=max(base.max_horizon_s, max(horizons)),
                  window_correlation=base.window_correlation or bool(windows))
    t_wave, eta = bag_io.read_point_z(path, wave_topic)
    t_pitch, pitch, pitch_rate = bag_io.read_attitude(path, topic=pitch_topic)
    if t_wave.size < 2:
        raise bag_io.BagError(f"{path}: {wave_topic} holds fewer than two samples")
    if t_pitch.size < 2:
        raise bag_io.BagError(f"{path}: {pitch_topic} holds fewer than two samples")
    if windows and not online_pitch:
        raise ValueError("landing windows need the online pitch (their trust horizon)")
    t_heave = true_heave = None
    if heave_topic and heave_topic in bag_io.list_topics(path):
        t_heave, true_heave = bag_io.read_point_z(path, heave_topic)
    setup = replace(setup, config=cfg).resolved()
    engine = make_engine(setup)
    extra = (t_pitch, pitch) if online_pitch else (None, None)
    heave_rows = []
    calls = WindowCalls(engine, windows) if windows else None

    def keep(p):
        heave_rows.append((p.heave_trajectory_m, p.heave_trajectory_std_m))
        if calls is not None:
            calls(p)

    ship = ShipRecord.from_bag(path, cfg.follow, velocity_topic, pitch_topic, online_pitch)
    radar = None
    if cfg.method == "radar":  # the scans of /wave_radar/elevation (BagError without)
        from ..bags.radar_scans import read_radar_scans
        radar = read_radar_scans(path)
    stamps, traj, stds, valid = run_stream(engine, t_wave, eta, *extra, on_prediction=keep,
                                           ship=ship, radar=radar)
    res = {"method": cfg.method, "path": "streaming", "bag": str(path)}
    res.update(score(stamps, traj, valid, horizons, t_pitch, pitch, cfg,
                     float(t_wave[0]), stds, score_from_s))
    res["scored_window"] = scored_window(t_wave, score_from_s)
    res["counters"] = dict(engine.counters)
    res["kernel_swaps"] = engine.counters["kernel_swaps"]
    if online_pitch:
        res["online_skill"] = asdict(engine.online_skill())
        res["heave_online_skill"] = asdict(engine.residuals.heave.online_skill(engine.horizons_s))
    if t_heave is not None and t_heave.size >= 2:
        z, z_std = (np.array(a).reshape(-1, engine.n_h) for a in zip(*heave_rows))
        res.update(heave_score(stamps, z, valid, horizons, t_heave, true_heave, cfg,
                               float(t_wave[0]), z_std, score_from_s))
    if calls is not None:
        actual, pitch_source = bag_actual_motion(
            path, (pitch_topic, t_pitch, pitch, pitch_rate), t_heave, true_heave, cfg.grid_dt_s,
            float(stamps[valid][0]) if valid.any() else float(stamps[-1]))
        res["windows"] = window_result(calls, actual, heave_topic if t_heave is not None
                                       else "none (pitch part only)", pitch_source)
    res["conditions"] = {"ship": setup.transfer_function.name, "speed_m_s": setup.speed_m_s,
                         "heading_deg": math.degrees(setup.heading_rad),
                         "probe_x_m": setup.probe_x_m,
                         "effective_length_s": cfg.effective_length_s,
                         "rate_hz": 1.0 / cfg.grid_dt_s}
    sh = series_horizon_s
    if sh is None:
        sh = max([h for h in horizons if h <= 6.0] or [horizons[0]])
    j = int(round(sh / cfg.grid_dt_s))
    ok = (valid & np.isfinite(traj[:, j])
          & (stamps >= t_wave[0] + cfg.effective_length_s + sh - 1e-9)
          & (stamps + sh <= t_pitch[-1]))
    t_for = stamps[ok] + sh
    res["series"] = {"horizon_s": sh, "t_s": (t_for - t_wave[0]).tolist(),
                     "predicted_rad": traj[ok, j].tolist(), "std_rad": stds[ok, j].tolist(),
                     "measured_rad": np.interp(t_for, t_pitch, pitch).tolist()}
    tk = np.arange(-10.0, cfg.effective_length_s + sh + cfg.grid_dt_s / 2, cfg.grid_dt_s)
    res["series"]["kernel_t_s"] = tk.tolist()
    res["series"]["kernel_rad_per_m_s"] = engine.kernel(tk).tolist()
    return res


def format_table(result: dict) -> str:
    """A plain-text table of one evaluation result (pitch with heave, or wave forecast)."""
    lines = []
    cond = result.get("conditions")
    if cond:
        lines.append(f"{result['method']} on {result.get('bag', '')}: {cond['ship']}, "
                     f"V = {cond['speed_m_s']:.2f} m/s, beta = {cond['heading_deg']:g} deg, "
                     f"x1 = {cond['probe_x_m']:.2f} m, tau_e = {cond['effective_length_s']:g} s")
    else:
        lines.append(f"{result['method']}")
    cols = [("horizon_s", "T (s)", "{:>8.1f}"),
            ("relative_rms_error", "rel.rms", "{:>8.3f}"),
            ("persistence_relative_rms_error", "persist", "{:>8.3f}"),
            ("correlation", "corr", "{:>8.3f}"),
            ("coverage_1sigma", "in 1sig", "{:>8.2f}"),
            ("coverage_2sigma", "in 2sig", "{:>8.2f}"),
            ("heave_relative_rms_error", "z rel.", "{:>8.3f}"),
            ("heave_correlation", "z corr", "{:>8.3f}"),
            ("heave_coverage_2sigma", "z in 2s", "{:>8.2f}"),
            ("samples", "samples", "{:>8d}")]
    cols = [c for c in cols if c[0] == "horizon_s" or c[0] in result]
    lines.append("".join(f"{title:>9}" for _, title, _ in cols))
    for i, h in enumerate(result["horizons_s"]):
        row = []
        for key, _, fmt in cols:
            v = h if key == "horizon_s" else result[key][i]
            row.append(" " + (f"{'n/a':>8}" if isinstance(v, float) and math.isnan(v)
                              else fmt.format(v)))
        lines.append("".join(row))
    rejected = {k: v for k, v in result.get("counters", {}).items()
                if k in ("nan", "inf", "out_of_range", "spike_rate", "spike", "backwards",
                         "repeated", "gaps_bridged", "long_gaps") and v}
    if rejected:
        lines.append("input hygiene: " + ", ".join(f"{k} {v}" for k, v in rejected.items()))
    if "windows" in result:
        from .window_evaluation import format_windows

        lines.append(format_windows(result["windows"]))
    return "\n".join(lines)


def score_recorded_predictions(path, topic: str = "/predicted_pitch",
                               pitch_topic: str = "/ship/imu") -> dict:
    """Score the predictions a live predictor published (and the recorder kept) in ``path``.

    ``topic`` holds geometry_msgs/PoseWithCovarianceStamped whose stamp is the instant the
    prediction is for; each is compared with the measured pitch interpolated to that instant.
    """
    from ..bags import trial_bags as bag_io

    msgs = bag_io.read_topic(path, topic)
    if not msgs:
        raise bag_io.BagError(f"{path}: no messages on {topic}")
    t_pitch, pitch = bag_io.read_pitch(path, topic=pitch_topic)
    stamps = np.array([m.header.stamp.sec + 1e-9 * m.header.stamp.nanosec for _, m in msgs])
    q = np.array([[m.pose.pose.orientation.x, m.pose.pose.orientation.y,
                   m.pose.pose.orientation.z, m.pose.pose.orientation.w] for _, m in msgs])
    pred = bag_io.quaternion_pitch(q[:, 0], q[:, 1], q[:, 2], q[:, 3])
    std = np.sqrt([m.pose.covariance[28] for _, m in msgs])
    ok = (stamps >= t_pitch[0]) & (stamps <= t_pitch[-1])
    truth = np.interp(stamps[ok], t_pitch, pitch)
    err = pred[ok] - truth
    rms_t = float(np.sqrt(np.mean(truth**2)))
    return {"topic": topic, "samples": int(ok.sum()),
            "relative_rms_error": float(np.sqrt(np.mean(err**2)) / rms_t),
            "correlation": float(np.corrcoef(pred[ok], truth)[0, 1]),
            "coverage_1sigma": float(np.mean(np.abs(err) <= std[ok])),
            "coverage_2sigma": float(np.mean(np.abs(err) <= 2 * std[ok]))}
