#!/usr/bin/env python3
"""Run every benchmark script of this folder, one after another.

    python benchmarks/run_all.py [--quick] [--docs] [--docs-dir DIR] [--only a,b] [--skip a,b]

The scripts are the ``benchmarks/*.py`` files other than this one and the shared modules
(``HELPERS``); each is imported and its ``main(argv)`` called with the flags given here
(``--quick``, ``--docs``, ``--docs-dir``: every script has them).  Prints each script's output,
then a summary: per script its wall time and exit status.  Exit status 1 if any script failed.
"""

from __future__ import annotations

import argparse
import glob
import importlib.util
import os
import sys
import time
import traceback

HERE = os.path.dirname(os.path.abspath(__file__))
HELPERS = {"common", "docs_page", "run_all"}


def scripts() -> list[str]:
    """The benchmark scripts' stems, sorted."""
    paths = glob.glob(os.path.join(HERE, "*.py"))
    stems = (os.path.splitext(os.path.basename(p))[0] for p in paths)
    return sorted(s for s in stems if s not in HELPERS and not s.startswith("_"))


def load(stem: str):
    """Import ``benchmarks/<stem>.py`` as a module (benchmarks/ on sys.path for ``common``)."""
    if HERE not in sys.path:
        sys.path.insert(0, HERE)
    spec = importlib.util.spec_from_file_location(f"benchmark_{stem}",
                                                  os.path.join(HERE, f"{stem}.py"))
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def run(stem: str, argv: list[str]) -> int:
    """``main(argv)`` of one script; its exit status (an exception counts as 1)."""
    try:
        rc = load(stem).main(argv)
    except SystemExit as e:
        rc = e.code if isinstance(e.code, int) else (0 if e.code is None else 1)
    except Exception:  # noqa: BLE001 -- a failing script is reported, the others still run
        traceback.print_exc()
        rc = 1
    return int(rc or 0)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--quick", action="store_true", help="each script's short run")
    ap.add_argument("--docs", action="store_true", help="each script also writes its page")
    ap.add_argument("--docs-dir", default=None, metavar="DIR",
                    help="folder of the pages (default docs/validation)")
    ap.add_argument("--only", default="", help="these scripts only (stems, comma-separated)")
    ap.add_argument("--skip", default="", help="all but these scripts (stems, comma-separated)")
    args = ap.parse_args(argv)
    found = scripts()
    only = [s for s in args.only.split(",") if s]
    skip = {s for s in args.skip.split(",") if s}
    unknown = sorted((set(only) | skip) - set(found))
    if unknown:
        print(f"run_all: no such benchmark: {', '.join(unknown)} (have: {', '.join(found)})",
              file=sys.stderr)
        return 2
    todo = [s for s in (only or found) if s not in skip]
    flags = (["--quick"] if args.quick else []) + (["--docs"] if args.docs else [])
    if args.docs_dir:
        flags += ["--docs-dir", args.docs_dir]
    results = []
    for stem in todo:
        print(f"## {stem} {' '.join(flags)}\n", flush=True)
        t0 = time.perf_counter()
        rc = run(stem, list(flags))
        dt = time.perf_counter() - t0
        results.append((stem, dt, rc))
        print(f"\n({stem}: {dt:.1f} s, exit {rc})\n", flush=True)
    print("## summary\n")
    for stem, dt, rc in results:
        print(f"- {stem}: {dt:.1f} s, {'ok' if rc == 0 else f'FAILED (exit {rc})'}")
    print(f"- total: {sum(d for _, d, _ in results):.1f} s")
    return 1 if any(rc for _, _, rc in results) else 0


if __name__ == "__main__":
    sys.exit(main())
