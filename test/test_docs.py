"""The documentation: README.md is a front page, the node pages' parameter tables are written
from the parameter specs, and no product text speaks of how the software was made."""

import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
README_MAX_LINES = 200
#: product text: the front page, the site, the package, the benchmarks, the scripts
SCANNED = ["README.md", "ARCHITECTURE.md", "CHANGELOG.rst", "bags/README.md", "data/README.md",
           "docs", "ship_motion_predictor", "benchmarks", "scripts", "test"]
SUFFIXES = {".md", ".rst", ".py", ".yaml", ".txt", ".html", ".js", ".css", ".cfg", ".toml"}
SKIPPED = ("_build", "vendor", "__pycache__")
#: "issue 9", "issues 8, 10", "issue #3", "session" (not the ``start_new_session`` argument nor
#: pytest's ``scope="session"``)
HISTORY = re.compile(r"\bissues?\s*#?\s*\d|\bsessions?\b(?!\")", re.IGNORECASE)
#: this file: it names the words it looks for
SELF = Path(__file__).resolve()


def product_files():
    for name in SCANNED:
        path = ROOT / name
        if path.is_file():
            yield path
        elif path.is_dir():
            for f in sorted(path.rglob("*")):
                if f.is_file() and f.suffix in SUFFIXES and f.resolve() != SELF \
                        and not any(part in SKIPPED for part in f.relative_to(ROOT).parts):
                    yield f


def history_mentions(paths):
    """``file:line: text`` for every line that names an issue number or a session."""
    found = []
    for path in paths:
        for n, line in enumerate(path.read_text(errors="replace").splitlines(), 1):
            if HISTORY.search(line):
                found.append(f"{path.relative_to(ROOT)}:{n}: {line.strip()[:100]}")
    return found


def test_history_pattern_catches_issue_numbers_and_sessions_only():
    lines = ["issue 11 asks", "Issues 8, 10", "issue #3", "this Session", "start_new_session=True",
             "an issue with the probe", "sessionless", '@pytest.fixture(scope="session")']
    assert [ln for ln in lines if HISTORY.search(ln)] == lines[:4]


def test_no_product_text_speaks_of_issues_or_sessions():
    found = history_mentions(product_files())
    assert not found, "how the software was made, in product text:\n" + "\n".join(found)


def test_readme_is_a_front_page():
    n = len((ROOT / "README.md").read_text().splitlines())
    assert n <= README_MAX_LINES, f"README.md has {n} lines (at most {README_MAX_LINES})"


def test_node_parameter_tables_are_written_from_the_parameter_specs():
    r = subprocess.run([sys.executable, str(ROOT / "scripts" / "write_docs.py"), "--check"],
                       check=False, capture_output=True, text=True)
    assert r.returncode == 0, r.stdout + r.stderr


def test_every_node_page_includes_its_parameter_table():
    for table in sorted((ROOT / "docs" / "nodes").glob("_params_*.md")):
        node = table.stem.removeprefix("_params_")
        page = ROOT / "docs" / "nodes" / f"{node}.md"
        assert page.is_file(), f"no page for {node}"
        assert f"{table.name}" in page.read_text(), f"{page.name} does not include {table.name}"


def test_readme_links_point_at_files_of_the_checkout():
    text = (ROOT / "README.md").read_text()
    links = re.findall(r"\]\(([^)#\s]+)(?:#[^)]*)?\)", text)
    assert links, "README.md links nowhere"
    missing = [t for t in links if "://" not in t and not (ROOT / t).exists()]
    assert not missing, f"README.md links to missing files: {missing}"
