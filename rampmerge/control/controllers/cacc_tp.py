"""CACC-TP: SUMO's CACC acceleration with the two-point steering model (:mod:`rampmerge.control.two_point`)."""

from __future__ import annotations

from dataclasses import dataclass

from rampmerge.beliefs.state import BeliefSet
from rampmerge.control import two_point
from rampmerge.control.bicycle import BicycleConfig
from rampmerge.control.controllers.command import ControllerContext, MergeCommand, MergeEgo


@dataclass(frozen=True)
class CaccTpController:
    two_point: two_point.TwoPointConfig
    wheelbase_m: float
    bicycle: BicycleConfig

    def __call__(self, ego: MergeEgo, believed: BeliefSet) -> MergeCommand:
        st = ego.state
        steer, tp = two_point.steer(ego.two_point, st.x_m, st.y_m, st.heading_rad, self.wheelbase_m, self.two_point)
        return MergeCommand(ego.cacc_accel_mps2, float(steer[0]), self.bicycle, two_point=tp)


def cacc_tp_controller(context: ControllerContext) -> CaccTpController:
    return CaccTpController(context.two_point, context.merge.wheelbase_m, context.bicycle)
