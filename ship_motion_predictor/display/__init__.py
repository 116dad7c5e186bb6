"""The LSO display: frame state (pure) and its web server (aiohttp) with the static page."""

from ..lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("DisplayConfig", "DisplayState"), ".state"),
    **dict.fromkeys(("DisplayServer",), ".server"),
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
