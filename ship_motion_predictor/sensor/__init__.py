"""The wave-sensor driver's physics: heave compensation, cold start, sensor lines, transports."""

from ..lazy import lazy_exports

_EXPORTS = {
    **dict.fromkeys(("HeaveCompensator", "HeaveFilter"), ".heave_compensation"),
    **dict.fromkeys(("ColdStart",), ".cold_start"),
    **dict.fromkeys(("LineParser", "LineAssembler", "LineError", "Reading"), ".sensor_lines"),
    **dict.fromkeys(("UdpReader", "SerialReader"), ".transports"),
}
__all__ = list(_EXPORTS)
__getattr__, __dir__ = lazy_exports(__name__, _EXPORTS)
