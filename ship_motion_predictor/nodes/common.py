"""One way to write a node (ROS-only glue): parameter spec, run loop, diagnostics.

* :class:`Param` + :func:`declare`: a declarative spec -> ``ParameterDescriptor`` (unit, range,
  choices, read_only).  rclpy enforces type, range and read_only itself, for ``set_parameters``
  and for start-up overrides alike; our on-set callback checks only choices and the node's
  cross-check.  A bad start-up value raises :class:`ConfigError` (one line, exit code 2).
* :class:`NodeBase` + :func:`run_node`: rclpy without its signal handlers; SIGINT/SIGTERM set a
  flag, the executor is spun with ``spin_once`` until it (or :meth:`NodeBase.request_stop`),
  then ``close()``, ``destroy_node``, shutdown.  Callbacks run on the main thread between two
  ``spin_once`` calls, so the context is never shut down under them; threads publish through
  :meth:`NodeBase.publish`.
* :class:`Diagnostics`: a ``/diagnostics`` publisher (level, message, key values).
"""

from __future__ import annotations

import faulthandler
import importlib
import math
import signal
import sys
import threading
import traceback
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import rclpy
import rclpy.exceptions
from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
from rcl_interfaces.msg import (
    FloatingPointRange,
    IntegerRange,
    ParameterDescriptor,
    SetParametersResult,
)
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.node import Node
from rclpy.parameter import Parameter
from rclpy.signals import SignalHandlerOptions

from . import EARLY_SIGNALS

EXIT_OK, EXIT_FAILED, EXIT_CONFIG = 0, 1, 2
SPIN_TIMEOUT_S = 0.1  #: longest a stop request waits for the executor


class ConfigError(Exception):
    """An invalid start-up configuration: one line on stderr, exit ``code`` (2)."""

    def __init__(self, message: str, code: int = EXIT_CONFIG):
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Param:
    """One parameter; its type follows ``default`` (bool, int, float, str; a list = a string
    array, unset by default).  ``range`` = inclusive (lo, hi), required for floats (so NaN and
    inf are refused); ``choices`` for strings and integers; ``read_only`` = fixed at start-up."""

    name: str
    default: Any
    description: str
    unit: str = ""
    range: tuple | None = None
    choices: Sequence | None = None
    read_only: bool = False

    def __post_init__(self):
        if isinstance(self.default, float) and self.range is None:
            raise TypeError(f"parameter {self.name}: a float parameter needs a range")

    def descriptor(self) -> ParameterDescriptor:
        text = self.description + (f" [{self.unit}]" if self.unit else "")
        desc = ParameterDescriptor(name=self.name, read_only=self.read_only)
        if self.choices:
            desc.additional_constraints = "one of: " + ", ".join(map(str, self.choices))
            text += f" ({desc.additional_constraints})"
        desc.description = text
        if self.range is not None and isinstance(self.default, float):
            desc.floating_point_range = [FloatingPointRange(
                from_value=float(self.range[0]), to_value=float(self.range[1]), step=0.0)]
        elif self.range is not None and isinstance(self.default, int) \
                and not isinstance(self.default, bool):
            desc.integer_range = [IntegerRange(from_value=int(self.range[0]),
                                               to_value=int(self.range[1]), step=1)]
        return desc

    def reject(self, value) -> str | None:
        """Why ``value`` is not one of the choices, or None (type and range are rclpy's)."""
        if self.choices and value not in self.choices:
            return f"{self.name} {value!r} is not one of {', '.join(map(str, self.choices))}"
        return None


def _declare_one(node, p: Param):
    default = Parameter.Type.STRING_ARRAY if isinstance(p.default, list) else p.default
    try:
        value = node.declare_parameter(p.name, default, p.descriptor()).value
    except rclpy.exceptions.ParameterException as exc:
        reason = str(exc).split("Reason: ", 1)[-1]
        raise ConfigError(f"parameter {p.name}: {reason}") from None
    if isinstance(p.default, list):
        value = list(p.default) if value is None else list(value)
    return value


def declare(node, params: Sequence[Param],
            cross_check: Callable[[dict, dict], str | None] | None = None,
            on_change: Callable[[dict], None] | None = None) -> dict:
    """Declare ``params`` on ``node``; returns the start-up values (name -> value).

    ``cross_check(values, changed)`` gets the would-be values and the changed subset and
    returns a one-line reason to reject, or None; it runs on the executor thread, keep it
    cheap.  ``on_change(changed)`` runs after an accepted change.  Raises :class:`ConfigError`
    for invalid start-up values.
    """
    spec = {p.name: p for p in params}
    values = {p.name: _declare_one(node, p) for p in params}
    for p in params:
        reason = p.reject(values[p.name])
        if reason:
            raise ConfigError(reason)
    reason = cross_check(dict(values), dict(values)) if cross_check else None
    if reason:
        raise ConfigError(reason)
    current = dict(values)
    lock = threading.Lock()

    def validate(changes) -> SetParametersResult:
        changed = {c.name: c.value for c in changes if c.name in spec}
        reason = next(filter(None, (spec[k].reject(v) for k, v in changed.items())), None)
        if reason is None and changed and cross_check is not None:
            with lock:
                would_be = {**current, **changed}
            try:
                reason = cross_check(would_be, changed)
            except Exception as exc:  # noqa: BLE001 -- a check must never kill the service
                reason = f"{type(exc).__name__}: {exc}"
        return SetParametersResult(successful=not reason, reason=reason or "")

    def applied(changes) -> None:
        changed = {c.name: c.value for c in changes if c.name in spec}
        if changed:
            with lock:
                current.update(changed)
            if on_change is not None:
                on_change(changed)

    node.add_on_set_parameters_callback(validate)
    node.add_post_set_parameters_callback(applied)
    return values


class NodeBase(Node):
    """A node run by :func:`run_node`: ``stopping`` (an Event for its threads),
    :meth:`request_stop`, guarded :meth:`publish`, and :meth:`close` to override."""

    def __init__(self, node_name: str, **kwargs):
        super().__init__(node_name, **kwargs)
        self.stopping = threading.Event()
        self.exit_code: int | None = None

    def request_stop(self, code: int = EXIT_OK) -> None:
        """Stop the run loop with exit ``code`` (any thread; the first code wins)."""
        if self.exit_code is None:
            self.exit_code = code
        self.stopping.set()
        executor = self.executor
        if executor is not None:
            executor.wake()

    def publish(self, publisher, msg) -> None:
        """``publisher.publish(msg)`` for threads: silent once the node is stopping."""
        try:
            publisher.publish(msg)
        except Exception:  # noqa: BLE001 -- the context may be going away under a thread
            if not self.stopping.is_set():
                raise

    def close(self) -> int | None:
        """Finish: flush, join threads, close files.  May return an exit code."""
        return None


class _SignalFlag:
    """SIGINT/SIGTERM -> ``signum`` (and a wake-up of the executor); nothing else.  Once
    stopping, both are ignored (:meth:`ignore`): a second Ctrl-C during ``close()`` or the
    interpreter's exit (where Python restores the default handlers) must not kill the node."""

    SIGNALS = (signal.SIGINT, signal.SIGTERM)

    def __init__(self):
        self.signum: int | None = None
        self.executor = None
        for sig in self.SIGNALS:
            signal.signal(sig, self)

    def ignore(self) -> None:
        for sig in self.SIGNALS:
            signal.signal(sig, signal.SIG_IGN)

    def __call__(self, signum, _frame):
        self.signum = signum
        self.ignore()
        executor = self.executor
        if executor is not None:
            try:
                executor.wake()
            except Exception:  # noqa: BLE001 -- being shut down: the flag is enough
                pass


def run_node(node_factory: Callable[[], NodeBase], args=None) -> int:
    """Init rclpy, build the node, spin until a signal or a stop request, close; exit code.

    0 on SIGINT/SIGTERM and a plain stop, ``ConfigError.code`` (2) for a bad configuration,
    else the node's ``request_stop`` code or what its ``close()`` returns.
    """
    args = sys.argv if args is None else args
    name = Path(args[0]).stem if args else "node"
    flag = _SignalFlag()
    if EARLY_SIGNALS:  # stopped before it started
        flag.ignore()
        return EXIT_OK
    faulthandler.register(signal.SIGUSR1, all_threads=True)  # kill -USR1: every thread's stack
    try:
        rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO)
    except Exception as exc:  # noqa: BLE001 -- e.g. malformed --ros-args
        print(f"[ERROR] {name}: {str(exc).splitlines()[0]}", file=sys.stderr, flush=True)
        return EXIT_CONFIG
    node = executor = None
    code = EXIT_OK
    try:
        node = node_factory()
        executor = SingleThreadedExecutor()
        executor.add_node(node)
        flag.executor = executor
        while flag.signum is None and not node.stopping.is_set():
            try:
                executor.spin_once(timeout_sec=SPIN_TIMEOUT_S)
            except ExternalShutdownException:
                break
            except Exception:  # noqa: BLE001 -- a failing callback must not kill the node
                if flag.signum is None and not node.stopping.is_set():
                    node.get_logger().error("callback failed:\n" + traceback.format_exc())
        if flag.signum is not None:
            node.get_logger().info(f"{signal.Signals(flag.signum).name}: stopping")
        node.request_stop(EXIT_OK)
        code = node.exit_code
    except ConfigError as exc:
        print(f"[ERROR] {name}: {exc}", file=sys.stderr, flush=True)
        code = exc.code
    except rclpy.exceptions.ParameterException as exc:
        print(f"[ERROR] {name}: {exc}", file=sys.stderr, flush=True)
        code = EXIT_CONFIG
    finally:
        flag.executor = None
        flag.ignore()
        code = _teardown(node, executor, code)
    return code


def _teardown(node: NodeBase | None, executor, code: int) -> int:
    if node is not None:
        node.stopping.set()
        try:
            closed = node.close()
            code = code or closed or EXIT_OK
        except Exception as exc:  # noqa: BLE001 -- shutting down anyway
            print(f"[WARN] close failed: {exc}", file=sys.stderr, flush=True)
            code = code or EXIT_FAILED
    steps = [rclpy.try_shutdown]
    if node is not None:
        steps.insert(0, node.destroy_node)
    if executor is not None:
        steps.insert(0, lambda: executor.shutdown(timeout_sec=1.0))
    for step in steps:
        try:
            step()
        except Exception:  # noqa: BLE001 -- nothing left to protect
            pass
    return code


def message_class(type_name: str):
    """The Python class of a message type, 'pkg/msg/Type' (or 'pkg/Type')."""
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        parts.insert(1, "msg")
    if len(parts) != 3 or not all(parts):
        raise ValueError(f"not a ROS 2 message type name: {type_name!r}")
    return getattr(importlib.import_module(f"{parts[0]}.{parts[1]}"), parts[2])


def is_message_class(cls) -> bool:
    """True for a generated ROS 2 message class (what ``create_publisher`` takes)."""
    return isinstance(cls, type) and hasattr(type(cls), "_TYPE_SUPPORT") \
        and hasattr(cls, "get_fields_and_field_types")


class Diagnostics:
    """Publishes DiagnosticArray messages on /diagnostics (reliable, depth 10)."""

    OK, WARN, ERROR, STALE = (DiagnosticStatus.OK, DiagnosticStatus.WARN,
                              DiagnosticStatus.ERROR, DiagnosticStatus.STALE)

    def __init__(self, node, hardware_id: str = ""):
        self.node = node
        self.hardware_id = hardware_id
        self.pub = node.create_publisher(DiagnosticArray, "/diagnostics", 10)

    def status(self, name: str, level: int, message: str, values: dict,
               hardware_id: str | None = None) -> DiagnosticStatus:
        return DiagnosticStatus(
            level=level if isinstance(level, bytes) else bytes([level]), name=name,
            message=message, hardware_id=self.hardware_id if hardware_id is None
            else hardware_id, values=[KeyValue(key=str(k), value=_fmt(v))
                                      for k, v in values.items()])

    def publish(self, *statuses: DiagnosticStatus) -> None:
        msg = DiagnosticArray(status=list(statuses))
        msg.header.stamp = self.node.get_clock().now().to_msg()
        if isinstance(self.node, NodeBase):
            self.node.publish(self.pub, msg)
        else:
            self.pub.publish(msg)

    def report(self, name: str, level: int, message: str, values: dict,
               hardware_id: str | None = None) -> None:
        """Publish one status."""
        self.publish(self.status(name, level, message, values, hardware_id))


def _fmt(v) -> str:
    if isinstance(v, float):
        return "nan" if math.isnan(v) else f"{v:.6g}"
    return str(v)
