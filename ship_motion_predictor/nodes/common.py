"""Shared node utilities: parameters from a compact spec, diagnostics, run/shutdown.

* :class:`Param` + :func:`declare` -- declare parameters with a ``ParameterDescriptor``
  (description with the unit, type, floating/integer range, read-only flag) and validate every
  later change in an ``add_on_set_parameters_callback``: type, finiteness, range, choices and
  a node-specific cross-check, each failure rejected with a one-line reason.  The start-up
  values (defaults, ``-p`` overrides, ``--params-file``) go through the same checks; a failure
  there raises :class:`ConfigError` (``run_node`` turns it into exit code 2).
* :class:`Diagnostics` -- a ``/diagnostics`` (diagnostic_msgs/DiagnosticArray) publisher.
* :func:`run_node` -- ``rclpy.init``, build the node, spin, and shut down cleanly: exit code 0
  on SIGINT and SIGTERM (``KeyboardInterrupt`` / ``ExternalShutdownException``) and when the
  node asks to stop (:meth:`request_stop`), 2 for an invalid start-up configuration.

This module is ROS-only glue; no physics here.
"""

from __future__ import annotations

import math
import signal
import sys
import threading
import traceback
from dataclasses import dataclass
from typing import Any, Callable, Sequence

import rclpy
import rclpy.exceptions
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (FloatingPointRange, IntegerRange, ParameterDescriptor,
                                ParameterType, SetParametersResult)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor

EXIT_OK = 0
EXIT_CONFIG = 2


class ConfigError(Exception):
    """An invalid start-up configuration (one line, exit code 2)."""


@dataclass
class Param:
    """One parameter: the type follows ``default`` (bool, int, float, str).

    ``range`` = (lo, hi) for numbers (inclusive; in the descriptor), ``choices`` for strings,
    ``unit`` is appended to the description, ``read_only`` parameters are fixed at start-up.
    Floats must be finite unless ``allow_nan``.
    """

    name: str
    default: Any
    description: str
    unit: str = ""
    range: tuple | None = None
    choices: Sequence[str] | None = None
    read_only: bool = False
    allow_nan: bool = False

    @property
    def ptype(self) -> int:
        d = self.default
        if isinstance(d, bool):
            return ParameterType.PARAMETER_BOOL
        if isinstance(d, int):
            return ParameterType.PARAMETER_INTEGER
        if isinstance(d, float):
            return ParameterType.PARAMETER_DOUBLE
        if isinstance(d, str):
            return ParameterType.PARAMETER_STRING
        raise TypeError(f"parameter {self.name}: unsupported default {d!r}")

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        if self.choices:
            text += " (one of: " + ", ".join(self.choices) + ")"
        desc = ParameterDescriptor(name=self.name, type=self.ptype, description=text,
                                   read_only=self.read_only)
        if self.range is not None and self.ptype == ParameterType.PARAMETER_DOUBLE \
                and not self.allow_nan:
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        elif self.range is not None and self.ptype == ParameterType.PARAMETER_INTEGER:
            desc.integer_range = [IntegerRange(from_value=int(self.range[0]),
                                               to_value=int(self.range[1]), step=1)]
        if self.choices:
            desc.additional_constraints = "one of: " + ", ".join(self.choices)
        return desc

    def check(self, value) -> str | None:
        """Reason why ``value`` is not acceptable, or None."""
        t = self.ptype
        if t == ParameterType.PARAMETER_DOUBLE:
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f"{self.name} must be a floating-point number, got {value!r}"
            v = float(value)
            if math.isnan(v) and self.allow_nan:
                return None
            if not math.isfinite(v):
                return f"{self.name} must be finite, got {v}"
            if self.range is not None and not self.range[0] <= v <= self.range[1]:
                return (f"{self.name} = {v:g} {self.unit} is outside "
                        f"[{self.range[0]:g}, {self.range[1]:g}] {self.unit}").replace("  ", " ")
        elif t == ParameterType.PARAMETER_INTEGER:
            if isinstance(value, bool) or not isinstance(value, int):
                return f"{self.name} must be an integer, got {value!r}"
            if self.range is not None and not self.range[0] <= value <= self.range[1]:
                return f"{self.name} = {value} is outside [{self.range[0]}, {self.range[1]}]"
        elif t == ParameterType.PARAMETER_BOOL:
            if not isinstance(value, bool):
                return f"{self.name} must be true or false, got {value!r}"
        elif t == ParameterType.PARAMETER_STRING:
            if not isinstance(value, str):
                return f"{self.name} must be a string, got {value!r}"
            if self.choices and value not in self.choices:
                return f"{self.name} = {value!r} is not one of {', '.join(self.choices)}"
        return None


def declare(node, params: Sequence[Param],
            cross_check: Callable[[dict, dict], str | None] | None = None,
            on_change: Callable[[dict], None] | None = None) -> dict:
    """Declare ``params`` on ``node`` and keep them validated; returns the start-up values.

    ``cross_check(values, changed)`` gets the full would-be parameter dict and the changed
    subset and returns a reason to reject (or None); it runs on the parameter-service thread,
    so keep it cheap.  ``on_change(changed)`` runs after an accepted change.
    Raises :class:`ConfigError` when the start-up values are invalid.
    """
    spec = {p.name: p for p in params}
    values = {}
    for p in params:
        try:
            values[p.name] = node.declare_parameter(p.name, p.default, p.descriptor()).value
        except Exception as exc:  # noqa: BLE001 -- rclpy raises several types here
            raise ConfigError(f"parameter {p.name}: {exc}") from None
    for p in params:
        reason = p.check(values[p.name])
        if reason:
            raise ConfigError(reason)
    if cross_check is not None:
        reason = cross_check(dict(values), dict(values))
        if reason:
            raise ConfigError(reason)
    current = dict(values)
    lock = threading.Lock()

    def validate(changes) -> SetParametersResult:
        changed = {}
        for prm in changes:
            p = spec.get(prm.name)
            if p is None:
                continue  # use_sim_time and other built-ins
            reason = p.check(prm.value)
            if reason:
                return SetParametersResult(successful=False, reason=reason)
            changed[prm.name] = prm.value
        if changed and cross_check is not None:
            with lock:
                would_be = dict(current)
            would_be.update(changed)
            try:
                reason = cross_check(would_be, changed)
            except Exception as exc:  # noqa: BLE001 -- a check must never kill the service
                reason = f"{type(exc).__name__}: {exc}"
            if reason:
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def applied(changes) -> None:
        changed = {prm.name: prm.value for prm in changes if prm.name in spec}
        if not changed:
            return
        with lock:
            current.update(changed)
        if on_change is not None:
            on_change(changed)

    node.add_on_set_parameters_callback(validate)
    node.add_post_set_parameters_callback(applied)
    return values


class Diagnostics:
    """Publishes DiagnosticArray messages on /diagnostics (reliable, depth 10)."""

    OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                              DiagnosticStatus.ERROR, DiagnosticStatus.STALE)

    def __init__(self, node, hardware_id: str = ""):
        self.node = node
        self.hardware_id = hardware_id
        self.pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def status(self, name: str, level: int, message: str, values: dict) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=level if isinstance(level, bytes) else bytes([level]), name=name, message=message, hardware_id=self.hardware_id,
            values=[KeyValue(key=str(k), value=_fmt(v)) for k, v in values.items()])

    def publish(self, *statuses: DiagnosticStatus) -> None:
        msg = DiagnosticArray()
        msg.header.stamp = self.node.get_clock().now().to_msg()
        msg.status = list(statuses)
        self.pub.publish(msg)


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.6g}"
    return str(v)


def request_stop(node, code: int = EXIT_OK) -> None:
    """Ask ``run_node`` to stop after the current callback (e.g. a finished simulation)."""
    node._smp_exit_code = code  # noqa: SLF001 -- read by run_node


def run_node(node_factory: Callable[[], Any], args=None, executor_factory=None) -> int:
    """Init rclpy, build the node with ``node_factory()``, spin until shutdown; exit code.

    SIGINT and SIGTERM (rclpy's handlers shut the context down) end the spin with
    ``KeyboardInterrupt`` or ``ExternalShutdownException``: exit code 0.  A
    :class:`ConfigError` from the factory prints one line and gives 2.  Nodes stop themselves
    with :func:`request_stop`.  The node's ``close()`` (if any) runs before the node is
    destroyed.
    """
    rclpy.init(args=sys.argv if args is None else args)
    node = None
    code = EXIT_OK
    executor = None
    try:
        node = node_factory()
        executor = executor_factory() if executor_factory else SingleThreadedExecutor()
        executor.add_node(node)
        while rclpy.ok() and getattr(node, "_smp_exit_code", None) is None:
            try:
                executor.spin_once(timeout_sec=0.2)
            except (KeyboardInterrupt, ExternalShutdownException):
                raise
            except Exception:  # noqa: BLE001 -- a failing callback must not kill the node
                node.get_logger().error("callback failed:\n" + traceback.format_exc())
        code = getattr(node, "_smp_exit_code", None) or EXIT_OK
    except ConfigError as exc:
        print(f"[ERROR] {exc}", file=sys.stderr, flush=True)
        code = EXIT_CONFIG
    except (KeyboardInterrupt, ExternalShutdownException):
        code = EXIT_OK
    finally:
        if node is not None:
            try:
                close = getattr(node, "close", None)
                if close is not None:
                    close()
            except Exception as exc:  # noqa: BLE001 -- shutting down anyway
                print(f"[WARN] close failed: {exc}", file=sys.stderr, flush=True)
        if executor is not None:
            try:
                executor.shutdown(timeout_sec=1.0)
            except Exception:  # noqa: BLE001
                pass
        if node is not None:
            try:
                node.destroy_node()
            except Exception:  # noqa: BLE001
                pass
        if rclpy.ok():
            try:
                rclpy.shutdown()
            except Exception:  # noqa: BLE001
                pass
    return code


def install_stop_signals() -> dict:
    """Turn SIGINT/SIGTERM into a flag (``flag["sig"]``) for nodes that must finish work (close a
    bag) before exiting; use with ``rclpy.init(signal_handler_options=SignalHandlerOptions.NO)``."""
    flag = {"sig": None}

    def on_signal(signum, _frame):
        flag["sig"] = signum

    signal.signal(signal.SIGINT, on_signal)
    signal.signal(signal.SIGTERM, on_signal)
    return flag


def read_parameter(node, name: str):
    """Value of a parameter declared without a default (e.g. a string array left unset): []."""
    try:
        value = node.get_parameter(name).value
    except rclpy.exceptions.ParameterUninitializedException:
        return []
    return [] if value is None else value
