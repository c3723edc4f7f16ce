"""``rampmerge evaluate``: a merge controller over N held-out seeds (numpy policy, no torch).

Seeds are ``first_seed + i`` (default first seed 1_000_000); training episodes use root seeds >= 2**40
(:mod:`rampmerge.rl.parallel_env`), so the two sets are disjoint. Every episode is the loop as
``rampmerge run`` runs it (``merge.on_violation = "continue"``: a violating vehicle keeps driving and counts
as a failure). Per merging vehicle the outcome is the first of: a Hard-C violation (``collision`` by SAT,
``road_edge``), ``success`` (rear axle reached O without a violation), or ``timeout`` (still before O at the
episode's end). Rates are over all merging vehicles of all seeds, with Wilson 95% intervals; the paper's
objective (sum a^2 + sum |da/dt| + sum |dPhi/dt| over ramp vehicles in the merging area) is reported per
merging vehicle with a t-based 95% interval over seeds. SUMO's own collisions are counted beside.

The seeds run on the sweep executor (:mod:`rampmerge.sweep.evaluate`) as the ``evaluate`` runner below: one
run per seed, whose summary is the row of :func:`evaluate_seed`.
"""

from __future__ import annotations

import dataclasses
import math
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
    from rampmerge.control.takeover import outcome_counts
    from rampmerge.seeding import split_seed
    from rampmerge.sim.loop import TRAJECTORY_COLUMNS, resolve_net, run_episode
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


# -- the ``evaluate`` sweep runner: one seed per run, so ``rampmerge evaluate`` runs on the sweep executor
# (crash isolation, per-run timeout, resume, progress); rampmerge.sweep.evaluate expands the seeds.
RUN_KEYS = ("experiment", "policy_sha256")


def policy_digest(path: str) -> str | None:
    """sha256 over the arrays of an exported policy (names, dtypes, shapes, bytes), or None without a file.

    Part of every run's identity, so a re-exported or retrained policy at the same path is not taken for
    finished results. The arrays, not the file bytes: ``np.savez`` stamps the zip entries with the export
    time, and a checkpoint exported again must resume.
    """
    import hashlib

    import numpy as np

    from rampmerge.errors import ConfigError

    if not path or not Path(path).is_file():
        return None  # no policy, or a missing one: the episode itself raises the ConfigError
    digest = hashlib.sha256()
    try:
        with np.load(path, allow_pickle=False) as data:
            for name in sorted(data.files):
                array = data[name]
                digest.update(f"{name}:{array.dtype.str}:{array.shape}:".encode())
                digest.update(np.ascontiguousarray(array).tobytes())
    except (OSError, ValueError) as exc:
        raise ConfigError("merge.policy", path, f"a .npz policy exported by rampmerge ({exc})") from None
    return digest.hexdigest()


def validate_run(config: dict[str, object]) -> dict[str, object]:
    """``{"experiment": ExperimentConfig mapping}`` -> resolved, with the policy's digest added."""
    from rampmerge.config import config_from_dict
    from rampmerge.errors import ConfigError

    for key in config:
        if key not in RUN_KEYS:
            raise ConfigError(key, config[key], "one of the known fields: " + ", ".join(RUN_KEYS))
    experiment = config.get("experiment", {})
    if not isinstance(experiment, dict):
        raise ConfigError("experiment", experiment, "a table (an ExperimentConfig)")
    resolved = config_from_dict(dict(experiment))
    digest = policy_digest(resolved.merge.policy)
    if "policy_sha256" in config and config["policy_sha256"] != digest:
        raise ConfigError("policy_sha256", config["policy_sha256"], f"the digest of merge.policy ({digest})")
    return {"experiment": resolved.to_dict(), "policy_sha256": digest}


def prepare_runs(configs: list[dict[str, object]]) -> None:
    """Build every distinct network once, in the parent, before parallel workers look for it."""
    from rampmerge.config import config_from_dict
    from rampmerge.sim.loop import resolve_nets

    resolve_nets(config_from_dict(dict(config["experiment"])) for config in configs)  # type: ignore[arg-type]


def run(config: dict[str, object], seed: int, out_dir: Path) -> dict[str, object]:
    """The runner: :func:`evaluate_seed` of one seed (writes no files of its own)."""
    from rampmerge.config import config_from_dict

    return evaluate_seed(config_from_dict(dict(config["experiment"])), seed)  # type: ignore[arg-type]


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
    """Each table atomically; ``evaluation.csv`` (the marker of a finished evaluation) is removed first and
    written last, so a kill in between leaves the episodes without it (incomplete), never beside an old one."""
    import pandas as pd

    from rampmerge.sim.outputs import write_csv

    (out_dir / "evaluation.csv").unlink(missing_ok=True)
    write_csv(out_dir / "evaluation_episodes.csv", pd.DataFrame(rows))
    write_csv(out_dir / "evaluation.csv", pd.DataFrame([{**meta, **agg}]))
