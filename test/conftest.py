"""Shared fixtures: an isolated ROS 2 environment and the installed ros2-run executables.

Every test run picks its own ROS_DOMAIN_ID and keeps discovery on localhost, so
concurrent runs never hear each other.  Node processes are started through
``<prefix>/lib/ship_motion_predictor/<exe>``, exactly where ``ros2 run`` looks.
"""

import os

# One BLAS thread, as the nodes run (nodes/predictor.py): the offline references then sum in the
# same order as the node, and node-vs-offline comparisons hold to the last bits.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")


def _numpy_avx512() -> bool:
    """numpy >= 2.4 on a CPU with AVX-512 (it dispatches its X86_V4 kernels there)."""
    from importlib.metadata import PackageNotFoundError, version

    try:
        major, minor = (int(x) for x in version("numpy").split(".")[:2])
        with open("/proc/cpuinfo") as f:
            return (major, minor) >= (2, 4) and " avx512f" in f.read()
    except (PackageNotFoundError, OSError, ValueError):
        return False


# The committed references (simulated trials, bags, node-vs-offline records) were computed with
# numpy's AVX2 kernels; its AVX-512 sin, cos and exp round some results differently in the last
# bit, so the bit-identity tests (and the nodes they start) run on the AVX2 kernels everywhere.
if _numpy_avx512():
    os.environ.setdefault("NPY_DISABLE_CPU_FEATURES", "X86_V4")

import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from markers import (  # noqa: F401  (the automatic markers' hooks)
    pytest_addoption,
    pytest_collection_modifyitems,
    pytest_configure,
    pytest_runtest_protocol,
    pytest_terminal_summary,
)

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"  # data files copied in with their licence notes (data/README.md)
PREFIX = Path(sys.prefix)


def _domain_id() -> int:
    # 0..101 are the portable domain ids; spread the runs by pid.
    return 1 + os.getpid() % 100


@pytest.fixture(scope="session")
def ros_env():
    """Environment for node processes: this venv's prefix, a private domain, localhost only."""
    env = dict(os.environ)
    env["AMENT_PREFIX_PATH"] = str(PREFIX)
    env["ROS_DOMAIN_ID"] = str(_domain_id())
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    env.setdefault("RCUTILS_LOGGING_BUFFERED_STREAM", "0")
    os.environ.update({k: env[k] for k in ("AMENT_PREFIX_PATH", "ROS_DOMAIN_ID",
                                           "ROS_AUTOMATIC_DISCOVERY_RANGE")})
    return env


def executable(name: str) -> Path:
    """Resolve an executable the way ros2run does: ament index prefix, then lib/<pkg>/<exe>."""
    from ament_index_python.packages import get_package_prefix

    prefix = Path(get_package_prefix("ship_motion_predictor"))
    path = prefix / "lib" / "ship_motion_predictor" / name
    assert path.is_file() and os.access(path, os.X_OK), f"{path} is not an executable file"
    return path


class NodeProcess:
    """A node started as its own process; collects output; stops with a signal."""

    def __init__(self, name, args, env, log_dir: Path):
        self.name = name
        self.log_path = log_dir / f"{name}-{time.monotonic_ns()}.log"
        self._log = open(self.log_path, "w")
        self.proc = subprocess.Popen([str(executable(name)), *args], env=env,
                                     stdout=self._log, stderr=subprocess.STDOUT,
                                     start_new_session=True)

    def output(self) -> str:
        if not self._log.closed:
            self._log.flush()
        return self.log_path.read_text()

    def stop(self, sig=signal.SIGINT, timeout=15.0) -> int:
        if self.proc.poll() is None:
            self.proc.send_signal(sig)
            try:
                self.proc.wait(timeout)
            except subprocess.TimeoutExpired:
                os.killpg(self.proc.pid, signal.SIGKILL)
                self.proc.wait()
        self._log.close()
        return self.proc.returncode


@pytest.fixture
def start_node(ros_env, tmp_path):
    """``start_node('predictor', '--ros-args', '-p', 'horizon_s:=6.0')`` -> NodeProcess."""
    started = []

    def _start(name, *args, env=None):
        node = NodeProcess(name, list(args), env or ros_env, tmp_path)
        started.append(node)
        return node

    yield _start
    for node in started:
        node.stop(signal.SIGKILL if node.proc.poll() is None else signal.SIGINT, timeout=5)


def parameter_value(v):
    """rcl_interfaces/ParameterValue of a Python bool, int, float or str."""
    from rcl_interfaces.msg import ParameterType, ParameterValue

    pv = ParameterValue()
    if isinstance(v, bool):
        pv.type, pv.bool_value = ParameterType.PARAMETER_BOOL, v
    elif isinstance(v, int):
        pv.type, pv.integer_value = ParameterType.PARAMETER_INTEGER, v
    elif isinstance(v, float):
        pv.type, pv.double_value = ParameterType.PARAMETER_DOUBLE, v
    else:
        pv.type, pv.string_value = ParameterType.PARAMETER_STRING, v
    return pv


def set_parameters(node, node_name, timeout=10.0, **values):
    """SetParameters on ``node_name`` through ``node`` (spun by a background executor);
    returns the SetParametersResult list, one per value."""
    from rcl_interfaces.msg import Parameter
    from rcl_interfaces.srv import SetParameters

    cli = node.create_client(SetParameters, f"/{node_name}/set_parameters")
    assert cli.wait_for_service(timeout_sec=timeout), "set_parameters service not found"
    req = SetParameters.Request()
    req.parameters = [Parameter(name=k, value=parameter_value(v)) for k, v in values.items()]
    fut = cli.call_async(req)
    end = time.monotonic() + timeout
    while not fut.done() and time.monotonic() < end:
        time.sleep(0.02)
    assert fut.done(), "set_parameters timed out"
    node.destroy_client(cli)
    return fut.result().results


def stamp_header(msg, t_s: float, frame_id: str):
    """Set ``msg.header`` to stamp ``t_s`` (s, rounded to the µs) and ``frame_id``; returns msg."""
    us = int(round(t_s * 1e6))
    msg.header.stamp.sec, rest = divmod(us, 1_000_000)
    msg.header.stamp.nanosec = rest * 1000
    msg.header.frame_id = frame_id
    return msg


@pytest.fixture
def probe(ros_env, request):
    """A small rclpy node of this test process (test_predictor_node.RosProbe), named after
    the test module."""
    from test_predictor_node import RosProbe

    p = RosProbe(request.module.__name__.removeprefix("test_") + "_probe")
    yield p
    p.close()
