"""The merge controllers as pure functions of (ego, beliefs), picked by name; and the shields on the RL action."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

from rampmerge.beliefs.state import BeliefSet
from rampmerge.config import config_from_dict
from rampmerge.control import bicycle, shield, two_point
from rampmerge.control.controller_registry import (
    BUILTIN_CONTROLLERS,
    controller_factory,
    is_controller,
    register_controller,
    unregister_controller,
)
from rampmerge.control.controllers.cacc_tp import CaccTpController, cacc_tp_controller
from rampmerge.control.controllers.command import MergeEgo
from rampmerge.control.controllers.rl import RlController, rl_controller
from rampmerge.control.controllers.shields import SHIELD_MODES, BackupShield, NoShield, PredictiveShield
from rampmerge.control.kinematics import Kinematics
from rampmerge.control.takeover import MergeControl
from rampmerge.errors import ConfigError
from rampmerge.sim.wiring import takeover_setup

NO_ONE = BeliefSet.of([], at_s=0.0)


def _control(merge: dict) -> MergeControl:
    return MergeControl(takeover_setup(config_from_dict({"merge": merge})))


def _ego(control: MergeControl, y_m: float = -3.2, heading: float = 0.02, action=None) -> MergeEgo:
    mv = control.start("r0", 0.0, -170.0, y_m, 15.0, heading)
    return MergeEgo(mv.vehicle_id, mv.state, mv.tp, 0.7, action)


def test_every_builtin_name_resolves_to_its_factory():
    assert controller_factory("cacc-tp") is cacc_tp_controller and controller_factory("rl") is rl_controller
    assert set(BUILTIN_CONTROLLERS) == {"cacc-tp", "rl"} and is_controller("sumo-lc")
    with pytest.raises(ConfigError, match=r"merge\.controller"):
        controller_factory("sumo-lc")  # no takeover: no controller
    with pytest.raises(ConfigError, match=r"merge\.controller"):
        register_controller("rl", rl_controller)


def test_a_registered_callable_is_found_by_name():
    register_controller("again", cacc_tp_controller)
    try:
        assert controller_factory("again") is cacc_tp_controller and is_controller("again")
    finally:
        unregister_controller("again")
    assert not is_controller("again")


def test_cacc_tp_is_the_two_point_model_with_cacc_acceleration():
    control = _control({"controller": "cacc-tp"})
    ego = _ego(control)
    cmd = control.controller("cacc-tp")(ego, NO_ONE)
    assert isinstance(control.controller("cacc-tp"), CaccTpController)
    steer, tp = two_point.steer(ego.two_point, ego.state.x_m, ego.state.y_m, ego.state.heading_rad,
                                control.merge.wheelbase_m, control.two_point)  # fmt: skip
    assert cmd.accel_mps2 == 0.7 and cmd.steer_rad == float(steer[0]) and cmd.model == control.bicycle
    assert cmd.two_point == tp and not cmd.shielded


def test_rl_with_an_external_action_and_no_shield_passes_it_through():
    control = MergeControl(takeover_setup(config_from_dict({"merge": {"controller": "rl", "policy": "x.npz"}})))
    rl = control.controller("rl")
    assert isinstance(rl, RlController) and isinstance(rl.shield, NoShield)
    cmd = rl(_ego(control, action=(1.5, 0.01)), NO_ONE)
    assert (cmd.accel_mps2, cmd.steer_rad, cmd.two_point, cmd.shielded) == (1.5, 0.01, None, False)
    lateral = dataclasses.replace(rl, lateral_only=True)
    assert lateral(_ego(control, action=(1.5, 0.01)), NO_ONE).accel_mps2 == 0.7  # CACC's a


@pytest.mark.parametrize(("name", "kind"), [("none", NoShield), ("predictive", PredictiveShield),
                                            ("backup", BackupShield)])  # fmt: skip
def test_the_shield_is_picked_by_merge_shield(name, kind):
    control = _control({"controller": "rl", "policy": "x.npz", "shield": name})
    assert isinstance(control.controller("rl").shield, kind) and set(SHIELD_MODES) == {"none", "predictive", "backup"}


def test_the_predictive_shield_replaces_a_conflicting_action_by_cacc_and_lane_keeping():
    bike = bicycle.BicycleConfig()
    cfg = shield.ShieldConfig(horizon_s=1.0)
    guard = PredictiveShield(bike, cfg)
    ego = bicycle.BicycleState.of(-100.0, -3.75, 20.0, 0.0, 0.0)
    beside = Kinematics.of([-99.0], [0.0], [20.0], [0.0])
    cmd = guard(ego, 0.0, math.radians(10.0), beside, 0.4)
    assert cmd.shielded and cmd.accel_mps2 == 0.4 and cmd.steer_rad == shield.hold_lane_steer_rad(ego, bike, cfg)
    assert not guard(ego, 0.0, 0.0, beside, 0.4).shielded


def test_the_backup_shield_brakes_on_its_own_bicycle_model():
    bike = bicycle.BicycleConfig()
    cfg = shield.BackupConfig()
    road = takeover_setup(config_from_dict({})).road
    guard = BackupShield(bike, cfg, road)
    ego = bicycle.BicycleState.of(-150.0, 0.0, 15.0, 0.0, 0.0)
    leader = Kinematics.of(np.array([-150.0 + 8.0]), np.array([0.0]), np.array([5.0]), np.array([0.0]))
    cmd = guard(ego, 2.0, 0.0, leader, None)
    assert cmd.shielded and cmd.accel_mps2 == -cfg.decel_mps2 and cmd.model == shield.backup_bicycle(bike, cfg)
