"""The level start: main.0 reaches P level with ramp.0 in the share of training episodes the config asks for."""

from __future__ import annotations

import numpy as np
import pytest

from rampmerge.envs.level_start import level_at_takeover, level_start_specs
from rampmerge.envs.sumo_env import START_FIRST, START_LEVEL, SumoEnvConfig, SumoMergeEnv
from rampmerge.errors import ConfigError
from rampmerge.traffic import VehicleSpec
from rampmerge.traffic_config import TrafficConfig, VehicleConfig

LANES = {"main": 190.0, "ramp": 180.0}


def _specs() -> list[VehicleSpec]:
    return [
        VehicleSpec("main.0", "main", 0.0, 150.0, 16.0),
        VehicleSpec("main.1", "main", 0.0, 100.0, 17.0),
        VehicleSpec("main.2", "main", 0.0, 12.0, 15.0),
        VehicleSpec("ramp.0", "ramp", 0.0, 120.0, 19.0),
        VehicleSpec("ramp.1", "ramp", 0.0, 60.0, 18.0),
    ]


def test_main_0_takes_ramp_0s_speed_and_distance_to_p_and_the_platoon_follows():
    vehicle, traffic = VehicleConfig(), TrafficConfig()
    out = level_start_specs(_specs(), 2.0, LANES, 200.0, traffic, vehicle)
    by_id = {s.vehicle_id: s for s in out}
    assert [s.vehicle_id for s in out] == ["main.0", "main.1", "ramp.0", "ramp.1"]  # main.2 pushed off the start
    assert LANES["main"] - by_id["main.0"].depart_pos_m == pytest.approx(60.0 - 2.0)  # ramp.0 is 60 m from P
    assert by_id["main.0"].depart_speed_mps == 19.0
    assert by_id["main.0"].depart_pos_m - by_id["main.1"].depart_pos_m >= 50.0  # the old spacing, or more
    assert by_id["ramp.0"] == _specs()[3] and by_id["ramp.1"] == _specs()[4]  # the ramp is untouched
    assert level_start_specs(_specs()[:3], 2.0, LANES, 200.0, traffic, vehicle) == _specs()[:3]  # no ramp vehicle


def test_main_1_moves_back_when_it_would_not_be_insertion_safe():
    from rampmerge.traffic import insertion_gap_m

    vehicle, traffic = VehicleConfig(), TrafficConfig()
    specs = [VehicleSpec("main.0", "main", 0.0, 150.0, 25.0), VehicleSpec("main.1", "main", 0.0, 140.0, 25.0)]
    specs.append(VehicleSpec("ramp.0", "ramp", 0.0, 170.0, 10.0))
    out = {s.vehicle_id: s for s in level_start_specs(specs, 0.0, LANES, 200.0, traffic, vehicle)}
    need = vehicle.length_m + vehicle.min_gap_m + traffic.insertion_margin_m
    need += float(insertion_gap_m(np.array([25.0]), np.array([10.0]), vehicle, traffic.insertion_speed_margin_mps)[0])
    assert out["main.0"].depart_pos_m - out["main.1"].depart_pos_m == pytest.approx(need)


def test_level_is_measured_within_the_window():
    assert level_at_takeover(-170.0, np.array([-300.0, -174.9]))
    assert not level_at_takeover(-170.0, np.array([-164.0, -176.0]))
    assert not level_at_takeover(-170.0, np.array([]))


def test_the_share_is_validated():
    with pytest.raises(ConfigError, match=r"env\.level_start_share"):
        SumoEnvConfig(level_start_share=1.5)


def test_with_share_1_the_first_ramp_vehicle_starts_level_and_says_so():
    """On SUMO: the paper's start is level for some seeds, share 1 makes every one level (measured at the takeover),
    and the first vehicle's last transition carries the flags."""
    seeds = range(6)
    level = {}
    for share in (0.0, 1.0):
        env = SumoMergeEnv(env_config=SumoEnvConfig(level_start_share=share))
        try:
            flags = []
            for seed in seeds:
                env.reset(seed)
                flags.append(env._first_level)
            level[share] = flags
            first = env.slot_vehicle_ids()[0]
            terms = None
            for _ in range(400):
                res = env.step(np.zeros((env.n_slots, 2)))
                for i, out in enumerate(res.outcome):
                    if out and START_FIRST in res.terms[i]:
                        terms = res.terms[i]
                if terms is not None or res.episode_over:
                    break
        finally:
            env.close()
        assert first and terms is not None and terms[START_FIRST] == 1.0
        assert terms[START_LEVEL] == float(flags[-1])
        assert "total" in terms and terms["total"] == pytest.approx(
            sum(v for k, v in terms.items() if k not in ("total", START_FIRST, START_LEVEL))
        )
    assert all(level[1.0]) and not all(level[0.0]), level  # the paper's start: level for about half the seeds
