"""Deck motion for aircraft recovery: deck points, landing windows, window scoring."""

from ..lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("DeckPoint", "DeckTrajectory", "MotionForecast", "deck_trajectory", "RAMP",
                     "TOUCHDOWN"),
                    ".deck_points"),
    **dict.fromkeys(("WindowSettings", "Limit", "LandingWindow", "Window", "assess",
                     "trust_horizon", "symmetric"),
                    ".landing_window"),
    **dict.fromkeys(("WindowCaller", "deck_forecast", "motion_forecast"), ".forecast"),
    **dict.fromkeys(("MotionSeries", "WindowScore"), ".scoring"),
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
