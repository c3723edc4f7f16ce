"""Evaluate benchmark: ``rampmerge evaluate`` on the sweep executor vs the process pool it replaced.

    python experiments/bench/bench_evaluate.py [--quick] [--seeds N] [--jobs 2]

The shipped policy (models/ppo_merge.npz) on the paper's scenario, N held-out seeds (20; --quick: 8), ``--jobs``
workers. Baseline, measured in the same run: the old ``evaluate`` (a ``spawn`` multiprocessing Pool with
maxtasksperchild=20 mapping :func:`rampmerge.sim.evaluate.evaluate_seed` over the seeds, chunksize 1),
rebuilt here. New: :func:`rampmerge.sweep.evaluate.run_evaluation` into a fresh folder (crash isolation,
timeouts, resume markers; a chunk of seeds per worker process). Both write their tables, which must be the
same bytes. Prints wall seconds of each (best of ``--repeats``, alternating) and the ratio new / old; target
<= 1.2. Exit 1 if the tables differ.
"""

from __future__ import annotations

import argparse
import multiprocessing as mp
import sys
import tempfile
import time
from pathlib import Path

from rampmerge.config import ExperimentConfig, load_config
from rampmerge.sim.evaluate import FIRST_EVAL_SEED, aggregate, evaluate_seed, evaluation_config, write_evaluation
from rampmerge.sweep.evaluate import run_evaluation
from rampmerge.sweep.runners import get_runner

ROOT = Path(__file__).resolve().parents[2]
POLICY = ROOT / "models" / "ppo_merge.npz"
TARGET_RATIO = 1.2
TABLES = ("evaluation_episodes.csv", "evaluation.csv")


def _old_job(args: tuple[ExperimentConfig, int]) -> dict[str, object]:
    return evaluate_seed(*args)


def old_evaluate(config: ExperimentConfig, seeds: list[int], jobs: int) -> list[dict[str, object]]:
    """The evaluate of before the sweep executor (its private pool, verbatim)."""
    work = [(config, s) for s in seeds]
    with mp.get_context("spawn").Pool(jobs, maxtasksperchild=20) as pool:
        return pool.map(_old_job, work, chunksize=1)


def tables(folder: Path, rows: list[dict[str, object]]) -> dict[str, bytes]:
    write_evaluation(folder, rows, aggregate(rows), {"controller": "rl"})
    return {name: (folder / name).read_bytes() for name in TABLES}


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--quick", action="store_true", help="8 seeds, 2 repeats")
    ap.add_argument("--seeds", type=int, default=None, help="held-out seeds (default 20; --quick: 8)")
    ap.add_argument("--jobs", type=int, default=2, help="worker processes of both (default 2)")
    ap.add_argument("--chunk", type=int, default=None, help="seeds per worker process of the new way (default 20)")
    ap.add_argument("--repeats", type=int, default=None, help="alternating repeats, best kept (default 3; --quick 2)")
    args = ap.parse_args(argv)
    n = args.seeds or (8 if args.quick else 20)
    repeats = args.repeats or (2 if args.quick else 3)
    config = evaluation_config(load_config(None), "rl", str(POLICY), None)
    seeds = list(range(FIRST_EVAL_SEED, FIRST_EVAL_SEED + n))
    best = {"old": float("inf"), "new": float("inf")}
    outputs: dict[str, dict[str, bytes]] = {}
    with tempfile.TemporaryDirectory() as tmp:
        for r in range(repeats):
            start = time.perf_counter()
            rows = old_evaluate(config, seeds, args.jobs)
            best["old"] = min(best["old"], time.perf_counter() - start)
            outputs["old"] = tables(Path(tmp) / f"old{r}", rows)

            start = time.perf_counter()
            done = run_evaluation(config, seeds, Path(tmp) / f"new{r}", jobs=args.jobs, chunk=args.chunk)
            best["new"] = min(best["new"], time.perf_counter() - start)
            if done.failures:
                print(f"error: {len(done.failures)} seeds failed: {done.failures[0].error}", file=sys.stderr)
                return 1
            outputs["new"] = tables(Path(tmp) / f"new{r}", list(done.rows))
    ratio = best["new"] / best["old"]
    same = outputs["old"] == outputs["new"]
    print(f"evaluate, {n} seeds, --jobs {args.jobs} (best of {repeats}):")
    print(f"  {'old (spawn Pool, maxtasksperchild 20)':<40}{best['old']:7.2f} s  {best['old'] / n:.3f} s/seed")
    label = f"new (sweep executor, chunk {args.chunk or get_runner('evaluate').chunk})"
    print(f"  {label:<40}{best['new']:7.2f} s  {best['new'] / n:.3f} s/seed")
    print(f"  ratio new / old {ratio:.3f} (target <= {TARGET_RATIO}); tables identical: {same}")
    return 0 if same else 1


if __name__ == "__main__":
    sys.exit(main())
