"""Every reward term pinned on hand-computed cases, for each reading switch."""

from __future__ import annotations

import math

import pytest

from rampmerge.control import reward as r
from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import RampGeometry

CFG = r.RewardConfig()


def test_failure_terms():
    t = r.failure_terms(-100.0, -3.0, -2.0, CFG)
    assert t["failure_const"] == -50.0
    assert t["failure_x"] == pytest.approx(-430.0)
    assert t["failure_y"] == pytest.approx(-4.3 * 5.0)
    assert t["total"] == pytest.approx(-50.0 - 430.0 - 21.5)


def test_success_terms_readings():
    a = [1.0, -2.0, 0.5]
    d = [0.1, -0.1, 0.05]
    mean = r.success_terms(-0.2, 0.05, a, d, CFG)
    assert mean["success_const"] == 150.0
    assert mean["success_y"] == pytest.approx(-2.0)
    assert mean["success_heading"] == pytest.approx(-0.5)
    assert mean["success_accel"] == pytest.approx(-7.5 * 3.5 / 3)
    assert mean["success_steer"] == pytest.approx(-15.0 * 0.25 / 3)
    assert mean["total"] == pytest.approx(150.0 - 2.0 - 0.5 - 8.75 - 1.25)
    total_sum = r.success_terms(-0.2, 0.05, a, d, r.RewardConfig(success_action="penalty-sum"))
    assert total_sum["success_accel"] == pytest.approx(-7.5 * 3.5)
    assert total_sum["success_steer"] == pytest.approx(-15.0 * 0.25)
    printed = r.success_terms(-0.2, 0.05, a, d, r.RewardConfig(success_action="as-printed"))
    assert printed["success_accel"] == pytest.approx(7.5 * -0.5)
    assert printed["success_steer"] == pytest.approx(15.0 * 0.05)
    assert r.success_terms(0.0, 0.0, [], [], CFG)["total"] == 150.0


def test_lateral_and_action_costs():
    assert r.lateral_cost(-3.75, 3.75) == pytest.approx(2.0 / 3.0)
    assert r.lateral_cost(-5.625, 3.75) == pytest.approx(1.0)
    assert r.lateral_cost(1.875, 3.75) == pytest.approx(1.0)
    assert r.lateral_cost(0.0, 3.75) == 0.0
    assert r.action_cost(-1.5, -3.0, 3.0) == pytest.approx(0.5)
    assert r.action_cost(3.0, -3.0, 3.0) == pytest.approx(1.0)
    assert r.action_cost(0.0, -3.0, 3.0) == 0.0


def run(cfg=CFG, **kw):
    args = dict(
        x_m=-87.5,
        y_rear_m=-3.75,
        y_front_m=-3.0,
        speed_mps=20.0,
        heading_rad=0.1,
        prev_heading_rad=0.05,
        accel_mps2=1.5,
        steer_rad=-math.radians(7.5),
        leader=None,
        follower=None,
        cfg=cfg,
        geo=RampGeometry(),
    )
    args.update(kw)
    return r.running_terms(**args)


def test_ego_terms_costs_reading():
    t = run()
    # |x / L_m| = 0.5
    assert t["ego_x"] == pytest.approx(0.05 * -0.5)
    assert t["ego_y"] == pytest.approx(-1.0 * 0.5 * (1.0 / 1.5 + 3.0 / 5.625))
    assert t["ego_theta"] == pytest.approx(-1.0 * (3.0 * 0.01 + 7.0 * 0.05))
    assert t["ego_act"] == pytest.approx(-2.0 * (0.5 + 0.5))
    assert t["leader_position"] == t["follower_position"] == 0.0  # no neighbours
    assert t["total"] == pytest.approx(sum(v for k, v in t.items() if k != "total"))


def test_ego_terms_read_the_ramp_description():
    # L_m = 100 m, R_w = 3 m: |x / L_m| = 0.875, and R_Y uses 1.5 R_w = 4.5 m below the main-lane centre
    geo = RampGeometry(merging_length_m=100.0, lane_width_m=3.0, adjusting_length_m=250.0)
    t = run(geo=geo)
    assert t["ego_x"] == pytest.approx(0.05 * -0.875)
    assert t["ego_y"] == pytest.approx(-1.0 * 0.125 * (3.75 / 4.5 + 3.0 / 4.5))
    adjusting = run(r.RewardConfig(x_scale="adjusting"), geo=geo)
    assert adjusting["ego_x"] == pytest.approx(0.05 * -87.5 / 250.0)


def test_ego_terms_as_printed_and_adjusting_scale():
    t = run(r.RewardConfig(ego_sign="as-printed", x_scale="adjusting"))
    frac = 87.5 / 200.0
    assert t["ego_x"] == pytest.approx(-0.05 * frac)
    assert t["ego_y"] == pytest.approx((1 - frac) * (1.0 / 1.5 + 3.0 / 5.625))
    assert t["ego_act"] == pytest.approx(2.0)


def test_ramp_clipped_before_p():
    t = run(x_m=-180.0)
    assert t["ego_x"] == pytest.approx(-0.05)
    assert t["ego_y"] == 0.0


def test_leader_terms():
    # gap 25 m, desired T_h v cos(Phi) = 20 cos(0.1) = 19.900 -> d = 5.0998 >= 0
    leader = r.Neighbour(-62.5, 18.0, 0.0)
    t = run(leader=leader)
    d = 25.0 - 20.0 * math.cos(0.1)
    assert t["leader_position"] == pytest.approx(5.0 * (math.exp(-d) - 1.0))
    dv = 20.0 * math.cos(0.1) - 18.0
    assert t["leader_velocity"] == pytest.approx(0.7 * math.exp(-abs(dv) - 1.0))
    # too close: gap 17 m -> d = -2.9 -> 5 * -(d / 5)^2; very close -> floor at -5
    t = run(leader=r.Neighbour(-70.5, 18.0, 0.0))
    d = 17.0 - 20.0 * math.cos(0.1)
    assert t["leader_position"] == pytest.approx(-5.0 * (d / 5.0) ** 2)
    assert run(leader=r.Neighbour(-87.0, 18.0, 0.0))["leader_position"] == pytest.approx(-5.0)


def test_sin_projection_and_shifted_velocity():
    cfg = r.RewardConfig(headway_projection="sin", velocity_form="shifted")
    t = run(cfg, leader=r.Neighbour(-62.5, 18.0, 0.0))
    d = 25.0 - 20.0 * math.sin(0.1)
    assert t["leader_position"] == pytest.approx(5.0 * (math.exp(-d) - 1.0))
    dv = 20.0 * math.cos(0.1) - 18.0  # the velocity part is longitudinal whatever the headway projection
    assert t["leader_velocity"] == pytest.approx(0.7 * (math.exp(-abs(dv)) - 1.0))


def test_follower_terms_both_readings():
    follower = r.Neighbour(-110.0, 22.0, 0.0)
    t = run(follower=follower)
    d = 22.5 - 20.0 * math.cos(0.1)  # ego's speed
    assert t["follower_position"] == pytest.approx(5.0 * (math.exp(-d) - 1.0))
    assert t["follower_velocity"] == pytest.approx(0.7 * math.exp(-abs(20.0 * math.cos(0.1) - 22.0) - 1.0))
    t = run(r.RewardConfig(follower_headway_speed="follower"), follower=follower)
    d = 22.5 - 22.0
    assert t["follower_position"] == pytest.approx(5.0 * (math.exp(-d) - 1.0))


def test_weights_are_config_fields():
    t = run(r.RewardConfig(k_ego_x=1.0, k_ego_y=0.0, k_ego_theta=0.0, k_ego_act=0.0))
    assert t["total"] == pytest.approx(-0.5)
    with pytest.raises(ConfigError, match="k_d"):
        r.RewardConfig(k_d=0.0)


def test_optional_comfort_and_lane_keeping_terms_appear_only_with_a_weight():
    """Lateral jerk, steering rate, offset and heading at O: absent at weight 0 (the paper's reward, unchanged),
    hand-computed with a weight."""
    import math as _math

    from rampmerge.control.reward import RewardConfig, running_terms, success_terms
    from rampmerge.nets.geometry import RampGeometry

    kwargs = dict(
        x_m=-100.0, y_rear_m=-2.0, y_front_m=-1.8, speed_mps=20.0, heading_rad=0.05, prev_heading_rad=0.04,
        accel_mps2=0.5, steer_rad=0.01, leader=None, follower=None, geo=RampGeometry(),
        lateral_jerk_mps3=-5.0, steer_rate_rad_per_s=_math.radians(20.0), yaw_rate_radps=-0.02,
    )  # fmt: skip
    plain = running_terms(cfg=RewardConfig(), **kwargs)
    assert not any(k.startswith("comfort_") for k in plain)
    weighted = running_terms(cfg=RewardConfig(k_lat_jerk=0.2, k_steer_rate=0.1, k_yaw_rate=0.5), **kwargs)
    assert weighted["comfort_lateral_jerk"] == pytest.approx(-0.2 * 5.0 / 10.0)
    assert weighted["comfort_steer_rate"] == pytest.approx(-0.1 * 20.0 / 10.0)
    assert weighted["comfort_yaw_rate"] == pytest.approx(-0.5 * 0.02 / 0.05)
    assert weighted["total"] == pytest.approx(plain["total"] - 0.1 - 0.2 - 0.2)
    base = success_terms(0.4, -0.02, [0.1], [0.01], RewardConfig())
    assert "success_offset_at_o" not in base
    lane = success_terms(0.4, -0.02, [0.1], [0.01], RewardConfig(k_offset_at_o=50.0, k_heading_at_o=100.0))
    assert lane["success_offset_at_o"] == pytest.approx(-20.0)
    assert lane["success_heading_at_o"] == pytest.approx(-2.0)
    assert lane["total"] == pytest.approx(base["total"] - 22.0)
