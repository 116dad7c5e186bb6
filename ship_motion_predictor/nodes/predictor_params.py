"""The predictor's parameters: the spec, the cross-checks, and settings -> ``EngineSetup``.

Parameters are in SI (``ros2 param describe`` shows units and ranges); docs/nodes/predictor.md
(the table is written from this spec).  :class:`PredictorSettings` are the engine parameters
plus the conditions in use (the parameters, or those the running engine followed to).
"""

from __future__ import annotations

import math
import os
from dataclasses import asdict, dataclass, fields, replace

from ..deck.deck_points import RAMP, TOUCHDOWN, DeckPoint
from ..deck.landing_window import (
    DEFAULT_LIMITS,
    DEFAULT_TRUST_THRESHOLD,
    WINDOW_RULES,
    WindowSettings,
    symmetric,
)
from ..engine.config import DEFAULT_METHOD, METHODS, StreamingConfig
from ..engine.setup import EngineSetup
from ..engine.ship_conditions import SPEED_RANGE_M_S, ConditionsFollower, FollowConfig
from ..physics.encounter_frequency import check_heading
from ..physics.kernel import DEFAULT_EFFECTIVE_LENGTH_S
from ..physics.transfer_function import RaoTable, read_rao_csv
from ..physics.units import knots_to_m_s
from .common import Param
from .ship_params import SHIPS, check_hull, hull_params, particulars

_LIMITS = {lim.name: lim.upper for lim in DEFAULT_LIMITS}
_WINDOW = WindowSettings()
STAMP_SNAP_STEPS = 1e-4  #: input stamps this close to a grid instant are put on it (grid steps)
_DEFAULTS = StreamingConfig()
DEFAULT_MIN_HISTORY_S = 18.0  #: the node starts predicting this soon (cold start)

SPEED_RANGE = SPEED_RANGE_M_S  #: m/s, of speed_m_s and of /ship/velocity
_FOLLOW = FollowConfig()
WAVES_FROM_SOURCES = ("start", "parameter")
PARAMS = [
    Param("horizon_s", _DEFAULTS.horizon_s, "prediction horizon T of predicted_pitch "
          "(rounded to the grid; <= max_horizon_s)", "s", (0.0, 60.0)),
    Param("max_horizon_s", _DEFAULTS.max_horizon_s, "T_max, end of predicted_pitch_trajectory",
          "s", (0.0, 60.0)),
    Param("method", DEFAULT_METHOD, "kernel = Kaplan's truncated kernel (Eq. 39); hybrid = "
          "kernel + Kalman wave forecast; adaptive = hybrid corrected online from /ship/imu "
          "(the hybrid until a correction beats it, and without /ship/imu); radar = adaptive "
          "blended with the wave-radar look-ahead (/wave_radar/elevation)", choices=METHODS),
    Param("kernel_length_s", DEFAULT_EFFECTIVE_LENGTH_S, "effective kernel length tau_e "
          "(Eq. 37)", "s", (1.0, 600.0)),
    Param("min_history_s", DEFAULT_MIN_HISTORY_S, "predictions start with this much probe "
          "history, before kernel_length_s is buffered (the rest of the kernel counts in the "
          "std); 0 = only with kernel_length_s buffered", "s", (0.0, 600.0)),
    Param("rate_hz", 1.0 / _DEFAULTS.grid_dt_s, "prediction grid rate (input is resampled "
          "to it)", "Hz", (0.5, 100.0)),
    Param("probe_x_m", -1.0, "probe x from the CG; < 0 = L/2 + 15.24 m", "m", (-1.0, 1000.0)),
    Param("speed_m_s", knots_to_m_s(20.0), "ship speed V for the kernel (the initial one "
          "with follow_ship_velocity)", "m/s", SPEED_RANGE),
    Param("follow_ship_velocity", True, "the kernel follows V from /ship/velocity "
          "twist.linear.x (rebuilt off the data path when it moves by more than "
          "speed_rebuild_threshold_m_s)"),
    Param("speed_rebuild_threshold_m_s", _FOLLOW.speed_threshold_m_s, "speed change that "
          "triggers a kernel rebuild", "m/s", (0.01, 10.0)),
    Param("heading_deg", 0.0, "relative wave heading beta: 0 head seas, 90 beam seas from "
          "port, -90 from starboard (following seas beyond 90 are refused at speed); the "
          "initial one with follow_ship_heading", "deg", (-180.0, 180.0)),
    Param("follow_ship_heading", True, "beta follows the ship's yaw from /ship/imu's "
          "orientation: beta = waves' direction - yaw"),
    Param("heading_rebuild_threshold_deg", round(math.degrees(
          _FOLLOW.heading_threshold_rad), 9), "relative-heading change that triggers a kernel "
          "rebuild", "deg", (0.1, 90.0)),
    Param("waves_from_source", "start", "the waves' earth-frame direction: start = heading_deg "
          "at the first measured yaw (the waves keep it); parameter = waves_from_deg",
          choices=WAVES_FROM_SOURCES),
    Param("waves_from_deg", 0.0, "direction the waves come from, ENU (counter-clockwise from "
          "east), with waves_from_source = parameter", "deg", (-180.0, 180.0)),
    Param("ship", "forrestal", "built-in ship (when rao_csv is empty); box = the closed form "
          "of the hull particulars below", choices=SHIPS),
    *hull_params(),
    Param("rao_csv", "", "RAO table CSV path (empty = the built-in ship)"),
    Param("eta_limit_m", _DEFAULTS.eta_limit_m, "reject |eta| above this", "m", (0.1, 100.0)),
    Param("rate_limit_m_s", _DEFAULTS.rate_limit_m_s, "reject jumps faster than this against "
          "the last good sample (spikes)", "m/s", (0.1, 1000.0)),
    Param("max_gap_s", _DEFAULTS.max_gap_s, "longer input gaps restart the buffer "
          "(refilling); shorter ones are bridged", "s", (0.05, 60.0)),
    Param("skill_window_s", _DEFAULTS.residual_time_constant_s, "time constant of the "
          "engine's exponentially weighted online residuals against /ship/imu (online skill "
          "and the model-error term of the std; sample time)", "s", (10.0, 86400.0)),
    Param("background_delay_s", _DEFAULTS.background_delay_s, "periodic heavy work (wave "
          "model refit, statistics) started at grid sample k is applied at k + this, from a "
          "worker thread", "s", (0.0, 60.0)),
    Param("publish_trajectory", True, "publish predicted_pitch_trajectory"),
    Param("frame_id", "base_link", "frame_id of the outputs", read_only=True),
    Param("input_queue_depth", 50, "history depth of the best-effort /wave_height "
          "subscription", "", (1, 10000), read_only=True),
    Param("output_queue_depth", 100, "history depth of the reliable outputs: a subscriber "
          "that stalls for this many predictions (10 s at 10 Hz) loses none", "", (1, 10000),
          read_only=True),
    Param("diagnostics_period_s", 1.0, "period of /diagnostics (wall clock)", "s",
          (0.1, 60.0), read_only=True),
    # deck motion and landing windows (docs/how_it_works.md, deck motion); live, no rebuild
    Param("publish_deck", True, "publish /deck_motion_trajectory and /landing_window"),
    Param("ramp_x_m", RAMP.x_m, "ramp (round-down) x from the CG, + toward the bow", "m",
          (-1000.0, 1000.0)),
    Param("touchdown_x_m", TOUCHDOWN.x_m, "hook touchdown point x from the CG", "m",
          (-1000.0, 1000.0)),
    Param("pitch_limit_deg", round(math.degrees(_LIMITS["pitch"]), 9), "|pitch| limit of a "
          "landing window", "deg", (0.01, 90.0)),
    Param("ramp_z_limit_m", _LIMITS["ramp_z"], "|ramp vertical displacement| limit", "m",
          (0.01, 100.0)),
    Param("touchdown_z_limit_m", _LIMITS["touchdown_z"], "|touchdown point vertical "
          "displacement| limit", "m", (0.01, 100.0)),
    Param("deck_vz_limit_m_s", _LIMITS["ramp_vz"], "|vertical velocity| limit of the ramp and "
          "the touchdown point", "m/s", (0.01, 100.0)),
    Param("k_sigma", _WINDOW.k_sigma, "landing-window margin in standard deviations", "",
          (0.0, 10.0)),
    Param("min_window_s", _WINDOW.min_window_s, "minimum landing window", "s", (0.1, 60.0)),
    Param("stale_after_s", _WINDOW.stale_after_s, "no /wave_height for this long (wall "
          "clock): /landing_window red, stale", "s", (0.1, 60.0)),
    Param("window_rule", _WINDOW.window_rule, "next window announced: trusted = its minimum "
          "length within the trust horizon; trusted_start = its start", choices=WINDOW_RULES),
    Param("window_probability", _WINDOW.probability_required, "0: windows by the k_sigma "
          "margin; in (0, 1): a window is announced when the probability that the motion stays "
          "within the limits over all of it is at least this", "", (0.0, 0.999)),
    Param("trust_threshold", DEFAULT_TRUST_THRESHOLD, "online relative rms pitch error up to "
          "which a horizon is trusted", "", (0.01, 10.0)),
]


@dataclass(frozen=True)
class PredictorSettings:
    """What the engine is built from: the engine parameters (SI, the ``PARAMS`` above) and
    the speed in use."""

    horizon_s: float  #: T
    max_horizon_s: float  #: T_max
    method: str  #: kernel, hybrid, adaptive or radar
    kernel_length_s: float  #: tau_e
    min_history_s: float  #: 0: predictions only with tau_e buffered
    rate_hz: float  #: grid rate
    probe_x_m: float  #: < 0: L/2 + 15.24 m
    speed_m_s: float  #: the parameter V
    follow_ship_velocity: bool
    speed_rebuild_threshold_m_s: float
    heading_deg: float  #: the parameter beta
    follow_ship_heading: bool
    heading_rebuild_threshold_deg: float
    waves_from_source: str
    waves_from_deg: float
    ship: str
    length_m: float  #: hull particulars (0: not given)
    beam_m: float
    draft_m: float
    block_coefficient: float
    rao_csv: str  #: empty: the built-in ship
    eta_limit_m: float
    rate_limit_m_s: float
    max_gap_s: float
    skill_window_s: float  #: residual time constant
    background_delay_s: float  #: D
    speed_in_use_m_s: float  #: V of the kernel: the parameter or the followed one
    heading_in_use_deg: float  #: beta of the kernel: the parameter or the followed one
    waves_from_in_use_rad: float  #: the followed waves' direction (NaN: not known yet)


#: the deck parameters (a change applies to the next call, no engine rebuild)
DECK_PARAMS = {"publish_deck", "ramp_x_m", "touchdown_x_m", "pitch_limit_deg",
               "ramp_z_limit_m", "touchdown_z_limit_m", "deck_vz_limit_m_s", "k_sigma",
               "min_window_s", "stale_after_s", "window_rule", "window_probability",
               "trust_threshold"}
#: parameters that need a new engine (everything that changes the numbers)
IN_USE = {"speed_in_use_m_s", "heading_in_use_deg", "waves_from_in_use_rad"}
ENGINE_PARAMS = {f.name for f in fields(PredictorSettings)} - IN_USE
#: settings that change the predictor itself: a rebuild for one of them starts the online
#: residuals afresh (as ``StreamingPredictor.reconfigure`` does for a new kernel or method);
#: for any other change the recent measured pitch is replayed into the new engine too
PREDICTOR_SETTINGS = ("method", "kernel_length_s", "rate_hz", "probe_x_m", "speed_m_s",
                      "follow_ship_velocity", "heading_deg", "follow_ship_heading",
                      "waves_from_source", "waves_from_deg", "ship", "rao_csv", "length_m",
                      "beam_m", "draft_m", "block_coefficient")


def settings(p: dict, follower: ConditionsFollower | None = None) -> PredictorSettings:
    """The engine settings of the parameter values ``p``; with the running engine's
    ``follower`` the conditions it followed to (a rebuilt engine starts from them)."""
    speed, beta, waves_from = p["speed_m_s"], p["heading_deg"], math.nan
    if follower is not None:
        k = follower.kernel
        speed = k.speed_m_s if p["follow_ship_velocity"] else speed
        if p["follow_ship_heading"]:
            beta = math.degrees(k.heading_rad)
            waves_from = follower.waves_from if follower.waves_from is not None else math.nan
    return PredictorSettings(**{k: p[k] for k in ENGINE_PARAMS}, speed_in_use_m_s=float(speed),
                             heading_in_use_deg=float(beta),
                             waves_from_in_use_rad=float(waves_from))


def follow_config(s: PredictorSettings) -> FollowConfig:
    """What the engine's kernel follows, by the settings ``s``."""
    if s.waves_from_source == "parameter":
        waves_from = math.radians(s.waves_from_deg)
    else:
        waves_from = s.waves_from_in_use_rad if math.isfinite(s.waves_from_in_use_rad) else None
    return replace(_FOLLOW, speed=s.follow_ship_velocity, heading=s.follow_ship_heading,
                   waves_from_rad=waves_from,
                   speed_threshold_m_s=s.speed_rebuild_threshold_m_s,
                   heading_threshold_rad=math.radians(s.heading_rebuild_threshold_deg))


def same_predictor(a: PredictorSettings, b: PredictorSettings) -> bool:
    """True when ``a`` and ``b`` differ in none of ``PREDICTOR_SETTINGS``."""
    return all(getattr(a, k) == getattr(b, k) for k in PREDICTOR_SETTINGS)


def check(values: dict, changed: dict) -> str | None:
    """Cross-parameter checks (cheap; an RAO file is read only when rao_csv changes)."""
    if values["horizon_s"] > values["max_horizon_s"] + 1e-9:
        return (f"horizon_s = {values['horizon_s']:g} s exceeds max_horizon_s = "
                f"{values['max_horizon_s']:g} s")
    hull = check_hull(values)
    if hull:
        return hull
    dt = 1.0 / values["rate_hz"]
    if values["kernel_length_s"] < dt:
        return f"kernel_length_s must cover at least one grid step ({dt:g} s)"
    try:  # the initial kernel's conditions (followed ones are checked when measured)
        check_heading(math.radians(abs(values["heading_deg"])), values["speed_m_s"])
    except ValueError as exc:
        return str(exc)
    if "rao_csv" in changed and values["rao_csv"]:
        path = values["rao_csv"]
        if not os.path.isfile(path):
            return f"rao_csv {path!r} is not a file"
        try:
            table = read_rao_csv(path)
        except ValueError as exc:
            return str(exc)
        reason = _table_covers(table, values)
        if reason:
            return reason
        if values["probe_x_m"] < 0 and table.length_m is None:
            return (f"rao_csv {path!r} does not state length_m: set probe_x_m (>= 0) "
                    "explicitly")
    return None


def _table_covers(table: RaoTable, values: dict) -> str | None:
    v, b = values["speed_m_s"], abs(values["heading_deg"])
    if not values["follow_ship_velocity"] and not (
            table.speed_m_s[0] - 1e-9 <= v <= table.speed_m_s[-1] + 1e-9):
        return (f"speed_m_s = {v:g} m/s is outside the RAO table's speeds "
                f"[{table.speed_m_s[0]:g}, {table.speed_m_s[-1]:g}] m/s")
    if not table.heading_deg[0] - 1e-9 <= b <= table.heading_deg[-1] + 1e-9:
        return (f"heading_deg = {b:g} deg is outside the RAO table's headings "
                f"[{table.heading_deg[0]:g}, {table.heading_deg[-1]:g}] deg")
    return None


def engine_setup(s: PredictorSettings) -> EngineSetup:
    """The engine of the settings ``s``."""
    cfg = replace(_DEFAULTS, grid_dt_s=1.0 / s.rate_hz,
                  effective_length_s=s.kernel_length_s, horizon_s=s.horizon_s,
                  max_horizon_s=s.max_horizon_s, method=s.method,
                  eta_limit_m=s.eta_limit_m, rate_limit_m_s=s.rate_limit_m_s,
                  max_gap_s=s.max_gap_s, residual_time_constant_s=s.skill_window_s,
                  background_delay_s=s.background_delay_s, stamp_snap_steps=STAMP_SNAP_STEPS,
                  min_history_s=s.min_history_s or None, follow=follow_config(s),
                  window_correlation=True)
    return EngineSetup(ship=s.ship, rao_csv=s.rao_csv or None,
                       particulars=tuple(particulars(asdict(s)).items()),
                       speed_m_s=s.speed_in_use_m_s,
                       heading_rad=math.radians(s.heading_in_use_deg),
                       probe_x_m=s.probe_x_m if s.probe_x_m >= 0 else None, config=cfg)


def deck_points(p: dict) -> tuple[DeckPoint, DeckPoint]:
    """The ramp and the touchdown point of the parameter values ``p``."""
    return DeckPoint(RAMP.name, p["ramp_x_m"]), DeckPoint(TOUCHDOWN.name, p["touchdown_x_m"])


def window_settings(p: dict) -> WindowSettings:
    """The landing-window settings of the parameter values ``p``."""
    vz = p["deck_vz_limit_m_s"]
    limits = (symmetric("pitch", math.radians(p["pitch_limit_deg"])),
              symmetric("ramp_z", p["ramp_z_limit_m"]),
              symmetric("touchdown_z", p["touchdown_z_limit_m"]),
              symmetric("ramp_vz", vz), symmetric("touchdown_vz", vz))
    return WindowSettings(limits=limits, k_sigma=p["k_sigma"], min_window_s=p["min_window_s"],
                          stale_after_s=p["stale_after_s"], window_rule=p["window_rule"],
                          probability_required=p["window_probability"])
