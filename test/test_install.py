"""The pip route leaves what `ros2 run` needs, found the way ros2run finds it."""

import os
import shutil
import sys
from pathlib import Path

import pytest
from conftest import executable

EXECUTABLES = ["sea_simulator", "wave_sensor", "predictor", "recorder", "player", "lso_display"]


@pytest.mark.parametrize("name", EXECUTABLES)
def test_ros2_run_finds_each_executable(ros_env, name):
    path = executable(name)  # ament_index prefix, then lib/<pkg>/<exe>, executable
    assert path.parent.name == "ship_motion_predictor"


def test_share_has_package_xml_and_config(ros_env):
    from ament_index_python.packages import get_package_share_directory

    share = Path(get_package_share_directory("ship_motion_predictor"))
    assert (share / "package.xml").is_file()
    for name in EXECUTABLES:
        assert (share / "config" / f"{name}.yaml").is_file()


def test_console_script_is_on_the_venv_path():
    exe = Path(sys.prefix) / "bin" / "ship-motion-predictor"
    assert exe.is_file() and os.access(exe, os.X_OK)
    assert shutil.which("ship-motion-predictor", path=str(exe.parent)) is not None
