"""``make display``: a recorded trial played through the predictor into the LSO display.

``player`` plays the bag's inputs (``/wave_height``, ``/ship/imu``, ``/ship/velocity`` and the
true heave ``/sim/heave`` where the bag has it, with ``/clock``) from just before the first
``/wave_height``; ``predictor`` (on sim time; the trial's speed, heading and probe from the
bag's metadata) publishes ``/deck_motion_trajectory`` and ``/landing_window``; ``lso_display``
serves the page and the URL is printed.  The end of the bag (or Ctrl-C) stops them all.

    python -m ship_motion_predictor.app.display_demo [BAG] [--rate R] [--port P] [--loop]
"""

from __future__ import annotations

import argparse
import math
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from ..bags import rosbag2
from ..bags import trial_bags as bag_io
from ..engine.config import DEFAULT_METHOD
from .graph_demo import _params, _ros_env, start_node, stop_processes

DEFAULT_BAG = Path(__file__).resolve().parents[2] / "bags" / "carrier_ss6_20kn_head.mcap"
INPUTS = (bag_io.WAVE_HEIGHT, bag_io.SHIP_IMU, bag_io.SHIP_VELOCITY, bag_io.TRUE_HEAVE)
LEAD_IN_S = 2.0  #: playback starts this long before the first /wave_height


def _wait_for_url(log: Path, proc: subprocess.Popen, timeout_s: float = 30.0) -> str:
    end = time.monotonic() + timeout_s
    while time.monotonic() < end:
        m = re.search(r"LSO display: (http://\S+)", log.read_text(errors="replace"))
        if m:
            return m.group(1)
        if proc.poll() is not None:
            raise RuntimeError(f"lso_display exited with {proc.returncode}: see {log}")
        time.sleep(0.1)
    raise RuntimeError(f"lso_display printed no URL within {timeout_s:g} s: see {log}")


def run_display(bag=DEFAULT_BAG, port: int = 8765, rate: float = 1.0, loop: bool = False,
                log=print, logs_dir: Path | None = None, max_wall_s: float = math.inf,
                watch=None) -> str:
    """Run player -> predictor -> lso_display on ``bag``; returns the URL once all stopped.

    ``watch(url)`` is called about twice a second while the bag plays; ``max_wall_s`` stops
    early (tests).  Node logs go to ``logs_dir`` (default: a temporary folder, printed).
    """
    bag = Path(bag)
    meta = bag_io.read_metadata(bag)
    topics = bag_io.list_topics(bag)
    if bag_io.WAVE_HEIGHT not in topics:
        raise ValueError(f"{bag} has no {bag_io.WAVE_HEIGHT}: nothing to predict from")
    t_wave, _ = bag_io.read_wave_height(bag)
    offset = max(0.0, t_wave[0] - rosbag2.info(bag)["start_time_ns"] * 1e-9 - LEAD_IN_S)
    heave = bag_io.TRUE_HEAVE if bag_io.TRUE_HEAVE in topics else ""
    logs = Path(logs_dir or tempfile.mkdtemp(prefix="display_"))
    logs.mkdir(parents=True, exist_ok=True)
    env = _ros_env()
    procs: dict[str, subprocess.Popen] = {}

    def start(name, *args):
        start_node(procs, logs, env, name, *args)

    conditions = {k: float(meta[k]) for k in ("speed_m_s", "probe_x_m") if meta.get(k)}
    if meta.get("heading_rad"):
        conditions["heading_deg"] = math.degrees(float(meta["heading_rad"]))
    played = [t for t in INPUTS if t in topics]
    url = ""
    try:
        start("lso_display", *_params(port=port, heave_topic=heave))
        url = _wait_for_url(logs / "lso_display.log", procs["lso_display"])
        log(f"LSO display: {url}  (bag {bag.name} at {rate:g}x; node logs in {logs})")
        start("predictor", *_params(use_sim_time=True, method=DEFAULT_METHOD, **conditions))
        start("player", *_params(bag_file=str(bag), rate=rate, loop=loop,
                                 start_offset_s=round(offset, 3), wait_for_subscribers=1,
                                 wait_timeout_s=30.0),
              "-p", "topics:=[" + ",".join(f"'{t}'" for t in played) + "]")
        t0 = time.monotonic()
        while procs["player"].poll() is None and time.monotonic() - t0 < max_wall_s:
            for name, p in procs.items():
                if p.poll() is not None:
                    raise RuntimeError(f"{name} exited with {p.returncode}: see {logs}")
            if watch is not None:
                watch(url)
            time.sleep(0.5)
    except KeyboardInterrupt:
        log("stopping")
    finally:
        stop_processes(procs, log)
    return url


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("bag", nargs="?", default=str(DEFAULT_BAG), help="trial bag (default "
                    f"bags/{DEFAULT_BAG.name})")
    ap.add_argument("--rate", type=float, default=1.0, help="playback rate (default 1)")
    ap.add_argument("--port", type=int, default=8765, help="display port (0 = any free)")
    ap.add_argument("--loop", action="store_true", help="play the bag again and again")
    args = ap.parse_args(argv)
    try:
        run_display(args.bag, args.port, args.rate, args.loop)
    except (ValueError, OSError, RuntimeError) as exc:
        print(f"display: error: {exc}", file=sys.stderr)
        return 2
    return 0


if __name__ == "__main__":
    sys.exit(main())
