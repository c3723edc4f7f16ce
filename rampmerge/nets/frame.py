"""Map SUMO positions to the paper's frame and to the 1-D projected coordinate.

Projected coordinate (the paper's "distance travelled along the current road to the y-axis", signed): for every
lane from the merge zone on it is the paper x of the point; upstream of it (main road and merge road before P, P's
junction lanes) it is the paper x of the merge zone's start minus the distance still to drive along the lanes to
get there (:func:`_projected_start`). So a ramp vehicle and a main-road vehicle at the same distance before the
merge zone have the same projected coordinate: both roads can be ordered as one virtual platoon. Vehicle positions
are SUMO's (front bumper centre); gaps follow SUMO's convention (leader rear minus follower front minus follower
minGap).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

from lxml import etree

from rampmerge.detmath import scalar
from rampmerge.errors import ConfigError
from rampmerge.nets.geometry import MAIN_ADJUST, MAIN_OUT, MERGE_ZONE, RAMP, SUMO_OFFSET_M

REQUIRED_EDGES = (MAIN_ADJUST, MERGE_ZONE, MAIN_OUT, RAMP)

#: Width of a lane whose ``width`` attribute is absent (SUMO's ``SUMO_const_laneWidth``).
_SUMO_DEFAULT_LANE_WIDTH_M = 3.2


def to_paper_xy(sumo_x: float, sumo_y: float) -> tuple[float, float]:
    return sumo_x - SUMO_OFFSET_M[0], sumo_y - SUMO_OFFSET_M[1]


def heading_rad(sumo_angle_deg: float) -> float:
    """Paper heading Phi (rad, counter-clockwise from +x) of a SUMO angle (deg, clockwise from north)."""
    phi = math.radians(90.0 - sumo_angle_deg)
    return scalar.atan2(scalar.sin(phi), scalar.cos(phi))


@dataclass(frozen=True)
class LaneInfo:
    lane_id: str
    edge_id: str
    index: int
    length_m: float
    speed_limit_mps: float
    start_xy: tuple[float, float]
    """Paper (x, y) of the lane's first shape point."""
    end_xy: tuple[float, float]
    projected_start_m: float
    """Projected coordinate of the lane's start: projected = projected_start_m + lane position."""
    road: str
    """The paper's ROAD label: "MERGE" on the merge road before P, "MERGING" on the acceleration lane (from P
    to O, the ramp's junction lane included), "MAIN" on every main-road lane."""
    width_m: float
    """Lane width (m); SUMO's default width where the net gives none."""


@dataclass(frozen=True)
class NetFrame:
    """Lane table of one built network; pure lookups after construction."""

    lanes: dict[str, LaneInfo]
    acceleration_lane_id: str
    main_lane_ids_in_merge_zone: tuple[str, ...]
    x_lane_drop_m: float
    """Paper x where the acceleration lane's drivable part ends (just before O's junction)."""
    ramp_lane_ids: tuple[str, ...]
    successor: dict[str, str] = field(default_factory=dict)
    """The lane a vehicle drives onto at the end of each lane (a junction's internal lane, or the next edge's lane
    after it), from the net's connections; absent for a dead end (the acceleration lane at O, the net's exits).
    Each lane of these nets has at most one outgoing connection; with several the first in the file is kept."""

    def projected_m(self, lane_id: str, lane_pos_m: float) -> float:
        return self.lanes[lane_id].projected_start_m + lane_pos_m

    def road_label(self, lane_id: str) -> str:
        return self.lanes[lane_id].road

    def first_lane_length_m(self, edge_id: str) -> float:
        return self.lanes[f"{edge_id}_0"].length_m


def _parse_shape(text: str) -> list[tuple[float, float]]:
    pts = []
    for pair in text.split():
        x, y = pair.split(",")[:2]
        pts.append(to_paper_xy(float(x), float(y)))
    return pts


_LANE = "a SUMO network whose lanes have an id, an index >= 0, a length >= 0, a speed >= 0, a width > 0 and a shape"
"""What a lane of a net must carry (the allowed part of load_frame's error)."""


def _lane_record(
    lane: etree._Element, edge_id: str, path: Path
) -> tuple[str, int, float, float, list[tuple[float, float]], float]:
    """One lane's (edge, index, length, speed, shape, width); a lane SUMO could not have written (an attribute
    missing or not a finite number, a shape of fewer than two points) is a :class:`ConfigError` on ``net_file``."""
    lane_id = lane.get("id")
    try:
        index = int(lane.get("index", ""))
        length_m = float(lane.get("length", ""))
        speed_mps = float(lane.get("speed", ""))
        width_m = float(lane.get("width", _SUMO_DEFAULT_LANE_WIDTH_M))
        shape = _parse_shape(lane.get("shape", ""))
    except ValueError as exc:
        raise ConfigError("net_file", str(path), f"{_LANE} (lane {lane_id}: {exc})") from None
    numbers = (length_m, speed_mps, width_m, *(c for point in shape for c in point))
    problem = (
        "no id"
        if not lane_id
        else "a number that is not finite"
        if not all(math.isfinite(v) for v in numbers)
        else "a negative index, length or speed, or a width <= 0"
        if index < 0 or length_m < 0 or speed_mps < 0 or width_m <= 0
        else f"a shape of {len(shape)} point(s)"
        if len(shape) < 2
        else f"the id of lane {index} of edge {edge_id} is {edge_id}_{index}"
        if lane_id != f"{edge_id}_{index}"  # SUMO's naming, which the frame's lookups rely on
        else None
    )
    if problem is not None:
        raise ConfigError("net_file", str(path), f"{_LANE} (lane {lane_id}: {problem})")
    return edge_id, index, length_m, speed_mps, shape, width_m


def _projected_start(lane_id: str, raw: dict, successor: dict[str, str]) -> float:
    """Projected coordinate of a lane's start. From the merge zone on it is the paper x; upstream of it (the main
    road and the merge road before P, and P's junction lanes) it is the next lane's start minus the lane's length,
    so that projected differences along a lane chain are SUMO's own distances along its lanes (a ramp junction
    lane's length exceeds its x extent by ~2 cm; SUMO's gaps, and ``cacc.leaders = "sumo"``'s parity, count
    lengths). Both roads' coordinates therefore meet at the merge zone's start."""
    chain = []
    lane = lane_id
    while raw[lane][0] in (MAIN_ADJUST, RAMP) or (
        lane.startswith(":") and raw[successor.get(lane, lane)][0] == MERGE_ZONE
    ):
        if lane not in successor or len(chain) > len(raw):
            break
        chain.append(lane)
        lane = successor[lane]
    return raw[lane][4][0][0] - sum(raw[c][2] for c in chain)


def load_frame(net_path: str | Path) -> NetFrame:
    """Read lane shapes from a ``.net.xml`` (lxml, no external entities) and build the lane table."""
    path = Path(net_path)
    if not path.is_file():
        raise ConfigError("net_file", str(path), "an existing .net.xml file")
    parser = etree.XMLParser(resolve_entities=False, no_network=True, huge_tree=False)
    try:
        root = etree.parse(str(path), parser).getroot()
    except etree.XMLSyntaxError as exc:
        raise ConfigError("net_file", str(path), f"a well-formed SUMO network ({exc})") from None
    raw: dict[str, tuple[str, int, float, float, list[tuple[float, float]], float]] = {}
    via_from: dict[str, str] = {}
    successor: dict[str, str] = {}
    for edge in root.iter("edge"):
        edge_id = edge.get("id")
        for lane in edge.iter("lane"):
            raw[lane.get("id")] = _lane_record(lane, edge_id, path)
    for conn in root.iter("connection"):
        from_lane = f"{conn.get('from')}_{conn.get('fromLane')}"
        successor.setdefault(from_lane, conn.get("via") or f"{conn.get('to')}_{conn.get('toLane')}")
        if conn.get("via"):
            via_from[conn.get("via")] = conn.get("from")
    edges = {v[0] for v in raw.values()}
    missing = [e for e in REQUIRED_EDGES if e not in edges]
    if missing:
        raise ConfigError("net_file", str(path), "a rampmerge network with edges " + ", ".join(REQUIRED_EDGES))
    ramp_lanes = tuple(sorted(lid for lid, v in raw.items() if v[0] == RAMP))
    successor = {a: b for a, b in successor.items() if a in raw and b in raw}
    lanes: dict[str, LaneInfo] = {}
    for lane_id, (edge_id, index, length, speed, shape, width) in raw.items():
        from_edge = via_from.get(lane_id, edge_id)
        projected_start = _projected_start(lane_id, raw, successor)
        if edge_id == RAMP:
            road = "MERGE"
        else:
            on_accel_lane = (edge_id == MERGE_ZONE and index == 0) or from_edge == RAMP
            road = "MERGING" if on_accel_lane else "MAIN"
        lanes[lane_id] = LaneInfo(
            lane_id, edge_id, index, length, speed, shape[0], shape[-1], projected_start, road, width
        )
    accel = f"{MERGE_ZONE}_0"
    if accel not in lanes or lanes[accel].edge_id != MERGE_ZONE:
        raise ConfigError("net_file", str(path), f"a rampmerge network whose {MERGE_ZONE} has lane {accel}")
    main_in_zone = tuple(sorted(lid for lid, info in lanes.items() if info.edge_id == MERGE_ZONE and info.index > 0))
    return NetFrame(lanes, accel, main_in_zone, lanes[accel].end_xy[0], ramp_lanes, successor)
