"""``make display``: a bag from bags/ played through the predictor into lso_display (three
node processes); the page's frames show the predictor's deck forecast and calls."""

import json
import urllib.request
from pathlib import Path

import pytest

pytest.importorskip("rclpy")
pytest.importorskip("aiohttp")

from ship_motion_predictor.app.display_demo import run_display  # noqa: E402
from ship_motion_predictor.engine.config import DEFAULT_METHOD  # noqa: E402

BAG = Path(__file__).resolve().parents[1] / "bags" / "carrier_ss6_20kn_head.mcap"


def test_bag_through_predictor_into_the_display(ros_env, tmp_path):
    frames, lines = [], []

    def watch(url):
        try:
            with urllib.request.urlopen(url + "snapshot.json", timeout=2) as r:
                frames.append(json.loads(r.read()))
        except OSError:
            pass

    url = run_display(BAG, port=0, rate=10.0, max_wall_s=45.0, watch=watch,
                      logs_dir=tmp_path, log=lines.append)
    assert url.startswith("http://127.0.0.1:") and any(url in line for line in lines)
    live = [f for f in frames if f["ages_s"]["trajectory"] is not None
            and f["ages_s"]["window"] is not None and f["ramp"]["forecast"][0]]
    assert live, [f["window"] for f in frames[-3:]]
    states = {f["window"]["state"] for f in live}
    assert states & {"green", "amber"}, [f["window"]["reason"] for f in live[-5:]]
    assert "z - x theta" in live[-1]["ramp_source"]  # the true heave is played and drawn
    assert max(f["window"]["trust_horizon_s"] for f in live) >= 5.0
    # the predictor runs the default method of every command
    assert f", {DEFAULT_METHOD}, T 6 s" in (tmp_path / "predictor.log").read_text()
    for name in ("player", "predictor", "lso_display"):
        assert "Traceback" not in (tmp_path / f"{name}.log").read_text(), name
