"""The shields on the learned controller's action, one per ``merge.shield`` value (:data:`SHIELD_MODES`).

A shield takes the policy's (a, delta) with the ego's bicycle state and the others' believed rear-axle
kinematics and gives the command to apply (the predictions are :mod:`rampmerge.control.shield`'s).
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import ClassVar, Protocol

from rampmerge.control import shield
from rampmerge.control.bicycle import BicycleConfig, BicycleState
from rampmerge.control.collision import RoadArea
from rampmerge.control.controllers.command import ControllerContext, MergeCommand
from rampmerge.control.kinematics import Kinematics


class Shield(Protocol):
    needs_others: bool
    """Whether it reads the other vehicles (the controller builds them only when someone does)."""

    def __call__(
        self,
        state: BicycleState,
        accel_mps2: float,
        steer_rad: float,
        others: Kinematics | None,
        cacc_accel_mps2: float | None,
    ) -> MergeCommand: ...


@dataclass(frozen=True)
class NoShield:
    """``merge.shield = "none"``: the policy's action as it is."""

    bicycle: BicycleConfig
    needs_others: ClassVar[bool] = False

    def __call__(
        self,
        state: BicycleState,
        accel_mps2: float,
        steer_rad: float,
        others: Kinematics | None,
        cacc_accel_mps2: float | None,
    ) -> MergeCommand:
        return MergeCommand(accel_mps2, steer_rad, self.bicycle)


@dataclass(frozen=True)
class PredictiveShield:
    """``merge.shield = "predictive"``: an action predicted to collide within the horizon is replaced by CACC's
    acceleration and the lane-keeping steering."""

    bicycle: BicycleConfig
    config: shield.ShieldConfig
    needs_others: ClassVar[bool] = True

    def __call__(
        self,
        state: BicycleState,
        accel_mps2: float,
        steer_rad: float,
        others: Kinematics | None,
        cacc_accel_mps2: float | None,
    ) -> MergeCommand:
        if shield.predicted_conflict(state, accel_mps2, steer_rad, others, self.bicycle, self.config):
            fallback_accel = accel_mps2 if cacc_accel_mps2 is None else cacc_accel_mps2
            steer = shield.hold_lane_steer_rad(state, self.bicycle, self.config)
            return MergeCommand(fallback_accel, steer, self.bicycle, shielded=True)
        return MergeCommand(accel_mps2, steer_rad, self.bicycle)


@dataclass(frozen=True)
class BackupShield:
    """``merge.shield = "backup"``: an action after which the backup can no longer keep clear and on the road is
    replaced by the backup's step, braked on the backup's bicycle model."""

    bicycle: BicycleConfig
    config: shield.BackupConfig
    road: RoadArea
    needs_others: ClassVar[bool] = True

    def __call__(
        self,
        state: BicycleState,
        accel_mps2: float,
        steer_rad: float,
        others: Kinematics | None,
        cacc_accel_mps2: float | None,
    ) -> MergeCommand:
        verdict = shield.backup_verdict(state, accel_mps2, steer_rad, others, self.road, self.bicycle, self.config)
        if not verdict.applies_backup:
            return MergeCommand(accel_mps2, steer_rad, self.bicycle)
        accel, steer = shield.backup_action(state, self.bicycle, self.config)
        model = shield.backup_bicycle(self.bicycle, self.config)
        return MergeCommand(accel, steer, model, shielded=True, backup_unsafe=not verdict.backup_safe)


def no_shield(context: ControllerContext) -> NoShield:
    return NoShield(context.rl_bicycle)


def predictive_shield(context: ControllerContext) -> PredictiveShield:
    m = context.merge
    return PredictiveShield(
        context.rl_bicycle, shield.ShieldConfig(horizon_s=m.shield_horizon_s, heading_time_s=m.shield_heading_time_s)
    )


def backup_shield(context: ControllerContext) -> BackupShield:
    m = context.merge
    config = shield.BackupConfig(
        horizon_s=m.shield_backup_horizon_s,
        decel_mps2=m.shield_backup_decel_mps2,
        heading_time_s=m.shield_heading_time_s,
        aoi_inflation=m.shield_aoi_inflation,
        speed_uncertainty_mps=m.shield_speed_uncertainty_mps,
        leader_decel_mps2=m.shield_leader_decel_mps2,
        road_edge_check=m.road_edge_check,
    )
    return BackupShield(context.rl_bicycle, config, context.road)


#: ``merge.shield`` -> the factory of its shield (adding a shield: its class here, its factory, one line).
SHIELD_MODES: dict[str, Callable[[ControllerContext], Shield]] = {
    "none": no_shield,
    "predictive": predictive_shield,
    "backup": backup_shield,
}
