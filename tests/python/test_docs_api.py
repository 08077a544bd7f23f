"""The documentation covers the package and stays readable (the build itself is `make docs`).

- Every name of `sasc.__all__` has an autodoc entry in docs/api.md, every public function of
  `sasc.plot` has a docstring (api.md documents the module with `automodule :members:`, which shows
  only documented members), and every subcommand of `sasc` has its generated help block.
- Every Markdown table row of README.md and docs/ has as many cells as its header (a "|" in a cell
  must be escaped, or the row shifts).
- README.md stays a front door (at most 150 lines), and its relative links point at files that exist.
"""

from __future__ import annotations

import argparse
import inspect
import re
from pathlib import Path

import sasc
import sasc.cli
import sasc.plot

ROOT = Path(__file__).resolve().parents[2]
API = (ROOT / "docs" / "api.md").read_text(encoding="utf-8")
PAGES = sorted([ROOT / "README.md", *(ROOT / "docs").rglob("*.md")])


def test_every_public_name_is_in_the_api_reference():
    documented = set(re.findall(r"^\.\. auto(?:class|function|data|exception):: sasc\.(\w+)\s*$", API, re.M))
    assert sorted(set(sasc.__all__) - documented) == []
    assert sorted(documented - set(sasc.__all__)) == []  # nothing documented that is not public


def test_the_plot_module_is_documented_whole():
    assert re.search(r"^\.\. automodule:: sasc\.plot\n   :members:$", API, re.M)
    public = [name for name, f in inspect.getmembers(sasc.plot, inspect.isfunction)
              if not name.startswith("_") and f.__module__ == "sasc.plot"]
    assert public and [name for name in public if not inspect.getdoc(getattr(sasc.plot, name))] == []


def test_every_subcommand_has_its_help_in_the_api_reference():
    parser = sasc.cli._parser()
    sub = next(a for a in parser._actions if isinstance(a, argparse._SubParsersAction))
    documented = set(re.findall(r"^```\{sasc-cli\} (\w+)\s*$", API, re.M))
    assert sorted(set(sub.choices) ^ documented) == []
    assert re.search(r"^```\{sasc-cli\}\s*$", API, re.M)  # and `sasc --help` itself


def _cells(row: str) -> int:
    row = row.strip()
    row = row[1:] if row.startswith("|") else row
    row = row[:-1] if row.endswith("|") and not row.endswith("\\|") else row
    return len(re.split(r"(?<!\\)\|", row))


def _prose_lines(path: Path):
    """(line number, text) of the lines outside fenced code blocks."""
    fence = None
    for number, text in enumerate(path.read_text(encoding="utf-8").splitlines(), start=1):
        m = re.match(r"^\s*(`{3,}|~{3,})", text)
        if m and (fence is None or m.group(1)[0] == fence[0] and len(m.group(1)) >= len(fence)):
            fence = m.group(1) if fence is None else None
            continue
        if fence is None:
            yield number, text


def test_every_table_row_has_the_cells_of_its_header():
    bad = []
    for path in PAGES:
        header = None
        lines = list(_prose_lines(path))
        for (number, text), following in zip(lines, lines[1:] + [(0, "")]):
            if not text.lstrip().startswith("|"):
                header = None
                continue
            if header is None:
                if re.match(r"^\s*\|?\s*:?-{3,}", following[1]):
                    header = _cells(text)
                continue
            if _cells(text) != header:
                bad.append(f"{path.relative_to(ROOT)}:{number}: {_cells(text)} cells, the header has {header}")
    assert bad == []


def test_readme_is_a_front_door():
    assert len((ROOT / "README.md").read_text(encoding="utf-8").splitlines()) <= 150


def test_readme_links_point_at_files():
    readme = (ROOT / "README.md").read_text(encoding="utf-8")
    targets = {t.split("#")[0] for t in re.findall(r"\]\(([^)\s]+)\)", readme) if "://" not in t}
    assert targets
    missing = sorted(t for t in targets if t and not (ROOT / t).exists())
    assert missing == []
