"""A multi-lane main road in SUMO: per-lane leaders (no vehicle wholly on lane 1 or 2 follows a vehicle on the
ramp or the acceleration lane), main-road lane changes in trajectories.csv, and the further lanes' own
platoons; with one lane the paper's leader rule is untouched (its runs are pinned elsewhere, e.g. the README's
demo lines)."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import pandas as pd
import pytest

from rampmerge.config import ExperimentConfig
from rampmerge.nets.build import net_for
from rampmerge.seeding import split_seed
from rampmerge.sim.loop import Episode
from rampmerge.sim.runner import run_to_folder

REPO = Path(__file__).resolve().parents[1]
LANE_LINE_M = 0.5 * 3.75  # the line between main lanes 0 and 1 (lane 0's centre at y = 0)


@pytest.fixture(scope="module")
def three_lanes(tmp_path_factory) -> pd.DataFrame:
    base = ExperimentConfig()
    config = dataclasses.replace(
        base,
        geometry=dataclasses.replace(base.geometry, main_lanes=3),
        sim=dataclasses.replace(base.sim, duration_s=25.0),
    )
    out = tmp_path_factory.mktemp("three-lanes")
    run_to_folder(config, 1, out)
    return pd.read_csv(out / "trajectories.csv")


def test_no_vehicle_wholly_on_lane_1_or_2_follows_the_ramp(three_lanes):
    traj = three_lanes
    half_width = 0.5 * ExperimentConfig().vehicle.width_m
    roads = traj.set_index(["time_s", "vehicle_id"])["road"]
    beyond = traj[(traj["road"] == "MAIN") & (traj["y_m"] - half_width > LANE_LINE_M) & traj["leader_id"].notna()]
    assert len(beyond) > 500  # lanes 1 and 2 carry platoons of their own, with leaders
    leader_roads = roads.loc[list(zip(beyond["time_s"], beyond["leader_id"], strict=True))]
    assert set(leader_roads) == {"MAIN"}
    # while lane 0's vehicles keep the virtual platoon with the ramp (the paper's rule on the merge lane)
    lane0 = traj[(traj["road"] == "MAIN") & (traj["y_m"] + half_width < LANE_LINE_M) & traj["leader_id"].notna()]
    on_ramp = roads.loc[list(zip(lane0["time_s"], lane0["leader_id"], strict=True))].isin(["MERGE", "MERGING"])
    assert on_ramp.sum() > 50


def test_the_shipped_lateral_policy_and_cacc_tp_merge_into_lane_0_of_three(tmp_path):
    # the takeover controllers see lane 0 only (Episode.merge_beliefs), so the one-lane policy carries over
    base = ExperimentConfig()
    for controller, policy in (("cacc-tp", ""), ("rl", str(REPO / "models" / "ppo_merge_lateral.npz"))):
        merge = dataclasses.replace(base.merge, controller=controller, policy=policy)
        config = dataclasses.replace(base, geometry=dataclasses.replace(base.geometry, main_lanes=3), merge=merge)
        summary = run_to_folder(config, 2, tmp_path / controller)
        assert summary["collisions"] == 0 and summary["merges"] == summary["n_merging_vehicles"] > 0, summary


def test_a_merging_vehicles_controller_is_given_the_merge_lane_only():
    base = ExperimentConfig()
    merge = dataclasses.replace(base.merge, controller="cacc-tp")
    config = dataclasses.replace(base, geometry=dataclasses.replace(base.geometry, main_lanes=3), merge=merge)
    seen = 0
    with Episode(config, split_seed(1), net_for(config.geometry)) as ep:
        while ep.advance() and ep.time_s < 15.0:
            ep.actuate()
            for vid in ep.referee.active:
                believed = ep.provider.beliefs_of(vid)
                given = ep.merge_beliefs(believed)
                assert set(given.road) <= {"MAIN", "MERGE", "MERGING"}
                wholly_beyond = (given.road == "MAIN") & (given.y_m - 1.0 > LANE_LINE_M)
                assert not wholly_beyond.any()
                seen += int(((believed.road == "MAIN") & (believed.y_m - 1.0 > LANE_LINE_M)).any())
    assert seen > 0  # the unfiltered beliefs did hold vehicles of lanes 1 and 2


def test_main_road_vehicles_change_lanes_and_fill_every_lane(three_lanes):
    main = three_lanes[three_lanes["origin"] == "main"]
    edge_lane = main["lane_id"].str.extract(r"^(main_adjust|main_out)_(\d)$").dropna()
    lanes_per_vehicle = edge_lane.assign(vehicle_id=main["vehicle_id"]).groupby(["vehicle_id", 0])[1].nunique()
    assert (lanes_per_vehicle > 1).any()  # a main-road vehicle on two lanes of one edge: a lane change
    starts = main[main["time_s"] == main["time_s"].min()]
    assert set(starts["lane_id"]) == {"main_adjust_0", "main_adjust_1", "main_adjust_2"}
