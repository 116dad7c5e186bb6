"""ROS 2 message definitions, type hashes and CDR without rclpy.

``message_definition('sensor_msgs/msg/Imu')`` returns the ``ros2msg`` schema text that rosbag2
writes into MCAP files: the type's ``.msg`` text followed by every dependency, each once, as
``====...\\nMSG: pkg/Type\\n<text>``.  Definitions and type descriptions (``RIHS01`` hashes) are
read from the installed ``share/<pkg>/msg/`` files under ``$AMENT_PREFIX_PATH`` (ROS 2 Jazzy
wheels or apt packages).

``encoder(type)`` / ``decoder(type)`` are CDR (de)serialisers of the ``rosbags`` type system
(``Typestore.serialize_cdr`` / ``deserialize_cdr``) built from that text.  The encoder takes
plain dicts with the ROS field names (missing fields get ROS defaults: 0, "", empty arrays) or
``rosbags`` message objects; the decoder returns ``rosbags`` message objects (attributes with
the ROS field names, numpy arrays for numeric arrays).  Nodes use ``rclpy.serialization``.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

import numpy as np
import yaml

PRIMITIVES = {
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring",
}
SEPARATOR = "=" * 80


class MessageDefinitionError(LookupError):
    pass


def normalize_type(type_name: str) -> str:
    """'sensor_msgs/Imu' or 'sensor_msgs/msg/Imu' -> 'sensor_msgs/msg/Imu'."""
    parts = type_name.strip().split("/")
    if len(parts) == 2:
        return f"{parts[0]}/msg/{parts[1]}"
    if len(parts) == 3 and parts[1] == "msg":
        return type_name.strip()
    raise MessageDefinitionError(f"not a ROS 2 message type name: {type_name!r}")


def prefixes() -> list[Path]:
    env = os.environ.get("AMENT_PREFIX_PATH", "")
    paths = [Path(p) for p in env.split(os.pathsep) if p]
    if Path(sys.prefix) not in paths:
        paths.append(Path(sys.prefix))
    return paths


@functools.cache
def msg_text(type_name: str) -> str:
    """The raw ``.msg`` text of one type."""
    pkg, _, name = normalize_type(type_name).split("/")
    for prefix in prefixes():
        path = prefix / "share" / pkg / "msg" / f"{name}.msg"
        if path.is_file():
            return path.read_text()
    raise MessageDefinitionError(
        f"no definition for {type_name}: {pkg}/msg/{name}.msg not found under "
        f"AMENT_PREFIX_PATH ({os.environ.get('AMENT_PREFIX_PATH', 'unset')})"
    )


_FIELD = re.compile(r"^\s*([A-Za-z][\w/]*)(\[[^\]]*\])?\s+([A-Za-z]\w*)")


def dependencies(type_name: str) -> list[str]:
    """Direct message-type dependencies of ``type_name`` ('pkg/msg/Name'), in field order."""
    pkg = normalize_type(type_name).split("/")[0]
    out = []
    for line in msg_text(type_name).splitlines():
        line = line.split("#", 1)[0]
        m = _FIELD.match(line)
        if not m or "=" in line.split(m.group(3), 1)[1][:2]:
            continue  # blank, comment or constant
        base = m.group(1)
        if base in PRIMITIVES or base.startswith(("string<", "wstring<")):
            continue
        if "/" in base:
            dep = normalize_type(base)
        elif base == "Header":
            dep = "std_msgs/msg/Header"
        else:
            dep = f"{pkg}/msg/{base}"
        if dep not in out:
            out.append(dep)
    return out


@functools.cache
def message_definition(type_name: str) -> str:
    """rosbag2-style ``ros2msg`` schema text with dependencies concatenated (depth first)."""
    type_name = normalize_type(type_name)
    seen: list[str] = []

    def visit(t):
        for dep in dependencies(t):
            if dep not in seen and dep != type_name:
                seen.append(dep)
                visit(dep)

    visit(type_name)
    parts = [msg_text(type_name).rstrip("\n")]
    for dep in seen:
        pkg, _, name = dep.split("/")
        parts.append(f"{SEPARATOR}\nMSG: {pkg}/{name}\n{msg_text(dep).rstrip(chr(10))}")
    return "\n".join(parts) + "\n"


def type_hash(type_name: str) -> str:
    """``RIHS01_...`` type hash from the installed type description JSON, "" if not found."""
    try:
        pkg, _, name = normalize_type(type_name).split("/")
    except MessageDefinitionError:
        return ""
    for prefix in prefixes():
        path = prefix / "share" / pkg / "msg" / f"{name}.json"
        if path.is_file():
            try:
                doc = json.loads(path.read_text())
            except (OSError, ValueError):
                return ""
            for entry in doc.get("type_hashes", []):
                if entry.get("type_name") == f"{pkg}/msg/{name}":
                    return str(entry.get("hash_string", ""))
            return ""
    return ""


# -- CDR through the rosbags type system -----------------------------------------------------

_DTYPES = {"bool": np.bool_, "byte": np.uint8, "char": np.uint8, "float32": np.float32,
           "float64": np.float64, "int8": np.int8, "uint8": np.uint8, "int16": np.int16,
           "uint16": np.uint16, "int32": np.int32, "uint32": np.uint32, "int64": np.int64,
           "uint64": np.uint64}
_BASE, _NAME, _ARRAY, _SEQUENCE = 1, 2, 3, 4  # rosbags.typesys.base.Nodetype values


@functools.cache
def _typestore():
    from rosbags.typesys import Stores, get_typestore

    return get_typestore(Stores.EMPTY)


def _registered(type_name: str, definition: str | None = None):
    """The type store, with ``type_name`` (and its dependencies) registered from ``definition``
    (default: the installed definition)."""
    from rosbags.typesys import TypesysError, get_types_from_msg

    store = _typestore()
    if type_name not in store.fielddefs:
        text = definition if definition is not None else message_definition(type_name)
        try:
            store.register(get_types_from_msg(text, type_name))
        except TypesysError as exc:
            raise MessageDefinitionError(f"bad definition of {type_name}: {exc}") from None
    return store


def field_defaults(type_name: str) -> dict:
    """Default values written in the ``.msg`` file (e.g. Quaternion ``w 1``): field -> value."""
    out = {}
    for line in msg_text(type_name).splitlines():
        line = line.split("#", 1)[0]
        m = _FIELD.match(line)
        rest = line[m.end():].strip() if m else ""
        if rest and not rest.startswith("="):
            out[m.group(3)] = yaml.safe_load(rest)
    return out


def _scalar_default(typ: str):
    return "" if typ in ("string", "wstring") else False if typ == "bool" else \
        0.0 if typ.startswith("float") else 0


def _converter(kind: int, spec, default):
    """f(given value or None) -> the field value a rosbags message object takes."""
    if kind == _NAME:
        build = _builder(spec)
        return lambda v: build({} if v is None else v)
    if kind == _BASE:
        d = _scalar_default(spec[0]) if default is None else default
        if spec[0] in ("byte", "char"):  # also as a bytes object of length 1
            return lambda v: d if v is None else v[0] if isinstance(v, bytes) else v
        return lambda v: d if v is None else v
    (sub_kind, sub_spec), size = spec
    n = size if kind == _ARRAY else 0
    if sub_kind == _BASE and sub_spec[0] in _DTYPES:
        dtype = _DTYPES[sub_spec[0]]
        empty = np.asarray(np.zeros(n) if default is None else default, dtype)

        def array(v):
            if v is None:
                return empty.copy()
            if isinstance(v, (bytes, bytearray, memoryview)):
                return np.frombuffer(v, dtype)
            return np.asarray(v, dtype)

        return array
    item = _converter(sub_kind, sub_spec, None)
    fill = [None] * n if default is None else list(default)
    return lambda v: [item(x) for x in (fill if v is None else v)]


@functools.cache
def _builder(type_name: str):
    """f(dict or rosbags object) -> rosbags message object of ``type_name`` (registered)."""
    store = _typestore()
    cls = store.types[type_name]
    defaults = field_defaults(type_name)
    fields = [(name, _converter(kind, spec, defaults.get(name)))
              for name, (kind, spec) in store.fielddefs[type_name][1]]

    def build(msg):
        if not isinstance(msg, dict):
            return msg
        get = msg.get
        return cls(**{name: conv(get(name)) for name, conv in fields})

    return build


@functools.cache
def encoder(type_name: str):
    """CDR serialiser ``f(msg) -> bytes`` for ``type_name`` (msg: dict or rosbags object)."""
    type_name = normalize_type(type_name)
    serialize = _registered(type_name).serialize_cdr
    build = _builder(type_name)

    def encode(msg) -> bytes:
        return bytes(serialize(build(msg), type_name))

    return encode


@functools.cache
def decoder(type_name: str, definition: str | None = None):
    """CDR deserialiser ``f(bytes) -> message object`` for ``type_name``; ``definition`` (e.g.
    a bag's schema text) is used if the type is not installed."""
    type_name = normalize_type(type_name)
    try:
        store = _registered(type_name)
    except MessageDefinitionError:
        if definition is None:
            raise
        store = _registered(type_name, definition)
    return functools.partial(store.deserialize_cdr, typename=type_name)


def stamp(t_ns: int) -> dict:
    """builtin_interfaces/Time from integer nanoseconds."""
    return {"sec": int(t_ns // 1_000_000_000), "nanosec": int(t_ns % 1_000_000_000)}


def stamp_to_ns(msg_stamp) -> int:
    return int(msg_stamp.sec) * 1_000_000_000 + int(msg_stamp.nanosec)
