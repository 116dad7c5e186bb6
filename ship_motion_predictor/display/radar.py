"""The radar line of the LSO display, read from the predictor's ``/diagnostics`` status (no ROS).

The predictor reports ``<node name>: prediction``; with method ``radar`` its key values
include ``radar_age_s`` (s since the newest scan used), ``radar_scans_used``,
``radar_coverage`` (share of the last scan's cells used, 0..1), ``radar_gain``,
``radar_trust_horizon_s`` and ``radar_active`` (a fresh field is blended in).  Without any of
them the line reads "no radar".  The scan age shown is ``radar_age_s`` plus the wall-clock
time since that status arrived, so a predictor that stops reporting turns the line stale.
"""

from __future__ import annotations

import math

PREDICTOR_STATUS_SUFFIX = ": prediction"  #: the predictor's status is "<node name>: prediction"
RADAR_KEYS = ("radar_age_s", "radar_scans_used", "radar_coverage", "radar_gain",
              "radar_trust_horizon_s", "radar_active")
#: stale beyond 3 antenna rotations of 2.5 s (the simulated X-band radar's period)
DEFAULT_RADAR_STALE_AFTER_S = 3 * 2.5


def predictor_values(statuses) -> dict | None:
    """Key values of the predictor's status among ``(name, values)`` pairs, or None."""
    for name, values in statuses:
        if name.endswith(PREDICTOR_STATUS_SUFFIX):
            return values
    return None


def radar_reading(values: dict) -> dict | None:
    """The radar part of the predictor's key values (texts) -> numbers; None without any."""
    if not any(k in values for k in RADAR_KEYS):
        return None
    scans = _finite(values.get("radar_scans_used"))
    coverage = _finite(values.get("radar_coverage"))
    return {"age_s": _finite(values.get("radar_age_s")),
            "scans_used": int(scans) if scans is not None else None,
            "coverage": coverage if coverage is not None and 0.0 <= coverage <= 1.0 else None,
            "gain": _finite(values.get("radar_gain")),
            "trust_horizon_s": _finite(values.get("radar_trust_horizon_s")),
            "active": str(values.get("radar_active", "")).strip().lower() in ("true", "1")}


def radar_frame(reading: dict | None, since_s: float, stale_after_s: float) -> dict:
    """The frame's ``radar``: ``reading`` ``since_s`` (wall clock) after it arrived.  Stale
    when the newest scan used is older than ``stale_after_s`` or none was used yet."""
    if reading is None:
        return {"present": False, "stale": False, "stale_after_s": stale_after_s}
    age = reading["age_s"] + max(0.0, since_s) if reading["age_s"] is not None else None
    out = dict(reading, present=True, age_s=round(age, 3) if age is not None else None,
               stale_after_s=stale_after_s)
    out["stale"] = not (age is not None and age <= stale_after_s)
    out["active"] = reading["active"] and not out["stale"]
    return out


def _finite(text) -> float | None:
    try:
        v = float(text)
    except (TypeError, ValueError):
        return None
    return v if math.isfinite(v) else None
