"""Cooperative yielding (cacc.yield_to_merging): whom a main-road vehicle yields to, by hand; "change-lane" moves
yielding vehicles off the merge lane in SUMO; "open-gap" has them follow merging vehicles under SUMO's leader rule;
the combinations that mean nothing are refused."""

from __future__ import annotations

import numpy as np
import pandas as pd
import pytest

from rampmerge.config import config_from_dict
from rampmerge.control.lane_platoons import merging_ahead
from rampmerge.errors import ConfigError
from rampmerge.sim.runner import run_to_folder

W = 3.75


def test_a_main_road_vehicle_on_lane_0_yields_to_merging_vehicles_just_ahead_in_projection():
    road = np.array(["MERGE", "MERGING", "MERGE", "MAIN", "MERGING"])
    projected = np.array([-250.0, -120.0, -60.0, -150.0, -210.0])

    def mask(ego_road: str, ego_y_m: float, ego_projected_m: float, within_m: float = 100.0) -> list[bool]:
        return merging_ahead(ego_road, ego_y_m, ego_projected_m, road, projected, 2.0, W, 3, within_m).tolist()

    # ego at -200: the merging vehicles 80 m and 140 m ahead, one 10 m behind, a main-road one 50 m ahead
    assert mask("MAIN", 0.0, -200.0) == [False, True, False, False, False]
    assert mask("MAIN", 0.0, -200.0, within_m=150.0) == [False, True, True, False, False]
    assert mask("MAIN", W, -200.0) == [False] * 5  # on lane 1: not in the merging vehicles' way
    assert mask("MAIN", 0.5 * W, -200.0) == [False, True, False, False, False]  # straddling lanes 0 and 1
    assert mask("MERGE", -30.0, -200.0) == [False] * 5  # merging vehicles never yield


def _run(tmp_path, name: str, tables: dict) -> tuple[pd.DataFrame, pd.DataFrame]:
    config = config_from_dict({"sim": {"duration_s": 25.0}, **tables})
    run_to_folder(config, 7_100_003, tmp_path / name)
    return pd.read_csv(tmp_path / name / "trajectories.csv"), pd.read_csv(tmp_path / name / "events.csv")


def test_change_lane_moves_yielding_vehicles_off_the_merge_lane(tmp_path):
    lanes = {"geometry": {"main_lanes": 3}}
    traj, events = _run(tmp_path, "yield", {**lanes, "cacc": {"yield_to_merging": "change-lane"}})
    plain_traj, plain_events = _run(tmp_path, "plain", lanes)
    yields = events[events.event == "yield"]
    assert len(yields) > 0 and not (plain_events.event == "yield").any()
    origin = traj.groupby("vehicle_id").origin.first()
    assert set(origin[yields.vehicle_id]) == {"main"} and set(origin[yields.other_id]) == {"ramp"}

    def off_lane_0(t: pd.DataFrame) -> int:
        # main-road vehicles that were on lane 0 and are wholly on lane 1 later, before O
        main = t[(t.origin == "main") & (t.x_m < 0.0)]
        was = set(main[main.y_m.abs() < 0.5].vehicle_id)
        moved = set(main[main.y_m > 0.5 * W + 1.0].vehicle_id)
        return len(was & moved)

    assert off_lane_0(traj) > off_lane_0(plain_traj)


def test_open_gap_has_main_road_vehicles_follow_merging_ones_under_sumos_rule(tmp_path):
    sumo = {"cacc": {"leaders": "sumo"}}
    traj, _ = _run(tmp_path, "open", {"cacc": {"leaders": "sumo", "yield_to_merging": "open-gap"}})
    plain, _ = _run(tmp_path, "sumo", sumo)

    def following_ramp(t: pd.DataFrame) -> int:
        main = t[t.origin == "main"]
        return int(main.leader_id.fillna("").str.startswith("ramp.").sum())

    assert following_ramp(plain) == 0  # SUMO's rule: a ramp vehicle leads only once it is in the lane
    assert following_ramp(traj) > 0


@pytest.mark.parametrize(
    ("tables", "allowed"),
    [
        ({"cacc": {"yield_to_merging": "open-gap"}}, "virtual platoon already opens the gap"),
        ({"cacc": {"yield_to_merging": "change-lane"}}, "no lane to change to"),
        ({"cacc": {"yield_distance_m": -5.0}}, "0 < m <= 1000"),
    ],
)
def test_yielding_that_means_nothing_is_refused(tables, allowed):
    with pytest.raises(ConfigError, match=r"^cacc\.yield_") as info:
        config_from_dict(tables)
    assert allowed in str(info.value)
