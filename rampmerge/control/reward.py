"""The paper's reward (section "Reinforcement Learning Control Method") as named, weighted terms. Pure numpy.

Three cases per merging vehicle and step:

* failure (Hard-C violated: collision or road edge)  r1 = -C_T1 - k1 |x| - k2 (|y_r| + |y_f|)
* success (reached O inside the main lane)           r2 = C_T2 - k3 |y_r| - k4 |Phi| + (action term, see below)
* otherwise                                          r3 = r_ego + r_other

    r_ego   = k_x r_x + k_y r_y + k_theta r_theta + k_act r_act
    r_x     = -|x / L|
    r_y     = (1 - |x / L|) (R_Y(y_r) + R_Y(y_f)),   R_Y(y) = |y| / (1.5 R_w) if y < 0 else |y| / (0.5 R_w)
    r_theta = k_theta1 Phi^2 + k_theta2 |Phi - Phi'|
    r_act   = F_a(a; a_min, a_max) + F_a(delta; delta_min, delta_max),  F_a(u) = u / u_min if u <= 0 else u / u_max
    r_other = F_o^p + F_o^f   (nearest vehicle ahead / behind in x)
    F_o^p   = k_o1 * {max(-(d_p / k_d)^2, -1) if d_p < 0 else exp(-d_p) - 1}
            + k_o2 exp(-|v cos Phi - v_p cos Phi_p| - 1)

Readings of the paper (each documented at the code; the full list is in docs/rl.md):

1. Signs of r_y, r_theta, r_act. The paper prints them as positive quantities with positive weights, which
   would *reward* leaving the lane centre, yawing and large actions, against its own text ("guide the
   vehicle to drive along the center", "as small as possible"); r_x carries its minus sign explicitly.
   ``ego_sign = "costs"`` (default) subtracts them; ``"as-printed"`` adds them (for reproduction only).
2. The r2 action term ``+ k5 sum(a) + k6 sum(delta)`` is said to "minimise fuel consumption", which a
   positive weight on the signed sum does not do (it rewards accelerating and steering left).
   ``success_action = "penalty-mean"`` (default): -k5 mean|a| - k6 mean|delta|, bounded by
   7.5 * 3 + 15 * 0.26 = 26.4 < C_T2 whatever the episode length; ``"penalty-sum"``: -k5 sum|a| - k6 sum|delta|
   (sums over the vehicle's RL steps, as printed, can exceed C_T2 on long episodes); ``"as-printed"``:
   +k5 sum(a) + k6 sum(delta). delta in rad, a in m/s^2.
3. theta in r2 and r_theta is the heading Phi (the paper uses both letters for the body angle).
4. L vs L_a. r_x and r_y print L_a (the adjusting-area length, 200 m); the text writes L and says the
   ramp (1 - |x / L|) makes r_y "close to 0 when the vehicle just enters the acceleration section" (at P,
   x = -L_m). ``x_scale = "merging"`` (default) uses L_m = 175 m: the ramp is exactly 0 at P and 1 at O, and
   r_x spans [-1, 0]; ``"adjusting"`` uses L_a = 200 m as printed (ramp 0.125 at P). |x / L| is clipped to 1
   so the ramp never turns negative before P.
5. d_p. As printed, d_p = (x_ego - x_p) - T_h v_ego sin(Phi_ego): the gap to a vehicle *ahead* is then
   always negative, and sin(Phi) is the lateral speed although the text calls it the longitudinal one.
   We use the stated intent, the gap minus the desired gap: d_p = (x_p - x_ego) - T_h v_ego cos(Phi_ego)
   ahead and d_f = (x_ego - x_f) - T_h v cos(Phi) behind. ``headway_projection = "cos"`` (default) or
   ``"sin"`` (as printed) for the speed projection; ``follower_headway_speed = "ego"`` (default: the
   paper's "replace p with f" keeps v_ego) or ``"follower"`` (the follower's own headway, T_h v_f cos Phi_f).
   x is the reference point's (rear axle's) x, as printed: no vehicle lengths are subtracted.
6. The velocity part prints exp(-|dv| - 1.0), always positive (at most 0.7 / e = 0.26 per neighbour).
   ``velocity_form = "as-printed"`` (default) keeps it; ``"shifted"`` uses exp(-|dv|) - 1, the form of the
   position part (0 at equal speed, towards -1 far from it).
7. No vehicle ahead (behind): F_o^p (F_o^f) is 0 (the paper is silent).

Optional terms, not in the paper (weights 0 by default: the terms are then absent and the reward is the
paper's; docs/rl.md):

* ``comfort_lateral_jerk`` = -k_lat_jerk |j_lat| / j_scale per step, j_lat the change of v^2 tan(delta) / L
  over the step (m/s^3), j_scale = ``lateral_jerk_scale_mps3``;
* ``comfort_steer_rate`` = -k_steer_rate |d delta / dt| / rate_scale per step (rate_scale =
  ``steer_rate_scale_deg_per_s``);
* ``comfort_yaw_rate`` = -k_yaw_rate |dPhi / dt| / yaw_scale per step (yaw_scale = ``yaw_rate_scale_radps``):
  the yaw-rate share of the paper's objective, which ``k_theta2`` |Phi - Phi'| (7 per rad of heading change in a
  step) barely weighs: a policy that oscillates 0.1-0.3 m around the lane centre pays ~2 of a success's 150 for it;
* ``success_offset_at_o`` = -k_offset_at_o |y_r| and ``success_heading_at_o`` = -k_heading_at_o |Phi| at
  success, beside the paper's k3, k4 (10 per m and per rad: 0.8 m off the lane centre costs 8 of 150, so
  lane keeping at O hardly counts in the paper's reward; these let it count).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np
from numpy.typing import ArrayLike

from rampmerge.config_io import require
from rampmerge.detmath import scalar
from rampmerge.nets.geometry import RampGeometry

EgoSign = Literal["costs", "as-printed"]
SuccessAction = Literal["penalty-mean", "penalty-sum", "as-printed"]
XScale = Literal["merging", "adjusting"]
HeadwayProjection = Literal["cos", "sin"]
FollowerHeadwaySpeed = Literal["ego", "follower"]
VelocityForm = Literal["as-printed", "shifted"]


@dataclass(frozen=True)
class RewardConfig:
    """Weights and readings of the reward (paper table "PPO Parameters" for every constant)."""

    failure_const: float = 50.0
    """C_T^1 (paper: 50)."""
    success_const: float = 150.0
    """C_T^2 (paper: 150)."""
    k1_failure_x: float = 4.3
    """k_1^r on |x| (1/m) at failure (paper: 4.3)."""
    k2_failure_y: float = 4.3
    """k_2^r on |y_r| + |y_f| (1/m) at failure (paper: 4.3)."""
    k3_success_y: float = 10.0
    """k_3^r on |y_r| (1/m) at success (paper: 10)."""
    k4_success_heading: float = 10.0
    """k_4^r on |Phi| (1/rad) at success (paper: 10)."""
    k5_success_accel: float = 7.5
    """k_5^r on the acceleration term at success (paper: 7.5)."""
    k6_success_steer: float = 15.0
    """k_6^r on the steering term at success (paper: 15; delta in rad)."""
    k_ego_x: float = 0.05
    """k_ego^x (paper: 0.05)."""
    k_ego_y: float = 1.0
    """k_ego^y (paper: 1.0)."""
    k_ego_theta: float = 1.0
    """k_ego^theta (paper: 1.0)."""
    k_ego_act: float = 2.0
    """k_ego^act (paper: 2.0)."""
    k_theta1: float = 3.0
    """k_theta^1 on Phi^2 (1/rad^2) (paper: 3.0)."""
    k_theta2: float = 7.0
    """k_theta^2 on |Phi - Phi'| (1/rad) (paper: 7.0)."""
    k_other_position: float = 5.0
    """k_o^{p,1}, position part of F_o (paper: 5.0); the same weight for the follower (paper: "similar")."""
    k_other_velocity: float = 0.7
    """k_o^{p,2}, velocity part of F_o (paper: 0.7)."""
    k_d: float = 5.0
    """k_d^p (m): the (negative) d at which the quadratic position penalty reaches -1 (paper: 5.0)."""
    headway_s: float = 1.0
    """T_h in d_p (paper: 1.0 s)."""
    ego_sign: EgoSign = "costs"
    """Reading 1: "costs" (r_y, r_theta, r_act subtracted) or "as-printed"."""
    success_action: SuccessAction = "penalty-mean"
    """Reading 2: "penalty-mean", "penalty-sum" or "as-printed"."""
    x_scale: XScale = "merging"
    """Reading 4: L = L_m ("merging") or L_a ("adjusting", as printed)."""
    headway_projection: HeadwayProjection = "cos"
    """Reading 5: longitudinal speed v cos(Phi) ("cos") or v sin(Phi) as printed ("sin")."""
    follower_headway_speed: FollowerHeadwaySpeed = "ego"
    """Reading 5: desired gap behind from the ego's speed ("ego") or the follower's ("follower")."""
    velocity_form: VelocityForm = "as-printed"
    """Reading 6: exp(-|dv| - 1) ("as-printed") or exp(-|dv|) - 1 ("shifted")."""
    k_lat_jerk: float = 0.0
    """Optional (not the paper): weight of |lateral jerk| / ``lateral_jerk_scale_mps3`` per step; 0 = off."""
    lateral_jerk_scale_mps3: float = 10.0
    """Lateral jerk that costs ``k_lat_jerk`` per step (m/s^3)."""
    k_steer_rate: float = 0.0
    """Optional (not the paper): weight of |d delta / dt| / ``steer_rate_scale_deg_per_s`` per step; 0 = off."""
    steer_rate_scale_deg_per_s: float = 10.0
    """Steering rate that costs ``k_steer_rate`` per step (deg/s)."""
    k_yaw_rate: float = 0.0
    """Optional (not the paper): weight of |dPhi / dt| / ``yaw_rate_scale_radps`` per step; 0 = off."""
    yaw_rate_scale_radps: float = 0.05
    """Yaw rate that costs ``k_yaw_rate`` per step (rad/s; a smooth merge's peak is ~0.1)."""
    k_offset_at_o: float = 0.0
    """Optional (not the paper): weight on |y_r| at O (1/m), beside k3; 0 = off."""
    k_heading_at_o: float = 0.0
    """Optional (not the paper): weight on |Phi| at O (1/rad), beside k4; 0 = off."""

    def __post_init__(self) -> None:
        for name in (
            "k_d",
            "headway_s",
            "lateral_jerk_scale_mps3",
            "steer_rate_scale_deg_per_s",
            "yaw_rate_scale_radps",
        ):
            require(getattr(self, name) > 0, f"reward.{name}", getattr(self, name), "> 0")
        for name in (
            "failure_const",
            "success_const",
            "k1_failure_x",
            "k2_failure_y",
            "k3_success_y",
            "k4_success_heading",
            "k5_success_accel",
            "k6_success_steer",
            "k_ego_y",
            "k_ego_theta",
            "k_ego_act",
            "k_theta1",
            "k_theta2",
            "k_other_position",
            "k_other_velocity",
            "k_lat_jerk",
            "k_steer_rate",
            "k_yaw_rate",
            "k_offset_at_o",
            "k_heading_at_o",
        ):
            require(getattr(self, name) >= 0, f"reward.{name}", getattr(self, name), ">= 0")


@dataclass(frozen=True)
class ActionLimits:
    """[a_min, a_max] (m/s^2) and [delta_min, delta_max] (rad) for F_a (paper: +-3 m/s^2, +-15 degrees)."""

    accel_min_mps2: float = -3.0
    accel_max_mps2: float = 3.0
    steer_min_rad: float = -math.radians(15.0)
    steer_max_rad: float = math.radians(15.0)


@dataclass(frozen=True)
class Neighbour:
    """A vehicle ahead or behind: rear-axle x (m), speed (m/s), heading (rad)."""

    x_m: float
    speed_mps: float
    heading_rad: float


Terms = dict[str, float]


def _total(terms: Terms) -> Terms:
    terms["total"] = float(sum(terms.values()))
    return terms


def failure_terms(x_m: float, y_rear_m: float, y_front_m: float, cfg: RewardConfig) -> Terms:
    """r1 = -C_T1 - k1 |x| - k2 (|y_r| + |y_f|); |x| is the distance to O (x = 0)."""
    return _total(
        {
            "failure_const": -cfg.failure_const,
            "failure_x": -cfg.k1_failure_x * abs(x_m),
            "failure_y": -cfg.k2_failure_y * (abs(y_rear_m) + abs(y_front_m)),
        }
    )


def success_terms(
    y_rear_m: float, heading_rad: float, accels_mps2: ArrayLike, steers_rad: ArrayLike, cfg: RewardConfig
) -> Terms:
    """r2 = C_T2 - k3 |y_r| - k4 |Phi| + action term (reading 2); ``accels``/``steers``: the vehicle's RL actions."""
    a = np.asarray(accels_mps2, dtype=np.float64)
    d = np.asarray(steers_rad, dtype=np.float64)
    if cfg.success_action == "as-printed":
        accel_term = cfg.k5_success_accel * float(a.sum())
        steer_term = cfg.k6_success_steer * float(d.sum())
    elif cfg.success_action == "penalty-sum":
        accel_term = -cfg.k5_success_accel * float(np.abs(a).sum())
        steer_term = -cfg.k6_success_steer * float(np.abs(d).sum())
    else:  # penalty-mean: bounded whatever the number of steps
        accel_term = -cfg.k5_success_accel * (float(np.abs(a).mean()) if a.size else 0.0)
        steer_term = -cfg.k6_success_steer * (float(np.abs(d).mean()) if d.size else 0.0)
    terms: Terms = {
        "success_const": cfg.success_const,
        "success_y": -cfg.k3_success_y * abs(y_rear_m),
        "success_heading": -cfg.k4_success_heading * abs(heading_rad),
        "success_accel": accel_term,
        "success_steer": steer_term,
    }
    if cfg.k_offset_at_o > 0:
        terms["success_offset_at_o"] = -cfg.k_offset_at_o * abs(y_rear_m)
    if cfg.k_heading_at_o > 0:
        terms["success_heading_at_o"] = -cfg.k_heading_at_o * abs(heading_rad)
    return _total(terms)


def lateral_cost(y_m: float, lane_width_m: float) -> float:
    """R_Y(y): |y| / (1.5 R_w) below the main-lane centre, |y| / (0.5 R_w) above it; 1 at either road edge."""
    return abs(y_m) / (1.5 * lane_width_m) if y_m < 0 else abs(y_m) / (0.5 * lane_width_m)


def action_cost(value: float, minimum: float, maximum: float) -> float:
    """F_a(u; u_min, u_max) = u / u_min for u <= 0, u / u_max for u > 0: the fraction of the range used, in [0, 1]."""
    return value / minimum if value <= 0 else value / maximum


def _x_scale_m(cfg: RewardConfig, geo: RampGeometry) -> float:
    return geo.merging_length_m if cfg.x_scale == "merging" else geo.adjusting_length_m


def _longitudinal_speed(speed_mps: float, heading_rad: float, projection: HeadwayProjection) -> float:
    return speed_mps * (scalar.cos(heading_rad) if projection == "cos" else scalar.sin(heading_rad))


def _position_part(d_m: float, cfg: RewardConfig) -> float:
    if d_m < 0:
        ratio = d_m / cfg.k_d
        return cfg.k_other_position * max(-(ratio * ratio), -1.0)  # x * x: float ** 2 is the C library's pow
    return cfg.k_other_position * (scalar.exp(-d_m) - 1.0)


def _velocity_part(dv_mps: float, cfg: RewardConfig) -> float:
    if cfg.velocity_form == "as-printed":
        return cfg.k_other_velocity * scalar.exp(-abs(dv_mps) - 1.0)
    return cfg.k_other_velocity * (scalar.exp(-abs(dv_mps)) - 1.0)


def running_terms(
    *,
    x_m: float,
    y_rear_m: float,
    y_front_m: float,
    speed_mps: float,
    heading_rad: float,
    prev_heading_rad: float,
    accel_mps2: float,
    steer_rad: float,
    leader: Neighbour | None,
    follower: Neighbour | None,
    cfg: RewardConfig,
    geo: RampGeometry,
    limits: ActionLimits = ActionLimits(),
    lateral_jerk_mps3: float = 0.0,
    steer_rate_rad_per_s: float = 0.0,
    yaw_rate_radps: float = 0.0,
) -> Terms:
    """r3 = r_ego + r_other for one vehicle and step, as weighted named terms (their sum is ``total``).

    ``geo`` is the scenario's ramp; the reward reads its L_m, L_a (reading 4) and R_w (R_Y).
    ``lateral_jerk_mps3``, ``steer_rate_rad_per_s`` and ``yaw_rate_radps`` (the step's) feed the optional comfort
    terms."""
    scale = _x_scale_m(cfg, geo)
    x_frac = min(abs(x_m / scale), 1.0)
    sign = -1.0 if cfg.ego_sign == "costs" else 1.0  # reading 1
    r_x = -x_frac
    r_y = (1.0 - x_frac) * (lateral_cost(y_rear_m, geo.lane_width_m) + lateral_cost(y_front_m, geo.lane_width_m))
    r_theta = cfg.k_theta1 * (heading_rad * heading_rad) + cfg.k_theta2 * abs(heading_rad - prev_heading_rad)
    r_act = action_cost(accel_mps2, limits.accel_min_mps2, limits.accel_max_mps2) + action_cost(
        steer_rad, limits.steer_min_rad, limits.steer_max_rad
    )
    terms: Terms = {
        "ego_x": cfg.k_ego_x * r_x,
        "ego_y": sign * cfg.k_ego_y * r_y,
        "ego_theta": sign * cfg.k_ego_theta * r_theta,
        "ego_act": sign * cfg.k_ego_act * r_act,
        "leader_position": 0.0,
        "leader_velocity": 0.0,
        "follower_position": 0.0,
        "follower_velocity": 0.0,
    }
    v_long = _longitudinal_speed(speed_mps, heading_rad, "cos")  # the velocity part is longitudinal (paper text)
    v_head = _longitudinal_speed(speed_mps, heading_rad, cfg.headway_projection)
    if leader is not None:
        d_p = (leader.x_m - x_m) - cfg.headway_s * v_head  # reading 5: gap ahead minus desired gap
        terms["leader_position"] = _position_part(d_p, cfg)
        dv = v_long - _longitudinal_speed(leader.speed_mps, leader.heading_rad, "cos")
        terms["leader_velocity"] = _velocity_part(dv, cfg)
    if follower is not None:
        if cfg.follower_headway_speed == "ego":
            v_f_head = v_head
        else:
            v_f_head = _longitudinal_speed(follower.speed_mps, follower.heading_rad, cfg.headway_projection)
        d_f = (x_m - follower.x_m) - cfg.headway_s * v_f_head
        terms["follower_position"] = _position_part(d_f, cfg)
        dv = v_long - _longitudinal_speed(follower.speed_mps, follower.heading_rad, "cos")
        terms["follower_velocity"] = _velocity_part(dv, cfg)
    if cfg.k_lat_jerk > 0:
        terms["comfort_lateral_jerk"] = -cfg.k_lat_jerk * abs(lateral_jerk_mps3) / cfg.lateral_jerk_scale_mps3
    if cfg.k_steer_rate > 0:
        rate_deg = math.degrees(abs(steer_rate_rad_per_s))
        terms["comfort_steer_rate"] = -cfg.k_steer_rate * rate_deg / cfg.steer_rate_scale_deg_per_s
    if cfg.k_yaw_rate > 0:
        terms["comfort_yaw_rate"] = -cfg.k_yaw_rate * abs(yaw_rate_radps) / cfg.yaw_rate_scale_radps
    return _total(terms)
