"""SAT collision and road-edge violation: hand-computed cases and invariants."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rampmerge.control.collision import RoadArea, box_corners, polygons_overlap, road_edge_violation, vehicles_collide
from rampmerge.nets.geometry import RampGeometry

ROAD = RoadArea()


def box(x, y, phi=0.0, length=4.5, width=2.0):
    return box_corners(x, y, phi, length, width)


def test_corners_by_hand():
    c = box(0.0, 0.0, math.pi / 2, 4.0, 2.0)
    np.testing.assert_allclose(c, [[-1.0, 2.0], [-1.0, -2.0], [1.0, -2.0], [1.0, 2.0]], atol=1e-12)


def test_aligned_boxes_overlap_touch_and_separate():
    ego = box(0.0, 0.0)
    others = np.stack([box(4.0, 0.0), box(4.5, 0.0), box(5.0, 0.0), box(0.0, 1.9), box(0.0, 2.0)])
    assert vehicles_collide(ego, others).tolist() == [True, False, False, True, False]


def test_rotated_box_separated_only_on_its_own_axis():
    # A 45-degree box whose corner approaches the ego's corner diagonally: the axis-aligned projections
    # overlap, only the rotated box's normals separate them.
    ego = box(0.0, 0.0, 0.0, 2.0, 2.0)
    d = 1.0 + math.sqrt(2.0) / 2 + 0.05  # corner-to-corner gap along the diagonal
    other = box(d, d, math.pi / 4, 2.0, 2.0)
    assert not vehicles_collide(ego, other[None])[0]
    closer = box(d - 0.2, d - 0.2, math.pi / 4, 2.0, 2.0)
    assert vehicles_collide(ego, closer[None])[0]


def test_empty_others():
    assert vehicles_collide(box(0.0, 0.0), np.zeros((0, 4, 2))).shape == (0,)


poses = st.tuples(st.floats(-20, 20), st.floats(-20, 20), st.floats(-math.pi, math.pi))


@given(poses, poses)
def test_symmetry(p, q):
    a, b = box(*p), box(*q)
    assert bool(polygons_overlap(a, b)) == bool(polygons_overlap(b, a))


@given(poses, poses, st.floats(-100, 100), st.floats(-100, 100), st.floats(-math.pi, math.pi))
def test_translation_rotation_invariance(p, q, tx, ty, rot):
    a, b = box(*p), box(*q)
    r = np.array([[math.cos(rot), -math.sin(rot)], [math.sin(rot), math.cos(rot)]])
    a2 = a @ r.T + [tx, ty]
    b2 = b @ r.T + [tx, ty]
    base = bool(polygons_overlap(a, b))
    # Skip near-touching cases, where rounding may flip the strict test.
    centre_gap = math.hypot(p[0] - q[0], p[1] - q[1])
    if abs(centre_gap - 2.0) > 1e-6 and abs(centre_gap - 4.5) > 1e-6:
        assert bool(polygons_overlap(a2, b2)) == base


@given(poses, poses)
def test_far_apart_never_collide(p, q):
    # Bounding circles of radius hypot(2.25, 1) do not intersect -> no overlap.
    if math.hypot(p[0] - q[0], p[1] - q[1]) > 2 * math.hypot(2.25, 1.0):
        assert not polygons_overlap(box(*p), box(*q))


@given(poses)
def test_self_overlap(p):
    assert polygons_overlap(box(*p), box(*p))


def road(x, y, phi=0.0, check="footprint"):
    return bool(road_edge_violation(box(x, y, phi), ROAD, check))


@pytest.mark.parametrize("check", ["footprint", "corners"])
def test_road_edges_by_hand(check):
    assert not road(-100.0, 0.0, check=check)  # main-lane centre
    assert not road(-100.0, -3.75, check=check)  # acceleration-lane centre inside the merging area
    assert road(-100.0, -3.75 - 0.9, check=check)  # corners at -5.65 < -1.5 R_w = -5.625
    assert road(-100.0, 1.0, check=check)  # left edge at 1.875: corner at 2.0
    assert road(10.0, -3.75, check=check)  # past the lane drop in the acceleration lane
    assert road(-2.0, -3.75, check=check)  # front corners past O
    assert not road(-4.5, -3.75, check=check)  # front corners exactly at O
    assert not road(-177.0, -3.75, check=check)  # rear overhang inside the ramp tail (5 m)
    assert road(-190.0, -3.75, check=check)  # before P and its tail: the ramp is elsewhere


def test_two_main_lanes_widen_the_band():
    two = RoadArea(RampGeometry(main_lanes=2))
    assert not bool(road_edge_violation(box(-50.0, 3.75), two))
    assert bool(road_edge_violation(box(-50.0, 3.75), ROAD))


def test_road_area_reads_the_ramp_description():
    # L_m = 150 m: P at -150, the acceleration lane drivable from -155 (5 m tail); R_w = 3 m: its centre at -3
    short = RoadArea(RampGeometry(merging_length_m=150.0, lane_width_m=3.0))
    assert short.accel_x_range_m == (-155.0, 0.0)
    assert short.main_band_m == (-1.5, 1.5) and short.accel_band_m == (-4.5, -1.5)
    assert not bool(road_edge_violation(box(-150.0, -3.0, width=1.8), short))
    assert bool(road_edge_violation(box(-160.0, -3.0, width=1.8), short))  # before P and its tail
    assert not bool(road_edge_violation(box(-160.0, -3.75), ROAD))  # the same place is road at L_m = 175 m


def test_footprint_catches_the_lane_drop_corner_cut():
    # A thin box at 45 degrees whose centre (0.15, -2.025) lies past O below the main band, cutting the
    # re-entrant corner (0, -1.875) without containing it: all four corners are on the road.
    cut = box_corners(0.15, -2.025, math.pi / 4, 4.0, 0.2)
    assert bool(np.all(ROAD.points_on_road(cut[:, 0], cut[:, 1])))
    assert not bool(road_edge_violation(cut, ROAD, "corners"))
    assert bool(road_edge_violation(cut, ROAD, "footprint"))
