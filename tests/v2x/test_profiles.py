"""The authors' platform as a profile (rampmerge/v2x/profiles.py): the switch catalogue is the one source, every
key it names is a real field, the profile expands where configs are read, and explicit keys win."""

from __future__ import annotations

import pytest

from rampmerge.config import config_from_dict
from rampmerge.config_io import from_mapping, to_mapping
from rampmerge.errors import ConfigError
from rampmerge.studies.aoi_merge import validate_run
from rampmerge.v2x.config import SidelinkConfig
from rampmerge.v2x.profiles import SWITCH_NAMES, SWITCHES, expand_run, study_switches, switches_of


def _get(mapping: dict, dotted: str):
    """A dotted key of a resolved config; None where the resolved mapping leaves a None field out."""
    node = mapping
    for part in dotted.split("."):
        node = node.get(part) if isinstance(node, dict) else None
    return node


def _plain(value):
    return list(value) if isinstance(value, tuple) else value


def test_every_switch_value_reaches_the_resolved_run_config():
    """Each switch's keys exist in the v2x-merge run config and take the switch's value there (a misspelt key or a
    field a helper renamed fails here)."""
    for sw in SWITCHES:
        resolved = validate_run({"v2x": {"switches": [sw.name]}})
        for key, value in sw.values:
            assert _get(resolved, key) == _plain(value), (sw.name, key)


def test_no_switch_is_a_default():
    """A switch that equals the default would make the per-switch study compare a config with itself."""
    default = validate_run({})
    for sw in SWITCHES:
        assert any(_get(default, k) != _plain(v) for k, v in sw.values), sw.name


def test_profile_is_every_switch_and_explicit_keys_win():
    profile = validate_run({"v2x": {"profile": "paper-platform"}})
    every = validate_run({"v2x": {"switches": list(SWITCH_NAMES)}})
    assert {k: v for k, v in profile.items() if k != "v2x"} == {k: v for k, v in every.items() if k != "v2x"}
    for sw in SWITCHES:
        for key, value in sw.values:
            assert _get(profile, key) == _plain(value)
    # one switch undone by its key at the default: the rest stay
    undone = validate_run({"v2x": {"profile": "paper-platform", "mac": {"half_duplex_exclusion": True}}})
    assert undone["v2x"]["mac"]["half_duplex_exclusion"] is True
    assert undone["v2x"]["mac"]["sensing"] == "last-period"


def test_resolved_config_loads_back_to_itself():
    cfg = from_mapping(SidelinkConfig, {"profile": "paper-platform"})
    assert cfg.profile == "paper-platform"
    assert cfg.mac.half_duplex_exclusion is False
    assert from_mapping(SidelinkConfig, to_mapping(cfg)) == cfg
    assert from_mapping(SidelinkConfig, {}) == SidelinkConfig()


def test_sumo_run_takes_the_sidelink_switches_and_refuses_study_ones():
    cfg = config_from_dict({"v2x": {"profile": "paper-platform"}})
    assert cfg.v2x.reception.sinr_gain_db == pytest.approx(6.0206)
    assert cfg.v2x.mac.reselection_trigger == "counter-expiry"
    with pytest.raises(ConfigError) as exc:
        config_from_dict({"v2x": {"switches": ["no-step-5", "truth-neighbours"]}})
    assert exc.value.field == "v2x.switches" and "truth-neighbours" in str(exc.value)


@pytest.mark.parametrize(
    ("v2x", "field"),
    [
        ({"profile": "ns3"}, "v2x.profile"),
        ({"switches": ["no-such-switch"]}, "v2x.switches"),
        ({"switches": "no-step-5"}, "v2x.switches"),
        ({"switches": ["no-step-5", "no-step-5"]}, "v2x.switches"),
    ],
)
def test_bad_profile_or_switch_is_one_line_naming_the_field(v2x, field):
    with pytest.raises(ConfigError) as exc:
        validate_run({"v2x": v2x})
    assert exc.value.field == field
    assert "\n" not in str(exc.value)


def test_catalogue_helpers():
    assert [s.name for s in switches_of("paper-platform", [])] == list(SWITCH_NAMES)
    assert switches_of("3gpp", []) == ()
    assert [s.name for s in switches_of("3gpp", ["mcs20", "no-step-5"])] == ["no-step-5", "mcs20"]  # catalogue order
    assert set(study_switches(SWITCH_NAMES)) == {
        "inclusive-thresholds",
        "truth-neighbours",
        "authors-interferers",
        "authors-traffic",
    }
    assert expand_run({"interferers": 20})["interferers"] == 20  # no profile: unchanged
