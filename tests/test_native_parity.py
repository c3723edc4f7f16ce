"""Native parity with SUMO's safety net off: ``cacc.leaders = "sumo"`` on perfect beliefs is native SUMO.

With ``sim.safety_net = false`` SUMO no longer caps a command at its own safe speed, so nothing but the loop decides:
the loop must then choose leaders as SUMO does (:mod:`rampmerge.control.leaders`) to drive every vehicle exactly as
a purely native run. On the main road it does, to 1e-9, while commanding every vehicle-step. With SUMO's own lane
changing on the full merge scenario it cannot: SL2015 gives speed advice (a main-road vehicle brakes at its
comfortable deceleration to let a ramp vehicle in; a ramp vehicle slows to fit behind a gap) that acts inside
SUMO's speed finalisation, which ``setSpeed`` overrides and the public API does not expose. The merge tests pin
that deviation and its mechanism.
"""

from __future__ import annotations

import dataclasses

import pytest
from test_seam import loop_states, native_run

from rampmerge.config import ExperimentConfig, SimConfig
from rampmerge.control.cacc_config import CaccConfig
from rampmerge.control.leaders import Footprint, look_ahead_m, view_ahead
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import draw_traffic, run_episode
from rampmerge.traffic_config import TrafficConfig

NET_OFF_SUMO = ExperimentConfig(
    traffic=TrafficConfig(merge_road=False),
    sim=SimConfig(duration_s=30.0, safety_net=False),
    cacc=CaccConfig(leaders="sumo"),
)
MERGE_NET_OFF_SUMO = dataclasses.replace(NET_OFF_SUMO, traffic=TrafficConfig())


def deviation(a, b):
    return max(abs(x - y) for x, y in zip(a, b, strict=True))


@pytest.mark.parametrize("seed", [3, 11])
def test_sumo_leader_rule_reproduces_native_sumo_with_the_net_off(seed, default_net, default_frame):
    config = NET_OFF_SUMO
    seeds = split_seed(seed)
    result = run_episode(config, seeds, default_net)
    native = native_run(config, seeds, default_net, default_frame, draw_traffic(config, seeds, default_frame))
    ours = loop_states(result)
    assert ours.keys() == native.keys()
    assert len(native) > 1000
    assert max(deviation(ours[k], native[k]) for k in native) <= 1e-9
    assert result.commanded_vehicle_steps == result.vehicle_steps == len(native)
    assert sum(r[12] == "cacc" for r in result.trajectory_rows) > 0.5 * len(native)
    # the minimum over several leaders mattered: some binding leader was not the nearest believed vehicle
    nearest_only = run_episode(dataclasses.replace(config, cacc=CaccConfig(leaders="projected")), seeds, default_net)
    assert loop_states(nearest_only) != ours


@pytest.mark.parametrize("seed", [3, 11])
def test_projected_rule_departs_from_native_sumo_with_the_net_off(seed, default_net, default_frame):
    """The paper's rule (nearest believed vehicle only) is not SUMO's: with the net off the trajectories drift
    (0.61 m at seed 3, 0.91 m at seed 11 over 30 s; measured when the switch was built)."""
    config = dataclasses.replace(NET_OFF_SUMO, cacc=CaccConfig(leaders="projected"))
    seeds = split_seed(seed)
    ours = loop_states(run_episode(config, seeds, default_net))
    native = native_run(config, seeds, default_net, default_frame, draw_traffic(config, seeds, default_frame))
    common = ours.keys() & native.keys()
    assert max(deviation(ours[k], native[k]) for k in common) > 0.1


@pytest.mark.parametrize("seed", [3, 11])
def test_merge_scenario_departs_only_through_sumos_lane_change_speed_advice(seed, default_net, default_frame):
    """Full merge scenario, SUMO's own lane changing (SL2015), perfect beliefs, net off, SUMO's leader rule.

    Exact until SL2015's first speed advice: at 0.4 s (both seeds) main.0, accelerating in the loop, natively stops
    accelerating to let the first ramp vehicle in, a cooperative advice the loop's ``setSpeed`` overrides. From
    there the merge order differs and positions drift apart (pinned below)."""
    config = MERGE_NET_OFF_SUMO
    seeds = split_seed(seed)
    result = run_episode(config, seeds, default_net)
    native = native_run(config, seeds, default_net, default_frame, draw_traffic(config, seeds, default_frame))
    ours = loop_states(result)
    common = sorted(ours.keys() & native.keys())
    first = min(k for k in common if deviation(ours[k], native[k]) > 1e-9)
    assert first == (0.4, "main.0")
    assert all(deviation(ours[k], native[k]) <= 1e-9 for k in common if k[0] < first[0])
    # natively main.0 stops accelerating (seed 11: holds its speed; seed 3: brakes at its comfortable deceleration,
    # 3 m/s^2 x 0.1 s) while the loop, asked the same leaders, lets it accelerate
    before = max(k for k in common if k[1] == first[1] and k[0] < first[0])
    decel_step = config.vehicle.decel_mps2 * config.sim.step_length_s
    assert native[before][2] - decel_step - 1e-9 <= native[first][2] <= native[before][2] + 1e-9
    assert ours[first][2] > native[before][2]
    # the largest deviation over 30 s (a different merge order), pinned as measured: 203.9 m (seed 3), 203.0 m (11)
    worst = max(max(abs(ours[k][0] - native[k][0]), abs(ours[k][1] - native[k][1])) for k in common)
    assert worst <= 205.0
    assert result.commanded_vehicle_steps == result.vehicle_steps


def test_look_ahead_is_sumos_brake_gap_formula():
    # v' = min(15 + 2.6 * 0.1, 25) = 15.26; 0.3 m/s per step -> 50 whole steps; Euler brake gap
    # 0.1 (50 * 15.26 - 0.3 * 50 * 51 / 2) = 38.05, plus v' tau = 15.26; plus v' dT = 1.526
    assert look_ahead_m(15.0, 2.6, 25.0, 3.0, 1.0, 0.1) == pytest.approx(1.526 + 38.05 + 15.26, abs=1e-9)


def fp(vid, projected_m, y_m=0.0, length_m=4.5, speed=15.0):
    return Footprint(vid, projected_m, projected_m, y_m, length_m, speed)


def test_view_ahead_lists_nearest_and_each_next_lanes_rearmost_vehicle(default_frame):
    """Hand-built case on the main road: ego on main_adjust 30 m before its end; A ahead on the same lane, B on P's
    junction lane, C and D on the merge zone's main lane (C rearmost). SUMO asks about A, then B, then C (not D);
    gaps are leader back - ego front - minGap."""
    frame = default_frame
    lane = frame.lanes["main_adjust_0"]
    ego_pos = lane.length_m - 30.0
    ego = fp("ego", lane.projected_start_m + ego_pos)
    a = fp("A", ego.projected_m + 15.0)
    b = fp("B", frame.lanes[":P_1_0"].projected_start_m + 3.0)
    c = fp("C", frame.lanes["merge_zone_1"].projected_start_m + 20.0)
    d = fp("D", frame.lanes["merge_zone_1"].projected_start_m + 60.0)
    ramp = Footprint("R", ego.projected_m + 5.0, ego.projected_m + 5.0, -30.0, 4.5, 15.0)  # on the ramp: no leader
    views = view_ahead(frame, ego, "main_adjust_0", ego_pos, 2.0, 2.5, 100.0, 0.25, [d, c, b, a, ramp])
    assert [v.lane_id for v in views] == ["main_adjust_0", ":P_1_0", "merge_zone_1", ":O_0_0", "main_out_0"]
    asked = [(r.leader_id, round(r.gap_m, 9)) for v in views for r in v.requests]
    assert asked == [("A", round(15.0 - 4.5 - 2.5, 9)), ("B", round(b.back_m - ego.projected_m - 2.5, 9)),
                     ("C", round(c.back_m - ego.projected_m - 2.5, 9))]  # fmt: skip
    assert all(v.stop_m is None for v in views)
    # SUMO stops looking after the merge zone's lane: a normal lane was entered, more than 5 lengths seen, far
    assert views[2].may_end and views[2].far


def test_view_ahead_stops_for_the_acceleration_lanes_end(default_frame):
    frame = default_frame
    lane = frame.lanes["merge_zone_0"]
    ego = Footprint("ego", lane.projected_start_m + 100.0, lane.projected_start_m + 100.0, -3.75, 4.5, 15.0)
    views = view_ahead(frame, ego, "merge_zone_0", 100.0, 2.0, 2.5, 50.0, 0.25, [])
    assert [v.lane_id for v in views] == ["merge_zone_0"]
    assert views[0].stop_m == pytest.approx(lane.length_m - 100.0)


def test_view_ahead_sees_the_vehicle_beside_in_its_shadow_lane(default_frame):
    """An ego straddling into the main lane (sublane manoeuvre) also follows the main-lane vehicle ahead of it when
    they share a sublane; centred in its own lane, or only grazing the lane's edge, it does not."""
    frame = default_frame
    lane = frame.lanes["merge_zone_0"]
    x = lane.projected_start_m + 50.0
    main_ahead = Footprint("M", x + 10.0, x + 10.0, 0.0, 4.5, 15.0)
    centred = Footprint("ego", x, x, -3.75, 4.5, 15.0)
    # left side at -0.5, past M's right side at -1.0 (SUMO's sublanes: 0.25 m from the lane's right edge)
    straddling = Footprint("ego", x, x, -1.5, 4.5, 15.0)
    grazing = Footprint("ego", x, x, -2.2, 4.5, 15.0)  # left side at -1.2: in the main lane, not under M

    def ids(ego):
        views = view_ahead(frame, ego, "merge_zone_0", 50.0, 2.0, 2.5, 50.0, 0.25, [main_ahead])
        return [r.leader_id for v in views for r in v.requests]

    assert ids(centred) == [] and ids(grazing) == []
    assert ids(straddling) == ["M"]
