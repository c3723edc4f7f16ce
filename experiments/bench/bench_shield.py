"""Shield benchmark (issue 11): the wall time of a shielded evaluation episode against the unshielded one.

    python experiments/bench/bench_shield.py [--quick] [--seeds N] [--repeats R]

For each shipped policy (lateral, full) and each of N evaluation seeds (from 7 000 000; 4, --quick: 1), one
``rampmerge evaluate`` episode (:func:`rampmerge.sim.evaluate.evaluate_seed`: the evaluation's episode rule, ground
truth) with no shield (the baseline), the predictive shield and the backup shield, alternating in this process,
R times (3; --quick: 1). The same seed is the same traffic for all three. Prints, per policy and shield, the
median over seeds of the per-seed median wall time's ratio to the baseline's, and the vehicles the shield took
over, and writes ``results/bench/shield.csv`` (one row per policy, shield, seed and repeat). A warm-up episode
runs first (the policy file and SUMO's first start are not the shield's cost).
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path

import pandas as pd

from rampmerge.config import ExperimentConfig
from rampmerge.sim.evaluate import evaluate_seed, evaluation_config
from rampmerge.sim.outputs import write_csv

REPO = Path(__file__).resolve().parents[2]
POLICIES = {"lateral": "models/ppo_merge_lateral.npz", "full": "models/ppo_merge.npz"}
SHIELDS = ("none", "predictive", "backup")
FIRST_SEED = 7_000_000


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 seed, 1 repeat")
    ap.add_argument("--seeds", type=int, default=None, help="evaluation seeds per policy (default 4; --quick: 1)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats (default 3; --quick: 1)")
    ap.add_argument("--out", default=str(REPO / "results" / "bench" / "shield.csv"), help="CSV output")
    args = ap.parse_args(argv)
    seeds = range(FIRST_SEED, FIRST_SEED + (args.seeds or (1 if args.quick else 4)))
    repeats = args.repeats or (1 if args.quick else 3)
    rows = []
    for policy, path in POLICIES.items():
        configs = {s: evaluation_config(ExperimentConfig(), "rl", str(REPO / path), None, s) for s in SHIELDS}
        evaluate_seed(configs["none"], FIRST_SEED)  # warm-up
        for r in range(repeats):
            for seed in seeds:
                for shield, config in configs.items():
                    start = time.perf_counter()
                    row = evaluate_seed(config, seed)
                    wall_s = time.perf_counter() - start
                    rows.append({"policy": policy, "shield": shield, "seed": seed, "repeat": r, "wall_s": wall_s,
                                 "shielded_vehicles": row["shielded_vehicles"]})  # fmt: skip
    table = pd.DataFrame(rows)
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_csv(Path(args.out), table)
    per_seed = table.groupby(["policy", "shield", "seed"])["wall_s"].median().unstack("shield")
    print(f"evaluation episodes, ground truth, {len(seeds)} seeds x {repeats} repeats (median per seed):")
    for policy in POLICIES:
        cells = per_seed.loc[policy]
        base = statistics.median(cells["none"])
        for shield in SHIELDS:
            ratio = statistics.median((cells[shield] / cells["none"]).tolist())
            taken = table[(table.policy == policy) & (table.shield == shield) & (table.repeat == 0)]
            taken_vehicles = int(taken.shielded_vehicles.sum())
            print(f"  {policy:<8} {shield:<11} {statistics.median(cells[shield]):6.2f} s / episode   ratio to "
                  f"no shield {ratio:5.2f} (baseline {base:.2f} s)   shielded vehicles {taken_vehicles}")  # fmt: skip
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
