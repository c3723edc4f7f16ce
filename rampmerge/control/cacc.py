"""CACC on beliefs: choose the believed leader and form SUMO's follow request. Pure (no SUMO).

The leader is the nearest believed vehicle ahead in the projected coordinate, which may drive on the
other road (virtual platooning); on a multi-lane main road, the nearest one sharing a lane with the follower
(:mod:`rampmerge.control.lane_platoons`). Gaps use SUMO's convention: leader rear minus own front minus own minGap,
which is what ``vehicle.getLeader`` reports and what ``getFollowSpeed`` expects.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from rampmerge.beliefs.state import BeliefSet
from rampmerge.control.lane_platoons import on_other_roads


@dataclass(frozen=True, slots=True)
class FollowRequest:
    """Ask SUMO's CACC model for the speed that follows this leader."""

    gap_m: float
    leader_speed_mps: float
    leader_id: str
    leader_road: str = ""
    """The leader's believed road ("": not known)."""
    leader_projected_m: float = float("nan")
    """The leader's believed front in the projected coordinate (NaN: not known)."""


def follow_request(
    ego_id: str, ego_projected_m: float, min_gap_m: float, beliefs: BeliefSet, among: np.ndarray | None = None
) -> FollowRequest | None:
    """The follow request for the believed leader, or ``None`` when no vehicle is believed ahead (free flow).

    ``among``: a mask of the belief rows that may lead (on a multi-lane road, those sharing a lane with the ego:
    :func:`rampmerge.control.lane_platoons.shares_a_lane`); None: every row."""
    i = beliefs.index_ahead(ego_projected_m, ego_id, among)
    if i < 0:
        return None
    front = float(beliefs.projected_m[i])
    gap = front - float(beliefs.length_m[i]) - ego_projected_m - min_gap_m
    return FollowRequest(gap, float(beliefs.speed_mps[i]), str(beliefs.vehicle_id[i]), str(beliefs.road[i]), front)


def comfort_bounded(request: FollowRequest, ego_road: str, ego_projected_m: float, x_p_m: float) -> bool:
    """Whether ``cacc.virtual_leader_braking = "comfort"`` bounds the answer to this request: the leader is
    virtual (believed on the other road: one of ego and leader on the merge road or the acceleration lane, the
    other on the main road) and both are before P (projected coordinate ``x_p_m``), where they cannot collide."""
    if not request.leader_road:
        return False
    virtual = on_other_roads(request.leader_road, ego_road)
    return virtual and ego_projected_m < x_p_m and request.leader_projected_m < x_p_m


#: The radar overrides V2X when it sees a same-lane vehicle this much nearer than the believed leader (m).
SENSOR_GAP_TOLERANCE_M = 1.0


def prefers_sensor(request: FollowRequest | None, beliefs: BeliefSet, staleness_threshold_ms: float) -> bool:
    """Whether to follow the radar's leader instead of the believed one (CACC degrades to ACC).

    Only when the radar sees someone (``beliefs.sensed``), and then when no leader is believed, the believed
    leader's information is older than the threshold, or the radar sees a vehicle clearly nearer than the
    believed leader (one V2X does not know of).
    """
    sensed = beliefs.sensed
    if sensed is None:
        return False
    return (
        request is None
        or beliefs.age_s(request.leader_id) * 1000.0 > staleness_threshold_ms
        or sensed.gap_m < request.gap_m - SENSOR_GAP_TOLERANCE_M
    )


def free_flow_speed_mps(
    speed_mps: float, accel_mps2: float, step_s: float, allowed_mps: float, max_speed_mps: float
) -> float:
    """SUMO's free-flow rule for a vehicle with no leader: min(v + a_max dT, allowed speed, max speed).

    A probe with libsumo 1.28 matched native free flow bit for bit with this rule; the parity test pins it.
    """
    return min(speed_mps + accel_mps2 * step_s, allowed_mps, max_speed_mps)
