"""Each simulated bag in bags/ replayed through ``player`` -> ``predictor`` on sim time.

The player publishes /clock and only /wave_height and /ship/imu (topic selection: the bag's own
recorded /predicted_pitch must not collide with the live one); the predictor runs with
``use_sim_time`` and the bag's trial conditions (speed and heading from its
``ship_motion_predictor.trial`` metadata), hybrid, 6 s ahead: the method whose figure
bags/README.md states beside the others (the node's default, adaptive, is checked against the
offline engine in test_predictor_node.py, where the test fixes the order of pitch and waves).

* ``carrier_ss6_20kn_head.mcap`` is replayed whole (from its first /wave_height sample, ~11.8
  min of bag time); the other bags from ``PARTIAL_S`` before their end (every bag goes through
  the player; a partial replay is a fresh start of the predictor mid-trial, so it also checks
  the refill).
* Nothing is lost: the predictor received every /wave_height message the player sent (its
  diagnostics counter), and the test received one prediction per valid grid instant.
* Same numbers: every received prediction equals the offline streaming engine on the same
  samples (abs 1e-9 rad; observed <= 4e-18); its std agrees with the engine fed the bag's
  pitch in stamp order (``evaluate``'s online pitch) to 2 % (the model-error term could depend
  on the interleaving of /ship/imu and /wave_height arrivals, which DDS does not fix; observed:
  identical).
* Same accuracy: the relative rms error of the received predictions, scored with
  ``evaluate``'s rule, equals ``evaluate`` on the same samples within 1e-6 (the node snaps
  on-grid stamps, the offline path interpolates them: differences ~1e-9); for the whole-bag
  replay it also equals ``ship-motion-predictor evaluate BAG --method hybrid`` on the bag and
  the figure bags/README.md states (within 1e-4: the README rounds to 4 decimals).

Isolation: the test run's ROS domain can be shared with stray nodes on a shared machine
(a foreign /wave_height publisher once doubled the predictor's input), so each test remaps the
names it uses -- /wave_height, /ship/imu, /clock, /predicted_pitch, /diagnostics -- under a
namespace of its own with ROS remapping rules (``-r``) on both processes.

Rate: ``RATE`` = 20x real time, with the predictor's /wave_height history depth raised to 1000
for margin on a loaded CI machine; benchmarks/replay.py found replay lossless up to 50x with
the shipped depth of 50 (marginally: 3 samples lost in one run of five; losses from 70x)
and up to 100x with depth 1000.  About 100 s in all (35 s for the whole bag).
"""

import math
import os
import time
import uuid
from pathlib import Path

import numpy as np
import pytest

rclpy = pytest.importorskip("rclpy")

from diagnostic_msgs.msg import DiagnosticArray  # noqa: E402
from geometry_msgs.msg import PoseWithCovarianceStamped  # noqa: E402
from test_predictor_node import RELIABLE, RosProbe, pitch_of, stamp_of, wait_until  # noqa: E402

from ship_motion_predictor.app.evaluation import evaluate, evaluate_bag, stream_predictions  # noqa: E402
from ship_motion_predictor.bags import rosbag2 as rb  # noqa: E402
from ship_motion_predictor.bags import trial_bags as bag_io  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.input_gate import snap_to_grid  # noqa: E402
from ship_motion_predictor.engine.setup import EngineSetup  # noqa: E402
from ship_motion_predictor.nodes.predictor_params import DEFAULT_MIN_HISTORY_S  # noqa: E402
from ship_motion_predictor.physics.kernel import heave_kernel, pitch_kernel  # noqa: E402
from ship_motion_predictor.physics.transfer_function import load_transfer_function  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
BAGS = REPO / "bags"
SIM_BAGS = sorted(BAGS.glob("carrier_*.mcap"))
FULL = "carrier_ss6_20kn_head.mcap"
RATE = 20.0
PARTIAL_S = 120.0  # bag seconds replayed (from the end) for the other bags
H = 6.0
DT = 0.1


@pytest.fixture
def probe(ros_env):
    p = RosProbe("replay_probe")
    yield p
    p.close()


def _conditions(path):
    meta = bag_io.read_metadata(path)
    assert meta, f"{path.name} has no trial metadata"
    tf = load_transfer_function(meta.get("ship") or "forrestal", meta.get("rao_path") or None)
    return tf, float(meta["speed_m_s"]), float(meta["heading_rad"]), float(meta["probe_x_m"])


def _readme_hybrid_6s(name):
    """The hybrid 6 s relative rms error bags/README.md states for ``name``."""
    text = (BAGS / "README.md").read_text()
    header = next(ln for ln in text.splitlines() if ln.startswith("| file | method |"))
    cols = [c.strip() for c in header.strip("|").split("|")]
    for ln in text.splitlines():
        cells = [c.strip() for c in ln.strip("|").split("|")]
        if len(cells) == len(cols) and cells[0] == f"`{name}`" and cells[1] == "hybrid":
            return float(cells[cols.index("6 s")])
    raise AssertionError(f"bags/README.md states no hybrid accuracy for {name}")


def _score(pred_stamps, pred, t_start, t_pitch, pitch):
    """``evaluation.score``'s rule at horizon H on predictions stamped t + H."""
    data_t = pred_stamps - H
    ok = ((data_t >= t_start + StreamingConfig().effective_length_s + H - 1e-9)
          & (pred_stamps >= t_pitch[0]) & (pred_stamps <= t_pitch[-1]))
    truth = np.interp(pred_stamps[ok], t_pitch, pitch)
    return float(np.sqrt(np.mean((pred[ok] - truth) ** 2)) / np.sqrt(np.mean(truth ** 2))), \
        int(ok.sum())


@pytest.mark.skipif(not SIM_BAGS, reason="bags/ holds no simulated trial")
@pytest.mark.parametrize("bag", SIM_BAGS, ids=[p.stem for p in SIM_BAGS])
def test_replay_through_predictor_matches_evaluate(bag, start_node, probe):
    tf, speed, heading, probe_x = _conditions(bag)
    waves = bag_io.read_topic(bag, "/wave_height")
    with rb.open_bag(bag) as b:
        start_ns = b.start_time
    full = bag.name == FULL
    first_ns = waves[0][0] if full else waves[-1][0] - int(PARTIAL_S * 1e9)
    offset_s = max(0.0, (first_ns - start_ns) / 1e9 - 0.5)
    bag_t0 = start_ns + int(offset_s * 1e9)  # the player's first log time
    sent = [(stamp_of(m), m.point.z) for lt, m in waves if lt >= bag_t0]
    assert len(sent) > 10 * (PARTIAL_S - 5)

    ns = f"/replay_{os.getpid()}_{uuid.uuid4().hex[:8]}"
    names = ("/wave_height", "/ship/imu", "/clock", "/predicted_pitch", "/diagnostics")
    remap = [a for n in names for a in ("-r", f"{n}:={ns}{n}")]
    poses = probe.collect(PoseWithCovarianceStamped, f"{ns}/predicted_pitch",
                          transform=lambda m: (stamp_of(m), pitch_of(m),
                                               math.sqrt(m.pose.covariance[28])))
    diags = probe.collect(DiagnosticArray, f"{ns}/diagnostics", RELIABLE, transform=lambda m: [
        (None, None, None, {kv.key: kv.value for kv in st.values})
        for st in m.status if st.name.startswith("predictor")])
    diags_flat = []

    def received():
        for _w, sts in diags[len(diags_flat):]:
            diags_flat.extend(sts)
        return int(diags_flat[-1][3]["received"]) if diags_flat else -1

    pred = start_node("predictor", "--ros-args", *remap, "-p", "use_sim_time:=true",
                      "-p", f"speed_m_s:={speed!r}",
                      "-p", f"heading_deg:={math.degrees(heading)!r}",
                      "-p", f"probe_x_m:={probe_x!r}", "-p", "method:=hybrid",
                      "-p", f"horizon_s:={H}", "-p", "publish_trajectory:=false",
                      "-p", "input_queue_depth:=1000")
    wait_until(lambda: received() >= 0, 30.0, "predictor up")
    span_s = (waves[-1][0] - bag_t0) / 1e9
    t_wall = time.monotonic()
    player = start_node("player", "--ros-args", *remap, "-p", f"bag_file:={bag}",
                        "-p", "topics:=[/wave_height,/ship/imu]", "-p", f"rate:={RATE}",
                        "-p", f"start_offset_s:={offset_s!r}", "-p", "publish_clock:=true",
                        "-p", "wait_for_subscribers:=1", "-p", "wait_timeout_s:=20.0")
    assert player.proc.wait(span_s / RATE + 60) == 0, player.output()
    wall = time.monotonic() - t_wall
    assert "done: " in player.output()
    wait_until(lambda: received() >= len(sent), 15.0,
               f"the predictor to receive all {len(sent)} /wave_height messages "
               f"(has {received()})")
    time.sleep(1.5)  # a diagnostics period more: nothing beyond what was sent
    assert received() == len(sent)
    assert pred.proc.poll() is None, pred.output()

    # the offline engine on the same samples, fed the bag's pitch in stamp order
    t_pitch, pitch = bag_io.read_pitch(bag)
    t_s, eta = np.array(sent).T
    kernel = pitch_kernel(tf, speed, heading, probe_x)
    cfg = StreamingConfig(method="hybrid", horizon_s=H, min_history_s=DEFAULT_MIN_HISTORY_S)
    win = t_pitch >= t_s[0] - 1.0
    stamps, traj, stds, valid, _ = stream_predictions(
        np.array([snap_to_grid(x, DT) for x in t_s]), eta, kernel, cfg, t_pitch[win], pitch[win],
        heave_kernel(tf, speed, heading, probe_x))  # the node has K_z (warm-start std)
    h = int(round(H / DT))
    expected = {round(s + H, 4): (traj[i, h], stds[i, h]) for i, s in enumerate(stamps)
                if valid[i]}
    wait_until(lambda: len(poses) >= len(expected), 10.0,
               f"{len(expected)} predictions (have {len(poses)})")
    got = {round(p[1][0], 4): p[1][1:] for p in poses}
    assert len(got) == len(poses) == len(expected)
    assert set(got) == set(expected)
    mean_err = max(abs(got[k][0] - expected[k][0]) for k in got)
    std_rel = max(abs(got[k][1] / expected[k][1] - 1.0) for k in got)
    assert mean_err <= 1e-9, mean_err
    assert std_rel <= 0.02, std_rel

    # accuracy of what the predictor published, scored as evaluate scores
    ks = np.array(sorted(got))
    live, n = _score(ks, np.array([got[k][0] for k in ks]), t_s[0], t_pitch, pitch)
    ref = evaluate(t_s, eta, t_pitch[win], pitch[win], kernel, cfg, horizons_s=[H])
    assert n == ref["samples"][0] > 100
    assert live == pytest.approx(ref["relative_rms_error"][0], abs=1e-6)
    print(f"{bag.name}: replayed {span_s:.0f} s of bag time at {RATE:g}x in {wall:.1f} s wall, "
          f"{len(sent)} /wave_height -> {len(got)} predictions, rel. rms error {live:.4f} at "
          f"{H:g} s (offline {ref['relative_rms_error'][0]:.4f}); max |mean diff| "
          f"{mean_err:.1e} rad, max std rel diff {std_rel:.1e}")
    if full:
        setup = EngineSetup(transfer_function=tf, speed_m_s=speed, heading_rad=heading,
                            probe_x_m=probe_x, config=StreamingConfig(method="hybrid"))
        whole = evaluate_bag(bag, setup, horizons_s=[H])
        assert live == pytest.approx(whole["relative_rms_error"][0], abs=1e-6)
        assert live == pytest.approx(_readme_hybrid_6s(bag.name), abs=1e-4)
