"""A predictive safety shield for the learned merge controller (not in the paper; off by default). Pure numpy.

Why: every collision of the shipped PPO policy on held-out seeds is the same situation. The first ramp vehicle and
the first main-road vehicle both start level with each other at P (the paper's start fills each adjusting area
from P backwards), the ramp vehicle arrives at P still heading 3-6 degrees towards the main road, and the policy
steers into the main lane at once. The paper's state only has dx and dv for the nearest vehicle ahead and
behind in x, with no lateral position, and PPO does not learn this rare case (about one ramp vehicle in 40)
within the budget. A shield in the sense of Alshiekh et al. (2018, "Safe reinforcement learning via
shielding") leaves the policy in charge except where its action is predicted to end in a collision.

Rule, each RL step:

1. Predict the ego's body over ``horizon_s`` with the policy's action (a, delta) held, on the bicycle model, and
   every other vehicle at its believed speed and heading (constant velocity).
2. If no predicted body overlaps another (SAT, :func:`rampmerge.control.collision.vehicles_collide`), apply the
   policy's action.
3. Otherwise apply the fallback: SUMO's CACC acceleration (the virtual platoon orders the two vehicles: the one
   behind in projection falls back) and a steering that brings the heading back to zero over
   ``heading_time_s``, so the vehicle keeps its lane until the conflict has cleared.

Holding the steering for the whole horizon over-predicts the lateral motion, so the shield is conservative:
it may intervene when the policy would have straightened in time.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rampmerge.config_io import require
from rampmerge.control import bicycle, collision
from rampmerge.control.mdp import Kinematics


@dataclass(frozen=True)
class ShieldConfig:
    """The prediction of :func:`predicted_conflict`."""

    horizon_s: float = 1.0
    """How far ahead the policy's action is checked (s)."""
    range_m: float = 40.0
    """Other vehicles farther than this from the ego (rear axles) are not predicted (m)."""
    heading_time_s: float = 0.5
    """The fallback steers the heading to zero over this time (s): a one-step correction would be a steering
    jerk of several m/s^2 of lateral acceleration."""

    def __post_init__(self) -> None:
        require(self.horizon_s > 0, "merge.shield_horizon_s", self.horizon_s, "> 0")
        require(self.heading_time_s > 0, "merge.shield_heading_time_s", self.heading_time_s, "> 0")
        require(self.range_m > 0, "shield.range_m", self.range_m, "> 0")


def predicted_conflict(
    ego: bicycle.BicycleState,
    accel_mps2: float,
    steer_rad: float,
    others: Kinematics,
    bike: bicycle.BicycleConfig,
    cfg: ShieldConfig,
) -> bool:
    """Whether holding (a, delta) for ``cfg.horizon_s`` brings the ego's body onto another vehicle's.

    ``ego`` is one vehicle's bicycle state and ``others`` the other vehicles' rear-axle kinematics (truth or
    beliefs); both bodies are ``bike.length_m`` x ``bike.width_m`` with the body centre L / 2 ahead of the
    rear axle. The current poses are not checked (the loop's Hard-C check does that).
    """
    if len(others) == 0:
        return False
    near = np.hypot(others.x_m - ego.x_m[0], others.y_m - ego.y_m[0]) <= cfg.range_m
    if not near.any():
        return False
    ox, oy, ov, ophi = others.x_m[near], others.y_m[near], others.speed_mps[near], others.heading_rad[near]
    steps = max(1, round(cfg.horizon_s / bike.step_s))
    state = ego
    for k in range(1, steps + 1):
        state = bicycle.step(state, accel_mps2, steer_rad, bike)
        cx, cy = bicycle.body_centre_from_rear_axle(state.x_m, state.y_m, state.heading_rad, bike.wheelbase_m)
        ego_box = collision.box_corners(cx, cy, state.heading_rad, bike.length_m, bike.width_m)[0]
        t = k * bike.step_s
        px, py = ox + ov * np.cos(ophi) * t, oy + ov * np.sin(ophi) * t
        qx, qy = bicycle.body_centre_from_rear_axle(px, py, ophi, bike.wheelbase_m)
        boxes = collision.box_corners(qx, qy, ophi, bike.length_m, bike.width_m)
        if collision.vehicles_collide(ego_box, boxes).any():
            return True
    return False


def hold_lane_steer_rad(ego: bicycle.BicycleState, bike: bicycle.BicycleConfig, cfg: ShieldConfig) -> float:
    """The steering whose yaw rate v tan(d) / L cancels the heading Phi in ``cfg.heading_time_s`` (clipped)."""
    v = max(float(ego.speed_mps[0]), 0.1)
    phi = float(ego.heading_rad[0])
    limit = np.radians(bike.max_steer_deg)
    return float(np.clip(np.arctan(-phi * bike.wheelbase_m / (v * cfg.heading_time_s)), -limit, limit))
