"""The referee of the merge takeover: the taken-over vehicles of one episode, judged on SUMO's truth.

It keeps the registry (the vehicles under takeover from P, and each finished vehicle's outcome) and runs the
Hard-C checks after every SUMO step: SAT of the vehicle's body rectangle against every vehicle within
``merge.collision_range_m`` (their boxes from SUMO's truth), and the road-edge check
(:mod:`rampmerge.control.collision` holds the geometry). SUMO's own collision detection stays on beside it.
A vehicle finishes at O (rear axle x >= 0), on a violation when ``merge.on_violation = "remove"``, or at the
episode's end; success means it reached O with no Hard-C violation (with L = l the whole body is then past O,
so it is inside the main lane).
"""

from __future__ import annotations

from collections.abc import Mapping

import numpy as np
from numpy.typing import NDArray

from rampmerge.beliefs.state import VehicleState
from rampmerge.control import bicycle, collision
from rampmerge.control.takeover import MergeVehicle, TakeoverSetup
from rampmerge.detmath import scalar
from rampmerge.sim.session import OFF_ROAD

#: The outcomes of a taken-over vehicle, in the order the tables count them.
OUTCOMES = ("success", "collision", "road_edge", "timeout")


class Referee:
    """The registry of one episode's taken-over vehicles and their Hard-C checks."""

    def __init__(self, setup: TakeoverSetup) -> None:
        self.merge = setup.merge
        self.road = setup.road
        self.length_m = setup.bicycle.length_m
        self.width_m = setup.bicycle.width_m
        self.active: dict[str, MergeVehicle] = {}
        """The vehicles under takeover now, by id."""
        self.outcomes: dict[str, str] = {}
        """Finished vehicles: "success", "collision", "road_edge" (first violation), "timeout" (episode end)."""

    def due_at_p(self, vehicle_id: str, state: VehicleState, origin: str | None, acceleration_lane_id: str) -> bool:
        """Whether a vehicle is taken over now: a ramp vehicle, never taken over before, on the acceleration lane
        proper (the first such step is P)."""
        return (
            vehicle_id not in self.active
            and vehicle_id not in self.outcomes
            and origin == "ramp"
            and state.lane_id == acceleration_lane_id
        )

    @staticmethod
    def reached_o(mv: MergeVehicle) -> bool:
        """O: the rear axle at x >= 0 (the vehicle is handed back to CACC)."""
        return mv.x_m >= 0.0

    def take_over(self, mv: MergeVehicle) -> MergeVehicle:
        """Register a vehicle taken over at P."""
        self.active[mv.vehicle_id] = mv
        return mv

    def finish(self, vehicle_id: str, outcome: str) -> MergeVehicle:
        """End a vehicle's takeover with ``outcome``."""
        mv = self.active.pop(vehicle_id)
        self.outcomes[vehicle_id] = outcome
        return mv

    # -- Hard-C ---------------------------------------------------------------------------------------------
    def hard_checks(self, truth: Mapping[str, VehicleState]) -> dict[str, str]:
        """The Hard-C finding ("collision", "road_edge" or "") of every active vehicle in ``truth``, against the
        boxes of every vehicle SUMO reports."""
        ids = list(truth)
        xs = np.array([s.x_m for s in truth.values()])
        ys = np.array([s.y_m for s in truth.values()])
        phis = np.array([s.heading_rad for s in truth.values()])
        corners = collision.boxes_from_front_bumper(xs, ys, phis, self.length_m, self.width_m)
        ref_xy = np.stack([xs, ys], axis=-1).reshape(-1, 2)
        # off every lane of the net (SUMO found none for the pose) is a road-edge violation as well
        return {
            vid: "road_edge" if truth[vid].road == OFF_ROAD else self.hard_check(mv, ids, corners, ref_xy)
            for vid, mv in self.active.items()
            if vid in truth
        }

    def box_of(self, mv: MergeVehicle) -> NDArray[np.float64]:
        st = mv.state
        cx, cy = bicycle.body_centre_from_rear_axle(st.x_m, st.y_m, st.heading_rad, self.merge.wheelbase_m)
        # with overhangs split evenly the body centre lies L / 2 ahead of the rear axle
        return collision.box_corners(cx, cy, st.heading_rad, self.length_m, self.width_m)[0]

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


def outcome_counts(outcomes: Mapping[str, str]) -> dict[str, int]:
    """Per-vehicle outcome counts (success, collision, road_edge, timeout)."""
    values = list(outcomes.values())
    return {k: values.count(k) for k in OUTCOMES}
