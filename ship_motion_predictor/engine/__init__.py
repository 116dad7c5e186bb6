"""The streaming predictor (pure): settings, the engine and its parts, what it reports, how it
is built (``make_engine``), replayed and rebuilt."""

from ..lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("StreamingPredictor",), ".engine"),
    **dict.fromkeys(("StreamingConfig", "Prediction", "MotionCovariance", "METHODS", "VALID",
                     "REFILLING"),
                    ".config"),
    **dict.fromkeys(("EngineSetup", "make_engine", "TransferFunctionCache"), ".setup"),
    **dict.fromkeys(("EngineStatus", "OnlineSkill", "HorizonSkill", "AdaptiveStatus",
                     "AdaptiveHorizons"),
                    ".status"),
    **dict.fromkeys(("AdaptiveConfig",), ".adaptive"),
    **dict.fromkeys(("WaveForecastConfig", "KalmanWaveForecaster"), ".wave_forecast"),
    **dict.fromkeys(("SynchronousRunner", "ThreadedRunner"), ".background"),
    **dict.fromkeys(("RawHistory",), ".replay"),
    **dict.fromkeys(("EngineRebuilder", "RawInputLog"), ".rebuild"),
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
