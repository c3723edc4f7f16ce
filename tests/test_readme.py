"""The README stays true: every config field and every output column is documented there."""

from __future__ import annotations

import dataclasses
from pathlib import Path

from rampmerge.config import ExperimentConfig
from rampmerge.sim.loop import EVENT_COLUMNS, TRAJECTORY_COLUMNS
from rampmerge.sim.runner import MERGE_COLUMNS
from rampmerge.sim.summary import SUMMARY_COLUMNS

README = (Path(__file__).resolve().parents[1] / "README.md").read_text()


def config_fields(obj, prefix=""):
    for f in dataclasses.fields(obj):
        value = getattr(obj, f.name)
        if dataclasses.is_dataclass(value):
            yield from config_fields(value, f"{prefix}{f.name}.")
        else:
            yield prefix + f.name


def test_config_fields_walk_nested_sections():
    names = list(config_fields(ExperimentConfig()))
    assert "traffic.mode" in names and "sim.safety_net" in names and "net_file" in names


def test_every_config_field_is_in_the_readme():
    missing = [name for name in config_fields(ExperimentConfig()) if f"`{name}`" not in README]
    assert not missing, missing


def test_every_output_column_is_in_the_readme():
    missing = [c for c in (*TRAJECTORY_COLUMNS, *SUMMARY_COLUMNS, *MERGE_COLUMNS) if f"`{c}`" not in README]
    assert not missing, missing
    assert f"`{', '.join(EVENT_COLUMNS)}`" in README


def test_readme_gives_the_two_commands():
    assert "make demo" in README and "make test" in README
