"""The command line (``main``) and offline evaluation."""

from ..lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("main",), ".cli"),
    **dict.fromkeys(("evaluate", "evaluate_bag", "stream_predictions", "format_table"),
                    ".evaluation"),
    **dict.fromkeys(("evaluate_many", "run_many"), ".batch"),
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
