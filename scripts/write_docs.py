#!/usr/bin/env python3
"""Write docs/nodes/_params_<node>.md, the parameter table of each node page, from the nodes'
parameter specs (the same specs write_config.py turns into config/<node>.yaml); ``--check``
exits 1 if a table differs (test/test_docs.py runs it)."""

from __future__ import annotations

import json
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from write_config import NODES, ROOT, number, specs, sync

TABLES = ROOT / "docs" / "nodes"


def _cell(text: str) -> str:
    """Markdown-safe table cell text."""
    return text.replace("|", "\\|").replace("*", "\\*").replace("<", "&lt;")


def _default(v) -> str:
    if v == []:
        return "unset"
    if isinstance(v, bool):
        return "`true`" if v else "`false`"
    if isinstance(v, str):
        return f"`{json.dumps(v)}`"
    text = number(v)
    if isinstance(v, float) and not any(c in text for c in ".en"):
        text += ".0"  # a float parameter: give it as one
    return f"`{text}`"


def _allowed(p) -> str:
    if p.choices:
        return ", ".join(f"`{c}`" for c in p.choices)
    if p.range is not None:
        return f"[{number(p.range[0])}, {number(p.range[1])}]"
    return ""


def render(node: str, params) -> str:
    note = (f"<!-- written by scripts/write_docs.py from the parameter specs of {node}; "
            "do not edit -->")
    lines = [note, "",
             "| parameter | default | unit | allowed | changes | meaning |",
             "|---|---|---|---|---|---|"]
    for p in params:
        lines.append(f"| `{p.name}` | {_default(p.default)} | {_cell(p.unit)} | {_allowed(p)} | "
                     f"{'start-up only' if p.read_only else 'live'} | {_cell(p.description)} |")
    return "\n".join(lines) + "\n"


def main(argv=None) -> int:
    texts = {TABLES / f"_params_{node}.md": render(node, specs(node)) for node in NODES}
    return sync(texts, argv, "docs parameter tables", "scripts/write_docs.py")


if __name__ == "__main__":
    sys.exit(main())
