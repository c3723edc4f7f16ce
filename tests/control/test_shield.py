"""Predictive shield: hand-made conflicts, the fallback steering, and the loop case it exists for."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampmerge.control import bicycle, collision
from rampmerge.control.kinematics import Kinematics
from rampmerge.control.shield import ShieldConfig, hold_lane_steer_rad, predicted_conflict

BIKE = bicycle.BicycleConfig()
CFG = ShieldConfig(horizon_s=1.0)


def ego(y=-3.75, v=20.0, phi=0.0):
    return bicycle.BicycleState.of(-100.0, y, v, phi, 0.0)


def test_steering_into_a_vehicle_level_in_the_next_lane_is_a_conflict():
    beside = Kinematics.of([-99.0], [0.0], [20.0], [0.0])  # main-lane vehicle 1 m ahead, same speed
    # 10 degrees held for 1 s at 20 m/s: heading reaches ~0.8 rad, the lateral shift > 3.75 - 1.8 m
    assert predicted_conflict(ego(), 0.0, math.radians(10.0), beside, BIKE, CFG)
    assert not predicted_conflict(ego(), 0.0, 0.0, beside, BIKE, CFG)  # keeping the lane is safe
    far_ahead = Kinematics.of([-60.0], [0.0], [20.0], [0.0])  # 40 m ahead at the same speed: never reached
    assert not predicted_conflict(ego(), 0.0, math.radians(10.0), far_ahead, BIKE, CFG)


def test_constant_velocity_prediction_of_a_slower_leader():
    # same lane, 10 m ahead (rear axles), 15 m/s slower: the 5.5 m of free gap closes in ~0.37 s
    slow = Kinematics.of([-90.0], [-3.75], [5.0], [0.0])
    assert predicted_conflict(ego(), 0.0, 0.0, slow, BIKE, CFG)
    assert not predicted_conflict(ego(), 0.0, 0.0, slow, BIKE, ShieldConfig(horizon_s=0.3))
    assert not predicted_conflict(ego(), 0.0, 0.0, Kinematics.of([], [], [], []), BIKE, CFG)


def test_hold_lane_steer_cancels_the_heading_over_the_heading_time():
    phi, v = 0.05, 20.0
    steer = hold_lane_steer_rad(ego(phi=phi, v=v), BIKE, ShieldConfig(heading_time_s=0.5))
    assert steer == pytest.approx(math.atan(-phi * 4.5 / (v * 0.5)))
    assert v * math.tan(steer) / 4.5 * 0.5 == pytest.approx(-phi)  # yaw rate x time = -Phi
    assert hold_lane_steer_rad(ego(phi=-1.0, v=v), BIKE, CFG) == pytest.approx(math.radians(15.0))  # clipped


@pytest.mark.parametrize("shield", ["none", "predictive"])
def test_shield_prevents_the_side_by_side_collision_in_the_loop(default_net, default_frame, tmp_path, shield):
    """The ramp vehicle reaches P level with a main-road vehicle at the same speed, and the policy steers left
    from the start: without the shield it hits that vehicle's side; with it, it keeps its lane until clear."""
    from test_merge import _write_constant_policy

    from rampmerge.config import config_from_dict
    from rampmerge.nets.geometry import MAIN_ADJUST, RAMP
    from rampmerge.seeding import split_seed
    from rampmerge.sim.loop import run_episode
    from rampmerge.traffic import VehicleSpec

    _write_constant_policy(tmp_path / "p.npz", accel_c=(1.1, 1.1))  # a = 0, delta = 1.36 degrees left, held
    specs = [
        VehicleSpec("ramp.0", "ramp", 0.0, default_frame.first_lane_length_m(RAMP) - 5.0, 20.0),
        VehicleSpec("main.0", "main", 0.0, default_frame.first_lane_length_m(MAIN_ADJUST) - 5.0, 20.0),
    ]
    # SUMO's net on: its bound on commanded deceleration (speed mode 31) keeps the two level. With the net off the
    # virtual platoon's follower (the other one is 1 cm ahead in the projected coordinate) brakes at up to the
    # emergency deceleration and falls back before the steer closes the gap: no side collision to prevent.
    config = config_from_dict({"merge": {"controller": "rl", "policy": str(tmp_path / "p.npz"), "shield": shield},
                               "sim": {"duration_s": 6.0, "safety_net": True}})  # fmt: skip
    result = run_episode(config, split_seed(0), default_net, specs=specs)
    violations = [(e[2], e[4]) for e in result.events if e[1] == "hard_violation"]
    if shield == "none":
        assert violations == [("ramp.0", "collision")] and len(result.collisions) == 1  # SUMO saw it too
        assert result.merge_shielded_steps == {"ramp.0": 0}
    else:
        # no collision; the constant left steer later takes it over the main lane's far edge (a road-edge
        # violation the shield does not guard against)
        assert violations == [("ramp.0", "road_edge")] and result.collisions == []
        assert result.merge_shielded_steps["ramp.0"] > 0


def _conflict_step_by_step(ego_state, accel, steer, others, bike, cfg) -> bool:
    """The check as first written: each step's ego box against every near vehicle's (SAT, no pre-filter)."""
    if len(others) == 0:
        return False
    near = np.hypot(others.x_m - ego_state.x_m[0], others.y_m - ego_state.y_m[0]) <= cfg.range_m
    if not near.any():
        return False
    ox, oy, ov, ophi = others.x_m[near], others.y_m[near], others.speed_mps[near], others.heading_rad[near]
    state = ego_state
    for k in range(1, max(1, round(cfg.horizon_s / bike.step_s)) + 1):
        state = bicycle.step(state, accel, steer, bike)
        cx, cy = bicycle.body_centre_from_rear_axle(state.x_m, state.y_m, state.heading_rad, bike.wheelbase_m)
        ego_box = collision.box_corners(cx, cy, state.heading_rad, bike.length_m, bike.width_m)[0]
        t = k * bike.step_s
        px, py = ox + ov * np.cos(ophi) * t, oy + ov * np.sin(ophi) * t
        qx, qy = bicycle.body_centre_from_rear_axle(px, py, ophi, bike.wheelbase_m)
        if collision.vehicles_collide(ego_box, collision.box_corners(qx, qy, ophi, bike.length_m, bike.width_m)).any():
            return True
    return False


_other = st.tuples(st.floats(-30.0, 30.0), st.floats(-6.0, 2.0), st.floats(0.0, 30.0), st.floats(-0.3, 0.3))


@settings(max_examples=300, deadline=None)
@given(
    st.floats(-6.0, 0.0),
    st.floats(0.0, 30.0),
    st.floats(-0.2, 0.2),
    st.floats(-3.0, 3.0),
    st.floats(-0.3, 0.3),
    st.lists(_other, max_size=6),
    st.sampled_from([0.3, 1.0, 2.0]),
)
def test_the_pre_filtered_check_gives_the_step_by_step_verdict(y, v, phi, accel, steer, others, horizon):
    # the pre-filter (centres within one diagonal) is necessary for an overlap, so it never changes a verdict
    e = bicycle.BicycleState.of(-100.0, y, v, phi, 0.0)
    columns = [[-100.0 + o[0] for o in others], *([o[i] for o in others] for i in (1, 2, 3))]
    kin = Kinematics.of(*columns)
    cfg = ShieldConfig(horizon_s=horizon)
    verdict = predicted_conflict(e, accel, steer, kin, BIKE, cfg)
    assert verdict == _conflict_step_by_step(e, accel, steer, kin, BIKE, cfg)
