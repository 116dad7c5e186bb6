"""What the LSO display shows, kept from the contract topics (no ROS here; thread-safe).

Inputs (SI, data stamps in s, wall times from a monotonic clock):
* measured pitch (``/ship/imu``), optionally measured heave (simulation truth),
* deck trajectories (``/deck_motion_trajectory``: horizons, joint names, values, std),
* landing-window calls (``/landing_window`` key values),
* the predictor's ``/diagnostics`` status (its radar line, :mod:`.radar`).

:meth:`DisplayState.snapshot` gives one JSON-ready frame: time axis relative to the newest data
stamp ("now" = 0), the last ``history_s`` of measured pitch and ramp motion, the prediction made
``prediction_lag_s`` earlier over it, the forecast 0..``forecast_s`` with its +-k sigma band
drawn only up to the call's trust horizon (nothing beyond it; nothing while no trust horizon is
known), the limits, the stoplight (forced red when the window or trajectory input is stale:
the display fails closed too), the trust horizon, the call's probability, the radar line
(:mod:`.radar`) and each input's age.

Measured ramp motion: without a heave measurement (a real ship's /ship/imu has none) it is the
pitch part -x_ramp theta; with ``on_heave`` (e.g. /sim/heave) it is z - x_ramp theta.
"""

from __future__ import annotations

import math
import threading
from collections import deque
from dataclasses import dataclass

import numpy as np

from ..deck.deck_points import RAMP
from ..deck.landing_window import DEFAULT_LIMITS, RED
from .radar import DEFAULT_RADAR_STALE_AFTER_S, predictor_values, radar_frame, radar_reading

_DEFAULT = {lim.name: lim for lim in DEFAULT_LIMITS}


@dataclass(frozen=True)
class DisplayConfig:
    history_s: float = 60.0
    forecast_s: float = 12.0
    prediction_lag_s: float = 6.0  #: "the prediction made N s ago" drawn over the measurement
    stale_after_s: float = 1.0  #: wall-clock age beyond which an input is stale
    band_k: float = 2.0  #: forecast band +- k sigma
    ramp_x_m: float = RAMP.x_m
    pitch_limit_deg: tuple = (math.degrees(_DEFAULT["pitch"].lower),
                              math.degrees(_DEFAULT["pitch"].upper))
    ramp_z_limit_m: tuple = (_DEFAULT["ramp_z"].lower, _DEFAULT["ramp_z"].upper)
    radar_stale_after_s: float = DEFAULT_RADAR_STALE_AFTER_S  #: radar scan age shown stale


def _series(*cols, digits=4) -> list:
    """Columns -> lists with NaN/inf as None (JSON has no NaN), rounded."""
    out = []
    for c in cols:
        a = np.round(np.asarray(c, dtype=float), digits)
        out.append([float(v) if math.isfinite(v) else None for v in a.tolist()])
    return out


class DisplayState:
    """Histories and the newest forecast and call; every method may be called from any thread."""

    def __init__(self, config: DisplayConfig = DisplayConfig()):
        self.config = config
        self._lock = threading.Lock()
        self._pitch = deque()  # (stamp, pitch rad)
        self._heave = deque()  # (stamp, heave m)
        self._lagged = deque()  # (target stamp, pitch, pitch std, ramp z, ramp z std)
        self._traj = None  # (stamp, horizons, {name: (values, std)})
        self._window = None  # (values dict, level, message)
        self._radar = None  # (radar reading or None, wall time received)
        self._wall = {"trajectory": None, "window": None, "imu": None}
        self.frames = 0

    # ------------------------------------------------------------------ inputs
    def on_pitch(self, stamp_s: float, pitch_rad: float, wall_s: float) -> None:
        with self._lock:
            self._pitch.append((stamp_s, pitch_rad))
            self._trim(self._pitch, stamp_s)
            self._wall["imu"] = wall_s

    def on_heave(self, stamp_s: float, heave_m: float) -> None:
        with self._lock:
            self._heave.append((stamp_s, heave_m))
            self._trim(self._heave, stamp_s)

    def on_trajectory(self, stamp_s: float, horizons_s, names, positions, std,
                      wall_s: float) -> None:
        h = np.asarray(horizons_s, dtype=float)
        pos = np.asarray(positions, dtype=float).reshape(h.size, len(names))
        sd = np.asarray(std, dtype=float).reshape(h.size, len(names)) if np.size(std) \
            else np.full(pos.shape, math.nan)
        cols = {n: (pos[:, i], sd[:, i]) for i, n in enumerate(names)}
        lag = self.config.prediction_lag_s
        row = [stamp_s + lag]
        for name in ("pitch", "ramp_z"):
            v, s = cols.get(name, (np.full(h.size, math.nan),) * 2)
            ok = h.size > 0 and h[0] <= lag <= h[-1]
            row += [float(np.interp(lag, h, v)) if ok else math.nan,
                    float(np.interp(lag, h, s)) if ok else math.nan]
        with self._lock:
            self._traj = (stamp_s, h, cols)
            self._lagged.append(tuple(row))
            self._trim(self._lagged, stamp_s + lag)
            self._wall["trajectory"] = wall_s

    def on_window(self, values: dict, level: int, message: str, wall_s: float) -> None:
        with self._lock:
            self._window = (dict(values), int(level), message)
            self._wall["window"] = wall_s

    def on_diagnostics(self, statuses, wall_s: float) -> None:
        """``(name, key values)`` of one /diagnostics message; the predictor's status sets
        the radar line (other statuses are ignored)."""
        values = predictor_values(statuses)
        if values is not None:
            with self._lock:
                self._radar = (radar_reading(values), wall_s)

    def _trim(self, buf: deque, newest: float) -> None:
        """Drop what is older than the chart needs; a jump back in time (a bag played again)
        starts the history afresh."""
        if len(buf) > 1 and buf[-2][0] > newest + 1.0:
            last = buf.pop()
            buf.clear()
            buf.append(last)
        keep = self.config.history_s + self.config.prediction_lag_s + 5.0
        while buf and buf[0][0] < newest - keep:
            buf.popleft()

    # ------------------------------------------------------------------ output
    def ages(self, wall_s: float) -> dict:
        """Wall-clock age (s) of each input, None if never received."""
        with self._lock:
            return {k: _age(wall_s - v if v is not None else math.inf)
                    for k, v in self._wall.items()}

    def snapshot(self, wall_s: float) -> dict:
        c = self.config
        with self._lock:
            pitch = np.array(self._pitch, dtype=float).reshape(-1, 2)
            heave = np.array(self._heave, dtype=float).reshape(-1, 2)
            lagged = np.array(self._lagged, dtype=float).reshape(-1, 5)
            traj, window, radar = self._traj, self._window, self._radar
            ages = {k: (wall_s - v if v is not None else math.inf)
                    for k, v in self._wall.items()}
            self.frames += 1
            frame = self.frames
        stamps = [pitch[-1, 0] if pitch.size else -math.inf, traj[0] if traj else -math.inf]
        now = max(stamps)
        if not math.isfinite(now):
            now = 0.0
        t0 = now - c.history_s
        out = {"frame": frame, "now_s": now, "ages_s": {k: _age(v) for k, v in ages.items()},
               "stale_after_s": c.stale_after_s, "band_k": c.band_k,
               "prediction_lag_s": c.prediction_lag_s, "history_s": c.history_s,
               "forecast_s": c.forecast_s,
               "limits": {"pitch_deg": list(c.pitch_limit_deg), "ramp_z_m": list(c.ramp_z_limit_m)},
               "ramp_source": "z - x theta (measured heave)" if heave.size else
               "-x theta (pitch part; heave not measured)"}
        pm = pitch[pitch[:, 0] >= t0]
        ramp = -c.ramp_x_m * pm[:, 1]
        if heave.size and pm.size:
            ramp = ramp + np.interp(pm[:, 0], heave[:, 0], heave[:, 1], left=np.nan, right=np.nan)
        lg = lagged[(lagged[:, 0] >= t0) & (lagged[:, 0] <= now)]
        deg = 180.0 / math.pi
        out["pitch"] = {"measured": _series(pm[:, 0] - now, pm[:, 1] * deg),
                        "lagged": _series(lg[:, 0] - now, lg[:, 1] * deg)}
        out["ramp"] = {"measured": _series(pm[:, 0] - now, ramp),
                       "lagged": _series(lg[:, 0] - now, lg[:, 3])}
        out["window"] = w = self._stoplight(window, ages, c.stale_after_s)
        out["trust_end_s"] = trust_end = _trust_end(w, traj, now)
        out["pitch"]["forecast"], out["ramp"]["forecast"] = self._forecast(traj, now, trust_end)
        out["forecast_end_s"] = (out["pitch"]["forecast"][0] or [None])[-1]
        reading, since = (radar[0], wall_s - radar[1]) if radar else (None, 0.0)
        out["radar"] = radar_frame(reading, since, c.radar_stale_after_s)
        return out

    def _forecast(self, traj, now: float, trust_end):
        """Forecast columns (x from now, value, value -+ k sigma) for 0..forecast_s, cut at
        ``trust_end`` (x of the trust horizon; "inf" none, None unknown: nothing drawn)."""
        if traj is None or trust_end is None:
            return _series([], [], [], []), _series([], [], [], [])
        stamp, h, cols = traj
        limit = math.inf if trust_end == "inf" else trust_end
        sel = (h <= self.config.forecast_s + 1e-9) & (stamp + h - now <= limit + 1e-6)
        x = stamp + h[sel] - now
        k = self.config.band_k
        res = []
        for name, scale in (("pitch", 180.0 / math.pi), ("ramp_z", 1.0)):
            v, s = cols.get(name, (np.full(h.size, math.nan),) * 2)
            v, s = v[sel] * scale, s[sel] * scale
            res.append(_series(x, v, v - k * s, v + k * s))
        return res

    @staticmethod
    def _stoplight(window, ages: dict, stale_after_s: float) -> dict:
        stale = [name for name in ("window", "trajectory") if not ages[name] <= stale_after_s]
        if window is None:
            values, level, message = {}, 2, "no landing-window call received"
        else:
            values, level, message = window
        out = {k: values.get(k) for k in ("state", "reason") + _NUMBERS + _PROBABILITIES}
        for k in _NUMBERS:
            out[k] = _number(out[k])
        for k in _PROBABILITIES:  # shown only when a finite probability in [0, 1]
            p = _number(out[k])
            out[k] = p if isinstance(p, float) and 0.0 <= p <= 1.0 else None
        out["level"] = level
        out["reason"] = out["reason"] or message
        out["stale"] = bool(stale)
        if stale:
            worst = max(ages[name] for name in stale)
            out.update(state=RED, level=2, probability=None, probability_required=None, reason=(
                f"NO-GO: {' and '.join(stale)} input stale "
                + (f"({worst:.1f} s)" if math.isfinite(worst) else "(never received)")))
        elif out["state"] not in ("green", "amber", "red"):
            out.update(state=RED, level=2, reason=f"unknown state {out['state']!r}")
        return out


_NUMBERS = ("time_to_window_s", "window_length_s", "time_to_exceedance_s", "trust_horizon_s",
            "k_sigma", "stamp_s")
_PROBABILITIES = ("probability", "probability_required")


def _trust_end(window: dict, traj, now: float):
    """x (s from now) of the call's trust horizon, measured from the call's stamp (else the
    trajectory's, else now); "inf" for an unlimited one, None while none is known (no call,
    or a stale one: it trusts nothing)."""
    trust = window["trust_horizon_s"]
    if trust is None or trust == "-inf" or window["stale"]:
        return None
    if trust == "inf":
        return "inf"
    base = window["stamp_s"]
    if not isinstance(base, float):
        base = traj[0] if traj is not None else now
    return round(base + trust - now, 6)


def _number(text):
    """A contract number ('1.5', 'inf', 'nan') -> float or None for JSON (inf -> 'inf')."""
    try:
        v = float(text)
    except (TypeError, ValueError):
        return None
    if math.isnan(v):
        return None
    return v if math.isfinite(v) else ("inf" if v > 0 else "-inf")


def _age(v: float):
    return round(v, 3) if math.isfinite(v) else None
