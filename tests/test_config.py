"""Typed config: paper defaults, TOML loading, errors that name the field."""

from __future__ import annotations

import tomllib
from pathlib import Path

import pytest

from rampmerge.config import ExperimentConfig, config_from_dict, load_config
from rampmerge.config_io import to_mapping
from rampmerge.control.cacc_config import cacc_gains
from rampmerge.errors import ConfigError
from rampmerge.traffic_config import VehicleConfig


def test_defaults_are_the_papers():
    c = ExperimentConfig()
    assert (c.vehicle.length_m, c.vehicle.width_m, c.vehicle.headway_s) == (4.5, 2.0, 1.0)
    assert (c.vehicle.accel_mps2, c.vehicle.decel_mps2, c.vehicle.max_speed_mps) == (3.0, 3.0, 25.0)
    assert c.vehicle.desired_speed_mps == 20.0
    assert (c.traffic.density_min_veh_per_km, c.traffic.density_max_veh_per_km) == (28.0, 35.0)
    assert c.sim.step_length_s == 0.1


def test_cacc_gain_readings():
    sumo = cacc_gains("sumo-defaults", 1.0)
    assert (sumo.gap_gain_gap, sumo.gap_gain_gap_dot) == (0.45, 0.0125)
    assert (sumo.gap_closing_gain_gap, sumo.gap_closing_gain_gap_dot) == (0.005, 0.05)
    assert (sumo.collision_avoidance_gain_gap, sumo.collision_avoidance_gain_gap_dot) == (0.45, 0.05)
    assert sumo.speed_control_gain == -1.0
    literal = cacc_gains("paper-literal", 1.0)
    assert (literal.gap_closing_gain_gap, literal.gap_closing_gain_gap_dot) == (0.45, 0.125)
    assert (literal.gap_gain_gap, literal.gap_gain_gap_dot) == (0.45, 0.05)
    assert (literal.collision_avoidance_gain_gap, literal.collision_avoidance_gain_gap_dot) == (0.005, 0.05)
    assert VehicleConfig(cacc_gain_reading="paper-literal").gains == literal


def test_toml_round_trip(tmp_path):
    import tomli_w

    c = config_from_dict({"traffic": {"density_min_veh_per_km": 20.0}, "sim": {"duration_s": 10}})
    path = tmp_path / "c.toml"
    path.write_text(tomli_w.dumps(to_mapping(c)))
    assert load_config(path) == c
    assert c.sim.duration_s == 10.0 and isinstance(c.sim.duration_s, float)
    assert tomllib.loads(path.read_text())["traffic"]["density_min_veh_per_km"] == 20.0


@pytest.mark.parametrize(
    ("data", "field"),
    [
        ({"traffic": {"density_min_veh_per_km": -1.0}}, "traffic.density_min_veh_per_km"),
        ({"traffic": {"densty": 1.0}}, "traffic.densty"),
        ({"nope": 1}, "nope"),
        ({"sim": {"step_length_s": "fast"}}, "sim.step_length_s"),
        ({"sim": {"collision_action": "teleport"}}, "sim.collision_action"),
        ({"vehicle": {"cacc_gain_reading": "mine"}}, "vehicle.cacc_gain_reading"),
        ({"geometry": {"main_lanes": 1.5}}, "geometry.main_lanes"),
        ({"vehicle": {"desired_speed_mps": 30.0, "max_speed_mps": 35.0}}, "vehicle.desired_speed_mps"),
        ({"traffic": {"main_road": "yes"}}, "traffic.main_road"),
        ({"net_file": "/does/not/exist.net.xml"}, "net_file"),
    ],
)
def test_bad_values_name_field_value_and_allowed(data, field):
    with pytest.raises(ConfigError) as info:
        config_from_dict(data)
    assert info.value.field == field
    assert "allowed" in str(info.value)


def test_load_config_errors(tmp_path):
    with pytest.raises(ConfigError, match="--config"):
        load_config(tmp_path / "missing.toml")
    bad = tmp_path / "bad.toml"
    bad.write_text("[traffic\n")
    with pytest.raises(ConfigError, match="valid TOML"):
        load_config(bad)


def test_digest_is_stable_and_sensitive():
    assert ExperimentConfig().digest() == ExperimentConfig().digest()
    assert ExperimentConfig().digest() != config_from_dict({"sim": {"duration_s": 10.0}}).digest()


def test_v2x_runs_have_a_lower_vehicle_cap_than_ground_truth_runs():
    """The V2X provider keeps state per pair of vehicles: its cap (interferers included) is 2000, not 10 000."""
    from rampmerge.config import MAX_V2X_VEHICLES_PER_RUN
    from rampmerge.traffic_config import MAX_VEHICLES_PER_RUN

    # 3600 veh/h on 2 roads for 1800 s = 3600 vehicles: fine on ground truth, too many for V2X with 40 interferers
    long_inflow = {"traffic": {"mode": "inflow", "inflow_veh_per_h": 3600}, "sim": {"duration_s": 1800}}
    assert MAX_V2X_VEHICLES_PER_RUN < 3600 < MAX_VEHICLES_PER_RUN
    config_from_dict(long_inflow)
    with pytest.raises(ConfigError, match=r"^sim\.duration_s: .*at most 1960 vehicles"):
        config_from_dict({**long_inflow, "beliefs": {"mode": "v2x", "interferers": 40}})


def test_digest_counts_a_named_file_by_its_content(tmp_path):
    """A copy of the same policy elsewhere (a cluster node's) gives the same config hash, an edited one another."""
    from rampmerge.config import config_from_dict

    policy = Path(__file__).resolve().parents[1] / "models" / "ppo_merge.npz"
    for name in ("a", "b", "c"):
        (tmp_path / name).mkdir()
        (tmp_path / name / "p.npz").write_bytes(policy.read_bytes())
    (tmp_path / "c" / "p.npz").write_bytes(policy.read_bytes() + b"\0")

    def digest(folder):
        return config_from_dict({"merge": {"controller": "rl", "policy": str(tmp_path / folder / "p.npz")}}).digest()

    assert digest("a") == digest("b") != digest("c")
