"""V2X training benchmark (issue 14): the cost of a training iteration on V2X beliefs against ground truth.

    python experiments/bench/bench_v2x_training.py [--quick] [--iterations N] [--repeats R]

The lateral fine-tuning config (experiments/rl/finetune_lateral.toml: the shipped lateral policy, its observation
and reward) shrunk to one env in-process, 400 transitions per iteration and one epoch, for N iterations (3;
--quick: 1), trained by :func:`rampmerge.rl.train_sumo.train_from_config` into fresh folders under three belief
conditions, measured in this run, alternating: baseline ground truth, ESB-SPS beliefs with 20 interferers (the
evaluation's condition), and the per-episode mixture (:data:`rampmerge.rl.belief_mixture.PAPER_MIXTURE`). The
same seed gives the same episode seeds and traffic in all three. Prints the median seconds per iteration of each
(over the iterations of every repeat) and the ratio to ground truth.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import tomllib
from pathlib import Path

import pandas as pd
import torch

from rampmerge.config_io import from_mapping
from rampmerge.rl.belief_mixture import PAPER_MIXTURE
from rampmerge.rl.ppo import PROGRESS_NAME
from rampmerge.rl.train_sumo import TrainConfig, train_from_config

CONFIG = Path(__file__).resolve().parents[1] / "rl" / "finetune_lateral.toml"


def mapping(condition: str, iterations: int) -> dict:
    m = tomllib.loads(CONFIG.read_text())
    m["workers"] = 1
    m["ppo"].update(iterations=iterations, frames_per_batch=400, minibatch_size=100, epochs=1)
    m["ppo"]["critic_warmup_iterations"] = 0
    if condition == "v2x-enhanced":
        m["scenario"]["beliefs"] = {"mode": "v2x", "interferers": 20}
        m["scenario"]["v2x"] = {"mac": {"scheme": "enhanced"}}
    elif condition == "mixture":
        m["env"]["belief_mixture"] = list(PAPER_MIXTURE)
    return m


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="1 iteration, 1 repeat")
    ap.add_argument("--iterations", type=int, default=None, help="iterations per training (default 3; --quick: 1)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats (default 3; --quick: 1)")
    args = ap.parse_args(argv)
    iterations = args.iterations or (1 if args.quick else 3)
    repeats = args.repeats or (1 if args.quick else 3)
    torch.set_num_threads(1)
    conditions = ("truth", "v2x-enhanced", "mixture")
    walls: dict[str, list[float]] = {c: [] for c in conditions}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for c in conditions:
                folder = Path(tmp) / f"{c}{r}"
                train_from_config(from_mapping(TrainConfig, mapping(c, iterations)), folder)
                walls[c] += pd.read_csv(folder / PROGRESS_NAME)["wall_s"].tolist()
    base = statistics.median(walls["truth"])
    print(f"train, lateral fine-tuning, 1 env, {iterations} iterations of 400 transitions x {repeats} repeats:")
    for c in conditions:
        median = statistics.median(walls[c])
        print(f"  {c:<14} {median:7.2f} s / iteration   ratio to ground truth {median / base:5.2f}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
