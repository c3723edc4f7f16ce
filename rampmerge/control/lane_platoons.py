"""Per-lane virtual platoons on a multi-lane main road, for the projected leader rule. Pure (numpy only).

The paper has one main lane, and its leader rule (``cacc.leaders = "projected"``) lets a vehicle follow the nearest
believed vehicle ahead in the projected coordinate, whichever road it drives on: both roads form one virtual
platoon. With ``geometry.main_lanes`` > 1 that rule would chain every lane into the same platoon, so a vehicle on
lane 2 would brake for a ramp vehicle it can never meet. Our reading of the paper's intent: the virtual platoon is
the ramp plus the lane it merges into (lane 0, the rightmost), and every other main lane is a platoon of its own.

Which lanes a vehicle is on comes from its (believed) road and lateral position, never from SUMO's lane of another
vehicle: a V2X packet carries the road and the position, not the lane.

* On the merge road and the acceleration lane ("MERGE", "MERGING") a vehicle is on lane 0, the lane it joins.
* On the main road ("MAIN") it is on every lane its footprint (centre y +- half its width) overlaps laterally, as
  SUMO's sublane model has a vehicle in a lane change lead the followers of both lanes. Lane k spans
  y in [(k - 1/2) R_w, (k + 1/2) R_w) (lane 0's centre at y = 0, :mod:`rampmerge.nets.geometry`); a footprint past
  the outer lanes counts on the nearest one.

A vehicle follows the nearest believed vehicle ahead that shares a lane with it. With one main lane every vehicle
is on lane 0, so the rule is the paper's and the callers skip it (:func:`shares_a_lane` is then all true).
"""

from __future__ import annotations

import numpy as np

#: Road labels of the merge road before P and the acceleration lane (:attr:`rampmerge.nets.frame.LaneInfo.road`).
RAMP_ROADS = ("MERGE", "MERGING")
#: A footprint must reach this far (m) into a lane to count on it: a vehicle exactly on a lane line is on one lane.
_OVERLAP_EPS_M = 1e-3


def on_other_roads(road_a: str, road_b: str) -> bool:
    """Whether two believed roads are the two sides of the merge (one the ramp or the acceleration lane, the other
    the main road): a leader there is *virtual*, met only in the projected coordinate."""
    return (road_a in RAMP_ROADS) != (road_b in RAMP_ROADS)


def covered_lanes(
    road: np.ndarray, y_m: np.ndarray, width_m: float, lane_width_m: float, main_lanes: int
) -> tuple[np.ndarray, np.ndarray]:
    """The lowest and highest main lane (0 = the merge lane) each vehicle is on, as two int arrays."""
    road, y = np.asarray(road), np.asarray(y_m, dtype=np.float64)
    right = np.floor((y - 0.5 * width_m + _OVERLAP_EPS_M) / lane_width_m + 0.5)
    left = np.floor((y + 0.5 * width_m - _OVERLAP_EPS_M) / lane_width_m + 0.5)
    top = main_lanes - 1
    on_ramp = np.isin(road, RAMP_ROADS)
    low = np.where(on_ramp, 0, np.clip(right, 0, top)).astype(np.int64)
    high = np.where(on_ramp, 0, np.clip(left, 0, top)).astype(np.int64)
    return low, high


def shares_a_lane(
    ego_road: str,
    ego_y_m: float,
    road: np.ndarray,
    y_m: np.ndarray,
    width_m: float,
    lane_width_m: float,
    main_lanes: int,
) -> np.ndarray:
    """Mask of the believed vehicles that are on a lane the ego is on (its leader candidates)."""
    ego_low, ego_high = covered_lanes(np.array([ego_road]), np.array([ego_y_m]), width_m, lane_width_m, main_lanes)
    low, high = covered_lanes(road, y_m, width_m, lane_width_m, main_lanes)
    return (low <= ego_high[0]) & (high >= ego_low[0])


def on_merge_lane(
    road: np.ndarray, y_m: np.ndarray, width_m: float, lane_width_m: float, main_lanes: int
) -> np.ndarray:
    """Mask of the believed vehicles on lane 0, the lane a merging vehicle enters: what its takeover controller
    (CACC-TP, the policy, the shields) works on, so that its observation is relative to the target lane."""
    low, _ = covered_lanes(road, y_m, width_m, lane_width_m, main_lanes)
    return low == 0


def merging_ahead(
    ego_road: str,
    ego_y_m: float,
    ego_projected_m: float,
    road: np.ndarray,
    projected_m: np.ndarray,
    width_m: float,
    lane_width_m: float,
    main_lanes: int,
    within_m: float,
) -> np.ndarray:
    """Mask of the believed merging vehicles (on the ramp or the acceleration lane) at most ``within_m`` ahead of a
    main-road ego on the merge lane (lane 0), in the projected coordinate: whom it yields to
    (``cacc.yield_to_merging``). All false when the ego is not on the main road's lane 0."""
    road, projected = np.asarray(road), np.asarray(projected_m, dtype=np.float64)
    if ego_road in RAMP_ROADS:
        return np.zeros(road.shape, dtype=bool)
    ego_low, _ = covered_lanes(np.array([ego_road]), np.array([ego_y_m]), width_m, lane_width_m, main_lanes)
    if ego_low[0] != 0:
        return np.zeros(road.shape, dtype=bool)
    ahead = projected - ego_projected_m
    return np.isin(road, RAMP_ROADS) & (ahead > 0.0) & (ahead <= within_m)
