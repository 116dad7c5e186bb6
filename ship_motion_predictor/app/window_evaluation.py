"""``evaluate --windows``: go/no-go calls from the engine's deck forecasts, scored against the
actual deck motion (:mod:`..deck.scoring`), beside the baseline without prediction.

At each prediction instant t the deck forecast goes through
:func:`..deck.landing_window.assess` with the trust horizon from the engine's online skill at
that instant (:class:`..deck.forecast.WindowCaller`, as the predictor node; it needs the
measured pitch fed online).  The actual motion (:func:`bag_actual_motion`): the attitude of a
simulated bag's truth IMU (``/sim/imu``), else the measured one, and the true heave
(``/sim/heave``; without it the pitch part alone), on the grid; deck points z - x theta; their
velocities dz/dt - x dtheta/dt with the gyro's pitch rate where the IMU gives one (a finite
difference of a measured attitude would carry its noise times 10 Hz: 0.02 deg rms makes
0.37 m/s at the ramp), else by finite differences.
"""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np

from ..bags import trial_bags as bag_io
from ..deck.deck_points import DEFAULT_POINTS, grid_derivative, point_motion
from ..deck.forecast import WindowCaller
from ..deck.landing_window import DEFAULT_TRUST_THRESHOLD, LandingWindow, WindowSettings, assess
from ..deck.reliability import reliability
from ..deck.scoring import Calls, MotionSeries, announcements, baseline_calls, score
from ..engine.config import Prediction

LEAD_S = 5.0  #: announced this far ahead counts as available (Kaplan's 5 s to act)


class WindowCalls:
    """``on_prediction`` hook of a replay: the landing-window call of each prediction, for
    each named :class:`WindowSettings` (several rules from one run)."""

    def __init__(self, engine, settings: dict[str, WindowSettings], points=DEFAULT_POINTS,
                 trust_threshold: float = DEFAULT_TRUST_THRESHOLD):
        self.engine = engine
        self.settings = settings
        self.caller = WindowCaller(points, trust_threshold)
        self.calls: dict[str, list[LandingWindow]] = {name: [] for name in settings}
        self.trust_s: list[float] = []

    def __call__(self, pred: Prediction) -> None:
        trust = self.caller.trust(self.engine, pred.stamp_s, pred.trust_horizon_s)
        traj = self.caller.forecast(pred)
        odds = {}
        for name, s in self.settings.items():
            if s.limits not in odds:
                odds[s.limits] = self.caller.odds(pred, traj, s)
            self.calls[name].append(assess(traj, s, trust, stamp_s=pred.stamp_s,
                                           refilling=not pred.valid, odds=odds[s.limits]))
        self.trust_s.append(trust)


def actual_motion(t_pitch, pitch, t_heave, heave, dt: float, t_from: float,
                  points=DEFAULT_POINTS, pitch_rate=None) -> MotionSeries:
    """The deck motion on the grid k dt from ``t_from`` to the end of the records: pitch,
    heave (zero if ``t_heave`` is None), z and vz of each point; ``pitch_rate`` (rad/s at the
    ``t_pitch`` stamps; None: the derivative of ``pitch``) gives the vz's pitch part."""
    t_pitch = np.asarray(t_pitch, float)
    t_end = t_pitch[-1] if t_heave is None else min(t_pitch[-1], np.asarray(t_heave)[-1])
    t = np.arange(math.ceil(t_from / dt - 1e-6), math.floor(t_end / dt + 1e-6) + 1) * dt
    th = np.interp(t, t_pitch, pitch)
    z = np.zeros_like(t) if t_heave is None else np.interp(t, t_heave, heave)
    values = {"pitch": th, "heave": z}
    th_dot = (grid_derivative(th, dt) if pitch_rate is None
              else np.interp(t, t_pitch, pitch_rate))
    z_dot = grid_derivative(z, dt)
    for p in points:
        values[f"{p.name}_z"] = point_motion(z, th, p.x_m)
        values[f"{p.name}_vz"] = point_motion(z_dot, th_dot, p.x_m)
    return MotionSeries(t, values)


def bag_actual_motion(path, measured: tuple, t_heave, heave, dt: float,
                      t_from: float) -> tuple[MotionSeries, str]:
    """(:func:`actual_motion` of a bag, the attitude topic used): ``/sim/imu`` (a simulated
    trial's truth, without the IMU's noise and bias) where the bag has it, else the
    ``measured`` IMU as already read, (topic, :func:`~..bags.trial_bags.read_attitude`'s
    stamps, pitch, rate); the pitch rate from that IMU's gyro where it gives one."""
    topic, t_pitch, pitch, rate = measured
    if bag_io.TRUE_IMU in bag_io.list_topics(path):
        topic = bag_io.TRUE_IMU
        t_pitch, pitch, rate = bag_io.read_attitude(path, topic)
    return actual_motion(t_pitch, pitch, t_heave, heave, dt, t_from, pitch_rate=rate), topic


def score_calls(actual: MotionSeries, calls: Calls, settings: WindowSettings) -> dict:
    """The :class:`..deck.scoring.WindowScore` of ``calls`` as a dict, with the announcements
    ahead and the false ones among them."""
    out = asdict(score(actual, calls, settings.limits, settings.min_window_s, LEAD_S))
    n, false = announcements(actual, calls, settings.limits, settings.min_window_s)
    out.update(announcements=n, false_announcements=false,
               false_announcement_rate=false / n if n else math.nan)
    return out


def window_result(recorder: WindowCalls, actual: MotionSeries, heave_source: str,
                  pitch_source: str = "") -> dict:
    """``evaluate --windows`` figures: per settings name the predictor's score and call
    states, the baseline's score, the trust horizon's distribution."""
    trust = np.asarray(recorder.trust_s, float)
    first = next(iter(recorder.settings.values()))
    res = {"actual_heave": heave_source, "actual_pitch": pitch_source, "lead_s": LEAD_S,
           "k_sigma": first.k_sigma, "min_window_s": first.min_window_s,
           "limits": {lim.name: [lim.lower, lim.upper] for lim in first.limits},
           "trust_horizon_s": {"median": _pct(trust, 50), "p10": _pct(trust, 10),
                               "p90": _pct(trust, 90),
                               "share_ge_min_window": float(np.mean(
                                   trust >= first.min_window_s)) if trust.size else math.nan},
           "baseline": score_calls(actual, baseline_calls(actual, first.limits,
                                                          first.min_window_s), first),
           "predicted": {}}
    for name, calls in recorder.calls.items():
        c = Calls.from_windows(calls)
        r = score_calls(actual, c, recorder.settings[name])
        r["window_rule"] = recorder.settings[name].window_rule
        r["window_probability"] = recorder.settings[name].probability_required
        r["reliability"] = reliability(
            actual, c.t_s, [w.probability for w in calls], c.time_to_window_s,
            c.window_length_s, recorder.settings[name].limits).as_dict()
        r["states"] = {s: int(np.sum(c.state == s)) for s in ("green", "amber", "red")}
        res["predicted"][name] = r
    return res


def _pct(x: np.ndarray, q: float) -> float:
    return float(np.percentile(x, q)) if x.size else math.nan


def format_windows(res: dict) -> str:
    """The ``--windows`` part of the ``evaluate`` table."""
    lim = ", ".join(f"|{k}| <= {v[1]:.3g}" for k, v in res["limits"].items())
    th = res["trust_horizon_s"]
    lines = [f"landing windows (k = {res['k_sigma']:g}, minimum {res['min_window_s']:g} s; "
             f"{lim}; actual heave: {res['actual_heave']}); trust horizon median "
             f"{th['median']:.1f} s (p10 {th['p10']:.1f}, p90 {th['p90']:.1f})",
             f"{'':>22}{'go calls':>9}{'false go':>9}{'rate %':>8}{'quiet':>7}"
             f"{'>=5s ahd':>9}{'avail %':>8}{'lead s':>7}{'false ann %':>12}"
             f"{'notice %':>9}"]
    rows = [(f"predicted ({n})", r) for n, r in res["predicted"].items()]
    rows.append(("baseline (now)", res["baseline"]))
    for name, r in rows:
        lines.append(f"{name:>22}{r['go_calls']:>9d}{r['false_gos']:>9d}"
                     f"{_f(100 * r['false_go_rate'], 8, 2)}{r['quiet_periods']:>7d}"
                     f"{r['announced']:>9d}{_f(100 * r['availability'], 8, 1)}"
                     f"{_f(r['median_lead_s'], 7, 1)}"
                     f"{_f(100 * r['false_announcement_rate'], 12, 2)}"
                     f"{_f(100 * r['notice_share'], 9, 1)}")
    for name, r in res["predicted"].items():
        rel = r["reliability"]
        bins = ", ".join(f"{b['stated']:.2f}->{b['observed']:.2f} ({b['calls']})"
                         for b in rel["deciles"])
        lines.append(f"window probability ({name}): {rel['calls']} calls, held "
                     f"{_f(100 * rel['climatology'], 0, 1)} %, Brier {_f(rel['brier'], 0, 3)}, "
                     f"skill {_f(rel['brier_skill'], 0, 2)}; stated->observed: {bins}")
    return "\n".join(lines)


def _f(v: float, width: int, digits: int) -> str:
    return f"{'n/a':>{width}}" if not math.isfinite(v) else f"{v:{width}.{digits}f}"

