"""Backup shield (merge.shield = "backup"): hand-computed rear-end, road-edge and AoI cases, the reachability
filter against the unfiltered check, the float rollout against the bicycle model, bad values, and a SUMO episode."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from rampmerge.config import ExperimentConfig, config_from_dict
from rampmerge.control import bicycle, collision
from rampmerge.control.kinematics import Kinematics
from rampmerge.control.merge_config import MergeConfig
from rampmerge.control.shield import (
    BackupConfig,
    BackupVerdict,
    ShieldConfig,
    backup_bicycle,
    backup_verdict,
    follower_in_lane,
    hold_lane_steer_rad,
    predicted_conflict,
    predicted_run_m,
    rollout,
)
from rampmerge.errors import ConfigError

BIKE = bicycle.BicycleConfig()  # the paper's: a in [-3, 3] m/s^2, 15 degrees, dT = 0.1 s, L = l = 4.5 m, W = 2 m
ROAD = collision.RoadArea()  # one main lane (y in [-1.875, 1.875]), the acceleration lane for x in [-180, 0]
CFG = BackupConfig()  # 3 s, 4.5 m/s^2
NOBODY = Kinematics.of([], [], [], [])


def ego(x=-150.0, y=0.0, v=15.0, phi=0.0, steer=0.0):
    return bicycle.BicycleState.of(x, y, v, phi, steer)


def leader(ahead_m, v=5.0, age_s=0.0, x=-150.0, y=0.0):
    return Kinematics.of([x + ahead_m], [y], [v], [0.0], [age_s])


# -- (a) rear-end ----------------------------------------------------------------------------------------------
# Ego at 15 m/s, a slower leader at 5 m/s in its lane, the policy asks a = +1 m/s^2, delta = 0. Rear axles d apart
# leave d - 4.5 m of free gap (L = l). By hand, Euler steps of 0.1 s (positions move with the speed before the
# update):
# * predictive shield, (a, delta) held 1 s: the ego covers sum_k (15 + 0.1 k) 0.1 = 15.45 m, the leader 5 m: it
#   closes 10.45 m, less than the gap for every d >= 15 m, so it says safe;
# * backup shield: the policy's step closes (15 - 5) 0.1 = 1.0 m and leaves v = 15.1; braking at b then closes
#   sum_j max(0, 10.1 - b 0.1 j) 0.1 until the speeds match (within the 2.9 s left):
#   b = 4.5: 0.1 (23 x 10.1 - 0.45 x 253) = 11.85 m, 12.85 m in all;  b = 3.0: 0.1 (29 x 10.1 - 0.3 x 406) =
#   17.11 m, 18.11 m in all (the speeds do not match within the horizon: it is the stopping distance that counts).
# * the backup from now (no policy step): b = 4.5 closes 0.1 (23 x 10 - 0.45 x 253) = 11.62 m.


def test_rear_end_caught_by_the_backup_but_not_by_the_1_s_look_ahead():
    # d = 17 m: 12.5 m of gap; 12.85 m closed after the policy's step, 11.62 m by braking now
    slow = leader(17.0)
    assert not predicted_conflict(ego(), 1.0, 0.0, slow, BIKE, ShieldConfig(horizon_s=1.0))
    verdict = backup_verdict(ego(), 1.0, 0.0, slow, ROAD, BIKE, CFG)
    assert not verdict.action_safe and verdict.backup_safe and verdict.checked == 1
    assert verdict.applies_backup
    # 10 m behind the slow leader even braking now hits it: the backup still applies (it lowers the impact speed)
    doomed = backup_verdict(ego(), 1.0, 0.0, leader(10.0), ROAD, BIKE, CFG)
    assert not doomed.backup_safe and not doomed.backup_leaves_road and doomed.applies_backup
    # coasting (a = 0) closes 1.0 + 11.62 m > 12.5 m: still unsafe; braking at -3 leaves 14.7 m/s and closes
    # 1.0 + 0.1 (22 x 9.7 - 0.45 x 231) = 11.95 m: safe
    assert not backup_verdict(ego(), 0.0, 0.0, slow, ROAD, BIKE, CFG).action_safe
    assert backup_verdict(ego(), -3.0, 0.0, slow, ROAD, BIKE, CFG).action_safe


def test_rear_end_at_20_m_depends_on_the_backup_deceleration():
    # d = 20 m, 15.5 m of gap: 12.85 m closed at 4.5 m/s^2 (safe), 18.11 m at the policy's own 3.0 (unsafe)
    slow = leader(20.0)
    assert not predicted_conflict(ego(), 1.0, 0.0, slow, BIKE, ShieldConfig(horizon_s=1.0))
    assert backup_verdict(ego(), 1.0, 0.0, slow, ROAD, BIKE, CFG).action_safe
    soft = BackupConfig(decel_mps2=3.0)
    assert not backup_verdict(ego(), 1.0, 0.0, slow, ROAD, BIKE, soft).action_safe


def test_a_shorter_horizon_misses_the_rear_end_case():
    # 1 s of backup closes 1.0 + sum_{j<9} (10.1 - 0.45 j) 0.1 = 1.0 + 7.47 m < 12.5 m: the horizon must cover the
    # braking, which is why the issue asks for >= 3 s
    assert backup_verdict(ego(), 1.0, 0.0, leader(17.0), ROAD, BIKE, BackupConfig(horizon_s=1.0)).action_safe


# -- (b) no intervention on a free road --------------------------------------------------------------------------


def test_free_road_and_keeping_the_lane_beside_a_vehicle_are_safe():
    assert backup_verdict(ego(v=20.0), 1.0, 0.0, NOBODY, ROAD, BIKE, CFG) == BackupVerdict(True, True, 0)
    on_ramp = ego(x=-150.0, y=-3.75, v=20.0)
    beside = Kinematics.of([-149.0], [0.0], [20.0], [0.0])  # main lane, level, same speed
    assert backup_verdict(on_ramp, 0.0, 0.0, beside, ROAD, BIKE, CFG).action_safe
    # one step of 10 degrees from a straight heading is still safe: the backup takes the 4.5 degrees it adds out
    # within 0.5 s, moving the ego ~0.4 m of its 1.75 m lateral clearance, and falls back behind the other
    assert backup_verdict(on_ramp, 0.0, math.radians(10.0), beside, ROAD, BIKE, CFG).action_safe
    # 0.75 m from the lane line with 0.1 rad towards it, only steering right hard leaves the backup room
    closing = ego(x=-150.0, y=-3.0, v=20.0, phi=0.1)
    assert not backup_verdict(closing, 0.0, 0.0, beside, ROAD, BIKE, CFG).action_safe
    assert backup_verdict(closing, 0.0, math.radians(-15.0), beside, ROAD, BIKE, CFG).action_safe


def test_a_follower_in_the_lane_is_not_checked_but_one_in_the_next_lane_is():
    # a follower 8 m behind at 20 m/s would hit the braking ego under constant velocity: its distance is its own
    behind = Kinematics.of([-158.0], [0.0], [20.0], [0.0])
    assert follower_in_lane(ego(), behind, BIKE, ROAD.geometry.lane_width_m).tolist() == [True]
    assert backup_verdict(ego(v=15.0), 0.0, 0.0, behind, ROAD, BIKE, CFG) == BackupVerdict(True, True, 0)
    # the ramp below the acceleration lane counts as that lane (a vehicle still on the ramp's curve follows it)
    on_curve = Kinematics.of([-166.0], [-7.0], [9.0], [0.17])
    assert follower_in_lane(ego(y=-3.75), on_curve, BIKE, ROAD.geometry.lane_width_m).tolist() == [True]
    # the same vehicle in the main lane while the ego is on the acceleration lane stays checked (a cut-in)
    assert follower_in_lane(ego(y=-3.75), behind, BIKE, ROAD.geometry.lane_width_m).tolist() == [False]


# -- (c) road edges ---------------------------------------------------------------------------------------------


def test_steering_off_the_road_is_unsafe_and_the_predictive_shield_does_not_see_it():
    # main lane centre, heading 0.1 rad left at 20 m/s, the policy asks 15 degrees more: the step turns the ego to
    # 0.219 rad, and taking that heading out over 0.5 s carries the body past the left edge (y = 1.875 m)
    e = ego(y=0.0, v=20.0, phi=0.1)
    assert not backup_verdict(e, 0.0, math.radians(15.0), NOBODY, ROAD, BIKE, CFG).action_safe
    assert not predicted_conflict(e, 0.0, math.radians(15.0), NOBODY, BIKE, ShieldConfig())
    # steering back right is safe: the backup only has 0.1 - 0.12 rad left to take out
    assert backup_verdict(e, 0.0, math.radians(-15.0), NOBODY, ROAD, BIKE, CFG).action_safe


def test_the_lane_drop_is_an_edge_the_backup_cannot_brake_before():
    # acceleration lane 20 m before O at 20 m/s: braking at 4.5 m/s^2 needs 20^2 / 9 = 44 m, the body runs past the
    # lane drop whatever the policy does: unsafe, and the backup is unsafe too
    near_o = ego(x=-20.0, y=-3.75, v=20.0)
    verdict = backup_verdict(near_o, 0.0, 0.0, NOBODY, ROAD, BIKE, CFG)
    assert verdict == BackupVerdict(False, False, 0, backup_leaves_road=True)
    # braking in the lane would only run it off the lane's end: no fallback, the policy's action stays (the
    # lateral policy's vehicles otherwise braked to a stand at O)
    assert not verdict.applies_backup
    # 60 m before O it stops in time
    assert backup_verdict(ego(x=-64.0, y=-3.75, v=20.0), 0.0, 0.0, NOBODY, ROAD, BIKE, CFG).action_safe


def test_the_corners_check_is_used_when_configured():
    e = ego(y=0.0, v=20.0, phi=0.1)
    corners = BackupConfig(road_edge_check="corners")
    assert not backup_verdict(e, 0.0, math.radians(15.0), NOBODY, ROAD, BIKE, corners).action_safe


# -- (d) reachability -----------------------------------------------------------------------------------------


def test_far_vehicles_are_not_checked():
    # the ego's reach over 3 s: (15 + 0.3) 3 + 4.5 (the centre's swing) + 4.92 (two half-diagonals) = 55.3 m.
    # 60 m ahead standing or driving away at 25 m/s, 200 m behind closing at 25 m/s (75 m run: still 125 m away)
    # cannot be reached; 50 m ahead standing, and 120 m behind closing at 25 m/s (45 m away at the end of its run)
    # can.
    far = Kinematics.of([-90.0, -90.0, -350.0], [0.0, -3.75, -3.75], [0.0, 25.0, 25.0], [0.0, 0.0, 0.0])
    assert backup_verdict(ego(), 1.0, 0.0, far, ROAD, BIKE, CFG).checked == 0
    near = Kinematics.of([-100.0, -270.0], [0.0, -3.75], [0.0, 25.0], [0.0, 0.0])
    assert backup_verdict(ego(), 1.0, 0.0, near, ROAD, BIKE, CFG).checked == 2


def _reference_verdict(e, accel, steer, others, road, bike, cfg):
    """The rule written out with the bicycle model, no reachability filter and no prefilters: the policy's step
    on ``bike``, then the backup on its widened model, SAT of every (inflated) box at every step."""
    keep = ~follower_in_lane(e, others, bike, road.geometry.lane_width_m)
    o = others.subset(keep)
    grow = o.age_s * cfg.speed_uncertainty_mps if cfg.aoi_inflation else np.zeros(len(o))
    steps = round(cfg.horizon_s / bike.step_s)

    def safe(first):
        state = e
        for k in range(1, steps + 1):
            if k == 1 and first is not None:
                state = bicycle.step(state, *first, bike)
            else:
                command = (-cfg.decel_mps2, hold_lane_steer_rad(state, bike, cfg))
                state = bicycle.step(state, *command, backup_bicycle(bike, cfg))
            cx, cy = bicycle.body_centre_from_rear_axle(state.x_m, state.y_m, state.heading_rad, bike.wheelbase_m)
            box = collision.box_corners(cx, cy, state.heading_rad, bike.length_m, bike.width_m)[0]
            if collision.road_edge_violation(box, road, cfg.road_edge_check):
                return False
            t = k * bike.step_s
            if k == 1:  # "ahead" of the ego's first predicted pose, as documented
                ocx, _ = bicycle.body_centre_from_rear_axle(o.x_m, o.y_m, o.heading_rad, bike.wheelbase_m)
                ahead = (ocx > cx[0]) & (cfg.leader_decel_mps2 > 0)
            b = max(cfg.leader_decel_mps2, 1e-12)
            tb = np.minimum(t, o.speed_mps / b)
            run = np.where(ahead, o.speed_mps * tb - 0.5 * b * tb * tb, o.speed_mps * t)
            px = o.x_m + run * np.cos(o.heading_rad)
            py = o.y_m + run * np.sin(o.heading_rad)
            qx, qy = bicycle.body_centre_from_rear_axle(px, py, o.heading_rad, bike.wheelbase_m)
            boxes = collision.box_corners(qx, qy, o.heading_rad, bike.length_m + 2 * grow, bike.width_m)
            if collision.vehicles_collide(box, boxes).any():
                return False
        return True

    return safe((accel, steer)), safe(None)


@settings(max_examples=150, deadline=None)
@given(
    seed=st.integers(0, 2**32 - 1),
    n=st.integers(0, 12),
    rate=st.sampled_from([None, 40.0]),
    inflate=st.booleans(),
    brake=st.sampled_from([0.0, 3.0]),
)
def test_filtered_check_equals_the_unfiltered_one(seed, n, rate, inflate, brake):
    rng = np.random.default_rng(seed)
    bike = dataclasses.replace(BIKE, max_steer_rate_deg_per_s=rate)
    cfg = BackupConfig(aoi_inflation=inflate, leader_decel_mps2=brake)
    e = ego(
        x=rng.uniform(-170, -10), y=rng.choice([-3.75, 0.0]) + rng.uniform(-1, 1), v=rng.uniform(0, 25),
        phi=rng.uniform(-0.2, 0.2), steer=rng.uniform(-0.2, 0.2),
    )  # fmt: skip
    others = Kinematics.of(
        e.x_m[0] + rng.uniform(-120, 120, n),
        rng.choice([-3.75, 0.0], n) + rng.uniform(-0.5, 0.5, n),
        rng.uniform(0, 25, n),
        rng.uniform(-0.1, 0.1, n),
        rng.uniform(0, 1.5, n),
    )
    accel, steer = rng.uniform(-3, 3), rng.uniform(-0.26, 0.26)
    verdict = backup_verdict(e, accel, steer, others, ROAD, bike, cfg)
    action_safe, backup_safe = _reference_verdict(e, accel, steer, others, ROAD, bike, cfg)
    assert verdict.action_safe == action_safe
    if not action_safe:
        assert verdict.backup_safe == backup_safe


@pytest.mark.parametrize("rate", [None, 30.0])
@pytest.mark.parametrize("law", ["tan", "linear"])
def test_float_rollout_is_the_bicycle_model(rate, law):
    bike = dataclasses.replace(BIKE, max_steer_rate_deg_per_s=rate, steering_law=law)
    e = ego(x=-120.0, y=-3.0, v=18.0, phi=0.07, steer=0.05)
    path = rollout(e, (2.0, 0.2), bike, CFG)
    state = bicycle.step(e, 2.0, 0.2, bike)
    xs = [state.x_m[0]]
    for _ in range(len(path.x_m) - 1):
        state = bicycle.step(state, -CFG.decel_mps2, hold_lane_steer_rad(state, bike, CFG), backup_bicycle(bike, CFG))
        xs.append(state.x_m[0])
    assert len(path.x_m) == 30
    np.testing.assert_allclose(path.x_m, xs, rtol=0, atol=1e-9)
    assert path.y_m[-1] == pytest.approx(state.y_m[0], abs=1e-9)
    assert path.heading_rad[-1] == pytest.approx(state.heading_rad[0], abs=1e-12)


# -- (d') a braking leader ------------------------------------------------------------------------------------------
# Ego and leader at 15 m/s in one lane, rear axles 6 m apart (1.5 m of free gap); the policy coasts (a = 0). At
# constant velocity the gap never shrinks: safe. With the leader braking at 4.5 m/s^2 from now it covers
# 15 t - 2.25 t^2 = 24.75 m in 3 s; the ego covers 1.5 m in the policy's step, then brakes from 15 m/s one step
# later: 1.5 + 0.1 (29 x 15 - 0.45 x 406) = 26.73 m, and its speed stays above the leader's at every step, so the
# gap shrinks all the way, by 1.98 m > 1.5 m: unsafe. Braking now the ego covers 0.1 (30 x 15 - 0.45 x 435) =
# 25.43 m, 0.68 m closer: the backup is safe and applies. With 2.5 m of free gap (d = 7 m) 1.98 m is fine.


def test_a_braking_leader_is_caught_only_with_the_leader_deceleration():
    same_speed = leader(6.0, v=15.0)
    assert backup_verdict(ego(), 0.0, 0.0, same_speed, ROAD, BIKE, CFG).action_safe
    braking = BackupConfig(leader_decel_mps2=4.5)
    verdict = backup_verdict(ego(), 0.0, 0.0, same_speed, ROAD, BIKE, braking)
    assert not verdict.action_safe and verdict.backup_safe and verdict.applies_backup
    assert backup_verdict(ego(), 0.0, 0.0, leader(7.0, v=15.0), ROAD, BIKE, braking).action_safe
    # only the vehicles ahead brake (one braking behind would only help the ego): by hand at t = 1 s and 4 s
    path = rollout(ego(), (0.0, 0.0), BIKE, CFG)
    two = Kinematics.of([-140.0, -160.0], [0.0, -3.75], [4.0, 4.0], [0.0, 0.0])
    run = predicted_run_m(path, two, BIKE, BackupConfig(leader_decel_mps2=2.0), np.array([[1.0], [4.0]]))
    np.testing.assert_allclose(run, [[4.0 - 1.0, 4.0], [4.0, 16.0]])  # ahead: 4 t - t^2 until it stops at 2 s


# -- (e) AoI inflation ---------------------------------------------------------------------------------------------


def test_aoi_inflation_makes_a_borderline_case_unsafe():
    # d = 20 m at 4.5 m/s^2: 12.85 m closed of 15.5 m, 2.65 m to spare. A belief 1.5 s old with 2 m/s of speed
    # uncertainty lengthens the leader by 3 m at each end: the spare is gone. 0.5 s (1 m) still leaves 1.65 m.
    inflating = BackupConfig(aoi_inflation=True, speed_uncertainty_mps=2.0)
    stale, fresh = leader(20.0, age_s=1.5), leader(20.0, age_s=0.5)
    assert backup_verdict(ego(), 1.0, 0.0, stale, ROAD, BIKE, CFG).action_safe  # inflation off: age ignored
    assert backup_verdict(ego(), 1.0, 0.0, fresh, ROAD, BIKE, inflating).action_safe
    assert not backup_verdict(ego(), 1.0, 0.0, stale, ROAD, BIKE, inflating).action_safe


def test_kinematics_age_defaults_to_zero_and_follows_subsets():
    k = Kinematics.of([1.0, 2.0], [0.0, 0.0], [1.0, 1.0])
    assert k.age_s.tolist() == [0.0, 0.0]
    assert Kinematics(k.x_m, k.y_m, k.speed_mps, k.heading_rad).age_s.tolist() == [0.0, 0.0]
    aged = Kinematics.of([1.0, 2.0], [0.0, 0.0], [1.0, 1.0], 0.0, [0.3, 0.7])
    assert aged.subset(np.array([False, True])).age_s.tolist() == [0.7]


# -- bad values ------------------------------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("key", "value", "field"),
    [
        ("shield_backup_horizon_s", 0.5, "merge.shield_backup_horizon_s"),
        ("shield_backup_horizon_s", 10.5, "merge.shield_backup_horizon_s"),
        ("shield_backup_decel_mps2", 0.0, "merge.shield_backup_decel_mps2"),
        ("shield_backup_decel_mps2", -4.5, "merge.shield_backup_decel_mps2"),
        ("shield_backup_decel_mps2", 13.0, "merge.shield_backup_decel_mps2"),
        ("shield_backup_decel_mps2", 10.0, "merge.shield_backup_decel_mps2"),  # > vehicle.emergency_decel_mps2 9
        ("shield_speed_uncertainty_mps", -1.0, "merge.shield_speed_uncertainty_mps"),
        ("shield_leader_decel_mps2", -1.0, "merge.shield_leader_decel_mps2"),
        ("shield_leader_decel_mps2", 9.5, "merge.shield_leader_decel_mps2"),  # > vehicle.emergency_decel_mps2 9
        ("shield_leader_decel_mps2", 12.5, "merge.shield_leader_decel_mps2"),
        ("shield_aoi_inflation", "yes", "merge.shield_aoi_inflation"),
        ("shield", "rss", "merge.shield"),
    ],
)
def test_bad_values_name_the_field(key, value, field):
    with pytest.raises(ConfigError) as info:
        config_from_dict({"merge": {key: value}})
    assert field in str(info.value) and "\n" not in str(info.value)


def test_defaults_and_direct_construction_are_checked():
    m = MergeConfig()
    assert (m.shield_backup_horizon_s, m.shield_backup_decel_mps2, m.shield_aoi_inflation) == (3.0, 4.5, False)
    assert m.shield_speed_uncertainty_mps == 2.0
    with pytest.raises(ConfigError, match=r"merge\.shield_backup_horizon_s"):
        BackupConfig(horizon_s=0.9)
    with pytest.raises(ConfigError, match=r"merge\.shield_speed_uncertainty_mps"):
        BackupConfig(speed_uncertainty_mps=-0.1)
    # a softer vehicle lowers the cap
    with pytest.raises(ConfigError, match=r"vehicle\.emergency_decel_mps2"):
        config_from_dict({"merge": {"shield_backup_decel_mps2": 6.0}, "vehicle": {"emergency_decel_mps2": 5.0}})
    with pytest.raises(ConfigError, match=r"merge\.shield_leader_decel_mps2.*vehicle\.emergency_decel_mps2 \(5\.0\)"):
        config_from_dict({"merge": {"shield_leader_decel_mps2": 6.0}, "vehicle": {"emergency_decel_mps2": 5.0}})
    harder = {"merge": {"shield_leader_decel_mps2": 10.0}, "vehicle": {"emergency_decel_mps2": 11.0}}
    assert config_from_dict(harder).merge.shield_leader_decel_mps2 == 10.0


# -- integration ---------------------------------------------------------------------------------------------------


def test_shipped_policy_with_the_backup_shield_in_sumo():
    """A held-out seed on which the shipped policy alone rear-ends a vehicle (ground truth, safety net off): the
    backup shield intervenes, the counts reach the evaluation row, and that collision is gone."""
    from rampmerge.sim.evaluate import evaluate_seed, evaluation_config

    rows = {}
    for shield in ("none", "backup"):
        cfg = evaluation_config(ExperimentConfig(), "rl", "models/ppo_merge.npz", None, shield)
        rows[shield] = evaluate_seed(cfg, 7_000_001)
    assert rows["none"]["collision"] == 1 and rows["none"]["shielded_steps"] == 0
    backup = rows["backup"]
    assert backup["shielded_vehicles"] >= 1 and backup["shielded_steps"] > 0
    assert 0 <= backup["backup_unsafe_steps"] <= backup["shielded_steps"]
    assert backup["collision"] == 0 and backup["success"] == backup["merging_vehicles"]
