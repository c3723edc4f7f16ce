"""Emergency brakes in events.csv: one ``emergency_brake`` row per onset that summary.csv counts from the
trajectories (a step decelerating harder than ``vehicle.decel_mps2``), with the leader the braking command followed
and whether it was virtual. On the paper's start (seed 1) the first brakes are the virtual platoon's formation: each
road's vehicle behind the other road's, at SUMO's emergency limit (9 m/s^2)."""

from __future__ import annotations

import dataclasses

import pandas as pd
import pytest

from rampmerge.config import ExperimentConfig
from rampmerge.sim.runner import run_to_folder
from rampmerge.sim.summary import emergency_brake_onsets


@pytest.mark.parametrize("main_lanes", [1, 3])
def test_every_onset_the_summary_counts_is_an_event_with_its_leader(tmp_path, main_lanes):
    base = ExperimentConfig()
    config = dataclasses.replace(
        base,
        sim=dataclasses.replace(base.sim, duration_s=5.0),
        geometry=dataclasses.replace(base.geometry, main_lanes=main_lanes),
    )
    summary = run_to_folder(config, 1, tmp_path)
    events = pd.read_csv(tmp_path / "events.csv")
    brakes = events[events["event"] == "emergency_brake"]
    traj = pd.read_csv(tmp_path / "trajectories.csv")
    onsets = emergency_brake_onsets(traj, config.vehicle.decel_mps2)
    assert len(brakes) == summary["emergency_brakes"] == len(onsets) > 0
    assert set(zip(brakes["time_s"].round(6), brakes["vehicle_id"], strict=True)) == set(
        zip(onsets["time_s"].round(6), onsets["vehicle_id"], strict=True)
    )
    decel = brakes["detail"].str.extract(r"^([0-9.]+) m/s\^2, (virtual|physical|no) leader$")
    assert decel.notna().all().all()
    assert (decel[0].astype(float) > config.vehicle.decel_mps2).all()
    first = brakes[brakes["time_s"] < 0.15]
    # the formation: every brake of the first step follows a vehicle of the other road, at the emergency limit
    assert len(first) >= 3 and set(first["detail"]) == {"9.00 m/s^2, virtual leader"}
    origin = first["vehicle_id"].str.split(".").str[0]
    assert (origin != first["other_id"].str.split(".").str[0]).all()


def test_comfort_braking_for_virtual_leaders_leaves_no_emergency_brake_behind_one_before_p(tmp_path):
    base = ExperimentConfig()
    comfort = dataclasses.replace(
        base,
        sim=dataclasses.replace(base.sim, duration_s=5.0),
        cacc=dataclasses.replace(base.cacc, virtual_leader_braking="comfort"),
    )
    x_p = comfort.geometry.x_p_m
    for seed in (1, 2, 3):
        run_to_folder(comfort, seed, tmp_path / str(seed))
        events = pd.read_csv(tmp_path / str(seed) / "events.csv")
        traj = pd.read_csv(tmp_path / str(seed) / "trajectories.csv").set_index(["time_s", "vehicle_id"])
        virtual = events[(events["event"] == "emergency_brake") & events["detail"].str.endswith("virtual leader")]
        for row in virtual.itertuples():
            commanded_at = round(row.time_s - comfort.sim.step_length_s, 6)
            ego = traj.loc[(commanded_at, row.vehicle_id), "projected_m"]
            leader = traj.loc[(commanded_at, row.other_id), "projected_m"]
            assert max(ego, leader) >= x_p, row  # one of them was past P: the bound no longer applies
