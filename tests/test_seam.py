"""The belief seam against SUMO itself: native parity, a live seam, virtual leaders, libsumo semantics."""

from __future__ import annotations

import dataclasses

import pytest

from rampmerge.beliefs.perfect import PerfectBeliefs, ShiftedBeliefs
from rampmerge.config import ExperimentConfig, SimConfig
from rampmerge.nets.geometry import MAIN_ADJUST, RAMP
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import draw_traffic, run_episode
from rampmerge.sim.session import SumoSession
from rampmerge.traffic import VehicleSpec
from rampmerge.traffic_config import TrafficConfig

MAIN_ONLY = ExperimentConfig(traffic=TrafficConfig(merge_road=False), sim=SimConfig(duration_s=30.0))


def native_run(config, seeds, net, frame, specs):
    """The same vehicles, never commanded: SUMO's own car following decides everything."""
    out = {}
    with SumoSession(config, net, frame, seeds.sumo_seed) as session:
        for spec in specs:
            session.add_vehicle(spec)
        for _ in range(round(config.sim.duration_s / config.sim.step_length_s) + 1):
            session.step()
            for vid, s in session.states().items():
                out[(session.time_s, vid)] = (s.x_m, s.y_m, s.speed_mps)
    return out


def loop_states(result):
    return {(r[0], r[1]): (r[6], r[7], r[8]) for r in result.trajectory_rows}


NET_OFF = MAIN_ONLY  # the default: SUMO's safety net is off
NET_ON = dataclasses.replace(MAIN_ONLY, sim=dataclasses.replace(MAIN_ONLY.sim, safety_net=True))


# With SUMO's safety net on, the paper's leader rule reproduces native SUMO too: SUMO's own safe speed (the
# minimum over every leader it looks at) caps the command wherever the nearest believed leader is not the binding
# one. With the net off only SUMO's own leader rule is native (tests/test_native_parity.py).
@pytest.mark.parametrize(("seed", "config"), [(3, NET_ON), (11, NET_ON)])
def test_perfect_beliefs_reproduce_native_sumo(seed, config, default_net, default_frame):
    seeds = split_seed(seed)
    specs = draw_traffic(config, seeds, default_frame)
    commanded_per_step = {}

    def count(session, t):
        commanded_per_step[t] = len(session.states())

    result = run_episode(config, seeds, default_net, on_step=count)
    native = native_run(config, seeds, default_net, default_frame, specs)
    ours = loop_states(result)
    assert ours.keys() == native.keys()
    assert len(native) > 1000
    worst = max(max(abs(a - b) for a, b in zip(ours[k], native[k], strict=True)) for k in native)
    assert worst <= 1e-9
    # the loop commanded every vehicle in every step: 100% of vehicle-steps
    assert result.commanded_vehicle_steps == result.vehicle_steps == len(native)
    assert sum(commanded_per_step.values()) == len(native)
    # and there was real car following, not only free flow
    assert sum(r[12] == "cacc" for r in result.trajectory_rows) > 0.5 * len(native)


def max_position_change(config, beliefs, default_net):
    seeds = split_seed(3)
    base = loop_states(run_episode(config, seeds, default_net))
    other = loop_states(run_episode(config, seeds, default_net, beliefs=beliefs))
    common = base.keys() & other.keys()
    assert len(common) > 0.95 * len(base)
    return max(abs(base[k][0] - other[k][0]) for k in common)


@pytest.mark.parametrize(("config", "shift_m"), [(NET_OFF, 1.0), (NET_ON, -1.0)])
def test_shifted_belief_gap_changes_trajectories(config, shift_m, default_net):
    """+1 m on every believed gap moves vehicles once SUMO's safe-speed cap is off; with the cap on, an
    optimistic error is mostly masked by SUMO's ground truth, so the pessimistic -1 m shows the seam is live."""
    assert max_position_change(config, ShiftedBeliefs(PerfectBeliefs(4.5), shift_m), default_net) > 0.1


def test_safety_net_masks_optimistic_beliefs(default_net):
    optimistic = ShiftedBeliefs(PerfectBeliefs(4.5), 1.0)
    with_net = max_position_change(NET_ON, optimistic, default_net)
    without_net = max_position_change(NET_OFF, optimistic, default_net)
    assert with_net < 0.5 * without_net


def test_ramp_vehicle_is_virtual_leader_of_main_vehicle(default_net, default_frame):
    ramp_len = default_frame.first_lane_length_m(RAMP)
    main_len = default_frame.first_lane_length_m(MAIN_ADJUST)
    specs = [
        VehicleSpec("ramp.0", "ramp", 0.0, ramp_len - 30.0, 15.0),  # 30 m before P along the ramp
        VehicleSpec("main.0", "main", 0.0, main_len - 80.0, 15.0),  # 80 m before P on the main road
    ]
    config = dataclasses.replace(MAIN_ONLY, sim=SimConfig(duration_s=0.5))
    seen_sumo_leader = []

    def sumo_leader(session, t):
        if t == 0.0:
            seen_sumo_leader.append(session._ls.vehicle.getLeader("main.0", 1000.0))

    result = run_episode(config, split_seed(1), default_net, specs=specs, on_step=sumo_leader)
    row = next(r for r in result.trajectory_rows if r[0] == 0.0 and r[1] == "main.0")
    assert row[12] == "cacc" and row[13] == "ramp.0"
    # hand-computed: 80 - 30 - length 4.5 - minGap 2.5 = 43 m (both roads end at P's junction, 3 cm apart)
    assert row[14] == pytest.approx(43.0, abs=0.05)
    # SUMO itself sees no leader: the ramp is another road
    assert seen_sumo_leader[0] in (None, ("", -1.0))


@pytest.mark.parametrize("seed", [0, 1, 2, 3])
def test_every_drawn_vehicle_is_in_the_network_at_t0_as_drawn(seed, default_net, default_frame):
    config = ExperimentConfig(
        traffic=TrafficConfig(density_min_veh_per_km=35.0, density_max_veh_per_km=35.0), sim=SimConfig(duration_s=0.1)
    )
    seeds = split_seed(seed)
    specs = draw_traffic(config, seeds, default_frame)
    assert len(specs) == 14
    result = run_episode(config, seeds, default_net)
    at0 = {r[1]: r for r in result.trajectory_rows if r[0] == 0.0}
    assert set(at0) == {s.vehicle_id for s in specs}
    assert result.not_inserted == 0
    for s in specs:
        lane_pos = (
            at0[s.vehicle_id][5]
            - default_frame.lanes[f"{'ramp' if s.origin == 'ramp' else 'main_adjust'}_0"].projected_start_m
        )
        assert lane_pos == pytest.approx(s.depart_pos_m, abs=1e-9)
        assert at0[s.vehicle_id][8] == pytest.approx(s.depart_speed_mps, abs=1e-9)


def test_libsumo_follow_speed_semantics(default_net, default_frame):
    with SumoSession(MAIN_ONLY, default_net, default_frame, 1) as session:
        session.add_vehicle(VehicleSpec("a", "main", 0.0, 20.0, 15.0))
        session.add_vehicle(VehicleSpec("b", "main", 0.0, 60.0, 15.0))
        session._ls.vehicle.add(
            "k", "route_main", typeID="DEFAULT_VEHTYPE", depart="0", departPos="120", departSpeed="15"
        )
        session.step()

        def ask(leader):
            return session.follow_speed("a", 15.0, 20.0, 14.0, 3.0, leader)

        no_leader, unknown, cav, krauss = ask(""), ask("no-such-vehicle"), ask("b"), ask("k")
        assert unknown == no_leader  # an unknown id means "no leader id" to the model
        assert cav != no_leader  # a CACC leader is handled by CACC's own law...
        assert krauss != cav  # ...a non-CACC leader makes CACC fall back to ACC
        assert ask("b") == cav  # within one step the answer is stable


def test_collisions_recorded_when_safety_net_is_off(default_net):
    """Beliefs 40 m too optimistic: with SUMO's safe-speed cap (speed mode 31) nothing happens;
    with it off (speed mode 24) vehicles drive into each other and SUMO reports it."""
    seeds = split_seed(3)
    wrong = ShiftedBeliefs(PerfectBeliefs(4.5), 40.0)
    net_on = run_episode(NET_ON, seeds, default_net, beliefs=wrong)
    net_off = run_episode(NET_OFF, seeds, default_net, beliefs=ShiftedBeliefs(PerfectBeliefs(4.5), 40.0))
    assert net_on.collisions == []
    assert len(net_off.collisions) > 0
    c = net_off.collisions[0]
    assert c.collider and c.victim and c.kind == "collision"
    assert any(e[1] == "collision" for e in net_off.events)
