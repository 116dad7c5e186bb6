"""The automatic markers of the suite (conftest's ``pytest_collection_modifyitems``)."""

import json

import markers
import pytest
from conftest import REPO


def test_profile_file_is_valid():
    profile = json.loads(markers.PROFILE.read_text())
    assert profile, "test/profile.json is empty"
    for nodeid, entry in profile.items():
        assert "::" in nodeid, nodeid
        assert set(entry) == {"duration_s", "cpu_s", "process"}, nodeid
        assert entry["duration_s"] >= 0.0 and entry["cpu_s"] >= 0.0


def test_static_rules():
    src_proc = "def test_x():\n    subprocess.run(['true'])\n"
    src_ros = "def test_y(start_node):\n    pass\n"
    src_root = "def test_v():\n    if os.gete" + "uid() != 0: pass\n"  # (not this test)
    assert markers.static_marks(src_proc, fixtures=()) == {"process"}
    assert markers.static_marks(src_ros, fixtures=("start_node",)) == {"ros", "process"}
    assert markers.static_marks("def test_z():\n    import rclpy\n", ()) == {"ros"}
    assert markers.static_marks(src_root, ()) == {"root"}
    assert markers.static_marks("@needs_" + "netns\ndef test_u():\n    pass\n", ()) == {"root"}
    assert markers.static_marks("def test_w():\n    assert 1 + 1 == 2\n", ()) == set()


def test_marks_from_profile():
    profile = {"test_a.py::test_long": {"duration_s": 31.0, "cpu_s": 30.2, "process": False},
               "test_a.py::test_wait": {"duration_s": 75.0, "cpu_s": 1.0, "process": False},
               "test_a.py::test_loaded": {"duration_s": 40.0, "cpu_s": 4.0, "process": False},
               "test_a.py::test_spawns": {"duration_s": 0.5, "cpu_s": 0.4, "process": True},
               "test_a.py::test_quick": {"duration_s": 0.1, "cpu_s": 0.1, "process": False}}
    assert markers.profile_marks("test_a.py::test_long", profile) == {"slow"}
    assert markers.profile_marks("test_a.py::test_wait", profile) == {"slow"}
    assert markers.profile_marks("test_a.py::test_loaded", profile) == set()
    assert markers.profile_marks("test_a.py::test_spawns", profile) == {"process"}
    assert markers.profile_marks("test_a.py::test_quick", profile) == set()
    # a parametrized case is judged by its own entry, else by its function's worst case
    assert markers.profile_marks("test_a.py::test_long[3]", profile) == {"slow"}


@pytest.mark.parametrize("marker", ["ros", "process", "root", "slow"])
def test_markers_are_declared(marker):
    text = (REPO / "pyproject.toml").read_text()
    assert f'"{marker}:' in text, f"marker {marker} not declared in pyproject.toml"
