"""Training benchmark: ``rampmerge train`` through the public TorchRL env vs the slot loop.

    python experiments/bench/bench_train.py [--quick] [--iterations N] [--repeats R]

The tiny SUMO training config (one env in-process, 200 transitions per iteration, one epoch; the config of
tests/rl/test_train_kill_safety.py) for N iterations (4; --quick: 2), run by
:func:`rampmerge.rl.train_sumo.train_from_config` twice into fresh folders: baseline ``ppo.collector =
"slots"`` (:func:`rampmerge.rl.ppo.collect`, the default), new ``ppo.collector = "torchrl"`` (a TorchRL
``Collector`` over :class:`rampmerge.rl.torchrl_env.MergeTorchEnv`), both measured in this run. Both must
produce the same training: the same progress.csv (but its wall-clock columns) and the same policy.npz bytes.
Prints wall seconds of each (best of ``--repeats``, alternating) and the ratio new / baseline; target <= 1.1.
Exit 1 if the trainings differ.
"""

from __future__ import annotations

import argparse
import csv
import dataclasses
import sys
import tempfile
import time
from pathlib import Path

import torch

import rampmerge.rl.train_sumo  # noqa: F401  first: it pins torch's CPU kernels before TorchRL computes at import
from rampmerge.config_io import from_mapping
from rampmerge.rl.ppo import PROGRESS_NAME
from rampmerge.rl.train_sumo import POLICY_NAME, TrainConfig, train_from_config

TARGET_RATIO = 1.1
TINY = {
    "workers": 1,
    "ppo": {"frames_per_batch": 200, "minibatch_size": 100, "epochs": 1, "lr": 3e-4, "seed": 0},
}
WALL_COLUMNS = ("wall_s", "env_steps_per_s")


def outputs(folder: Path) -> tuple[list[dict[str, str]], bytes]:
    with (folder / PROGRESS_NAME).open(newline="") as fh:
        rows = [{k: v for k, v in row.items() if k not in WALL_COLUMNS} for row in csv.DictReader(fh)]
    return rows, (folder / POLICY_NAME).read_bytes()


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="2 iterations, 2 repeats")
    ap.add_argument("--iterations", type=int, default=None, help="training iterations (default 4; --quick: 2)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats, best kept (default 5; --quick 2)")
    args = ap.parse_args(argv)
    iterations = args.iterations or (2 if args.quick else 4)
    repeats = args.repeats or (2 if args.quick else 5)
    torch.set_num_threads(1)
    base = from_mapping(TrainConfig, {**TINY, "ppo": {**TINY["ppo"], "iterations": iterations}})
    configs = {
        name: dataclasses.replace(base, ppo=dataclasses.replace(base.ppo, collector=name))
        for name in ("slots", "torchrl")
    }
    best = dict.fromkeys(configs, float("inf"))
    got: dict[str, tuple[list[dict[str, str]], bytes]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            for name, cfg in configs.items():
                folder = Path(tmp) / f"{name}{r}"
                start = time.perf_counter()
                train_from_config(cfg, folder)
                best[name] = min(best[name], time.perf_counter() - start)
                got[name] = outputs(folder)
    ratio = best["torchrl"] / best["slots"]
    same = got["slots"] == got["torchrl"]
    print(f"train, tiny SUMO config, {iterations} iterations of 200 transitions (best of {repeats}):")
    print(f"  slot loop (ppo.collector = slots)          {best['slots']:8.2f} s")
    print(f"  MergeTorchEnv + Collector (torchrl)        {best['torchrl']:8.2f} s")
    print(f"  ratio torchrl / slots: {ratio:.3f} (target <= {TARGET_RATIO})")
    print(f"  same progress.csv and policy.npz: {same}")
    if not same:
        (rows_a, policy_a), (rows_b, policy_b) = got["slots"], got["torchrl"]
        columns = sorted({k for a, b in zip(rows_a, rows_b, strict=False) for k in a if a[k] != b.get(k)})
        print(f"  differing progress.csv columns: {', '.join(columns) or 'none'} (rows {len(rows_a)} vs {len(rows_b)})")
        print(f"  same policy.npz: {policy_a == policy_b}")
        print("error: the two collector paths trained differently", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
