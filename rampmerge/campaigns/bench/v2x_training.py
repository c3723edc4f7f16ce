"""The cost of a training iteration on V2X beliefs against ground truth, measured in one run.

The lateral fine-tuning config (experiments/rl/finetune_lateral.toml: the shipped lateral policy, its observation
and reward) shrunk to one env in-process, 400 transitions per iteration and one epoch, trained by
:func:`rampmerge.rl.train_sumo.train_from_config` into fresh folders under three belief conditions, alternating:
baseline ground truth, ESB-SPS beliefs with 20 interferers (the evaluation's condition), and the per-episode mixture
(:data:`rampmerge.envs.belief_mixture.PAPER_MIXTURE`). The same seed gives the same episode seeds and traffic in all
three. Seconds per iteration are progress.csv's ``wall_s``.
"""

from __future__ import annotations

import statistics
import tempfile
import tomllib
from pathlib import Path

import pandas as pd
import torch

from rampmerge.campaigns.bench.timing import alternate, ratio
from rampmerge.config_io import from_mapping
from rampmerge.envs.belief_mixture import PAPER_MIXTURE
from rampmerge.rl.ppo_io import PROGRESS_NAME
from rampmerge.rl.train_sumo import TrainConfig, train_from_config

CONFIG = Path(__file__).resolve().parents[3] / "experiments" / "rl" / "finetune_lateral.toml"
CONDITIONS = ("truth", "v2x-enhanced", "mixture")


def mapping(condition: str, iterations: int) -> dict:
    """The shrunk fine-tuning config's mapping under ``condition``."""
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


def iteration_seconds(iterations: int, repeats: int) -> dict[str, list[float]]:
    """Seconds of every iteration of every repeat, per condition (the conditions alternating), torch on one thread."""
    torch.set_num_threads(1)
    with tempfile.TemporaryDirectory() as tmp:

        def work(condition: str):
            def run(r: int) -> list[float]:
                folder = Path(tmp) / f"{condition}{r}"
                train_from_config(from_mapping(TrainConfig, mapping(condition, iterations)), folder)
                return pd.read_csv(folder / PROGRESS_NAME)["wall_s"].tolist()

            return run

        runs = alternate({c: work(c) for c in CONDITIONS}, repeats)
    return {c: [s for walls in runs[c] for s in walls] for c in CONDITIONS}


def iteration_lines(walls: dict[str, list[float]], iterations: int, repeats: int) -> list[str]:
    """Each condition's median seconds per iteration and its ratio to ground truth."""
    base = statistics.median(walls["truth"])
    lines = [f"train, lateral fine-tuning, 1 env, {iterations} iterations of 400 transitions x {repeats} repeats:"]
    for c in CONDITIONS:
        median = statistics.median(walls[c])
        lines.append(f"  {c:<14} {median:7.2f} s / iteration   ratio to ground truth {ratio(median, base):5.2f}")
    return lines
