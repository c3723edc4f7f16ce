"""Modules stay small: one under rampmerge/ longer than MAX_LINES must be named, with its reason, in the Long
modules table at the end of docs/architecture.md, and no longer than the lines that row allows."""

from __future__ import annotations

import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ARCHITECTURE = (ROOT / "docs" / "architecture.md").read_text()
MAX_LINES = 450


def module_lines(root: Path) -> dict[str, int]:
    """Lines per module under ``root/rampmerge``, keyed by its path relative to ``root`` (as ``wc -l`` counts)."""
    return {
        path.relative_to(root).as_posix(): len(path.read_text(encoding="utf-8").splitlines())
        for path in sorted((root / "rampmerge").rglob("*.py"))
    }


def long_module_rows(text: str) -> dict[str, tuple[int, str]]:
    """``module -> (lines allowed, why)`` from the table under ``## Long modules``."""
    section = text.split("\n## Long modules\n", 1)[1].split("\n## ", 1)[0]
    rows = {}
    for row in section.splitlines():
        match = re.fullmatch(r"\| `([^`]+)` \| (\d+) \| (.*) \|", row)
        if match:
            rows[match.group(1)] = (int(match.group(2)), match.group(3).strip())
    return rows


def test_the_table_parser():
    text = "\n## Long modules\n\n| module | lines | why |\n|---|---|---|\n| `rampmerge/a.py` | 500 | one job |\n"
    assert long_module_rows(text + "\n## Next\n| `rampmerge/b.py` | 9 | x |\n") == {"rampmerge/a.py": (500, "one job")}


def test_the_table_exists_and_every_row_says_why():
    rows = long_module_rows(ARCHITECTURE)
    assert rows
    assert all(why for _, why in rows.values()), rows


def test_every_long_module_is_named_with_its_reason():
    rows = long_module_rows(ARCHITECTURE)
    too_long = {
        module: lines
        for module, lines in module_lines(ROOT).items()
        if lines > MAX_LINES and lines > rows.get(module, (MAX_LINES, ""))[0]
    }
    assert not too_long, f"above {MAX_LINES} lines and not in docs/architecture.md's Long modules: {too_long}"


def test_every_row_names_a_long_module():
    lines = module_lines(ROOT)
    stale = [module for module in long_module_rows(ARCHITECTURE) if lines.get(module, 0) <= MAX_LINES]
    assert not stale, f"in docs/architecture.md's Long modules but missing or at most {MAX_LINES} lines: {stale}"
