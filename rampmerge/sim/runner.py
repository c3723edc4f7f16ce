"""Run one seeded episode and write its folder: the function the CLI and the batch runner call."""

from __future__ import annotations

from pathlib import Path

import pandas as pd

from rampmerge.config import ExperimentConfig
from rampmerge.seeding import split_seed
from rampmerge.sim.belief_metrics import BELIEF_LOG_COLUMNS, belief_metrics, metric_columns
from rampmerge.sim.loop import EVENT_COLUMNS, TRAJECTORY_COLUMNS, EpisodeResult, resolve_net, run_episode
from rampmerge.sim.outputs import table, versions, write_csv, write_manifest, write_toml
from rampmerge.sim.summary import SUMMARY_COLUMNS, summarize


def summary_of(config: ExperimentConfig, seed: int, result: EpisodeResult, traj: pd.DataFrame) -> dict[str, object]:
    """The summary row of an episode whose trajectory table is ``traj``."""
    since = config.traffic.warmup_s if config.traffic.mode == "inflow" else 0.0
    row = summarize(
        traj,
        seed=seed,
        config_hash=config.digest(),
        n_collisions=len(result.collisions),
        decel_mps2=config.vehicle.decel_mps2,
        length_m=config.vehicle.length_m,
        x_p_m=config.geometry.x_p_m,
        step_s=config.sim.step_length_s,
        commanded_vehicle_steps=result.commanded_vehicle_steps,
        not_inserted=result.not_inserted,
        since_s=since,
    )
    row.update(merge_metrics(config, result))
    b = config.beliefs
    row.update(belief_metrics(result.belief_samples, b.aoi_thresholds_ms, b.error_thresholds_m, b.distances_m))
    return row


#: Merge-takeover columns of summary.csv (empty with merge.controller = "sumo-lc"; see docs/rl.md).
MERGE_COLUMNS = (
    "merge_successes",
    "merge_hard_collisions",
    "merge_road_edge_violations",
    "merge_timeouts",
    "max_abs_lateral_accel_mps2",
    "max_abs_lateral_jerk_mps3",
    "merge_shielded_vehicles",
    "merge_shielded_steps",
)


def merge_metrics(config: ExperimentConfig, result: EpisodeResult) -> dict[str, object]:
    """Per-vehicle outcomes of the taken-over merging vehicles (None for sumo-lc, which has no takeover)."""
    if not config.merge.takes_over:
        return dict.fromkeys(MERGE_COLUMNS)
    outcomes = list(result.merge_outcomes.values())
    return {
        "merge_successes": outcomes.count("success"),
        "merge_hard_collisions": outcomes.count("collision"),
        "merge_road_edge_violations": outcomes.count("road_edge"),
        "merge_timeouts": outcomes.count("timeout"),
        "max_abs_lateral_accel_mps2": result.max_abs_lateral_accel_mps2,
        "max_abs_lateral_jerk_mps3": result.max_abs_lateral_jerk_mps3,
        "merge_shielded_vehicles": sum(n > 0 for n in result.merge_shielded_steps.values()),
        "merge_shielded_steps": sum(result.merge_shielded_steps.values()),
    }


def summary_columns(config: ExperimentConfig) -> list[str]:
    b = config.beliefs
    return [*SUMMARY_COLUMNS, *MERGE_COLUMNS, *metric_columns(b.aoi_thresholds_ms, b.error_thresholds_m, b.distances_m)]


def run_to_folder(config: ExperimentConfig, seed: int, out_dir: Path, log_beliefs: bool = False) -> dict[str, object]:
    """Run one episode and write ``trajectories.csv``, ``events.csv``, ``config.toml``, ``manifest.json``,
    with ``log_beliefs`` also ``beliefs.csv``, and, last, ``summary.csv`` into ``out_dir``. Returns the summary."""
    seeds = split_seed(seed)
    net = resolve_net(config)
    result = run_episode(config, seeds, net, log_beliefs=log_beliefs)
    traj = table(result.trajectory_rows, TRAJECTORY_COLUMNS)
    summary = summary_of(config, seed, result, traj)
    write_csv(out_dir / "trajectories.csv", traj)
    write_csv(out_dir / "events.csv", table(result.events, EVENT_COLUMNS))
    if log_beliefs:
        write_csv(out_dir / "beliefs.csv", table(result.belief_samples.log_rows, BELIEF_LOG_COLUMNS))
    write_toml(out_dir / "config.toml", config.to_dict())
    write_manifest(
        out_dir / "manifest.json",
        {
            "versions": versions(),
            "seed": seed,
            "sumo_seed": seeds.sumo_seed,
            "seed_streams": {"traffic": list(seeds.traffic.spawn_key), "v2x": list(seeds.v2x.spawn_key)},
            "config_hash": config.digest(),
            "net_file": net.name,
        },
    )  # fmt: skip
    write_csv(out_dir / "summary.csv", pd.DataFrame([summary], columns=summary_columns(config)))
    return summary
