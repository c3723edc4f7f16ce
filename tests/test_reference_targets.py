"""docs/reference.md names the make targets and install extras that exist: every Makefile target has a row in its
Make targets table and every row names a target; `make setup` installs every extra of pyproject.toml, and the
reference and the README say which; every extra the reference names exists."""

from __future__ import annotations

import re
import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
MAKEFILE = (ROOT / "Makefile").read_text()
REFERENCE = (ROOT / "docs" / "reference.md").read_text()
README = (ROOT / "README.md").read_text()
EXTRAS = set(tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]["optional-dependencies"])
# An editable or plain install with extras, as written in a pip command: `.[dev,rl]`, `'.[dev,rl]'`.
INSTALL_EXTRAS = re.compile(r"\.\[([a-z0-9_,-]+)\]")


def make_targets(makefile: str) -> set[str]:
    """The targets a user can name: rule heads at the start of a line, not variables, not pattern or file rules."""
    heads = re.findall(r"(?m)^([a-z][a-z0-9-]*)\s*:(?!=)", makefile)
    return set(heads)


def phony_targets(makefile: str) -> set[str]:
    return set(re.search(r"(?m)^\.PHONY:(.*)$", makefile).group(1).split())


def documented_targets(reference: str) -> set[str]:
    """Every backticked name in the first column of the Make targets table (`make X` / `Y` / ...)."""
    section = reference.split("\n## Make targets\n", 1)[1].split("\n## ", 1)[0]
    targets = set()
    for row in section.splitlines():
        if row.startswith("| `"):
            first_column = row.split("|")[1]
            targets |= {name.removeprefix("make ") for name in re.findall(r"`([^`]+)`", first_column)}
    return targets


def setup_extras(makefile: str) -> set[str]:
    """The extras of the pip install that the `make setup` stamp rule runs."""
    recipe = makefile.split("\n$(STAMP):", 1)[1].split("\n\n", 1)[0]
    (extras,) = INSTALL_EXTRAS.findall(recipe)
    return set(extras.split(","))


def test_parsers_on_a_small_makefile():
    text = ".PHONY: a b-c\nX ?= 1\nY := 2\n$(STAMP): f\n\tpip install -e '.[dev,rl]'\n\na: $(STAMP)  ## x\nb-c: a\n"
    assert make_targets(text) == {"a", "b-c"} == phony_targets(text)
    assert setup_extras(text) == {"dev", "rl"}
    assert documented_targets("\n## Make targets\n\n| `make a` / `b-c` | x |\n\n## Next\n| `make z` |") == {"a", "b-c"}


def test_every_target_is_phony_and_every_phony_target_exists():
    assert make_targets(MAKEFILE) == phony_targets(MAKEFILE)


def test_every_make_target_is_documented_and_every_documented_target_exists():
    targets, documented = make_targets(MAKEFILE), documented_targets(REFERENCE)
    assert not targets - documented, f"undocumented in docs/reference.md: {sorted(targets - documented)}"
    assert not documented - targets, f"not in the Makefile: {sorted(documented - targets)}"


def test_make_setup_installs_every_extra():
    assert setup_extras(MAKEFILE) == EXTRAS


def test_the_reference_and_the_readme_name_what_make_setup_installs():
    setup_row = next(row for row in REFERENCE.splitlines() if row.startswith("| `make setup` |"))
    (extras,) = INSTALL_EXTRAS.findall(setup_row)
    assert set(extras.split(",")) == setup_extras(MAKEFILE)
    readme_installs = [set(found.split(",")) for found in INSTALL_EXTRAS.findall(README)]
    assert setup_extras(MAKEFILE) in readme_installs


def test_every_extra_the_reference_names_exists():
    named = {extra for found in INSTALL_EXTRAS.findall(REFERENCE) for extra in found.split(",")}
    named |= set(re.findall(r"the `([a-z0-9_-]+)` extra", REFERENCE))
    named |= set(re.findall(r"`\.\[([a-z0-9_-]+)\]`", REFERENCE))
    assert named and not named - EXTRAS, sorted(named - EXTRAS)
