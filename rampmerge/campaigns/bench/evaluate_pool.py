"""``rampmerge evaluate`` on the sweep executor against a private process pool, on the same seeds in one run.

The shipped policy (models/ppo_merge.npz) on the paper's scenario, held-out seeds, ``jobs`` workers. Baseline: a
``spawn`` multiprocessing Pool with maxtasksperchild=20 mapping :func:`rampmerge.sim.evaluate.evaluate_seed` over
the seeds, chunksize 1. New: :func:`rampmerge.sweep.evaluate.run_evaluation` into a fresh folder (crash isolation,
timeouts, resume markers; a chunk of seeds per worker process). Both write their tables, which must be the same
bytes. Best wall seconds of each over alternating repeats.
"""

from __future__ import annotations

import dataclasses
import multiprocessing as mp
import tempfile
from pathlib import Path

from rampmerge.campaigns.bench.timing import alternate, ratio, timed
from rampmerge.config import ExperimentConfig, load_config
from rampmerge.sim.evaluate import FIRST_EVAL_SEED, aggregate, evaluate_seed, evaluation_config, write_evaluation
from rampmerge.sweep.evaluate import run_evaluation
from rampmerge.sweep.runners import get_runner

POLICY = Path(__file__).resolve().parents[3] / "models" / "ppo_merge.npz"
TARGET_RATIO = 1.2
TABLES = ("evaluation_episodes.csv", "evaluation.csv")


class SeedsFailedError(RuntimeError):
    """Seeds of the sweep executor's evaluation failed."""


@dataclasses.dataclass(frozen=True)
class EvaluateBench:
    """Best wall seconds of each way and whether their tables are the same bytes."""

    seeds: int
    jobs: int
    chunk: int
    repeats: int
    pool_s: float
    executor_s: float
    same_tables: bool


def _pool_job(args: tuple[ExperimentConfig, int]) -> dict[str, object]:
    return evaluate_seed(*args)


def pool_evaluate(config: ExperimentConfig, seeds: list[int], jobs: int) -> list[dict[str, object]]:
    """The baseline: a private spawn pool, one seed per task, a worker replaced every 20 tasks."""
    work = [(config, s) for s in seeds]
    with mp.get_context("spawn").Pool(jobs, maxtasksperchild=20) as pool:
        return pool.map(_pool_job, work, chunksize=1)


def tables(folder: Path, rows: list[dict[str, object]]) -> dict[str, bytes]:
    """The evaluation tables of ``rows``, written into ``folder``, by name."""
    write_evaluation(folder, rows, aggregate(rows), {"controller": "rl"})
    return {name: (folder / name).read_bytes() for name in TABLES}


def run_evaluate_bench(n_seeds: int, jobs: int, chunk: int | None, repeats: int) -> EvaluateBench:
    """Both ways alternating ``repeats`` times; raises :class:`SeedsFailedError` if the executor lost a seed."""
    config = evaluation_config(load_config(None), "rl", str(POLICY), None)
    seeds = list(range(FIRST_EVAL_SEED, FIRST_EVAL_SEED + n_seeds))
    with tempfile.TemporaryDirectory() as tmp:

        def old(r: int) -> tuple[float, dict[str, bytes]]:
            seconds, rows = timed(lambda: pool_evaluate(config, seeds, jobs))
            return seconds, tables(Path(tmp) / f"old{r}", rows)

        def new(r: int) -> tuple[float, dict[str, bytes]]:
            seconds, done = timed(lambda: run_evaluation(config, seeds, Path(tmp) / f"new{r}", jobs=jobs, chunk=chunk))
            if done.failures:
                raise SeedsFailedError(f"{len(done.failures)} seeds failed: {done.failures[0].error}")
            return seconds, tables(Path(tmp) / f"new{r}", list(done.rows))

        runs = alternate({"old": old, "new": new}, repeats)
    return EvaluateBench(
        seeds=n_seeds,
        jobs=jobs,
        chunk=chunk or get_runner("evaluate").chunk,
        repeats=repeats,
        pool_s=min(s for s, _ in runs["old"]),
        executor_s=min(s for s, _ in runs["new"]),
        same_tables=runs["old"][-1][1] == runs["new"][-1][1],
    )


def evaluate_lines(b: EvaluateBench) -> list[str]:
    """The printed table: seconds and seconds per seed of each, the ratio new / old and whether the tables match."""
    label = f"new (sweep executor, chunk {b.chunk})"
    return [
        f"evaluate, {b.seeds} seeds, --jobs {b.jobs} (best of {b.repeats}):",
        f"  {'old (spawn Pool, maxtasksperchild 20)':<40}{b.pool_s:7.2f} s  {b.pool_s / b.seeds:.3f} s/seed",
        f"  {label:<40}{b.executor_s:7.2f} s  {b.executor_s / b.seeds:.3f} s/seed",
        f"  ratio new / old {ratio(b.executor_s, b.pool_s):.3f} (target <= {TARGET_RATIO}); "
        f"tables identical: {b.same_tables}",
    ]
