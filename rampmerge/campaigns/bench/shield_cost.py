"""The wall time of a shielded evaluation episode against the unshielded one, in one process.

For each shipped policy (lateral, full) and each evaluation seed (from 7 000 000), one ``rampmerge evaluate``
episode (:func:`rampmerge.sim.evaluate.evaluate_seed`: the evaluation's episode rule, ground truth) with no shield
(the baseline), the predictive shield and the backup shield, alternating, over repeats. The same seed is the same
traffic for all three. A warm-up episode runs first per policy (the policy file and SUMO's first start are not the
shield's cost).
"""

from __future__ import annotations

import statistics
from pathlib import Path

import pandas as pd

from rampmerge.campaigns.bench.timing import ratio, timed
from rampmerge.config import ExperimentConfig
from rampmerge.sim.evaluate import evaluate_seed, evaluation_config

REPO_ROOT = Path(__file__).resolve().parents[3]
POLICIES = {"lateral": "models/ppo_merge_lateral.npz", "full": "models/ppo_merge.npz"}
SHIELDS = ("none", "predictive", "backup")
FIRST_SEED = 7_000_000


def shield_episodes(seeds: range, repeats: int) -> pd.DataFrame:
    """One row per policy, shield, seed and repeat: wall seconds and the vehicles the shield took over."""
    rows = []
    for policy, path in POLICIES.items():
        configs = {s: evaluation_config(ExperimentConfig(), "rl", str(REPO_ROOT / path), None, s) for s in SHIELDS}
        evaluate_seed(configs["none"], FIRST_SEED)  # warm-up

        for r in range(repeats):
            for seed in seeds:
                for shield, config in configs.items():
                    wall_s, row = timed(lambda config=config, seed=seed: evaluate_seed(config, seed))
                    rows.append({"policy": policy, "shield": shield, "seed": seed, "repeat": r, "wall_s": wall_s,
                                 "shielded_vehicles": row["shielded_vehicles"]})  # fmt: skip
    return pd.DataFrame(rows)


def shield_lines(table: pd.DataFrame) -> list[str]:
    """Per policy and shield: the median episode, the median over seeds of the per-seed median's ratio to no
    shield, and the vehicles shielded in the first repeat."""
    seeds, repeats = table["seed"].nunique(), table["repeat"].nunique()
    per_seed = table.groupby(["policy", "shield", "seed"])["wall_s"].median().unstack("shield")
    lines = [f"evaluation episodes, ground truth, {seeds} seeds x {repeats} repeats (median per seed):"]
    for policy in POLICIES:
        cells = per_seed.loc[policy]
        base = statistics.median(cells["none"])
        for shield in SHIELDS:
            shield_ratio = statistics.median(ratio(cells[shield], cells["none"]).tolist())
            taken = table[(table.policy == policy) & (table.shield == shield) & (table.repeat == 0)]
            taken_vehicles = int(taken.shielded_vehicles.sum())
            median_s = statistics.median(cells[shield])
            lines.append(
                f"  {policy:<8} {shield:<11} {median_s:6.2f} s / episode   ratio to no shield {shield_ratio:5.2f} "
                f"(baseline {base:.2f} s)   shielded vehicles {taken_vehicles}"
            )
    return lines
