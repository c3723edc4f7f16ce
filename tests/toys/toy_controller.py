"""A toy merge controller: steer towards the main-lane centre at a fixed steering rate, CACC's acceleration.

It is the example of docs/architecture.md ("how to add a controller"): this file and no library change, since
``merge.controller`` accepts a ``"module:function"`` factory (or a name given to
:func:`rampmerge.control.controller_registry.register_controller`).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from rampmerge.beliefs.state import BeliefSet
from rampmerge.control.bicycle import BicycleConfig
from rampmerge.control.controllers.command import ControllerContext, MergeCommand, MergeEgo

STEER_RATE_DEG_PER_S = 2.0
"""How fast the toy turns its wheels, always (deg/s)."""
MAX_HEADING_RAD = 0.05
"""The heading it aims for while away from the lane centre (rad)."""
HEADING_GAIN_RAD_PER_M = 0.05
"""Aimed heading per metre of lateral error (rad/m), capped by MAX_HEADING_RAD."""


@dataclass(frozen=True)
class ToLaneCentre:
    target_y_m: float
    step_rad: float
    """The steering change of every step (rad): the rate times dT."""
    bicycle: BicycleConfig

    def __call__(self, ego: MergeEgo, believed: BeliefSet) -> MergeCommand:
        st = ego.state
        y, heading, steer = float(st.y_m[0]), float(st.heading_rad[0]), float(st.steer_rad[0])
        aim = min(max(HEADING_GAIN_RAD_PER_M * (self.target_y_m - y), -MAX_HEADING_RAD), MAX_HEADING_RAD)
        turn = self.step_rad if aim > heading else -self.step_rad
        return MergeCommand(ego.cacc_accel_mps2, steer + turn, self.bicycle)


def toy_controller(context: ControllerContext) -> ToLaneCentre:
    """The factory ``merge.controller`` names: the toy's own config from the run's."""
    step_rad = math.radians(STEER_RATE_DEG_PER_S) * context.bicycle.step_s
    return ToLaneCentre(target_y_m=0.0, step_rad=step_rad, bicycle=context.bicycle)
