"""Offered QoS profiles as rosbag2 (Jazzy, metadata version 9) stores them.

Version 9 writes policies as the strings of rmw's ``rmw_qos_*_policy_to_str`` ("unknown" for
UNKNOWN) and durations as ``{sec, nsec}``; version <= 8 wrote the rmw enum integers.  Both are
read.  Liveliness takes only what Jazzy's rmw knows: ``MANUAL_BY_NODE`` (2) is deprecated there
and has no name, so it is rejected.
"""

from __future__ import annotations

from collections.abc import Iterable

import yaml

INFINITE_NS = 0x7FFFFFFFFFFFFFFF  # RMW_DURATION_INFINITE -> sec 9223372036, nsec 854775807

#: policy name -> rmw enum value (rmw/types.h, Jazzy)
HISTORY = {"system_default": 0, "keep_last": 1, "keep_all": 2, "unknown": 3}
RELIABILITY = {"system_default": 0, "reliable": 1, "best_effort": 2, "unknown": 3,
               "best_available": 4}
DURABILITY = {"system_default": 0, "transient_local": 1, "volatile": 2, "unknown": 3,
              "best_available": 4}
LIVELINESS = {"system_default": 0, "automatic": 1, "manual_by_topic": 3, "unknown": 4,
              "best_available": 5}
_POLICIES = {"history": HISTORY, "reliability": RELIABILITY, "durability": DURABILITY,
             "liveliness": LIVELINESS}
QOS_KEYS = ("history", "depth", "reliability", "durability", "deadline", "lifespan",
            "liveliness", "liveliness_lease_duration", "avoid_ros_namespace_conventions")
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")
#: the "infinite" durations of Foxy-era RMWs (rosbag2_storage qos.cpp maps them to infinite)
_FOXY_INFINITE = ((0x7FFFFFFF, 0xFFFFFFFF), (0x7FFFFFFF, 0x7FFFFFFF))


def _duration(ns: int | None) -> dict:
    ns = INFINITE_NS if ns is None or ns < 0 or ns >= INFINITE_NS else int(ns)
    return {"sec": ns // 1_000_000_000, "nsec": ns % 1_000_000_000}


def duration_ns(d: dict) -> int:
    """``{'sec', 'nsec'}`` -> ns; the infinite values of Foxy-era RMWs map to INFINITE_NS."""
    sec, nsec = int(d["sec"]), int(d["nsec"])
    if (sec, nsec) in _FOXY_INFINITE:
        return INFINITE_NS
    return min(sec * 1_000_000_000 + nsec, INFINITE_NS)


def _policy(kind: str, value) -> str:
    """A policy as its rosbag2 v9 name, from a name, an rmw integer or an rclpy enum."""
    names = _POLICIES[kind]
    if isinstance(value, bool):
        raise ValueError(f"bad QoS {kind}: {value!r}")
    if hasattr(value, "name"):  # rclpy enums
        value = value.name
    if isinstance(value, int):
        for name, number in names.items():
            if number == value:
                return name
        raise ValueError(f"bad QoS {kind} value {value}: expected one of "
                         f"{', '.join(map(str, names.values()))}")
    s = str(value).strip().lower()
    if s not in names:
        raise ValueError(f"bad QoS {kind} {value!r}: expected one of {', '.join(names)}")
    return s


def qos_profile(history="unknown", depth=0, reliability="reliable", durability="volatile",
                deadline_ns=None, lifespan_ns=None, liveliness="automatic",
                liveliness_lease_duration_ns=None,
                avoid_ros_namespace_conventions=False) -> dict:
    """One offered QoS profile in rosbag2's YAML layout (durations None = infinite)."""
    return {
        "history": _policy("history", history),
        "depth": int(depth),
        "reliability": _policy("reliability", reliability),
        "durability": _policy("durability", durability),
        "deadline": _duration(deadline_ns),
        "lifespan": _duration(lifespan_ns),
        "liveliness": _policy("liveliness", liveliness),
        "liveliness_lease_duration": _duration(liveliness_lease_duration_ns),
        "avoid_ros_namespace_conventions": bool(avoid_ros_namespace_conventions),
    }


def normalise_qos(item: dict) -> dict:
    """A profile dict (v9 strings or v<=8 integers) in the v9 layout; ValueError if bad."""
    if not isinstance(item, dict):
        raise ValueError(f"QoS profile is not a mapping: {item!r}")
    missing = [k for k in QOS_KEYS if k not in item]
    if missing:
        raise ValueError(f"QoS profile lacks {', '.join(missing)}")
    out = {k: _policy(k, item[k]) if k in _POLICIES else item[k] for k in QOS_KEYS}
    out["depth"] = int(item["depth"])
    for key in _DURATIONS:
        out[key] = _duration(duration_ns(item[key]))
    out["avoid_ros_namespace_conventions"] = bool(item["avoid_ros_namespace_conventions"])
    return out


def qos_yaml(profiles: Iterable[dict]) -> str:
    """YAML text of a list of profiles, laid out like yaml-cpp's ``YAML::Dump`` in rosbag2."""
    lines = []
    for p in (normalise_qos(p) for p in profiles):
        for i, key in enumerate(QOS_KEYS):
            lead = "  " if i else "- "
            value = p[key]
            if isinstance(value, dict):
                lines += [f"{lead}{key}:", f"    sec: {value['sec']}", f"    nsec: {value['nsec']}"]
            elif isinstance(value, bool):
                lines.append(f"{lead}{key}: {'true' if value else 'false'}")
            else:
                lines.append(f"{lead}{key}: {value}")
    return "\n".join(lines) if lines else "[]"


def parse_qos_yaml(text: str) -> list[dict]:
    """Offered QoS profiles from channel metadata (version 9 strings or version <= 8 ints)."""
    if not text or not text.strip():
        return []
    try:
        items = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise ValueError(f"offered_qos_profiles is not YAML: {exc}") from None
    if items is None:
        return []
    if not isinstance(items, list):
        raise ValueError("offered_qos_profiles is not a YAML sequence")
    return [normalise_qos(i) for i in items]
