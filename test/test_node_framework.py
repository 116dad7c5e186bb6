"""The node framework (nodes/common.py): one parameter spec checked by rclpy (type, range,
read_only, at start-up and when set) plus our choices and cross-checks; the player answering
parameter services while it plays; the recorder's parameters read-only."""

import math
import signal

import pytest

rclpy = pytest.importorskip("rclpy")

from rclpy.parameter import Parameter  # noqa: E402
from test_predictor_node import wait_until  # noqa: E402

from ship_motion_predictor.nodes.common import ConfigError, NodeBase, Param, declare  # noqa: E402

SPEC = [
    Param("gain", 2.0, "a gain", "m/s", (0.5, 10.0)),
    Param("count", 3, "a count", "", (1, 5)),
    Param("mode", "a", "a mode", choices=("a", "b")),
    Param("baud", 4800, "a baud", "", (1200, 9600), choices=(1200, 4800, 9600)),
    Param("lo", 1.0, "lower limit", "m", (0.0, 100.0)),
    Param("hi", 2.0, "upper limit", "m", (0.0, 100.0)),
    Param("frame", "base", "a frame", read_only=True),
    Param("names", [], "a string array, unset by default", read_only=True),
]


def _order(values, _changed):
    return None if values["lo"] < values["hi"] else "need lo < hi"


@pytest.fixture
def context(ros_env):
    ctx = rclpy.context.Context()
    rclpy.init(context=ctx)
    yield ctx
    rclpy.shutdown(context=ctx)


def make(context, overrides=(), changes=None):
    node = NodeBase("framework_test", context=context,
                    parameter_overrides=[Parameter(k, value=v) for k, v in overrides])
    values = declare(node, SPEC, _order, changes.append if changes is not None else None)
    return node, values


def set_one(node, name, value):
    [result] = node.set_parameters([Parameter(name, value=value)])
    return result.successful, result.reason


def test_descriptor_carries_unit_range_choices_and_read_only(context):
    node, values = make(context)
    assert values == {"gain": 2.0, "count": 3, "mode": "a", "baud": 4800, "lo": 1.0,
                      "hi": 2.0, "frame": "base", "names": []}
    d = node.describe_parameter("gain")
    assert "[m/s]" in d.description
    assert (d.floating_point_range[0].from_value, d.floating_point_range[0].to_value) == \
        (0.5, 10.0)
    assert node.describe_parameter("count").integer_range[0].to_value == 5
    assert "one of: a, b" in node.describe_parameter("mode").additional_constraints
    assert node.describe_parameter("frame").read_only
    node.destroy_node()


def test_set_parameters_rejected_with_a_one_line_reason(context):
    changes = []
    node, _ = make(context, changes=changes)
    rejected = {
        ("gain", 11.0): "out of range",       # rclpy: descriptor range
        ("gain", math.nan): "out of range",   # NaN is outside every range
        ("gain", math.inf): "out of range",
        ("gain", "fast"): "wrong parameter type",
        ("count", 0): "out of range",
        ("count", 2.0): "wrong parameter type",
        ("mode", "c"): "mode 'c' is not one of a, b",   # ours: choices
        ("baud", 2400): "baud 2400 is not one of 1200, 4800, 9600",
        ("lo", 3.0): "need lo < hi",                    # ours: the cross-check
        ("frame", "map"): "read-only",                  # rclpy: read_only
    }
    for (name, value), word in rejected.items():
        ok, reason = set_one(node, name, value)
        assert not ok, (name, value)
        assert word in reason.lower() and "\n" not in reason, (name, value, reason)
    assert changes == []
    assert node.get_parameter("gain").value == 2.0 and node.get_parameter("lo").value == 1.0
    # accepted changes reach on_change and the cross-check sees the new values
    assert set_one(node, "hi", 5.0) == (True, "")
    assert set_one(node, "lo", 3.0) == (True, "")
    assert set_one(node, "gain", 10.0)[0]      # the range is inclusive
    assert changes == [{"hi": 5.0}, {"lo": 3.0}, {"gain": 10.0}]
    node.destroy_node()


@pytest.mark.parametrize("overrides, words", [
    ([("gain", 20.0)], "parameter gain: Parameter gain out of range"),
    ([("gain", math.nan)], "parameter gain: Parameter gain out of range"),
    ([("count", "three")], "parameter count: Trying to set parameter 'count'"),
    ([("mode", "z")], "mode 'z' is not one of a, b"),
    ([("lo", 5.0)], "need lo < hi"),
])
def test_start_up_values_checked_once_with_one_line(context, overrides, words):
    with pytest.raises(ConfigError) as info:
        make(context, overrides)
    assert words in str(info.value) and "\n" not in str(info.value)
    assert info.value.code == 2


def test_string_array_and_float_needs_a_range(context):
    _, values = make(context, [("names", ["/a", "/b"])])
    assert values["names"] == ["/a", "/b"]
    with pytest.raises(TypeError, match="needs a range"):
        Param("x", 1.0, "a float without a range")


def test_request_stop_keeps_the_first_code(context):
    node = NodeBase("stop_test", context=context)
    node.request_stop(3)
    node.request_stop(0)
    assert node.stopping.is_set() and node.exit_code == 3
    node.destroy_node()


def test_player_answers_parameter_services_while_playing(start_node, probe, tmp_path):
    from rclpy.qos import qos_profile_sensor_data
    from sensor_msgs.msg import Imu

    from ship_motion_predictor.app.cli import main as cli

    bag = tmp_path / "trial.mcap"
    assert cli(["simulate", "--out", str(bag), "--duration-s", "20", "--rate-hz", "20"]) == 0
    imu = probe.collect(Imu, "/ship/imu", qos_profile_sensor_data)
    diags = probe.diagnostics("player")
    player = start_node("player", "--ros-args", "-p", f"bag_file:={bag}",
                        "-p", "topics:=[/ship/imu]", "-p", "wait_for_subscribers:=1")
    wait_until(lambda: len(imu) > 20, 20.0, "playback")
    t_start = imu[0][0]
    assert probe.get_parameter("player", "rate") == 1.0        # answered during playback
    assert probe.get_parameter("player", "bag_file") == str(bag)
    [(ok, reason)] = probe.set_parameters("player", bag_file="other.mcap")
    assert not ok and "read-only" in reason
    [(ok, reason)] = probe.set_parameters("player", rate=0.0)
    assert not ok and "out of range" in reason
    [(ok, reason)] = probe.set_parameters("player", rate=8.0)   # honoured live
    assert ok, reason
    assert probe.get_parameter("player", "rate") == 8.0
    assert player.proc.wait(20) == 0, player.output()
    # 20 s of bag: a few s at 1x, the rest at 8x
    assert imu[-1][0] - t_start < 10.0
    assert 390 <= len(imu) <= 400  # best effort: the whole bag, barring a rare loss
    wait_until(lambda: diags, 5.0, "player diagnostics")
    states = {d[2] for d in diags}
    assert "playing" in states, states
    assert int(diags[-1][3]["messages_published"]) > 20


def test_recorder_parameters_are_read_only(start_node, probe, tmp_path):
    rec = start_node("recorder", "--ros-args", "-p", f"output_dir:={tmp_path}")
    for name, value in (("chunk_duration_s", 2.0), ("topic_regex", "^/x"), ("fsync", False),
                        ("qos_depth", 10)):
        [(ok, reason)] = probe.set_parameters("recorder", **{name: value})
        assert not ok and "read-only" in reason, (name, reason)
    assert rec.stop(signal.SIGINT) == 0, rec.output()
    assert "finished" in rec.output()
