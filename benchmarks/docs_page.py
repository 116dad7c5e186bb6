"""A benchmark's figures printed and, with ``--docs``, written as a MyST page.

The page (``docs/validation/<script>.md``) holds a title, what the benchmark measures and how,
the command that regenerates it, the date, the machine (CPU model, cores, Python; no host
name, no paths), the load average over the run, then the figures as printed (markdown pipe
tables and paragraphs).
"""

from __future__ import annotations

import os
import platform
import shlex
import sys
import time
from datetime import datetime, timezone

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
DOCS_DIR = "docs/validation"


def md_table(headers, rows) -> str:
    """A markdown pipe table (cells as given, ``|`` escaped)."""
    def cell(x) -> str:
        return str(x).replace("|", "\\|")

    lines = ["| " + " | ".join(cell(h) for h in headers) + " |",
             "|" + "|".join("---" for _ in headers) + "|"]
    lines += ["| " + " | ".join(cell(x) for x in r) + " |" for r in rows]
    return "\n".join(lines)


def cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8") as f:
            for line in f:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown CPU"


def machine() -> str:
    return (f"{cpu_model()}, {os.cpu_count()} cores, Python {platform.python_version()} "
            f"({platform.system()} {platform.machine()})")


def command(script_file: str, argv) -> str:
    """``python benchmarks/<script>.py [flags]``: the flags as given, without --docs-dir."""
    args = list(sys.argv[1:] if argv is None else argv)
    kept, skip = [], False
    for a in args:
        if skip:
            skip = False
        elif a == "--docs-dir":
            skip = True
        elif not a.startswith("--docs-dir="):
            kept.append(a)
    name = os.path.basename(script_file)
    return shlex.join(["python", f"benchmarks/{name}"] + kept)


class Report:
    """Prints a benchmark's output; with ``args.docs`` also collects it into its page.

    ``title`` and ``about`` (one paragraph: what it measures and how) head the page;
    :meth:`text`, :meth:`table` and :meth:`heading` print and collect; :meth:`finish`
    writes the page (returns its path, or None without ``--docs``).
    """

    def __init__(self, args, script_file: str, title: str, about: str, argv=None):
        self.docs = bool(getattr(args, "docs", False))
        self.quick = bool(getattr(args, "quick", False))
        self.quick_help = getattr(args, "quick_help", "shorter trials")
        self.docs_dir = getattr(args, "docs_dir", None) or os.path.join(REPO, DOCS_DIR)
        self.stem = os.path.splitext(os.path.basename(script_file))[0]
        self.title, self.about = title, " ".join(about.split())
        self.command = command(script_file, argv)
        self.blocks: list[str] = []
        self.notes: list[str] = []
        self.load_start = os.getloadavg()
        self.t0 = time.perf_counter()

    def text(self, s: str = "") -> None:
        print(s, flush=True)
        if s.strip():
            self.blocks.append(s.strip())

    def heading(self, s: str) -> None:
        print(f"\n**{s}**\n", flush=True)
        self.blocks.append(f"## {s}")

    def table(self, headers, rows) -> None:
        t = md_table(headers, rows)
        print(t + "\n", flush=True)
        self.blocks.append(t)

    def note(self, s: str) -> None:
        """A line of the page's header only (not printed), e.g. what a setting means."""
        self.notes.append(" ".join(s.split()))

    def page(self) -> str:
        load_end = os.getloadavg()
        now = datetime.now(timezone.utc)
        head = [f"# {self.title}", "", self.about, "",
                "Regenerate this page with:", "", "```sh", self.command, "```", ""]
        if self.quick:
            head += [f"This page is from a quick run (`--quick`: {self.quick_help}), not the "
                     f"full benchmark.", ""]
        head += [f"- Date: {now:%Y-%m-%d %H:%M} UTC",
                 f"- Machine: {machine()}",
                 f"- Load average (1 min) at the start and the end: "
                 f"{self.load_start[0]:.2f} and {load_end[0]:.2f} on {os.cpu_count()} cores "
                 f"(other work shares the machine; timing figures depend on it)",
                 f"- Run time: {time.perf_counter() - self.t0:.0f} s"]
        head += [f"- {n}" for n in self.notes]
        return "\n".join(head) + "\n\n" + "\n\n".join(self.blocks) + "\n"

    def finish(self) -> str | None:
        if not self.docs:
            return None
        os.makedirs(self.docs_dir, exist_ok=True)
        path = os.path.join(self.docs_dir, f"{self.stem}.md")
        with open(path, "w", encoding="utf-8") as f:
            f.write(self.page())
        print(f"page: {os.path.relpath(path, REPO) if path.startswith(REPO) else path}")
        return path
