"""Traffic draws: insertion-safe gaps, ranges, determinism (pure; SUMO acceptance is in test_seam)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rampmerge.nets.geometry import RampGeometry
from rampmerge.traffic import draw_road_platoon, inflow_vehicles, insertion_gap_m, platoon_vehicles
from rampmerge.traffic_config import TrafficConfig, VehicleConfig

VEH = VehicleConfig()


def test_insertion_gap_hand_computed():
    # 18 m/s behind 12 m/s, tau 1 s, b 3 m/s^2: 18 + (324 - 144) / 6 = 48 m
    assert insertion_gap_m(np.array([18.0]), np.array([12.0]), VEH)[0] == 48.0
    # a slower follower needs only its headway
    assert insertion_gap_m(np.array([12.0]), np.array([18.0]), VEH)[0] == 12.0
    # with the 1 m/s speed margin: 19 + (361 - 324) / 6 = 25.1666.. m (SUMO needed 24.0 m for 18/18)
    assert insertion_gap_m(np.array([18.0]), np.array([18.0]), VEH, 1.0)[0] == 19.0 + 37.0 / 6.0


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**32 - 1), n=st.integers(1, 7), vmin=st.floats(5.0, 15.0), spread=st.floats(0.0, 6.0))
def test_platoon_gaps_are_insertion_safe_and_in_range(seed, n, vmin, spread):
    traffic = TrafficConfig(initial_speed_min_mps=vmin, initial_speed_max_mps=vmin + spread)
    fronts, speeds = draw_road_platoon(np.random.default_rng(seed), n, 0.0, 400.0, traffic, VEH)
    assert len(fronts) == n
    assert np.all(np.diff(fronts) > 0)
    assert fronts[0] >= VEH.length_m and fronts[-1] <= 400.0 + 1e-9
    assert np.all((speeds >= vmin) & (speeds <= vmin + spread))
    net_gaps = np.diff(fronts) - VEH.length_m - VEH.min_gap_m
    required = insertion_gap_m(speeds[:-1], speeds[1:], VEH, traffic.insertion_speed_margin_mps)
    assert np.all(net_gaps >= required + traffic.insertion_margin_m - 1e-9)


def test_density_sets_vehicle_count():
    g = RampGeometry()
    for density in (28.0, 35.0):
        traffic = TrafficConfig(density_min_veh_per_km=density, density_max_veh_per_km=density)
        specs = platoon_vehicles(np.random.default_rng(0), g, {"main": 198.0, "ramp": 198.0}, traffic, VEH)
        assert sum(s.origin == "main" for s in specs) == round(density * 0.2)
        assert sum(s.origin == "ramp" for s in specs) == round(density * 0.2)
    assert {s.vehicle_id for s in specs} >= {"main.0", "ramp.0"}
    lead = next(s for s in specs if s.vehicle_id == "main.0")
    assert lead.depart_pos_m == max(s.depart_pos_m for s in specs if s.origin == "main")


def test_same_seed_same_draw_other_seed_differs():
    g = RampGeometry()
    lengths = {"main": 198.0, "ramp": 198.0}
    a = platoon_vehicles(np.random.default_rng(5), g, lengths, TrafficConfig(), VEH)
    b = platoon_vehicles(np.random.default_rng(5), g, lengths, TrafficConfig(), VEH)
    c = platoon_vehicles(np.random.default_rng(6), g, lengths, TrafficConfig(), VEH)
    assert a == b
    assert a != c


def test_impossible_density_is_a_config_error():
    import pytest

    from rampmerge.errors import ConfigError

    traffic = TrafficConfig(initial_speed_min_mps=24.0, initial_speed_max_mps=25.0)
    with pytest.raises(ConfigError, match=r"traffic\.density_max_veh_per_km"):
        draw_road_platoon(np.random.default_rng(0), 12, 0.0, 200.0, traffic, VEH)


def test_inflow_is_poisson_on_step_boundaries():
    traffic = TrafficConfig(mode="inflow", inflow_veh_per_h=3600.0)
    specs = inflow_vehicles(np.random.default_rng(1), 600.0, 0.1, traffic)
    per_road = sum(s.origin == "main" for s in specs)
    assert 500 < per_road < 700  # mean 600, sd ~25
    assert all(abs(s.depart_s * 10 - round(s.depart_s * 10)) < 1e-9 for s in specs)
    assert [s.depart_s for s in specs] == sorted(s.depart_s for s in specs)
