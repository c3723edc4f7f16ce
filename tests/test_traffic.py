"""Traffic draws: insertion-safe gaps, ranges, determinism (pure; SUMO acceptance is in test_seam)."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from rampmerge.nets.geometry import RampGeometry
from rampmerge.traffic import (
    draw_road_platoon,
    inflow_vehicles,
    insertion_gap_m,
    max_insertion_speed_mps,
    platoon_vehicles,
)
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


def test_each_further_main_lane_draws_its_own_platoon_and_leaves_lane_0_and_the_ramp_as_on_one_lane():
    lengths = {"main": 198.0, "ramp": 198.0}
    one = platoon_vehicles(np.random.default_rng(3), RampGeometry(), lengths, TrafficConfig(), VEH)
    three = platoon_vehicles(np.random.default_rng(3), RampGeometry(main_lanes=3), lengths, TrafficConfig(), VEH)
    assert [s for s in three if not s.vehicle_id.startswith("main.lane")] == one
    assert {s.depart_lane for s in one} == {0}
    for lane in (1, 2):
        on_lane = [s for s in three if s.vehicle_id.startswith(f"main.lane{lane}.")]
        # 28-35 veh/km per lane over 200 m: 6 or 7 vehicles, on the main road's lane ``lane``
        assert 6 <= len(on_lane) <= 7
        assert all(s.origin == "main" and s.depart_lane == lane for s in on_lane)


def test_inflow_has_a_stream_per_main_lane_and_keeps_lane_0_and_the_ramp():
    traffic = TrafficConfig(mode="inflow", inflow_veh_per_h=1800.0)
    one = inflow_vehicles(np.random.default_rng(4), 300.0, 0.1, traffic)
    two = inflow_vehicles(np.random.default_rng(4), 300.0, 0.1, traffic, main_lanes=2)
    assert [s for s in two if not s.vehicle_id.startswith("main.lane")] == one
    lane1 = [s for s in two if s.vehicle_id.startswith("main.lane1.")]
    assert 100 < len(lane1) < 200 and {s.depart_lane for s in lane1} == {1}  # mean 150


def test_max_insertion_speed_inverts_the_insertion_gap_by_hand():
    # the hand cases of test_insertion_gap_hand_computed, backwards: 48 m behind 12 m/s allows 18 m/s
    assert max_insertion_speed_mps(48.0, 12.0, VEH, 0.0) == 18.0
    # a follower no faster than its leader needs its headway only: 12 m behind 18 m/s allows 12 m/s
    assert max_insertion_speed_mps(12.0, 18.0, VEH, 0.0) == 12.0
    # the speed margin comes off the answer, never below a standstill
    assert max_insertion_speed_mps(12.0, 18.0, VEH, 1.0) == 11.0
    assert max_insertion_speed_mps(-3.0, 18.0, VEH, 1.0) == 0.0


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_interleaved_start_is_one_insertion_safe_virtual_platoon(seed):
    traffic = TrafficConfig(platoon_start="interleaved")
    lengths = {"main": 198.0, "ramp": 199.0}
    specs = platoon_vehicles(np.random.default_rng(seed), RampGeometry(), lengths, traffic, VEH)
    assert {s.origin for s in specs} == {"main", "ramp"} and all(s.depart_s == 0.0 for s in specs)
    # distance before P (each road's first lane ends at P), front vehicle first
    order = sorted(specs, key=lambda s: lengths[s.origin] - s.depart_pos_m)
    before_p = [lengths[s.origin] - s.depart_pos_m for s in order]
    assert before_p[0] >= 0.0 and before_p[-1] <= 198.0 - VEH.length_m + 1e-9
    spacing = VEH.length_m + VEH.min_gap_m + traffic.insertion_margin_m
    for i in range(1, len(order)):
        same_road = [j for j in range(i) if order[j].origin == order[i].origin]
        for lead in {i - 1, *same_road[-1:]}:
            gap = before_p[i] - before_p[lead] - spacing
            assert gap >= -1e-9
            v_f, v_l = order[i].depart_speed_mps, order[lead].depart_speed_mps
            if v_f > 0.0:  # a standing follower is safe behind any gap >= 0
                assert insertion_gap_m(np.array([v_f]), np.array([v_l]), VEH, 1.0)[0] <= gap + 1e-6
    # ids count from the front of each road
    for origin in ("main", "ramp"):
        assert [s.vehicle_id for s in order if s.origin == origin][:1] == [f"{origin}.0"]


@settings(max_examples=40, deadline=None)
@given(seed=st.integers(0, 2**32 - 1))
def test_the_equilibrium_start_is_the_interleaved_one_at_cacc_equilibrium_speeds(seed):
    lengths = {"main": 198.0, "ramp": 199.0}
    equilibrium = platoon_vehicles(
        np.random.default_rng(seed), RampGeometry(), lengths, TrafficConfig(platoon_start="equilibrium"), VEH
    )
    interleaved = platoon_vehicles(
        np.random.default_rng(seed), RampGeometry(), lengths, TrafficConfig(platoon_start="interleaved"), VEH
    )
    assert [(s.vehicle_id, s.depart_pos_m) for s in equilibrium] == [
        (s.vehicle_id, s.depart_pos_m) for s in interleaved
    ]
    order = sorted(equilibrium, key=lambda s: lengths[s.origin] - s.depart_pos_m)
    before_p = [lengths[s.origin] - s.depart_pos_m for s in order]
    slower = {s.vehicle_id: s.depart_speed_mps for s in interleaved}
    for i in range(1, len(order)):
        v = order[i].depart_speed_mps
        assert v <= slower[order[i].vehicle_id]  # never faster than the interleaved start's
        same_road = [j for j in range(i) if order[j].origin == order[i].origin]
        for lead in {i - 1, *same_road[-1:]}:
            net_gap = before_p[i] - before_p[lead] - VEH.length_m - VEH.min_gap_m
            # CACC's equilibrium: no faster than the leader, and a time gap of at least the headway
            assert v <= order[lead].depart_speed_mps + 1e-12
            assert v * VEH.headway_s <= max(net_gap, 0.0) + 1e-9
