"""Check a given ``net_file`` against the ramp description it runs with. Pure (reads a :class:`NetFrame`).

Why: SUMO drives on the net, while the metrics, the controllers, the reward, the observation and the Hard-C
road area read the ramp's numbers from :class:`~rampmerge.nets.geometry.RampGeometry`. A net built from another
geometry would run without complaint and report a merge point, a lane drop and a road edge that are not where
the vehicles drive. So a ``net_file`` must be a net that could have been built from the config's geometry, and
the first difference is refused as a :class:`~rampmerge.errors.ConfigError` on ``net_file``.

Compared, in this order:

1. lanes per edge: ``main_adjust`` and ``main_out`` ``main_lanes``, ``merge_zone`` ``main_lanes + 1``, ``ramp`` 1;
2. every lane's width (R_w) and speed limit;
3. the lane centre lines of the main road and the acceleration lane (lane k of the main road at y = k R_w, the
   acceleration lane at y = -R_w);
4. the merge point: the acceleration lane starts at P (x = -L_m) and ends at O (x = 0);
5. the roads' dead ends: the main road starts at x = -(L_m + L_a + upstream), the ramp at
   :meth:`RampGeometry.ramp_start_xy` (this pins the ramp's length and angle), the main road ends at x = downstream;
6. every lane's length (L_a + upstream before P, L_m from P to O, the downstream length after O);
7. the ramp's direction (``ramp_angle_deg``, to 0.1 degree; 0 for ``layout = "lane-drop"``, whose dropped lane runs
   beside the main road). A taper's net is a parallel layout's: SUMO's lanes have one width, so the taper is the
   drivable area's (:class:`~rampmerge.control.collision.RoadArea`), not the net's.

Tolerance. netconvert cuts every lane where it meets a junction with another edge, so a built lane is shorter
than its road and the acceleration lane begins after P and ends before O; the dead ends are not cut. Measured
with netconvert 1.28 and the options of :data:`rampmerge.nets.build.NETCONVERT_OPTIONS` on nets built from 14
geometries spanning the allowed ranges (ramp angle 1 .. 45 degrees, lane width 2 .. 6 m, 1 .. 4 main lanes,
L_a and L_m 20 .. 200 m, upstream 0 and 100 m; tests/test_net_check.py builds several of them):

* at P, 1.50 .. 2.90 m per lane (defaults: 1.64 m on the main road and the ramp, 1.69 m on the acceleration
  lane; the most at 45 degrees with four 6 m lanes); allowed: :data:`CUT_AT_P_M` = 3.5 m;
* at O (the lane drop), 4.00 m in every geometry (netconvert's default junction radius is 4 m); allowed:
  :data:`CUT_AT_O_M` = 4.5 m;
* nowhere longer than the road, and dead ends exact, up to :data:`ROUNDING_M` (net.xml writes lengths and
  coordinates to 0.01 m).

Only the junction ends are loose (the acceleration lane may start anywhere in P .. P + 3.5 m and end in
O - 4.5 m .. O). The dead ends are compared to the rounding, and together they fix L_m, L_a + upstream and the
ramp angle (the main road starts at -(L_m + L_a + upstream), the ramp at L_a + upstream before P at the angle),
so a net built from any other geometry is refused however small the difference (L_m = 174 m, L_a = 199 m,
10.5 degrees against the defaults). What a net cannot show is how L_a + upstream splits into the two: the
adjusting area's start is the geometry's alone.
"""

from __future__ import annotations

import math
from collections.abc import Iterator
from pathlib import Path

from rampmerge.detmath import scalar
from rampmerge.errors import ConfigError
from rampmerge.nets.frame import LaneInfo, NetFrame
from rampmerge.nets.geometry import MAIN_ADJUST, MAIN_OUT, MERGE_ZONE, RAMP, RampGeometry

#: Most that netconvert's junction at P may cut from a lane that ends or starts there (m); measured <= 2.90 m.
CUT_AT_P_M = 3.5
#: Most that netconvert's lane-drop junction at O may cut from a lane that ends or starts there (m); measured 4.00 m.
CUT_AT_O_M = 4.5
#: Rounding of net.xml's lengths and coordinates (two decimals), with room for a second rounding (m).
ROUNDING_M = 0.02
#: Rounding of net.xml's speeds (two decimals) (m/s).
SPEED_ROUNDING_MPS = 0.01


def check_net_matches(frame: NetFrame, geometry: RampGeometry, path: str | Path) -> None:
    """Raise ``ConfigError("net_file", path, ...)`` naming the first way ``frame`` differs from ``geometry``."""
    difference = first_difference(frame, geometry)
    if difference is not None:
        raise ConfigError("net_file", str(path), f"a net built from this geometry ({difference})")


def first_difference(frame: NetFrame, geometry: RampGeometry) -> str | None:
    """The first difference between the net and a net built from ``geometry``, or None when there is none."""
    return next(_differences(frame, geometry), None)


def _outside(value: float, lo: float, hi: float) -> bool:
    return not lo <= value <= hi


def _range(lo: float, hi: float) -> str:
    return f"{lo:.2f} m" if hi - lo <= 2 * ROUNDING_M else f"{lo:.2f} .. {hi:.2f} m"


def _lanes_of(frame: NetFrame, edge_id: str) -> list[LaneInfo]:
    return sorted((info for info in frame.lanes.values() if info.edge_id == edge_id), key=lambda info: info.index)


def _centre_y_m(g: RampGeometry, edge_id: str, index: int) -> float:
    """Paper y of a lane's centre line: lane 0 of the merge zone is the acceleration lane (plainxml's layout)."""
    if edge_id == MERGE_ZONE:
        return -g.lane_width_m if index == 0 else (index - 1) * g.lane_width_m
    return index * g.lane_width_m


def _differences(frame: NetFrame, g: RampGeometry) -> Iterator[str]:
    r = ROUNDING_M
    edges = (MAIN_ADJUST, MERGE_ZONE, MAIN_OUT, RAMP)
    lanes = {edge_id: _lanes_of(frame, edge_id) for edge_id in edges}

    expected_lanes = {MAIN_ADJUST: g.main_lanes, MERGE_ZONE: g.main_lanes + 1, MAIN_OUT: g.main_lanes, RAMP: 1}
    for edge_id, n in expected_lanes.items():
        if len(lanes[edge_id]) != n:
            yield f"edge {edge_id} has {len(lanes[edge_id])} lanes, geometry.main_lanes = {g.main_lanes} gives {n}"

    for edge_id in edges:
        for info in lanes[edge_id]:
            if abs(info.width_m - g.lane_width_m) > r:
                yield f"lane {info.lane_id} is {info.width_m:.2f} m wide, geometry.lane_width_m is {g.lane_width_m}"
            if abs(info.speed_limit_mps - g.speed_limit_mps) > SPEED_ROUNDING_MPS:
                yield (
                    f"lane {info.lane_id} has speed limit {info.speed_limit_mps:.2f} m/s, "
                    f"geometry.speed_limit_mps is {g.speed_limit_mps}"
                )

    for edge_id in (MAIN_ADJUST, MERGE_ZONE, MAIN_OUT):
        for info in lanes[edge_id]:
            y = _centre_y_m(g, edge_id, info.index)
            for end, (_, y_end) in (("starts", info.start_xy), ("ends", info.end_xy)):
                if abs(y_end - y) > r:
                    yield f"lane {info.lane_id} {end} at y = {y_end:.2f} m, the geometry's lane centre is {y:.2f} m"

    accel = frame.lanes[frame.acceleration_lane_id]
    x_start, x_end = accel.start_xy[0], accel.end_xy[0]
    if _outside(x_start, g.x_p_m - r, g.x_p_m + CUT_AT_P_M + r):
        lo, hi = g.x_p_m - r, g.x_p_m + CUT_AT_P_M + r
        yield (
            f"the acceleration lane {accel.lane_id} starts at x = {x_start:.2f} m; "
            f"P of geometry.merging_length_m = {g.merging_length_m} allows {_range(lo, hi)}"
        )
    if _outside(x_end, -CUT_AT_O_M - r, r):
        yield f"the acceleration lane {accel.lane_id} ends at x = {x_end:.2f} m; O allows {_range(-CUT_AT_O_M - r, r)}"

    rx, ry = g.ramp_start_xy()
    dead_ends = [(i, "starts", "x", i.start_xy[0], "main road starts", g.x_main_start_m) for i in lanes[MAIN_ADJUST]]
    dead_ends += [(i, "ends", "x", i.end_xy[0], "main road ends", g.downstream_length_m) for i in lanes[MAIN_OUT]]
    for i in lanes[RAMP]:
        dead_ends += [
            (i, "starts", "x", i.start_xy[0], "ramp starts", rx),
            (i, "starts", "y", i.start_xy[1], "ramp starts", ry),
        ]
    for info, verb, axis, actual, road, expected in dead_ends:
        if abs(actual - expected) > r:
            yield f"lane {info.lane_id} {verb} at {axis} = {actual:.2f} m, the geometry's {road} at {expected:.2f} m"

    nominal = {
        MAIN_ADJUST: (g.ramp_length_m, CUT_AT_P_M),
        RAMP: (g.ramp_length_m, CUT_AT_P_M),
        MERGE_ZONE: (g.merging_length_m, CUT_AT_P_M + CUT_AT_O_M),
        MAIN_OUT: (g.downstream_length_m, CUT_AT_O_M),
    }
    for edge_id, (length, cut) in nominal.items():
        for info in lanes[edge_id]:
            lo, hi = length - cut - r, length + r
            if _outside(info.length_m, lo, hi):
                yield f"lane {info.lane_id} is {info.length_m:.2f} m long, the geometry allows {_range(lo, hi)}"

    for i in lanes[RAMP]:
        (x0, y0), (x1, y1) = i.start_xy, i.end_xy
        angle_deg = math.degrees(scalar.atan2(y1 - y0, x1 - x0))
        # 0.1 degree: the two-decimal coordinates of an 18 m ramp lane (L_a = 20 m) already give 0.06 degrees
        if abs(angle_deg - g.ramp_heading_deg) > 0.1:
            expected = (
                "geometry.layout lane-drop gives 0.0"
                if g.layout == "lane-drop"
                else f"geometry.ramp_angle_deg is {g.ramp_angle_deg}"
            )
            yield f"lane {i.lane_id} runs at {angle_deg:.2f} degrees, {expected}"
