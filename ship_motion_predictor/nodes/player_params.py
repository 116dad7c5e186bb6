"""The player's parameters, their cross-check, topic remaps and the playback QoS (rosbag2's
rule: the recorded offer if all publishers agreed)."""

from __future__ import annotations

import re
from functools import partial

from rclpy.duration import Duration
from rclpy.qos import (
    DurabilityPolicy,
    HistoryPolicy,
    LivelinessPolicy,
    QoSProfile,
    ReliabilityPolicy,
)

from ..bags import rosbag2 as rb
from .common import Param

_fixed = partial(Param, read_only=True)
PARAMS = [
    _fixed("bag_file", "", "the .mcap file to play (required)"),
    Param("rate", 1.0, "playback rate factor (2.0 = twice as fast); live", "",
          (0.001, 1000.0)),
    _fixed("start_offset_s", 0.0, "start this many seconds after the first message", "s",
           (0.0, 1e9)),
    Param("loop", False, "play again from the start when the end is reached; live"),
    _fixed("topics", [], "topics to play; unset/empty = all (subject to topic_regex / "
           "exclude_regex)"),
    _fixed("topic_regex", "", "play topics matching this regular expression (re.search)"),
    _fixed("exclude_regex", "", "do not play topics matching this regular expression"),
    _fixed("remap", [], "topic renames as '/from:=/to' (recorded name -> published name)"),
    _fixed("publish_clock", True, "publish bag time on /clock (rosgraph_msgs/Clock)"),
    _fixed("clock_frequency_hz", 100.0, "rate of /clock messages between bag messages (0 = "
           "only before each message)", "Hz", (0.0, 10000.0)),
    _fixed("start_delay_s", 0.0, "wait this long after creating the publishers", "s",
           (0.0, 3600.0)),
    _fixed("wait_for_subscribers", 0, "wait until every played topic has at least this many "
           "subscriptions (and /clock one, with publish_clock)", "", (0, 1000)),
    _fixed("wait_timeout_s", 10.0, "give up waiting for subscribers after this long (then "
           "play anyway)", "s", (0.0, 3600.0)),
    _fixed("qos_depth", 100, "history depth of the publishers", "", (1, 100000)),
    _fixed("linger_s", 2.0, "at the end, wait up to this long for reliable subscribers to "
           "acknowledge everything", "s", (0.0, 60.0)),
]


def parse_remaps(items) -> dict:
    out = {}
    for item in items:
        if not item:
            continue
        if ":=" not in item:
            raise ValueError(f"remap entry {item!r} is not '/from:=/to'")
        src, dst = (s.strip() for s in item.split(":=", 1))
        if not src.startswith("/") or not dst.startswith("/"):
            raise ValueError(f"remap entry {item!r}: both names must be absolute")
        out[src] = dst
    return out


def cross_check(p: dict, _changed: dict) -> str | None:
    for key in ("topic_regex", "exclude_regex"):
        try:
            re.compile(p[key])
        except re.error as exc:
            return f"{key} {p[key]!r} is not a regular expression: {exc}"
    try:
        parse_remaps(p["remap"])
    except ValueError as exc:
        return str(exc)
    if not p["bag_file"]:
        return "no bag: set the bag_file parameter (-p bag_file:=FILE.mcap)"
    return None


def playback_qos(profiles: list[dict], depth: int) -> QoSProfile:
    """rosbag2 Player: the recorded offer if all publishers agreed, else reliable/volatile."""
    qos = QoSProfile(history=HistoryPolicy.KEEP_LAST, depth=depth,
                     reliability=ReliabilityPolicy.RELIABLE,
                     durability=DurabilityPolicy.VOLATILE)
    if not profiles:
        return qos
    keys = ("reliability", "durability", "deadline", "lifespan", "liveliness",
            "liveliness_lease_duration")
    first = profiles[0]
    if any(tuple(str(p[k]) for k in keys) != tuple(str(first[k]) for k in keys)
           for p in profiles[1:]):
        return qos
    rel = {"reliable": ReliabilityPolicy.RELIABLE,
           "best_effort": ReliabilityPolicy.BEST_EFFORT}.get(first["reliability"])
    dur = {"volatile": DurabilityPolicy.VOLATILE,
           "transient_local": DurabilityPolicy.TRANSIENT_LOCAL}.get(first["durability"])
    live = {"automatic": LivelinessPolicy.AUTOMATIC,
            "manual_by_topic": LivelinessPolicy.MANUAL_BY_TOPIC}.get(first["liveliness"])
    if rel is not None:
        qos.reliability = rel
    if dur is not None:
        qos.durability = dur
    if live is not None:
        qos.liveliness = live
    for key in ("deadline", "lifespan", "liveliness_lease_duration"):
        ns = rb.duration_ns(first[key])
        if 0 < ns < rb.INFINITE_NS:
            setattr(qos, key, Duration(nanoseconds=ns))
    return qos
