"""The layer rules of docs/architecture.md, checked on the source of every module (package
``__init__`` files and the modules at the package root included): imports point one way, rclpy
only in nodes/, modules and nodes within their size limits."""

import ast
import sys
from pathlib import Path

import pytest

PKG = Path(__file__).resolve().parents[1] / "ship_motion_predictor"

ROOT = "(root)"  #: the modules at the package root (stamps, lazy, __init__): utilities
#: layer -> the layers it may import (besides itself; every layer may import the root modules)
ALLOWED = {
    ROOT: set(),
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


def layer_of(path: Path) -> str:
    rel = path.relative_to(PKG).parts
    return rel[0] if len(rel) > 1 else ROOT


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


def test_every_module_is_checked():
    """The root modules and every package's ``__init__`` are among the modules checked."""
    names = {str(p.relative_to(PKG)) for p in MODULES}
    assert {"__init__.py", "stamps.py", "lazy.py", "nodes/__init__.py",
            "engine/__init__.py"} <= names


def test_the_rules_catch_rclpy_at_the_root(tmp_path, monkeypatch):
    """A root module importing rclpy, or a root module importing a layer, fails the check."""
    bad = {"ros.py": "import rclpy\n", "up.py": "from .engine import engine\n",
           "fine.py": "from . import stamps\nimport numpy\n"}
    for name, text in bad.items():
        (tmp_path / name).write_text(text)
    monkeypatch.setattr(sys.modules[__name__], "PKG", tmp_path)
    for name in ("ros.py", "up.py"):
        with pytest.raises(AssertionError):
            test_imports_point_one_way(tmp_path / name)
    test_imports_point_one_way(tmp_path / "fine.py")
