"""Run the live graph on one trial: sea_simulator -> wave_sensor -> predictor, all recorded.

Every node is started through its installed ``ros2 run`` executable
(``<prefix>/lib/ship_motion_predictor/<exe>``) on sim time (the simulator publishes /clock,
``time_scale`` trial seconds per wall second), so a 20-minute trial takes about a minute.
The function returns the path of the recording once every process has exited.
"""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

from ..engine.config import DEFAULT_METHOD

TIME_SCALE = 10.0
#: the wave_sensor's and the predictor's best-effort input queues hold this much wall time of
#: samples, as their default depth of 50 does at 10 Hz in real time: at ``time_scale`` x the
#: depth grows with it, or a stall of a loaded machine (0.1 s at 10x = 1 s of trial, a gap of
#: the predictor's max_gap_s) drops samples and restarts the heave filter or the predictor
INPUT_QUEUE_S = 5.0


def executable(name: str) -> Path:
    """Where ``ros2 run ship_motion_predictor <name>`` looks (ament index prefix)."""
    try:
        from ament_index_python.packages import get_package_prefix

        prefix = Path(get_package_prefix("ship_motion_predictor"))
    except Exception:  # no index entry: a source checkout run from the venv
        prefix = Path(sys.prefix)
    path = prefix / "lib" / "ship_motion_predictor" / name
    if not os.access(path, os.X_OK):
        raise RuntimeError(f"{path} is missing: install the package first (make install)")
    return path


def _ros_env() -> dict:
    env = dict(os.environ)
    env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
    env.setdefault("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST")
    env["PYTHONUNBUFFERED"] = "1"
    return env


def _params(**kw) -> list[str]:
    out = []
    for k, v in kw.items():
        if isinstance(v, bool):
            v = "true" if v else "false"
        out += ["-p", f"{k}:={v}"]
    return out


def start_node(procs: dict, logs: Path, env: dict, name: str, *args) -> None:
    """Start the installed executable ``name`` with ``--ros-args args`` in a process group of
    its own (output to ``logs/<name>.log``); ``procs[name]`` is its Popen."""
    fh = open(logs / f"{name}.log", "w")
    procs[name] = subprocess.Popen([str(executable(name)), "--ros-args", *args], env=env,
                                   stdout=fh, stderr=subprocess.STDOUT, start_new_session=True)


def stop_processes(procs: dict, log, names=None) -> None:
    """SIGINT to the running processes ``names`` (default all), in that order; each gets 20 s
    to exit, then SIGKILL to its process group."""
    for name in procs if names is None else names:
        p = procs.get(name)
        if p and p.poll() is None:
            p.send_signal(signal.SIGINT)
    for name, p in procs.items():
        try:
            p.wait(timeout=20)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            p.wait()
            log(f"{name} did not stop on SIGINT and was killed")


def run_graph(out_dir: Path, trial: dict, time_scale: float = TIME_SCALE,
              log=print, bag: Path | None = None, exclude_regex: str = "",
              monitor=None, monitor_every_s: float = 30.0,
              method: str = DEFAULT_METHOD) -> Path:
    """Run the graph on ``trial`` (TrialConfig fields, SI); return the recorded MCAP path.

    ``trial`` keys: speed_m_s, heading_rad, hs_m, tp_s, spreading_s, noise_m, duration_s,
    rate_hz, seed.  ``bag``: the recording's path (default ``out_dir/demo_graph.mcap``);
    node logs go to ``out_dir/logs``.  ``exclude_regex``: topics the recorder leaves out.
    ``monitor({name: pid})`` is called every ``monitor_every_s`` while the trial runs.
    ``method``: the predictor's (default: the default method of every command).
    """
    out_dir = Path(out_dir)
    bag = Path(bag) if bag is not None else out_dir / "demo_graph.mcap"
    bag.parent.mkdir(parents=True, exist_ok=True)
    for old in (bag, Path(str(bag) + ".tmp")):
        if old.exists():
            old.unlink()
    env = _ros_env()
    logs = out_dir / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    procs: dict[str, subprocess.Popen] = {}

    def start(name, *args):
        start_node(procs, logs, env, name, *args)

    share = Path(env["AMENT_PREFIX_PATH"].split(os.pathsep)[0]) / "share" / "ship_motion_predictor"
    heading_deg = math.degrees(trial["heading_rad"])
    sim_time = _params(use_sim_time=True)
    queue = _params(input_queue_depth=max(50, int(round(INPUT_QUEUE_S * time_scale
                                                        * trial["rate_hz"]))))
    try:
        start("recorder", *sim_time, *_params(output_file=str(bag)),
              *(_params(exclude_regex=exclude_regex) if exclude_regex else []))
        start("wave_sensor", *sim_time, *queue)
        start("predictor", "--params-file", str(share / "config" / "predictor.yaml"), *sim_time,
              *queue, *_params(method=method, speed_m_s=trial["speed_m_s"],
                               heading_deg=heading_deg))
        time.sleep(3.0)  # discovery before the first sample
        t0 = time.monotonic()
        start("sea_simulator", *_params(
            speed_m_s=trial["speed_m_s"], heading_deg=heading_deg, sea_state=0,
            hs_m=trial["hs_m"], tp_s=trial["tp_s"], spreading_s=trial["spreading_s"],
            noise_m=trial["noise_m"], duration_s=trial["duration_s"], rate_hz=trial["rate_hz"],
            seed=trial["seed"], time_scale=time_scale, publish_clock=True,
            # wave_sensor and recorder on /wave_sensor/range: the recorder discovers the
            # simulator's topics only once they exist, so without it the first seconds of the
            # trial would go unrecorded
            wait_for_subscribers=2, linger_s=2.0))
        log(f"graph running: {trial['duration_s']:g} s trial at {time_scale:g}x "
            f"(logs in {logs})")
        deadline = t0 + trial["duration_s"] / time_scale * 3 + 60
        next_look = t0
        while (rc := procs["sea_simulator"].poll()) is None and time.monotonic() < deadline:
            if monitor is not None and time.monotonic() >= next_look:
                monitor({n: p.pid for n, p in procs.items()})
                next_look += monitor_every_s
            time.sleep(0.2)
        if rc is None:
            raise RuntimeError(f"sea_simulator did not finish: see {logs / 'sea_simulator.log'}")
        if rc != 0:
            raise RuntimeError(f"sea_simulator exited with {rc}: see {logs / 'sea_simulator.log'}")
        log(f"trial done in {time.monotonic() - t0:.0f} s wall time")
        time.sleep(1.0)
    finally:
        stop_processes(procs, log, ("predictor", "wave_sensor", "recorder"))
    bad = {n: p.returncode for n, p in procs.items() if p.returncode != 0}
    if bad:
        raise RuntimeError(f"nodes exited with errors {bad}: see {logs}")
    if not bag.exists():
        raise RuntimeError(f"the recorder wrote no {bag}: see {logs / 'recorder.log'}")
    return bag
