"""What a merge controller sees at one step, what it answers, and what its factory is built from."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

from rampmerge.beliefs.state import BeliefSet
from rampmerge.control.bicycle import BicycleConfig, BicycleState
from rampmerge.control.collision import RoadArea
from rampmerge.control.mdp import ObservationConfig
from rampmerge.control.merge_config import MergeConfig
from rampmerge.control.policy_numpy import NumpyPolicy
from rampmerge.control.two_point import TwoPointConfig, TwoPointState


@dataclass(frozen=True)
class MergeEgo:
    """One taken-over vehicle at one step, as its controller sees it."""

    vehicle_id: str
    state: BicycleState
    """Its bicycle state (rear axle), authoritative for its pose."""
    two_point: TwoPointState | None
    """CACC-TP's steering memory (initialised at P for every vehicle)."""
    cacc_accel_mps2: float | None
    """SUMO's CACC follow speed on the vehicle's beliefs as an acceleration, (v_cacc - v) / dT (m/s^2)."""
    action: tuple[float, float] | None = None
    """An external (a, delta) for the learned controller (the RL environment's), else None."""


@dataclass(frozen=True)
class MergeCommand:
    """A controller's answer: the command, the bicycle model it is integrated on, and what it reports."""

    accel_mps2: float
    steer_rad: float
    model: BicycleConfig
    two_point: TwoPointState | None = None
    """CACC-TP's next steering memory (None: the vehicle keeps its own)."""
    shielded: bool = False
    """A shield replaced the policy's action."""
    backup_unsafe: bool = False
    """The backup shield replaced it although even the backup was predicted to collide."""


@dataclass(frozen=True)
class ControllerContext:
    """What a controller factory picks its own config from (resolved by the simulation's wiring)."""

    merge: MergeConfig
    bicycle: BicycleConfig
    """The config's bicycle model."""
    two_point: TwoPointConfig
    road: RoadArea
    policy: NumpyPolicy | None
    """The loaded policy for ``merge.controller = "rl"`` (None when the RL environment supplies actions)."""
    observation: ObservationConfig
    """The learned controller's observation (the policy's set and divisors, or the RL environment's)."""
    rl_bicycle: BicycleConfig
    """The learned controller's bicycle model (the config's, with the policy's trained steering-rate limit)."""
    lateral_only: bool
    """The learned controller steers only; CACC gives a."""


MergeController = Callable[[MergeEgo, BeliefSet], MergeCommand]
ControllerFactory = Callable[[ControllerContext], MergeController]
