"""What the engine reports: its online skill (per horizon, and at the configured horizon), the
adaptive correction's state and the engine status for /diagnostics.

Frozen dataclasses; ``dataclasses.asdict`` gives the JSON form (``evaluate --json``).
"""

from __future__ import annotations

from dataclasses import dataclass

__all__ = ["AdaptiveHorizons", "AdaptiveStatus", "EngineStatus", "HorizonSkill",
           "OnlineSkill"]


@dataclass(frozen=True)
class OnlineSkill:
    """Running (EW) scores of the engine's predictions against the measured pitch, one entry
    per horizon (NaN where none yet).

    The optional lists are None in a skill given by horizons and relative errors alone (then
    :func:`~ship_motion_predictor.deck.landing_window.trust_horizon` checks neither the sample
    count nor the std).
    """

    horizons_s: list[float]
    relative_rms_error: list[float]  #: sqrt(E_w[e^2] / E_w[theta^2]), Kaplan's measure
    rms_error_rad: list[float] | None = None  #: sqrt(E_w[e^2])
    stated_std_rad: list[float] | None = None  #: rms analytic std of the scored predictions
    coverage_1sigma: list[float] | None = None  #: share of |e| <= the std published with it
    model_error_std_rad: list[float] | None = None  #: the model-error term added to the std
    samples: list[int] | None = None  #: scores made (not weighted)


@dataclass(frozen=True)
class HorizonSkill:
    """The online skill at one horizon (pending scores included); None before any score."""

    horizon_s: float
    samples: int
    relative_rms_error: float | None
    rms_error_rad: float | None
    coverage_1sigma: float | None
    model_error_std_rad: float  #: the model-error term added to the std (0 until learnt)


@dataclass(frozen=True)
class AdaptiveHorizons:
    """The adaptive correction per coarse horizon."""

    horizons_s: list[float]
    skill_vs_prior: list[float]  #: rms shadow error / rms prior error (NaN before targets)
    effective_samples: list[float]
    active: list[bool]  #: correction in use


@dataclass(frozen=True)
class AdaptiveStatus:
    """The adaptive correction's diagnostics at one coarse horizon (``horizon_s``)."""

    state: str  #: prior, learning, partly adapted, adapted or fallback
    horizon_s: float
    effective_samples: float
    skill_vs_prior: float  #: rms shadow error / rms prior error
    correction_size: float  #: rms correction / rms measured pitch
    rms_error_rad: float  #: rms shadow error
    active: bool
    active_horizons: int
    per_horizon: AdaptiveHorizons
    counters: dict[str, int]


@dataclass(frozen=True)
class EngineStatus:
    """State, counters and the online skill at the configured horizon (``horizon_s``)."""

    validity: str  #: valid or refilling
    method: str
    horizon_s: float  #: T of the emitted pitch (on the grid)
    input_interval_s: float | None  #: the usual input interval (None before it is known)
    buffered_s: float  #: probe history on the grid
    wave_model_refits: int
    counters: dict[str, int]  #: ``config.COUNTER_NAMES``
    background_jobs_pending: int
    online_skill: HorizonSkill
    adaptive: AdaptiveStatus | None = None  #: method adaptive only
    #: the same against the measured heave (m; ``rms_error_rad`` and ``model_error_std_rad``
    #: in m), None without a heave kernel
    heave_skill: HorizonSkill | None = None
    radar: object | None = None  #: method radar only: :class:`~.radar_method.RadarStatus`
    #: the heave correction (method adaptive with a heave kernel; rms_error_rad in m)
    adaptive_heave: AdaptiveStatus | None = None


def engine_status(e) -> EngineStatus:
    """The :class:`EngineStatus` of a :class:`~.engine.StreamingPredictor` (cheap)."""
    hi = e._plan.horizon_index
    h_s = float(e._plan.horizons_s[hi])
    return EngineStatus(
        validity=e.validity, method=e.method, horizon_s=h_s,
        input_interval_s=e.gate.interval, buffered_s=e.buffer.filled * e.dt,
        wave_model_refits=e.forecaster.refits, counters=dict(e.counters),
        background_jobs_pending=len(e.schedule.pending),
        online_skill=e.residuals.skill_at(hi, h_s),
        heave_skill=e.residuals.heave.skill_at(hi, h_s) if e.heave_kernel is not None else None,
        adaptive=e.adaptive.status(h_s) if e.adaptive else None,
        adaptive_heave=(e.corrections.heave.status(h_s) if e.corrections.heave is not None
                        else None),
        radar=e.radar.status(e.last_grid_s) if e.radar is not None else None)
