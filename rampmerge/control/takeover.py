"""Merge takeover, the controller side: a ramp vehicle driven from P to O by its controller (numpy only, no SUMO).

The simulation wires this up (:mod:`rampmerge.sim.wiring`, which also loads the policy), judges the vehicles on
SUMO's truth (:mod:`rampmerge.sim.referee`) and owns the order of a step (:mod:`rampmerge.sim.loop`). This
module holds what the controllers add:

* **At P** (the first step a ramp vehicle is on the acceleration lane proper; netconvert's junction at P
  ends at front-bumper x = -173.3 m) :meth:`MergeControl.start` initialises the vehicle's bicycle state from
  SUMO's truth (front bumper -> rear axle, SUMO's heading and speed, steer 0) and picks its controller.
* **Each step** :meth:`MergeControl.command` asks the vehicle's controller
  (:mod:`rampmerge.control.controllers`, by ``merge.controller``) for (a, delta) and integrates it with
  :func:`rampmerge.control.bicycle.step`; the loop applies the pose with ``moveToXY(keepRoute=2)`` at the front
  bumper (SUMO's reference point). The bicycle state is authoritative: SUMO places the vehicle exactly there.

Longitudinal command: the RL action's a, or, for CACC-TP and ``merge.lateral_only``, SUMO's CACC follow
speed turned into a = (v_cacc - v) / dT.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np
from numpy.typing import NDArray

from rampmerge.beliefs.state import BeliefSet
from rampmerge.control import bicycle, collision, kinematics, mdp, two_point
from rampmerge.control.controller_registry import controller_factory
from rampmerge.control.controllers.command import ControllerContext, MergeController, MergeEgo
from rampmerge.control.controllers.rl import observation_among, others_of
from rampmerge.control.merge_config import MergeConfig
from rampmerge.control.policy_numpy import NumpyPolicy
from rampmerge.control.reward import Neighbour

#: The controller a vehicle falls back to when the learned controller does not admit it.
FALLBACK_MODE = "cacc-tp"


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
    """The controller that drives it: ``merge.controller``, or "cacc-tp" where RL did not admit it."""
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
    """First Hard-C violation ("collision" or "road_edge"), "" while none (the referee's finding)."""
    shielded_steps: int = 0
    """Steps in which the safety shield replaced the policy's action."""
    backup_unsafe_steps: int = 0
    """Backup shield: replaced steps in which even the backup from now was predicted to collide (applied anyway:
    braking lowers the impact speed; where it would only leave the road the policy's action stays, uncounted)."""

    @property
    def x_m(self) -> float:
        return float(self.state.x_m[0])


class MergeControl:
    """The controllers of one episode's taken-over vehicles: start at P, observe, command."""

    def __init__(
        self,
        setup: TakeoverSetup,
        policy: NumpyPolicy | None = None,
        gap_scale_m: float | None = None,
        admit_rl: Callable[[str], bool] = admit_every_vehicle,
    ) -> None:
        """``policy`` is the loaded policy of ``merge.controller = "rl"`` (None: the RL environment supplies every
        action). ``gap_scale_m`` is the observation's dx divisor when no policy is given (the RL environment's,
        which may also replace :attr:`observation` whole, see :meth:`use_observation`); with a policy, the
        observation it was trained on (set and every divisor, from its file) is used, and a lateral-only policy
        steers while CACC keeps the longitudinal command whatever ``merge.lateral_only`` says.
        ``admit_rl(vehicle_id)`` says whether a new vehicle may be driven by RL (the RL environment refuses when
        its agent slots are full; the vehicle then falls back to CACC-TP)."""
        self.setup = setup
        self.merge: MergeConfig = setup.merge
        self.bicycle = setup.bicycle
        self.two_point = setup.two_point
        self.road = setup.road
        self.length_m = setup.bicycle.length_m
        self.admit_rl = admit_rl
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
        self._controllers: dict[str, MergeController] = {}

    def use_observation(self, observation: mdp.ObservationConfig) -> None:
        """Observe with ``observation`` (the RL environment's set and divisors, when no policy is loaded)."""
        self.observation = observation
        self._controllers.clear()

    def context(self) -> ControllerContext:
        """What the controller factories are built from."""
        return ControllerContext(
            self.merge, self.bicycle, self.two_point, self.road, self.policy, self.observation, self.rl_bicycle,
            self.lateral_only,
        )  # fmt: skip

    def controller(self, mode: str) -> MergeController:
        """The controller named ``mode`` (built on first use from the registry)."""
        found = self._controllers.get(mode)
        if found is None:
            found = self._controllers[mode] = controller_factory(mode)(self.context())
        return found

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

    # -- takeover at P -------------------------------------------------------------------------------------
    def mode_for(self, vehicle_id: str) -> str:
        """The controller a vehicle taken over now gets: ``merge.controller``, unless RL does not admit it."""
        controller = self.merge.controller
        if controller == "rl" and not self.admit_rl(vehicle_id):
            return FALLBACK_MODE
        return controller

    def start(
        self, vehicle_id: str, time_s: float, x_m: float, y_m: float, speed_mps: float, heading: float
    ) -> MergeVehicle:
        """The vehicle at P, from SUMO's truth of its front bumper, with its controller picked."""
        mode = self.mode_for(vehicle_id)
        xr, yr = self.rear_axle(x_m, y_m, heading)
        state = bicycle.BicycleState.of(xr, yr, speed_mps, heading, 0.0)
        tp = two_point.initial_state(xr, yr, heading, self.merge.wheelbase_m, self.two_point)
        return MergeVehicle(vehicle_id, mode, state, time_s, tp=tp, prev_heading_rad=heading)

    # -- observation -----------------------------------------------------------------------------------------
    def others_of(self, mv: MergeVehicle, believed: BeliefSet) -> kinematics.Kinematics:
        """Every believed vehicle but the ego, as rear-axle kinematics (beliefs carry front-bumper positions)."""
        return others_of(mv.vehicle_id, believed, self.length_m, self.merge.wheelbase_m)

    def observe(
        self, mv: MergeVehicle, believed: BeliefSet
    ) -> tuple[NDArray[np.float64], Neighbour | None, Neighbour | None]:
        """Normalised observation (``observation.dim``,) and the believed leader / follower (for the reward)."""
        return observation_among(mv.state, self.others_of(mv, believed), self.observation)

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
        v = float(st.speed_mps[0])
        cacc_accel = None if cacc_speed_mps is None else (cacc_speed_mps - v) / self.bicycle.step_s
        cmd = self.controller(mv.mode)(MergeEgo(mv.vehicle_id, st, mv.tp, cacc_accel, action), believed)
        if cmd.two_point is not None:
            mv.tp = cmd.two_point
        mv.shielded_steps += cmd.shielded
        mv.backup_unsafe_steps += cmd.backup_unsafe
        model = cmd.model
        mv.prev_heading_rad = float(st.heading_rad[0])
        new = bicycle.step(st, cmd.accel_mps2, cmd.steer_rad, model)
        mv.last_accel_mps2 = float(np.clip(cmd.accel_mps2, model.min_accel_mps2, model.max_accel_mps2))
        mv.state = new
        mv.accels.append(mv.last_accel_mps2)
        mv.steers.append(float(new.steer_rad[0]))
        mv.lateral_accels.append(float(bicycle.lateral_accel_mps2(v, new.steer_rad[0], self.bicycle)))
