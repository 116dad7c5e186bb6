"""The LSO display: its frame logic (no browser), then the node in a real headless Chromium fed by
a fake predictor publishing the contract topics at 10 Hz.

Browser tests need Playwright for Python and Debian's chromium (``apt-get install chromium``;
``CHROMIUM`` overrides the path); without them they skip with the reason.
"""

import math
import os
import re
import shutil
import signal
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from ship_motion_predictor.deck.deck_points import JOINT_NAMES, RAMP
from ship_motion_predictor.deck.landing_window import LEVELS, LandingWindow
from ship_motion_predictor.display.state import DisplayConfig, DisplayState
from ship_motion_predictor.physics.rotations import pitch_from_quaternion

T0 = 1_767_225_600.0
DT = 0.1
HORIZONS = np.arange(0, 121) * DT
AMP = math.radians(1.0)
W = 2 * math.pi / 9.0
CHROMIUM = os.environ.get("CHROMIUM") or shutil.which("chromium") or "/usr/bin/chromium"
CHROMIUM_ARGS = ["--no-sandbox", "--disable-gpu", "--disable-background-networking",
                 "--disable-component-update", "--disable-sync", "--no-first-run"]


def pitch_at(t):
    return AMP * np.sin(W * (np.asarray(t) - T0))


def fake_trajectory(t):
    """Contract arrays at data instant t: positions and std per horizon for the six joints."""
    th = pitch_at(t + HORIZONS)
    sd_th = math.radians(0.05) + math.radians(0.02) * HORIZONS
    pos = np.zeros((HORIZONS.size, 6))
    sd = np.zeros_like(pos)
    pos[:, 0], sd[:, 0] = th, sd_th
    pos[:, 2], sd[:, 2] = -RAMP.x_m * th, -RAMP.x_m * sd_th
    return pos, sd


CALLS = {
    "green": LandingWindow("green", "within limits for 6.2 s", 0.0, 6.2, 6.2, 9.0, 2.0),
    "amber": LandingWindow("amber", "within limits for 2.1 s only", 8.0, 5.5, 2.1, 9.0, 2.0),
    "red": LandingWindow("red", "ramp_z +1.40 m beyond limit +1.25 m", 3.4, 6.0, 0.0, 9.0, 2.0),
}


# ----------------------------------------------------------- frames (no browser)
def test_pitch_from_quaternion_is_rep103():
    th = math.radians(2.5)
    assert pitch_from_quaternion(0.0, math.sin(th / 2), 0.0, math.cos(th / 2)) == pytest.approx(th)


def test_frame_histories_forecast_band_and_lagged_prediction():
    st = DisplayState(DisplayConfig(prediction_lag_s=6.0, band_k=2.0))
    for k in range(800):  # 80 s at 10 Hz
        t = T0 + k * DT
        st.on_pitch(t, float(pitch_at(t)), wall_s=100.0)
        pos, sd = fake_trajectory(t)
        st.on_trajectory(t, HORIZONS, JOINT_NAMES, pos, sd, wall_s=100.0)
    st.on_window(CALLS["amber"].values(), 1, "m", wall_s=100.0)
    f = st.snapshot(wall_s=100.2)
    now = T0 + 799 * DT
    assert f["now_s"] == pytest.approx(now)
    mx, my = (np.array(c, float) for c in f["pitch"]["measured"])
    assert mx.min() >= -60.0 - 1e-6 and mx.max() == pytest.approx(0.0)
    np.testing.assert_allclose(my, np.degrees(pitch_at(now + mx)), atol=1e-4)
    rx, ry = (np.array(c, float) for c in f["ramp"]["measured"])
    np.testing.assert_allclose(ry, -RAMP.x_m * pitch_at(now + rx), atol=1e-3)  # pitch part
    # the prediction made 6 s earlier, drawn at its target instant: here exact
    lx, ly = (np.array(c, float) for c in f["ramp"]["lagged"])
    assert lx.max() == pytest.approx(0.0) and lx.size > 500
    np.testing.assert_allclose(ly, -RAMP.x_m * pitch_at(now + lx), atol=1e-3)
    fx, fm, lo, hi = (np.array(c, float) for c in f["pitch"]["forecast"])
    assert fx[0] == 0.0 and fx[-1] == pytest.approx(9.0)  # the call's trust horizon (< 12 s)
    sd = math.degrees(math.radians(0.05)) + 0.02 * fx
    np.testing.assert_allclose(hi - fm, 2.0 * sd, atol=2e-4)
    np.testing.assert_allclose(fm - lo, 2.0 * sd, atol=2e-4)
    w = f["window"]
    assert (w["state"], w["level"], w["stale"]) == ("amber", 1, False)
    assert w["time_to_window_s"] == 8.0 and w["time_to_exceedance_s"] == pytest.approx(2.1)
    assert f["ages_s"] == {"trajectory": pytest.approx(0.2), "window": pytest.approx(0.2),
                           "imu": pytest.approx(0.2)}


def test_frame_fails_closed_when_inputs_are_stale_or_missing():
    st = DisplayState(DisplayConfig(stale_after_s=1.0))
    f = st.snapshot(wall_s=5.0)
    assert f["window"]["state"] == "red" and f["window"]["stale"]
    assert "never received" in f["window"]["reason"]
    pos, sd = fake_trajectory(T0)
    st.on_trajectory(T0, HORIZONS, JOINT_NAMES, pos, sd, wall_s=10.0)
    st.on_window(CALLS["green"].values(), LEVELS["green"], "ok", wall_s=10.0)
    assert st.snapshot(wall_s=10.5)["window"]["state"] == "green"
    late = st.snapshot(wall_s=11.3)["window"]
    assert late["state"] == "red" and late["stale"] and "stale (1.3 s)" in late["reason"]
    assert "window and trajectory" in late["reason"]
    st.on_window({"state": "purple"}, 0, "", wall_s=11.3)
    st.on_trajectory(T0 + 1, HORIZONS, JOINT_NAMES, pos, sd, wall_s=11.3)
    assert st.snapshot(wall_s=11.4)["window"]["state"] == "red"


def _fed(config=None, horizons=HORIZONS, t=T0):
    st = DisplayState(config or DisplayConfig())
    th = pitch_at(t + horizons)
    pos = np.zeros((horizons.size, 6))
    pos[:, 0], pos[:, 2] = th, -RAMP.x_m * th
    st.on_trajectory(t, horizons, JOINT_NAMES, pos, np.full(pos.shape, 1e-3), wall_s=1.0)
    return st


def _call(trust_s, stamp_s=T0, **extra):
    values = CALLS["green"].values()
    values.update(trust_horizon_s=str(trust_s), stamp_s=str(stamp_s), **extra)
    return values


@pytest.mark.parametrize("trust, stamp, end", [
    (9.0, T0, 9.0),           # cut at the trust horizon
    (4.0, T0 - 1.5, 2.5),     # measured from the call's instant, which is older
    (30.0, T0, 12.0),         # the forecast ends first
    ("inf", T0, 12.0),
    ("nan", T0, None),        # no trust horizon: nothing drawn
    (0.5, T0 - 2.0, None),    # the trust horizon is already past
], ids=["cut", "older-call", "forecast-ends-first", "inf", "nan", "past"])
def test_forecast_is_drawn_to_the_trust_horizon_never_beyond(trust, stamp, end):
    st = _fed()
    st.on_window(_call(trust, stamp), 0, "", wall_s=1.0)
    f = st.snapshot(wall_s=1.1)
    for part in ("pitch", "ramp"):
        x, v, lo, hi = (np.array(c, float) for c in f[part]["forecast"])
        assert x.size == v.size == lo.size == hi.size
        if end is None:
            assert x.size == 0 and f["forecast_end_s"] is None
            continue
        assert x[-1] == pytest.approx(end) and f["forecast_end_s"] == pytest.approx(end)
        assert x.size == round(end / DT) + 1 and np.all(np.isfinite(lo) & np.isfinite(hi))
    if isinstance(trust, float) and math.isfinite(trust):
        assert f["trust_end_s"] == pytest.approx(stamp + trust - T0)


def test_no_forecast_without_a_call_or_with_a_stale_one():
    st = _fed()
    f = st.snapshot(wall_s=1.1)
    assert f["pitch"]["forecast"][0] == [] and f["trust_end_s"] is None
    st.on_window(_call(9.0), 0, "", wall_s=1.0)
    assert len(st.snapshot(wall_s=1.5)["pitch"]["forecast"][0]) == 91
    late = st.snapshot(wall_s=2.5)  # the call is 1.5 s old (> stale_after_s 1 s)
    assert late["window"]["stale"] and late["ramp"]["forecast"][0] == []


def test_horizons_to_60_s_through_the_contract_message():
    from ship_motion_predictor.deck.deck_points import DeckTrajectory
    from ship_motion_predictor.nodes.deck_messages import trajectory_arrays, trajectory_message

    h = np.arange(601) * DT
    th = pitch_at(T0 + h)
    pos = np.zeros((h.size, 6))
    pos[:, 0], pos[:, 2] = th, -RAMP.x_m * th
    sd = np.full(pos.shape, math.radians(0.1))
    arrays = trajectory_arrays(trajectory_message(DeckTrajectory(h, JOINT_NAMES, pos, sd), T0))
    for forecast_s, n in ((60.0, 601), (DisplayConfig().forecast_s, 121)):
        st = DisplayState(DisplayConfig(forecast_s=forecast_s))
        st.on_trajectory(*arrays, wall_s=1.0)
        st.on_window(_call("inf"), 0, "", wall_s=1.0)
        f = st.snapshot(wall_s=1.0)
        x, v, lo, hi = (np.array(c, float) for c in f["pitch"]["forecast"])
        assert f["forecast_s"] == forecast_s and x.size == n
        assert x[-1] == pytest.approx(forecast_s, abs=1e-6)
        np.testing.assert_allclose(v, np.degrees(pitch_at(T0 + x)), atol=1e-4)
        np.testing.assert_allclose(hi - lo, 4 * 0.1, atol=2e-4)
        rx, rz = (np.array(c, float) for c in f["ramp"]["forecast"][:2])
        np.testing.assert_allclose(rz, -RAMP.x_m * pitch_at(T0 + rx), atol=1e-3)


@pytest.mark.parametrize("texts, shown", [
    ({"probability": "0.93", "probability_required": "0.9"}, (0.93, 0.9)),
    ({"probability": "0.5"}, (0.5, None)),
    ({"probability": "nan", "probability_required": "0.9"}, (None, 0.9)),
    ({}, (None, None)),
    ({"probability": "1.5", "probability_required": "x"}, (None, None)),  # not a probability
], ids=["with-required", "alone", "nan", "absent", "out-of-range"])
def test_probability_of_the_call(texts, shown):
    st = _fed()
    st.on_window(_call(9.0, **texts), 0, "", wall_s=1.0)
    w = st.snapshot(wall_s=1.2)["window"]
    assert (w["probability"], w["probability_required"]) == shown
    stale = st.snapshot(wall_s=3.0)["window"]
    assert stale["stale"] and stale["probability"] is None  # a stale call shows none


def _predictor_status(radar=None, name="predictor: prediction"):
    """(name, key value texts) of the predictor's /diagnostics status, as it formats them."""
    from types import SimpleNamespace

    from ship_motion_predictor.nodes.common import Diagnostics
    from ship_motion_predictor.nodes.predictor_messages import radar_values
    from ship_motion_predictor.radar_checks import ScanValidator

    values = {"validity": "valid", "method": "radar" if radar else "fir"}
    values.update(radar_values(radar, ScanValidator()))
    st = Diagnostics.status(SimpleNamespace(hardware_id="ship_motion_predictor"), name, 0,
                            "valid", values)
    return st.name, {kv.key: kv.value for kv in st.values}


def _radar(age_s=1.2, gain=0.97, active=True, coverage=0.874):
    from ship_motion_predictor.engine.radar_method import RadarStatus

    return RadarStatus(age_s=age_s, scans_used=12, coverage=coverage, gain=gain,
                       trust_horizon_s=20.0, active=active)


def test_radar_line_from_the_predictor_status():
    cfg = DisplayConfig()
    assert cfg.radar_stale_after_s == pytest.approx(7.5)
    st = _fed(cfg)
    assert st.snapshot(wall_s=1.0)["radar"]["present"] is False  # nothing received
    st.on_diagnostics([("lso_display: server", {"radar_age_s": "0.1"}), _predictor_status(
        _radar())], wall_s=10.0)
    r = st.snapshot(wall_s=10.3)["radar"]
    assert r["present"] and not r["stale"] and r["active"]
    assert r["age_s"] == pytest.approx(1.5) and r["coverage"] == pytest.approx(0.874)
    assert r["gain"] == pytest.approx(0.97) and r["scans_used"] == 12
    assert r["trust_horizon_s"] == pytest.approx(20.0)
    # the scan ages on the wall clock while the predictor says nothing: stale past 7.5 s
    assert st.snapshot(wall_s=16.2)["radar"]["stale"] is False
    old = st.snapshot(wall_s=16.4)["radar"]
    assert old["stale"] and old["age_s"] == pytest.approx(7.6) and old["active"] is False
    st.on_diagnostics([_predictor_status(_radar(age_s=8.0))], wall_s=20.0)
    assert st.snapshot(wall_s=20.0)["radar"]["stale"]
    st.on_diagnostics([_predictor_status(_radar(age_s=math.nan, gain=None, active=False))],
                      wall_s=21.0)
    r = st.snapshot(wall_s=21.0)["radar"]
    assert r["present"] and r["stale"] and r["age_s"] is None and r["gain"] is None
    st.on_diagnostics([("other: status", {})], wall_s=22.0)  # not the predictor: kept
    assert st.snapshot(wall_s=22.0)["radar"]["present"]
    st.on_diagnostics([_predictor_status(None)], wall_s=23.0)  # method fir: no radar
    assert st.snapshot(wall_s=23.0)["radar"] == {"present": False, "stale": False,
                                                 "stale_after_s": 7.5}
    st = _fed(DisplayConfig(radar_stale_after_s=2.0))
    st.on_diagnostics([_predictor_status(_radar(age_s=2.5), name="pred2: prediction")], 1.0)
    assert st.snapshot(wall_s=1.0)["radar"]["stale"]


def test_measured_heave_enters_the_ramp_motion():
    st = DisplayState(DisplayConfig())
    for k in range(100):
        t = T0 + k * DT
        st.on_pitch(t, 0.001, wall_s=1.0)
        st.on_heave(t, 0.5)
    f = st.snapshot(wall_s=1.0)
    np.testing.assert_allclose(f["ramp"]["measured"][1], 0.5 - RAMP.x_m * 0.001, atol=1e-4)
    assert f["ramp_source"].startswith("z - x theta")


# ----------------------------------------------------------- the node in a browser
class FakePredictor:
    """Publishes /deck_motion_trajectory, /landing_window, /ship/imu and the predictor's
    /diagnostics status at 10 Hz (``radar``: its RadarStatus or None; ``probability``: extra
    /landing_window key values)."""

    def __init__(self, probe):
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy, qos_profile_sensor_data
        from sensor_msgs.msg import Imu
        from trajectory_msgs.msg import JointTrajectory

        rel = QoSProfile(depth=10, reliability=ReliabilityPolicy.RELIABLE)
        n = probe.node
        self.pub_traj = n.create_publisher(JointTrajectory, "/deck_motion_trajectory", rel)
        self.pub_window = n.create_publisher(DiagnosticArray, "/landing_window", rel)
        self.pub_imu = n.create_publisher(Imu, "/ship/imu", qos_profile_sensor_data)
        self.pub_diag = n.create_publisher(DiagnosticArray, "/diagnostics", rel)
        self.state = "red"
        self.radar = None
        self.probability = {}
        self.publishing = True
        self.k = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()

    def _run(self):
        next_t = time.monotonic()
        while not self._stop.is_set():
            if self.publishing:
                self.publish(T0 + self.k * DT)
                self.k += 1
            next_t += DT
            self._stop.wait(max(0.0, next_t - time.monotonic()))

    def publish(self, t):
        from dataclasses import replace

        from conftest import stamp_header
        from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus, KeyValue
        from sensor_msgs.msg import Imu

        from ship_motion_predictor.deck.deck_points import DeckTrajectory
        from ship_motion_predictor.nodes.deck_messages import trajectory_message, window_message

        pos, sd = fake_trajectory(t)
        traj = DeckTrajectory(HORIZONS, JOINT_NAMES, pos, sd)
        self.pub_traj.publish(trajectory_message(traj, t))
        window = window_message(replace(CALLS[self.state], stamp_s=t), t)
        window.status[0].values.extend(KeyValue(key=k, value=v)
                                       for k, v in self.probability.items())
        self.pub_window.publish(window)
        diag = DiagnosticArray()
        diag.status = [DiagnosticStatus(name=name, values=[KeyValue(key=k, value=v)
                                                           for k, v in values.items()])
                       for name, values in [_predictor_status(self.radar)]]
        self.pub_diag.publish(diag)
        imu = stamp_header(Imu(), t, "base_link")
        th = float(pitch_at(t))
        imu.orientation.y, imu.orientation.w = math.sin(th / 2), math.cos(th / 2)
        self.pub_imu.publish(imu)

    def close(self):
        self._stop.set()
        self._thread.join(2.0)


def test_contract_messages_round_trip():
    from ship_motion_predictor.deck.deck_points import DeckTrajectory
    from ship_motion_predictor.nodes.deck_messages import (
        trajectory_arrays,
        trajectory_message,
        window_message,
        window_status,
    )

    pos, sd = fake_trajectory(T0)
    msg = trajectory_message(DeckTrajectory(HORIZONS, JOINT_NAMES, pos, sd), T0 + 0.1)
    assert msg.header.frame_id == "base_link" and list(msg.joint_names) == list(JOINT_NAMES)
    assert msg.points[60].time_from_start.sec == 6 and msg.points[61].time_from_start.nanosec \
        == 100_000_000
    stamp, h, names, p2, s2 = trajectory_arrays(msg)
    assert stamp == pytest.approx(T0 + 0.1, abs=1e-6) and names == list(JOINT_NAMES)
    np.testing.assert_allclose(h, HORIZONS, atol=1e-9)
    np.testing.assert_allclose(p2, pos)
    np.testing.assert_allclose(s2, sd)
    values, level, message = window_status(window_message(CALLS["amber"], 5.0))
    assert (level, message) == (1, CALLS["amber"].reason)
    assert values == CALLS["amber"].values() and list(values)[0] == "state"


def _browser_or_skip():
    sync_api = pytest.importorskip("playwright.sync_api",
                                   reason="Playwright for Python is not installed")
    if not (os.path.isfile(CHROMIUM) and os.access(CHROMIUM, os.X_OK)):
        pytest.skip(f"no Chromium at {CHROMIUM} (apt-get install chromium)")
    return sync_api


@pytest.fixture
def start_display(start_node, ros_env, tmp_path):
    """Start lso_display: the installed ros2-run executable, or, in a source checkout not
    installed into this prefix, the node module with this Python; stopped at teardown."""
    from conftest import NodeProcess, executable

    own = []

    def _start(*args):
        try:
            executable("lso_display")
        except (AssertionError, LookupError):  # not in this prefix / package not installed
            node = NodeProcess.__new__(NodeProcess)
            node.name = "lso_display"
            node.log_path = tmp_path / f"lso_display-{time.monotonic_ns()}.log"
            node._log = open(node.log_path, "w")
            node.proc = subprocess.Popen(
                [sys.executable, "-m", "ship_motion_predictor.nodes.lso_display", *args],
                env=ros_env, stdout=node._log, stderr=subprocess.STDOUT, start_new_session=True)
            own.append(node)
            return node
        return start_node("lso_display", *args)

    yield _start
    for node in own:
        node.stop(signal.SIGKILL if node.proc.poll() is None else signal.SIGINT, timeout=5)


def _display_url(display):
    from test_predictor_node import wait_until

    url = []
    wait_until(lambda: url.extend(re.findall(r"LSO display: (http://\S+)", display.output()))
               or url or display.proc.poll() is not None, 30.0, "the display URL")
    assert url, f"lso_display did not start:\n{display.output()}"
    return url[0]


@pytest.mark.ros
def test_node_serves_page_vendored_files_and_frames(start_display):
    """Without a browser: the page, uPlot with its licence, a frame; a taken port gives exit
    code 2 with one line; SIGTERM exit code 0."""
    import json
    import urllib.request

    display = start_display("--ros-args", "-p", "port:=0", "-p", "forecast_s:=60.0")
    url = _display_url(display)
    page = urllib.request.urlopen(url, timeout=5).read().decode()
    assert "uPlot.iife.min.js" in page and 'id="stoplight"' in page
    js = urllib.request.urlopen(url + "static/vendor/uPlot.iife.min.js", timeout=5).read()
    assert js.startswith(b"/*! https://github.com/leeoniya/uPlot") and len(js) > 40000
    lic = urllib.request.urlopen(url + "static/vendor/uPlot.LICENSE", timeout=5).read()
    assert b"MIT License" in lic
    frame = json.loads(urllib.request.urlopen(url + "snapshot.json", timeout=5).read())
    assert frame["window"]["state"] == "red" and frame["window"]["stale"]  # nothing received
    assert frame["forecast_s"] == 60.0 and frame["radar"]["present"] is False
    port = url.rstrip("/").rsplit(":", 1)[1]
    second = start_display("--ros-args", "-p", f"port:={port}")
    assert second.proc.wait(30) == 2
    errors = [x for x in second.output().splitlines() if "[ERROR]" in x]
    assert len(errors) == 1 and f"cannot serve on 127.0.0.1:{port}" in errors[0]
    assert display.stop(signal.SIGTERM) == 0


@pytest.mark.ros
def test_node_reads_the_radar_line_of_a_real_predictor(start_display, start_node):
    """The predictor with method radar and no scans yet: its own /diagnostics status reaches
    the frame as a radar line without a scan (stale), so name and keys match the predictor's."""
    import json
    import urllib.request

    from test_predictor_node import wait_until

    predictor = start_node("predictor", "--ros-args", "-p", "method:=radar")
    url = _display_url(start_display("--ros-args", "-p", "port:=0"))
    frames = []

    def radar_seen():
        frames.append(json.loads(urllib.request.urlopen(url + "snapshot.json", timeout=5)
                                 .read())["radar"])
        return frames[-1]["present"] or predictor.proc.poll() is not None

    wait_until(radar_seen, 30.0, "the predictor's radar line in the display")
    r = frames[-1]
    assert r["present"], predictor.output()
    assert r["stale"] and r["age_s"] is None and r["scans_used"] == 0 and not r["active"]
    assert r["stale_after_s"] == pytest.approx(7.5)


@pytest.mark.ros
def test_page_follows_the_landing_window_and_fails_closed(start_display):
    sync_api = _browser_or_skip()
    from test_predictor_node import RosProbe

    probe = RosProbe("fake_predictor")
    fake = FakePredictor(probe)
    display = start_display("--ros-args", "-p", "port:=0")
    try:
        url = _display_url(display)
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.goto(url)
            page.wait_for_function("window.lsoStats && window.lsoStats.messages > 10",
                                   timeout=20000)
            page.wait_for_function(  # the lagged prediction needs 6 s of history
                "window.lsoCharts.ramp.data[2].filter(v => v != null).length > 5", timeout=20000)
            _check_charts_drawn(page)
            for state in ("green", "red", "amber"):
                fake.state = state
                t0 = time.monotonic()
                page.wait_for_function(f"document.getElementById('stoplight').dataset.state"
                                       f" === '{state}'", timeout=1000)
                assert time.monotonic() - t0 < 1.0
            assert "CLOSING IN" in page.inner_text("#countdown-label")
            n0, t0 = page.evaluate("window.lsoStats.messages"), time.monotonic()
            time.sleep(2.0)
            rate = (page.evaluate("window.lsoStats.messages") - n0) / (time.monotonic() - t0)
            assert rate >= 5.0, f"{rate:.1f} updates/s"
            if os.environ.get("LSO_DISPLAY_SCREENSHOT"):
                page.screenshot(path=os.environ["LSO_DISPLAY_SCREENSHOT"])
            fake.publishing = False  # the predictor stops
            t0 = time.monotonic()
            page.wait_for_function("(() => { const s = document.getElementById('stoplight');"
                                   " return s.dataset.state === 'red' && s.dataset.stale === "
                                   "'true'; })()", timeout=2000)
            assert time.monotonic() - t0 < 2.0
            assert "stale" in page.inner_text("#reason").lower()
            assert page.inner_text("#state-word") == "NO-GO"
            fake.publishing = True
            page.wait_for_function("document.getElementById('stoplight').dataset.stale"
                                   " === 'false'", timeout=3000)
            assert display.stop() == 0  # the display server goes away: the page says so
            page.wait_for_function("document.getElementById('link').textContent ==="
                                   " 'LINK LOST'", timeout=2000)
            assert page.evaluate("document.getElementById('stoplight').dataset.state") == "red"
            browser.close()
    finally:
        fake.close()
        probe.close()


def _check_charts_drawn(page):
    for key in ("pitch", "ramp"):
        lit = page.evaluate(f"""(() => {{
            const u = window.lsoCharts.{key}, c = u.ctx.canvas;
            const d = u.ctx.getImageData(0, 0, c.width, c.height).data;
            let n = 0; for (let i = 3; i < d.length; i += 4) if (d[i] > 0) n++;
            return n; }})()""")
        assert lit > 2000, f"{key} chart canvas nearly blank ({lit} pixels)"
        counts = page.evaluate(f"window.lsoCharts.{key}.data.slice(1).map("
                               f"s => s.filter(v => v != null).length)")
        measured, lagged, forecast, lo, hi = counts
        # cut at the trust horizon 9 s of the call (the call may be 0.1 s older)
        assert measured > 50 and forecast == lo == hi and 89 <= forecast <= 91, counts
        assert lagged > 5, counts


def _cyan_pixels(page, key):
    """Forecast-coloured pixels of a chart (below the line labels) between now and the TRUST
    line, and right of it: the line and band are cut at the trust horizon."""
    return page.evaluate(f"""(() => {{
        const u = window.lsoCharts.{key}, f = window.lsoFrame(), c = u.ctx.canvas;
        const d = devicePixelRatio, img = u.ctx.getImageData(0, 0, c.width, c.height).data;
        const now = Math.round(u.valToPos(0, "x", true));
        const trust = Math.round(u.valToPos(f.trust_end_s, "x", true));
        const right = Math.round(u.bbox.left + u.bbox.width);
        const top = Math.round(u.bbox.top + 20 * d);
        const bottom = Math.round(u.bbox.top + u.bbox.height);
        const cyan = (x, y) => {{ const i = 4 * (y * c.width + x);
            return img[i + 3] > 0 && img[i] < 130 && img[i + 1] > 150 && img[i + 2] > 200; }};
        let before = 0, after = 0;
        for (let y = top; y < bottom; y++) {{
            for (let x = now + 4 * d; x < trust - 3 * d; x++) before += cyan(x, y);
            for (let x = trust + 4 * d; x < right; x++) after += cyan(x, y);
        }}
        return [before, after, f.trust_end_s, f.forecast_end_s]; }})()""")


@pytest.mark.ros
def test_page_cuts_the_forecast_and_shows_probability_and_radar(start_display):
    sync_api = _browser_or_skip()
    from test_predictor_node import RosProbe

    probe = RosProbe("fake_predictor")
    fake = FakePredictor(probe)
    fake.state = "green"
    fake.probability = {"probability": "0.93", "probability_required": "0.9"}
    fake.radar = _radar(age_s=1.0)
    display = start_display("--ros-args", "-p", "port:=0")
    try:
        url = _display_url(display)
        with sync_api.sync_playwright() as pw:
            browser = pw.chromium.launch(executable_path=CHROMIUM, args=CHROMIUM_ARGS)
            page = browser.new_page(viewport={"width": 1600, "height": 900})
            page.goto(url)
            page.wait_for_function("window.lsoStats && window.lsoStats.messages > 10",
                                   timeout=20000)
            for key in ("pitch", "ramp"):
                before, after, trust, end = _cyan_pixels(page, key)
                assert 8.85 <= trust <= 9.0 + 1e-6 and trust - 0.15 <= end <= trust + 1e-6
                assert before > 500 and after == 0, (key, before, after)
                xs = page.evaluate(f"window.lsoCharts.{key}.data[0].filter((x, i) =>"
                                   f" window.lsoCharts.{key}.data[3][i] != null)")
                assert max(xs) <= trust + 1e-6
            assert page.inner_text("#p-value") == "P 0.93"
            assert page.inner_text("#p-required") == "need 0.90"
            assert page.is_visible("#probability")
            assert "87 %" in page.inner_text("#radar-text")
            assert "gain 0.97" in page.inner_text("#radar-text")
            assert page.inner_text("#radar-text").endswith(" active")  # the look-ahead
            assert page.get_attribute("#radar", "class") == "input fresh"
            age = float(page.inner_text("#radar-age").removesuffix(" s"))
            assert 1.0 <= age <= 1.3  # the reported 1.0 s plus the time since it arrived
            fake.radar = _radar(age_s=9.0)  # 3.6 rotations old: stale, red
            page.wait_for_function("document.getElementById('radar').className"
                                   " === 'input stale'", timeout=2000)
            assert "probe only" in page.inner_text("#radar-text")
            fake.radar = None  # method fir: no radar
            page.wait_for_function("document.getElementById('radar-text').textContent"
                                   " === 'no radar'", timeout=2000)
            fake.probability = {"probability": "nan"}  # no window announced: no probability
            page.wait_for_function("document.getElementById('probability').hidden", timeout=2000)
            fake.probability = {"probability": "0.41", "probability_required": "0.9"}
            page.wait_for_function("!document.getElementById('probability').hidden",
                                   timeout=2000)
            assert page.inner_text("#p-value") == "P 0.41"
            assert "below" in page.get_attribute("#probability", "class")
            browser.close()
    finally:
        fake.close()
        probe.close()
