"""Code and docs describe the present: no docstring, comment or manual page names a numbered work period ("session
7", "round 1", "issue 14", "phase 2"). History lives in CHANGELOG.md and git."""

from __future__ import annotations

import re
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
# A numbered work period: the word, one space or hyphen, a number ("Round-1", "issue 14", "Phase 2").
WORK_PERIOD = re.compile(r"\b(session|round|issue|phase)[ -][0-9]+", re.IGNORECASE)
FILES = sorted(
    [
        *(ROOT / "rampmerge").rglob("*.py"),
        *(ROOT / "docs").rglob("*.md"),
        ROOT / "models" / "README.md",
    ]
)


def work_periods(text: str) -> list[str]:
    """``"line: match"`` for every numbered work period in ``text``."""
    return [
        f"{number}: {match.group(0)}"
        for number, line in enumerate(text.splitlines(), start=1)
        for match in WORK_PERIOD.finditer(line)
    ]


def test_work_periods_are_found_in_any_case():
    assert work_periods("x\nShipped until Session 8, see issue 14 and round-1.\nphase 2") == [
        "2: Session 8",
        "2: issue 14",
        "2: round-1",
        "3: phase 2",
    ]
    assert work_periods("one round of 2 seeds, the issue: 3 rounds, phase noise 2 dB, roundtrip 1") == []


def test_the_scanned_files_exist():
    assert any(path.suffix == ".py" for path in FILES) and ROOT / "docs" / "reference.md" in FILES


@pytest.mark.parametrize("path", FILES, ids=lambda path: str(path.relative_to(ROOT)))
def test_no_numbered_work_periods(path: Path):
    hits = work_periods(path.read_text(encoding="utf-8"))
    assert not hits, f"{path.relative_to(ROOT)}: {hits}"
