"""Automatic markers: ``ros``, ``process``, ``root`` and ``slow`` are set at collection, never
by hand, so ``make test-fast`` (``-m "not ros and not process and not root and not slow"``)
stays fast as the suite grows.

- ``ros`` / ``process``: read from the source of the test and of the fixtures it uses
  (rclpy, the node fixtures, subprocess, multiprocessing), and from ``profile.json``;
- ``root``: the test (its decorators, fixtures or helpers) needs network namespaces or checks
  for root;
- ``slow``: ``profile.json`` says the test used more than ``SLOW_S`` of CPU (its own process
  and the ones it started) or more than ``SLOW_WALL_S`` of wall time.

``profile.json`` is what a full run measured (duration and whether a process was started)
for every test; ``make test-profile`` writes it again. A run reports the tests that broke
their marks (unmarked but slow, or starting a process) so the file can be refreshed.
"""

import inspect
import json
import os
import re
import subprocess
import time
from pathlib import Path

import pytest

PROFILE = Path(__file__).with_name("profile.json")
SLOW_S = 5.0  #: CPU s: the rest of the suite (make test-fast) then runs in about 2 min
SLOW_WALL_S = 60.0  # wall time is the machine's load as much as the test's; CPU time is not
_PROCESS = re.compile(r"\b(subprocess|Popen|start_node|NodeProcess|multiprocessing|"
                      r"ProcessPoolExecutor)\b")
_ROS = re.compile(r"\b(rclpy|ros_env|start_node|probe|RosProbe)\b")
_ROOT = re.compile(r"geteuid|netns")
_NODE_FIXTURES = {"start_node"}
_ROS_FIXTURES = {"ros_env", "start_node", "probe"}


def static_marks(source: str, fixtures) -> set[str]:
    """Marks read from the source of a test (and its fixtures) and the fixture names."""
    marks = set()
    fixtures = set(fixtures)
    if _PROCESS.search(source) or fixtures & _NODE_FIXTURES:
        marks.add("process")
    if _ROS.search(source) or fixtures & _ROS_FIXTURES:
        marks.add("ros")
    if _ROOT.search(source):
        marks.add("root")
    return marks


def profile_marks(nodeid: str, profile: dict) -> set[str]:
    """Marks from a recorded run: the test's own entry, else its function's worst case."""
    entries = [profile[nodeid]] if nodeid in profile else [
        e for k, e in profile.items() if k.split("[")[0] == nodeid.split("[")[0]]
    marks = set()
    if any(e["cpu_s"] > SLOW_S or e["duration_s"] > SLOW_WALL_S for e in entries):
        marks.add("slow")
    if any(e.get("process") for e in entries):
        marks.add("process")
    return marks


def _source(obj) -> str:
    try:
        return inspect.getsource(obj)
    except (OSError, TypeError):
        return ""


def _helper_sources(module, test_source: str) -> str:
    """Sources of the module-level functions of ``module`` that ``test_source`` calls."""
    if module is None:
        return ""
    helpers = [obj for name, obj in vars(module).items()
               if inspect.isfunction(obj) and not name.startswith("test_")
               and re.search(rf"\b{re.escape(name)}\(", test_source)]
    return "\n".join(_source(h) for h in helpers)


def _fixture_sources(item) -> str:
    """Sources of the fixtures of ``item`` that live in this test folder."""
    here = str(PROFILE.parent)
    parts = []
    for defs in item._fixtureinfo.name2fixturedefs.values():
        func = defs[-1].func
        if str(getattr(inspect.getmodule(func), "__file__", "")).startswith(here):
            parts.append(_source(func))
    return "\n".join(parts)


def _cpu_s() -> float:
    """CPU time of this process and of its waited-for children (s)."""
    t = os.times()
    return t.user + t.system + t.children_user + t.children_system


def _load_profile() -> dict:
    return json.loads(PROFILE.read_text()) if PROFILE.is_file() else {}


def pytest_addoption(parser):
    parser.addoption("--write-profile", action="store_true",
                     help="write test/profile.json from this run's durations and processes")


def pytest_configure(config):
    config._smp_profile = _load_profile()
    config._smp_seen = {}
    original = subprocess.Popen.__init__

    def traced_init(self, *args, **kwargs):
        config._smp_spawned = True
        original(self, *args, **kwargs)

    subprocess.Popen.__init__ = traced_init
    config._smp_spawned = False


def pytest_collection_modifyitems(config, items):
    profile = config._smp_profile
    config._smp_collected = {item.nodeid for item in items}
    for item in items:
        mod = getattr(item, "module", None)
        source = _source(getattr(item, "function", None)) + _fixture_sources(item)
        source += _helper_sources(mod, source)
        marks = static_marks(source, item.fixturenames) | profile_marks(item.nodeid, profile)
        for name in sorted(marks):
            item.add_marker(getattr(pytest.mark, name))


@pytest.hookimpl(hookwrapper=True)
def pytest_runtest_protocol(item, nextitem):
    item.config._smp_spawned = False
    t0, c0 = time.monotonic(), _cpu_s()
    yield
    seen = item.config._smp_seen
    seen[item.nodeid] = {"duration_s": round(time.monotonic() - t0, 2),
                         "cpu_s": round(_cpu_s() - c0, 2),
                         "process": bool(item.config._smp_spawned),
                         "marks": {m.name for m in item.iter_markers()}}


def pytest_terminal_summary(terminalreporter, config):
    broken = [(k, v) for k, v in config._smp_seen.items()
              if (("slow" in profile_marks("x", {"x": v})) and "slow" not in v["marks"])
              or (v["process"] and "process" not in v["marks"])]
    if broken:
        terminalreporter.write_sep("-", "tests outside their marks (make test-profile)")
        for nodeid, v in broken:
            terminalreporter.write_line(f"{nodeid}: {v['duration_s']:.1f} s wall, "
                                        f"{v['cpu_s']:.1f} s CPU, process {v['process']}")
    if config.getoption("--write-profile") and config._smp_seen:
        profile = {k: v for k, v in config._smp_profile.items() if k in config._smp_collected}
        profile.update({k: {key: v[key] for key in ("duration_s", "cpu_s", "process")}
                        for k, v in config._smp_seen.items()})
        PROFILE.write_text(json.dumps(dict(sorted(profile.items())), indent=1) + "\n")
        terminalreporter.write_line(f"wrote {PROFILE.name} ({len(profile)} tests)")
