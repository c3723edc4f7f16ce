"""The interleaved platoon start in SUMO: every drawn vehicle is in the network at t = 0 where it was drawn, and the
virtual platoon it forms has no overlapping members (every projected gap at least the standstill gap)."""

from __future__ import annotations

import dataclasses

import pandas as pd

from rampmerge.config import ExperimentConfig
from rampmerge.sim.runner import run_to_folder


def test_the_interleaved_start_is_inserted_as_drawn_without_overlaps(tmp_path):
    base = ExperimentConfig()
    config = dataclasses.replace(
        base,
        traffic=dataclasses.replace(base.traffic, platoon_start="interleaved"),
        sim=dataclasses.replace(base.sim, duration_s=1.0),
    )
    for seed in (1, 2, 3, 4):
        summary = run_to_folder(config, seed, tmp_path / str(seed))
        traj = pd.read_csv(tmp_path / str(seed) / "trajectories.csv")
        first = traj[traj["time_s"] == traj["time_s"].min()].sort_values("projected_m")
        assert len(first) == summary["n_vehicles"] and summary["not_inserted"] == 0
        assert {"main", "ramp"} == set(first["origin"])
        gaps = first["projected_m"].diff().dropna() - config.vehicle.length_m
        assert (gaps >= config.vehicle.min_gap_m).all()
        # both roads alternate somewhere: one virtual platoon, not two blocks
        assert (first["origin"] != first["origin"].shift()).sum() > 2
