"""One scenario description: every consumer reads the ramp's numbers from the config's RampGeometry."""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge.config import config_from_dict
from rampmerge.control import mdp
from rampmerge.envs.kinematic_env import KinematicMergeConfig, KinematicMergeEnv
from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import RampGeometry
from rampmerge.sim.wiring import make_takeover
from rampmerge.v2x.scenarios import MergeScenario, MergeScenarioConfig

OTHER = {"merging_length_m": 150.0, "adjusting_length_m": 120.0, "lane_width_m": 3.0, "ramp_angle_deg": 20.0}


def test_the_takeover_reads_the_experiment_geometry():
    takeover = make_takeover(config_from_dict({"geometry": OTHER}), load_policy=False)
    assert takeover.observation.scales()[:3].tolist() == [150.0, 3.0, 3.0]  # x / L_m, y / R_w
    assert takeover.two_point.lane_change_start_x_m == -150.0  # the target line leaves the lane at P
    assert takeover.two_point.target_y_m([-151.0]).tolist() == [-3.0]
    assert takeover.road.accel_x_range_m == (-150.0 - takeover.merge.ramp_tail_m, 0.0)
    assert takeover.road.accel_band_m == (-4.5, -1.5)
    paper = make_takeover(config_from_dict({}), load_policy=False)
    assert paper.observation.scales()[:3].tolist() == [175.0, 3.75, 3.75]


def test_the_kinematic_test_bed_spawns_at_p_of_its_geometry():
    geometry = RampGeometry(**OTHER)
    env = KinematicMergeEnv(KinematicMergeConfig(n_slots=1, merging_vehicles=1, geometry=geometry))
    obs, valid = env.reset(0)
    assert valid.tolist() == [True]
    assert obs[0, :2].tolist() == pytest.approx([-1.0, -1.0])  # at P on the acceleration-lane centre, normalised
    # a drifting vehicle leaves the 3 m acceleration lane sooner than the paper's 3.75 m one
    assert env.config.road.accel_band_m == (-4.5, -1.5)


def test_the_kinematic_test_bed_refuses_an_observation_of_another_ramp():
    with pytest.raises(
        ConfigError, match=r"^kinematic_env\.observation\.geometry: .* allowed: kinematic_env\.geometry"
    ):
        KinematicMergeConfig(geometry=RampGeometry(**OTHER), observation=mdp.ObservationConfig())


def test_the_scripted_v2x_scenario_reads_the_geometry():
    g = RampGeometry(**OTHER)
    scn = MergeScenario(MergeScenarioConfig(geometry=g, interferers=3), np.random.default_rng(0))
    assert scn.cfg.area_start_x_m == -270.0  # L_a before P
    x0, x1, y0, _ = scn.box
    assert (x0, x1) == (-275.0, -145.0)
    # the scripted ramp spans L_a in x and ends on the acceleration-lane centre (y = -R_w) at P
    ramp_len = 120.0 / np.cos(np.radians(20.0))
    assert y0 == pytest.approx(-3.0 - ramp_len * np.sin(np.radians(20.0)) - 5.0)
    on_ramp = scn.road == 1
    assert on_ramp.any()
    ends = scn._road_xy(np.full((1, scn.n_scenario), ramp_len))
    assert ends[0][0, on_ramp] == pytest.approx(-150.0) and ends[1][0, on_ramp] == pytest.approx(-3.0)
