"""The graph across hosts: three network namespaces on one bridged segment stand for the bow
sensor computer, the predictor computer and a display.

Each node runs in its host's namespace (``ip netns exec <ns> <prefix>/lib/ship_motion_predictor/
<exe>``, as ``ros2 run`` would start it there); the hosts reach each other only over their veth
links (10.213.7.0/24 inside the namespaces this test creates; nothing else is touched).
Discovery is configured as a deployment would: ``ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET`` (DDS
multicast on the segment) or ``LOCALHOST`` plus ``ROS_STATIC_PEERS`` = the other hosts'
addresses (unicast only, multicast switched off on the links).  The display host records
with the ``recorder`` node; the recording is checked against the offline engine
(``stream_predictions``) to 1e-9, as ``test_chain`` does on one host.

The lossy sensor link: sea_simulator's ranges leave the sensor host's stand-in echo sounder
(``nmea_range_source.py``) as NMEA DBT datagrams through ``lossy_udp_relay.py`` (5 % dropped,
each delayed U(0, 50 ms) of ship time, seeded) into ``wave_sensor``'s UDP input, on the sensor
host.  Predictions keep coming on the grid, the gaps are bridged and counted, the std stays
honest.  Trial time runs 10x (the chain) and 5x (the lossy link) faster than the wall clock.

Needs root and ``ip netns`` (CI runs as root); skipped otherwise, with the reason.
"""

import json
import math
import signal
import sys
import time
from pathlib import Path

import numpy as np
import pytest
from conftest import executable
from ops_tools import Lan, Process, netns_available

HERE = Path(__file__).resolve().parent
H = 6.0  # prediction horizon of these tests, s
DT = 0.1
SCALE = 10.0  # trial seconds per wall second
SIM_TIME = ["-p", "use_sim_time:=true"]
HOSTS = ["sensor", "predictor", "display"]
# a faster-settling heave filter than the default (corner 0.01 Hz, 215 s warm-up), as in
# test_chain: the first /wave_height after 100 s of trial time.  IMU gaps up to 3 s are
# bridged (default 1 s): 1 s of trial time is 200 ms of wall time at 5x, and a process of
# this loaded 2-core machine can be starved that long (the best-effort IMU samples are lost
# and the heave filter would restart its warm-up)
FAST_DRIVER = ["-p", "highpass_corner_hz:=0.02", "-p", "warmup_s:=100.0",
               "-p", "max_imu_gap_s:=3.0"]
# predictor input queue: a starved process (best-effort /wave_height) must not lose samples
PREDICTOR = ["-p", f"horizon_s:={H}", "-p", "input_queue_depth:=1000"]
# the lossy link runs slower: a stall of 100 ms on this (loaded, 2-core) machine is 1 s of trial
# time at 10x, a gap of max_gap_s that would refill the predictor -- an artifact of running the
# sea faster than real time, not of the link
LOSSY_SCALE = 5.0
LINK_DELAY_S = 0.05  # the link's delays are U(0, 50 ms) of ship time
RECORDED = ["/wave_height", "/predicted_pitch", "/ship/imu", "/diagnostics",
            "/sim/wave_height_true"]

_WHY_NOT = netns_available()
needs_netns = pytest.mark.skipif(bool(_WHY_NOT), reason=f"multihost test: {_WHY_NOT}")


class Graph:
    """Node processes on the hosts of a :class:`Lan`, with the discovery settings per host."""

    def __init__(self, lan: Lan, base_env: dict, discovery: str, log_dir: Path):
        self.lan, self.base, self.discovery, self.log_dir = lan, base_env, discovery, log_dir
        self.procs: list[Process] = []

    def env(self, host: str) -> dict:
        env = dict(self.base)
        env.pop("ROS_STATIC_PEERS", None)
        if self.discovery == "subnet":
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "SUBNET"
        else:  # unicast to the listed hosts, automatic discovery on this host only
            env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = "LOCALHOST"
            env["ROS_STATIC_PEERS"] = ";".join(a for h, a in self.lan.addr.items() if h != host)
        return env

    def node(self, host: str, name: str, *args) -> Process:
        argv = self.lan.exec_prefix(host) + [executable(name), "--ros-args", *args]
        return self._start(f"{host}-{name}", argv, host)

    def script(self, host: str, script: str, *args) -> Process:
        argv = self.lan.exec_prefix(host) + [sys.executable, "-u", HERE / script, *args]
        return self._start(f"{host}-{Path(script).stem}", argv, host)

    def _start(self, name, argv, host) -> Process:
        p = Process(name, argv, self.env(host), self.log_dir)
        self.procs.append(p)
        return p

    def close(self):
        for p in self.procs:
            if p.proc.poll() is None:
                p.stop(signal.SIGKILL, timeout=5)


@pytest.fixture
def graph_on(ros_env, tmp_path):
    made = []

    def _make(discovery: str) -> Graph:
        lan = Lan(HOSTS, multicast=(discovery == "subnet"))
        g = Graph(lan, ros_env, discovery, tmp_path)
        made.append(g)
        return g

    yield _make
    for g in made:
        g.close()
        g.lan.close()


def wait_for_line(proc: Process, text: str, timeout: float = 30.0):
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        if text in proc.output():
            return
        assert proc.proc.poll() is None, proc.output()
        time.sleep(0.05)
    raise AssertionError(f"{proc.name}: no {text!r} within {timeout} s:\n{proc.output()}")


def recorder_args(bag: Path) -> list[str]:
    topics = ", ".join(f"'{t}'" for t in RECORDED)
    return [*SIM_TIME, "-p", f"output_file:={bag}", "-p", f"topics:=[{topics}]"]


def sim_args(duration_s: float, scale: float, subscribers: int = 1) -> list[str]:
    """The trial waits for ``subscribers`` on its first topic (/wave_height with
    publish_wave_height, else /wave_sensor/range)."""
    return ["-p", f"time_scale:={scale}", "-p", f"duration_s:={duration_s}",
            "-p", "publish_clock:=true", "-p", f"wait_for_subscribers:={subscribers}",
            "-p", "wait_timeout_s:=40.0", "-p", "linger_s:=2.0"]


def stop_all(*procs: Process):
    for p in procs:
        assert p.proc.poll() is None, f"{p.name} exited early ({p.proc.returncode}):\n{p.output()}"
    for p in procs:  # one SIGINT each, as Ctrl-C on each host
        p.proc.send_signal(signal.SIGINT)
    for p in procs:
        try:
            p.proc.wait(20)
        except Exception:
            pass
        assert p.stop(signal.SIGKILL) == 0, f"{p.name}:\n{p.output()}"


# ----------------------------------------------------------------------- the display's bag
def stamp_s(stamp) -> float:
    return stamp.sec + stamp.nanosec * 1e-9


def read_display_bag(path: Path) -> dict:
    """The recording, decoded with mcap-ros2-support (no package code): per topic a list of
    (log time s, message)."""
    from mcap.reader import make_reader
    from mcap_ros2.decoder import DecoderFactory

    out = {t: [] for t in RECORDED}
    with open(path, "rb") as fh:
        reader = make_reader(fh, decoder_factories=[DecoderFactory()])
        for _, channel, message, msg in reader.iter_decoded_messages(topics=RECORDED):
            out[channel.topic].append((message.log_time * 1e-9, msg))
    return out


def quaternion_pitch(q) -> float:
    return math.asin(max(-1.0, min(1.0, 2.0 * (q.w * q.y - q.z * q.x))))


def series(bag: dict) -> dict:
    """Numpy series of the recording: waves (stamp, z), imu pitch (stamp, pitch), predictions
    (stamp t + T, pitch, std, log time), the last diagnostics per node."""
    w = np.array([(stamp_s(m.header.stamp), m.point.z) for _, m in bag["/wave_height"]])
    p = np.array([(stamp_s(m.header.stamp), quaternion_pitch(m.orientation))
                  for _, m in bag["/ship/imu"]])
    pred = np.array([(stamp_s(m.header.stamp), quaternion_pitch(m.pose.pose.orientation),
                      math.sqrt(m.pose.covariance[28]), t) for t, m in bag["/predicted_pitch"]])
    truth = np.array([(stamp_s(m.header.stamp), m.point.z)
                      for _, m in bag["/sim/wave_height_true"]])
    diags = {}
    for _, m in bag["/diagnostics"]:
        for st in m.status:
            diags.setdefault(st.name.split(":")[0], []).append(
                {kv.key: kv.value for kv in st.values})
    return {"waves": w, "pitch": p, "pred": pred, "truth": truth, "diags": diags}


def offline_predictions(waves, pitch, method=None):
    """The offline engine on the samples the display received: {t + T: (pitch, std)}."""
    from ship_motion_predictor.app.evaluation import stream_predictions
    from ship_motion_predictor.engine.config import DEFAULT_METHOD, StreamingConfig
    from ship_motion_predictor.engine.input_gate import snap_to_grid
    from ship_motion_predictor.nodes.predictor_params import DEFAULT_MIN_HISTORY_S  # noqa: E402
    from ship_motion_predictor.physics.kernel import heave_kernel, pitch_kernel
    from ship_motion_predictor.physics.transfer_function import forrestal
    from ship_motion_predictor.sim.simulator import TrialConfig

    tf = forrestal()
    kernel = pitch_kernel(tf, TrialConfig().speed_m_s, 0.0, tf.default_probe_x_m())
    t = np.array([snap_to_grid(x, DT) for x in waves[:, 0]])  # as the node does
    stamps, traj, stds, valid, engine = stream_predictions(
        t, waves[:, 1], kernel, StreamingConfig(method=method or DEFAULT_METHOD, horizon_s=H,
                                                  min_history_s=DEFAULT_MIN_HISTORY_S),
        pitch[:, 0], pitch[:, 1],
        heave_kernel(tf, TrialConfig().speed_m_s, 0.0, tf.default_probe_x_m()))
    h = int(round(H / DT))
    return {round(s + H, 4): (traj[i, h], stds[i, h]) for i, s in enumerate(stamps)
            if valid[i]}, dict(engine.counters)


def check_same_numbers(s: dict, with_std: bool, skip: int = 0,
                       method: str | None = None) -> tuple[dict, float]:
    """Every recorded prediction is the offline engine's on the recorded samples, from the
    ``skip``-th on (1e-9).  Returns the engine's counters and the share of grid instants,
    first to last, that have a prediction."""
    expected, counters = offline_predictions(s["waves"][skip:], s["pitch"], method)
    got = {round(t, 4): (v, sd) for t, v, sd, _ in s["pred"]}
    assert len(got) > 100 and set(got) == set(expected), (len(got), len(expected))
    worst = max(abs(v - expected[k][0]) for k, (v, _) in got.items())
    assert worst <= 1e-9, worst
    if with_std:
        for k, (_, sd) in got.items():
            assert sd == pytest.approx(expected[k][1], rel=1e-9)
    keys = np.array(sorted(got))
    assert np.all(np.diff(keys) > DT - 1e-5)  # one per grid instant
    return counters, len(keys) / (round((keys[-1] - keys[0]) / DT) + 1)


def coverage(s: dict, t_from: float = -math.inf) -> dict:
    """|predicted - measured pitch| <= k std over predictions for t >= t_from."""
    t, v, sd, _ = s["pred"].T
    ok = (t >= t_from) & (t <= s["pitch"][-1, 0])
    truth = np.interp(t[ok], s["pitch"][:, 0], s["pitch"][:, 1])
    err = v[ok] - truth
    return {"n": int(ok.sum()), "in_1sigma": float(np.mean(np.abs(err) <= sd[ok])),
            "in_2sigma": float(np.mean(np.abs(err) <= 2 * sd[ok])),
            "relative_rms_error": float(np.sqrt(np.mean(err ** 2) / np.mean(truth ** 2)))}


def wave_error(s: dict) -> float:
    """rms(/wave_height - truth at its stamp) / rms(truth): the heave compensation and link
    error of the wave record."""
    w, tr = s["waves"], s["truth"]
    ref = np.interp(w[:, 0], tr[:, 0], tr[:, 1])
    return float(np.sqrt(np.mean((w[:, 1] - ref) ** 2)) / np.std(tr[:, 1]))


# ----------------------------------------------------------------------------------- tests
@needs_netns
def test_chain_across_three_hosts_subnet_discovery(graph_on, tmp_path):
    """sea_simulator (publishing /wave_height, as a driver would) | predictor | recorder on
    three hosts, DDS multicast discovery (SUBNET): the display gets the whole trial and every
    prediction, equal to the offline engine on the trial's own record -- the numbers of one
    host (test_chain runs the same chain on localhost)."""
    from ship_motion_predictor.sim.simulator import DEFAULT_START_STAMP_NS, TrialConfig, simulate

    g = graph_on("subnet")
    bag = tmp_path / "display.mcap"
    duration = 130.0
    rx0 = {h: g.lan.rx_bytes(h) for h in HOSTS}
    rec = g.node("display", "recorder", *recorder_args(bag))
    pred = g.node("predictor", "predictor", *SIM_TIME, *PREDICTOR)
    t0 = time.monotonic()
    # the trial starts once the predictor and the recorder listen to /wave_height
    sim = g.node("sensor", "sea_simulator", *sim_args(duration, SCALE, subscribers=2),
                 "-p", "publish_wave_height:=true")
    assert sim.proc.wait(duration / SCALE + 90) == 0, sim.output()
    time.sleep(1.5)
    stop_all(pred, rec)
    wall = time.monotonic() - t0
    rx = {h: g.lan.rx_bytes(h) - rx0[h] for h in HOSTS}
    s = series(read_display_bag(bag))
    n_pred = len(s["pred"])
    print(f"multihost SUBNET: {wall:.0f} s wall, {len(s['waves'])} /wave_height, {n_pred} "
          f"predictions at the display, link rx bytes {rx}")
    # over the links: the display's traffic holds at least the predictions' payload
    assert rx["display"] > 300 * n_pred and rx["predictor"] > 100 * len(s["waves"])
    # the display has the whole trial, the predictor used exactly those samples
    trial = simulate(TrialConfig(duration_s=duration))
    assert len(s["waves"]) == trial.t_s.size
    assert s["waves"][:, 0] - DEFAULT_START_STAMP_NS * 1e-9 == pytest.approx(trial.t_s, abs=1e-6)
    assert s["waves"][:, 1] == pytest.approx(trial["eta_probe"], abs=1e-12)
    last = s["diags"]["predictor"][-1]
    assert last["validity"] == "valid", last
    # best effort into the predictor: the sea starts once the simulator has matched both
    # readers, and the predictor's side of the match can take a moment longer over a
    # network -- the first few samples may miss it, none after
    skip = len(s["waves"]) - int(last["received"])
    assert 0 <= skip <= 20, last
    # every prediction = the offline engine's on the samples from there, values and std;
    # one per grid instant
    _, on_grid = check_same_numbers(s, with_std=True, skip=skip)
    assert on_grid == 1.0
    assert n_pred >= round(duration / DT) - skip - round(36.0 / DT)  # tau_e, then every step
    print(f"multihost SUBNET: the predictor missed the first {skip} samples")


@needs_netns
def test_lossy_sensor_link_static_peers(graph_on, tmp_path):
    """Unicast discovery (ROS_STATIC_PEERS, multicast off) and NMEA over a link that drops 5 %
    and delays 0-50 ms: predictions keep coming on the grid, gaps bridged and counted, std
    honest."""
    g = graph_on("static_peers")
    bag = tmp_path / "display.mcap"
    scale, duration = LOSSY_SCALE, 400.0
    delay = LINK_DELAY_S / scale  # the link's jitter in ship (trial) time
    udp_port, relay_port = 10110, 10111  # inside the sensor host's own namespace
    rec = g.node("display", "recorder", *recorder_args(bag))
    # the hybrid: adaptive learns from /ship/imu, which reaches the node in another order than
    # the waves the link delays, so its numbers equal the offline engine's only when the
    # samples arrive in stamp order (docs/how_it_works.md); the link is what is tested here
    pred = g.node("predictor", "predictor", *SIM_TIME, *PREDICTOR, "-p", "method:=hybrid")
    drv = g.node("sensor", "wave_sensor", *SIM_TIME, *FAST_DRIVER, "-p", "input_mode:=udp",
                 "-p", "udp_host:=127.0.0.1", "-p", f"udp_port:={udp_port}",
                 "-p", "line_format:=nmea")
    relay = g.script("sensor", "lossy_udp_relay.py", "--listen", f"127.0.0.1:{relay_port}",
                     "--target", f"127.0.0.1:{udp_port}", "--drop", "0.05",
                     "--max-delay-s", f"{delay}", "--seed", "7")
    src = g.script("sensor", "nmea_range_source.py", "--target", f"127.0.0.1:{relay_port}")
    wait_for_line(relay, "ready")
    wait_for_line(src, "ready")
    t0 = time.monotonic()
    sim = g.node("sensor", "sea_simulator", *sim_args(duration, scale))
    assert sim.proc.wait(duration / scale + 90) == 0, sim.output()
    time.sleep(1.5)
    stop_all(src, relay, pred, drv, rec)
    wall = time.monotonic() - t0
    udp = g.lan.udp_counters("sensor")
    link = json.loads(relay.output().strip().splitlines()[-1])
    sent = json.loads(src.output().strip().splitlines()[-1])["sent"]
    s = series(read_display_bag(bag))
    ws = s["diags"]["wave_sensor"][-1]
    pd = s["diags"]["predictor"][-1]
    counters, on_grid = check_same_numbers(s, with_std=False, method="hybrid")
    t_first = s["pred"][0, 0]
    whole = coverage(s)
    settled = coverage(s, t_first + 60.0)  # after the online model-error term has 300 scores
    gaps = {k: int(pd[k]) for k in ("gaps_bridged", "samples_bridged", "long_gaps",
                                    "repeated", "backwards", "received", "accepted")}
    w = np.diff(s["waves"][:, 0])
    print(f"lossy link at {scale:g}x, relay delay U(0, {1e3 * delay:g} ms) wall: /wave_height "
          f"stamp intervals: repeated {(w == 0).sum()}, > 0.25 s {(w > 0.25).sum()}, max "
          f"{w.max():.2f} s")
    print(f"lossy link: {wall:.0f} s wall; relay {link}; source sent {sent}; sensor host UDP "
          f"RcvbufErrors {udp['RcvbufErrors']}; wave_sensor "
          f"lines_ok {ws['lines_ok']} published {ws['published']}; predictor {gaps}; share of "
          f"grid instants predicted {on_grid:.3f}; "
          f"wave rms error {wave_error(s):.3f}; {len(s['pred'])} predictions; coverage "
          f"whole {whole}, settled {settled}; online skill: coverage "
          f"{pd['skill_coverage_1sigma']}, rel. rms {pd['skill_relative_rms_error']}")
    # the link did what it says, and every datagram that got through was read
    assert link["received"] == sent > 0.9 * duration / DT
    assert 0.035 < link["dropped"] / link["received"] < 0.065
    # (reordering needs two lines closer than the delay spread: the source sends every 20 ms
    # of wall time at 5x against delays of 0-10 ms, so it happens only when the source is
    # late; counted, not required: once in CI it was 0)
    assert 0.4 < link["delay_mean_s"] / delay < 0.6 and link["delay_max_s"] > 0.8 * delay
    # (wave_sensor's diagnostics run on sim time: the last one can miss the last trial
    # second; a stall of the loaded machine can overflow its socket buffer, RcvbufErrors)
    assert 0.95 * link["forwarded"] <= int(ws["lines_ok"]) <= link["forwarded"]
    assert int(ws["malformed"]) == int(ws["bad_checksum"]) == 0
    # predictions keep coming.  The predictor published exactly the engine's predictions on
    # its input (check_same_numbers), so what is missing is the engine's refill (tau_e of
    # trial time) after an input gap > max_gap_s (1 s, 10 samples).  The link never makes
    # one (its longest run of drops is far shorter); a stall of this loaded machine can: the
    # simulator then publishes a burst, or wave_sensor's sim clock (/clock, stamping NMEA at
    # receipt) lags -- seen up to twice in a run under a load of 7-10 on 2 cores.  So: the
    # only predictions missing are those refills, and they are rare.
    assert link["max_consecutive_dropped"] <= 4
    n_long = int(pd["long_gaps"])
    span = round((s["pred"][-1, 0] - s["pred"][0, 0]) / DT) + 1
    assert span - len(s["pred"]) <= n_long * round((36.0 + 2.0) / DT), (n_long, on_grid)
    assert n_long <= 3 and pd["validity"] == "valid", n_long
    assert int(pd["received"]) == len(s["waves"])
    # consecutive predictions arrive at the display without a stall (log time = sim time)
    consecutive = np.abs(np.diff(s["pred"][:, 0]) - DT) < 1e-5
    arrival = np.diff(s["pred"][:, 3])[consecutive]
    assert arrival.max() < 2.0, arrival.max()
    # the drops are bridged and counted (predictor) -- and the same counts offline
    # (NMEA is stamped at receipt on the sim clock: a drop shows as a bridged gap or, when the
    # next line lands in the same /clock tick, as a repeated stamp -- which one, and how
    # many, is timing)
    assert int(pd["gaps_bridged"]) > 0 and int(pd["repeated"]) > 0
    assert int(pd["samples_bridged"]) >= int(pd["gaps_bridged"])
    assert all(int(pd[k]) == counters[k] for k in gaps if k in counters)
    # honest std: about 68 % of the errors inside 1 sigma, 95 % inside 2 sigma
    assert 0.55 <= settled["in_1sigma"] <= 0.80, settled
    assert settled["in_2sigma"] >= 0.85, settled
    assert settled["relative_rms_error"] < 0.35, settled


def test_lossy_udp_relay_drops_delays_and_reorders():
    """The relay itself (no root needed): ~5 % dropped, delays within [0, max], overtaking."""
    import socket
    import threading

    from lossy_udp_relay import LossyUdpRelay

    sink = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sink.bind(("127.0.0.1", 0))
    sink.settimeout(0.5)
    relay = LossyUdpRelay(("127.0.0.1", 0), sink.getsockname(), drop=0.05, max_delay_s=0.02,
                          seed=3)
    tx = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
    sent, got = {}, []

    def receive():
        while True:
            try:
                data, _ = sink.recvfrom(100)
            except TimeoutError:
                return
            got.append((int(data), time.monotonic()))

    reader = threading.Thread(target=receive)
    reader.start()
    try:
        for i in range(1000):
            sent[i] = time.monotonic()
            tx.sendto(f"{i}".encode(), relay.address)
            time.sleep(0.002)
        reader.join(10)
    finally:
        relay.close()
        tx.close()
        sink.close()
    c = relay.counts()
    assert c["received"] == 1000 and c["forwarded"] == len(got) == 1000 - c["dropped"]
    assert 30 <= c["dropped"] <= 70
    delays = [t - sent[i] for i, t in got]
    assert c["delay_max_s"] <= 0.02 and 0.0 <= min(delays) and max(delays) < 0.02 + 0.2
    assert 0.008 < c["delay_mean_s"] < 0.012
    order = [i for i, _ in got]
    assert order != sorted(order) and c["reordered"] > 0  # jitter lets datagrams overtake
