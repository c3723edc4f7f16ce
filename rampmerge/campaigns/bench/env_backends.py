"""Env workers on Ray against local processes: transitions per second of PPO's collection, measured in one run.

Both backends of ``rampmerge train --workers N`` step the same N SUMO merge envs (default scenario, 8 slots each)
from the same seed with the same actions (all zero: full speed ahead, no steering): baseline
:class:`~rampmerge.envs.workers.ParallelMergeEnv` (spawned processes over pipes), new
:class:`~rampmerge.envs.ray_workers.RayMergeEnv` (Ray actors on a local Ray instance of N CPUs, started here: the
per-step cost of Ray's actor calls, without a network between nodes). A transition is one valid slot stepped
(what ``ppo.frames_per_batch`` counts). Start-up (spawning the processes or actors, SUMO's start) is timed apart.
"""

from __future__ import annotations

import dataclasses
import functools
import time
from collections.abc import Callable
from typing import Any

import numpy as np

from rampmerge.campaigns.bench.timing import alternate, ratio
from rampmerge.config import ExperimentConfig
from rampmerge.envs.ray_workers import RayMergeEnv
from rampmerge.envs.sumo_env import SumoEnvConfig
from rampmerge.envs.workers import ParallelMergeEnv
from rampmerge.rl.train_sumo import make_env

SEED = 7


@dataclasses.dataclass(frozen=True)
class BackendBench:
    """Best transitions/s and shortest start-up per backend, and whether both stepped the same episodes."""

    workers: int
    steps: int
    repeats: int
    transitions_per_s: dict[str, float]
    startup_s: dict[str, float]
    same_episodes: bool


def local_env(workers: int) -> ParallelMergeEnv:
    """The baseline: spawned worker processes over pipes."""
    return ParallelMergeEnv(functools.partial(make_env, ExperimentConfig(), SumoEnvConfig()), workers)


def ray_env(workers: int) -> RayMergeEnv:
    """Ray actors on a local Ray instance."""
    return RayMergeEnv(ExperimentConfig(), SumoEnvConfig(), workers)


BACKENDS: dict[str, Callable[[int], Any]] = {"local": local_env, "ray": ray_env}


def measure(make: Callable[[int], Any], workers: int, steps: int) -> tuple[float, float, int, np.ndarray]:
    """(start-up s, stepping s, transitions, a digest array of what was stepped)."""
    start = time.perf_counter()
    env = make(workers)
    try:
        _obs, valid = env.reset(SEED)
        started = time.perf_counter()
        transitions = 0
        rewards = []
        actions = np.zeros((env.n_slots, 2))
        for _ in range(steps):
            transitions += int(valid.sum())
            res = env.step(actions)
            valid = res.valid
            rewards.append(res.reward)
        stepped = time.perf_counter()
    finally:
        env.close()
    return started - start, stepped - started, transitions, np.stack(rewards)


def run_backend_bench(workers: int, steps: int, repeats: int) -> BackendBench:
    """Both backends alternating ``repeats`` times: the best rate and start-up of each, the last rewards compared."""
    runs = alternate({name: lambda _r, m=make: measure(m, workers, steps) for name, make in BACKENDS.items()}, repeats)
    return BackendBench(
        workers=workers,
        steps=steps,
        repeats=repeats,
        transitions_per_s={name: max(0.0, *(t / s for _, s, t, _ in runs[name])) for name in BACKENDS},
        startup_s={name: min(start for start, *_ in runs[name]) for name in BACKENDS},
        same_episodes=np.array_equal(runs["local"][-1][3], runs["ray"][-1][3]),
    )


def backend_lines(b: BackendBench) -> list[str]:
    """The printed table: transitions/s and start-up of each, the ratio Ray / local, the episodes' check."""
    rate, up = b.transitions_per_s, b.startup_s
    return [
        f"{b.workers} SUMO merge env workers, {b.steps} steps each measurement (best of {b.repeats}):",
        f"  local processes  {rate['local']:9.0f} transitions/s  (start-up {up['local']:.1f} s)",
        f"  Ray actors       {rate['ray']:9.0f} transitions/s  (start-up {up['ray']:.1f} s)",
        f"  ratio Ray / local: {ratio(rate['ray'], rate['local']):.3f}",
        f"  same episodes stepped: {b.same_episodes}",
    ]
