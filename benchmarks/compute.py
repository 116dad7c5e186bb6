#!/usr/bin/env python3
"""Compute cost of the streaming engine and of the offline evaluation.

* Streaming step: wall time of one ``StreamingPredictor.push`` per 10 Hz sample (one grid step:
  ring buffer, hygiene, 121 x 360 mat-vec for the 36 s kernel over T = 0..12 s, and for
  ``hybrid`` the Kalman update of the AR(44) wave model on its 0.4 s step, its forecast term
  and the periodic
  refits), after a warm-up; median and p99 (us) and the share of steps above 200 us.  Also
  with the measured pitch fed (``push_pitch`` per sample, online residuals), as in the node.
  These steps include the periodic heavy work (AR refit, statistics, spike reference,
  derived matrices: the engine's background jobs) run synchronously on the sample it falls
  due at, as offline evaluation does.
* Data path alone: the same steps with the background jobs in a worker thread
  (``ThreadedRunner``, as the node runs them: released after the step, and the benchmark
  lets a released job finish before the next step, as the ~100 ms between 10 Hz samples
  do).  p99 and max over every step, excluding nothing (the steps that submit or apply a
  job included); also the wall time of the jobs themselves and the waits for unfinished ones.
* Offline evaluation: ``evaluation.evaluate`` of a 20-minute trial (streaming path, online
  pitch on, 13 horizons), as a multiple of real time.
* The ``evaluate`` command on a bag: ``ship-motion-predictor evaluate BAG --horizons 0,3,6,9
  --method M`` of a 1-h trial bag (``--quick``: 10 min) as a process (start-up, reading the
  bag, the engine with the kernel following the ship, scoring), trial span over wall time,
  for hybrid and adaptive; and two such bags with ``--jobs 1`` and ``--jobs 2`` (hybrid).

Targets: < 200 us median per step; >= 200x real time (``evaluate`` of a bag: >= 1000x
hybrid, >= 500x adaptive; --jobs 2 ~2x --jobs 1).  The machine is shared (2 cores), so
figures vary from run to run by tens of per cent.

    python benchmarks/compute.py [--quick] [--docs] [--json]
"""

from __future__ import annotations

import os
import resource

# One BLAS thread, as the node and the CLI run (the engine's products are small; worker threads
# only add wake-ups).  Must precede numpy.
for _var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import subprocess
import sys
import tempfile
import time
from dataclasses import replace

import numpy as np

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))

import common  # noqa: E402

from ship_motion_predictor.app.evaluation import evaluate  # noqa: E402
from ship_motion_predictor.bags.trial_bags import write_trial  # noqa: E402
from ship_motion_predictor.engine.background import ThreadedRunner  # noqa: E402
from ship_motion_predictor.engine.config import StreamingConfig  # noqa: E402
from ship_motion_predictor.engine.setup import make_engine  # noqa: E402

JOB_S: list = []


def _timed_job(fn, *args):
    t0 = time.perf_counter()
    out = fn(*args)
    JOB_S.append(time.perf_counter() - t0)
    return out


class _TimedThreadedRunner(ThreadedRunner):
    """The node's runner; records the wall time of each job (in the worker)."""

    last = None

    def submit(self, fn, *args):
        self.last = super().submit(_timed_job, fn, *args)
        return self.last


def step_times(setup, t, eta, pitch, method, with_pitch, warm=600, threaded=False):
    runner = _TimedThreadedRunner(hold=True) if threaded else None
    eng = make_engine(replace(setup, config=StreamingConfig(method=method)), runner)
    for i in range(warm):
        eng.push(t[i], eta[i])
        if with_pitch:
            eng.push_pitch(t[i], pitch[i])
        if threaded:
            runner.release()
            if runner.last is not None:
                runner.last.future.result()
    JOB_S.clear()
    dts = np.empty(t.size - warm)
    clock = time.perf_counter
    for j, i in enumerate(range(warm, t.size)):
        jobs = eng.counters["background_jobs"]
        t0 = clock()
        eng.push(t[i], eta[i])
        if with_pitch:
            eng.push_pitch(t[i], pitch[i])
        if threaded:
            runner.release()
        dts[j] = clock() - t0
        if threaded and eng.counters["background_jobs"] != jobs:
            runner.last.future.result()  # the idle time until the next sample at 10 Hz
    if threaded:
        runner.shutdown()
    return dts * 1e6, eng


ABOUT = """The compute cost of the streaming engine per 10 Hz sample (one grid step: input hygiene,
the 36 s kernel over T = 0..12 s, for hybrid and adaptive the Kalman/AR wave forecast and their
periodic refits), with the background jobs run inline (as offline evaluation runs them) and in
the node's worker thread (the data path alone), and the offline evaluation of a trial as a
multiple of real time, on a linear-simulation trial of the carrier (SS6, 20 kn, head seas).
These are wall times: they depend on the machine and on the load shown above."""

METHODS = ("adaptive", "kernel", "hybrid")
BAG_METHODS = ("hybrid", "adaptive")
BAG_HORIZONS = "0,3,6,9"


def evaluate_command(bags: list[str], method: str, jobs: int | None = None):
    """(wall, CPU) time (s) of ``ship-motion-predictor evaluate BAGS`` as a process (CPU:
    user + system of it and its workers; on a shared machine the wall time also holds the
    waits for a core)."""
    cmd = [sys.executable, "-m", "ship_motion_predictor.app.cli", "evaluate", *bags,
           "--horizons", BAG_HORIZONS, "--method", method]
    cmd += ["--jobs", str(jobs)] if jobs is not None else []
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run(cmd, check=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                   env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return wall, (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime)


def bag_evaluation(args, page, res) -> None:
    """The ``evaluate`` command on trial bags (module docstring)."""
    dur = 600.0 if args.quick else 3600.0
    res["evaluate_bag"] = out = {"duration_s": dur}
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        bags = []
        for seed in (args.seed, args.seed + 1):
            trial, _ = common.simulate_condition(common.CONDITIONS[0], dur, seed)
            bags.append(write_trial(os.path.join(tmp, f"trial_{seed}.mcap"), trial))
        bags = [str(b) for b in bags]
        runs = [(f"{m}, 1 bag", m, bags[:1], None, m) for m in BAG_METHODS]
        runs += [(f"hybrid, 2 bags, --jobs {j}", "hybrid", bags, j, f"hybrid_2_bags_jobs_{j}")
                 for j in (1, 2)]
        for name, method, paths, jobs, key in runs:
            wall, cpu = evaluate_command(paths, method, jobs)
            span = dur * len(paths)
            out[key] = {"seconds": wall, "cpu_seconds": cpu, "realtime_factor": span / wall,
                        "realtime_factor_cpu": span / cpu}
            rows.append([name, f"{wall:.2f}", f"{span / wall:.0f}x", f"{cpu:.2f}",
                         f"{span / cpu:.0f}x"])
    page.heading("The evaluate command on a bag")
    page.text(f"``ship-motion-predictor evaluate BAG --horizons {BAG_HORIZONS} --method M`` "
              f"as a process (start-up included) on a {dur / 60:g}-min trial bag of the "
              f"default condition; the real-time factor is the trial span (two bags: both "
              f"spans) over the wall time, and over the CPU time (user + system, the "
              f"workers' included), which the other work on the machine inflates less.")
    page.table(["command", "wall (s)", "real-time factor", "CPU (s)", "per CPU second"],
               rows)


def main(argv=None) -> int:
    args = common.parser(__doc__.split("\n")[1],
                         "a 5-min trial instead of 20").parse_args(argv)
    page = common.Report(args, __file__, "Compute cost", ABOUT, argv)
    dur = 300.0 if args.quick else 1200.0
    trial, setup = common.simulate_condition(common.CONDITIONS[0], dur, args.seed)
    t, eta, pitch = trial.t_s, trial["eta_probe"], trial["pitch"]
    rows, res = [], {"benchmark": "compute", "steps": {}}
    for method in METHODS:
        for with_pitch in (False, True) if method != "adaptive" else (True,):
            us, eng = step_times(setup, t, eta, pitch, method, with_pitch)
            key = f"{method}{' + pitch' if with_pitch else ''}"
            med, p99 = float(np.median(us)), float(np.percentile(us, 99))
            over = float(np.mean(us > 200.0))
            res["steps"][key] = {"median_us": med, "p99_us": p99, "max_us": float(us.max()),
                                 "share_over_200us": over, "steps": int(us.size),
                                 "wave_model_refits": eng.forecaster.refits}
            rows.append([key, f"{med:.0f}", f"{p99:.0f}", f"{us.max():.0f}",
                         f"{100 * over:.1f}", us.size])
    page.heading("Streaming step")
    page.text(f"Per 10 Hz sample (36 s kernel, T = 0..12 s, {dur / 60:g}-min default trial "
              f"after a 60 s warm-up); background jobs inline.")
    page.table(["method", "median (us)", "p99 (us)", "max (us)", "> 200 us (%)", "steps"], rows)
    rows = []
    res["data_path"] = {}
    for method in METHODS:
        us, eng = step_times(setup, t, eta, pitch, method, True, threaded=True)
        key = f"{method} + pitch"
        job_ms = np.array(JOB_S) * 1e3
        med, p99 = float(np.median(us)), float(np.percentile(us, 99))
        res["data_path"][key] = {
            "median_us": med, "p99_us": p99, "max_us": float(us.max()), "steps": int(us.size),
            "jobs": int(job_ms.size), "job_ms_median": float(np.median(job_ms)),
            "job_ms_max": float(job_ms.max()),
            "waits": int(eng.counters["background_waits"])}
        rows.append([key, f"{med:.0f}", f"{p99:.0f}", f"{us.max():.0f}", job_ms.size,
                     f"{np.median(job_ms):.1f}", f"{job_ms.max():.1f}",
                     eng.counters["background_waits"]])
    page.heading("Data path alone")
    page.text("The same steps with the background jobs in the node's worker thread (p99/max "
              "over every step).")
    page.table(["method", "median (us)", "p99 (us)", "max (us)", "jobs", "job median (ms)",
                "job max (ms)", "waits"], rows)
    rows = []
    res["offline"] = {}
    kernel = setup.kernel()
    for method in METHODS:
        with common.Timer() as tm:
            evaluate(t, eta, t, pitch, kernel, StreamingConfig(method=method))
        res["offline"][method] = {"seconds": tm.s, "realtime_factor": dur / tm.s}
        rows.append([method, f"{tm.s:.2f}", f"{dur / tm.s:.0f}x"])
    page.heading("Offline evaluation")
    page.text(f"A {dur / 60:g}-min trial (``evaluation.evaluate``, streaming engine, online "
              f"pitch, 13 horizons).")
    page.table(["method", "seconds", "real-time factor"], rows)
    bag_evaluation(args, page, res)
    common.emit_json(args, res)
    page.finish()
    return 0


if __name__ == "__main__":
    sys.exit(main())
