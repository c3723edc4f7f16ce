"""Kinematic bicycle model: hand-computed steps, limits, conversions, comfort metrics."""

from __future__ import annotations

import math

import numpy as np
import pytest
from hypothesis import given
from hypothesis import strategies as st

from rampmerge.control import bicycle as b
from rampmerge.errors import ConfigError


def test_one_step_by_hand():
    cfg = b.BicycleConfig()
    s = b.BicycleState.of(-175.0, -3.75, 20.0, 0.1)
    out = b.step(s, 1.0, math.radians(5.0), cfg)
    assert out.x_m[0] == pytest.approx(-175.0 + 20.0 * math.cos(0.1) * 0.1)
    assert out.y_m[0] == pytest.approx(-3.75 + 20.0 * math.sin(0.1) * 0.1)
    assert out.speed_mps[0] == pytest.approx(20.1)
    # heading uses the speed before the update: 0.1 + 20 tan(5 deg) 0.1 / 4.5
    assert out.heading_rad[0] == pytest.approx(0.1 + 20.0 * math.tan(math.radians(5.0)) * 0.1 / 4.5)


def test_linear_law_as_printed():
    cfg = b.BicycleConfig(steering_law="linear")
    out = b.step(b.BicycleState.of(0.0, 0.0, 10.0), 0.0, 0.2, cfg)
    assert out.heading_rad[0] == pytest.approx(10.0 * 0.2 * 0.1 / 4.5)


def test_limits_clip_speed_accel_steer_and_rate():
    cfg = b.BicycleConfig(max_steer_rate_deg_per_s=30.0)
    s = b.BicycleState.of([0.0, 0.0], [0.0, 0.0], [24.9, 0.1])
    out = b.step(s, [10.0, -10.0], [1.0, -1.0], cfg)
    assert out.speed_mps.tolist() == pytest.approx([25.0, 0.0])
    assert out.steer_rad.tolist() == pytest.approx([math.radians(3.0), -math.radians(3.0)])  # 30 deg/s * 0.1 s
    no_rate = b.step(s, 0.0, [1.0, -1.0], b.BicycleConfig())
    assert no_rate.steer_rad.tolist() == pytest.approx([math.radians(15.0), -math.radians(15.0)])


def test_front_rear_conversions_round_trip_and_default_offsets():
    x, y = b.front_bumper_from_rear_axle(0.0, 0.0, 0.0)
    assert (float(x), float(y)) == pytest.approx((4.5, 0.0))  # L = l: rear axle = rear bumper
    x, y = b.front_bumper_from_rear_axle(1.0, 2.0, math.pi / 2, length_m=4.5, wheelbase_m=2.5)
    assert (float(x), float(y)) == pytest.approx((1.0, 2.0 + 3.5))  # 2.5 + (4.5 - 2.5) / 2
    cx, cy = b.body_centre_from_rear_axle(0.0, 0.0, 0.0)
    assert (float(cx), float(cy)) == pytest.approx((2.25, 0.0))


@given(
    st.floats(-500, 500),
    st.floats(-10, 10),
    st.floats(-math.pi, math.pi),
    st.floats(1.0, 4.5),
)
def test_conversion_inverse(x, y, phi, wheelbase):
    fx, fy = b.front_bumper_from_rear_axle(x, y, phi, 4.5, wheelbase)
    rx, ry = b.rear_axle_from_front_bumper(fx, fy, phi, 4.5, wheelbase)
    assert float(rx) == pytest.approx(x, abs=1e-9)
    assert float(ry) == pytest.approx(y, abs=1e-9)


def test_lateral_acceleration_and_jerk():
    cfg = b.BicycleConfig()
    a = b.lateral_accel_mps2(20.0, math.radians(15.0), cfg)
    assert float(a) == pytest.approx(400.0 * math.tan(math.radians(15.0)) / 4.5)
    assert float(a) > 20.0  # the warning
    jerk = b.lateral_jerk_mps3(np.array([0.0, 1.0, 3.0]), 0.1)
    assert jerk.tolist() == pytest.approx([10.0, 20.0])


def test_front_axle_y():
    assert float(b.front_axle_y(-3.75, math.radians(30.0), 4.5)) == pytest.approx(-3.75 + 2.25)


def test_config_validation():
    with pytest.raises(ConfigError, match="wheelbase_m"):
        b.BicycleConfig(wheelbase_m=5.0)
    with pytest.raises(ConfigError, match="max_steer_rate"):
        b.BicycleConfig(max_steer_rate_deg_per_s=0.0)
