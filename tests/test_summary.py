"""Summary metrics on hand-made trajectories (pure)."""

from __future__ import annotations

import math

import pandas as pd
import pytest

from rampmerge.sim.summary import (
    emergency_brake_onsets,
    min_time_gap_s,
    objective_terms,
    same_lane_gaps,
    throughput_veh_per_h,
)


def frame(rows):
    cols = ["time_s", "vehicle_id", "origin", "lane_id", "projected_m", "x_m", "speed_mps", "accel_mps2", "heading_rad"]
    return pd.DataFrame(rows, columns=cols)


def test_emergency_brake_counts_onsets_not_steps():
    rows = []
    accels = [0.0, -3.5, -4.0, 0.0, -3.01, 0.0, -3.0]  # -3.0 is exactly comfortable: not an emergency
    for k, a in enumerate(accels):
        rows.append((k * 0.1, "v", "main", "l", 0.0, 0.0, 10.0, a, 0.0))
    assert len(emergency_brake_onsets(frame(rows), 3.0)) == 2


def test_objective_terms_hand_computed():
    # one ramp vehicle inside the merging area for three steps, one outside (ignored), one main vehicle
    rows = [
        (0.0, "r", "ramp", "l", -100.0, -100.0, 10.0, 1.0, 0.0),
        (0.1, "r", "ramp", "l", -99.0, -99.0, 10.1, 2.0, 0.1),
        (0.2, "r", "ramp", "l", -98.0, -98.0, 10.3, -1.0, 0.05),
        (0.0, "q", "ramp", "l", -300.0, -300.0, 10.0, 3.0, 0.0),
        (0.0, "m", "main", "l", -100.0, -100.0, 10.0, 3.0, 0.0),
    ]
    terms = objective_terms(frame(rows), -175.0, 0.1)
    assert terms["objective_sum_accel_sq"] == pytest.approx(1 + 4 + 1)
    assert terms["objective_sum_abs_jerk"] == pytest.approx((1 + 3) / 0.1)
    assert terms["objective_sum_abs_yaw_rate"] == pytest.approx((0.1 + 0.05) / 0.1)
    assert terms["objective_total"] == pytest.approx(6 + 40 + 1.5)


def test_true_gaps_use_same_lane_only():
    rows = [
        (0.0, "a", "main", "L1", 0.0, 0.0, 10.0, 0.0, 0.0),
        (0.0, "b", "main", "L1", 24.5, 24.5, 8.0, 0.0, 0.0),
        (0.0, "c", "ramp", "L2", 5.0, 5.0, 10.0, 0.0, 0.0),
    ]
    gaps = same_lane_gaps(frame(rows), 4.5)
    assert len(gaps) == 1
    assert gaps["true_gap_m"].iloc[0] == 20.0
    assert min_time_gap_s(gaps) == 2.0
    assert math.isnan(min_time_gap_s(gaps.iloc[0:0]))


def test_throughput_counts_crossings_of_o():
    rows = []
    for k, t in enumerate((0.0, 0.1, 0.2, 0.3)):
        rows.append((t, "a", "main", "l", 0.0, -0.5 + k * 1.0, 10.0, 0.0, 0.0))  # crosses x = 0 once
        rows.append((t, "b", "main", "l", 0.0, -50.0, 10.0, 0.0, 0.0))  # never
    assert throughput_veh_per_h(frame(rows), 0.1) == pytest.approx(1 / 0.4 * 3600)
