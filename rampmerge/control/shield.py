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

The **backup shield** (``merge.shield = "backup"``, :func:`backup_verdict`) asks a different question: after the
policy's step, can the backup controller (hardest braking ``decel_mps2`` with the lane-keeping steering of
:func:`hold_lane_steer_rad`) still keep the ego off every other vehicle and on the road for ``horizon_s``? An
action after which even the backup fails is unsafe, and the backup's own first step is applied instead, unless the
backup from now would itself only run off the road (braking in the acceleration lane near its end is no fallback:
the policy's action stays: without this rule the lateral policy's vehicles brake to a stand at O, docs/rl.md).
Rear-end
cases are caught because braking from the policy's step must stop the ego behind a slower leader within the
horizon; road edges because the backup trajectory's footprint is tested against the off-road area (the
controller's :class:`~rampmerge.control.collision.RoadArea`, built from the config's geometry, not from SUMO).
Two rules keep the check cheap and honest:

* Only vehicles that can reach the ego within the horizon are predicted (:func:`reachable`: the other's
  constant-velocity run over the horizon comes within the ego's reach, (v_ego + a_max dT) H + L plus the two
  half-diagonals); the bound is exact for the prediction, so the filter never changes a verdict (a test compares
  it with the unfiltered check).
* A vehicle wholly behind the ego and overlapping it laterally (a follower in its lane) is not checked: under
  constant velocity it would run into any braking ego, so every backup would be unsafe with a close follower,
  and keeping its distance is the follower's task (the responsibility rule of Shalev-Shwartz et al. 2017, RSS).
  Followers in another lane stay checked: cutting in front of them is the ego's doing. The ramp below the
  acceleration lane counts as that lane (a ramp vehicle still on its curve is the ego's follower).

With ``aoi_inflation`` each other vehicle's predicted box is lengthened, along its heading, by its age of
information times ``speed_uncertainty_mps`` at each end: a speed error displaces a vehicle along its direction of
travel, and a stale belief has had that long to drift (lateral inflation would make the neighbour in the next
lane overlap the ego's lane at a few hundred ms of age, 1.75 m of lateral clearance).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from rampmerge import detmath
from rampmerge.config_io import require
from rampmerge.control import bicycle, collision
from rampmerge.control.kinematics import Kinematics, lane_index
from rampmerge.detmath import scalar

#: The range of ``merge.shield_backup_horizon_s`` (s): below 1 s a rear-end case is caught only once even the
#: hardest braking cannot stop in time; beyond 10 s constant-velocity prediction means nothing.
BACKUP_HORIZON_RANGE_S = (1.0, 10.0)
#: The upper bound of ``merge.shield_backup_decel_mps2`` (m/s^2): tyre friction caps braking near 12 m/s^2 (as for
#: ``vehicle.decel_mps2``); the experiment config also caps it by ``vehicle.emergency_decel_mps2``.
MAX_BACKUP_DECEL_MPS2 = 12.0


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
    near = detmath.hypot(others.x_m - ego.x_m[0], others.y_m - ego.y_m[0]) <= cfg.range_m
    if not near.any():
        return False
    ox, oy, ov, ophi = others.x_m[near], others.y_m[near], others.speed_mps[near], others.heading_rad[near]
    steps = max(1, round(cfg.horizon_s / bike.step_s))
    # The ego's rollout first (bicycle.step, as the loop drives it), then every step's boxes at once. Two
    # L x W boxes can overlap only when their centres are within one diagonal (each corner is half a diagonal
    # from its centre), so SAT runs on those pairs alone: the verdict is the step-by-step check's (a test
    # compares them), at a fraction of the cost (the shield had made an evaluation ~3x slower).
    state, poses = ego, np.empty((steps, 3))
    for k in range(steps):
        state = bicycle.step(state, accel_mps2, steer_rad, bike)
        poses[k] = state.x_m[0], state.y_m[0], state.heading_rad[0]
    cx, cy = bicycle.body_centre_from_rear_axle(poses[:, 0], poses[:, 1], poses[:, 2], bike.wheelbase_m)
    t = (np.arange(steps) + 1.0)[:, None] * bike.step_s
    px, py = ox + ov * detmath.cos(ophi) * t, oy + ov * detmath.sin(ophi) * t  # (steps, n): constant velocity
    qx, qy = bicycle.body_centre_from_rear_axle(px, py, ophi, bike.wheelbase_m)
    close = detmath.hypot(qx - cx[:, None], qy - cy[:, None]) <= scalar.hypot(bike.length_m, bike.width_m)
    for k in np.flatnonzero(close.any(axis=1)):
        ego_box = collision.box_corners(cx[k], cy[k], poses[k, 2], bike.length_m, bike.width_m)
        j = close[k]
        boxes = collision.box_corners(qx[k, j], qy[k, j], ophi[j], bike.length_m, bike.width_m)
        if collision.vehicles_collide(ego_box, boxes).any():
            return True
    return False


def hold_lane_steer_rad(
    ego: bicycle.BicycleState, bike: bicycle.BicycleConfig, cfg: ShieldConfig | BackupConfig
) -> float:
    """The steering whose yaw rate v tan(d) / L cancels the heading Phi in ``cfg.heading_time_s`` (clipped)."""
    v = max(float(ego.speed_mps[0]), 0.1)
    phi = float(ego.heading_rad[0])
    limit = np.radians(bike.max_steer_deg)
    return float(np.clip(detmath.atan(-phi * bike.wheelbase_m / (v * cfg.heading_time_s)), -limit, limit))


# -- the backup shield ---------------------------------------------------------------------------------------


@dataclass(frozen=True)
class BackupConfig:
    """The backup shield's prediction (``merge.shield = "backup"``; the module docstring)."""

    horizon_s: float = 3.0
    """The policy's step plus the backup's steps cover this long (s)."""
    decel_mps2: float = 4.5
    """The backup's braking (m/s^2, > 0): firmer than the comfortable 3.0 the policy may command, half the
    emergency deceleration (9.0) the vehicles' CACC may use."""
    heading_time_s: float = 0.5
    """The backup steers the heading back to zero over this time (s; ``merge.shield_heading_time_s``)."""
    aoi_inflation: bool = False
    """Lengthen each other vehicle's predicted box by its age of information x ``speed_uncertainty_mps`` at
    each end."""
    speed_uncertainty_mps: float = 2.0
    """The others' speed uncertainty for ``aoi_inflation`` (m/s)."""
    leader_decel_mps2: float = 0.0
    """The vehicles ahead of the ego (body centre ahead in x) are predicted braking at this rate until they stop
    (m/s^2; 0: constant velocity, as every other vehicle). Beliefs carry no acceleration; a leader braking behind
    a slow queue is what the constant-velocity prediction misses (docs/rl.md, "backup shield")."""
    road_edge_check: collision.RoadEdgeCheck = "footprint"
    """The road-edge test on the predicted bodies (``merge.road_edge_check``, the loop's Hard-C test)."""

    def __post_init__(self) -> None:
        lo, hi = BACKUP_HORIZON_RANGE_S
        require(lo <= self.horizon_s <= hi, "merge.shield_backup_horizon_s", self.horizon_s, f"{lo} .. {hi}")
        require(
            0 < self.decel_mps2 <= MAX_BACKUP_DECEL_MPS2,
            "merge.shield_backup_decel_mps2",
            self.decel_mps2,
            f"0 < decel <= {MAX_BACKUP_DECEL_MPS2}",
        )
        require(self.heading_time_s > 0, "merge.shield_heading_time_s", self.heading_time_s, "> 0")
        require(self.leader_decel_mps2 >= 0, "merge.shield_leader_decel_mps2", self.leader_decel_mps2, ">= 0")
        require(
            self.speed_uncertainty_mps >= 0,
            "merge.shield_speed_uncertainty_mps",
            self.speed_uncertainty_mps,
            ">= 0",
        )


@dataclass(frozen=True)
class Trajectory:
    """Predicted rear-axle poses of the ego at steps 1..T (arrays of shape (T,))."""

    x_m: NDArray[np.float64]
    y_m: NDArray[np.float64]
    heading_rad: NDArray[np.float64]


@dataclass(frozen=True)
class BackupVerdict:
    """What :func:`backup_verdict` found for one action."""

    action_safe: bool
    """The backup can still recover after the policy's step: apply the action."""
    backup_safe: bool
    """The backup from now on keeps clear (only tested when the action is unsafe; True otherwise)."""
    checked: int
    """How many other vehicles were predicted (those that can reach the ego, followers in its lane left out)."""
    backup_leaves_road: bool = False
    """The backup from now on would leave the road but hit no one (only tested when the action is unsafe): braking
    in the lane is then no fallback at all (near O it runs the ego off the acceleration lane's end), so the
    policy's action stays (:attr:`applies_backup`)."""

    @property
    def applies_backup(self) -> bool:
        """Replace the policy's action by the backup's step: the action is unsafe and the backup is not a road-edge
        dead end (where the backup would also collide, braking still lowers the impact speed)."""
        return not self.action_safe and not self.backup_leaves_road


def backup_bicycle(bike: bicycle.BicycleConfig, cfg: BackupConfig) -> bicycle.BicycleConfig:
    """The bicycle model the backup brakes on: the policy's, with a_min widened to -``decel_mps2`` (braking
    beyond the policy's comfortable limit is what a backup is for)."""
    return dataclasses.replace(bike, min_accel_mps2=min(bike.min_accel_mps2, -cfg.decel_mps2))


def backup_action(ego: bicycle.BicycleState, bike: bicycle.BicycleConfig, cfg: BackupConfig) -> tuple[float, float]:
    """The backup's command now: (-decel, lane-keeping steer)."""
    return -cfg.decel_mps2, hold_lane_steer_rad(ego, bike, cfg)


def horizon_steps(bike: bicycle.BicycleConfig, cfg: BackupConfig) -> int:
    return max(1, round(cfg.horizon_s / bike.step_s))


def rollout(
    ego: bicycle.BicycleState,
    first: tuple[float, float] | None,
    bike: bicycle.BicycleConfig,
    cfg: BackupConfig,
) -> Trajectory:
    """The ego's poses over the horizon: ``first`` (the policy's (a, delta), clipped to ``bike``'s limits) for one
    step, then the backup on :func:`backup_bicycle`; ``first = None`` is the backup from now.

    :func:`rampmerge.control.bicycle.step` and :func:`hold_lane_steer_rad` in plain floats (a test pins them
    equal): thirty numpy calls on one-element arrays would cost more than the whole check."""
    dt, wheelbase, tan_law = bike.step_s, bike.wheelbase_m, bike.steering_law == "tan"
    max_steer = bike.max_steer_rad
    rate = None if bike.max_steer_rate_deg_per_s is None else math.radians(bike.max_steer_rate_deg_per_s) * dt
    brake = -cfg.decel_mps2  # within backup_bicycle's limits by construction
    hold_time_s = cfg.heading_time_s
    v_min, v_max = bike.min_speed_mps, bike.max_speed_mps
    x, y, v = float(ego.x_m[0]), float(ego.y_m[0]), float(ego.speed_mps[0])
    phi, steer = float(ego.heading_rad[0]), float(ego.steer_rad[0])
    n = horizon_steps(bike, cfg)
    xs, ys, phis = np.empty(n), np.empty(n), np.empty(n)
    for k in range(n):
        if k == 0 and first is not None:
            accel, command = min(max(first[0], bike.min_accel_mps2), bike.max_accel_mps2), first[1]
        else:
            accel = brake
            command = min(max(scalar.atan(-phi * wheelbase / (max(v, 0.1) * hold_time_s)), -max_steer), max_steer)
        if rate is not None:
            command = steer + min(max(command - steer, -rate), rate)
        steer = min(max(command, -max_steer), max_steer)
        yaw = v * (scalar.tan(steer) if tan_law else steer) / wheelbase
        x += v * scalar.cos(phi) * dt
        y += v * scalar.sin(phi) * dt
        phi += yaw * dt
        v = min(max(v + accel * dt, v_min), v_max)
        xs[k], ys[k], phis[k] = x, y, phi
    return Trajectory(xs, ys, phis)


def _inflation_m(others: Kinematics, cfg: BackupConfig) -> NDArray[np.float64]:
    """How far each other vehicle's box is lengthened at each end (m)."""
    if not cfg.aoi_inflation:
        return np.zeros(len(others))
    age = np.nan_to_num(np.asarray(others.age_s, dtype=np.float64), nan=0.0, posinf=0.0)
    return np.maximum(age, 0.0) * cfg.speed_uncertainty_mps


def reachable(
    ego: bicycle.BicycleState, others: Kinematics, bike: bicycle.BicycleConfig, cfg: BackupConfig
) -> NDArray[np.bool_]:
    """The others that can touch the ego's predicted body within the horizon H (shape (n,)).

    The ego's body centre stays within R = (v_ego + a_max dT) H + L of where it is now (its speed never exceeds
    the first step's, and the centre swings by at most L about the rear axle); the other's centre runs along the
    segment from its centre now to v_other H ahead (constant velocity). Two boxes touch only with their centres
    within the sum of their half-diagonals (the other's grown by its inflation), so an other whose segment stays
    farther than R plus that sum from the ego's centre now can never be reached: the bound is exact for the
    prediction (it never changes a verdict), and it leaves out vehicles ahead that drive away."""
    cx, cy = bicycle.body_centre_from_rear_axle(ego.x_m[0], ego.y_m[0], ego.heading_rad[0], bike.wheelbase_m)
    ox, oy = bicycle.body_centre_from_rear_axle(others.x_m, others.y_m, others.heading_rad, bike.wheelbase_m)
    horizon_s = horizon_steps(bike, cfg) * bike.step_s
    v_ego = float(ego.speed_mps[0]) + max(bike.max_accel_mps2, 0.0) * bike.step_s
    radius = (
        v_ego * horizon_s + bike.wheelbase_m + scalar.hypot(bike.length_m, bike.width_m) + _inflation_m(others, cfg)
    )
    px, py = ox - cx, oy - cy  # from the ego's centre now to the other's
    dx = others.speed_mps * detmath.cos(others.heading_rad) * horizon_s  # the other's run over the horizon
    dy = others.speed_mps * detmath.sin(others.heading_rad) * horizon_s
    run_sq = dx * dx + dy * dy
    with np.errstate(invalid="ignore", divide="ignore"):
        s = np.where(run_sq > 0, np.clip(-(px * dx + py * dy) / run_sq, 0.0, 1.0), 0.0)
    return detmath.hypot(px + s * dx, py + s * dy) <= radius


def follower_in_lane(
    ego: bicycle.BicycleState, others: Kinematics, bike: bicycle.BicycleConfig, lane_width_m: float
) -> NDArray[np.bool_]:
    """Others wholly behind the ego (body centre at least one length behind in x) in its lane: on the same lane
    (:func:`~rampmerge.control.kinematics.lane_index`, where the ramp below the acceleration lane counts as the
    lane it feeds) or overlapping it laterally (body centres less than a width apart in y). Their distance is
    theirs to keep."""
    cx, cy = bicycle.body_centre_from_rear_axle(ego.x_m[0], ego.y_m[0], ego.heading_rad[0], bike.wheelbase_m)
    ox, oy = bicycle.body_centre_from_rear_axle(others.x_m, others.y_m, others.heading_rad, bike.wheelbase_m)
    same_lane = lane_index(oy, lane_width_m) == lane_index(np.asarray(cy), lane_width_m)
    return (cx - ox >= bike.length_m) & (same_lane | (np.abs(oy - cy) < bike.width_m))


def trajectory_collides(path: Trajectory, others: Kinematics, bike: bicycle.BicycleConfig, cfg: BackupConfig) -> bool:
    """Whether the ego's body on ``path`` overlaps another's (constant velocity, boxes inflated by AoI when set)
    at any step. All steps and vehicles at once; SAT only for the pairs whose centres are close enough to touch."""
    if len(others) == 0:
        return False
    t = np.arange(1, path.x_m.shape[0] + 1)[:, None] * bike.step_s  # (T, 1)
    cos, sin = detmath.cos(others.heading_rad), detmath.sin(others.heading_rad)
    run = predicted_run_m(path, others, bike, cfg, t)
    px, py = others.x_m + run * cos, others.y_m + run * sin  # (T, n)
    half = 0.5 * bike.wheelbase_m
    qx, qy = px + half * cos, py + half * sin
    ex, ey = bicycle.body_centre_from_rear_axle(path.x_m, path.y_m, path.heading_rad, bike.wheelbase_m)
    grow = _inflation_m(others, cfg)
    length = bike.length_m + 2.0 * grow  # (n,)
    reach = 0.5 * (scalar.hypot(bike.length_m, bike.width_m) + detmath.hypot(length, bike.width_m))
    close = detmath.hypot(qx - ex[:, None], qy - ey[:, None]) < reach
    if not close.any():
        return False
    ti, oj = np.nonzero(close)
    ego_boxes = collision.box_corners(ex[ti], ey[ti], path.heading_rad[ti], bike.length_m, bike.width_m)
    boxes = collision.box_corners(qx[ti, oj], qy[ti, oj], others.heading_rad[oj], length[oj], bike.width_m)
    return bool(collision.polygons_overlap(ego_boxes, boxes).any())


def predicted_run_m(
    path: Trajectory, others: Kinematics, bike: bicycle.BicycleConfig, cfg: BackupConfig, t: NDArray[np.float64]
) -> NDArray[np.float64]:
    """How far each other vehicle has driven along its heading at the times ``t`` ((T, 1) s): v t, or, for the
    vehicles ahead of the ego with ``cfg.leader_decel_mps2`` > 0, v t' - b t'^2 / 2 with t' = min(t, v / b)
    (braking to a stop). "Ahead": body centre ahead, in x, of the ego's at the path's first step (0.1 s from
    now). Never more than v t, so :func:`reachable`'s bound still holds."""
    if cfg.leader_decel_mps2 <= 0:
        return others.speed_mps * t
    v = np.maximum(np.asarray(others.speed_mps, dtype=np.float64), 0.0)
    b = cfg.leader_decel_mps2
    ego_cx, _ = bicycle.body_centre_from_rear_axle(
        float(path.x_m[0]), float(path.y_m[0]), float(path.heading_rad[0]), bike.wheelbase_m
    )
    ox, _ = bicycle.body_centre_from_rear_axle(others.x_m, others.y_m, others.heading_rad, bike.wheelbase_m)
    ahead = ox > ego_cx
    braking = np.minimum(t, v / b)
    return np.where(ahead, v * braking - 0.5 * b * braking * braking, v * t)


def trajectory_off_road(
    path: Trajectory, road: collision.RoadArea, bike: bicycle.BicycleConfig, cfg: BackupConfig
) -> bool:
    """Whether the ego's body on ``path`` leaves the road at any step (the loop's Hard-C road-edge test). For
    ``footprint`` only the bodies whose bounding box reaches into an off-road box get the SAT test (a body lies
    inside its bounding box, so the others cannot overlap)."""
    cx, cy = bicycle.body_centre_from_rear_axle(path.x_m, path.y_m, path.heading_rad, bike.wheelbase_m)
    if cfg.road_edge_check == "footprint":
        c, s = np.abs(detmath.cos(path.heading_rad)), np.abs(detmath.sin(path.heading_rad))
        hl, hw = 0.5 * bike.length_m, 0.5 * bike.width_m
        ex, ey = hl * c + hw * s, hl * s + hw * c  # half extents of the body's bounding box
        lo = np.stack([cx - ex, cy - ey], axis=-1)[:, None, :]  # (T, 1, 2)
        hi = np.stack([cx + ex, cy + ey], axis=-1)[:, None, :]
        off_lo, off_hi = _offroad_extents(road)  # (k, 2)
        touch = np.all((lo < off_hi) & (hi > off_lo), axis=-1).any(axis=1)
        if not touch.any():
            return False
        cx, cy, phi = cx[touch], cy[touch], path.heading_rad[touch]
    else:
        phi = path.heading_rad
    corners = collision.box_corners(cx, cy, phi, bike.length_m, bike.width_m)
    return bool(collision.road_edge_violation(corners, road, cfg.road_edge_check).any())


@functools.lru_cache(maxsize=8)
def _offroad_extents(road: collision.RoadArea) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    off = road.offroad_boxes()
    return off.min(axis=1), off.max(axis=1)


def trajectory_safe(
    path: Trajectory, others: Kinematics, road: collision.RoadArea, bike: bicycle.BicycleConfig, cfg: BackupConfig
) -> bool:
    return not trajectory_off_road(path, road, bike, cfg) and not trajectory_collides(path, others, bike, cfg)


def backup_verdict(
    ego: bicycle.BicycleState,
    accel_mps2: float,
    steer_rad: float,
    others: Kinematics,
    road: collision.RoadArea,
    bike: bicycle.BicycleConfig,
    cfg: BackupConfig,
) -> BackupVerdict:
    """Whether the policy's (a, delta) for one step, then the backup, stays clear of the other vehicles (those
    :func:`reachable`, followers in the ego's lane left out) and on ``road`` for ``cfg.horizon_s``; if not,
    whether the backup from now does. ``bike`` is the policy's bicycle model; ``others`` rear-axle kinematics
    from the controller's beliefs."""
    if len(others):
        keep = reachable(ego, others, bike, cfg) & ~follower_in_lane(ego, others, bike, road.geometry.lane_width_m)
    else:
        keep = None
    near = others if keep is None else others.subset(keep)
    if trajectory_safe(rollout(ego, (accel_mps2, steer_rad), bike, cfg), near, road, bike, cfg):
        return BackupVerdict(True, True, len(near))
    backup = rollout(ego, None, bike, cfg)
    off_road = trajectory_off_road(backup, road, bike, cfg)
    collides = trajectory_collides(backup, near, bike, cfg)
    return BackupVerdict(False, not (off_road or collides), len(near), off_road and not collides)
