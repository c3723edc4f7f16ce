"""Whom a vehicle follows on its beliefs, and what SUMO's CACC answers there (step 4 of :mod:`rampmerge.sim.loop`).

The leader rules themselves are pure and live in ``control/``: the paper's projected rule
(:func:`rampmerge.control.cacc.follow_request`, per lane on several main lanes by
:mod:`rampmerge.control.lane_platoons`) and SUMO's own (:mod:`rampmerge.control.leaders`). This module applies them
to one vehicle of a running episode: the candidates and views it builds from the config and the net, and the
answers it asks SUMO's CACC for (:class:`~rampmerge.sim.session.SumoSession`).
"""

from __future__ import annotations

import numpy as np

from rampmerge.beliefs.state import BeliefSet, VehicleState
from rampmerge.config import ExperimentConfig
from rampmerge.control.cacc import FollowRequest, follow_request, free_flow_speed_mps
from rampmerge.control.lane_platoons import merging_ahead, on_merge_lane, shares_a_lane
from rampmerge.control.leaders import STANDSTILL_MPS, Footprint, LaneView, footprints, look_ahead_m, view_ahead
from rampmerge.nets.frame import NetFrame
from rampmerge.sim.session import SumoSession
from rampmerge.traffic_config import VehicleConfig


def lane_mates(config: ExperimentConfig, s: VehicleState, believed: BeliefSet) -> np.ndarray | None:
    """On a multi-lane main road, the believed vehicles sharing a lane with this one (its leader candidates:
    :mod:`rampmerge.control.lane_platoons`); None with one main lane, where every vehicle may lead."""
    geometry = config.geometry
    if geometry.main_lanes == 1:
        return None
    return shares_a_lane(
        s.road, s.y_m, believed.road, believed.y_m, config.vehicle.width_m, geometry.lane_width_m,
        geometry.main_lanes,
    )  # fmt: skip


def merge_view(config: ExperimentConfig, believed: BeliefSet) -> BeliefSet:
    """What a merging vehicle's takeover controller works on: its beliefs, on a multi-lane road only those of the
    vehicles on lane 0, the lane it merges into (:func:`rampmerge.control.lane_platoons.on_merge_lane`)."""
    geometry = config.geometry
    if geometry.main_lanes == 1:
        return believed
    width = config.vehicle.width_m
    return believed.where(on_merge_lane(believed.road, believed.y_m, width, geometry.lane_width_m, geometry.main_lanes))


def sumo_view(
    config: ExperimentConfig, frame: NetFrame, vid: str, s: VehicleState, believed: BeliefSet
) -> list[LaneView]:
    """The lanes and believed leaders native SUMO would look at (``cacc.leaders = "sumo"``)."""
    vehicle, dt = config.vehicle, config.sim.step_length_s
    reach = look_ahead_m(
        s.speed_mps, vehicle.accel_mps2, vehicle.max_speed_mps, vehicle.decel_mps2, vehicle.headway_s, dt
    )
    ego = Footprint(vid, s.projected_m, s.x_m, s.y_m, vehicle.length_m, s.speed_mps)
    return view_ahead(
        frame, ego, s.lane_id, s.lane_pos_m, vehicle.width_m, vehicle.min_gap_m, reach,
        config.sim.lateral_resolution_m, footprints(believed, vid),
    )  # fmt: skip


def sumo_rule_speed(
    vehicle: VehicleConfig,
    session: SumoSession,
    dt: float,
    allowed_mps: float,
    taken_over: bool,
    vid: str,
    s: VehicleState,
    views: list[LaneView],
) -> tuple:
    """SUMO's planMove on beliefs: the minimum of CACC's answers over the view's leaders, asked in SUMO's order
    (CACC's mode state follows the first, nearest one, as natively), and the stop before a dead end; as
    (mode, leader id, believed gap, next speed).

    A taken-over vehicle does not stop for the acceleration lane's end: its own controller steers it off."""
    v = free_flow_speed_mps(s.speed_mps, vehicle.accel_mps2, dt, allowed_mps, vehicle.max_speed_mps)
    binding: FollowRequest | None = None
    first: FollowRequest | None = None
    for lv in views:
        for r in lv.requests:
            answer = session.follow_speed(
                vid, s.speed_mps, r.gap_m, r.leader_speed_mps, vehicle.decel_mps2, r.leader_id
            )
            first = first or r
            if answer < v:
                v, binding = answer, r
        if lv.stop_m is not None:
            if not taken_over:
                v = min(v, session.stop_speed(vid, s.speed_mps, lv.stop_m))
            break
        if lv.may_end and (lv.far or (v <= STANDSTILL_MPS and not lv.leaving_junction)):
            break
    shown = binding or first
    if shown is None:
        return "free", "", float("nan"), v
    return "cacc", shown.leader_id, shown.gap_m, v


def yield_request(config: ExperimentConfig, vid: str, s: VehicleState, believed: BeliefSet) -> FollowRequest | None:
    """Cooperative yielding (``cacc.yield_to_merging``): a follow request for the nearest believed merging vehicle
    ahead of a main-road vehicle on the merge lane, within ``cacc.yield_distance_m``; None when it does not yield
    (the callers ask only under their own ``cacc.yield_to_merging``)."""
    cacc, geometry = config.cacc, config.geometry
    mask = merging_ahead(
        s.road, s.y_m, s.projected_m, believed.road, believed.projected_m, config.vehicle.width_m,
        geometry.lane_width_m, geometry.main_lanes, cacc.yield_distance_m,
    )  # fmt: skip
    if not mask.any():
        return None
    return follow_request(vid, s.projected_m, config.vehicle.min_gap_m, believed, mask)


def open_gap(
    config: ExperimentConfig,
    session: SumoSession,
    dt: float,
    vid: str,
    s: VehicleState,
    believed: BeliefSet,
    answer: tuple,
) -> tuple:
    """``"open-gap"`` under SUMO's rule: a yielding vehicle (:func:`yield_request`) also follows the merging vehicle
    as a virtual leader, braking for it at most at ``vehicle.decel_mps2`` (a courtesy to a vehicle on the other road,
    not a collision response); the lower speed of that and of SUMO's rule (``answer``) applies."""
    request = yield_request(config, vid, s, believed) if config.cacc.yield_to_merging == "open-gap" else None
    if request is None:
        return answer
    vehicle = config.vehicle
    v = session.follow_speed(vid, s.speed_mps, request.gap_m, request.leader_speed_mps, vehicle.decel_mps2,
                             request.leader_id)  # fmt: skip
    v = max(v, s.speed_mps - vehicle.decel_mps2 * dt)
    return ("cacc", request.leader_id, request.gap_m, v) if v < answer[3] else answer


#: How long one ``"change-lane"`` request to SUMO lasts (s); it is renewed every step the vehicle still yields.
YIELD_REQUEST_S = 1.0


def change_lane_to_yield(
    config: ExperimentConfig,
    frame: NetFrame,
    session: SumoSession,
    vid: str,
    s: VehicleState,
    believed: BeliefSet,
    yielding: dict[str, str],
) -> str:
    """``"change-lane"`` on several main lanes: a yielding vehicle (:func:`yield_request`) on the main road's lane 0
    asks SUMO to change to the lane on its left, which SL2015 does where it finds a safe gap. ``yielding`` maps each
    vehicle yielding now to the merging vehicle it yields to; returns that vehicle's id when this one starts
    yielding to it ("" otherwise), for ``events.csv``."""
    if config.cacc.yield_to_merging != "change-lane":  # the config refuses it on one main lane
        return ""
    request = yield_request(config, vid, s, believed)
    info = frame.lanes.get(s.lane_id)
    left = None if info is None else f"{info.edge_id}_{info.index + 1}"
    if request is None or s.lane_id.startswith(":") or left not in frame.lanes:
        yielding.pop(vid, None)
        return ""
    session.change_lane(vid, info.index + 1, YIELD_REQUEST_S)
    started = yielding.get(vid) != request.leader_id
    yielding[vid] = request.leader_id
    return request.leader_id if started else ""
