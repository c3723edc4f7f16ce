"""``--set key=value``: overrides read as TOML values, applied over the config file, validated like the file."""

from __future__ import annotations

import tomllib

import pytest

from rampmerge.cli import main
from rampmerge.config import config_from_dict
from rampmerge.config_io import apply_overrides
from rampmerge.errors import ConfigError


def test_values_are_toml_values_and_later_overrides_win():
    data = {"sim": {"duration_s": 40.0, "gui": False}}
    got = apply_overrides(
        data,
        [
            "sim.duration_s=5",
            'beliefs.mode="v2x"',
            "sim.sumo_outputs=['fcd', 'tripinfo']",
            "sim.safety_net=false",
            "sim.duration_s=7.5",
        ],
    )
    assert got == {
        "sim": {"duration_s": 7.5, "gui": False, "sumo_outputs": ["fcd", "tripinfo"], "safety_net": False},
        "beliefs": {"mode": "v2x"},
    }
    assert data == {"sim": {"duration_s": 40.0, "gui": False}}, "the file's table is not changed"
    config = config_from_dict(got)
    assert config.sim.duration_s == 7.5 and config.sim.sumo_outputs == ("fcd", "tripinfo")


def test_a_bare_word_is_a_string():
    assert apply_overrides({}, ["beliefs.mode=v2x"]) == {"beliefs": {"mode": "v2x"}}


@pytest.mark.parametrize("text", ["nokeyvalue", "=5", "sim..duration_s=5", "sim duration=5", "sim.duration_s.x=1"])
def test_malformed_overrides_name_the_flag(text):
    with pytest.raises(ConfigError) as info:
        apply_overrides({"sim": {"duration_s": 1.0}}, [text])
    assert info.value.field == "--set"


@pytest.mark.parametrize(
    ("text", "field"),
    [("sim.bogus=1", "sim.bogus"), ("sim.duration_s=abc", "sim.duration_s"), ("sim.duration_s=0", "sim.duration_s")],
)
def test_bad_keys_and_values_are_refused_like_the_file(text, field):
    with pytest.raises(ConfigError) as info:
        config_from_dict(apply_overrides({}, [text]))
    assert info.value.field == field


def test_run_applies_set_over_the_config_file(tmp_path, capsys):
    config = tmp_path / "c.toml"
    config.write_text("[sim]\nduration_s = 30.0\nsafety_net = false\n")
    out = tmp_path / "run"
    argv = ["run", "--config", str(config), "--seed", "1", "--out", str(out), "--set", "sim.duration_s=0.5"]
    assert main(argv) == 0, capsys.readouterr().err
    saved = tomllib.loads((out / "config.toml").read_text())["sim"]
    assert saved["duration_s"] == 0.5 and saved["safety_net"] is False
