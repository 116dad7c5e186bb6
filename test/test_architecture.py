"""The layer rules of docs/architecture.md, checked on the source: imports point one way, rclpy only
in nodes/, modules and nodes within their size limits."""

import ast
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "ship_motion_predictor"

#: layer -> the layers it may import (besides itself)
ALLOWED = {
    "physics": set(),
    "engine": {"physics"},
    "sim": {"physics"},
    "sensor": {"physics"},
    "bags": {"physics"},
    "deck": {"physics", "engine"},
    "app": {"physics", "engine", "sim", "sensor", "bags", "deck"},
    "display": {"physics", "engine", "sim", "sensor", "bags", "deck", "app"},
    "nodes": {"physics", "engine", "sim", "sensor", "bags", "deck", "app", "display"},
}
ROS_ONLY = ("rclpy", "rcl_interfaces", "std_msgs", "geometry_msgs", "sensor_msgs",
            "diagnostic_msgs", "trajectory_msgs", "rosgraph_msgs", "builtin_interfaces")
MAX_MODULE_LINES = 400
MAX_NODE_LINES = 300

MODULES = sorted(p for p in PKG.rglob("*.py"))


def layer_of(path: Path) -> str | None:
    rel = path.relative_to(PKG).parts
    return rel[0] if len(rel) > 1 else None


def imported_layers(path: Path):
    """(line, imported top-level module or package layer) of every import in ``path``."""
    tree = ast.parse(path.read_text())
    pkg_parts = list(path.relative_to(PKG).parent.parts)
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                yield node.lineno, alias.name
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = pkg_parts[:len(pkg_parts) - (node.level - 1)]
                parts = base + (node.module.split(".") if node.module else [])
                if not parts and node.module is None:
                    for alias in node.names:  # from .. import layer
                        yield node.lineno, "ship_motion_predictor." + alias.name
                    continue
                yield node.lineno, ".".join(["ship_motion_predictor"] + parts)
            elif node.module:
                yield node.lineno, node.module


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_imports_point_one_way(path):
    layer = layer_of(path)
    if layer is None:
        return
    for line, name in imported_layers(path):
        parts = name.split(".")
        if parts[0] in ROS_ONLY:
            assert layer == "nodes", f"{path.name}:{line} imports {name} outside nodes/"
        if parts[0] == "ship_motion_predictor" and len(parts) > 1 and parts[1] in ALLOWED:
            target = parts[1]
            assert target == layer or target in ALLOWED[layer], (
                f"{path.relative_to(PKG)}:{line}: {layer}/ may not import {target}/")


@pytest.mark.parametrize("path", MODULES, ids=lambda p: str(p.relative_to(PKG)))
def test_module_size(path):
    n = len(path.read_text().splitlines())
    limit = MAX_NODE_LINES if layer_of(path) == "nodes" and path.stem not in (
        "__init__", "base", "common") else MAX_MODULE_LINES
    assert n <= limit, f"{path.relative_to(PKG)} has {n} lines (limit {limit})"


def test_every_layer_is_known():
    layers = {p.name for p in PKG.iterdir() if p.is_dir() and (p / "__init__.py").exists()}
    assert layers <= set(ALLOWED), layers - set(ALLOWED)
