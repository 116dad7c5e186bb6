"""The documented workspace route (docs/getting_started.md): ``colcon build`` in a fresh
workspace, then nodes run from ``install/`` the way ``ros2 run`` finds them.

The checkout's files are copied to ``<tmp>/ws/src/ship_motion_predictor``; colcon (with
colcon-ros, which reads ``ament_python`` from package.xml) builds it into ``install/`` (the
default isolated layout, and ``--symlink-install --merge-install`` as developers use it).  The
environment is the one ``. install/setup.bash`` gives on top of the ROS underlay (here the venv
that holds rclpy); the executables are looked up as ros2run does (ament index prefix of the
package, then ``lib/ship_motion_predictor/<exe>``).  A marker appended to the copied package's
``__init__.py`` proves that the node processes import the package from ``install/``, not
from the pip-installed copy in the venv.

Skipped, with the reason, only when colcon (colcon-core, colcon-ros) is not importable.
"""

import importlib.util
import os
import shutil
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from conftest import REPO
from ops_tools import Process, copy_sources, sourced_env

PKG = "ship_motion_predictor"
EXECUTABLES = ["sea_simulator", "wave_sensor", "predictor", "recorder", "player"]
_MISSING = [m for m in ("colcon_core", "colcon_ros") if importlib.util.find_spec(m) is None]
pytestmark = pytest.mark.skipif(
    bool(_MISSING), reason=f"colcon is not importable ({', '.join(_MISSING)} missing): "
                           "pip install colcon-common-extensions colcon-ros")
MARKER = '''
import os as _os
if _os.environ.get("SMP_IMPORT_MARKER"):  # added by test_colcon to the workspace copy only
    with open(_os.environ["SMP_IMPORT_MARKER"], "a") as _fh:
        _fh.write(f"{_os.getpid()} {__file__}\\n")
'''
LAYOUTS = {"isolated": [], "symlink_merged": ["--symlink-install", "--merge-install"]}


def colcon(ws: Path, *args, env: dict) -> subprocess.CompletedProcess:
    """colcon with this interpreter (the one colcon-core is importable from)."""
    cmd = [sys.executable, "-c", "import sys; from colcon_core.command import main; "
           "sys.exit(main())", *args]
    return subprocess.run(cmd, cwd=ws, env=env, capture_output=True, text=True, timeout=600)


def underlay_env(ros_env: dict, home: Path) -> dict:
    """A shell as a user has it before sourcing the workspace: the ROS underlay only (here the
    venv: rclpy, the message packages, python3 on PATH), no PYTHONPATH to this checkout."""
    env = dict(ros_env)
    env.pop("PYTHONPATH", None)
    env.pop("COLCON_PREFIX_PATH", None)
    env["PATH"] = f"{Path(sys.executable).parent}{os.pathsep}{env.get('PATH', '/usr/bin:/bin')}"
    env["COLCON_HOME"] = str(home)  # no user colcon defaults
    return env


@pytest.fixture(scope="module", params=list(LAYOUTS))
def workspace(request, tmp_path_factory, ros_env):
    layout = request.param
    ws = tmp_path_factory.mktemp(f"colcon_{layout}")
    src = ws / "src" / PKG
    n = copy_sources(REPO, src)
    assert (src / "package.xml").is_file() and n > 20, n
    with open(src / PKG / "__init__.py", "a") as fh:
        fh.write(MARKER)
    env = underlay_env(ros_env, ws / ".colcon")
    listed = colcon(ws, "list", env=env)
    assert listed.returncode == 0, listed.stderr
    assert f"{PKG}\tsrc/{PKG}\t(ros.ament_python)" in listed.stdout, listed.stdout
    t0 = time.monotonic()
    built = colcon(ws, "build", "--packages-select", PKG, "--event-handlers",
                   "console_direct+", *LAYOUTS[layout], env=env)
    print(f"colcon build ({layout}): {time.monotonic() - t0:.1f} s")
    assert built.returncode == 0, built.stdout[-3000:] + built.stderr[-3000:]
    prefix = ws / "install" if "--merge-install" in LAYOUTS[layout] else ws / "install" / PKG
    sourced = sourced_env(ws / "install" / "setup.bash", env, shell="bash") \
        if shutil.which("bash") else sourced_env(ws / "install" / "local_setup.sh", env)
    return {"ws": ws, "prefix": prefix, "env": sourced, "underlay": env, "layout": layout}


def ros2_run_path(env: dict, exe: str) -> Path:
    """What ``ros2 run ship_motion_predictor <exe>`` executes: the package's ament index
    prefix (AMENT_PREFIX_PATH order, as ros2run asks ament_index_python), lib/<pkg>/<exe>."""
    code = ("import sys; from ament_index_python.packages import get_package_prefix; "
            f"print(get_package_prefix('{PKG}'))")
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         check=True).stdout.strip()
    return Path(out) / "lib" / PKG / exe


def test_install_tree_is_what_ros2_run_needs(workspace):
    prefix, env = workspace["prefix"], workspace["env"]
    assert (prefix / "share" / "ament_index" / "resource_index" / "packages" / PKG).is_file()
    assert (prefix / "share" / PKG / "package.xml").is_file()
    for name in EXECUTABLES:
        assert (prefix / "share" / PKG / "config" / f"{name}.yaml").is_file()
        path = ros2_run_path(env, name)
        assert path == prefix / "lib" / PKG / name  # the workspace overlays the venv
        assert path.is_file() and os.access(path, os.X_OK), path
    # local_setup.sh (POSIX sh) gives the same lookup as setup.bash
    local = sourced_env(workspace["ws"] / "install" / "local_setup.sh", workspace["underlay"])
    for key in ("AMENT_PREFIX_PATH", "PYTHONPATH"):
        assert local[key].split(os.pathsep)[0] == env[key].split(os.pathsep)[0], key
    assert ros2_run_path(local, "predictor") == prefix / "lib" / PKG / "predictor"


def test_nodes_from_install_predict_and_stop_cleanly(workspace, tmp_path):
    """sea_simulator -> predictor, both started from install/: predictions arrive, SIGINT
    stops the predictor with exit 0, the simulator ends its trial with exit 0."""
    from geometry_msgs.msg import PoseWithCovarianceStamped
    from test_predictor_node import RosProbe, wait_until

    marker = tmp_path / "imports.txt"
    env = dict(workspace["env"], SMP_IMPORT_MARKER=str(marker), PYTHONUNBUFFERED="1")
    prefix = workspace["prefix"]
    probe = RosProbe("colcon_probe")
    try:
        poses = probe.collect(PoseWithCovarianceStamped, "/predicted_pitch")
        diags = probe.diagnostics("predictor")
        pred = Process("predictor", [ros2_run_path(env, "predictor"), "--ros-args",
                                     "--params-file", prefix / "share" / PKG / "config" /
                                     "predictor.yaml", "-p", "use_sim_time:=true"],
                       env, tmp_path)
        wait_until(lambda: diags, 40.0, "/diagnostics of the predictor run from install/")
        sim = Process("sea_simulator", [ros2_run_path(env, "sea_simulator"), "--ros-args",
                                        "-p", "time_scale:=10.0", "-p", "duration_s:=60.0",
                                        "-p", "publish_wave_height:=true",
                                        "-p", "wait_for_subscribers:=1"], env, tmp_path)
        assert sim.proc.wait(90) == 0, sim.output()
        wait_until(lambda: len(poses) > 100, 10.0, "predictions from the install/ chain")
        assert pred.proc.poll() is None, pred.output()
        assert pred.stop(signal.SIGINT) == 0, pred.output()
        sim.stop()
    finally:
        probe.close()
    assert "Traceback" not in pred.output() + sim.output()
    site = "site-packages" if workspace["layout"] == "isolated" else ""
    lines = marker.read_text().split("\n")
    pids = {int(x.split()[0]) for x in lines if x}
    assert {pred.proc.pid, sim.proc.pid} <= pids, lines
    for x in filter(None, lines):  # every node imported the package from the workspace
        path = Path(x.split(maxsplit=1)[1])
        assert workspace["ws"] in path.parents and site in str(path), x
    print(f"colcon {workspace['layout']}: {len(poses)} predictions from install/, "
          f"imports {sorted({x.split(maxsplit=1)[1] for x in lines if x})}")
