"""Two-point visual steering, closed loop with the bicycle model."""

from __future__ import annotations

import math

import numpy as np
import pytest

from rampmerge.control import bicycle as b
from rampmerge.control import two_point as tp
from rampmerge.control.collision import RoadArea, box_corners, road_edge_violation
from rampmerge.nets.geometry import RampGeometry


def test_target_line():
    cfg = tp.TwoPointConfig()
    assert cfg.target_y_m([-200.0, -175.0, -145.0, -115.0, 0.0]).tolist() == pytest.approx(
        [-3.75, -3.75, -1.875, 0.0, 0.0]
    )
    step = tp.TwoPointConfig(lane_change_length_m=0.0, lane_change_start_after_p_m=75.0)
    assert step.target_y_m([-101.0, -100.0]).tolist() == [-3.75, 0.0]


def test_target_line_reads_the_ramp_description():
    # P at -150 m, the acceleration-lane centre at y = -3 m; the blend still starts at P and lasts 60 m
    cfg = tp.TwoPointConfig(geometry=RampGeometry(merging_length_m=150.0, lane_width_m=3.0))
    assert cfg.lane_change_start_x_m == -150.0
    assert cfg.target_y_m([-160.0, -150.0, -120.0, -90.0]).tolist() == pytest.approx([-3.0, -3.0, -1.5, 0.0])


def test_one_step_by_hand():
    cfg = tp.TwoPointConfig(lane_change_length_m=0.0, lane_change_start_after_p_m=-825.0)  # target y = 0
    state = tp.initial_state(0.0, -1.0, 0.0, 4.5, cfg)
    assert float(state.theta_near_rad[0]) == pytest.approx(math.atan2(1.0, 5.0))
    assert float(state.theta_far_rad[0]) == pytest.approx(math.atan2(1.0, 20.0))
    # unchanged pose: the angle rates are zero, only the integral term acts
    steer, _ = tp.steer(state, 0.0, -1.0, 0.0, 4.5, cfg)
    assert float(steer[0]) == pytest.approx(0.5 * math.atan2(1.0, 5.0) * 0.1)


@pytest.mark.parametrize("speed", [15.0, 17.5, 20.0])
def test_closed_loop_merges_before_o_without_leaving_the_road(speed):
    cfg = tp.TwoPointConfig()
    bike = b.BicycleConfig()
    road = RoadArea()
    s = b.BicycleState.of(-175.0, -3.75, speed)
    state = tp.initial_state(s.x_m, s.y_m, s.heading_rad, bike.wheelbase_m, cfg)
    reached_x = None
    while s.x_m[0] < 0.0:
        steer, state = tp.steer(state, s.x_m, s.y_m, s.heading_rad, bike.wheelbase_m, cfg)
        assert abs(float(steer[0])) <= math.radians(15.0) + 1e-12
        s = b.step(s, 0.0, steer, bike)
        cx, cy = b.body_centre_from_rear_axle(s.x_m, s.y_m, s.heading_rad)
        assert not road_edge_violation(box_corners(cx, cy, s.heading_rad, 4.5, 2.0), road)[0]
        if reached_x is None and abs(float(s.y_m[0])) < 0.1 and abs(float(s.heading_rad[0])) < 0.01:
            reached_x = float(s.x_m[0])
    assert reached_x is not None and reached_x < -20.0
    assert abs(float(s.y_m[0])) < 0.05
    assert np.isfinite(s.heading_rad).all()
