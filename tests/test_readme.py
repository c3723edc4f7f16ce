"""The docs stay true: every config field and every output column is documented in docs/reference.md; the README
gives the quick path (the two commands, the command line) in at most 150 lines; relative links resolve."""

from __future__ import annotations

import dataclasses
import re
from pathlib import Path

import pytest

from rampmerge.config import ExperimentConfig
from rampmerge.sim.loop import EVENT_COLUMNS, TRAJECTORY_COLUMNS
from rampmerge.sim.runner import MERGE_COLUMNS
from rampmerge.sim.summary import SUMMARY_COLUMNS

ROOT = Path(__file__).resolve().parents[1]
README = (ROOT / "README.md").read_text()
REFERENCE = (ROOT / "docs" / "reference.md").read_text()
LINKED = ("README.md", "docs/reference.md", "docs/results.md")


def config_fields(obj, prefix=""):
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from config_fields(value, f"{prefix}{f.name}.")
        else:
            yield prefix + f.name


def table_rows(text: str, heading: str) -> list[str]:
    """The rows of the first table under ``## heading``, which must be one table (no blank line inside)."""
    section = text.split(f"\n## {heading}\n", 1)[1].split("\n## ", 1)[0]
    start = section.index("\n| ")
    rows = []
    for line in section[start + 1 :].splitlines():
        if not line.startswith("|"):
            break
        rows.append(line)
    return rows


def test_config_fields_walk_nested_sections():
    names = list(config_fields(ExperimentConfig()))
    assert "traffic.mode" in names and "sim.safety_net" in names and "net_file" in names


def test_every_config_field_is_in_the_one_configuration_table():
    table = "\n".join(table_rows(REFERENCE, "Configuration"))
    missing = [name for name in config_fields(ExperimentConfig()) if f"`{name}`" not in table]
    assert not missing, missing


def test_every_output_column_is_in_the_reference():
    missing = [c for c in (*TRAJECTORY_COLUMNS, *SUMMARY_COLUMNS, *MERGE_COLUMNS) if f"`{c}`" not in REFERENCE]
    assert not missing, missing
    assert f"`{', '.join(EVENT_COLUMNS)}`" in REFERENCE


def test_readme_is_the_short_quick_path():
    assert README.count("\n") <= 150
    assert "make demo" in README and "make test" in README
    block = README.split("\n## Command line\n", 1)[1].split("```", 2)[1]
    for command in ("run", "sweep", "evaluate", "train", "v2x pdr", "plot", "compare"):
        assert f"rampmerge {command}" in block, command
    assert "docs/reference.md" in README and "docs/results.md" in README


def _slug(heading: str) -> str:
    """GitHub's anchor of a heading: lower case, punctuation dropped, spaces to hyphens."""
    return re.sub(r"[^\w\- ]", "", heading.strip().lower()).replace(" ", "-")


@pytest.mark.parametrize("name", LINKED)
def test_relative_links_and_anchors_resolve(name: str):
    path = ROOT / name
    for target in re.findall(r"\]\(([^)\s]+)\)", path.read_text()):
        if re.match(r"[a-z]+:", target):
            continue
        file_part, _, anchor = target.partition("#")
        linked = (path.parent / file_part).resolve() if file_part else path
        assert linked.exists(), f"{name}: {target}"
        if anchor:
            headings = re.findall(r"(?m)^#+ (.*)$", linked.read_text())
            assert anchor in {_slug(h) for h in headings}, f"{name}: {target}"


def test_licence_and_citation():
    assert (ROOT / "LICENSE").read_text().startswith("Eclipse Public License - v 2.0")
    citation = (ROOT / "CITATION.cff").read_text()
    assert "cff-version: 1.2.0" in citation and "preferred-citation:" in citation
    assert "PPO-Based Vehicle Control for Ramp Merging Scheme Assisted by Enhanced C-V2X" in citation
