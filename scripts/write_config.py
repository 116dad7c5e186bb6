#!/usr/bin/env python3
"""Write config/<node>.yaml from the nodes' parameter specs (every parameter, its default,
unit, range, choices; the comment lines above ``<node>:`` are kept as written); ``--check``
exits 1 if a file differs (test/test_config.py runs it)."""

from __future__ import annotations

import argparse
import importlib
import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
CONFIG = ROOT / "config"
sys.path.insert(0, str(ROOT))  # the specs of this checkout, not of an installed copy
NODES = {"predictor": "predictor_params", "sea_simulator": "sea_simulator",
         "wave_sensor": "wave_sensor_params", "recorder": "recorder", "player": "player",
         "lso_display": "lso_display"}


def specs(node: str):
    """The ``PARAMS`` of ``node`` (the spec list its module declares)."""
    return importlib.import_module(f"ship_motion_predictor.nodes.{NODES[node]}").PARAMS


def number(v) -> str:
    return f"{v:g}" if isinstance(v, float) else str(v)


def _value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, str):
        return json.dumps(v)
    if isinstance(v, list):
        return json.dumps(v)
    return repr(v)


def header(node: str, path: Path) -> list[str]:
    """The comment lines above ``<node>:`` of the file as it is (written by hand), else one."""
    if path.is_file():
        lines = path.read_text().splitlines()
        if f"{node}:" in lines:
            return lines[:lines.index(f"{node}:")]
    return [f"# {node}: every parameter with its default (SI).",
            f"# ros2 run ship_motion_predictor {node} --ros-args --params-file config/{node}.yaml"]


def render(node: str, params, head: list[str]) -> str:
    lines = head + [f"{node}:", "  ros__parameters:"]
    for p in params:
        text = p.description + (f" [{p.unit}]" if p.unit else "")
        if p.range is not None:
            text += f", range [{number(p.range[0])}, {number(p.range[1])}]"
        if p.choices:
            text += ", one of: " + ", ".join(map(str, p.choices))
        if p.read_only:
            text += " (read-only: fixed at start-up)"
        lines.append(f"    # {text}")
        if p.default == []:  # unset (rcl's YAML parser refuses an empty sequence)
            lines.append(f"    # {p.name}: [\"...\"]")
        else:
            lines.append(f"    {p.name}: {_value(p.default)}")
    return "\n".join(lines) + "\n"


def sync(texts: dict, argv, what: str, script: str) -> int:
    """Write ``texts`` ({path: text}), or with ``--check`` in ``argv`` report the stale ones
    (exit 1); the command line of both scripts."""
    ap = argparse.ArgumentParser(description=f"write {what} from the parameter specs")
    ap.add_argument("--check", action="store_true", help="only report what is out of date")
    args = ap.parse_args(argv)
    if not args.check:
        for path, text in texts.items():
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(text)
        return 0
    stale = [p.name for p, text in texts.items() if not p.is_file() or p.read_text() != text]
    if stale:
        print(f"{what} out of date (run {script}): {', '.join(stale)}")
        return 1
    return 0


def main(argv=None) -> int:
    paths = {node: CONFIG / f"{node}.yaml" for node in NODES}
    texts = {paths[n]: render(n, specs(n), header(n, paths[n])) for n in NODES}
    return sync(texts, argv, "config", "scripts/write_config.py")


if __name__ == "__main__":
    sys.exit(main())
