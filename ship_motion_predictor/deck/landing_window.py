"""Landing windows from a deck trajectory: limits, a k-sigma margin, a minimum window, fail closed.

A horizon h is *inside* when every limited quantity q satisfies
``lower_q + k std_q(h) <= value_q(h) <= upper_q - k std_q(h)`` (NaN = outside).  Windows are
the inside intervals (crossings interpolated linearly between grid points) clipped to the
trust horizon: nothing beyond it is claimed.  The next window announced (the countdown) is,
by ``WindowSettings.window_rule``: ``trusted`` (default) one whose whole minimum length lies
within the trust horizon; ``trusted_start`` one that starts within the trust horizon and is
inside (with the margin) for its minimum length within the forecast.  Go (green) needs the
minimum window from now within the trust horizon under either rule.

* green (OK): inside from now for at least ``min_window_s`` (and min_window_s <= trust horizon)
* amber (WARN): inside now, but for less than that
* red (ERROR): outside now, or fail-closed: stale input, refilling, no trajectory, or a trust
  horizon (or forecast) shorter than the minimum window.

Default limits (SI), the instantaneous form of STANAG 4154's rms criteria for ship-helicopter
operations (1.5 deg rms pitch, 1.0 m/s rms deck vertical velocity): a Gaussian narrow-band
motion at the rms limit has Rayleigh amplitudes whose significant (mean of the highest third)
value is 2.0 rms, so the values allowed at a given instant are 2 x rms: |pitch| <= 3.0 deg,
|w| <= 2.0 m/s (the same figures as significant single amplitudes for helicopter operations,
NPS TSSE USW 2025 brief).  Ramp |z| <= 1.25 m = nominal hook-to-ramp clearance 14.1 ft at
the 3.5 deg glide slope minus the 10 ft minimum (LSO NATOPS 4.2.7), mirrored downward.
Touchdown |z| <= 0.75 m moves the hook touchdown by one wire spacing (40 ft x tan 3.5 deg).
The minimum window is 5 s: Kaplan (1969) gives 5 s as the minimum prediction time the
aircraft needs to act on a command.  Details and sources: docs/how_it_works.md (deck motion).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from ..engine.status import OnlineSkill
from ..physics.units import FOOT_M
from .deck_points import GLIDE_SLOPE_RAD, DeckTrajectory

GREEN, AMBER, RED = "green", "amber", "red"
#: diagnostic_msgs/DiagnosticStatus level of each state (OK, WARN, ERROR)
LEVELS = {GREEN: 0, AMBER: 1, RED: 2}
#: KeyValue keys of the /landing_window status, in order (the topic contract)
VALUE_KEYS = ("state", "reason", "time_to_window_s", "window_length_s", "time_to_exceedance_s",
              "trust_horizon_s", "k_sigma", "stamp_s", "probability", "probability_required")
_RAMP_Z_M = (14.1 - 10.0) * FOOT_M
_TOUCHDOWN_Z_M = 40.0 * FOOT_M * math.tan(GLIDE_SLOPE_RAD)
#: Relative rms error up to which a horizon is trusted: Kaplan's 0.36-0.49 at ~6 s was
#: "adequate prediction capability".
DEFAULT_TRUST_THRESHOLD = 0.5
#: Measured rms error up to which the stated std is believed (rms error <= 1.2 std): the
#: k-sigma margin assumes a calibrated std; 1.2 allows the sampling scatter of an EW score
#: over ~600 s of correlated errors (measured 0.64-1.06 on the trials:
#: docs/validation/landing_windows.md).
DEFAULT_MAX_STD_RATIO = 1.2
#: display scale and unit by joint-name suffix
_UNITS = {"pitch": (180.0 / math.pi, "deg"), "heave": (1.0, "m"), "z": (1.0, "m"),
          "vz": (1.0, "m/s")}


@dataclass(frozen=True)
class Limit:
    """Allowed range of one joint of the deck trajectory (SI; +-inf for none)."""

    name: str
    lower: float
    upper: float

    def __post_init__(self):
        if not self.lower < self.upper:
            raise ValueError(f"limit {self.name}: lower {self.lower} must be < upper {self.upper}")


def symmetric(name: str, bound: float) -> Limit:
    return Limit(name, -float(bound), float(bound))


DEFAULT_LIMITS = (
    symmetric("pitch", math.radians(2.0 * 1.5)),
    symmetric("ramp_z", round(_RAMP_Z_M, 2)),
    symmetric("touchdown_z", round(_TOUCHDOWN_Z_M, 2)),
    symmetric("ramp_vz", 2.0 * 1.0),
    symmetric("touchdown_vz", 2.0 * 1.0),
)
#: window rules (see the module docstring)
TRUSTED, TRUSTED_START = "trusted", "trusted_start"
WINDOW_RULES = (TRUSTED, TRUSTED_START)


@dataclass(frozen=True)
class WindowSettings:
    limits: tuple[Limit, ...] = DEFAULT_LIMITS
    k_sigma: float = 2.0  #: margin in standard deviations
    min_window_s: float = 5.0  #: minimum operation time
    stale_after_s: float = 1.0  #: input older than this: red
    window_rule: str = TRUSTED  #: which next window is announced (WINDOW_RULES)
    #: 0: windows by the k-sigma margin; in (0, 1): by the probability of the whole window
    #: (the margin unused), see :func:`assess`
    probability_required: float = 0.0

    def __post_init__(self):
        if not (self.k_sigma >= 0 and self.min_window_s > 0 and self.stale_after_s > 0):
            raise ValueError("need k_sigma >= 0, min_window_s > 0, stale_after_s > 0")
        if not 0.0 <= self.probability_required < 1.0:
            raise ValueError("probability_required must lie in [0, 1)")
        if self.window_rule not in WINDOW_RULES:
            raise ValueError(f"window_rule must be one of {WINDOW_RULES}")


@dataclass(frozen=True)
class Window:
    start_s: float  #: from the data instant
    end_s: float

    @property
    def length_s(self) -> float:
        return self.end_s - self.start_s


@dataclass(frozen=True)
class LandingWindow:
    """One go/no-go call (the /landing_window contract); times in s from ``stamp_s``."""

    state: str
    reason: str
    time_to_window_s: float = math.nan
    window_length_s: float = math.nan
    time_to_exceedance_s: float = math.nan
    trust_horizon_s: float = math.nan
    k_sigma: float = math.nan
    stamp_s: float = math.nan
    #: P(the motion stays within the limits over the whole announced window); NaN: none
    probability: float = math.nan
    probability_required: float = math.nan  #: NaN: the k-sigma rule
    windows: tuple[Window, ...] = field(default=(), compare=False)

    @property
    def level(self) -> int:
        return LEVELS[self.state]

    def values(self) -> dict[str, str]:
        """KeyValue texts in contract order (numbers as text; nan / inf where undefined)."""
        out = {}
        for key in VALUE_KEYS:
            v = getattr(self, key)
            out[key] = _number(v) if isinstance(v, float) else str(v)
        return out


def _number(v: float) -> str:
    if math.isnan(v):
        return "nan"
    if math.isinf(v):
        return "inf" if v > 0 else "-inf"
    return repr(round(float(v), 6)) if abs(v) < 1e6 else f"{float(v):.17g}"


def slack(traj: DeckTrajectory, settings: WindowSettings) -> tuple[np.ndarray, np.ndarray]:
    """Per horizon: the smallest distance inside a margin-shrunk band (< 0 = outside; NaN
    values count as -inf) and the index in ``settings.limits`` of the binding limit."""
    cols = []
    k = settings.k_sigma
    for lim in settings.limits:
        v = traj.value(lim.name)
        s = traj.std_of(lim.name)
        with np.errstate(invalid="ignore"):
            d = np.minimum(v - lim.lower, lim.upper - v) - k * s
        cols.append(np.where(np.isnan(d), -np.inf, d))
    if not cols:
        return np.full(traj.horizons_s.shape, np.inf), np.zeros(traj.horizons_s.shape, int)
    m = np.stack(cols, axis=1)
    idx = np.argmin(m, axis=1)
    return m[np.arange(m.shape[0]), idx], idx


def inside_intervals(h: np.ndarray, s: np.ndarray, end_s: float) -> list[Window]:
    """Intervals of [h_0, end_s] where slack ``s`` >= 0; crossings interpolated linearly (a
    non-finite neighbour puts the crossing at the finite sample)."""
    h = np.asarray(h, dtype=float)
    inside = s >= 0
    out = []
    i, n = 0, h.size
    while i < n and h[i] <= end_s:
        if not inside[i]:
            i += 1
            continue
        j = i
        while j + 1 < n and inside[j + 1]:
            j += 1
        a = h[i] if i == 0 else _crossing(h[i - 1], h[i], s[i - 1], s[i])
        b = h[j] if j == n - 1 else _crossing(h[j], h[j + 1], s[j], s[j + 1])
        b = min(b, end_s)
        if b >= a:
            out.append(Window(float(a), float(b)))
        i = j + 1
    return out


def _crossing(h0, h1, s0, s1) -> float:
    if not (math.isfinite(s0) and math.isfinite(s1)):
        return h1 if s1 >= 0 else h0
    return h0 + (h1 - h0) * s0 / (s0 - s1)


def assess(traj: DeckTrajectory | None, settings: WindowSettings, trust_horizon_s: float,
           stamp_s: float = math.nan, input_age_s: float = 0.0, refilling: bool = False,
           odds=None) -> LandingWindow:
    """The landing-window call for the trajectory predicted at ``stamp_s``; ``odds``
    (:class:`.window_probability.OddsSource` of ``traj``) gives the announced window its
    probability, and is needed by the probability rule (``settings.probability_required``)."""
    k = float(settings.k_sigma)
    p_req = settings.probability_required
    base = dict(trust_horizon_s=float(trust_horizon_s), k_sigma=k, stamp_s=float(stamp_s),
                probability_required=p_req if p_req > 0 else math.nan)

    def red(reason, **kw):
        return LandingWindow(RED, reason, **{**base, **kw})

    if not input_age_s <= settings.stale_after_s:
        return red(f"stale input: newest deck trajectory {input_age_s:.1f} s old "
                   f"(> {settings.stale_after_s:g} s)")
    if refilling:
        return red("predictor refilling: no valid prediction")
    if traj is None or traj.horizons_s.size == 0:
        return red("no deck trajectory")
    if not trust_horizon_s >= settings.min_window_s:
        return red(f"trust horizon {trust_horizon_s:.1f} s < minimum window "
                   f"{settings.min_window_s:g} s")
    h = traj.horizons_s
    end = min(float(trust_horizon_s), float(h[-1]))
    if not h[-1] - h[0] >= settings.min_window_s - 1e-9:
        return red(f"forecast {h[-1] - h[0]:.1f} s < minimum window {settings.min_window_s:g} s")
    if p_req > 0:
        if odds is None or odds.correlation is None:
            return red("no window probability: the prediction has no error correlation")
        reach = end if settings.window_rule == TRUSTED else float(h[-1])
        return _probability_call(traj, settings, odds.over(reach), end, base)
    s, binding = slack(traj, settings)
    trusted = wins = inside_intervals(h, s, end)
    if settings.window_rule == TRUSTED_START:  # the countdown may reach beyond the trust
        wins = [w for w in inside_intervals(h, s, float(h[-1])) if w.start_s <= end]
    long = [w for w in wins if w.length_s >= settings.min_window_s - 1e-9]
    ttw = float(long[0].start_s - h[0]) if long else math.inf
    length = float(long[0].length_s) if long else math.nan
    upcoming = (f"next window in {ttw:.1f} s ({length:.1f} s)" if long else
                f"no {settings.min_window_s:g} s window within {end:.1f} s")
    base["windows"] = tuple(wins)
    ahead = _probability(odds, long[0] if long else None)
    if not s[0] >= 0:
        lim = settings.limits[int(binding[0])]
        return red(f"{_describe(traj, lim, 0, k)}; {upcoming}", time_to_window_s=ttw,
                   window_length_s=length, time_to_exceedance_s=0.0, probability=ahead)
    now = trusted[0]
    tte = float(now.end_s - h[0]) if now.end_s < end else math.inf
    if now.length_s >= settings.min_window_s - 1e-9:
        more = f"{tte:.1f} s" if math.isfinite(tte) else f">= {end - h[0]:.1f} s (trusted)"
        return LandingWindow(GREEN, f"within limits for {more}", time_to_window_s=0.0,
                             window_length_s=now.length_s, time_to_exceedance_s=tte,
                             probability=_probability(odds, now), **base)
    jlim = settings.limits[int(binding[min(np.searchsorted(h, now.end_s), h.size - 1)])]
    return LandingWindow(AMBER, f"within limits for {tte:.1f} s only (< "
                         f"{settings.min_window_s:g} s; then {jlim.name}); {upcoming}",
                         time_to_window_s=ttw, window_length_s=length,
                         time_to_exceedance_s=tte, probability=ahead, **base)


def _probability(odds, window: Window | None) -> float:
    over = None if odds is None or window is None else odds.over(window.end_s)
    return math.nan if over is None else over.probability(window.start_s, window.end_s)


def _probability_call(traj: DeckTrajectory, settings: WindowSettings, odds, end: float,
                      base: dict) -> LandingWindow:
    """The probability rule: a window is the longest span from a sub-grid start whose
    probability is >= ``probability_required`` (within the trust horizon, or for
    ``trusted_start`` starting within it); green when one of at least ``min_window_s``
    starts now; amber when the expected motion is inside now but no such window starts now;
    red when it is outside now."""
    h0 = float(traj.horizons_s[0])
    p_req, mw = settings.probability_required, settings.min_window_s
    starts = odds.horizons_s
    reach = odds.ends(p_req)
    if settings.window_rule == TRUSTED:
        reach = np.minimum(reach, end)
    with np.errstate(invalid="ignore"):
        ok = (starts <= end + 1e-9) & (reach - starts >= mw - 1e-9)
    hit = np.flatnonzero(ok)
    wins = tuple(Window(float(starts[i]), float(reach[i])) for i in hit)
    base = {**base, "windows": wins}
    if hit.size:
        w = wins[0]
        ttw, length, prob = w.start_s - h0, w.length_s, odds.probability(w.start_s, w.end_s)
        upcoming = f"next window in {ttw:.1f} s ({length:.1f} s, P {prob:.2f})"
    else:
        ttw, length, prob = math.inf, math.nan, math.nan
        upcoming = f"no {mw:g} s window with P >= {p_req:g} within {end:.1f} s"
    s, binding = slack(traj, replace(settings, k_sigma=0.0))
    if not s[0] >= 0:
        lim = settings.limits[int(binding[0])]
        return LandingWindow(RED, f"{_describe(traj, lim, 0, 0.0)}; {upcoming}",
                             time_to_window_s=ttw, window_length_s=length,
                             time_to_exceedance_s=0.0, probability=prob, **base)
    if hit.size and ttw <= 1e-9:
        tte = length if wins[0].end_s < end - 1e-9 else math.inf
        more = f"{tte:.1f} s" if math.isfinite(tte) else f">= {end - h0:.1f} s (trusted)"
        return LandingWindow(GREEN, f"within limits for {more} with P {prob:.2f}",
                             time_to_window_s=0.0, window_length_s=length,
                             time_to_exceedance_s=tte, probability=prob, **base)
    now = inside_intervals(traj.horizons_s, s, end)[0]
    tte = float(now.end_s - h0) if now.end_s < end else math.inf
    return LandingWindow(AMBER, f"P(within limits for {mw:g} s) < {p_req:g}; {upcoming}",
                         time_to_window_s=ttw, window_length_s=length,
                         time_to_exceedance_s=tte, probability=prob, **base)


def _describe(traj: DeckTrajectory, lim: Limit, i: int, k: float) -> str:
    """'ramp_z +1.40 m beyond limit +1.25 m' or '... within 2 sigma (0.30 m) of limit ...'."""
    v = float(traj.value(lim.name)[i])
    margin = k * float(traj.std_of(lim.name)[i])
    if math.isnan(v) or math.isnan(margin):
        return f"{lim.name} unknown (NaN value or std)"
    scale, unit = _UNITS.get(lim.name.rsplit("_", 1)[-1], (1.0, ""))
    bound = lim.upper if v >= 0.5 * (lim.lower + lim.upper) else lim.lower
    where = (f"within {k:g} sigma ({margin * scale:.2f} {unit}) of" if lim.lower <= v <= lim.upper
             else "beyond")
    return f"{lim.name} {v * scale:+.2f} {unit} {where} limit {bound * scale:+.2f} {unit}"


def trust_horizon(skill: OnlineSkill, threshold: float = DEFAULT_TRUST_THRESHOLD,
                  min_samples: int = 100,
                  max_std_ratio: float | None = DEFAULT_MAX_STD_RATIO) -> float:
    """Largest horizon h (s) such that every horizon <= h has relative rms error <=
    ``threshold`` from >= ``min_samples`` scores, and rms error <= ``max_std_ratio`` x the
    published std, sqrt(stated_std^2 + model_error_std^2): the k-sigma margin is only as good
    as the std.  A check whose lists ``skill`` lacks (None) is skipped; 0 when none."""
    hs = [float(x) for x in skill.horizons_s]
    rel = _floats(skill.relative_rms_error)
    n = skill.samples
    err, std = skill.rms_error_rad, skill.stated_std_rad
    check_std = max_std_ratio is not None and err is not None and std is not None
    if check_std:
        err, std = _floats(err), _floats(std)
        extra = skill.model_error_std_rad
        if extra is not None and len(extra) == len(std):
            std = [math.hypot(a, b) for a, b in zip(std, _floats(extra))]
    if (len(rel) != len(hs) or (n is not None and len(n) != len(hs))
            or (check_std and not len(err) == len(std) == len(hs))):
        raise ValueError("horizons_s, relative_rms_error (samples, rms_error_rad, "
                         "stated_std_rad) must have equal length")
    trusted = 0.0
    for i in np.argsort(hs, kind="stable"):
        ok = rel[i] <= threshold and (n is None or (n[i] or 0) >= min_samples)
        if check_std:
            ok = ok and err[i] <= max_std_ratio * std[i]
        if not ok:
            break
        trusted = hs[i]
    return trusted


def _floats(xs) -> list[float]:
    return [math.nan if x is None else float(x) for x in xs]
