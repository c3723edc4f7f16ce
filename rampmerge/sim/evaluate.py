"""``rampmerge evaluate``: a merge controller over N held-out seeds (numpy policy, no torch).

Seeds are ``first_seed + i`` (default first seed 1_000_000); training episodes use root seeds >= 2**40
(:mod:`rampmerge.rl.parallel_env`), so the two sets are disjoint. Every episode is the loop as
``rampmerge run`` runs it (``merge.on_violation = "continue"``: a violating vehicle keeps driving and counts
as a failure). Per merging vehicle the outcome is the first of: a Hard-C violation (``collision`` by SAT,
``road_edge``), ``success`` (rear axle reached O without a violation), or ``timeout`` (still before O at the
episode's end). Rates are over all merging vehicles of all seeds, with Wilson 95% intervals; the paper's
objective (sum a^2 + sum |da/dt| + sum |dPhi/dt| over ramp vehicles in the merging area) is reported per
merging vehicle with a t-based 95% interval over seeds. SUMO's own collisions are counted beside.
"""

from __future__ import annotations

import dataclasses
import math
import multiprocessing as mp
from pathlib import Path

from rampmerge.config import ExperimentConfig

FIRST_EVAL_SEED = 1_000_000


def evaluation_config(
    config: ExperimentConfig, controller: str, policy: str, beliefs: str | None, shield: str | None = None
) -> ExperimentConfig:
    merge = dataclasses.replace(config.merge, controller=controller, policy=policy, on_violation="continue")
    if shield is not None:
        merge = dataclasses.replace(merge, shield=shield)
    cfg = dataclasses.replace(config, merge=merge)
    if beliefs is not None:
        cfg = dataclasses.replace(cfg, beliefs=dataclasses.replace(cfg.beliefs, mode=beliefs))
    return cfg


def evaluate_seed(config: ExperimentConfig, seed: int) -> dict[str, object]:
    """One episode: its summary row (see rampmerge.sim.runner) plus per-vehicle outcome counts."""
    from rampmerge.seeding import split_seed
    from rampmerge.sim.loop import TRAJECTORY_COLUMNS, resolve_net, run_episode
    from rampmerge.sim.merge import outcome_counts
    from rampmerge.sim.outputs import table
    from rampmerge.sim.runner import summary_of

    result = run_episode(config, split_seed(seed), resolve_net(config))
    traj = table(result.trajectory_rows, TRAJECTORY_COLUMNS)
    summary = summary_of(config, seed, result, traj)
    counts = outcome_counts(result.merge_outcomes)
    return {
        "seed": seed,
        "merging_vehicles": len(result.merge_outcomes),
        **counts,
        "sumo_collisions": summary["collisions"],
        "objective_total": summary["objective_total"],
        "objective_sum_accel_sq": summary["objective_sum_accel_sq"],
        "objective_sum_abs_jerk": summary["objective_sum_abs_jerk"],
        "objective_sum_abs_yaw_rate": summary["objective_sum_abs_yaw_rate"],
        "fuel_g": summary["fuel_g"],
        "co2_g": summary["co2_g"],
        "max_abs_lateral_accel_mps2": result.max_abs_lateral_accel_mps2,
        "max_abs_lateral_jerk_mps3": result.max_abs_lateral_jerk_mps3,
        "shielded_vehicles": sum(n > 0 for n in result.merge_shielded_steps.values()),
        "shielded_steps": sum(result.merge_shielded_steps.values()),
    }


def _job(args: tuple[ExperimentConfig, int]) -> dict[str, object]:
    return evaluate_seed(*args)


def evaluate(config: ExperimentConfig, seeds: list[int], jobs: int = 1) -> list[dict[str, object]]:
    """Per-seed rows, in seed order (``jobs`` spawned processes: libsumo is one simulation per process)."""
    work = [(config, s) for s in seeds]
    if jobs <= 1:
        return [_job(w) for w in work]
    with mp.get_context("spawn").Pool(jobs, maxtasksperchild=20) as pool:
        return pool.map(_job, work, chunksize=1)


def aggregate(rows: list[dict[str, object]]) -> dict[str, float]:
    """Rates with Wilson 95% CIs over all merging vehicles; objective per vehicle with a t-based 95% CI."""
    import numpy as np

    from rampmerge.stats import describe, wilson

    n = int(sum(r["merging_vehicles"] for r in rows))
    out: dict[str, float] = {"episodes": float(len(rows)), "merging_vehicles": float(n)}
    for key in ("success", "collision", "road_edge", "timeout"):
        k = int(sum(r[key] for r in rows))
        lo, hi = wilson(k, n)
        out[f"{key}_rate"] = k / n if n else float("nan")
        out[f"{key}_ci_low"], out[f"{key}_ci_high"] = lo, hi
    out["sumo_collisions"] = float(sum(r["sumo_collisions"] for r in rows))
    out["shielded_vehicles"] = float(sum(r["shielded_vehicles"] for r in rows))
    per_vehicle = np.array([r["objective_total"] / r["merging_vehicles"] for r in rows if r["merging_vehicles"]])
    out["objective_per_vehicle"] = float(per_vehicle.mean()) if per_vehicle.size else float("nan")
    out["objective_per_vehicle_ci_half"] = describe(per_vehicle.tolist())["ci95_half_width"]
    for key in ("max_abs_lateral_accel_mps2", "max_abs_lateral_jerk_mps3"):
        peaks = [r[key] for r in rows if not math.isnan(r[key])]
        out[key] = float(max(peaks)) if peaks else float("nan")
    out["fuel_g_per_episode"] = float(np.mean([r["fuel_g"] for r in rows]))
    out["co2_g_per_episode"] = float(np.mean([r["co2_g"] for r in rows]))
    return out


def write_evaluation(out_dir: Path, rows: list[dict[str, object]], agg: dict[str, float], meta: dict) -> None:
    import pandas as pd

    from rampmerge.sim.outputs import write_csv

    write_csv(out_dir / "evaluation_episodes.csv", pd.DataFrame(rows))
    write_csv(out_dir / "evaluation.csv", pd.DataFrame([{**meta, **agg}]))
