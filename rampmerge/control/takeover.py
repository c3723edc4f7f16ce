"""Merge takeover: a ramp vehicle driven by CACC-TP or the RL policy from P to O (numpy only, no SUMO).

A controller: it depends on the belief seam and its own configs only (the simulation wires it up in
:mod:`rampmerge.sim.wiring`). The loop (:mod:`rampmerge.sim.loop`) owns the order of a step; this module
holds what the takeover adds:

* **At P** (the first step a ramp vehicle is on the acceleration lane proper; netconvert's junction at P
  ends at front-bumper x = -173.3 m) the vehicle's bicycle state is initialised from SUMO's truth
  (front bumper -> rear axle, SUMO's heading and speed, steer 0) and SUMO's lane changing is switched off.
* **Each step** the controller gives (a, delta); :func:`rampmerge.control.bicycle.step` integrates it and
  the loop applies the pose with ``moveToXY(keepRoute=2)`` at the front bumper (SUMO's reference point).
  The bicycle state is authoritative: SUMO places the vehicle exactly there (a test pins it).
* **Hard-C** after every SUMO step: SAT of the body rectangle against every vehicle within
  ``merge.collision_range_m`` (their boxes from SUMO's truth), and the road-edge check. SUMO's own collision
  detection stays on beside it.
* **At O** (rear axle x >= 0) the vehicle is handed back to CACC and SUMO's default lane-change mode.
  Success means it got there with no Hard-C violation (with L = l the whole body is then past O, so it is
  inside the main lane).

Longitudinal command: the RL action's a, or, for CACC-TP and ``merge.lateral_only``, SUMO's CACC follow
speed turned into a = (v_cacc - v) / dT.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
from numpy.typing import NDArray

from rampmerge import detmath
from rampmerge.beliefs.state import BeliefSet
from rampmerge.control import bicycle, collision, mdp, shield, two_point
from rampmerge.control.merge_config import MergeConfig
from rampmerge.control.policy_numpy import NumpyPolicy
from rampmerge.control.reward import Neighbour
from rampmerge.detmath import scalar
from rampmerge.errors import ConfigError

#: SUMO's default lane-change mode (restored at O) and "no lane changes of SUMO's own" (during takeover).
SUMO_DEFAULT_LANE_CHANGE_MODE = 1621
NO_LANE_CHANGE_MODE = 0

REPO_ROOT = Path(__file__).resolve().parents[2]


def resolve_policy_path(path: str) -> Path:
    """``merge.policy`` as given, else relative to the repository root (so shipped ``models/`` work anywhere)."""
    p = Path(path)
    if p.is_file() or p.is_absolute():
        return p
    return REPO_ROOT / p


@dataclass(frozen=True)
class TakeoverSetup:
    """Everything the takeover needs, already resolved from the experiment config (by the simulation)."""

    merge: MergeConfig
    bicycle: bicycle.BicycleConfig
    two_point: two_point.TwoPointConfig
    road: collision.RoadArea
    """The drivable area for the road-edge check."""


def admit_every_vehicle(vehicle_id: str) -> bool:
    return True


@dataclass
class MergeVehicle:
    """One taken-over vehicle: its bicycle state and what the reward and the metrics need."""

    vehicle_id: str
    mode: str
    """"rl" or "cacc-tp"."""
    state: bicycle.BicycleState
    since_s: float
    tp: two_point.TwoPointState | None = None
    prev_heading_rad: float = 0.0
    """Heading before the last bicycle step (r_theta's Phi')."""
    last_accel_mps2: float = 0.0
    """The last applied (clipped) acceleration."""
    accels: list[float] = field(default_factory=list)
    steers: list[float] = field(default_factory=list)
    lateral_accels: list[float] = field(default_factory=list)
    violation: str = ""
    """First Hard-C violation ("collision" or "road_edge"), "" while none."""
    shielded_steps: int = 0
    """Steps in which the safety shield replaced the policy's action."""
    backup_unsafe_steps: int = 0
    """Backup shield: replaced steps in which even the backup from now was predicted to collide (applied anyway:
    braking lowers the impact speed; where it would only leave the road the policy's action stays, uncounted)."""

    @property
    def x_m(self) -> float:
        return float(self.state.x_m[0])


class MergeTakeover:
    """State of every taken-over vehicle of one episode, and the pure parts of its control."""

    def __init__(
        self,
        setup: TakeoverSetup,
        policy: NumpyPolicy | None = None,
        load_policy: bool = True,
        gap_scale_m: float | None = None,
        admit_rl: Callable[[str], bool] = admit_every_vehicle,
    ) -> None:
        """``gap_scale_m`` is the observation's dx divisor when no policy is loaded (the RL environment's, which
        may also replace :attr:`observation` whole, see :meth:`use_observation`); with a policy, the observation
        it was trained on (set and every divisor, from its file) is used, and a lateral-only policy steers while
        CACC keeps the longitudinal command whatever ``merge.lateral_only`` says. ``admit_rl(vehicle_id)`` says
        whether a new vehicle may be driven by RL (the RL environment refuses when its agent slots are full; the
        vehicle then falls back to CACC-TP)."""
        self.setup = setup
        self.merge: MergeConfig = setup.merge
        self.bicycle = setup.bicycle
        self.two_point = setup.two_point
        self.shield = shield.ShieldConfig(
            horizon_s=self.merge.shield_horizon_s, heading_time_s=self.merge.shield_heading_time_s
        )
        self.backup = shield.BackupConfig(
            horizon_s=self.merge.shield_backup_horizon_s,
            decel_mps2=self.merge.shield_backup_decel_mps2,
            heading_time_s=self.merge.shield_heading_time_s,
            aoi_inflation=self.merge.shield_aoi_inflation,
            speed_uncertainty_mps=self.merge.shield_speed_uncertainty_mps,
            leader_decel_mps2=self.merge.shield_leader_decel_mps2,
            road_edge_check=self.merge.road_edge_check,
        )
        self.road = setup.road
        self.length_m = setup.bicycle.length_m
        self.width_m = setup.bicycle.width_m
        self.admit_rl = admit_rl
        if policy is None and self.merge.controller == "rl" and load_policy:
            path = resolve_policy_path(self.merge.policy)
            if not path.is_file():
                raise ConfigError("merge.policy", self.merge.policy, "an existing .npz exported by rampmerge.rl")
            policy = NumpyPolicy.load(path)
        self.policy = policy
        self.lateral_only = self.merge.lateral_only or (policy is not None and policy.lateral_only)
        """Whether RL steers only (CACC gives a): the config's switch, or a lateral-only policy."""
        self.rl_bicycle = self.bicycle
        """The RL vehicles' bicycle model: the config's, with the policy's trained steering-rate limit when the
        config sets none (a policy trained under a limit would otherwise steer at rates it never learnt)."""
        if (
            policy is not None
            and policy.steer_rate_limit_deg_per_s > 0
            and self.bicycle.max_steer_rate_deg_per_s is None
        ):
            self.rl_bicycle = dataclasses.replace(
                self.bicycle, max_steer_rate_deg_per_s=policy.steer_rate_limit_deg_per_s
            )
        obs = mdp.ObservationConfig(wheelbase_m=self.merge.wheelbase_m, geometry=setup.road.geometry)
        if policy is not None:
            obs = policy.observation.config(self.merge.wheelbase_m, setup.road.geometry)
        elif gap_scale_m is not None:
            obs = dataclasses.replace(obs, gap_scale_m=gap_scale_m)
        self.observation = obs
        self.active: dict[str, MergeVehicle] = {}
        self.outcomes: dict[str, str] = {}
        """Finished vehicles: "success", "collision", "road_edge" (first violation), "timeout" (episode end)."""

    def use_observation(self, observation: mdp.ObservationConfig) -> None:
        """Observe with ``observation`` (the RL environment's set and divisors, when no policy is loaded)."""
        self.observation = observation

    # -- geometry ----------------------------------------------------------------------------------------
    def rear_axle(self, x_m: float, y_m: float, heading_rad: float) -> tuple[float, float]:
        x, y = bicycle.rear_axle_from_front_bumper(x_m, y_m, heading_rad, self.length_m, self.merge.wheelbase_m)
        return float(x), float(y)

    def front_bumper(self, mv: MergeVehicle) -> tuple[float, float, float]:
        st = mv.state
        x, y = bicycle.front_bumper_from_rear_axle(
            st.x_m, st.y_m, st.heading_rad, self.length_m, self.merge.wheelbase_m
        )
        return float(x[0]), float(y[0]), float(st.heading_rad[0])

    def boxes_from_front(self, x_m: NDArray, y_m: NDArray, heading_rad: NDArray) -> NDArray[np.float64]:
        """Body rectangles (n, 4, 2) of vehicles given by front-bumper positions (SUMO's reference point)."""
        half = 0.5 * self.length_m
        return collision.box_corners(
            x_m - half * detmath.cos(heading_rad),
            y_m - half * detmath.sin(heading_rad),
            heading_rad,
            self.length_m,
            self.width_m,
        )

    def box_of(self, mv: MergeVehicle) -> NDArray[np.float64]:
        st = mv.state
        cx, cy = bicycle.body_centre_from_rear_axle(st.x_m, st.y_m, st.heading_rad, self.merge.wheelbase_m)
        # with overhangs split evenly the body centre lies L / 2 ahead of the rear axle
        return collision.box_corners(cx, cy, st.heading_rad, self.length_m, self.width_m)[0]

    # -- takeover ------------------------------------------------------------------------------------------
    def take_over(
        self, vehicle_id: str, time_s: float, x_m: float, y_m: float, speed_mps: float, heading: float
    ) -> MergeVehicle:
        mode = "rl" if self.merge.controller == "rl" and self.admit_rl(vehicle_id) else "cacc-tp"
        xr, yr = self.rear_axle(x_m, y_m, heading)
        state = bicycle.BicycleState.of(xr, yr, speed_mps, heading, 0.0)
        tp = two_point.initial_state(xr, yr, heading, self.merge.wheelbase_m, self.two_point)
        mv = MergeVehicle(vehicle_id, mode, state, time_s, tp=tp, prev_heading_rad=heading)
        self.active[vehicle_id] = mv
        return mv

    def hard_check(self, mv: MergeVehicle, ids: list[str], corners: NDArray, ref_xy: NDArray) -> str:
        """ "collision", "road_edge" or "" for the vehicle's current pose (collision wins)."""
        box = self.box_of(mv)
        st = mv.state
        near = [
            i
            for i, vid in enumerate(ids)
            if vid != mv.vehicle_id
            and scalar.hypot(ref_xy[i, 0] - st.x_m[0], ref_xy[i, 1] - st.y_m[0]) <= self.merge.collision_range_m
        ]
        if near and collision.vehicles_collide(box, corners[near]).any():
            return "collision"
        if collision.road_edge_violation(box, self.road, self.merge.road_edge_check):
            return "road_edge"
        return ""

    # -- observation -----------------------------------------------------------------------------------------
    def others_of(self, mv: MergeVehicle, believed: BeliefSet) -> mdp.Kinematics:
        """Every believed vehicle but the ego, as rear-axle kinematics (beliefs carry front-bumper positions)."""
        rows = [b for b in believed.beliefs if b.vehicle_id != mv.vehicle_id]
        if not rows:
            return mdp.Kinematics.of(np.zeros(0), np.zeros(0), np.zeros(0), np.zeros(0))
        x = np.array([b.x_m for b in rows])
        y = np.array([b.y_m for b in rows])
        phi = np.array([b.heading_rad for b in rows])
        xr, yr = bicycle.rear_axle_from_front_bumper(x, y, phi, self.length_m, self.merge.wheelbase_m)
        # age of information (ground truth: at_s = generated_s; an unknown sampling instant counts as fresh)
        age = np.nan_to_num(believed.at_s - np.array([b.generated_s for b in rows]), nan=0.0)
        return mdp.Kinematics.of(xr, yr, np.array([b.speed_mps for b in rows]), phi, np.maximum(age, 0.0))

    def observe(
        self, mv: MergeVehicle, believed: BeliefSet
    ) -> tuple[NDArray[np.float64], Neighbour | None, Neighbour | None]:
        """Normalised observation (``observation.dim``,) and the believed leader / follower (for the reward)."""
        return self.observation_among(mv, self.others_of(mv, believed))

    def observation_among(
        self, mv: MergeVehicle, others: mdp.Kinematics
    ) -> tuple[NDArray[np.float64], Neighbour | None, Neighbour | None]:
        """:meth:`observe` with the other vehicles' rear-axle kinematics already built."""
        st = mv.state
        ego = mdp.Kinematics.of(st.x_m, st.y_m, st.speed_mps, st.heading_rad)
        obs, nb = mdp.build_observation(ego, others, self.observation, steer_rad=st.steer_rad)

        def neighbour(j: int) -> Neighbour | None:
            if j < 0:
                return None
            return Neighbour(float(others.x_m[j]), float(others.speed_mps[j]), float(others.heading_rad[j]))

        return obs[0], neighbour(int(nb.leader[0])), neighbour(int(nb.follower[0]))

    # -- control ----------------------------------------------------------------------------------------------
    def command(
        self,
        mv: MergeVehicle,
        believed: BeliefSet,
        cacc_speed_mps: float | None,
        action: tuple[float, float] | None,
    ) -> None:
        """Advance ``mv``'s bicycle state by one step under its controller.

        ``cacc_speed_mps`` is SUMO's CACC answer for the vehicle (needed by CACC-TP and lateral-only RL);
        ``action`` is an external (a, delta) for RL (training), else the policy acts on the observation (a
        lateral-only policy gives delta alone).
        """
        st = mv.state
        dt = self.bicycle.step_s
        v = float(st.speed_mps[0])
        cacc_accel = None if cacc_speed_mps is None else (cacc_speed_mps - v) / dt
        if mv.mode == "cacc-tp":
            steer, mv.tp = two_point.steer(
                mv.tp, st.x_m, st.y_m, st.heading_rad, self.merge.wheelbase_m, self.two_point
            )
            accel = cacc_accel
            steer_cmd = float(steer[0])
        model = self.rl_bicycle if mv.mode == "rl" else self.bicycle
        if mv.mode != "cacc-tp":
            shielded = self.merge.shield != "none"
            others = self.others_of(mv, believed) if action is None or shielded else None
            if action is None:
                obs, _, _ = self.observation_among(mv, others)
                action = tuple(float(u) for u in self.policy.act(obs))
                if len(action) == 1:  # a lateral-only policy: delta alone
                    action = (math.nan, action[0])
            accel, steer_cmd = action
            if self.lateral_only:
                accel = cacc_accel
            if self.merge.shield == "predictive" and shield.predicted_conflict(
                st, accel, steer_cmd, others, self.rl_bicycle, self.shield
            ):
                fallback_accel = accel if cacc_accel is None else cacc_accel
                accel, steer_cmd = fallback_accel, shield.hold_lane_steer_rad(st, self.rl_bicycle, self.shield)
                mv.shielded_steps += 1
            elif self.merge.shield == "backup":
                verdict = shield.backup_verdict(st, accel, steer_cmd, others, self.road, self.rl_bicycle, self.backup)
                if verdict.applies_backup:
                    accel, steer_cmd = shield.backup_action(st, self.rl_bicycle, self.backup)
                    model = shield.backup_bicycle(self.rl_bicycle, self.backup)
                    mv.shielded_steps += 1
                    mv.backup_unsafe_steps += not verdict.backup_safe
        mv.prev_heading_rad = float(st.heading_rad[0])
        new = bicycle.step(st, accel, steer_cmd, model)
        mv.last_accel_mps2 = float(np.clip(accel, model.min_accel_mps2, model.max_accel_mps2))
        mv.state = new
        mv.accels.append(mv.last_accel_mps2)
        mv.steers.append(float(new.steer_rad[0]))
        mv.lateral_accels.append(float(bicycle.lateral_accel_mps2(v, new.steer_rad[0], self.bicycle)))

    def finish(self, vehicle_id: str, outcome: str) -> MergeVehicle:
        mv = self.active.pop(vehicle_id)
        self.outcomes[vehicle_id] = outcome
        return mv


def outcome_counts(outcomes: Mapping[str, str]) -> dict[str, int]:
    """Per-vehicle outcome counts (success, collision, road_edge, timeout)."""
    values = list(outcomes.values())
    return {k: values.count(k) for k in ("success", "collision", "road_edge", "timeout")}
