"""The SUMO env's comfort inputs by hand: lateral jerk and steering rate from the last two steps, the yaw rate from
the heading before and after the step just driven (the yaw-rate term)."""

from __future__ import annotations

from types import SimpleNamespace

import numpy as np
import pytest

from rampmerge.envs.sumo_env import _comfort_rates


def _vehicle(steers, lateral_accels, heading_rad, prev_heading_rad):
    state = SimpleNamespace(heading_rad=np.array([heading_rad]))
    return SimpleNamespace(state=state, steers=steers, lateral_accels=lateral_accels, prev_heading_rad=prev_heading_rad)


def test_rates_of_the_step_just_driven():
    got = _comfort_rates(_vehicle([0.01, 0.03], [0.5, 1.5], 0.052, 0.050), 0.1)
    assert got["lateral_jerk_mps3"] == pytest.approx(10.0)
    assert got["steer_rate_rad_per_s"] == pytest.approx(0.2)
    assert got["yaw_rate_radps"] == pytest.approx(0.02)


def test_first_step_has_no_jerk_or_steering_rate_but_its_yaw_rate():
    got = _comfort_rates(_vehicle([0.01], [0.5], 0.047, 0.050), 0.1)
    assert got["lateral_jerk_mps3"] == 0.0 and got["steer_rate_rad_per_s"] == 0.0
    assert got["yaw_rate_radps"] == pytest.approx(-0.03)
