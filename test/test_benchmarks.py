"""The benchmark scripts: each has main(argv) with --quick, --docs and --docs-dir; run_all finds
them all; every page of docs/validation names the command that regenerates it; a quick run
writes its page where --docs-dir says, saying it was a quick run."""

import os
import re
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
BENCH = ROOT / "benchmarks"
DOCS = ROOT / "docs" / "validation"
sys.path.insert(0, str(BENCH))

import run_all  # noqa: E402

SCRIPTS = run_all.scripts()


def test_run_all_finds_every_script_and_no_helper():
    on_disk = {p.stem for p in BENCH.glob("*.py")} - run_all.HELPERS
    assert set(SCRIPTS) == on_disk
    assert {"paper_table", "cold_start", "landing_windows", "model_mismatch",
            "soak"} <= set(SCRIPTS)


@pytest.mark.parametrize("stem", SCRIPTS)
def test_main_takes_quick_and_docs(stem, capsys):
    module = run_all.load(stem)
    with pytest.raises(SystemExit) as exit_:
        module.main(["--help"])
    assert exit_.value.code == 0
    help_text = capsys.readouterr().out
    for flag in ("--quick", "--docs", "--docs-dir"):
        assert re.search(rf"{flag}\b", help_text), f"{stem}: no {flag} in its --help"


def test_no_machine_paths_in_benchmarks():
    for path in BENCH.glob("*.py"):
        text = path.read_text(encoding="utf-8")
        assert not re.search(r"/(work|home|Users|tmp)/", text), path.name


def test_every_page_names_its_command():
    pages = [p for p in DOCS.glob("*.md") if p.stem != "index"]
    for page in pages:
        text = page.read_text(encoding="utf-8")
        assert page.stem in SCRIPTS, f"{page.name}: no benchmarks/{page.stem}.py"
        command = rf"^python benchmarks/{page.stem}\.py( .*)? --docs\b"
        assert re.search(command, text, re.MULTILINE), \
            f"{page.name} does not name the command that regenerates it"
        quick = re.search(rf"^python benchmarks/{page.stem}\.py .*--quick", text, re.MULTILINE)
        assert bool(quick) == ("quick run" in text), page.name
    index = (DOCS / "index.md").read_text(encoding="utf-8")
    assert "{toctree}" in index and ":glob:" in index and "make bench-docs" in index


@pytest.mark.slow
def test_quick_run_writes_its_page(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(ROOT)
    rc = run_all.main(["--only", "cold_start", "--quick", "--docs", "--docs-dir",
                       str(tmp_path)])
    out = capsys.readouterr().out
    assert rc == 0, out
    assert re.search(r"- cold_start: [\d.]+ s, ok", out)
    page = (tmp_path / "cold_start.md").read_text(encoding="utf-8")
    assert page.startswith("# Cold start\n")
    assert "\npython benchmarks/cold_start.py --quick --docs\n" in page  # no --docs-dir
    assert "quick run (`--quick`: 2 seeds instead of 6)" in page
    assert "Python " in page and " cores" in page
    node = os.uname().nodename
    assert str(tmp_path) not in page and (len(node) < 4 or node not in page)
    head = r"^\| minute \| T = 0 s \| T = 3 s \| T = 6 s \| T = 9 s \|$"
    tables = re.findall(head, page, re.MULTILINE)
    assert len(tables) == 2  # SS5 and SS6
    rows = re.findall(r"^\| 4-5 \| ([\d.]+) / ", page, re.MULTILINE)
    assert len(rows) == 2 and all(0.0 < float(r) < 0.5 for r in rows)  # minute 4-5 at T = 0


def test_run_all_refuses_an_unknown_benchmark(capsys):
    assert run_all.main(["--only", "no_such_benchmark"]) == 2
    assert "no such benchmark: no_such_benchmark" in capsys.readouterr().err
