#!/usr/bin/env python3
"""Run every benchmark script in order (including other engineers' ones when present).

    python benchmarks/run_all.py [--quick] [--json]

Each script runs in its own interpreter with the same environment.  ``--quick`` and ``--json``
are passed to the scripts that take them (found in their source); for scripts without a
``--quick`` flag the quick run passes a shorter duration instead (``QUICK_FALLBACK``).
Prints each script's output and its wall time; exit status 1 if any script failed.
"""

from __future__ import annotations

import argparse
import os
import subprocess
import sys
import time

HERE = os.path.dirname(os.path.abspath(__file__))
ORDER = ["paper_table.py", "accuracy_vs_horizon.py", "calibration.py", "real_water.py",
         "compute.py", "latency.py", "heave_compensation.py", "recorder_throughput.py",
         "replay.py"]
QUICK_FALLBACK = {"latency.py": ["--duration-s", "10"],
                  "recorder_throughput.py": ["--seconds", "0.5"],
                  "replay.py": ["--rates", "50,20", "--repeat", "1"]}


def script_args(name: str, path: str, quick: bool, json_out: bool) -> list[str]:
    src = open(path, encoding="utf-8").read()
    shared = "common.parser(" in src  # this directory's scripts: --quick, --json, --seed
    out = []
    if quick:
        out += ["--quick"] if shared or '"--quick"' in src else QUICK_FALLBACK.get(name, [])
    if json_out and (shared or '"--json", action="store_true"' in src):
        out.append("--json")
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--json", action="store_true")
    args = ap.parse_args(argv)
    env = dict(os.environ)
    root = os.path.dirname(HERE)
    env["PYTHONPATH"] = root + (os.pathsep + env["PYTHONPATH"] if env.get("PYTHONPATH") else "")
    failed, times = [], []
    for name in ORDER:
        path = os.path.join(HERE, name)
        if not os.path.exists(path):
            print(f"## {name}: not present, skipped\n", flush=True)
            continue
        print(f"## {name}\n", flush=True)
        t0 = time.perf_counter()
        extra = script_args(name, path, args.quick, args.json)
        rc = subprocess.call([sys.executable, path] + extra, cwd=root, env=env)
        dt = time.perf_counter() - t0
        times.append((name, dt, rc))
        print(f"\n({name}: {dt:.1f} s, exit {rc})\n", flush=True)
        if rc != 0:
            failed.append(name)
    print("## summary\n")
    for name, dt, rc in times:
        print(f"- {name}: {dt:.1f} s{'' if rc == 0 else f', FAILED (exit {rc})'}")
    print(f"- total: {sum(d for _, d, _ in times):.1f} s")
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
